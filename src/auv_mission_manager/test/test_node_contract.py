"""In-process contract test of the mission_manager node with fake planners and a fake vehicle.

Each test on its own domain (``DOMAINS``). The fake vehicle "arrives" as soon as it gets a local_path, except on edge 12 where it
arrives 3 s late (an overrun): the manager must raise the replan flag and call plan_route from
waypoint 2 with the remaining time and the visited edge excluded.
"""
import itertools
import os
import sys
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
from auv_interfaces.msg import MissionStatus, ReplanFlag, Route, Task  # noqa: E402
from auv_interfaces.srv import PlanPath, PlanRoute  # noqa: E402
from auv_route_planner.core.graph import WaypointGraph, write_geojson  # noqa: E402

#: each test on its own DDS domain, 43..59 in turn (13 tests use one; no other test uses them):
#: twice in about ten fresh-clone CI runs a test here found no action server for 10-30 s, each
#: time with the previous test's nodes of the same names just gone from the same domain (cause
#: not found)
DOMAINS = itertools.cycle(range(43, 60))
SPEED = 50.0
TASK_35 = 2.0       # [s] task duration of edge 35


def graph():
    pos = {1: (0, 0, 10), 2: (100, 0, 10), 3: (200, 0, 10), 5: (300, 0, 10)}
    edges = [(12, 1, 2, 5.0), (23, 2, 3, 1.0), (35, 3, 5, 3.0), (25, 2, 5, 0.0), (15, 1, 5, 0.0)]
    ids = sorted(pos)
    duration = {35: TASK_35}                # the only task with a duration (edge 3-5)
    return WaypointGraph.build(ids, [pos[i] for i in ids], [e[0] for e in edges], [e[1] for e in edges],
                               [e[2] for e in edges], [e[3] for e in edges],
                               [duration.get(e[0], 0.0) for e in edges], [e[3] > 0 for e in edges])


def route_msg(g, nodes, edges, budget, speed=SPEED):
    r = Route()
    r.node_ids, r.edge_ids = nodes, edges
    r.leg_times = [float(g.length[g.edge_index(e)]) / speed for e in edges]
    r.route_time = float(sum(r.leg_times))
    r.priority = float(sum(g.priority[g.edge_index(e)] for e in edges))
    # the route does every task on its edges (Route.tasks, as the planner sends it)
    r.tasks = [Task(edge_id=e, priority=float(g.priority[g.edge_index(e)]),
                    duration=float(g.duration[g.edge_index(e)])) for e in edges if g.has_task[g.edge_index(e)]]
    r.available_time = budget
    r.valid = True
    return r


@pytest.fixture
def ros(tmp_path, request):
    no_odom = request.node.get_closest_marker("no_odom") is not None    # no first odometry, a 3 s wait for it
    marker = request.node.get_closest_marker("planner_speed")           # the fake planners' speed
    pv = SPEED if marker is None else float(marker.args[0])
    domain = next(DOMAINS)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    rclpy.init(domain_id=domain)
    g = graph()
    gfile = tmp_path / "g.geojson"
    write_geojson(g, gfile)
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    mm = MissionManagerNode(parameter_overrides=[
        Parameter("graph_file", value=str(gfile)), Parameter("speed", value=SPEED),
        Parameter("arrival_radius", value=1.0), Parameter("replan_abs_tol", value=0.5),
        Parameter("replan_rel_tol", value=0.0), Parameter("divert_margin", value=0.0),
        Parameter("route_reserve", value=0.0), Parameter("start_tolerance", value=100.0),
        Parameter("report_dir", value=str(tmp_path / "rep")),
        Parameter("clock_timeout", value=3.0 if no_odom else 30.0)])
    h = rclpy.create_node("contract_helper")
    rec = {"route_reqs": [], "path_reqs": [], "flags": [], "status": []}
    pos = {"p": np.array([0.0, 0.0, 10.0])}
    odom_pub = h.create_publisher(Odometry, "odom", 10)

    def plan_route(req, resp):
        rec["route_reqs"].append(req)
        if req.start_id == 1:
            resp.route = route_msg(g, [1, 2, 3, 5], [12, 23, 35], req.available_time, pv)
        else:
            resp.route = route_msg(g, [int(req.start_id), 5], [25 if req.start_id == 2 else 35], req.available_time, pv)
        resp.planning_time = 0.001
        resp.convergence = [3.0, 2.0, 1.0]
        return resp

    def plan_path(req, resp):
        rec["path_reqs"].append(req)
        a = np.array([req.start.x, req.start.y, req.start.z])
        b = np.array([req.goal.x, req.goal.y, req.goal.z])
        t0 = req.departure_time.sec + 1e-9 * req.departure_time.nanosec
        L = float(np.linalg.norm(b - a))
        from auv_mission_manager.conversions import path_msg
        from auv_mission_manager.core.state_machine import PathInfo
        resp.path = path_msg(PathInfo(np.stack([a, b]), np.array([t0, t0 + L / pv]), L / pv, L), t0)
        resp.valid, resp.flight_time, resp.length = True, L / pv, L
        resp.convergence = [L, L / pv]
        return resp

    h.create_service(PlanRoute, "plan_route", plan_route)
    h.create_service(PlanPath, "plan_path", plan_path)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pending = {"timer": None}

    def arrive(p):
        pos["p"] = p
        o = Odometry()
        o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = map(float, p)
        odom_pub.publish(o)

    def on_path(msg):
        if len(msg.poses) < 2:
            return
        end = msg.poses[-1].pose.position
        p = np.array([end.x, end.y, end.z])
        start = msg.poses[0].pose.position
        late = abs(start.x - 0.0) < 1e-6 and abs(end.x - 100.0) < 1e-6   # edge 12 overruns
        if late:
            def fire():
                pending["timer"].cancel()
                arrive(p)
            pending["timer"] = h.create_timer(3.0, fire)
        else:
            arrive(p)

    h.create_subscription(Path, "local_path", on_path, latched)
    h.create_subscription(Path, "local_path", lambda m: rec.setdefault("paths", []).append(m), latched)
    evasion_pub = h.create_publisher(Path, "path_planner/evasion_path", 10)
    h.create_subscription(ReplanFlag, "mission/replan_flag", lambda m: rec["flags"].append(m),
                          QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    h.create_subscription(MissionStatus, "mission/status", lambda m: rec["status"].append(m), latched)
    h.create_subscription(Route, "route", lambda m: rec.setdefault("routes", []).append(m),
                          QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL))
    client = ActionClient(h, ExecuteMission, "execute_mission")
    from auv_interfaces.msg import PathReport
    pubs = {"replanned_pub": h.create_publisher(Path, "path_planner/replanned_path", 10),
            "report_pub": h.create_publisher(PathReport, "path_report", 10)}
    with spinning(mm, h):
        if not no_odom:     # the vehicle at WP 1: an accepted goal waits for the first odometry
            t_end = time.monotonic() + 10.0
            while mm._position is None and time.monotonic() < t_end:
                arrive(pos["p"])
                time.sleep(0.05)
        yield {"client": client, "rec": rec, "mm": mm, "tmp": tmp_path, "evasion_pub": evasion_pub,
               "arrive": arrive, **pubs}


class _FakeGoalHandle:    # what the node uses of rclpy's ServerGoalHandle, in the cancel window
    def __init__(self):
        import uuid

        from unique_identifier_msgs.msg import UUID
        self.goal_id = UUID(uuid=list(uuid.uuid4().bytes))
        self.request = ExecuteMission.Goal(start_id=1, target_id=5, budget=100.0)
        self.is_cancel_requested = False      # rclpy sets it only after the cancel callback
        self.ended = []

    def canceled(self):
        self.ended.append("canceled")

    def abort(self):
        self.ended.append("abort")

    def succeed(self):
        self.ended.append("succeed")

    def publish_feedback(self, fb):
        pass


def put_vehicle(ros, xyz) -> None:
    """Odometry at ``xyz``, and wait until the manager has it."""
    ros["arrive"](np.array(xyz, float))
    t_end = time.monotonic() + 10.0
    while not np.allclose(ros["mm"]._position, xyz) and time.monotonic() < t_end:
        time.sleep(0.01)
    assert np.allclose(ros["mm"]._position, xyz)


def send(client, start, target, budget):
    # discovery of the fresh node's action server: seconds as a rule (see DOMAINS)
    if not client.wait_for_server(timeout_sec=30.0):
        node = client._node
        raise AssertionError("execute_mission server not discovered within 30 s; the helper sees nodes "
                             f"{node.get_node_names_and_namespaces()} and services "
                             f"{[n for n, _ in node.get_service_names_and_types() if 'execute_mission' in n]}")
    return wait(client.send_goal_async(ExecuteMission.Goal(start_id=start, target_id=target, budget=budget)), 10.0)


def test_bad_goals_are_rejected(ros):
    assert not send(ros["client"], 99, 5, 100.0).accepted
    assert not send(ros["client"], 1, 5, float("nan")).accepted
    assert not send(ros["client"], 1, 5, 0.0).accepted
    assert not send(ros["client"], 1, 1, 100.0).accepted


def test_a_goal_from_a_waypoint_the_vehicle_is_not_at_is_rejected_with_the_reason(ros, capfd):
    """The vehicle's odometry puts it 1000 m from WP 1 (start_tolerance 100 m here): a goal from
    WP 1 is refused, and mission/status says why; from WP 1 again once the vehicle is near it
    (40 m, within the tolerance: accepted, with a warning that the first leg flies from there)."""
    put_vehicle(ros, [1000.0, 0.0, 10.0])
    assert not send(ros["client"], 1, 5, 100.0).accepted
    t_end = time.monotonic() + 10.0
    while not [m for m in ros["rec"]["status"] if "from start waypoint 1" in m.message] and time.monotonic() < t_end:
        time.sleep(0.01)
    msg = [m.message for m in ros["rec"]["status"] if "from start waypoint 1" in m.message]
    assert msg and msg[-1].startswith("goal rejected: the vehicle is 1000 m from start waypoint 1"), msg
    assert msg[-1].endswith("the waypoint nearest to it is 5 (700 m)"), msg
    put_vehicle(ros, [40.0, 0.0, 10.0])
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    assert wait(gh.get_result_async(), 60.0).result.success
    err = capfd.readouterr().err
    assert "the vehicle is 40 m from start waypoint 1 (within start_tolerance 100 m): the first leg is flown" in err


def test_overrun_raises_flag_and_replans_from_current_waypoint(ros):
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    res = wait(gh.get_result_async(), 60.0).result
    rec = ros["rec"]
    assert res.success, res.reason
    assert list(res.final_route) == [1, 2, 5] and list(res.cut_short) == []
    assert len(rec["route_reqs"]) == 2
    first, second = rec["route_reqs"]
    assert (first.start_id, first.target_id) == (1, 5) and list(first.excluded_edge_ids) == []
    assert not first.optional_tasks            # the paper's model unless optional_tasks is set
    assert second.start_id == 2 and list(second.excluded_edge_ids) == [12]
    assert second.available_time < 100.0 - 2.5            # about 3 s of the budget were used
    assert 12 in list(second.override_edge_ids)
    assert len(rec["flags"]) == 1 and rec["flags"][0].at_node_id == 2 and rec["flags"][0].edge_id == 12
    assert rec["flags"][0].flight_time > rec["flags"][0].expected_time
    assert [t.edge_id for t in res.tasks_done] == [12]
    assert res.replans == 1 and res.route_calls == 2
    # its route calls are queries; it publishes the routes it flies, numbered as in Table 2 B
    assert all(r.query_only for r in rec["route_reqs"])
    t_end = time.monotonic() + 5.0
    while time.monotonic() < t_end and len(rec.get("routes", [])) < 2:
        time.sleep(0.01)
    assert [(list(r.node_ids), r.route_id) for r in rec["routes"]] == [([1, 2, 3, 5], 1), ([2, 5], 2)]
    assert [round(p.x) for p in rec["routes"][1].points] == [100, 300]
    assert [t.edge_id for t in rec["routes"][0].tasks] == [12, 23, 35]
    t_end = time.monotonic() + 5.0
    while time.monotonic() < t_end and not (rec["status"] and rec["status"][-1].state == MissionStatus.STATE_DONE):
        time.sleep(0.01)
    assert rec["status"][-1].state == MissionStatus.STATE_DONE
    reports = list((ros["tmp"] / "rep").glob("mission_*.json"))
    assert reports
    # the planners' convergence, one list per plan, for the main job's convergence plot
    from auv_mission_manager.core.log import MissionLog
    meta = MissionLog.from_json(reports[-1]).meta
    assert meta["route_convergence"] == [[3.0, 2.0, 1.0]] * 2
    assert meta["path_convergence"] == [[100.0, 2.0], [200.0, 4.0]]      # legs 1-2 (100 m) and 2-5 (200 m)


def test_the_meta_of_a_mission_flown_with_the_planners_at_the_same_speed_names_no_disagreement(ros):
    gh = send(ros["client"], 1, 5, 100.0)
    assert wait(gh.get_result_async(), 60.0).result.success
    from auv_mission_manager.core.log import MissionLog
    meta = MissionLog.from_json(sorted((ros["tmp"] / "rep").glob("mission_*.json"))[-1]).meta
    assert "speed_disagreements" not in meta and "speed_disagreements" not in ros["mm"].sm.log.meta


@pytest.mark.planner_speed(SPEED / 2)
def test_planners_answering_at_another_speed_are_named_once_a_mission(ros):
    """Both fake planners price and stamp at 25 m/s, the manager flies at 50 m/s (each node has
    its own ``speed`` parameter): the manager says so, once per service and mission, and the log's
    meta keeps the speeds they answered at."""
    for _ in range(2):
        gh = send(ros["client"], 1, 5, 100.0)
        assert gh.accepted
        wait(gh.get_result_async(), 60.0)
        assert set(ros["mm"].sm.log.meta["speed_disagreements"]) == {"plan_route", "plan_path"}
        from auv_mission_manager.core.log import MissionLog
        meta = MissionLog.from_json(sorted((ros["tmp"] / "rep").glob("mission_*.json"))[-1]).meta
        assert meta["speed_disagreements"] == {"plan_route": 25.0, "plan_path": 25.0}, meta
        ros["arrive"](np.array([0.0, 0.0, 10.0]))       # back at WP 1 for the second mission
        put_vehicle(ros, [0.0, 0.0, 10.0])
    assert len(list((ros["tmp"] / "rep").glob("mission_*.json"))) == 2


def test_a_report_already_in_the_report_dir_is_never_overwritten(ros):
    """A restarted manager counts its missions from 1 again: its first report goes after the
    reports already there (it overwrote mission_001.json of the node before it)."""
    rep = ros["tmp"] / "rep"
    rep.mkdir(parents=True, exist_ok=True)
    (rep / "mission_001.json").write_text("{}")
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted and wait(gh.get_result_async(), 60.0).result.success
    assert (rep / "mission_001.json").read_text() == "{}"
    assert (rep / "mission_002.json").is_file() and (rep / "mission_002_paths.csv").is_file()


def _following(ros, timeout=10.0):
    t_end = time.monotonic() + timeout      # until the vehicle flies the (late) first leg
    while time.monotonic() < t_end and not (ros["rec"]["status"] and
                                            ros["rec"]["status"][-1].state == MissionStatus.STATE_FOLLOWING):
        time.sleep(0.01)
    assert ros["rec"]["status"][-1].state == MissionStatus.STATE_FOLLOWING


def _meta_when(path, cond, timeout=10.0):
    from auv_mission_manager.core.log import MissionLog
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if path.is_file():
            meta = MissionLog.from_json(path).meta      # never half-written: replaced atomically
            if cond(meta):
                return meta
        time.sleep(0.05)
    raise AssertionError(f"{path}: not as expected within {timeout} s")


def test_the_report_is_saved_while_the_mission_runs(ros):
    """A manager killed mid-mission lost the whole Table 2 log (it was written at the end only):
    it is saved during the mission (meta in_progress), and the end rewrites the same files."""
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    _following(ros)
    report = ros["tmp"] / "rep" / "mission_001.json"
    meta = _meta_when(report, lambda m: m.get("in_progress") is True, 5.0)    # the leg takes 3 s more
    assert meta["success"] is False
    assert wait(gh.get_result_async(), 60.0).result.success
    assert _meta_when(report, lambda m: m.get("in_progress") is False, 5.0)["success"] is True
    assert not (ros["tmp"] / "rep" / "mission_002.json").exists()


def test_a_manager_started_after_one_was_killed_marks_its_log_interrupted(ros, capfd):
    """A SIGKILLed manager's log said in_progress for ever (nothing marked it): the saved meta
    names its writer (host, pid, its start time), and a manager started on the same report_dir
    marks it, and still says where its Table 2 log goes."""
    import json
    import socket
    import subprocess

    from auv_mission_manager.mission_manager_node import MissionManagerNode
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    _following(ros)
    report = ros["tmp"] / "rep" / "mission_001.json"
    meta = _meta_when(report, lambda m: m.get("in_progress") is True, 5.0)
    assert (meta["writer"]["pid"], meta["writer"]["host"]) == (os.getpid(), socket.gethostname())
    wait(gh.cancel_goal_async(), 10.0)
    wait(gh.get_result_async(), 20.0)
    # what a manager killed mid-mission leaves: its last save, by a process that is gone
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    doc = json.loads(report.read_text())
    doc["meta"].update(in_progress=True, reason="")
    doc["meta"]["writer"]["pid"] = gone.pid
    report.write_text(json.dumps(doc))
    capfd.readouterr()
    mm2 = MissionManagerNode(parameter_overrides=[
        Parameter("graph_file", value=str(ros["tmp"] / "g.geojson")),
        Parameter("report_dir", value=str(ros["tmp"] / "rep"))])
    try:
        meta = json.loads(report.read_text())["meta"]
        assert meta["in_progress"] is False and meta["interrupted"] is True
        assert meta["reason"].startswith(f"interrupted: the mission manager (pid {gone.pid}) ended mid-mission")
        err = capfd.readouterr().err
        assert "mission_001.json: its mission manager ended mid-mission" in err
        assert f"Table 2 log to {ros['tmp'] / 'rep'}\n" in err          # the ready line, as before
    finally:
        mm2.destroy_node()


def test_a_manager_stopped_mid_mission_writes_its_log_and_says_so(ros):
    """What destroy_node does on SIGINT/SIGTERM (the context is going down): the running goal's
    log is written with where the mission stood; before, it was lost."""
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    _following(ros)
    mm = ros["mm"]
    mm._closing = True
    mm._done.set()
    assert mm._execute_idle.wait(5.0)
    meta = _meta_when(ros["tmp"] / "rep" / "mission_001.json", lambda m: "stopped" in m, 5.0)
    assert meta["stopped"].startswith("mission_manager stopped mid-mission in state FOLLOWING at waypoint 1")
    # the record's reason says it too (it was '' beside success False: a failed mission without a reason)
    assert meta["reason"] == meta["stopped"] and meta["success"] is False
    assert wait(gh.get_result_async(), 10.0).status == 6     # GoalStatus.STATUS_ABORTED


def test_cancel_aborts_the_mission_and_stops_the_vehicle(ros):
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    t_end = time.monotonic() + 10.0      # wait until the vehicle flies the (late) first leg
    while time.monotonic() < t_end and not (ros["rec"]["status"] and
                                            ros["rec"]["status"][-1].state == MissionStatus.STATE_FOLLOWING):
        time.sleep(0.01)
    wait(gh.cancel_goal_async(), 10.0)
    res = wait(gh.get_result_async(), 20.0)
    from action_msgs.msg import GoalStatus
    assert res.status == GoalStatus.STATUS_CANCELED
    assert not res.result.success and "cancel" in res.result.reason
    t_end = time.monotonic() + 5.0
    while time.monotonic() < t_end and ros["rec"]["status"][-1].state != MissionStatus.STATE_ABORTED:
        time.sleep(0.01)
    assert ros["rec"]["status"][-1].state == MissionStatus.STATE_ABORTED


def test_the_supervision_tick_runs_at_tick_period_only_while_a_goal_is_in_hand(ros):
    """Idle, the manager ticks once a second (its status heartbeat); a goal brings the
    tick_period timer back at once, and its end the idle one (an idle manager's 20 Hz tick was
    1.67 CPU s a minute)."""
    mm = ros["mm"]

    def until(pred, what, timeout=10.0):
        t_end = time.monotonic() + timeout
        while not pred() and time.monotonic() < t_end:
            time.sleep(0.01)
        assert pred(), what
    until(lambda: mm._tick.is_canceled() and not mm._idle_tick.is_canceled(), "idle: the 1 s tick alone")
    n0 = len(ros["rec"]["status"])
    t0 = time.monotonic()
    until(lambda: len(ros["rec"]["status"]) >= n0 + 2, "the idle heartbeat")
    assert time.monotonic() - t0 < 3.5         # one a second
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    until(lambda: ros["rec"]["status"] and ros["rec"]["status"][-1].state == MissionStatus.STATE_FOLLOWING,
          "the mission flies its first leg")
    assert not mm._tick.is_canceled() and mm._idle_tick.is_canceled()
    wait(gh.cancel_goal_async(), 10.0)
    wait(gh.get_result_async(), 20.0)
    until(lambda: mm._tick.is_canceled() and not mm._idle_tick.is_canceled(), "idle again after the goal")


def test_a_goal_cancelled_before_its_execute_callback_runs_is_never_started(ros):
    """rclpy's action server takes a goal request and a cancel of that goal in one pass: the goal
    is accepted, the cancel callback runs, and the execute callback only after (mission_goal sends
    such a cancel for a goal it gave up waiting for). The manager used to act on a cancel only for
    the goal it was already running, so that goal was then flown in full."""
    from rclpy.action import CancelResponse, GoalResponse
    mm, h = ros["mm"], _FakeGoalHandle()
    assert mm._on_goal_request(h.request) == GoalResponse.ACCEPT
    assert mm._on_cancel_request(h) == CancelResponse.ACCEPT
    result = mm._execute(h)
    assert not result.success and "cancelled by the client" in result.reason, result.reason
    assert h.ended and h.ended != ["succeed"] and ros["rec"]["route_reqs"] == []     # never started
    assert send(ros["client"], 1, 5, 100.0).accepted          # and the node takes the next goal


def test_a_signal_between_a_goals_acceptance_and_its_execution_ends_it_with_the_reason(ros):
    """SIGTERM (``stop_for_signal``) after a goal was accepted and before rclpy ran its execute
    callback: the goal was lost without a word; it now ends ABORTED at once with the signal's
    reason when it runs, the hook waits for that, and the node accepts no goal after it."""
    import threading

    from rclpy.action import GoalResponse
    mm, h = ros["mm"], _FakeGoalHandle()
    assert mm._on_goal_request(h.request) == GoalResponse.ACCEPT
    stopper = threading.Thread(target=mm.stop_for_signal, args=("SIGTERM", 10.0))
    stopper.start()
    t_end = time.monotonic() + 5.0
    while not mm._stop_reason and time.monotonic() < t_end:
        time.sleep(0.01)
    assert stopper.is_alive()                   # it waits for the accepted goal
    result = mm._execute(h)
    stopper.join(15.0)
    assert not stopper.is_alive()
    assert not result.success and result.reason == "aborted: mission_manager stopped by SIGTERM", result.reason
    assert h.ended == ["abort"] and ros["rec"]["route_reqs"] == []      # never started
    assert mm._on_goal_request(h.request) == GoalResponse.REJECT


def test_a_task_ends_at_its_until_not_at_the_tick_that_notices_it(ros):
    """The Table 2 task time is the task's duration exactly: the supervision tick that sees the
    task's end (up to tick_period later) is not charged to the mission."""
    put_vehicle(ros, [200.0, 0.0, 10.0])      # at WP 3
    gh = send(ros["client"], 3, 5, 100.0)
    assert gh.accepted
    res = wait(gh.get_result_async(), 60.0).result
    assert res.success, res.reason
    assert [t.edge_id for t in res.tasks_done] == [35]
    import json
    log = json.loads(sorted((ros["tmp"] / "rep").glob("mission_*.json"))[-1].read_text())
    row = [r for r in log["paths"] if r["edge_id"] == 35 and not r["midleg"]][-1]
    assert row["task_time"] == pytest.approx(TASK_35, abs=1e-6)
    # mission/status told a simulator when the task ends (task_end_time), from the task's start
    # until the manager moved on (the task ends the mission here: the final status has 0)
    during = [s for s in ros["rec"]["status"] if s.task_end_time > 0.0]
    assert during and {s.state for s in during} == {MissionStatus.STATE_FOLLOWING}
    assert len({s.task_end_time for s in during}) == 1
    first = during[0].header.stamp.sec + 1e-9 * during[0].header.stamp.nanosec
    assert TASK_35 - 0.5 <= during[0].task_end_time - first <= TASK_35 + 1e-3
    assert ros["rec"]["status"][-1].task_end_time == 0.0


def test_a_hold_guard_retreat_is_flown_during_the_task_and_back_after_it(ros):
    """path_planner/evasion_path during the task at destination 5: the manager hands the retreat
    to the vehicle (local_path), the task still ends when it was due, and then the vehicle is
    flown back to the destination on a path planned from where the retreat left it."""
    from auv_mission_manager.conversions import path_msg
    from auv_mission_manager.core.state_machine import PathInfo
    mm = ros["mm"]
    put_vehicle(ros, [200.0, 0.0, 10.0])      # at WP 3
    gh = send(ros["client"], 3, 5, 100.0)
    assert gh.accepted
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end and not mm.sm._in_task:
        time.sleep(0.01)
    assert mm.sm._in_task, "the task at waypoint 5 never started"
    now = mm.get_clock().now().nanoseconds * 1e-9
    a, b = np.array([300.0, 0.0, 10.0]), np.array([300.0, 60.0, 10.0])
    ros["evasion_pub"].publish(path_msg(PathInfo(np.stack([a, b]), np.array([now, now + 60.0 / SPEED]),
                                                 60.0 / SPEED, 60.0), now))
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end and not any(p.poses and p.poses[-1].pose.position.y == 60.0
                                               for p in ros["rec"]["paths"]):
        time.sleep(0.01)
    assert mm.sm._in_task, "the task ended before the retreat was flown"
    ros["arrive"](np.array([300.0, 30.0, 10.0]))          # the vehicle halfway on the retreat
    res = wait(gh.get_result_async(), 30.0).result
    assert res.success, res.reason
    assert mm.sm.evasions == 1
    ends = [(p.poses[-1].pose.position.x, p.poses[-1].pose.position.y) for p in ros["rec"]["paths"] if p.poses]
    assert (300.0, 60.0) in ends                          # the retreat went to the vehicle
    back = ros["rec"]["path_reqs"][-1]                    # asked after the task, from where the vehicle is
    assert (back.start.x, back.start.y, back.goal.x, back.goal.y) == (300.0, 30.0, 300.0, 0.0)
    assert ends[-1] == (300.0, 0.0) and mm.sm.returns == 1
    assert res.reason.endswith("(flew back: a hold-guard retreat during the task there ended 60 m from it)")
    import json
    log = json.loads(sorted((ros["tmp"] / "rep").glob("mission_*.json"))[-1].read_text())
    row = [r for r in log["paths"] if r["edge_id"] == 35 and not r["midleg"]][-1]
    assert row["task_time"] == pytest.approx(TASK_35, abs=1e-6)


@pytest.mark.parametrize("report_first", [True, False])
def test_a_midleg_replan_row_carries_its_path_report(ros, report_first):
    """path_planner sends a mid-leg replan as a path (path_planner/replanned_path) and its numbers
    (path_report) on two topics: in either order the replan's Table 2 B row gets the report's
    violation, validity, cost and CPU time, not a collision-free placeholder."""
    import json
    from auv_interfaces.msg import PathReport
    from auv_mission_manager.conversions import path_msg
    from auv_mission_manager.core.state_machine import PathInfo
    mm, rec = ros["mm"], ros["rec"]
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    t_end = time.monotonic() + 10.0      # the vehicle flies the (late) first leg, 1 -> 2
    while time.monotonic() < t_end and not (rec["status"] and rec["status"][-1].state == MissionStatus.STATE_FOLLOWING):
        time.sleep(0.01)
    now = mm.get_clock().now().nanoseconds * 1e-9
    a, b = np.array([10.0, 0.0, 10.0]), np.array([100.0, 0.0, 10.0])     # the rest of leg 1 -> 2
    ft = 90.0 / SPEED
    path = path_msg(PathInfo(np.stack([a, b]), np.array([now, now + ft]), ft, 90.0), now)
    report = PathReport(edge_id=12, violation=7.5, cost=123.0, cpu_time=0.25, flight_time=ft,
                        min_clearance=-2.0, replanned_midleg=True)

    def midleg_rows():
        return [r for r in mm.sm.log.paths if r.midleg]
    if report_first:
        ros["report_pub"].publish(report)
        t_end = time.monotonic() + 5.0
        while time.monotonic() < t_end and not mm._midleg_reports:
            time.sleep(0.01)
        ros["replanned_pub"].publish(path)
    else:
        ros["replanned_pub"].publish(path)
        t_end = time.monotonic() + 5.0
        while time.monotonic() < t_end and not midleg_rows():
            time.sleep(0.01)
        assert midleg_rows() and midleg_rows()[0].valid     # logged before its report came
        ros["report_pub"].publish(report)
    res = wait(gh.get_result_async(), 60.0).result
    assert res.success, res.reason
    log = json.loads(sorted((ros["tmp"] / "rep").glob("mission_*.json"))[-1].read_text())
    rows = [r for r in log["paths"] if r["midleg"]]
    assert len(rows) == 1 and rows[0]["edge_id"] == 12
    assert (rows[0]["violation"], rows[0]["valid"], rows[0]["cost"], rows[0]["cpu_time"]) == (7.5, False, 123.0, 0.25)


def test_every_mission_config_field_is_a_node_parameter():
    """The node builds its MissionConfig from parameters of the same names (and the main job sets
    the scenario's MISSION_PARAMETERS by those names): a field without a parameter would be
    stuck at its default in the node graph while the offline mode could change it."""
    from dataclasses import fields

    from auv_mission_manager.core.offline import MISSION_PARAMETERS
    from auv_mission_manager.core.state_machine import MissionConfig
    from auv_mission_manager.mission_manager_node import _PARAMS
    declared = {p[0] for p in _PARAMS}
    assert {f.name for f in fields(MissionConfig)} <= declared
    assert set(MISSION_PARAMETERS) <= {f.name for f in fields(MissionConfig)}


def test_a_best_effort_odom_publisher_is_seen(ros):
    """A vehicle driver publishing odom best effort (SensorDataQoS, as many navigation and DVL
    drivers do) never matched the manager's reliable subscription, so the manager never saw the
    vehicle; it subscribes best effort now, which matches reliable and best-effort publishers."""
    pub = ros["client"]._node.create_publisher(
        Odometry, "odom", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    o = Odometry()
    o.pose.pose.position.x, o.pose.pose.position.y = 56.0, 78.0
    t_end = time.monotonic() + 10.0
    while not np.allclose(ros["mm"]._position, [56.0, 78.0, 0.0]) and time.monotonic() < t_end:
        pub.publish(o)              # until discovered: a sample before the match is not delivered
        time.sleep(0.05)
    assert np.allclose(ros["mm"]._position, [56.0, 78.0, 0.0])


def test_odometry_in_another_frame_is_named(ros, capfd):
    """No TF here: odom stamped in another frame than frame_id (a REP-105 'odom' from a standard
    driver, possibly ENU) is taken as it is, and the manager says so (a ROS conventions audit
    found it taken silently)."""
    pub = ros["client"]._node.create_publisher(Odometry, "odom", 10)
    o = Odometry()
    o.header.frame_id = "odom"
    o.pose.pose.position.x, o.pose.pose.position.y = 12.0, 34.0
    t_end = time.monotonic() + 10.0
    while not np.allclose(ros["mm"]._position, [12.0, 34.0, 0.0]) and time.monotonic() < t_end:
        pub.publish(o)
        time.sleep(0.05)
    assert np.allclose(ros["mm"]._position, [12.0, 34.0, 0.0])
    err = capfd.readouterr().err
    assert "odom is in frame 'odom', the stack's world frame (frame_id) is 'map'" in err, err[-2000:]


def test_report_dir_expands_ros_home_and_variables_and_is_absolute(monkeypatch, tmp_path):
    from auv_mission_manager.mission_manager_node import DEFAULT_REPORT_DIR, resolve_report_dir
    monkeypatch.delenv("ROS_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert resolve_report_dir(DEFAULT_REPORT_DIR) == str(tmp_path / ".ros" / "auv_mission_manager")
    monkeypatch.setenv("ROS_HOME", "/data/ros")
    monkeypatch.setenv("ROS_HOME_BACKUP", "/backup")
    assert resolve_report_dir("${ROS_HOME}/a") == "/data/ros/a"
    assert resolve_report_dir("$ROS_HOME_BACKUP/a") == "/backup/a"        # not $ROS_HOME + _BACKUP
    assert resolve_report_dir("$NO_SUCH_VARIABLE_X/a").endswith("$NO_SUCH_VARIABLE_X/a")   # refused at start-up
    monkeypatch.chdir(tmp_path)
    assert resolve_report_dir("rep") == str(tmp_path / "rep") and resolve_report_dir("") == ""


@pytest.mark.no_odom
def test_a_goal_without_odometry_waits_for_it_and_is_aborted_without(ros):
    """A MOOS-IvP user's trial (session 32): with no odometry publisher the manager accepted a
    goal, went FOLLOWING and only warned every 10 s. The goal now waits ``clock_timeout`` (3 s
    here) for the first odometry and ends ABORTED with the reason; with odometry the next goal
    flies."""
    from action_msgs.msg import GoalStatus
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted
    res = wait(gh.get_result_async(), 20.0)
    assert res.status == GoalStatus.STATUS_ABORTED
    assert res.result.reason.startswith("aborted: no odometry on odom within 3.0 s of the goal: the vehicle's "
                                        "position is unknown"), res.result.reason
    assert not ros["rec"]["route_reqs"] and not ros["rec"]["path_reqs"]        # nothing was planned
    ros["arrive"](np.array([0.0, 0.0, 10.0]))
    gh = send(ros["client"], 1, 5, 100.0)
    assert gh.accepted and wait(gh.get_result_async(), 60.0).result.success
