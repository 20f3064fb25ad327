"""In-process test of the node's "vehicle stopped short of the leg goal" recovery. Domain 42.

The fake vehicle holds at the start with zero speed for a while after each new leg path (the
vehicle waits while the manager plans), then moves to the middle of the leg and stops there.
The manager must not count the initial hold as "stopped", must never publish a path that the
path planner did not plan (no unchecked straight line), and must ask plan_path from the stop
position to the leg goal; the vehicle then flies that planned path to the goal. In the "detour"
mode the route is 1-2-5 and the path from the stop to WP 2 is a long detour that leaves no time
to get home through WP 2: the manager must stop the vehicle and go directly home from the stop.
"""
import os
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from auv_interfaces.action import ExecuteMission  # noqa: E402
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from node_harness import spinning, wait  # noqa: E402
from auv_interfaces.srv import PlanPath, PlanRoute  # noqa: E402
from auv_route_planner.core.graph import WaypointGraph, write_geojson  # noqa: E402

DOMAIN = 42
SPEED = 50.0
HOLD = 1.0          # [s] zero-speed hold after a new leg path, longer than stop_time
STOP_TIME = 0.3     # [s] the node's stop detection time


DETOUR = 100.0      # [s] flight of the recovery path to WP 2 in the "detour" mode


def graph(detour: bool = False):
    if detour:
        pos = {1: (0, 0, 10), 2: (300, 0, 10), 5: (300, 300, 10)}
        return WaypointGraph.build([1, 2, 5], [pos[1], pos[2], pos[5]], [12, 25, 15], [1, 2, 1], [2, 5, 5],
                                   [0.0] * 3, [0.0] * 3, [False] * 3)
    pos = {1: (0, 0, 10), 5: (300, 0, 10)}
    return WaypointGraph.build([1, 5], [pos[1], pos[5]], [15], [1], [5], [0.0], [0.0], [False])


@pytest.fixture
def ros(tmp_path, request):
    mode = getattr(request, "param", "plain")
    hold_first = mode == "hold_first"       # answer the first recovery with a hold
    detour = mode == "detour"
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN)
    rclpy.init(domain_id=DOMAIN)
    g = graph(detour)
    gfile = tmp_path / "g.geojson"
    write_geojson(g, gfile)
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    mm = MissionManagerNode(parameter_overrides=[
        Parameter("graph_file", value=str(gfile)), Parameter("speed", value=SPEED),
        Parameter("arrival_radius", value=1.0), Parameter("divert_margin", value=0.0),
        Parameter("route_reserve", value=0.0), Parameter("stop_time", value=STOP_TIME),
        Parameter("leg_timeout_abs", value=60.0)])
    h = rclpy.create_node("stop_helper")
    rec = {"path_reqs": [], "planned_starts": [], "local_paths": []}
    odom_pub = h.create_publisher(Odometry, "odom", 10)
    lock = threading.Lock()
    veh = {"pos": np.array([0.0, 0.0, 10.0]), "speed": 0.0, "phase": "idle", "t": 0.0, "goal": None}

    def plan_route(req, resp):
        r = resp.route
        if detour:
            r.node_ids, r.edge_ids, r.leg_times = [1, 2, 5], [12, 25], [300.0 / SPEED] * 2
        else:
            r.node_ids, r.edge_ids, r.leg_times = [int(req.start_id), 5], [15], [300.0 / SPEED]
        r.route_time, r.available_time, r.valid = float(sum(r.leg_times)), req.available_time, True
        resp.planning_time = 0.001
        return resp

    def plan_path(req, resp):
        a = np.array([req.start.x, req.start.y, req.start.z])
        b = np.array([req.goal.x, req.goal.y, req.goal.z])
        with lock:
            rec["path_reqs"].append((a, b))
            rec["planned_starts"].append(a)
            first_recovery = len(_recoveries(rec)) == 1
        if hold_first and first_recovery:
            b = a + np.array([3.0, 0.0, 0.0])   # held short of the goal (path planner hold_short_wait)
        L = float(np.linalg.norm(b - a))
        ft = DETOUR if detour and first_recovery and np.allclose(b, [300, 0, 10]) else L / SPEED
        from auv_mission_manager.conversions import path_msg
        from auv_mission_manager.core.state_machine import PathInfo
        resp.path = path_msg(PathInfo(np.stack([a, b]), np.array([0.0, ft]), ft, L), 0.0)
        resp.valid, resp.flight_time, resp.length = True, ft, L
        return resp

    def on_path(msg):
        with lock:
            rec["last_path_poses"] = len(msg.poses)
        if len(msg.poses) < 2:
            return
        s, e = msg.poses[0].pose.position, msg.poses[-1].pose.position
        start, end = np.array([s.x, s.y, s.z]), np.array([e.x, e.y, e.z])
        with lock:
            rec["local_paths"].append(start)
            recovery = float(np.linalg.norm(start - np.array([0.0, 0.0, 10.0]))) > 1.0
            short = float(np.linalg.norm(end - start)) < 10.0   # flown between two odom samples: never seen moving
            phase = ("stuck" if short else "recover") if recovery else "hold"
            veh.update(phase=phase, t=time.monotonic(), goal=end)
            if recovery and short:
                veh["pos"] = end

    def step():
        with lock:
            now = time.monotonic()
            if veh["phase"] == "hold":
                veh["speed"] = 0.0
                if now - veh["t"] > HOLD:
                    veh.update(phase="move", t=now)
            elif veh["phase"] == "move":        # moves to the middle of the leg, then stops there
                veh["pos"], veh["speed"] = np.array([150.0, 0.0, 10.0]), SPEED
                veh["phase"] = "stuck"
            elif veh["phase"] == "stuck":
                veh["speed"] = 0.0
            elif veh["phase"] == "recover":
                veh["pos"], veh["speed"] = veh["goal"], SPEED
            o = Odometry()
            o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = map(float, veh["pos"])
            o.twist.twist.linear.x = float(veh["speed"])
        odom_pub.publish(o)

    h.create_service(PlanRoute, "plan_route", plan_route)
    h.create_service(PlanPath, "plan_path", plan_path)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    h.create_subscription(Path, "local_path", on_path, latched)
    h.create_timer(0.05, step)
    client = ActionClient(h, ExecuteMission, "execute_mission")
    with spinning(mm, h):
        yield {"client": client, "rec": rec, "mm": mm, "lock": lock}


def _recoveries(rec) -> list:
    """The plan_path requests that do not start at WP 1: the stop recoveries."""
    return [r for r in rec["path_reqs"] if not np.allclose(r[0], [0, 0, 10])]


def _fly_mission(ros, timeout: float, budget: float = 1000.0):
    """Send the mission 1 -> 5 and return its result, asserting it succeeded."""
    assert ros["client"].wait_for_server(timeout_sec=10.0)
    gh = wait(ros["client"].send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=budget)), 10.0)
    assert gh.accepted
    res = wait(gh.get_result_async(), timeout).result
    assert res.success, res.reason
    return res


def test_stop_short_asks_plan_path_from_the_stop_position_never_a_straight_line(ros):
    res = _fly_mission(ros, 60.0)
    with ros["lock"]:
        reqs = list(ros["rec"]["path_reqs"])
        planned = list(ros["rec"]["planned_starts"])
        flown = list(ros["rec"]["local_paths"])
    # the first request is the leg from WP 1; the hold after it did not count as "stopped"
    assert np.allclose(reqs[0][0], [0, 0, 10])
    # exactly one recovery request, from where the vehicle stopped, to the leg goal
    recov = _recoveries({"path_reqs": reqs})
    assert len(recov) == 1
    assert np.allclose(recov[0][0], [150, 0, 10]) and np.allclose(recov[0][1], [300, 0, 10])
    # every path the vehicle got was planned by plan_path (no unchecked straight line)
    assert len(flown) == 2
    for start in flown:
        assert any(np.allclose(start, p) for p in planned)
    assert ros["mm"].stop_recoveries == 1
    assert list(res.final_route) == [1, 5]
    # the mission over, the latched local_path is no path (a follower starting now holds where it
    # is; it flew the mission's last leg)
    wait_until = time.monotonic() + 5.0
    while ros["rec"].get("last_path_poses") != 0 and time.monotonic() < wait_until:
        time.sleep(0.02)
    assert ros["rec"].get("last_path_poses") == 0


@pytest.mark.parametrize("ros", ["hold_first"], indirect=True)
def test_a_path_that_holds_where_the_vehicle_is_is_asked_again(ros):
    """The first recovery answer holds the vehicle 3 m on (the goal is inside a keep-out that is
    passing); the vehicle is there by the next odometry, never seen moving. The manager still asks
    again once the path's flight time and stop_time are over, instead of waiting for the leg
    timeout, from where the vehicle holds, and the second answer flies."""
    _fly_mission(ros, 30.0)
    with ros["lock"]:
        recov = _recoveries(ros["rec"])
    assert len(recov) == 2
    assert np.allclose(recov[0][0], [150, 0, 10]) and np.allclose(recov[1][0], [153, 0, 10])
    assert ros["mm"].stop_recoveries == 2


@pytest.mark.parametrize("ros", ["detour"], indirect=True)
def test_a_recovery_detour_that_leaves_no_time_home_through_its_goal_goes_directly_home(ros):
    """``midleg_divert`` through the node: the vehicle stops at (150, 0) on leg 1-2 about 1.5 s
    into a 30 s mission; the path from there to WP 2 takes 100 s, which with the way on from WP 2
    no longer fits. The manager holds the vehicle where it is, asks plan_path from there straight
    to the destination (not through WP 2), and the mission ends at WP 5 within the budget."""
    res = _fly_mission(ros, 30.0, budget=30.0)
    with ros["lock"]:
        reqs = list(ros["rec"]["path_reqs"])
        flown = list(ros["rec"]["local_paths"])
    recov = _recoveries({"path_reqs": reqs})
    assert len(recov) == 2
    assert np.allclose(recov[0][0], [150, 0, 10]) and np.allclose(recov[0][1], [300, 0, 10])
    assert np.allclose(recov[1][0], [150, 0, 10]) and np.allclose(recov[1][1], [300, 300, 10])
    assert ros["mm"].sm.midleg_diverts == 1 and ros["mm"].sm.visited_edges == [12, 25]
    # after the hold where the vehicle stopped (a one-pose path), the only path flown goes to WP 5
    assert len(flown) == 2 and np.allclose(flown[-1], [150, 0, 10])
    assert list(res.final_route) == [1, 2, 5] and list(res.cut_short) == [2] and res.remaining_time > 0
