"""Bad-input rows M1..M4 of docs/reliability.md: malformed planner answers the mission_manager gets.

A fake ``plan_route`` answers SUCCESS with a malformed route; a fake ``plan_path`` answers a
straight path (or a malformed one for M4); a fake vehicle "arrives" at each local_path's end.
The manager must not use the bad answer: it logs the problem in the Table 2 route/path row and
falls back (the direct route to the destination) or ends the mission with a stated reason - it
never raises and the mission always ends within the budget.
"""
from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import NO_VEHICLE, Harness, small_graph, write_small_graph  # noqa: E402

from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from auv_interfaces.action import ExecuteMission  # noqa: E402
from auv_interfaces.msg import Route  # noqa: E402
from auv_interfaces.srv import PlanPath, PlanRoute  # noqa: E402

SPEED = 50.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _route(nodes, edges, leg_times, valid=True):
    r = Route(route_id=1, node_ids=list(nodes), edge_ids=list(edges), leg_times=[float(t) for t in leg_times],
              valid=valid, available_time=1e4)
    r.route_time = float(np.nansum(r.leg_times))
    return r


ROUTES = {   # row -> (answer, text of the rejection in the Table 2 route row)
    "M1_route_unknown_node": (_route([1, 99, 5], [12, 25], [2.0, 4.0]), "edge 12 does not join 1 -> 99"),
    "M2_route_nan_leg_time": (_route([1, 2, 5], [12, 25], [math.nan, 4.0]), "route leg time 1 is nan s"),
    # a negative leg time made an over-budget route fit the on-time check (a reviewer, session 30)
    "M2b_route_negative_leg_time": (_route([1, 2, 5], [12, 25], [-100.0, 4.0]), "route leg time 1 is -100.0 s"),
    "M3_route_edges_do_not_chain": (_route([1, 2, 5], [12, 34], [2.0, 2.0]), "edge 34 does not join 2 -> 5"),
}


@pytest.fixture
def ros(tmp_path):
    from auv_mission_manager.conversions import path_msg
    from auv_mission_manager.core.state_machine import PathInfo
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    gfile = write_small_graph(tmp_path)
    with Harness() as h:
        h.mm = h.add(MissionManagerNode(context=h.ctx, parameter_overrides=[NO_VEHICLE,
            Parameter("graph_file", value=str(gfile)), Parameter("speed", value=SPEED),
            Parameter("arrival_radius", value=1.0), Parameter("route_reserve", value=0.0),
            Parameter("divert_margin", value=0.0), Parameter("route_timeout", value=5.0),
            Parameter("path_timeout", value=5.0)]))
        h.route_answer = None
        h.bad_path = False
        h.route_calls = 0
        odom = h.client.create_publisher(Odometry, "odom", 10)
        start = Odometry()                 # at WP 1; the manager's odom subscription matched
        start.pose.pose.position.z, start.pose.pose.orientation.w = 10.0, 1.0
        assert h.publish_until(odom, start, lambda: h.mm._position is not None)

        def plan_route(req, resp):
            h.route_calls += 1
            resp.route = h.route_answer
            return resp

        def plan_path(req, resp):
            a = np.array([req.start.x, req.start.y, req.start.z])
            b = np.array([req.goal.x, req.goal.y, req.goal.z])
            t0 = req.departure_time.sec + 1e-9 * req.departure_time.nanosec
            L = float(np.linalg.norm(b - a))
            pts = np.stack([a, b])
            if h.bad_path:
                pts = np.stack([a, np.full(3, np.nan)])
            resp.path = path_msg(PathInfo(pts, np.array([t0, t0 + L / SPEED]), L / SPEED, L), t0)
            resp.valid, resp.flight_time, resp.length = True, L / SPEED, L
            return resp

        def on_path(msg):
            if len(msg.poses) < 2:
                return
            e = msg.poses[-1].pose.position
            o = Odometry()
            o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = e.x, e.y, e.z
            o.pose.pose.orientation.w = 1.0
            odom.publish(o)

        h.client.create_service(PlanRoute, "plan_route", plan_route)
        h.client.create_service(PlanPath, "plan_path", plan_path)
        h.client.create_subscription(Path, "local_path", on_path, LATCHED)
        h.action = ActionClient(h.client, ExecuteMission, "execute_mission")
        yield h


def _mission(h, budget=1e4, timeout=60.0):
    assert h.spin_until(h.action.server_is_ready, 15.0)
    gh = h.wait_future(h.action.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=budget)))
    assert gh.accepted
    return h.wait_future(gh.get_result_async(), timeout).result


@pytest.mark.parametrize("row", sorted(ROUTES))
def test_malformed_route_answer_is_not_flown(ros, row):
    ros.route_answer, text = ROUTES[row]
    res = _mission(ros)
    assert res.reason, "no stated reason"
    assert res.elapsed_time <= 1e4
    bad_nodes = list(ros.route_answer.node_ids)
    # the malformed route was never flown: the manager went directly 1 -> 5
    assert list(res.final_route) != bad_nodes and list(res.final_route)[-1] == 5 and res.success, res.reason
    first = ros.mm.sm.log.routes[0]
    assert not first.valid and first.source == "planner" and "rejected" in first.reason and text in first.reason
    assert ros.route_calls >= 1


def test_malformed_path_answer_is_not_flown(ros):
    """M4: a plan_path answer with a NaN point is refused; the mission ends with a stated reason."""
    ros.route_answer = _route([1, 5], [15], [300.0 / SPEED])
    ros.bad_path = True
    res = _mission(ros)
    assert res.reason and not res.success and res.elapsed_time <= 1e4
    assert list(res.final_route) == [1] and "unreachable" in res.reason
    assert all(math.isnan(p.flight_time) for p in ros.mm.sm.log.paths)     # nothing flown


@pytest.fixture
def sim_time_mm(tmp_path):
    """A mission_manager under use_sim_time with no /clock publisher (vehicle_sim dead or not started)."""
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    gfile = write_small_graph(tmp_path)
    with Harness() as h:
        h.mm = h.add(MissionManagerNode(context=h.ctx, parameter_overrides=[NO_VEHICLE,
            Parameter("graph_file", value=str(gfile)), Parameter("use_sim_time", value=True),
            Parameter("clock_timeout", value=2.0), Parameter("route_timeout", value=30.0)]))
        h.action = ActionClient(h.client, ExecuteMission, "execute_mission")
        yield h


def _accepted_goal(h):
    assert h.spin_until(h.action.server_is_ready, 15.0)
    gh = h.wait_future(h.action.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=1e4)))
    assert gh.accepted
    return gh


def test_goal_without_a_clock_is_aborted_with_the_reason(sim_time_mm):
    """D5: no /clock under use_sim_time: the mission does not start on a clock reading 0 (it would
    be charged every simulated second before the first clock message); after clock_timeout it
    ends with a reason that names the clock, and the node keeps serving goals."""
    h = sim_time_mm
    res = h.wait_future(_accepted_goal(h).get_result_async(), 30.0).result
    assert not res.success and "/clock" in res.reason and "vehicle_sim" in res.reason, res.reason
    assert h.mm.sm.route_calls == 0
    assert h.wait_future(h.action.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=1e4))).accepted


def test_a_manager_stopped_while_waiting_for_the_clock_writes_no_report(tmp_path):
    """A goal accepted under use_sim_time and never started (no /clock yet) when the manager is
    stopped: no report of a mission that did not run (before, "stopped mid-mission in state
    IDLE" was written, and the in-progress save wrote the machine's previous log under the new
    mission's name)."""
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    gfile = write_small_graph(tmp_path)
    with Harness() as h:
        h.mm = h.add(MissionManagerNode(context=h.ctx, parameter_overrides=[NO_VEHICLE,
            Parameter("graph_file", value=str(gfile)), Parameter("use_sim_time", value=True),
            Parameter("clock_timeout", value=60.0), Parameter("report_dir", value=str(tmp_path / "rep"))]))
        h.action = ActionClient(h.client, ExecuteMission, "execute_mission")
        gh = _accepted_goal(h)
        assert h.spin_until(lambda: h.mm._waiting_goal is not None, 5.0)
        h.mm._closing = True                 # what destroy_node does on SIGINT / SIGTERM
        h.mm._done.set()
        assert h.mm._execute_idle.wait(5.0)
        assert h.wait_future(gh.get_result_async(), 10.0).status == 6     # GoalStatus.STATUS_ABORTED
        assert not list((tmp_path / "rep").glob("mission_*"))


def test_mission_clock_starts_at_the_first_clock_message(sim_time_mm):
    """D5: a goal accepted before the first /clock message starts when the clock runs: the mission
    start time is the first clock reading, not 0."""
    from rosgraph_msgs.msg import Clock
    from builtin_interfaces.msg import Time
    h = sim_time_mm
    gh = _accepted_goal(h)
    assert h.mm.sm.route_calls == 0            # waiting: no plan_route call on a clock reading 0
    clock = h.client.create_publisher(Clock, "/clock", 10)
    assert h.publish_and_wait(clock, Clock(clock=Time(sec=5000)), lambda: h.mm.sm.route_calls > 0, 10.0)
    assert h.mm.sm.t0 >= 5000.0
    h.wait_future(gh.cancel_goal_async())
    res = h.wait_future(gh.get_result_async(), 30.0).result
    assert not res.success and "cancelled" in res.reason
