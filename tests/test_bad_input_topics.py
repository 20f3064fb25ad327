"""Bad-input rows S*, O*, T*, L*, B*, RT*, A* of docs/reliability.md: topics and the action goal.

Each row publishes one malformed message to an in-process node over DDS (or sends the goal) and
asserts the counter that counts the drop (or the rejection), then that the node still uses a good
message afterwards.
"""
from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import NO_VEHICLE, Harness, write_small_graph  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry, Path  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from auv_interfaces.msg import (ObstacleTrack, ObstacleTracks, Route, SonarContact,  # noqa: E402
                                SonarContacts)
from auv_interfaces.srv import PlanPath  # noqa: E402

SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _stamp(t: float) -> Time:
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


# ---------------------------------------------------------------------------- sonar contacts
@pytest.fixture(scope="module")
def est():
    from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
    with Harness() as h:
        h.node = h.add(ObstacleEstimatorNode(context=h.ctx, parameter_overrides=[
            Parameter("max_contacts_per_ping", value=20)]))
        h.pub = h.client.create_publisher(SonarContacts, "sonar/contacts", SENSOR)
        h.tracks = []
        h.client.create_subscription(ObstacleTracks, "obstacles/tracks", h.tracks.append, RELIABLE)
        h.t = h.node.get_clock().now().nanoseconds * 1e-9 - 5.0
        yield h


def _contact(**kw) -> SonarContact:
    c = SonarContact(range=200.0, bearing=0.1, elevation=0.0, radius=5.0, range_sigma=1.0,
                     bearing_sigma=0.01, elevation_sigma=0.01, radius_sigma=0.5, intensity=0.8)
    for k, v in kw.items():
        setattr(c, k, v)
    return c


def _ping(est, contacts=None, dt: float = 0.01, **kw) -> SonarContacts:
    est.t += dt
    m = SonarContacts(ping_id=int(est.t * 100) & 0xFFFFFFFF, world_frame_id="map", max_range=500.0,
                      horizontal_fov=2 * math.pi, vertical_fov=1.0)
    m.header.stamp = _stamp(est.t)
    m.sensor_pose.position = Point(x=0.0, y=0.0, z=10.0)
    m.sensor_pose.orientation.w = 1.0
    m.contacts = [_contact()] if contacts is None else contacts
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def _seen(est) -> int:
    s = est.node.manager.stats
    return s.pings_processed + s.pings_dropped + est.node.callback_errors


#: row -> (contact fields, counter)
CONTACT_ROWS = {
    "S1a_range_nan": (dict(range=math.nan), "contacts_nonfinite"),
    "S1b_bearing_sigma_inf": (dict(bearing_sigma=math.inf), "contacts_nonfinite"),
    "S2_range_not_positive": (dict(range=-3.0), "contacts_bad_range"),
    "S3_range_beyond_max": (dict(range=2e6), "contacts_bad_range"),
    "S3b_range_beyond_the_pings_max_range": (dict(range=9999.0), "contacts_bad_range"),
    "S4_bearing_out_of_range": (dict(bearing=4.0), "contacts_bad_angle"),
    "S5_elevation_out_of_range": (dict(elevation=-2.0), "contacts_bad_angle"),
    "S6a_negative_radius": (dict(radius=-1.0), "contacts_bad_value"),
    "S6b_zero_range_sigma": (dict(range_sigma=0.0), "contacts_bad_value"),
}


@pytest.mark.parametrize("row", sorted(CONTACT_ROWS))
def test_sonar_contact_field_dropped_and_counted(est, row):
    fields, counter = CONTACT_ROWS[row]
    s = est.node.manager.stats
    before, processed, n0 = getattr(s, counter), s.pings_processed, _seen(est)
    # the ping is used (good contact kept), the bad contact is dropped and counted
    assert est.publish_and_wait(est.pub, _ping(est, [_contact(), _contact(**fields)]),
                                lambda: _seen(est) > n0)
    assert getattr(s, counter) == before + 1 and s.pings_processed == processed + 1
    assert est.node.callback_errors == 0
    assert est.spin_until(lambda: est.tracks and est.tracks[-1].contacts_dropped == s.contacts_dropped)


def test_duplicate_contact_dropped_and_counted(est):
    """S7: an identical contact repeated within a ping."""
    s = est.node.manager.stats
    before, n0 = s.contacts_duplicate, _seen(est)
    assert est.publish_and_wait(est.pub, _ping(est, [_contact(), _contact()]), lambda: _seen(est) > n0)
    assert s.contacts_duplicate == before + 1


def _bad_pose(m):
    m.sensor_pose.position.x = math.nan
    return m


def _absurd_pose(m):
    m.sensor_pose.position.x = m.sensor_pose.position.y = 1e300
    return m


def _zero_quat(m):
    m.sensor_pose.orientation.w = 0.0
    return m


#: row -> (ping builder, counter)
PING_ROWS = {
    "S8_out_of_order_stamp": (lambda e: _ping(e, dt=-1.0), "pings_out_of_order"),
    "S9_duplicate_stamp": (lambda e: _ping(e, dt=0.0), "pings_duplicate"),
    "S10_future_stamp": (lambda e: _ping(e, dt=3600.0), "pings_future"),
    "S11_oversized_ping": (lambda e: _ping(e, [_contact(range=10.0 + i) for i in range(25)]), "pings_oversized"),
    "S12a_nonfinite_sensor_pose": (lambda e: _bad_pose(_ping(e)), "pings_malformed"),
    "S12b_zero_quaternion": (lambda e: _zero_quat(_ping(e)), "pings_malformed"),
    "S13a_max_range_zero": (lambda e: _ping(e, max_range=0.0), "pings_malformed"),
    "S13b_fov_nan": (lambda e: _ping(e, horizontal_fov=math.nan), "pings_malformed"),
    "S12c_absurd_sensor_pose": (lambda e: _absurd_pose(_ping(e)), "pings_malformed"),
    "S15a_other_world_frame": (lambda e: _ping(e, world_frame_id="utm"), "pings_wrong_frame"),
    "S15b_no_world_frame": (lambda e: _ping(e, world_frame_id=""), "pings_wrong_frame"),
}


@pytest.mark.parametrize("row", sorted(PING_ROWS))
def test_sonar_ping_dropped_and_counted(est, row):
    build, counter = PING_ROWS[row]
    s = est.node.manager.stats
    # a good ping first, so that the out-of-order / duplicate stamps are relative to it
    n0 = _seen(est)
    assert est.publish_and_wait(est.pub, _ping(est), lambda: _seen(est) > n0)
    before, processed, n0 = getattr(s, counter), s.pings_processed, _seen(est)
    t_keep = est.t
    assert est.publish_and_wait(est.pub, build(est), lambda: _seen(est) > n0)
    assert getattr(s, counter) == before + 1 and s.pings_processed == processed
    est.t = t_keep                                    # the bad stamp was not accepted
    n0 = _seen(est)                                   # keeps tracking
    assert est.publish_and_wait(est.pub, _ping(est, dt=0.05), lambda: _seen(est) > n0)
    assert s.pings_processed == processed + 1 and est.node.callback_errors == 0


def test_empty_ping_is_processed_not_dropped(est):
    """S14: a ping without contacts is a silent sonar, not an error."""
    s = est.node.manager.stats
    empty, dropped, n0 = s.pings_empty, s.pings_dropped, _seen(est)
    assert est.publish_and_wait(est.pub, _ping(est, []), lambda: _seen(est) > n0)
    assert s.pings_empty == empty + 1 and s.pings_dropped == dropped


# ---------------------------------------------------------------------------- path planner, manager, sonar_sim
@pytest.fixture(scope="module")
def graph_nodes(tmp_path_factory):
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    from auv_obstacle_sim.sonar_sim_node import SonarSimNode
    from auv_path_planner.path_planner_node import PathPlannerNode
    gfile = write_small_graph(tmp_path_factory.mktemp("g"))
    with Harness() as h:
        h.path = h.add(PathPlannerNode(context=h.ctx, parameter_overrides=[
            Parameter("population", value=10), Parameter("iterations", value=5),
            Parameter("keep", value=2), Parameter("refine_iterations", value=1),
            Parameter("replan_checks", value=False), Parameter("hold_guard", value=False)]))
        h.mm = h.add(MissionManagerNode(context=h.ctx, parameter_overrides=[NO_VEHICLE,
            Parameter("graph_file", value=str(gfile))]))
        h.sonar = h.add(SonarSimNode(context=h.ctx, parameter_overrides=[
            Parameter("obstacles_per_leg", value=2)]))
        h.odom = h.client.create_publisher(Odometry, "odom", RELIABLE)
        # all three best-effort odom subscriptions matched before a test sends one sample
        assert h.publish_until(h.odom, _odom(x=1.0), lambda: h.path._odom_pos is not None
                               and h.mm._position is not None and h.sonar.pose is not None)
        h.tracks = h.client.create_publisher(ObstacleTracks, "obstacles/tracks", RELIABLE)
        h.chart = h.client.create_publisher(ObstacleTracks, "obstacles/known", LATCHED)
        h.replanned = h.client.create_publisher(Path, "path_planner/replanned_path", RELIABLE)
        h.evasion = h.client.create_publisher(Path, "path_planner/evasion_path", RELIABLE)
        h.budget = h.client.create_publisher(Float64, "mission/set_budget", LATCHED)
        h.route = h.client.create_publisher(Route, "route", LATCHED)
        h.path_cli = h.service_client(PlanPath, "plan_path")
        yield h


def _odom(x=0.0, y=0.0, z=10.0, qw=1.0, vx=0.0) -> Odometry:
    o = Odometry()
    o.header.stamp = _stamp(1.0)
    o.header.frame_id = "map"
    o.pose.pose.position = Point(x=float(x), y=float(y), z=float(z))
    o.pose.pose.orientation.w = float(qw)
    o.twist.twist.linear.x = float(vx)
    return o


ODOM_ROWS = {
    "O1_position_nan": dict(x=math.nan),
    "O2_position_inf": dict(z=math.inf),
    "O2b_position_beyond_1e7_m": dict(x=1e9),
}


def _odom_counts(h):
    return (h.path.odom_dropped, h.mm.dropped_odom, h.sonar.counts["odom_dropped"])


@pytest.mark.parametrize("row", sorted(ODOM_ROWS))
def test_odom_dropped_and_counted_by_every_subscriber(graph_nodes, row):
    h = graph_nodes
    pp, mm, ss = _odom_counts(h)
    assert h.publish_and_wait(h.odom, _odom(**ODOM_ROWS[row]),
                              lambda: _odom_counts(h) == (pp + 1, mm + 1, ss + 1))
    # a good one is used: the path planner / manager store the position
    assert h.publish_and_wait(h.odom, _odom(x=12.0),
                              lambda: h.path._odom_pos is not None and h.path._odom_pos[0] == 12.0
                              and h.mm._position is not None and h.mm._position[0] == 12.0)
    assert _odom_counts(h) == (pp + 1, mm + 1, ss + 1)


def test_odom_velocity_nan_dropped_by_sonar_sim(graph_nodes):
    """O3: sonar_sim needs a finite velocity and orientation; the manager takes the position and
    reads the NaN speed as no evidence of a stop (it counted as one: a stop recovery mid-leg)."""
    h = graph_nodes
    ss = h.sonar.counts["odom_dropped"]
    h.mm._moving_at = -1.0
    assert h.publish_and_wait(h.odom, _odom(vx=math.nan), lambda: h.sonar.counts["odom_dropped"] == ss + 1
                              and h.mm._moving_at != -1.0)
    assert h.publish_and_wait(h.odom, _odom(qw=0.0), lambda: h.sonar.counts["odom_dropped"] == ss + 2)


def _track(**kw) -> ObstacleTrack:
    t = ObstacleTrack(track_id=7, kind=ObstacleTrack.KIND_STATIC_KNOWN, radius=20.0, radius_sigma=1.0,
                      process_noise=0.0, position_diffusion=0.0, confirmed=True)
    t.position = Point(x=150.0, y=0.0, z=10.0)
    t.covariance = np.diag([1.0, 1.0, 1.0, 0.01, 0.01, 0.01]).reshape(-1)
    for k, v in kw.items():
        setattr(t, k, v)
    return t


def _nan_cov():
    c = np.eye(6).reshape(-1)
    c[3] = math.nan
    return c


TRACK_ROWS = {
    "T1_position_nan": dict(position=Point(x=math.nan, y=0.0, z=10.0)),
    "T2_negative_radius": dict(radius=-5.0),
    "T3_covariance_nan": dict(covariance=_nan_cov()),
    "T4_negative_variance": dict(covariance=np.diag([-1.0, 1, 1, 1, 1, 1]).reshape(-1)),
    "T5_process_noise_inf": dict(process_noise=math.inf),
    "T6_negative_diffusion": dict(position_diffusion=-1.0),
}


@pytest.mark.parametrize("row", sorted(TRACK_ROWS))
def test_obstacle_track_dropped_and_counted(graph_nodes, row):
    h = graph_nodes
    n0 = h.path.tracks_dropped
    msg = ObstacleTracks(tracks=[_track(**TRACK_ROWS[row]), _track(track_id=8)])
    msg.header.stamp = h.path.get_clock().now().to_msg()
    assert h.publish_and_wait(h.tracks, msg, lambda: h.path.tracks_dropped == n0 + 1)
    assert h.spin_until(lambda: len(h.path._field) == 1)      # the good track is kept
    assert list(h.path._field.ids) == [8]
    r = h.call(h.path_cli, PlanPath.Request(start=Point(x=0.0, y=0.0, z=10.0),
                                            goal=Point(x=300.0, y=0.0, z=10.0), seed=1))
    assert r.error_code in (PlanPath.Response.SUCCESS, PlanPath.Response.NO_COLLISION_FREE_PATH)
    assert len(r.path.poses) >= 2
    h.tracks.publish(ObstacleTracks())                          # clear for the next row
    assert h.spin_until(lambda: len(h.path._field) == 0)


@pytest.mark.parametrize("row", ["T1_position_nan", "T2_negative_radius", "T3_covariance_nan"])
def test_charted_obstacle_dropped_and_counted(graph_nodes, row):
    """K1-K3: the chart on obstacles/known takes the same checks: a malformed entry is dropped
    and counted, the good one planned around, an empty chart clears it."""
    h = graph_nodes
    n0 = h.path.tracks_dropped
    msg = ObstacleTracks(tracks=[_track(**TRACK_ROWS[row]), _track(track_id=8)])
    assert h.publish_and_wait(h.chart, msg, lambda: h.path.tracks_dropped == n0 + 1)
    assert h.spin_until(lambda: list(h.path._field.ids) == [8])
    h.chart.publish(ObstacleTracks())
    assert h.spin_until(lambda: len(h.path._field) == 0)


@pytest.mark.parametrize("row", ["frame", "stamp"])
def test_tracks_in_another_frame_or_on_another_clock_are_dropped_whole(graph_nodes, row):
    """T8-T9: a tracks message stating another frame than the planner's, or stamped far from its
    clock (sim stamps into a planner on the system clock), is dropped and counted, not planned on
    (a moving track stamped 0 was predicted decades ahead, and paths went through where it was)."""
    h = graph_nodes
    n0 = h.path.tracks_dropped
    msg = ObstacleTracks(tracks=[_track(), _track(track_id=8)])
    msg.header.stamp = h.path.get_clock().now().to_msg()
    msg.header.frame_id = "base_link" if row == "frame" else "map"
    if row == "stamp":
        msg.header.stamp.sec -= 3600
    assert h.publish_and_wait(h.tracks, msg, lambda: h.path.tracks_dropped == n0 + 2)
    assert len(h.path._field) == 0
    msg.header.frame_id, msg.header.stamp = "map", h.path.get_clock().now().to_msg()   # the same, right
    assert h.publish_and_wait(h.tracks, msg, lambda: len(h.path._field) == 2)
    h.tracks.publish(ObstacleTracks())
    assert h.spin_until(lambda: len(h.path._field) == 0)


def test_unconfirmed_tracks_are_skipped_not_counted(graph_nodes):
    """T7: confirmed_only (default) ignores tentative tracks without counting them."""
    h = graph_nodes
    n0 = h.path.tracks_dropped
    v0 = h.path._tracks_version
    msg = ObstacleTracks(tracks=[_track(confirmed=False)])
    msg.header.stamp = h.path.get_clock().now().to_msg()
    assert h.publish_and_wait(h.tracks, msg, lambda: h.path._tracks_version > v0)
    assert len(h.path._field) == 0 and h.path.tracks_dropped == n0


def _path(points, times=None) -> Path:
    p = Path()
    p.header.frame_id = "map"
    for i, q in enumerate(points):
        ps = PoseStamped()
        ps.pose.position = Point(x=float(q[0]), y=float(q[1]), z=float(q[2]))
        ps.pose.orientation.w = 1.0
        if times is not None:
            ps.header.stamp = _stamp(times[i])
        p.poses.append(ps)
    return p


REPLANNED_ROWS = {
    "L1_empty_path": _path([]),
    "L2_nan_point": _path([(0, 0, 10), (math.nan, 0, 10)], [1.0, 2.0]),
    "L3_no_active_leg": _path([(0, 0, 10), (100, 0, 10)], [1.0, 2.0]),
}


@pytest.mark.parametrize("topic", ["replanned", "evasion"])
@pytest.mark.parametrize("row", sorted(REPLANNED_ROWS))
def test_replanned_path_dropped_and_counted_by_manager(graph_nodes, row, topic):
    """Also on path_planner/evasion_path (a hold-guard retreat is flown only while following)."""
    h = graph_nodes
    n0 = h.mm.dropped_paths
    assert h.publish_and_wait(getattr(h, topic), REPLANNED_ROWS[row], lambda: h.mm.dropped_paths == n0 + 1)
    assert h.mm.sm.state.name == "IDLE"


@pytest.mark.parametrize("row,value", [("B1_budget_nan", math.nan), ("B2_budget_negative", -10.0),
                                       ("B3_budget_inf", math.inf)])
def test_set_budget_dropped_and_counted(graph_nodes, row, value):
    h = graph_nodes
    n0, b0 = h.mm.sm.dropped, h.mm.sm.budget
    assert h.publish_and_wait(h.budget, Float64(data=value), lambda: h.mm.sm.dropped == n0 + 1)
    b1 = h.mm.sm.budget                               # unchanged (NaN while idle)
    assert b1 == b0 or (math.isnan(b0) and math.isnan(b1))


def _route(points, edge_ids, leg_times) -> Route:
    r = Route(route_id=1, edge_ids=list(edge_ids), leg_times=[float(t) for t in leg_times], valid=True)
    r.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points]
    r.node_ids = list(range(1, len(points) + 1))
    return r


def test_route_topic_nonfinite_leg_is_skipped(graph_nodes):
    """RT1: sonar_sim places no obstacle on a leg with a non-finite point (skipped, counted as a
    route, not an error); a good route afterwards places obstacles."""
    h = graph_nodes
    r0, n_world = h.sonar.counts["routes"], len(h.sonar.world)
    bad = _route([(0, 0, 10), (math.nan, 0, 10)], [900], [10.0])
    assert h.publish_and_wait(h.route, bad, lambda: h.sonar.counts["routes"] == r0 + 1)
    assert len(h.sonar.world) == n_world and h.sonar.counts["routes_dropped"] == 0
    good = _route([(0, 0, 10), (1000, 0, 10)], [901], [300.0])
    before = list(h.sonar.world.specs)
    assert h.publish_and_wait(h.route, good, lambda: h.sonar.counts["routes"] == r0 + 2)
    # the new obstacles by object, as RT2 counts them (the timer may retire older ones)
    assert len([s for s in h.sonar.world.specs if not any(s is b for b in before)]) == 2


def test_route_topic_ragged_arrays_do_not_kill_sonar_sim(graph_nodes):
    """RT2: fewer edge ids / leg times than legs: defaults are used (eq. 4 time at 3 m/s)."""
    h = graph_nodes
    r0, before = h.sonar.counts["routes"], list(h.sonar.world.specs)   # the spec objects
    rag = _route([(0, 0, 10), (0, 900, 10), (900, 900, 10)], [], [math.nan])
    assert h.publish_and_wait(h.route, rag, lambda: h.sonar.counts["routes"] == r0 + 1)
    # the new obstacles (by object: ids repeat between routes): sonar_sim's timer may retire older
    # ones meanwhile (CI, session 17: "placed 4 obstacles (6 in the world)", then 4 left when the
    # world's size was compared)
    assert len([s for s in h.sonar.world.specs if not any(s is b for b in before)]) == 4


# ---------------------------------------------------------------------------- action goal
GOAL_ROWS = {
    "A1_start_unknown": (99, 5, 100.0),
    "A2_target_unknown": (1, 2 ** 32 - 1, 100.0),
    "A3_start_eq_target": (3, 3, 100.0),
    "A4a_budget_nan": (1, 5, math.nan),
    "A4b_budget_inf": (1, 5, math.inf),
    "A4c_budget_zero": (1, 5, 0.0),
    "A4d_budget_negative": (1, 5, -1.0),
}


@pytest.mark.parametrize("row", sorted(GOAL_ROWS))
def test_execute_mission_bad_goal_rejected(graph_nodes, row):
    from rclpy.action import ActionClient

    from auv_interfaces.action import ExecuteMission
    h = graph_nodes
    ac = ActionClient(h.client, ExecuteMission, "execute_mission")
    try:
        assert h.spin_until(ac.server_is_ready, 15.0)
        s, t, b = GOAL_ROWS[row]
        gh = h.wait_future(ac.send_goal_async(ExecuteMission.Goal(start_id=s, target_id=t, budget=b)))
        assert not gh.accepted
        assert h.mm.sm.state.name == "IDLE"
        assert h.mm.sm.validate_goal(s, t, b)            # the reason the manager logged
    finally:
        ac.destroy()


def test_execute_mission_second_goal_rejected_while_busy(graph_nodes):
    """A5: a goal while a mission runs is rejected; the running one is unaffected (then cancelled)."""
    from rclpy.action import ActionClient

    from auv_interfaces.action import ExecuteMission
    h = graph_nodes
    ac = ActionClient(h.client, ExecuteMission, "execute_mission")
    try:
        assert h.spin_until(ac.server_is_ready, 15.0)
        first = h.wait_future(ac.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=1e4)))
        assert first.accepted
        assert h.spin_until(lambda: h.mm.sm.state.name != "IDLE")
        second = h.wait_future(ac.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=5, budget=1e4)))
        assert not second.accepted
        assert h.mm.sm.state.name not in ("IDLE", "DONE", "FAILED", "ABORTED")
        h.wait_future(first.cancel_goal_async())
        assert h.spin_until(lambda: h.mm.sm.state.name in ("ABORTED", "FAILED", "DONE"), 20.0)
    finally:
        ac.destroy()


# ---------------------------------------------------------------------------- vehicle_sim local_path
@pytest.fixture(scope="module")
def vehicle():
    from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode
    with Harness() as h:
        h.node = h.add(VehicleSimNode(context=h.ctx, parameter_overrides=[
            Parameter("publish_clock", value=False), Parameter("clock_rate", value=20.0)]))
        h.pub = h.client.create_publisher(Path, "local_path", LATCHED)
        yield h


LOCAL_PATH_ROWS = {
    "V2_nan_point": _path([(0, 0, 10), (math.nan, 0, 10)]),
    "V3_inf_point": _path([(0, 0, 10), (10, math.inf, 10)]),
}


def test_an_empty_local_path_is_no_path_the_vehicle_holds(vehicle):
    """V1: a path of no poses is not bad input but "no path: hold where you are" (the manager's
    at a mission's end); it is taken, not dropped."""
    h = vehicle
    n0, r0 = h.node.paths_dropped, h.node.paths_received
    assert h.publish_and_wait(h.pub, _path([]), lambda: h.node.paths_received == r0 + 1)
    assert h.node.paths_dropped == n0


@pytest.mark.parametrize("row", sorted(LOCAL_PATH_ROWS))
def test_local_path_dropped_and_counted_by_vehicle_sim(vehicle, row):
    h = vehicle
    n0, r0 = h.node.paths_dropped, h.node.paths_received
    assert h.publish_and_wait(h.pub, LOCAL_PATH_ROWS[row], lambda: h.node.paths_dropped == n0 + 1)
    assert h.publish_and_wait(h.pub, _path([(0, 0, 10), (50, 0, 10)]),
                              lambda: h.node.paths_received == r0 + 1)
