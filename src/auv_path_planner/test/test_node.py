"""In-process contract test of the path_planner node (ROS_DOMAIN_ID 21)."""
import contextlib
import math
import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from auv_interfaces.msg import MissionStatus, ObstacleTrack, ObstacleTracks, PathReport  # noqa: E402
from auv_interfaces.srv import PlanPath  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from auv_path_planner.conversions import path_to_arrays, sec_to_time  # noqa: E402
from auv_path_planner.path_planner_node import PathPlannerNode  # noqa: E402

DOMAIN = 21


@contextlib.contextmanager
def _planner(**params):
    """(node, client, executor): a path_planner with test parameters (+ ``params``) and a client."""
    os.environ["ROS_DOMAIN_ID"] = str(DOMAIN)
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    values = {"iterations": 30, "replan_rate": 20.0, "replan_horizon": 2000.0,
              "replan_min_interval": 0.0, "past_tolerance": 5.0, **params}
    node = PathPlannerNode(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
    client = rclpy.create_node("path_planner_test_client", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(client)
    try:
        yield node, client, ex
    finally:
        ex.shutdown()
        client.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def ros():
    with _planner() as handles:
        yield handles


def _spin_until(ex, cond, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
        if cond():
            return True
    return False


def _publish_until(ex, pub, msg, cond, timeout=5.0):
    """Publish ``msg`` on each spin until ``cond()``: the node's ``odom`` subscription is best
    effort, and a sample sent before it has matched the publisher is not delivered."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        pub.publish(msg)
        ex.spin_once(timeout_sec=0.05)
        if cond():
            return True
    return False


def _call(ex, cli, req, timeout=30.0):
    assert _spin_until(ex, lambda: cli.service_is_ready(), 10.0), "service not available"
    fut = cli.call_async(req)
    assert _spin_until(ex, fut.done, timeout), "no answer"
    return fut.result()


def _req(start, goal, dep=None, seed=-1):
    r = PlanPath.Request()
    r.start = Point(x=float(start[0]), y=float(start[1]), z=float(start[2]))
    r.goal = Point(x=float(goal[0]), y=float(goal[1]), z=float(goal[2]))
    if dep is not None:
        r.departure_time = sec_to_time(dep)
    r.expected_time = 1100.0
    r.edge_id = 7
    r.seed = seed
    return r


def test_service_contract_and_bad_requests(ros):
    node, client, ex = ros
    cli = client.create_client(PlanPath, "plan_path")
    reports, replanned = [], []
    client.create_subscription(PathReport, "path_report", reports.append,
                               QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    client.create_subscription(Path, "path_planner/replanned_path", replanned.append,
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
    pub_odom = client.create_publisher(Odometry, "odom", 10)

    now = node.get_clock().now().nanoseconds * 1e-9
    ok = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30)))
    assert ok.error_code == PlanPath.Response.SUCCESS, ok.error_msg
    assert ok.valid and ok.violation == 0.0 and math.isinf(ok.min_clearance)
    assert ok.length == pytest.approx(3000.0, rel=1e-3)
    assert ok.flight_time == pytest.approx(1000.0, rel=1e-3)
    pts, ts = path_to_arrays(ok.path)
    assert ok.path.header.frame_id == "map"
    np.testing.assert_allclose(pts[0], [0, 0, 30], atol=1e-6)
    np.testing.assert_allclose(pts[-1], [3000, 0, 30], atol=1e-6)
    assert ts[0] == pytest.approx(now, abs=5.0)
    assert np.all(np.diff(ts) > 0)
    # the BBO's convergence (best cost per iteration, elitist: never up), for the report plots
    conv = list(ok.convergence)
    assert len(conv) > 1 and all(b <= a + 1e-9 for a, b in zip(conv, conv[1:])), conv
    # stamps = departure + arc length / speed
    arc = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    np.testing.assert_allclose(ts - ts[0], arc / 3.0, atol=0.05)

    bad = [
        (_req((math.nan, 0, 30), (3000, 0, 30)), "start"),
        (_req((0, 0, 30), (math.inf, 0, 30)), "goal"),
        (_req((5, 5, 5), (5, 5, 5)), "coincide"),
        (_req((0, 0, 30), (3000, 0, 30), dep=now - 100.0), "past"),
        (_req((0, 0, -10), (3000, 0, 30)), "depth"),
        (_req((0, 0, 30), (60000, 0, 30)), "max_leg_length"),
    ]
    for req, word in bad:
        r = _call(ex, cli, req)
        assert r.error_code == PlanPath.Response.INVALID_REQUEST, (word, r.error_msg)
        assert word in r.error_msg
    # still serving, deterministic for a seed
    a1 = _call(ex, cli, _req((0, 0, 30), (2000, 500, 40), seed=5))
    a2 = _call(ex, cli, _req((0, 0, 30), (2000, 500, 40), seed=5))
    assert a1.error_code == PlanPath.Response.SUCCESS
    assert path_to_arrays(a1.path)[0].tolist() == path_to_arrays(a2.path)[0].tolist()
    assert _spin_until(ex, lambda: len(reports) >= 3)
    assert reports[0].edge_id == 7 and reports[0].expected_time == 1100.0
    # PathReport.msg: what PlanPath does not carry is 0 (= unknown); call_no counts the plans
    assert all((r.route_id, r.start_id, r.end_id, r.available_time) == (0, 0, 0, 0.0) for r in reports)
    assert [r.call_no for r in reports[:3]] == [1, 2, 3]
    assert not any(r.replanned_midleg for r in reports)
    assert list(reports[0].convergence) == conv                        # the report carries it too

    # active leg: (0,0,30) -> (3000,0,30) again; then a track appears on its remaining part
    ok = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30)))
    assert ok.valid
    odom = Odometry()
    odom.header.frame_id = "map"
    odom.pose.pose.position = Point(x=100.0, y=0.0, z=30.0)
    assert _publish_until(ex, pub_odom, odom, lambda: node._odom_pos is not None)
    msg = ObstacleTracks()
    msg.header.frame_id = "map"
    msg.header.stamp = node.get_clock().now().to_msg()
    bad_track = ObstacleTrack(track_id=1, kind=ObstacleTrack.KIND_MOVING, radius=float("nan"),
                              confirmed=True)
    tr = ObstacleTrack(track_id=2, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=120.0,
                       radius_sigma=0.0, confirmed=True)
    tr.position = Point(x=1500.0, y=0.0, z=30.0)
    tr.covariance = list(np.diag([4.0, 4.0, 4.0, 0.01, 0.01, 0.01]).reshape(-1))
    msg.tracks = [bad_track, tr]
    n_rep = len(reports)
    pub_tracks.publish(msg)
    assert _spin_until(ex, lambda: len(replanned) >= 1, 20.0), "no mid-leg replan"
    assert node.tracks_dropped >= 1
    p2, t2 = path_to_arrays(replanned[-1])
    np.testing.assert_allclose(p2[0], [100, 0, 30], atol=1e-6)
    np.testing.assert_allclose(p2[-1], [3000, 0, 30], atol=1e-6)
    assert np.min(np.linalg.norm(p2 - [1500, 0, 30], axis=1)) >= 120.0 + 3 * 2.0 - 1e-6
    assert _spin_until(ex, lambda: any(r.replanned_midleg for r in reports[n_rep:]), 5.0)
    # a track that does not touch the active path causes no replan
    n_rp = len(replanned)
    tr.position = Point(x=1500.0, y=2500.0, z=30.0)
    msg.tracks = [tr]
    msg.header.stamp = node.get_clock().now().to_msg()
    pub_tracks.publish(msg)
    v0 = node._tracks_version
    _spin_until(ex, lambda: node._tracks_version > v0 and node._checked_version == node._tracks_version, 5.0)
    assert len(replanned) == n_rp


def test_the_chart_on_obstacles_known_is_planned_around_with_the_tracks(ros):
    """obstacles/known (transient local, what sonar_sim publishes of its STATIC_KNOWN obstacles)
    is planned around from the first path on, together with obstacles/tracks; a new chart
    replaces the old one."""
    from rclpy.qos import DurabilityPolicy
    node, client, ex = ros
    cli = client.create_client(PlanPath, "plan_path")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_known = client.create_publisher(ObstacleTracks, "obstacles/known", latched)
    pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)

    def obstacles(*xy_r):
        msg = ObstacleTracks()
        msg.header.frame_id = "map"
        msg.header.stamp = node.get_clock().now().to_msg()
        for i, (x, y, r) in enumerate(xy_r):
            tr = ObstacleTrack(track_id=i + 1, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=float(r),
                               radius_sigma=0.0, confirmed=True, covariance=[0.0] * 36)
            tr.position = Point(x=float(x), y=float(y), z=30.0)
            msg.tracks.append(tr)
        return msg

    def clearance(resp, x, y, r):
        pts, _ = path_to_arrays(resp.path)
        return float(np.min(np.linalg.norm(pts - [x, y, 30.0], axis=1))) - r

    pub_known.publish(obstacles((1000, 0, 150)))
    assert _spin_until(ex, lambda: len(node._field) == 1, 10.0), "chart not received"
    pub_tracks.publish(obstacles((2000, 0, 100)))
    assert _spin_until(ex, lambda: len(node._field) == 2, 10.0), "tracks not merged with the chart"
    r = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30), seed=1))
    assert r.error_code == PlanPath.Response.SUCCESS and r.valid, r.error_msg
    assert clearance(r, 1000, 0, 150) >= -1e-6 and clearance(r, 2000, 0, 100) >= -1e-6
    assert r.length > 3000.0                                   # it went around both
    pub_known.publish(obstacles())                             # an empty chart replaces it
    assert _spin_until(ex, lambda: len(node._field) == 1, 10.0)
    pub_tracks.publish(obstacles())
    assert _spin_until(ex, lambda: len(node._field) == 0, 10.0)
    r = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30), seed=1))
    assert r.length == pytest.approx(3000.0, rel=1e-3)


def test_a_restarted_estimators_first_messages_do_not_clear_the_tracks(ros):
    """The estimator restarted (pings_processed went down): its empty heartbeat and its first
    tracks do not replace what the old one tracked until it has processed RESTART_WARMUP_PINGS
    pings; a plan meanwhile still goes around the old track."""
    from auv_path_planner.path_planner_node import RESTART_WARMUP_PINGS
    node, client, ex = ros
    cli = client.create_client(PlanPath, "plan_path")
    pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)

    def tracks(pings, *xs):
        msg = ObstacleTracks(pings_processed=pings)
        msg.header.frame_id = "map"
        msg.header.stamp = node.get_clock().now().to_msg()
        for i, x in enumerate(xs):
            tr = ObstacleTrack(track_id=i + 1, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=100.0,
                               radius_sigma=0.0, confirmed=True, covariance=[0.0] * 36)
            tr.position = Point(x=float(x), y=0.0, z=30.0)
            msg.tracks.append(tr)
        return msg

    pub_tracks.publish(tracks(400, 1500))
    assert _spin_until(ex, lambda: len(node._field) == 1, 10.0)
    v = node._tracks_version
    pub_tracks.publish(tracks(0))                               # the new estimator's heartbeat
    assert _spin_until(ex, lambda: node._tracks_version > v, 10.0) and len(node._field) == 1
    r = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30), seed=1))
    assert r.error_code == PlanPath.Response.SUCCESS and r.valid and r.length > 3000.0   # around it
    v = node._tracks_version
    pub_tracks.publish(tracks(RESTART_WARMUP_PINGS))            # warmed up: its tracks alone
    assert _spin_until(ex, lambda: node._tracks_version > v, 10.0) and len(node._field) == 0


def test_stand_off_a_blocked_goal_on_request_and_in_the_legs_midleg_replans(ros):
    """A charted obstacle covers the goal (it never clears): the answer says ``goal_blocked``;
    with ``stand_off`` the path stops short of the keep-out (valid, SUCCESS, the reason in
    error_msg) instead of ending inside it, and the leg's mid-leg replans stand off too."""
    from rclpy.qos import DurabilityPolicy
    node, client, ex = ros
    cli = client.create_client(PlanPath, "plan_path")
    replanned = []
    client.create_subscription(Path, "path_planner/replanned_path", replanned.append,
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub_known = client.create_publisher(ObstacleTracks, "obstacles/known", QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
    pub_odom = client.create_publisher(Odometry, "odom", 10)

    def obstacles(x, r):
        msg = ObstacleTracks()
        msg.header.frame_id = "map"
        msg.header.stamp = node.get_clock().now().to_msg()
        tr = ObstacleTrack(track_id=int(x), kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=float(r),
                           radius_sigma=0.0, confirmed=True, covariance=[0.0] * 36)
        tr.position = Point(x=float(x), y=0.0, z=30.0)
        msg.tracks.append(tr)
        return msg

    pub_known.publish(obstacles(3000.0, 150.0))
    assert _spin_until(ex, lambda: len(node._field) == 1, 10.0), "chart not received"
    into = _call(ex, cli, _req((0, 0, 30), (3000, 0, 30), seed=1))
    assert into.error_code == PlanPath.Response.NO_COLLISION_FREE_PATH and into.goal_blocked
    req = _req((0, 0, 30), (3000, 0, 30), seed=1)
    req.stand_off = True
    off = _call(ex, cli, req)
    assert off.error_code == PlanPath.Response.SUCCESS and off.valid and off.goal_blocked
    assert "standing off" in off.error_msg and "obstacle id 3000" in off.error_msg
    end = path_to_arrays(off.path)[0][-1]
    assert np.linalg.norm(end - [3000, 0, 30]) >= 150.0 and off.min_clearance > 0.0
    odom = Odometry()
    odom.header.frame_id = "map"
    odom.pose.pose.position = Point(x=100.0, y=0.0, z=30.0)
    assert _publish_until(ex, pub_odom, odom, lambda: node._odom_pos is not None)
    pub_tracks.publish(obstacles(1500.0, 120.0))                 # a track across the stand-off path
    assert _spin_until(ex, lambda: len(replanned) >= 1, 20.0), "no mid-leg replan"
    pts, _ = path_to_arrays(replanned[-1])
    assert np.linalg.norm(pts[-1] - [3000, 0, 30]) >= 150.0           # it stands off again
    assert np.min(np.linalg.norm(pts - [1500, 0, 30], axis=1)) >= 120.0 - 1e-6


def test_plans_with_seed_minus_one_draw_on_one_stream_seeded_at_start():
    """Request seed -1 (mid-leg replans, the manager's retries): every plan draws on the node's
    one random stream, seeded once from parameter ``seed``. Two such plans of one problem are two
    searches (they used to restart from ``seed`` each, so a retry repeated the failed search),
    and a node started again with the same seed plans the same sequence."""
    from rclpy.qos import DurabilityPolicy
    runs = []
    for _ in range(2):
        with _planner(seed=3) as (node, client, ex):
            cli = client.create_client(PlanPath, "plan_path")
            pub = client.create_publisher(ObstacleTracks, "obstacles/known", QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            chart = ObstacleTracks()
            chart.header.frame_id = "map"
            tr = ObstacleTrack(track_id=1, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=150.0,
                               radius_sigma=0.0, confirmed=True, covariance=[0.0] * 36)
            tr.position = Point(x=1000.0, y=0.0, z=30.0)
            chart.tracks.append(tr)
            pub.publish(chart)
            assert _spin_until(ex, lambda: len(node._field) == 1, 10.0), "chart not received"
            plans = [_call(ex, cli, _req((0, 0, 30), (3000, 0, 30))) for _ in range(3)]
            assert all(p.error_code == PlanPath.Response.SUCCESS and p.valid for p in plans)
            runs.append([path_to_arrays(p.path)[0].tolist() for p in plans])
    first, again = runs
    assert first[0] != first[1] and first[1] != first[2]          # a new search each time
    assert first == again                                         # the same stream after a restart
def test_busy_is_true_while_a_plan_is_computed_and_false_after(ros):
    """path_planner/busy (transient local): false at rest, true during each plan, false after
    (vehicle_sim slows its clock meanwhile)."""
    from rclpy.qos import DurabilityPolicy
    from std_msgs.msg import Bool
    node, client, ex = ros
    seen: list[bool] = []
    client.create_subscription(Bool, "path_planner/busy", lambda m: seen.append(bool(m.data)),
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                          durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert _spin_until(ex, lambda: bool(seen), 10.0)
    assert seen == [False]                      # latched rest state
    cli = client.create_client(PlanPath, "plan_path")
    for k in range(2):
        r = _call(ex, cli, _req((0, 0, 30), (2000, 0, 30)))
        assert r.error_code == PlanPath.Response.SUCCESS
        assert _spin_until(ex, lambda: len(seen) >= 3 + 2 * k, 5.0)
    assert seen == [False, True, False, True, False]


def _active_leg(node, client, ex, odom_x: float, dep=None):
    """An active leg (0, 0, 30) -> (3000, 0, 30) departing at ``dep`` (None: now), the vehicle's
    odometry at x = ``odom_x``. Returns (replanned paths received, publish_track(x): a confirmed
    static 100 m track at x, waited for until the node has it)."""
    replanned = []
    client.create_subscription(Path, "path_planner/replanned_path", replanned.append,
                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
    pub_odom = client.create_publisher(Odometry, "odom", 10)
    cli = client.create_client(PlanPath, "plan_path")
    assert _call(ex, cli, _req((0, 0, 30), (3000, 0, 30), dep=dep)).valid
    odom = Odometry()
    odom.pose.pose.position = Point(x=float(odom_x), y=0.0, z=30.0)
    assert _publish_until(ex, pub_odom, odom, lambda: node._odom_pos is not None)

    def publish_track(x):
        msg = ObstacleTracks()
        msg.header.stamp = node.get_clock().now().to_msg()
        tr = ObstacleTrack(track_id=2, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=100.0,
                           radius_sigma=0.0, confirmed=True)
        tr.position = Point(x=float(x), y=0.0, z=30.0)
        tr.covariance = list(np.diag([1.0, 1.0, 1.0, 0.01, 0.01, 0.01]).reshape(-1))
        msg.tracks = [tr]
        v0 = node._tracks_version
        pub_tracks.publish(msg)
        assert _spin_until(ex, lambda: node._tracks_version > v0, 5.0)
    return replanned, publish_track


def test_midleg_replan_only_for_a_cut_within_the_horizon_and_not_too_often():
    """replan_horizon: a keep-out cut beyond it causes no replan (re-checked later), one within it
    does; replan_min_interval: no second replan of the leg before it has passed."""
    with _planner(replan_horizon=200.0, replan_min_interval=3600.0) as (node, client, ex):
        replanned, publish_track = _active_leg(node, client, ex, odom_x=0.0)
        publish_track(2000.0)          # cut ~630 s ahead at 3 m/s: beyond the 200 s horizon
        assert _spin_until(ex, lambda: node._checked_version == node._tracks_version, 5.0)
        assert replanned == []
        publish_track(400.0)           # cut ~100 s ahead: replanned
        assert _spin_until(ex, lambda: len(replanned) == 1, 20.0), "no mid-leg replan"
        publish_track(1000.0)          # the replan may cut this one, but the interval is 1 h
        _spin_until(ex, lambda: False, 1.0)
        assert len(replanned) == 1 and node._checked_version < node._tracks_version


def test_midleg_check_looks_ahead_of_the_vehicle_not_of_its_plan_stamps():
    """The active leg is checked from the vehicle's odometry on, flown from now: a vehicle far
    behind its plan (here the plan departed 800 s ago: its stamps put the vehicle at 2400 m, the
    odometry at 300 m) with a keep-out 200 m ahead of it gets a replan from its position (the
    stamps of that stretch lie 600 s in the past; the check by stamps missed it)."""
    with _planner(replan_horizon=200.0, past_tolerance=1e6) as (node, client, ex):
        now = node.get_clock().now().nanoseconds * 1e-9
        replanned, publish_track = _active_leg(node, client, ex, odom_x=300.0, dep=now - 800.0)
        publish_track(600.0)
        assert _spin_until(ex, lambda: len(replanned) == 1, 20.0), "no mid-leg replan"
        pts, _ = path_to_arrays(replanned[0])
        assert np.linalg.norm(pts[0] - [300.0, 0.0, 30.0]) < 1.0          # from the vehicle
        assert float(np.min(np.linalg.norm(pts - [600.0, 0.0, 30.0], axis=1))) >= 100.0 - 1e-6


def test_hold_guard_sends_a_retreat_to_a_vehicle_holding_in_the_way_of_a_track():
    """A vehicle holding still (odom speed 0) with a moving track coming over it gets a checked
    straight retreat on path_planner/evasion_path; a vehicle on the move, or not threatened, none."""
    with _planner(hold_time=0.5, evade_interval=0.2, evade_horizon=120.0, replan_checks=False) as (node, client, ex):
        evasions = []
        client.create_subscription(Path, "path_planner/evasion_path", evasions.append,
                                   QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        pub_tracks = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
        pub_odom = client.create_publisher(Odometry, "odom", 10)

        def odom(speed):
            msg = Odometry()
            msg.pose.pose.position = Point(x=0.0, y=0.0, z=30.0)
            msg.twist.twist.linear.x = float(speed)
            pub_odom.publish(msg)

        def track(x, vx):
            msg = ObstacleTracks()
            msg.header.stamp = node.get_clock().now().to_msg()
            tr = ObstacleTrack(track_id=5, kind=ObstacleTrack.KIND_MOVING, radius=50.0, radius_sigma=0.0,
                               confirmed=True, process_noise=1e-6, position_diffusion=1e-6)
            tr.position = Point(x=float(x), y=0.0, z=30.0)
            tr.velocity.x = float(vx)
            tr.covariance = list(np.diag([1.0, 1.0, 1.0, 1e-4, 1e-4, 1e-4]).reshape(-1))
            msg.tracks = [tr]
            v0 = node._tracks_version
            pub_tracks.publish(msg)
            assert _spin_until(ex, lambda: node._tracks_version > v0, 5.0)

        track(1500.0, 1.0)                   # far and moving away: no threat
        odom(0.0)
        assert _spin_until(ex, lambda: node._still_since == node._still_since, 5.0)   # holding
        _spin_until(ex, lambda: False, 1.5)
        assert evasions == []
        odom(1.0)                            # on the move: not holding, whatever comes
        assert _spin_until(ex, lambda: math.isnan(node._still_since), 5.0)
        track(150.0, -1.0)                   # over the held position in about 100 s
        _spin_until(ex, lambda: False, 1.5)
        assert evasions == []
        odom(0.0)
        assert _spin_until(ex, lambda: len(evasions) == 1, 10.0), "no evasion path"
        pts, times = path_to_arrays(evasions[0])
        np.testing.assert_allclose(pts[0], [0.0, 0.0, 30.0], atol=1e-6)
        assert np.linalg.norm(pts[-1] - pts[0]) >= 100.0 - 1e-6 and np.allclose(pts[:, 2], 30.0)
        assert np.all(np.diff(times) > 0) and node.evasions == 1
        # the retreat's end is clear of the track's predicted keep-out for the horizon
        with node._lock:
            field = node._field
        th = times[-1] + np.arange(0.0, 121.0, 5.0)
        assert float(np.min(field.clearance(np.broadcast_to(pts[-1], (th.size, 3)), th))) >= 10.0
        # no mission runs (the manager says DONE): the guard rests; a running one wakes it
        pub_status = client.create_publisher(MissionStatus, "mission/status", QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        pub_status.publish(MissionStatus(state=MissionStatus.STATE_DONE))
        assert _spin_until(ex, lambda: node._mission_runs is False, 5.0)
        odom(1.0)
        odom(0.0)                            # holding again, the track still coming
        _spin_until(ex, lambda: False, 1.5)
        assert len(evasions) == 1 and node.evasions == 1
        pub_status.publish(MissionStatus(state=MissionStatus.STATE_FOLLOWING))
        assert _spin_until(ex, lambda: len(evasions) == 2, 10.0), "no evasion path in a mission"
        # the manager dies mid-mission: its FOLLOWING stays the last status, but no node publishes
        # mission/status any more, so no one would fly a retreat: the guard rests
        client.destroy_publisher(pub_status)
        assert _spin_until(ex, lambda: node.count_publishers("mission/status") == 0, 10.0)
        odom(1.0)
        odom(0.0)
        assert _spin_until(ex, lambda: node._manager_gone, 10.0), "the guard did not see the manager gone"
        assert len(evasions) == 2 and node._mission_runs is True


def test_tracks_of_no_processed_ping_are_reported(ros):
    """Tracks from an estimator that has processed no sonar ping yet (its heartbeat before its
    sonar/contacts subscription matched): diagnostics WARN, and a plan says it is blind; the
    first processed ping clears it. A main job waits on this (bringup.wait_sensing)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from auv_path_planner import path_planner_node as mod
    node, client, ex = ros
    diags, said = [], []
    client.create_subscription(DiagnosticArray, "diagnostics", diags.append, 10)
    pub = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
    node._warn.log = said.append
    assert _spin_until(ex, lambda: pub.get_subscription_count() > 0)

    def diag_after(pings):
        pub.publish(ObstacleTracks(pings_processed=pings))
        assert _spin_until(ex, lambda: node._estimator_pings == pings)
        diags.clear()
        node._publish_diagnostics()
        assert _spin_until(ex, lambda: diags)
        return diags[-1].status[0]
    st = diag_after(0)
    assert st.level == DiagnosticStatus.WARN and st.message == mod.BLIND
    assert {v.key: v.value for v in st.values}["estimator_pings"] == "0"
    r = _call(ex, client.create_client(PlanPath, "plan_path"), _req((0, 0, 30), (500, 0, 30)))
    assert r.error_code == PlanPath.Response.SUCCESS, r.error_msg
    assert any(mod.BLIND in line and "sonar/contacts" in line for line in said), said
    st = diag_after(4)
    assert st.level == DiagnosticStatus.OK
    assert {v.key: v.value for v in st.values}["estimator_pings"] == "4"


def test_stale_tracks_are_reported(ros, monkeypatch):
    """obstacles/tracks stopping (a dead obstacle_estimator) is said once in the diagnostics and
    the log, and cleared by the next message; before, a dead estimator was silent and every plan
    went on with its last tracks."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from auv_path_planner import path_planner_node as mod
    node, client, ex = ros
    diags = []
    client.create_subscription(DiagnosticArray, "diagnostics", diags.append, 10)
    pub = client.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
    node._publish_diagnostics()
    assert _spin_until(ex, lambda: diags)
    assert diags[-1].status[0].level == DiagnosticStatus.OK     # no message yet: not stale
    assert _spin_until(ex, lambda: pub.get_subscription_count() > 0)
    pub.publish(ObstacleTracks())
    assert _spin_until(ex, lambda: math.isfinite(node._tracks_wall))
    node._check_tracks_age()
    assert not node._tracks_stale
    monkeypatch.setattr(node, "_tracks_age", lambda: mod.TRACKS_STALE + 1.0)     # (time itself runs on)
    node._check_tracks_age()
    assert node._tracks_stale
    node._publish_diagnostics()
    assert _spin_until(ex, lambda: diags[-1].status[0].level == DiagnosticStatus.WARN)
    assert "obstacle tracks stale" in diags[-1].status[0].message
    monkeypatch.undo()
    pub.publish(ObstacleTracks())
    assert _spin_until(ex, lambda: not node._tracks_stale)
