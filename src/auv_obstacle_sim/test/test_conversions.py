"""Message conversions of the estimator's tracks: the filter's noise model travels with each
track (ObstacleTrack.process_noise / position_diffusion) and reaches the path planner."""
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
from auv_interfaces.msg import ObstacleTracks  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from auv_obstacle_sim.conversions import msg_tracks_to_arrays, tracks_to_msg  # noqa: E402
from auv_obstacle_sim.core.estimator import (KIND_DRIFTING, KIND_MOVING,  # noqa: E402
                                             KIND_STATIC_UNCERTAIN, TrackArrays, TrackManager,
                                             TrackManagerConfig)
from auv_obstacle_sim.core.sonar import Ping, Pose, world_to_polar  # noqa: E402

POSE = Pose([0.0, 0.0, 50.0])


def _ping(t, points, ping_id=0):
    pts = np.atleast_2d(np.asarray(points, float)).reshape(-1, 3)
    r, b, e = world_to_polar(POSE, pts)
    n = len(pts)
    return Ping(stamp=t, ping_id=ping_id, sensor_pose=POSE, max_range=150.0,
                horizontal_fov=2 * math.pi, vertical_fov=math.pi, range=r, bearing=b, elevation=e,
                radius=np.full(n, 3.0), range_sigma=np.full(n, 0.3),
                bearing_sigma=np.full(n, 0.005), elevation_sigma=np.full(n, 0.005),
                radius_sigma=np.full(n, 0.5), intensity=np.ones(n))


def _arrays():
    rng = np.random.default_rng(3)
    n = 3
    cov = np.array([np.diag(rng.uniform(0.1, 2.0, 6)) for _ in range(n)])
    cov[:, 0, 3] = cov[:, 3, 0] = 0.05
    return TrackArrays(
        t_ref=123.25, ids=np.array([4, 9, 17], np.int64), position=rng.normal(0, 100, (n, 3)),
        velocity=rng.normal(0, 1, (n, 3)), covariance=cov, radius=np.array([30.0, 55.5, 80.0]),
        radius_sigma=np.array([0.5, 4.0, 1.0]), process_noise=np.array([0.0, 1e-5, 3e-4]),
        diffusion=np.array([0.0, 0.09, 0.25]), kind=np.array([2, 3, 4], np.int64),
        age=np.array([10.0, 20.5, 3.0]), hits=np.array([5, 40, 3], np.int64),
        misses=np.array([0, 2, 1], np.int64), confirmed=np.array([True, True, False]))


def test_tracks_roundtrip_carries_the_noise_model():
    arr = _arrays()
    msg = tracks_to_msg(arr)
    assert [t.process_noise for t in msg.tracks] == [0.0, 1e-5, 3e-4]
    assert [t.position_diffusion for t in msg.tracks] == [0.0, 0.09, 0.25]
    # through the wire format too
    back = msg_tracks_to_arrays(deserialize_message(serialize_message(msg), ObstacleTracks))
    assert back.t_ref == pytest.approx(arr.t_ref, abs=1e-9)
    for name in ("ids", "position", "velocity", "covariance", "radius", "radius_sigma",
                 "process_noise", "diffusion", "kind", "age", "hits", "misses", "confirmed"):
        np.testing.assert_allclose(getattr(back, name), getattr(arr, name), err_msg=name)
    kw = back.from_tracks_kwargs()
    np.testing.assert_allclose(kw["process_noise"], arr.process_noise)
    np.testing.assert_allclose(kw["diffusion"], arr.diffusion)


def test_estimator_tracks_carry_the_filter_noise_per_kind():
    for kind in (KIND_STATIC_UNCERTAIN, KIND_MOVING, KIND_DRIFTING):
        cfg = TrackManagerConfig(default_kind=kind)
        tm = TrackManager(cfg)
        for k in range(6):
            tm.process(_ping(float(k + 1), [[60.0, 10.0, 50.0]], ping_id=k))
        msg = tracks_to_msg(tm.tracks(confirmed_only=True))
        assert len(msg.tracks) == 1
        q, d = cfg.noise_for(kind)
        assert msg.tracks[0].process_noise == q and msg.tracks[0].position_diffusion == d
        if kind != KIND_STATIC_UNCERTAIN:
            assert d > 0.0


def test_planner_predicts_published_tracks_like_the_estimator():
    """tracks_to_msg -> path planner's tracks_to_field == TrackArrays.to_field (the filter's own
    q_a and diffusion, not the planner's fallback parameters)."""
    from auv_path_planner.conversions import tracks_to_field
    arr = _arrays()
    arr = TrackArrays(**{**arr.__dict__, "confirmed": np.ones(3, bool)})
    msg = tracks_to_msg(arr)
    # fallbacks far from the tracks' values: they must not be used (no track is 0/NaN in both)
    field, t_ref, dropped = tracks_to_field(msg, process_noise=5.0, process_noise_static=5.0,
                                            diffusion=50.0)
    ref = arr.to_field()
    assert dropped == 0 and t_ref == pytest.approx(arr.t_ref)
    times = arr.t_ref + np.array([0.0, 10.0, 100.0, 1000.0])
    np.testing.assert_allclose(field.predict(times)[1][:, 1:], ref.predict(times)[1][:, 1:],
                               rtol=1e-9)
    # track 0 is static with q = d = 0 (not filled): the static fallback q applies, no diffusion
    np.testing.assert_allclose(field.var_coeffs[0, 3], 5.0 / 3.0)
    np.testing.assert_allclose(field.var_coeffs[0, 1], ref.var_coeffs[0, 1])


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (1.1, 0.0), (-2.5, 0.3), (0.7, -0.4)])
def test_sonar_pose_in_the_message_puts_the_contacts_where_they_are(yaw, pitch):
    """A consumer that reads SonarContacts as its .msg says (contacts polar in FLU axes at
    sensor_pose) finds each contact at its world position, and the estimator's reading of the
    pose (yaw, pitch) is the vehicle's (an audit found the orientation was the body's FRD one:
    contacts mirrored port/starboard and up/down)."""
    from auv_obstacle_sim.conversions import msg_to_ping, ping_to_msg
    pose = Pose(np.array([100.0, -50.0, 40.0]), yaw, pitch)
    pts = np.array([[180.0, -20.0, 55.0], [60.0, 10.0, 30.0], [100.0, -120.0, 45.0]])
    r, b, e = world_to_polar(pose, pts)
    z = np.zeros(3)
    msg = ping_to_msg(Ping(1.0, 1, pose, 150.0, 2 * math.pi, math.pi, r, b, e, z, z + 1, z + 0.01, z + 0.01, z, z))
    o, c = msg.sensor_pose.orientation, msg.sensor_pose.position
    w, v = o.w, np.array([o.x, o.y, o.z])
    for k, ct in enumerate(msg.contacts):
        d = ct.range * np.array([math.cos(ct.elevation) * math.cos(ct.bearing),
                                 math.cos(ct.elevation) * math.sin(ct.bearing), math.sin(ct.elevation)])
        world = d + 2 * w * np.cross(v, d) + 2 * np.cross(v, np.cross(v, d))    # q d q*
        assert world + [c.x, c.y, c.z] == pytest.approx(pts[k], abs=1e-9)
    back = msg_to_ping(msg).sensor_pose
    assert (back.yaw, back.pitch) == pytest.approx((yaw, pitch), abs=1e-12)


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (math.pi / 2, 0.0), (-2.5, 0.3)])
def test_odometry_twist_is_in_the_body_frame(yaw, pitch):
    """REP 105: the twist of the odometry is in ``child_frame_id`` (base_link FRD): a vehicle
    flying along its nose says (speed, 0, 0) whatever its heading; reading it back gives NED."""
    from auv_obstacle_sim.conversions import odom_to_pose, vehicle_state_to_odom
    from auv_obstacle_sim.core.vehicle import VehicleState
    nose = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), -math.sin(pitch)])
    drift = np.array([0.0, 0.0, 0.5])                   # sinking besides: a body z (down) share
    v = 3.0 * nose + drift
    state = VehicleState(t=5.0, pose=Pose([10.0, 20.0, 30.0], yaw, pitch), velocity=v, distance_along=0.0,
                         path_length=0.0, index_reached=-1, done=False)
    msg = vehicle_state_to_odom(state, 5.0)
    tw = msg.twist.twist.linear
    assert msg.child_frame_id == "base_link"
    assert math.sqrt(tw.x ** 2 + tw.y ** 2 + tw.z ** 2) == pytest.approx(np.linalg.norm(v))
    if pitch == 0.0:                                    # the sinking is the body's down, z
        assert (tw.x, tw.y, tw.z) == pytest.approx((3.0, 0.0, 0.5), abs=1e-9)
    along = vehicle_state_to_odom(VehicleState(t=5.0, pose=state.pose, velocity=3.0 * nose, distance_along=0.0,
                                               path_length=0.0, index_reached=-1, done=False), 5.0)
    tw2 = along.twist.twist.linear
    assert (tw2.x, tw2.y, tw2.z) == pytest.approx((3.0, 0.0, 0.0), abs=1e-9)    # pitched too: forward
    t, pose, vel = odom_to_pose(msg)
    assert t == pytest.approx(5.0) and vel == pytest.approx(v, abs=1e-9)
    assert (pose.yaw, pose.pitch) == pytest.approx((yaw, pitch))
    msg.child_frame_id = msg.header.frame_id            # a driver's world-frame twist, said so
    msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z = map(float, v)
    assert odom_to_pose(msg)[2] == pytest.approx(v, abs=1e-12)    # taken as it is, not turned
