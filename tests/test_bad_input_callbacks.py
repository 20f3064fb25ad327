"""Callback audit (issue 7 item 6; row C1 of docs/reliability.md): every subscription, service,
timer and action callback of every node guards its input and never raises.

Walks each node's *registered* callbacks (``node.subscriptions``, ``node.services``,
``node.timers``, the action server's goal/cancel callbacks) and calls each with garbage: a
default message, a message with every float NaN, one with every float +inf, one with -1e308,
``None`` and an object of the wrong type. Nothing may raise; service callbacks must answer a
non-SUCCESS code for the garbage requests; and each node must still answer a good request after.
"""
from __future__ import annotations

import math
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness, nan_fill, registered_callbacks, write_small_graph  # noqa: E402

from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import String  # noqa: E402

NODES = ["route_planner", "path_planner", "obstacle_estimator", "sonar_sim", "vehicle_sim",
         "mission_manager"]


def _make(name, ctx, gfile):
    if name == "route_planner":
        from auv_route_planner.route_planner_node import RoutePlannerNode
        return RoutePlannerNode(context=ctx, parameter_overrides=[
            Parameter("graph_file", value=str(gfile)), Parameter("population", value=10),
            Parameter("iterations", value=5)])
    if name == "path_planner":
        from auv_path_planner.path_planner_node import PathPlannerNode
        return PathPlannerNode(context=ctx, parameter_overrides=[
            Parameter("population", value=10), Parameter("iterations", value=3),
            Parameter("keep", value=2), Parameter("refine_iterations", value=1)])
    if name == "obstacle_estimator":
        from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
        return ObstacleEstimatorNode(context=ctx)
    if name == "sonar_sim":
        from auv_obstacle_sim.sonar_sim_node import SonarSimNode
        return SonarSimNode(context=ctx)
    if name == "vehicle_sim":
        from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
        return VehicleSimNode(context=ctx, parameter_overrides=[Parameter("publish_clock", value=False)])
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    return MissionManagerNode(context=ctx, parameter_overrides=[Parameter("graph_file", value=str(gfile))])


def _garbage(msg_type):
    out = [msg_type(), nan_fill(msg_type()), nan_fill(msg_type(), math.inf),
           nan_fill(msg_type(), -1e308), None, String(data="garbage")]
    return out


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    gfile = write_small_graph(tmp_path_factory.mktemp("cb"))
    with Harness() as h:
        h.gfile = gfile
        yield h


@pytest.mark.parametrize("name", NODES)
def test_every_callback_survives_garbage(ros, name, capfd):
    node = _make(name, ros.ctx, ros.gfile)
    try:
        cbs = registered_callbacks(node)
        assert cbs["subscriptions"] or cbs["services"], name
        called = 0
        for topic, typ, cb in cbs["subscriptions"]:
            for msg in _garbage(typ):
                cb(msg)                                         # must not raise
                called += 1
        for srv, typ, cb in cbs["services"]:
            for req in _garbage(typ.Request):
                resp = cb(req, typ.Response())
                called += 1
                assert isinstance(resp, typ.Response), (srv, resp)
                if hasattr(resp, "error_code"):       # every garbage request is refused
                    assert resp.error_code != 0 and resp.error_msg, (srv, req, resp.error_msg)
        for cb in cbs["timers"]:
            for _ in range(3):
                cb()
                called += 1
        action = getattr(node, "_action", None)
        if action is not None:
            from rclpy.action import GoalResponse
            for goal in (None, String(), nan_fill(action._action_type.Goal())):
                assert action._goal_callback(goal) == GoalResponse.REJECT
                action._cancel_callback(goal)
                called += 2
        assert called >= 6
    finally:
        node.destroy_node()


def test_garbage_does_not_break_the_services(ros):
    """After the garbage, the route and path planners answer good requests (same instance)."""
    from auv_interfaces.srv import PlanPath, PlanRoute
    from geometry_msgs.msg import Point
    rp = ros.add(_make("route_planner", ros.ctx, ros.gfile))
    pp = ros.add(_make("path_planner", ros.ctx, ros.gfile))
    for n in (rp, pp):
        for topic, typ, cb in registered_callbacks(n)["subscriptions"]:
            for msg in _garbage(typ):
                cb(msg)
        for srv, typ, cb in registered_callbacks(n)["services"]:
            for req in _garbage(typ.Request):
                cb(req, typ.Response())
    rc = ros.service_client(PlanRoute, "plan_route")
    r = ros.call(rc, PlanRoute.Request(start_id=1, target_id=5, available_time=1000.0, seed=-1))
    assert r.error_code == 0 and r.route.valid, r.error_msg
    pc = ros.service_client(PlanPath, "plan_path")
    p = ros.call(pc, PlanPath.Request(start=Point(x=0.0, y=0.0, z=10.0), goal=Point(x=200.0, y=0.0, z=10.0)))
    assert p.error_code == 0 and len(p.path.poses) >= 2, p.error_msg
