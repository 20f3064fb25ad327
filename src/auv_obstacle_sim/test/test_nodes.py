"""In-process rclpy contract tests of the three nodes (ROS_DOMAIN_ID 33): bad input over topics
is dropped and counted, never crashes a callback; outputs have the documented frames."""
import contextlib
import math
import time
import uuid

import pytest
import rclpy
from auv_interfaces.msg import ObstacleTracks, SonarContact, SonarContacts
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from auv_obstacle_sim.conversions import (quaternion_from_yaw_pitch, sec_to_stamp,
                                          yaw_pitch_from_quaternion)

DOMAIN = 33
SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def ctx():
    c = Context()
    rclpy.init(context=c, domain_id=DOMAIN)
    try:
        yield c
    finally:
        rclpy.try_shutdown(context=c)


def _spin_until(ex, pred, timeout=10.0):
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "timed out"
        ex.spin_once(timeout_sec=0.02)


def test_quaternion_roundtrip():
    for yaw, pitch in ((0.3, 0.1), (-2.5, -0.4), (math.pi / 2, 0.0)):
        y, p = yaw_pitch_from_quaternion(quaternion_from_yaw_pitch(yaw, pitch))
        assert y == pytest.approx(yaw) and p == pytest.approx(pitch)


def _contacts(t, ping_id, ranges):
    m = SonarContacts()
    m.header.stamp = sec_to_stamp(t)
    m.header.frame_id = "sonar"
    m.ping_id = ping_id
    m.sensor_pose.position = Point(x=0.0, y=0.0, z=50.0)
    m.sensor_pose.orientation.w = 1.0
    m.world_frame_id = "map"
    m.max_range, m.horizontal_fov, m.vertical_fov = 150.0, 2.0, 0.4
    m.contacts = [SonarContact(range=float(r), bearing=0.1, elevation=0.0, radius=3.0, range_sigma=0.3,
                               bearing_sigma=0.01, elevation_sigma=0.01, radius_sigma=0.5, intensity=1.0)
                  for r in ranges]
    return m


def test_estimator_node_counts_bad_input_and_keeps_tracking(ctx, monkeypatch):
    from auv_obstacle_sim import obstacle_estimator_node as mod
    from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
    est = _make(ObstacleEstimatorNode, ctx)
    probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(est)
    ex.add_node(probe)
    out: list[ObstacleTracks] = []
    diags: list[DiagnosticArray] = []
    probe.create_subscription(ObstacleTracks, "obstacles/tracks", out.append, 10)
    probe.create_subscription(DiagnosticArray, "diagnostics", diags.append, 10)
    pub = probe.create_publisher(SonarContacts, "sonar/contacts", SENSOR)
    try:
        _spin_until(ex, lambda: pub.get_subscription_count() > 0)
        t0 = float(int(time.time()))                       # the node is on the system clock
        for k in range(1, 8):
            pub.publish(_contacts(t0 + k, k, [60.0, float("nan"), -3.0]))   # 2 bad contacts each
            _spin_until(ex, lambda: len(out) >= k)
        pub.publish(_contacts(t0 + 3.0, 99, [60.0]))       # out of order
        pub.publish(_contacts(t0 + 7.0, 7, [60.0]))        # duplicate stamp
        pub.publish(_contacts(t0 + 8.0, 8, [60.0]))        # good
        _spin_until(ex, lambda: len(out) >= 8)
        last = out[-1]
        assert last.contacts_dropped == 14 and last.pings_dropped == 2 and last.pings_processed == 8
        conf = [t for t in last.tracks if t.confirmed]
        assert len(conf) == 1 and last.header.frame_id == "map"
        assert conf[0].position.x == pytest.approx(60.0 * math.cos(0.1), abs=0.5)
        assert len(conf[0].covariance) == 36 and conf[0].hits == 8
        _spin_until(ex, lambda: bool(diags), timeout=5.0)
        keys = {kv.key: kv.value for kv in diags[-1].status[0].values}
        assert keys["contacts_nonfinite"] == "7" and keys["contacts_bad_range"] == "7"
        assert keys["callback_errors"] == "0"
        st = diags[-1].status[0]        # WARN naming what grew lately, OK once it is DIAG_RECENT old
        # which node (two vehicles' graphs in namespaces tell their diagnostics apart by it)
        assert st.name == "obstacle_estimator" and st.hardware_id == "/obstacle_estimator"
        assert st.level in (1, b"\x01") and "contacts_nonfinite +7" in st.message and "pings_duplicate +1" in st.message
        monkeypatch.setattr(mod, "DIAG_RECENT", 0.0)
        n = len(diags)
        est._on_diag()
        _spin_until(ex, lambda: len(diags) > n, timeout=5.0)
        assert diags[-1].status[0].level in (0, b"\x00") and diags[-1].status[0].message == "ok"
    finally:
        ex.shutdown()
        est.destroy_node()
        probe.destroy_node()


def test_estimator_sends_a_message_after_every_wall_second_without_one(ctx):
    """The heartbeat path_planner's stale-tracks warning relies on: with no track, and with a
    max_tracks_rate below 1 Hz while pings arrive, a (possibly empty) tracks message follows
    a wall second without one; none right after one."""
    from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
    est = _make(ObstacleEstimatorNode, ctx, max_tracks_rate=0.1)
    with _spun(est, ctx) as (probe, ex):
        out: list[ObstacleTracks] = []
        probe.create_subscription(ObstacleTracks, "obstacles/tracks", out.append, 10)
        _spin_until(ex, lambda: est.tracks_pub.get_subscription_count() > 0)
        est._last_tracks = 0.0                  # nothing sent for long: the heartbeat, empty
        est._on_silence()
        _spin_until(ex, lambda: len(out) >= 1)
        assert list(out[-1].tracks) == []
        n = len(out)
        est._on_silence()                       # right after one: nothing
        ex.spin_once(timeout_sec=0.1)
        assert len(out) == n
        est._last_tracks -= 1.0                 # a wall second later (the 0.1 Hz rate sent nothing)
        est._on_silence()
        _spin_until(ex, lambda: len(out) > n)


def _make(cls, ctx, **params):
    """The node class bound to the test context, with parameter overrides."""
    return cls(context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])


@contextlib.contextmanager
def _spun(node, ctx):
    """(probe node, executor spinning both) for ``node``; all destroyed on exit."""
    probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(probe)
    try:
        yield probe, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        probe.destroy_node()


def test_vehicle_sim_node_drops_bad_paths_and_follows_good_ones(ctx):
    from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
    veh = _make(VehicleSimNode, ctx, time_scale=100.0, initial_position=[0.0, 0.0, 10.0])
    probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(veh)
    ex.add_node(probe)
    odoms: list[Odometry] = []
    probe.create_subscription(Odometry, "odom", odoms.append, 10)
    pub = probe.create_publisher(Path, "local_path", LATCHED)
    try:
        bad = Path()
        p = PoseStamped()
        p.pose.position = Point(x=float("nan"), y=0.0, z=0.0)
        bad.poses = [p]
        pub.publish(bad)
        _spin_until(ex, lambda: veh.paths_dropped == 1)
        good = Path()
        for y in (0.0, 500.0):           # east
            ps = PoseStamped()
            ps.pose.position = Point(x=0.0, y=y, z=10.0)
            good.poses.append(ps)
        pub.publish(good)
        _spin_until(ex, lambda: veh.paths_received == 1)
        _spin_until(ex, lambda: bool(odoms) and odoms[-1].pose.pose.position.y > 30.0)
        o = odoms[-1]
        assert o.header.frame_id == "map" and o.child_frame_id == "base_link"
        # the twist in base_link FRD (REP 105): forward at 3 m/s, heading east
        tw = o.twist.twist.linear
        assert (tw.x, tw.y, tw.z) == pytest.approx((3.0, 0.0, 0.0), abs=1e-6)
        assert 2.0 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w) == pytest.approx(math.pi / 2)
        # a path of no poses (a mission's end): no path, the vehicle holds where it is
        pub.publish(Path())
        _spin_until(ex, lambda: veh.paths_received == 2)
        n = len(odoms)
        _spin_until(ex, lambda: len(odoms) > n + 20)
        held = [o.pose.pose.position.y for o in odoms[n + 10:]]
        assert veh.paths_dropped == 1 and max(held) - min(held) < 1e-6 and 30.0 < held[0] < 500.0
        assert not veh.get_parameter("use_sim_time").value
        # the clock's source stays on the wall clock at run time too (ros2 param set)
        from rclpy.parameter import Parameter
        r = veh.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])[0]
        assert not r.successful and "drives /clock" in r.reason
        assert not veh.get_parameter("use_sim_time").value
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def _clock_probe(ctx):
    """A vehicle_sim at 100x (1x idle, 50 / 10 Hz clock, busy_timeout 3 s), a probe node that
    records the /clock stamps, and an executor spinning both."""
    from rosgraph_msgs.msg import Clock
    from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
    veh = _make(VehicleSimNode, ctx, time_scale=100.0, idle_time_scale=1.0, clock_rate=50.0,
                idle_clock_rate=10.0, busy_timeout=3.0)
    probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(veh)
    ex.add_node(probe)
    stamps: list[float] = []
    probe.create_subscription(Clock, "/clock", lambda m: stamps.append(m.clock.sec + m.clock.nanosec * 1e-9),
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    return veh, probe, ex, stamps


def test_vehicle_sim_clock_runs_at_idle_scale_while_the_path_planner_is_busy(ctx):
    """path_planner/busy true -> /clock advances at idle_time_scale (a mid-leg replan costs the
    mission real time, not time_scale x that), published at idle_clock_rate (the planners get the
    CPU the other nodes spend on /clock and odom); false -> at time_scale and clock_rate; a busy
    older than busy_timeout is ignored."""
    from std_msgs.msg import Bool
    veh, probe, ex, stamps = _clock_probe(ctx)
    busy = probe.create_publisher(Bool, "path_planner/busy", LATCHED)

    def steps(n=8):          # the last n steps (messages already queued before the switch skipped)
        stamps.clear()
        _spin_until(ex, lambda: len(stamps) > n + 3)
        return [b - a for a, b in zip(stamps[3:], stamps[4:])]

    def at(scale, d, rate=50.0):   # each step is scale x the wall time since the last message:
        # nominally scale / rate; one 50 Hz tick covers at most MAX_TICK_LAG (3) periods, so a
        # full-scale step is at most 3 periods' worth and an idle one 1 / rate + 3 periods
        top = 3.0 * scale / 50.0 + (scale / rate if rate < 50.0 else 0.0)
        assert all(0.0 <= x <= top + 1e-9 for x in d), d
        assert 0.5 * scale / rate <= sum(d) / len(d) <= 2.0 * scale / rate, d
    try:
        at(100.0, steps())
        assert dict(veh.slow_wall) == {"planning": 0.0, "busy": 0.0, "task_end": 0.0, "sensing": 0.0}
        busy.publish(Bool(data=True))
        _spin_until(ex, lambda: veh.slow_cause() is not None)
        at(1.0, steps(), rate=10.0)
        busy.publish(Bool(data=False))
        _spin_until(ex, lambda: veh.slow_cause() is None)
        slow = dict(veh.slow_wall)                                    # the 8+ slow steps seen
        assert slow["busy"] >= 8 / 10.0 * 0.5 and slow["planning"] == 0.0
        at(100.0, steps())
        busy.publish(Bool(data=True))                                  # a planner that dies busy
        _spin_until(ex, lambda: veh.slow_cause() is not None)
        _spin_until(ex, lambda: veh.slow_cause() is None, timeout=10.0)  # ignored after 3 s
        at(100.0, steps())
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def _stamped_sender(probe, msg_type, topic: str, frame: str):
    """The probe's publisher of ``msg_type`` on ``topic`` and ``send(t)``: an empty message whose
    header is stamped ``t`` [s] in ``frame``."""
    pub = probe.create_publisher(msg_type, topic, 10)

    def send(t):
        m = msg_type()
        m.header.stamp, m.header.frame_id = sec_to_stamp(t), frame
        pub.publish(m)
    return pub, send


def _assert_clock_idle(ex, veh, wall: float = 0.5) -> None:
    """Spinning ``wall`` s advances the 100x clock as 1x does (under 3 s, not 50 s)."""
    t_slow, t0 = veh.sim_time, time.monotonic()
    while time.monotonic() - t0 < wall:
        ex.spin_once(timeout_sec=0.02)
    assert veh.sim_time - t_slow < 3.0


def test_vehicle_sim_clock_runs_at_idle_scale_while_the_obstacle_tracks_lag_behind_it(ctx):
    """obstacles/tracks stamped more than max_sensing_lag (5 s) behind the clock -> idle_time_scale
    until a message stamped near the clock comes (the estimator caught up with the sonar); tracks
    that stop coming (a dead estimator) are ignored after busy_timeout (3 s)."""
    from auv_interfaces.msg import ObstacleTracks
    veh, probe, ex, stamps = _clock_probe(ctx)
    _, send = _stamped_sender(probe, ObstacleTracks, "obstacles/tracks", "map")
    try:
        _spin_until(ex, lambda: veh.sim_time > 50.0)
        assert veh.slow_cause() is None                       # no tracks yet: nothing to wait for
        # the stamp read from the serialized header, to the nanosecond (not spinning: the clock stands)
        from rclpy.serialization import serialize_message
        m = ObstacleTracks()
        m.header.stamp = sec_to_stamp(veh.sim_time - 12.345678)
        raw = serialize_message(m)
        veh._on_tracks(raw)
        assert veh.tracks_lag == pytest.approx(12.345678, abs=1e-6)
        veh._on_tracks(b"\x01" + raw[1:])                     # not an encapsulation we know: ignored
        veh._on_tracks(raw[:6])
        assert veh.tracks_lag == pytest.approx(12.345678, abs=1e-6)
        veh.tracks_lag = math.nan
        send(veh.sim_time - 40.0)
        _spin_until(ex, lambda: veh.slow_cause() == "sensing")
        assert 40.0 - 1e-6 <= veh.tracks_lag < 46.0            # a few 2 s ticks between send and take
        _assert_clock_idle(ex, veh)
        send(veh.sim_time - 0.5)
        _spin_until(ex, lambda: veh.slow_cause() is None)
        assert veh.slow_wall["sensing"] > 0.4 and veh.slow_wall["busy"] == 0.0
        # tracks on another clock (path_planner drops them, 600 s): they do not slow the clock
        veh.tracks_lag, veh.tracks_wall = 1000.0, time.monotonic()
        assert veh.slow_cause() is None
        send(veh.sim_time - 40.0)                              # then the estimator dies
        _spin_until(ex, lambda: veh.slow_cause() == "sensing")
        _spin_until(ex, lambda: veh.slow_cause() is None, timeout=10.0)
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def test_vehicle_sim_clock_runs_at_idle_scale_while_the_sonar_pings_stop(ctx):
    """A sonar/contacts ping older than max_sensing_lag (5 s) -> idle_time_scale (a sonar whose
    callbacks stalled: at 100x the clock would run on 100 s a wall second without a ping), until a
    ping stamped near the clock comes; a sonar that stops for good (dead) is ignored after
    busy_timeout (3 s), and one that leaves the graph at once; none at all means no check."""
    from auv_interfaces.msg import SonarContacts
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header
    from auv_obstacle_sim.vehicle_sim_node import header_stamp
    veh, probe, ex, stamps = _clock_probe(ctx)
    pings, ping = _stamped_sender(probe, SonarContacts, "sonar/contacts", "base_link")
    try:
        m = SonarContacts()
        m.header.stamp = sec_to_stamp(1234.5678)
        assert header_stamp(serialize_message(m)) == pytest.approx(1234.5678, abs=1e-6)
        assert header_stamp(b"\x01\x00") is None and header_stamp(b"") is None
        assert header_stamp(b"\x00\x03" + serialize_message(m)[2:]) is None     # parameter-list CDR
        _spin_until(ex, lambda: veh.sim_time > 50.0)
        assert veh.slow_cause() is None                       # no sonar: nothing to wait for
        # a slow sonar (pings 6-10 s apart, max_sensing_lag 5 s): late only beyond lag + its last period
        t = veh.sim_time              # (not spinning: the clock stands)
        for behind, cause in ((30.0, "sensing"), (22.0, "sensing"), (12.0, None), (6.0, None)):
            veh._on_ping(serialize_message(SonarContacts(header=Header(stamp=sec_to_stamp(t - behind)))))
            assert veh.slow_cause() == cause, behind
        assert veh.ping_period == pytest.approx(6.0)
        veh.ping_stamp, veh.ping_wall, veh.ping_period = math.nan, math.nan, 0.0
        ping(veh.sim_time)
        _spin_until(ex, lambda: veh.ping_stamp > 0.0)
        _spin_until(ex, lambda: veh.slow_cause() == "sensing")   # then no further ping
        _assert_clock_idle(ex, veh)
        assert veh.sim_time - veh.ping_stamp < 12.0            # the clock did not run away from the ping
        ping(veh.sim_time)                                     # the sonar pings again
        _spin_until(ex, lambda: veh.slow_cause() is None)
        assert veh.slow_wall["sensing"] > 0.4
        _spin_until(ex, lambda: veh.slow_cause() == "sensing")  # and stops for good
        _spin_until(ex, lambda: veh.slow_cause() is None, timeout=10.0)
        t_fast = veh.sim_time
        _spin_until(ex, lambda: veh.sim_time > t_fast + 50.0, timeout=5.0)   # 100x again
        ping(veh.sim_time)                                     # a sonar that leaves the graph
        _spin_until(ex, lambda: veh.slow_cause() == "sensing")
        t0 = time.monotonic()
        probe.destroy_publisher(pings)
        _spin_until(ex, lambda: veh.slow_cause() is None, timeout=10.0)
        assert time.monotonic() - t0 < 2.0                     # at once, not after busy_timeout (3 s)
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def test_vehicle_sim_clock_runs_at_idle_scale_while_the_manager_plans_holding_or_moving(ctx):
    """mission/status PLANNING_ROUTE / PLANNING_PATH / REPLANNING -> idle_time_scale, with the
    vehicle holding and with it still on a path (a retreat the task's end overtook: at 200x it
    flew on for the minute a route plan stood for); FOLLOWING -> time_scale."""
    from auv_interfaces.msg import MissionStatus
    veh, probe, ex, stamps = _clock_probe(ctx)
    status = probe.create_publisher(MissionStatus, "mission/status", LATCHED)
    local = probe.create_publisher(Path, "local_path", LATCHED)
    path = Path()
    path.header.frame_id = "map"
    for x in (0.0, 5000.0):
        p = PoseStamped()
        p.pose.position.x = x
        path.poses.append(p)
    try:
        _spin_until(ex, lambda: len(stamps) > 3)
        for state in (MissionStatus.STATE_PLANNING_ROUTE, MissionStatus.STATE_PLANNING_PATH,
                      MissionStatus.STATE_REPLANNING):
            status.publish(MissionStatus(state=state))
            _spin_until(ex, lambda: veh.slow_cause() == "planning")
            status.publish(MissionStatus(state=MissionStatus.STATE_FOLLOWING))
            _spin_until(ex, lambda: veh.slow_cause() is None)
        local.publish(path)                                   # on the move now
        _spin_until(ex, lambda: veh.paths_received == 1)
        _spin_until(ex, lambda: veh.vehicle.state().distance_along > 0.0)
        status.publish(MissionStatus(state=MissionStatus.STATE_REPLANNING))
        _spin_until(ex, lambda: veh.slow_cause() == "planning")
        before = veh.slow_wall["planning"]
        _spin_until(ex, lambda: veh.slow_wall["planning"] > before + 0.2)
        assert not veh.vehicle.done
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def test_vehicle_sim_clock_stops_at_the_task_end_until_the_manager_moves_on(ctx):
    """mission/status task_end_time T (a task or hold in progress): at time_scale the clock stops
    exactly at T (a /clock of T, never one past it at full scale), then runs at idle_time_scale
    until a status without a task end arrives (then time_scale again), or for busy_timeout at most
    (a manager that died in a task)."""
    from auv_interfaces.msg import MissionStatus
    veh, probe, ex, stamps = _clock_probe(ctx)
    status = probe.create_publisher(MissionStatus, "mission/status", LATCHED)

    def following(task_end: float) -> MissionStatus:
        return MissionStatus(state=MissionStatus.STATE_FOLLOWING, task_end_time=task_end)

    try:
        _spin_until(ex, lambda: len(stamps) > 3)
        end = veh.sim_time + 100.0                    # 1 s of wall at 100x
        status.publish(following(end))
        _spin_until(ex, lambda: veh.slow_cause() == "task_end")
        before = len(stamps)
        _spin_until(ex, lambda: len(stamps) > before + 5)
        assert any(abs(s - end) < 1e-6 for s in stamps), (end, stamps[-20:])
        fast = [s for s in stamps if s < end - 1e-6]
        after = [s for s in stamps if s > end + 1e-6]
        assert fast and after and max(after) - end < 2.0, (end, after)   # ~1 s per wall s after T
        status.publish(following(0.0))                # the manager moved on: no task end
        _spin_until(ex, lambda: veh.slow_cause() is None)
        t0 = veh.sim_time
        _spin_until(ex, lambda: veh.sim_time > t0 + 30.0)                  # full scale again
        before = veh.slow_wall["task_end"]
        status.publish(following(veh.sim_time + 1.0))                     # a manager that dies in it
        _spin_until(ex, lambda: veh.slow_cause() == "task_end")
        _spin_until(ex, lambda: veh.slow_cause() is None, timeout=10.0)   # ignored after 3 s
        assert 2.9 <= veh.slow_wall["task_end"] - before <= 4.0, veh.slow_wall
        assert veh.slow_wall["planning"] == 0.0
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def test_vehicle_sim_advance_stops_the_clock_at_the_task_end(ctx):
    """advance(): a tick that would pass the task's end lands on it exactly; the next ticks run
    at idle_time_scale; without a task end, time_scale."""
    from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
    veh = _make(VehicleSimNode, ctx, time_scale=200.0, idle_time_scale=1.0, busy_timeout=3.0)
    try:
        veh.sim_time, veh.task_end = 100.0, 101.5
        assert veh.advance(0.01) is None and veh.sim_time == 101.5     # not 102.0
        assert veh.advance(0.01) == "task_end" and veh.sim_time == pytest.approx(101.51)
        veh.task_end = math.nan
        assert veh.advance(0.01) is None and veh.sim_time == pytest.approx(103.51)
        assert veh.slow_wall["task_end"] == pytest.approx(0.01)
    finally:
        veh.destroy_node()


def test_vehicle_sim_reports_its_wall_split_when_the_mission_ends(ctx):
    """mission/status DONE -> one diagnostics message at once, mission_ended True, with the wall
    seconds at idle_time_scale by cause (what mission_sim prints as "wall at 1x")."""
    from auv_interfaces.msg import MissionStatus
    from std_msgs.msg import Bool
    from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
    veh = _make(VehicleSimNode, ctx, time_scale=100.0, clock_rate=50.0, busy_timeout=3.0)
    probe = rclpy.create_node(f"probe_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(veh)
    ex.add_node(probe)
    diags: list[dict] = []
    probe.create_subscription(
        DiagnosticArray, "diagnostics",
        lambda m: diags.extend({v.key: v.value for v in st.values} for st in m.status if st.name == "vehicle_sim"), 10)
    status = probe.create_publisher(MissionStatus, "mission/status", LATCHED)
    busy = probe.create_publisher(Bool, "path_planner/busy", LATCHED)
    try:
        busy.publish(Bool(data=True))
        _spin_until(ex, lambda: veh.slow_wall["busy"] > 0.2)
        busy.publish(Bool(data=False))
        _spin_until(ex, lambda: veh.slow_cause() is None)
        status.publish(MissionStatus(state=MissionStatus.STATE_DONE))
        _spin_until(ex, lambda: any(d.get("mission_ended") == "True" for d in diags))
        end = next(d for d in diags if d.get("mission_ended") == "True")
        assert float(end["slow_wall_busy"]) >= 0.2 and float(end["slow_wall_planning"]) == 0.0
        assert float(end["slow_wall_task_end"]) == 0.0
        assert all(d.get("mission_ended") == "False" for d in diags[:diags.index(end)])
    finally:
        ex.shutdown()
        veh.destroy_node()
        probe.destroy_node()


def test_sonar_sim_node_places_a_kind_list_with_a_count_range_and_a_leg_probability(ctx):
    from auv_obstacle_sim.sonar_sim_node import SonarSimNode
    node = _make(SonarSimNode, ctx, scenario_kind="static, current", obstacles_per_leg=2,
                 obstacles_per_leg_max=4, leg_probability=0.5, max_range=400.0)
    try:
        assert node.kinds == ("static", "current") and node.sim.kinds == ("static", "current")
        assert node.sim.count == (2, 4) and node.sim.leg_probability == 0.5
        assert node.sonar.max_range == 400.0
        legs = [(e, [0.0, 0.0, 20.0], [2000.0, 0.0, 20.0], 0.0) for e in range(40)]
        added = node.sim.place_route(legs)
        assert 2 * 10 <= added <= 4 * 30        # about half of the 40 legs, 2-4 obstacles each
    finally:
        node.destroy_node()
    with pytest.raises(ValueError, match="obstacles_per_leg_max 1 < obstacles_per_leg 3"):
        _make(SonarSimNode, ctx, obstacles_per_leg=3, obstacles_per_leg_max=1)   # refused at start-up


def test_sonar_sim_publishes_the_chart_of_its_static_known_obstacles(ctx):
    """obstacles/known (transient local) holds the STATIC_KNOWN obstacles placed so far, the chart
    the path planner plans around; the uncertain and moving ones are left to the sonar."""
    from auv_interfaces.msg import Route
    from auv_path_planner.core.obstacles import ObstacleKind
    from auv_obstacle_sim.sonar_sim_node import SonarSimNode
    node = _make(SonarSimNode, ctx, scenario_kind="static,moving", obstacles_per_leg=4, leg_probability=1.0)
    client = rclpy.create_node(f"chart_{uuid.uuid4().hex[:8]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(client)
    charts = []
    client.create_subscription(ObstacleTracks, "obstacles/known", charts.append, LATCHED)
    try:
        _spin_until(ex, lambda: len(charts) >= 1)          # the empty chart of a fresh world
        assert len(charts[-1].tracks) == 0
        route = Route(route_id=1, node_ids=list(range(1, 12)), edge_ids=list(range(100, 110)),
                      leg_times=[700.0] * 10)
        route.points = [Point(x=2000.0 * i, y=500.0 * (i % 2), z=20.0) for i in range(11)]
        node._on_route(route)
        _spin_until(ex, lambda: len(charts) >= 2)
        truth = node.world.truth_at(0.0)
        known = truth.ids[truth.kinds == int(ObstacleKind.STATIC_KNOWN)]
        assert 0 < len(known) < truth.n                    # both kinds were drawn over 10 legs
        got = charts[-1]
        assert sorted(t.track_id for t in got.tracks) == sorted(int(i) for i in known)
        assert all(t.kind == int(ObstacleKind.STATIC_KNOWN) and t.confirmed for t in got.tracks)
        assert all(max(abs(c) for c in t.covariance) == 0.0 and t.radius > 0 for t in got.tracks)
    finally:
        ex.shutdown()
        client.destroy_node()
        node.destroy_node()


def test_the_sim_nodes_start_without_the_filter_and_scipy_stats():
    """vehicle_sim drives the mission clock and starts last on a loaded machine: its module (and
    sonar_sim's) imports neither filterpy nor scipy.stats (1.4 s of its 2.4 s start-up)."""
    import subprocess
    import sys
    code = ("import sys, auv_obstacle_sim.vehicle_sim_node, auv_obstacle_sim.sonar_sim_node; "
            "print(sorted(m for m in ('filterpy', 'scipy.stats') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", out.stdout


def test_sonar_sim_says_why_it_does_not_ping():
    """On sim time without a /clock (its installed file beside a vehicle other than vehicle_sim)
    sonar_sim never pinged and said nothing; it now names the clock, then the missing odometry."""
    from auv_obstacle_sim.sonar_sim_node import SonarSimNode
    c = Context()
    rclpy.init(context=c, domain_id=DOMAIN)
    try:
        sim = _make(SonarSimNode, c, use_sim_time=True)
        assert "waiting for /clock" in sim.idle_reason() and "--ros-args -p use_sim_time:=false" in sim.idle_reason()
        sim.destroy_node()
        wall = _make(SonarSimNode, c, use_sim_time=False)
        assert wall.idle_reason() == "no pings: no odometry on odom yet"
        msg = Odometry()
        msg.header.stamp = wall.get_clock().now().to_msg()
        msg.pose.pose.orientation.w = 1.0
        wall._on_odom(msg)
        assert wall.idle_reason() is None
        wall.destroy_node()
    finally:
        rclpy.try_shutdown(context=c)
