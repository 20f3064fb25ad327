"""System tests of the mission: the main job's node graph as OS processes (route_planner,
path_planner, sonar_sim, vehicle_sim, obstacle_estimator, mission_manager) with simulated sonar,
each test on its own ROS_DOMAIN_ID. Everything is asserted from what crosses the ROS graph
(topics, the action, the plan_route service traffic seen through ROS 2 service introspection),
never from the manager's own log.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from service_msgs.msg import ServiceEventInfo
from std_msgs.msg import Float64

from auv_interfaces.action import ExecuteMission
from auv_interfaces.msg import MissionStatus, ReplanFlag, Route
from auv_interfaces.srv import PlanRoute
from auv_mission_manager.bringup import Bringup, wait_manager_sees, wait_sensing
from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph
from auv_mission_manager.mission_sim import default_graph_file, mission_node_specs
from auv_route_planner.core.planner import fastest_route

pytestmark = pytest.mark.system

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIME_SCALE = 200.0


@dataclass
class Observed:
    """Everything the probe saw, in arrival order (index = arrival sequence number)."""

    seq: int = 0
    statuses: list = field(default_factory=list)       # (seq, MissionStatus)
    flags: list = field(default_factory=list)          # (seq, ReplanFlag)
    routes: list = field(default_factory=list)         # (seq, Route)
    route_requests: list = field(default_factory=list)  # (seq, PlanRoute.Request), as the server got them
    route_answers: list = field(default_factory=list)   # (seq, PlanRoute.Response), as the server sent them

    def add(self, bucket: list, msg) -> None:
        self.seq += 1
        bucket.append((self.seq, msg))


class MissionGraph:
    """The main job's node graph for one test, plus the probe's subscriptions and action client."""

    def __init__(self, probe, domain_id: int, log_dir: Path, obstacles_per_leg=None, overrides=None):
        self.node = probe
        self.scenario = DEFAULT_SCENARIO
        if obstacles_per_leg is not None:
            self.scenario = replace(self.scenario, obstacles_per_leg=obstacles_per_leg,
                                    obstacle_leg_probability=1.0)
        self.graph_file = default_graph_file()
        self.graph = load_mission_graph(self.scenario, self.graph_file)
        start = self.graph.positions[self.graph.node_index(self.scenario.start_id)]
        specs = mission_node_specs(self.scenario, self.graph_file, log_dir / "report", TIME_SCALE,
                                   self.scenario.seed, start,
                                   overrides={"route_planner": {"service_introspection": "contents"},
                                              **(overrides or {})})
        self.bringup = Bringup(specs, domain_id=domain_id, log_dir=log_dir)
        self.seen = Observed()
        probe.create_subscription(MissionStatus, "/mission/status",
                                  lambda m: self.seen.add(self.seen.statuses, m), LATCHED)
        probe.create_subscription(ReplanFlag, "/mission/replan_flag",
                                  lambda m: self.seen.add(self.seen.flags, m), LATCHED)
        probe.create_subscription(Route, "/route", lambda m: self.seen.add(self.seen.routes, m), LATCHED)
        events_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.event_sub = probe.create_subscription(PlanRoute.Event, "/plan_route/_service_event",
                                                   self._on_event, events_qos)
        self.budget_pub = probe.create_publisher(Float64, "/mission/set_budget", LATCHED)
        self.client = ActionClient(probe, ExecuteMission, "/execute_mission")

    def _on_event(self, event) -> None:
        if event.info.event_type == ServiceEventInfo.REQUEST_RECEIVED and event.request:
            self.seen.add(self.seen.route_requests, event.request[0])
        elif event.info.event_type == ServiceEventInfo.RESPONSE_SENT and event.response:
            self.seen.add(self.seen.route_answers, event.response[0])

    def __enter__(self) -> "MissionGraph":
        self.bringup.__enter__()
        self.bringup.wait_ready(self.node, services=["/plan_route", "/plan_path"],
                                topics=["/clock", "/odom", "/plan_route/_service_event"], timeout=30.0)
        assert self.client.wait_for_server(timeout_sec=20.0), "execute_mission action server not available"
        wait_manager_sees(self.node, 20.0, self.bringup.check_alive)
        wait_sensing(self.node, 30.0, self.bringup.check_alive)
        # service events are volatile: see the first request only once the subscription matched
        self.spin_until(lambda: self.event_sub.get_publisher_count() > 0, 20.0,
                        "the plan_route service-event subscription to match")
        return self

    def __exit__(self, *exc) -> None:
        self.client.destroy()
        self.bringup.__exit__(*exc)

    def spin_until(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            self.bringup.check_alive()
            assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def send_goal(self, budget: float | None = None):
        goal = ExecuteMission.Goal(start_id=self.scenario.start_id, target_id=self.scenario.target_id,
                                   budget=float(budget if budget is not None else self.scenario.budget))
        future = self.client.send_goal_async(goal)
        self.spin_until(future.done, 20.0, "the goal to be answered")
        handle = future.result()
        assert handle.accepted, "mission goal rejected"
        return handle.get_result_async()

    def mission_timeout(self, budget: float) -> float:
        return 60.0 + 2.0 * budget / TIME_SCALE

    def edge_id(self, u: int, v: int) -> int:
        g = self.graph
        iu, iv = g.node_index(u), g.node_index(v)
        for k in range(len(g.edge_ids)):
            if int(g.edge_src[k]) == iu and int(g.edge_dst[k]) == iv:
                return int(g.edge_ids[k])
        raise KeyError(f"no edge {u}->{v}")


def _route_time_of(mg: "MissionGraph", node_ids: tuple) -> float:
    """The time of an adopted route: the planner's route_time when the route came from
    plan_route (its answer, seen in the service events), else (the manager's own direct way to
    the destination, its on-time-termination divert, timed as transit: a task on it is added on
    arrival only when it fits) the transit time of its edges."""
    times = [a.route.route_time for _, a in mg.seen.route_answers if tuple(a.route.node_ids) == node_ids]
    if times:
        return times[-1]
    g = mg.graph
    return sum(float(g.length[g.edge_index(mg.edge_id(u, v))]) / mg.scenario.speed
               for u, v in zip(node_ids, node_ids[1:]))


def test_default_mission_completes_and_never_flies_an_over_budget_route(probe, ros_domain, log_dir):
    """(a) the default mission ends at the destination within the budget; (c) every route the
    manager adopts fits the remaining time at the moment it adopts it."""
    with MissionGraph(probe, ros_domain, log_dir) as mg:
        budget = mg.scenario.budget
        result_future = mg.send_goal()
        mg.spin_until(result_future.done, mg.mission_timeout(budget), "the mission result")
        result = result_future.result().result
        assert result.success, result.reason
        mg.spin_until(lambda: any(st.state == MissionStatus.STATE_DONE for _, st in mg.seen.statuses),
                      10.0, "the DONE status")

    assert list(result.final_route)[0] == mg.scenario.start_id
    assert list(result.final_route)[-1] == mg.scenario.target_id
    assert 0.0 < result.elapsed_time <= budget
    assert result.remaining_time == pytest.approx(budget - result.elapsed_time, abs=1e-6)
    assert len(result.final_route) >= 3 and result.priority_collected > 0

    adopted = {}
    for _, st in mg.seen.statuses:
        route = tuple(st.route)
        if st.state == MissionStatus.STATE_FOLLOWING and len(route) >= 2 and route not in adopted:
            adopted[route] = st.remaining_time
    assert adopted, "no route was ever followed"
    for route, remaining in adopted.items():
        needed = _route_time_of(mg, route)
        assert needed <= remaining + 1e-6, f"route {route} adopted with {remaining:.1f} s left but needs {needed:.1f} s"
    # only the routes flown are published on /route (sonar_sim places obstacles on their legs):
    # the manager's plan_route calls are queries, and it publishes each route it adopts
    assert mg.seen.route_answers and mg.seen.routes
    assert all(r.query_only for _, r in mg.seen.route_requests)
    published = {tuple(r.node_ids) for _, r in mg.seen.routes}
    reported = {tuple(st.route) for _, st in mg.seen.statuses}
    assert published <= reported, f"published but never the manager's route: {published - reported}"
    # the vehicle's track beside the Table 2 log (a MOOS-IvP user missed an alog): a row every
    # track_period (2 s) of mission time from the start waypoint to the destination
    import csv
    with open(log_dir / "report" / "mission_001_track.csv", newline="") as f:
        track = list(csv.DictReader(f))
    # (at 200x a row is 10 ms of wall time: on a loaded 2-core machine the odometry comes with
    # gaps, and a row needs one; CI on 2026-12-17 had 4522 rows of 5194 slots, the widest gap
    # 28.7 s, the median 2.00 s)
    elapsed = [float(r["elapsed"]) for r in track]
    gaps = np.diff(elapsed)
    assert len(track) >= 0.75 * result.elapsed_time / 2.0, (len(track), result.elapsed_time)
    assert np.median(gaps) == pytest.approx(2.0, abs=0.2) and gaps.max() < 120.0, (np.median(gaps), gaps.max())
    assert elapsed == sorted(elapsed) and elapsed[-1] <= result.elapsed_time + 1e-3     # written to 1 ms
    assert int(track[0]["waypoint"]) == mg.scenario.start_id
    end = mg.graph.positions[mg.graph.node_index(mg.scenario.target_id)]
    last = np.array([float(track[-1][k]) for k in ("x", "y", "z")])
    # (a hold-guard retreat during the task there, with no time to fly back, ends the mission
    # where it left the vehicle, and the reason says how far and why: "... ended 100 m from it; no time ...")
    import re
    off = re.search(r"retreat during the task there ended (\d+) m from it; no time", result.reason)
    allowed = 3.0 * mg.scenario.speed * 2.0 + 10.0 + (float(off.group(1)) if off else 0.0)
    assert np.linalg.norm(last - end) < allowed, (last, end, result.reason)
    # its velocity is in map NED (the odometry's twist is in base_link, REP 105): between rows
    # 2 s apart while flying, the positions moved along it
    pos = np.array([[float(r[k]) for k in ("x", "y", "z")] for r in track])
    vel = np.array([[float(r[k]) for k in ("vx", "vy", "vz")] for r in track])
    step = np.diff(pos, axis=0) / gaps[:, None]
    flying = (np.abs(gaps - 2.0) < 0.05) & (np.linalg.norm(vel[:-1], axis=1) > 0.5 * mg.scenario.speed)
    cos = np.sum(step[flying] * vel[:-1][flying], axis=1) / (
        np.linalg.norm(step[flying], axis=1) * np.linalg.norm(vel[:-1][flying], axis=1) + 1e-12)
    assert flying.sum() > 100 and np.median(cos) > 0.99, (flying.sum(), np.median(cos))


def test_overrun_raises_the_flag_and_the_next_call_replans_from_the_current_waypoint(probe, ros_domain, log_dir):
    """(b) an obstacle field on every leg makes a leg overrun; the replan flag is raised and the
    manager's next action is a plan_route call from the waypoint where the flag was raised, with
    at most the remaining time, excluding every edge flown so far."""
    with MissionGraph(probe, ros_domain, log_dir, obstacles_per_leg=(8, 10)) as mg:
        mg.send_goal()
        mg.spin_until(lambda: any(f.replan for _, f in mg.seen.flags), mg.mission_timeout(mg.scenario.budget),
                      "a replan flag")
        flag_seq, flag = next((s, f) for s, f in mg.seen.flags if f.replan)
        mg.spin_until(lambda: any(s > flag_seq for s, _ in mg.seen.route_requests), 30.0,
                      "the plan_route call after the flag")
        # the status that reports the arrival at the flag's waypoint lists the waypoints flown so far
        def arrival_status():
            return next((list(st.visited) for _, st in mg.seen.statuses
                         if st.visited and st.visited[-1] == flag.at_node_id), None)
        mg.spin_until(lambda: arrival_status() is not None, 20.0, "the status of the arrival")
        visited = arrival_status()

    requests_before = [r for s, r in mg.seen.route_requests if s < flag_seq]
    assert requests_before, "the initial route request was not observed"
    next_seq, request = next((s, r) for s, r in mg.seen.route_requests if s > flag_seq)
    # the next call is the route call: no new route was published in between (no other planning)
    assert not [s for s, _ in mg.seen.routes if flag_seq < s < next_seq]
    assert request.start_id == flag.at_node_id == visited[-1]
    assert request.target_id == mg.scenario.target_id
    # the remaining time, less the manager's detour reserve (a share of it, capped at one half)
    assert 0.5 * flag.remaining_time <= request.available_time <= flag.remaining_time + 1e-6
    flown = {mg.edge_id(u, v) for u, v in zip(visited, visited[1:])}
    assert flown and flown <= set(request.excluded_edge_ids), (
        f"flown edges {sorted(flown)} not all excluded: {sorted(request.excluded_edge_ids)}")
    assert flag.edge_id in flown


def test_budget_cut_mid_mission_ends_by_direct_return_or_stated_failure(probe, ros_domain, log_dir):
    """(d) cutting the budget mid-mission never ends in a silent overrun. The vehicle publishes
    its odometry best effort here, as a navigation driver with SensorDataQoS does: the stack's
    odom subscriptions were reliable and never matched such a driver."""
    with MissionGraph(probe, ros_domain, log_dir, overrides={"vehicle_sim": {"odom_best_effort": True}}) as mg:
        pubs = probe.get_publishers_info_by_topic("/odom")
        assert [p.qos_profile.reliability for p in pubs] == [ReliabilityPolicy.BEST_EFFORT], pubs
        result_future = mg.send_goal()
        # wait until the first leg is flown, then cut the budget to what a direct return needs
        mg.spin_until(lambda: any(len(st.visited) >= 2 for _, st in mg.seen.statuses),
                      mg.mission_timeout(mg.scenario.budget), "the first leg")
        status = next(st for _, st in reversed(mg.seen.statuses) if len(st.visited) >= 2)
        here = status.visited[-1]
        fastest = fastest_route(mg.graph, here, mg.scenario.target_id, speed=mg.scenario.speed).time
        assert math.isfinite(fastest)
        new_budget = status.elapsed_time + 1.3 * fastest + 300.0
        mg.budget_pub.publish(Float64(data=new_budget))
        mg.spin_until(result_future.done, mg.mission_timeout(new_budget), "the mission result")
        result = result_future.result().result

    assert result.elapsed_time <= new_budget + 1e-6, (
        f"overran the cut budget: {result.elapsed_time:.1f} s > {new_budget:.1f} s ({result.reason})")
    if result.success:
        assert list(result.final_route)[-1] == mg.scenario.target_id
    else:
        assert result.reason, "a failed mission must state its reason"
