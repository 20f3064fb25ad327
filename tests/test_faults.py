"""Fault tests (issue 7 item 2): the main job's real node graph as OS processes, with nodes
killed (SIGKILL = crash, SIGTERM = clean stop) and restarted mid-mission through
``Bringup.kill`` / ``Bringup.restart``. No node of ours is mocked; a "late answer" is a real
route planner restarted with a solver time limit longer than the manager's service timeout.

Two missions cover the five faults (to keep the file's wall time down):
- mission R: (a) route_planner SIGKILLed mid-mission, then restarted; (e) route_planner
  restarted (SIGTERM) with a 25 s solver time limit against the manager's 6 s timeout.
- mission P: (b) path_planner SIGKILLed mid-mission, then restarted; (c) sonar_sim silent
  (SIGTERM) for a while, then restarted; (d) obstacle_estimator SIGKILLed and restarted.
Each ends with the mission at the destination or a stated failure within the budget, and the
result, the status stream and the Table 2 log (mission_manager's report JSON) account for every
call: nothing of the mission state is lost across the faults.
"""
from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from service_msgs.msg import ServiceEventInfo

from auv_interfaces.action import ExecuteMission
from auv_interfaces.msg import MissionStatus, ObstacleTracks, PathReport
from auv_interfaces.srv import PlanRoute
from auv_mission_manager.bringup import Bringup, wait_manager_sees, wait_sensing
from auv_mission_manager.core.log import MissionLog
from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph
from auv_mission_manager.mission_sim import default_graph_file, mission_node_specs
from auv_path_planner.conversions import tracks_to_field

pytestmark = [pytest.mark.system, pytest.mark.timeout(600)]

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
TIME_SCALE = 200.0
FAST_ROUTES = {"population": 60, "iterations": 80, "time_limit": 3.0}   # quick answers (loaded machine)


@dataclass
class Seen:
    seq: int = 0
    statuses: list = field(default_factory=list)      # (seq, wall, MissionStatus)
    requests: list = field(default_factory=list)      # (seq, wall) plan_route REQUEST_RECEIVED
    responses: list = field(default_factory=list)     # (seq, wall) plan_route RESPONSE_SENT
    reports: list = field(default_factory=list)       # (seq, wall, PathReport)
    tracks: list = field(default_factory=list)        # (seq, wall, ObstacleTracks)

    def add(self, bucket, *item):
        self.seq += 1
        bucket.append((self.seq, time.monotonic(), *item))


class FaultGraph:
    """The main job's node graph plus a probe that records what crosses it."""

    def __init__(self, probe, domain_id: int, log_dir: Path, scenario, overrides: dict):
        self.node = probe
        self.sc = scenario
        gfile = default_graph_file()
        self.graph = load_mission_graph(scenario, gfile)
        start = self.graph.positions[self.graph.node_index(scenario.start_id)]
        self.report_dir = log_dir / "report"
        ov = {"route_planner": {"service_introspection": "contents", **FAST_ROUTES}}
        for k, v in overrides.items():
            ov[k] = {**ov.get(k, {}), **v}
        specs = mission_node_specs(scenario, gfile, self.report_dir, TIME_SCALE, scenario.seed, start, overrides=ov)
        self.b = Bringup(specs, domain_id=domain_id, log_dir=log_dir)
        self.seen = Seen()
        s = self.seen
        probe.create_subscription(MissionStatus, "/mission/status", lambda m: s.add(s.statuses, m), LATCHED)
        probe.create_subscription(PathReport, "/path_report", lambda m: s.add(s.reports, m), RELIABLE)
        probe.create_subscription(ObstacleTracks, "/obstacles/tracks", lambda m: s.add(s.tracks, m), RELIABLE)
        ev_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.event_sub = probe.create_subscription(PlanRoute.Event, "/plan_route/_service_event", self._on_event, ev_qos)
        self.client = ActionClient(probe, ExecuteMission, "/execute_mission")

    def _on_event(self, ev) -> None:
        if ev.info.event_type == ServiceEventInfo.REQUEST_RECEIVED:
            self.seen.add(self.seen.requests)
        elif ev.info.event_type == ServiceEventInfo.RESPONSE_SENT:
            self.seen.add(self.seen.responses)

    def __enter__(self):
        self.b.__enter__()
        self.b.wait_ready(self.node, services=["/plan_route", "/plan_path"],
                          topics=["/clock", "/odom", "/plan_route/_service_event"], timeout=60.0)
        assert self.client.wait_for_server(timeout_sec=30.0)
        wait_manager_sees(self.node, 30.0, self.b.check_alive)
        wait_sensing(self.node, 30.0, self.b.check_alive)
        self.until(lambda: self.event_sub.get_publisher_count() > 0, 30.0, "service events matched")
        return self

    def __exit__(self, *exc):
        self.client.destroy()
        self.b.__exit__(*exc)

    def until(self, pred, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while not pred():
            self.b.check_alive()
            assert time.monotonic() < deadline, f"timed out after {timeout:.0f} s waiting for {what}"
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.b.check_alive()
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def send_goal(self):
        g = ExecuteMission.Goal(start_id=self.sc.start_id, target_id=self.sc.target_id, budget=float(self.sc.budget))
        f = self.client.send_goal_async(g)
        self.until(f.done, 30.0, "the goal answer")
        assert f.result().accepted
        return f.result().get_result_async()

    def last(self):
        return self.seen.statuses[-1][2] if self.seen.statuses else None

    def status_after(self, seq: int, pred):
        return next((st for s, _, st in self.seen.statuses if s > seq and pred(st)), None)

    def finish(self, result_future):
        self.until(result_future.done, 120.0 + 4.0 * self.sc.budget / TIME_SCALE, "the mission result")
        res = result_future.result().result
        f = self.report_dir / "mission_001.json"
        self.until(f.is_file, 20.0, "the Table 2 report")
        self.until(lambda: self.last() is not None and self.last().state in
                   (MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED), 20.0, "the terminal status")
        return res, MissionLog.from_json(f)


def check_end(fg: FaultGraph, res, log: MissionLog) -> None:
    """Ends at the destination within the budget or with a stated failure; nothing lost.

    Never a silent overrun: a success is within the budget; past the budget only a FAILED mission
    whose reason says the budget ran out, ended within one supervision tick of the manager
    (tick_period 0.05 s wall = 10 s of mission time at 200x). Under these faults, with obstacles
    on every leg, a leg can fly 2x its expected time and the last direct leg can run out (2 of 5
    runs on 2026-12-13): a planning gap reported in docs/study_history.md, not hidden here."""
    budget = fg.sc.budget
    if res.elapsed_time > budget + 1e-6:
        assert not res.success and "budget exhausted" in res.reason \
            and res.elapsed_time <= budget + 0.05 * TIME_SCALE, \
            f"over budget: {res.elapsed_time:.1f} s ({res.reason})"
    assert res.remaining_time == pytest.approx(budget - res.elapsed_time, abs=1e-6)
    if res.success:
        assert list(res.final_route)[-1] == fg.sc.target_id
    else:
        assert res.reason, "a failed mission must state its reason"
    # the status stream never lost state: visited only grows by appending, counters never drop
    prev_visited, prev = [], (0, 0, 0)
    for _, _, st in fg.seen.statuses:
        if st.state == MissionStatus.STATE_IDLE:
            continue
        v = list(st.visited)
        assert v[:len(prev_visited)] == prev_visited, f"visited list rewritten: {prev_visited} -> {v}"
        cnt = (st.route_calls, st.path_calls, st.replans)
        assert all(a >= b for a, b in zip(cnt, prev)), f"counters went back: {prev} -> {cnt}"
        prev_visited, prev = v, cnt
    assert list(res.final_route) == prev_visited
    assert (res.route_calls, res.path_calls, res.replans) == prev
    # Table 2 accounts for every plan_route call (answered, failed or timed out): one row each
    planner_rows = [r for r in log.routes if r.source == "planner"]
    assert len(planner_rows) == res.route_calls or (not res.success and len(planner_rows) == res.route_calls - 1), (
        f"{len(planner_rows)} planner rows for {res.route_calls} route calls")
    # and every flown leg has its path row with the flight time; executed routes fit the budget
    flown = [p for p in log.paths if np.isfinite(p.flight_time)]
    assert len(flown) >= len(res.final_route) - 1
    for r in log.routes:
        if r.valid:
            assert r.route_time <= budget - r.mission_time + 1e-6, f"route row {r.call_no} over the remaining time"


def test_route_planner_killed_restarted_and_late(probe, ros_domain, log_dir):
    """(a) route_planner SIGKILLed: the manager notices by timeout and keeps flying its route; a
    restarted planner is asked again and answers. (e) a restarted planner
    that answers after the manager's timeout: the late answer is dropped, nothing double-counted."""
    # static obstacles only: fewer blocked legs (a moving obstacle that drifts over the next
    # waypoint blocks that leg; CI, session 16: "edge 14-38 blocked: goal inside the keep-out of
    # obstacle id 312" while the planner restarted slow). A blocked leg at the waypoint of the
    # slow planner's call ends in a direct route home instead of the kept route: both are checked
    sc = replace(DEFAULT_SCENARIO, seed=3, obstacle_kinds=("static",))
    # a route call at every waypoint; routes planned 4000 s short of the remaining time, so an
    # early overrun leaves the current route fitting (the "keep flying" branch is reached whatever
    # route the planner's seed gives and whatever path-call delays the load adds; without the
    # reserve a tight route makes it divert instead)
    mm = {"replan_rel_tol": 0.0, "replan_abs_tol": 0.0, "route_reserve": 4000.0,
          "route_timeout": 6.0, "service_retries": 2, "reclaim_slack": 0.0}
    # two retries: a call made while the planner restarts reaches the new one by a retry (CI,
    # session 17: the call at a waypoint whose next leg was blocked went out during the restart,
    # timed out, the vehicle went directly home, and no request reached the slow planner)
    # no chart (obstacles/known): an obstacle over the next waypoint blocks the next leg, and with
    # the planner dead the manager then (rightly) goes directly home, so no route call comes
    # after the restart. Seen once (2026-12-14, "goal inside the keep-out of obstacle id 3" at
    # the first path of leg 29-36); a charted obstacle is known from the start, a sonar track
    # only once seen, so the chart makes that more likely at the first path of a leg.
    with FaultGraph(probe, ros_domain, log_dir, sc, {"mission_manager": mm,
                                                     "sonar_sim": {"publish_known": False}}) as fg:
        result = fg.send_goal()
        fg.until(lambda: fg.last() and len(fg.last().visited) >= 2, 300.0, "the first leg")
        # (a) crash the route planner
        assert fg.b.kill("route_planner", signal.SIGKILL) == -signal.SIGKILL
        k_seq = fg.seen.seq
        fg.until(lambda: fg.status_after(k_seq, lambda st: "timed out after" in st.message), 240.0,
                 "the manager to notice the dead route planner")
        n_seq, noticed = next((s, st) for s, _, st in fg.seen.statuses
                              if s > k_seq and "timed out after" in st.message)
        # while it retried, the status said so (it used to show the last decision until the end)
        retry = fg.status_after(k_seq, lambda st: "plan_route timed out" in st.message and "retry 1 of" in st.message)
        assert retry is not None, [st.message for _, _, st in fg.seen.statuses[-30:]]
        assert noticed.state not in (MissionStatus.STATE_FAILED, MissionStatus.STATE_ABORTED), noticed.message
        # early in the mission the route still fits (routes 4000 s short of the remaining time)
        assert "keep flying" in noticed.message, noticed.message
        # restarted at once: the kept route's next leg can be blocked here (an obstacle over its
        # goal), and then the manager asks plan_route again at once; that call must reach a live
        # planner, else the vehicle (rightly) goes directly home and the mission ends with no
        # route call left for the restarted planner (2 of 3 runs on 2026-12-17, when the restart
        # waited for the next leg to be flown: "edge 1957 (29-36) blocked" both times)
        fg.b.restart("route_planner")
        r_seq = fg.seen.seq
        # the mission went on without the planner: the kept route's next leg was planned
        here, route = noticed.visited[-1], list(noticed.route)
        nxt = route[route.index(here) + 1]
        legs = {int(fg.graph.edge_ids[k]) for k in fg.graph.edges_between(here, nxt)}
        fg.until(lambda: any(s > n_seq and r.edge_id in legs for s, _, r in fg.seen.reports), 120.0,
                 f"a path for the kept route's leg {here}-{nxt}")

        def new_route(st):   # a route planned from the current waypoint (not the kept one)
            return len(st.visited) > 1 and len(st.route) > 1 and st.route[0] == st.visited[-1]
        fg.until(lambda: fg.status_after(r_seq, new_route), 240.0, "a route of the restarted planner in use")
        # its request event may come after the manager's status: the probe matches the restarted
        # planner's event publisher only after discovery (transient local: then it gets the history).
        # Asserting at once failed CI once (session 13: "the restarted planner got no request")
        fg.until(lambda: any(s > r_seq for s, _ in fg.seen.requests), 60.0,
                 "the restarted planner's plan_route request event")
        # (e) restart it slow (clean stop, SIGTERM): its answers come after the manager's timeout
        assert fg.b.restart("route_planner", params={"population": 400, "iterations": 100000,
                                                      "time_limit": 25.0}, sig=signal.SIGTERM)
        e_seq = fg.seen.seq
        # the timeout is seen from the service traffic: the status message that says "timed out"
        # is overwritten at once when the manager goes on with a divert (a blocked edge at the
        # waypoint: a run failed waiting for that message, while Table 2 shows the timeout)
        fg.until(lambda: any(s > e_seq for s, _ in fg.seen.requests), 240.0, "a request to the slow planner")
        t_out = next(w for s, w in fg.seen.requests if s > e_seq) + mm["route_timeout"]   # wall clock
        fg.until(lambda: any(w > t_out + 1.0 for _, w, _ in fg.seen.statuses), 60.0, "a status after the timeout")
        late = next(st for _, w, st in fg.seen.statuses if w > t_out + 1.0)
        assert late.state not in (MissionStatus.STATE_FAILED, MissionStatus.STATE_ABORTED), late.message
        fg.until(lambda: any(w > t_out for _, w in fg.seen.responses), 90.0, "the late answer of the slow planner")
        n_late = sum(1 for _, w in fg.seen.responses if w > t_out)
        res, log = fg.finish(result)
        restarted = fg.b.restarts.get("route_planner", 0)

    check_end(fg, res, log)
    timeouts = [r for r in log.routes if r.source == "planner" and r.error_code == -1]
    assert len(timeouts) >= 1, "the dead planner's call is not in the Table 2 log"
    assert restarted == 2
    assert "kept the current route" in timeouts[0].reason, timeouts[0].reason
    # the slow planner's call: the route kept, or - its next leg blocked at that waypoint - a direct
    # route home (the current route no longer flyable, nothing to keep)
    assert "kept the current route" in timeouts[-1].reason or any(
        r.source == "divert" and r.call_no > timeouts[-1].call_no for r in log.routes), [r.reason for r in timeouts]
    # after the first restart the planner answered and its route was used
    assert any(r.valid and r.source == "planner" and timeouts[0].call_no < r.call_no < timeouts[-1].call_no
               for r in log.routes), "no route of the restarted route planner was accepted"
    # the late answer(s) did not add rows: the check above (one row per call) holds with n_late >= 1
    assert n_late >= 1


def test_path_planner_sonar_and_estimator_faults(probe, ros_domain, log_dir):
    """(b) path_planner SIGKILLed: the manager flies no leg without a checked path, holds and
    says so, and goes on once it is restarted; (c) sonar silent for a while: no tracks are made
    up, the last tracks' keep-out grows in the planner's prediction, and plans flown keep their
    margins; (d) obstacle_estimator SIGKILLed and restarted: tracks resume."""
    sc = replace(DEFAULT_SCENARIO, seed=2, obstacles_per_leg=(4, 6), obstacle_leg_probability=1.0)
    mm = {"path_timeout": 3.0, "service_retries": 0}
    with FaultGraph(probe, ros_domain, log_dir, sc, {"mission_manager": mm}) as fg:
        result = fg.send_goal()
        fg.until(lambda: fg.last() and len(fg.last().visited) >= 2
                 and fg.last().state == MissionStatus.STATE_FOLLOWING, 300.0, "the second leg under way")
        # (b) crash the path planner mid-leg
        assert fg.b.kill("path_planner", signal.SIGKILL) == -signal.SIGKILL
        k_seq = fg.seen.seq
        fg.until(lambda: fg.status_after(k_seq, lambda st: "path planner not answering" in st.message)
                 or fg.last().state in (MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED),
                 240.0, "the manager to report the path planner down")
        hold = fg.status_after(k_seq, lambda st: "path planner not answering" in st.message)
        assert hold is not None, f"no hold reported: {fg.last().message}"
        assert hold.state == MissionStatus.STATE_PLANNING_PATH
        h_seq = next(s for s, _, st in fg.seen.statuses if st is hold)
        # three unanswered calls: the message counts them ("... (N unanswered)"), and the 1 Hz
        # status repeats a message, so count distinct messages, not statuses
        fg.until(lambda: len({st.message for s, _, st in fg.seen.statuses
                              if s > k_seq and "path planner not answering" in st.message}) >= 3,
                 120.0, "three unanswered calls")
        # once DDS has noticed the dead participant (its 20 s lease), the reason says the server is gone
        fg.until(lambda: fg.status_after(k_seq, lambda st: "no plan_path server, is path_planner running?"
                                         in st.message), 120.0, "the reason to name the missing server")
        while_down = [st for s, _, st in fg.seen.statuses if s >= h_seq]
        assert all(st.state == MissionStatus.STATE_PLANNING_PATH and list(st.visited) == list(hold.visited)
                   for st in while_down), "a leg was started without a checked path"
        fg.b.restart("path_planner")
        p_seq = fg.seen.seq
        fg.until(lambda: fg.status_after(p_seq, lambda st: st.state == MissionStatus.STATE_FOLLOWING), 180.0,
                 "a leg flown after the path planner restart")
        # (c) sonar silent
        fg.until(lambda: len(fg.seen.tracks) > 0, 120.0, "tracks")
        fg.b.kill("sonar_sim", signal.SIGTERM)
        fg.spin_for(2.0)
        s_seq = fg.seen.seq
        last_tracks = fg.seen.tracks[-1][2]
        s_vis = len(fg.last().visited)
        fg.until(lambda: len(fg.last().visited) > s_vis + 1 or fg.last().state == MissionStatus.STATE_DONE,
                 240.0, "legs flown while the sonar is silent")
        silent_tracks = [m for s, _, m in fg.seen.tracks if s > s_seq]
        silent_reports = [m for s, _, m in fg.seen.reports if s > s_seq]
        fg.b.restart("sonar_sim")
        # (d) estimator crash and restart
        fg.until(lambda: any(s > s_seq for s, _, _ in fg.seen.tracks) or fg.last().state == MissionStatus.STATE_DONE,
                 120.0, "tracks once the sonar is back")
        before = [m for s, _, m in fg.seen.tracks]
        pings_before = before[-1].pings_processed
        fg.b.kill("obstacle_estimator", signal.SIGKILL)
        fg.spin_for(2.0)
        fg.b.restart("obstacle_estimator")
        d_seq = fg.seen.seq
        fg.until(lambda: any(s > d_seq for s, _, _ in fg.seen.tracks) or fg.last().state == MissionStatus.STATE_DONE,
                 180.0, "tracks from the restarted estimator")
        after = [m for s, _, m in fg.seen.tracks if s > d_seq]
        res, log = fg.finish(result)

    check_end(fg, res, log)
    outages = [p for p in log.paths if not np.isfinite(p.planned_flight_time)]
    assert len(outages) >= 3, "the unanswered plan_path calls are not in the Table 2 log"
    # (c) the estimator makes no tracks up without pings: its messages meanwhile, one a wall second,
    # hold only the last tracks coasting (no new id, no new hit) until they expire, then the empty
    # heartbeat (vehicle_sim runs its clock at 1x for busy_timeout after the last ping, a stall
    # until then, so the coasting lasts into them); the planner's prediction of the last tracks
    # grows their keep-out with time (and the plans made meanwhile were flown with margin)
    hits = {t.track_id: t.hits for t in last_tracks.tracks}
    assert silent_tracks and all(t.track_id in hits and t.hits == hits[t.track_id]
                                 for m in silent_tracks for t in m.tracks), \
        [[(t.track_id, t.hits) for t in m.tracks] for m in silent_tracks] + [hits]
    field, t_ref, _ = tracks_to_field(last_tracks)
    if len(field):
        _, ko = field.predict(np.array([t_ref, t_ref + 20.0, t_ref + 40.0]))
        assert np.all(np.diff(ko, axis=0) >= -1e-9) and np.any(ko[2] > ko[0]), "keep-out did not grow"
    for rep in silent_reports:
        if rep.violation == 0.0:
            assert rep.min_clearance >= -1e-6
    # (d) the tracks after the estimator restart come from a new estimator (its ping counter
    # starts afresh) and the mission went on (checked by check_end)
    if after:
        assert after[0].pings_processed < pings_before


# ------------------------------------------------------------------------------ core (no ROS)
# The decisions the fault tests rely on, pinned at the state machine (fast, fail if removed).
def _small_graph():
    from auv_route_planner.core.graph import WaypointGraph
    pos = {1: (0, 0, 10), 2: (100, 0, 10), 3: (200, 0, 10), 5: (300, 0, 10)}
    edges = [(12, 1, 2, 5.0, 0.0), (23, 2, 3, 4.0, 0.0), (35, 3, 5, 3.0, 0.0), (25, 2, 5, 0.0, 0.0),
             (15, 1, 5, 0.0, 0.0)]
    ids = sorted(pos)
    return WaypointGraph.build(ids, [pos[n] for n in ids], [e[0] for e in edges], [e[1] for e in edges],
                               [e[2] for e in edges], [e[3] for e in edges], [e[4] for e in edges])


def _machine(budget=2000.0, legs=(100.0, 100.0, 100.0), **config):
    from auv_mission_manager.core import state_machine as smod
    g = _small_graph()
    m = smod.MissionStateMachine(g, smod.MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=0.0,
                                                       divert_margin=10.0, **config))
    req = m.handle(smod.GoalReceived(0.0, 1, 5, budget))[0]
    r = smod.RouteInfo((1, 2, 3, 5), (12, 23, 35), tuple(legs), float(sum(legs)), priority=12.0, n_tasks=3)
    cmds = m.handle(smod.RouteAnswer(0.0, req.request_id, 0, route=r))
    return smod, m, next(c for c in cmds if isinstance(c, smod.RequestPath))


def _path(smod, cmd, flight):
    a, b = np.array(cmd.start), np.array(cmd.goal)
    return smod.PathInfo(points=np.stack([a, b]), times=np.array([cmd.departure_time, cmd.departure_time + flight]),
                         flight_time=flight, length=float(np.linalg.norm(b - a)), cost=flight)


def test_core_route_timeout_while_replanning_keeps_a_route_that_still_fits():
    smod, m, p = _machine()
    m.handle(smod.PathAnswer(0.0, p.request_id, 0, path=_path(smod, p, 120.0)))
    cmds = m.handle(smod.LegArrived(120.0, flight_time=120.0))          # overran: replan flag + route call
    req = next(c for c in cmds if isinstance(c, smod.RequestRoute))
    assert m.state == smod.State.REPLANNING
    cmds = m.handle(smod.RouteAnswer(130.0, req.request_id, smod.ERR_TIMEOUT, "plan_route timed out"))
    nxt = next(c for c in cmds if isinstance(c, smod.RequestPath))
    assert (nxt.edge_id, nxt.start_id) == (23, 2) and not m.diverting      # the rest of route 1, not a divert
    assert "keep flying" in m.message and m.route_outages == 1
    assert m.log.routes[-1].error_code == -1 and "kept the current route" in m.log.routes[-1].reason
    # the next waypoint asks the planner again
    m.handle(smod.PathAnswer(130.0, nxt.request_id, 0, path=_path(smod, nxt, 110.0)))
    cmds = m.handle(smod.LegArrived(240.0, flight_time=110.0))
    assert any(isinstance(c, smod.RequestRoute) for c in cmds)


def test_core_no_feasible_route_answer_diverts_instead_of_keeping_the_route():
    """A definitive "no route fits the available time" is not an outage: the rest of the current
    route fits the remaining time only without the planning reserve, so the vehicle goes directly."""
    smod, m, p = _machine()
    m.handle(smod.PathAnswer(0.0, p.request_id, 0, path=_path(smod, p, 120.0)))
    cmds = m.handle(smod.LegArrived(120.0, flight_time=120.0))
    req = next(c for c in cmds if isinstance(c, smod.RequestRoute))
    assert m._still_valid_rest() is not None                           # the rest would still fit
    cmds = m.handle(smod.RouteAnswer(121.0, req.request_id, smod.ERR_NO_FEASIBLE_ROUTE,
                                     "no route fits the budget"))
    assert m.diverting and m.route.node_ids[0] == 2 and m.route_outages == 0
    assert any(isinstance(c, smod.RequestPath) for c in cmds)
    assert "rejected" in m.log.routes[-2].reason and m.log.routes[-1].source == "divert"


def test_core_route_timeout_diverts_when_the_rest_no_longer_fits():
    smod, m, p = _machine(budget=420.0, legs=(100.0, 130.0, 130.0))
    m.handle(smod.PathAnswer(0.0, p.request_id, 0, path=_path(smod, p, 100.0)))
    cmds = m.handle(smod.LegArrived(160.0, flight_time=160.0))          # overran by 60 s
    req = next(c for c in cmds if isinstance(c, smod.RequestRoute))
    # the timeout costs 15 s: the rest of the route (260 s) no longer fits the remaining 245 s
    cmds = m.handle(smod.RouteAnswer(175.0, req.request_id, smod.ERR_TIMEOUT, "plan_route timed out"))
    assert m.diverting and m.route.node_ids == (2, 5) and m.route_outages == 0
    assert any(isinstance(c, smod.RequestPath) for c in cmds)


def test_core_path_timeout_holds_asks_again_and_fails_with_a_reason_when_time_runs_out():
    smod, m, p = _machine(budget=500.0)
    for k, t in enumerate((10.0, 20.0, 30.0)):
        cmds = m.handle(smod.PathAnswer(t, p.request_id, smod.ERR_TIMEOUT, "plan_path timed out"))
        p = next(c for c in cmds if isinstance(c, smod.RequestPath))
        assert m.state == smod.State.PLANNING_PATH and not any(isinstance(c, smod.FlyPath) for c in cmds)
        assert "holding at waypoint 1" in m.message and m.path_outages == k + 1
    assert m.blocked_edges == [] and m.replans == 0               # an outage blocks no edge
    assert sum(not np.isfinite(r.planned_flight_time) for r in m.log.paths) == 3
    cmds = m.handle(smod.PathAnswer(250.0, p.request_id, smod.ERR_TIMEOUT, "plan_path timed out"))
    assert m.state == smod.State.FAILED and "path planner not answering" in m.reason
    assert any(isinstance(c, smod.Finish) for c in cmds)


def _unanswered(smod, m, p, t):
    """plan_path request ``p`` timed out at mission time ``t``: the next request (None: failed)."""
    cmds = m.handle(smod.PathAnswer(t, p.request_id, smod.ERR_TIMEOUT, "plan_path timed out"))
    assert not any(isinstance(c, smod.FlyPath) for c in cmds)
    return next((c for c in cmds if isinstance(c, smod.RequestPath)), None)


def test_core_path_outage_mid_leg_fails_after_path_outage_limit_not_at_the_leg_timeout():
    """The vehicle stopped short mid-leg and the path planner went silent: it holds there and
    asks again at each stop report, and the mission fails after ``path_outage_limit`` with a
    reason that says so (before, only the leg timeout ended it, worded as a stuck vehicle)."""
    smod, m, p = _machine(budget=10000.0, path_outage_limit=300.0, path_retries=0)
    m.handle(smod.PathAnswer(0.0, p.request_id, 0, path=_path(smod, p, 100.0)))
    for t in (50.0, 150.0, 340.0):
        rp = next(c for c in m.handle(smod.VehicleStopped(t, position=(40.0, 0.0, 10.0)))
                  if isinstance(c, smod.RequestPath))
        cmds = m.handle(smod.PathAnswer(t + 1.0, rp.request_id, smod.ERR_TIMEOUT, "plan_path timed out"))
        assert cmds == [] and m.state == smod.State.FOLLOWING       # holding where it stopped
    rp = next(c for c in m.handle(smod.VehicleStopped(355.0, position=(40.0, 0.0, 10.0)))
              if isinstance(c, smod.RequestPath))
    cmds = m.handle(smod.PathAnswer(356.0, rp.request_id, smod.ERR_TIMEOUT, "plan_path timed out"))
    assert m.state == smod.State.FAILED and any(isinstance(c, smod.Finish) for c in cmds)
    assert "path planner not answering (plan_path timed out) while stopped at (40.0, 0.0, 10.0) short of " \
           "waypoint 2: no answer for 306.0 s (path_outage_limit 300 s)" == m.reason
    assert m.path_outages == 4


def test_core_path_outage_fails_after_path_outage_limit_and_an_answer_restarts_the_count():
    """A dead path planner holds the vehicle for ``path_outage_limit`` of mission time from the
    first unanswered call, not for as long as the budget lasts; any answer restarts the count."""
    smod, m, p = _machine(budget=10000.0, path_outage_limit=600.0)
    for t in (200.0, 400.0, 599.0):
        p = _unanswered(smod, m, p, t)
        assert p is not None and m.state == smod.State.PLANNING_PATH
    assert _unanswered(smod, m, p, 601.0) is None
    assert m.state == smod.State.FAILED and "no answer for 601.0 s (path_outage_limit 600 s)" in m.reason
    smod, m, p = _machine(budget=10000.0, path_outage_limit=600.0)
    p = _unanswered(smod, m, _unanswered(smod, m, p, 200.0), 400.0)
    cmds = m.handle(smod.PathAnswer(500.0, p.request_id, 2, "planner error"))      # it answered: alive
    p = next(c for c in cmds if isinstance(c, smod.RequestPath))
    for t in (700.0, 1000.0):
        p = _unanswered(smod, m, p, t)
        assert p is not None                                 # 500 s since the answer, not 1000 s
    assert _unanswered(smod, m, p, 1100.0) is None and "no answer for 600.0 s" in m.reason
    smod, m, p = _machine(budget=10000.0, path_outage_limit=0.0)          # 0: no limit
    for t in (1000.0, 5000.0, 9000.0):
        p = _unanswered(smod, m, p, t)
        assert p is not None and m.state == smod.State.PLANNING_PATH
