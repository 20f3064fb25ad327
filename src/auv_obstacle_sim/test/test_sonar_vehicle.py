"""Sonar model and vehicle follower (core, no rclpy)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from auv_obstacle_sim.core.sonar import (Pose, SonarModel, in_coverage, polar_to_world,
                                         polar_to_world_cov, world_to_polar)
from auv_obstacle_sim.core.vehicle import VehicleConfig, VehicleFollower


def _truth(pos, rad=None, ids=None):
    pos = np.atleast_2d(np.asarray(pos, float))
    n = len(pos)
    return SimpleNamespace(positions=pos, radii=np.full(n, 2.0) if rad is None else np.asarray(rad, float),
                           ids=np.arange(n) if ids is None else np.asarray(ids))


def test_polar_roundtrip_and_frame_convention():
    pose = Pose([10.0, -5.0, 40.0], yaw=0.7, pitch=0.2)
    pts = np.random.default_rng(0).normal(size=(20, 3)) * 30 + [50, 0, 40]
    r, b, e = world_to_polar(pose, pts)
    assert np.allclose(polar_to_world(pose, r, b, e), pts)
    # heading north, level: a point to the east (y+) is to the right -> negative bearing (FLU)
    r, b, e = world_to_polar(Pose([0, 0, 10]), np.array([[0.0, 10.0, 10.0]]))
    assert b[0] == pytest.approx(-math.pi / 2)
    # a deeper point (z+ down) has negative elevation
    r, b, e = world_to_polar(Pose([0, 0, 10]), np.array([[10.0, 0.0, 20.0]]))
    assert e[0] == pytest.approx(-math.pi / 4)


def test_polar_covariance_matches_monte_carlo():
    rng = np.random.default_rng(1)
    pose = Pose([0, 0, 50], yaw=0.3, pitch=-0.1)
    r0, b0, e0, sr, sb, se = 80.0, 0.2, -0.1, 0.5, 0.01, 0.02
    n = 40000
    pts = polar_to_world(pose, r0 + sr * rng.standard_normal(n), b0 + sb * rng.standard_normal(n),
                         e0 + se * rng.standard_normal(n))
    cov = polar_to_world_cov(pose, [r0], [b0], [e0], [sr], [sb], [se])[0]
    assert np.allclose(np.cov(pts.T), cov, rtol=0.05, atol=0.02)


def test_field_of_view_forward_and_360():
    fwd = SonarModel()
    all_round = SonarModel(horizontal_fov=2 * math.pi, vertical_fov=math.pi)
    pose = Pose([0, 0, 50])
    pts = np.array([[50.0, 0, 50], [-50.0, 0, 50], [0, 50.0, 50], [300.0, 0, 50]])
    assert fwd.coverage(pose, pts, np.zeros(4)).tolist() == [True, False, False, False]
    assert all_round.coverage(pose, pts, np.zeros(4)).tolist() == [True, True, True, False]
    # a big obstacle whose centre is beyond max range but whose surface is inside is visible
    assert in_coverage(pose, np.array([[200.0, 0, 50]]), 150.0, 1.0, 0.3, np.array([60.0]))[0]


def test_noise_and_detection_probability_vs_range():
    s = SonarModel()
    r = np.array([10.0, 50.0, 140.0])
    assert np.all(np.diff(s.range_sigma(r)) > 0) and np.all(np.diff(s.bearing_sigma(r)) > 0)
    assert np.all(np.diff(s.elevation_sigma(r)) > 0) and np.all(np.diff(s.p_detect(r)) < 0)
    rng = np.random.default_rng(2)
    near, far = _truth([[20.0, 0, 50]]), _truth([[145.0, 0, 50]])
    pose = Pose([0, 0, 50])
    quiet = SonarModel(clutter_rate=0.0)
    hits_near = sum(quiet.ping(0, pose, near, rng).n for _ in range(2000)) / 2000
    hits_far = sum(quiet.ping(0, pose, far, rng).n for _ in range(2000)) / 2000
    assert hits_near > hits_far + 0.1


def test_ping_contacts_noise_matches_reported_sigmas_and_clutter_rate():
    rng = np.random.default_rng(3)
    s = SonarModel(clutter_rate=0.0, p_detect_far=1.0, p_detect_near=1.0)
    pose = Pose([0, 0, 50], yaw=0.4)
    p = np.array([[80.0, 40.0, 55.0]])
    r0, _, _ = world_to_polar(pose, p)
    errs = []
    for _ in range(3000):
        pg = s.ping(0.0, pose, _truth(p, [0.0]), rng)
        errs.append((pg.range[0] - r0[0]) / pg.range_sigma[0])
        assert pg.truth_id.tolist() == [0]
    assert np.std(errs) == pytest.approx(1.0, abs=0.05)
    cl = SonarModel(clutter_rate=3.0)
    n = [cl.ping(0.0, pose, _truth(np.zeros((0, 3))), rng).n for _ in range(3000)]
    assert np.mean(n) == pytest.approx(3.0, abs=0.15)


def test_ping_is_deterministic_for_a_seed():
    s = SonarModel(clutter_rate=2.0)
    t = _truth([[50.0, 5, 50], [90.0, -10, 52]])
    a = s.ping(1.0, Pose([0, 0, 50]), t, np.random.default_rng(7))
    b = s.ping(1.0, Pose([0, 0, 50]), t, np.random.default_rng(7))
    assert np.array_equal(a.range, b.range) and np.array_equal(a.bearing, b.bearing)


@pytest.mark.parametrize("field,value", [("max_range", -1.0), ("p_detect_far", 1.5),
                                         ("horizontal_fov", 7.0), ("min_range", 200.0)])
def test_sonar_config_errors_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        SonarModel(**{field: value})


def test_vehicle_follows_polyline_at_constant_speed():
    v = VehicleFollower([0, 0, 10])
    v.set_path([[0, 0, 10], [30, 0, 10], [30, 40, 10]])
    s = v.step(5.0)
    assert s.pose.position == pytest.approx([15, 0, 10]) and s.index_reached == 0
    assert s.pose.yaw == pytest.approx(0.0) and np.allclose(s.velocity, [3, 0, 0])
    s = v.step(5.0)   # 30 m: at the corner
    assert s.index_reached == 1
    s = v.step(5.0)
    assert s.pose.position == pytest.approx([30, 15, 10]) and s.pose.yaw == pytest.approx(math.pi / 2)
    assert s.distance_along == pytest.approx(45.0) and not s.done
    s = v.step(100.0)
    assert s.done and s.pose.position == pytest.approx([30, 40, 10]) and s.index_reached == 2
    assert np.allclose(s.velocity, 0)
    assert v.step(1.0).pose.position == pytest.approx([30, 40, 10])  # holds at the end


def test_vehicle_joins_a_path_from_its_position_and_pitch_sign():
    v = VehicleFollower([0, 0, 20], config=VehicleConfig(speed=2.0))
    v.set_path([[10, 0, 20], [20, 0, 10]])   # first point 10 m ahead -> join segment
    s = v.step(1.0)
    assert s.pose.position == pytest.approx([2, 0, 20]) and s.index_reached == -1
    s = v.step(5.0)
    assert s.index_reached == 0
    assert s.pose.pitch > 0   # climbing (depth decreasing) is nose up
    assert s.path_length == pytest.approx(10 + math.hypot(10, 10))


def test_vehicle_joins_a_replanned_path_ahead_not_at_its_stale_start():
    v = VehicleFollower([0, 0, 10], config=VehicleConfig(speed=3.0))
    v.set_path([[0, 0, 10], [300, 0, 10]])
    v.step(20.0)                                    # 60 m along
    v.set_path([[30, 0, 10], [150, 40, 10], [300, 0, 10]])  # replanned from where it was at 30 m
    s = v.state()
    # joined at the projection (57, 9) of the vehicle (60, 0) onto the first segment, 0.225 of
    # the way along it, not 30 m back at the stale start (30, 0)
    first_leg = math.dist([30, 0, 10], [150, 40, 10])
    expected = math.dist([60, 0], [57, 9]) + 0.775 * first_leg + math.dist([150, 40, 10], [300, 0, 10])
    assert s.path_length == pytest.approx(expected)
    s = v.step(10.0)                                # 9.5 m to join, then on along the new path
    assert s.pose.position[0] > 70.0


def test_vehicle_does_not_shortcut_a_path_that_loops_back():
    v = VehicleFollower([0, 0, 0], config=VehicleConfig(speed=1.0))
    loop = [[0, 0, 0], [100, 0, 0], [100, 100, 0], [0, 5, 0], [0, 200, 0]]
    v.set_path(loop)
    assert v.state().path_length == pytest.approx(100 + 100 + math.dist([100, 100], [0, 5]) + 195)


def test_vehicle_follow_times_and_bad_input():
    v = VehicleFollower([0, 0, 0], config=VehicleConfig(follow_times=True))
    v.set_path([[0, 0, 0], [10, 0, 0]], times=[100.0, 110.0])   # 1 m/s
    assert v.step(4.0).pose.position == pytest.approx([4, 0, 0])
    with pytest.raises(ValueError):
        v.set_path([[0, 0, np.nan]])
    with pytest.raises(ValueError):
        v.set_path([[0, 0, 0], [1, 1, 1]], times=[2.0, 1.0])
    with pytest.raises(ValueError):
        v.step(-1.0)
    assert v.step(1.0).pose.position == pytest.approx([5, 0, 0])   # old path kept
    with pytest.raises(ValueError, match="speed"):
        VehicleConfig(speed=0.0)
