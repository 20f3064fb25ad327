"""Hold guard (core.retreat): a vehicle holding still leaves the way of a predicted keep-out."""
import numpy as np
import pytest

from auv_path_planner.core.obstacles import ObstacleField, ObstacleKind, ObstacleSpec
from auv_path_planner.core.retreat import plan_retreat, retreat_path

HOLD = np.array([0.0, 0.0, 50.0])


def moving(position, velocity, radius=50.0, oid=7):
    return ObstacleSpec(kind=ObstacleKind.MOVING, position=tuple(position), velocity=tuple(velocity),
                        radius=radius, position_sigma_rate=0.0, obstacle_id=oid)


def field(*specs):
    return ObstacleField.from_specs(specs)


def min_clearance(f, pts, times):
    return float(np.min(f.clearance(np.asarray(pts), np.asarray(times))))


def test_no_obstacle_or_clear_hold_needs_no_retreat():
    assert plan_retreat(HOLD, 0.0, ObstacleField.empty(), 3.0) is None
    # 1 km away, moving away: clear by far over the horizon
    assert plan_retreat(HOLD, 0.0, field(moving((1000.0, 0.0, 50.0), (1.0, 0.0, 0.0))), 3.0) is None


def test_an_obstacle_driving_over_the_held_position_is_evaded():
    # a 50 m obstacle 150 m north coming south at 1 m/s: over the held position in ~100 s
    f = field(moving((150.0, 0.0, 50.0), (-1.0, 0.0, 0.0)))
    th = np.arange(0.0, 121.0, 5.0)
    assert min_clearance(f, np.broadcast_to(HOLD, (th.size, 3)), th) < 0      # staying is a collision
    r = plan_retreat(HOLD, 0.0, f, 3.0, horizon=120.0, margin=10.0)
    assert r is not None and r.obstacle_id == 7
    assert r.stay_clearance < 10.0 and r.clearance >= 10.0
    assert r.target[2] == pytest.approx(50.0)                                  # same depth
    pts, times = retreat_path(HOLD, r.target, 0.0, 3.0)
    np.testing.assert_allclose(pts[0], HOLD)
    np.testing.assert_allclose(pts[-1], r.target)
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(np.linalg.norm(r.target - HOLD) / 3.0)
    # the retreat is clear in flight and while holding at its end for the horizon
    assert min_clearance(f, pts, times) >= 10.0
    th2 = times[-1] + th
    assert min_clearance(f, np.broadcast_to(r.target, (th2.size, 3)), th2) >= 10.0


def test_the_nearest_ring_with_a_clear_retreat_wins():
    f = field(moving((150.0, 0.0, 50.0), (-1.0, 0.0, 0.0)))
    r = plan_retreat(HOLD, 0.0, f, 3.0, horizon=120.0, margin=10.0, distances=(400.0, 200.0))
    assert np.linalg.norm(r.target - HOLD) == pytest.approx(200.0)


def test_no_candidate_better_than_staying_returns_none():
    # an obstacle on every candidate target: staying (60 m clear, under the 100 m margin) is best
    ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    ring = [ObstacleSpec(kind=ObstacleKind.STATIC_KNOWN, radius=40.0, obstacle_id=i,
                         position=(100.0 * np.cos(a), 100.0 * np.sin(a), 50.0)) for i, a in enumerate(ang)]
    assert plan_retreat(HOLD, 0.0, field(*ring), 3.0, margin=100.0, distances=(100.0,)) is None
    # farther retreats fly through the ring: none either
    assert plan_retreat(HOLD, 0.0, field(*ring), 3.0, margin=100.0, distances=(100.0, 400.0)) is None


def test_bad_speed_is_rejected():
    with pytest.raises(ValueError, match="speed"):
        plan_retreat(HOLD, 0.0, ObstacleField.empty(), 0.0)


def test_a_retreat_enters_no_estimated_body_to_leave_an_uncertainty_margin():
    """Ranked by keep-out clearance alone, the best retreat west (-x) crosses a charted 5 m
    obstacle (score -5 m) rather than go north or south into the wide uncertainty margins of two
    loitering tracks (score -96 m, their bodies 45 m clear): offline seed 33 flew such a retreat
    28 m into a charted obstacle. The body comes first: the retreat is north or south."""
    threat = moving((100.0, 0.0, 50.0), (-1.0, 0.0, 0.0))                  # its body over the hold in 60 s
    chart = ObstacleSpec(kind=ObstacleKind.STATIC_KNOWN, position=(-200.0, 0.0, 50.0), radius=5.0, obstacle_id=9)
    loiter = [ObstacleSpec(kind=ObstacleKind.MOVING, position=(0.0, y, 50.0), radius=30.0, position_sigma_rate=2.0,
                           t0=-400.0, obstacle_id=10 + i) for i, y in enumerate((480.0, -480.0))]
    f = field(threat, chart, *loiter)
    r = plan_retreat(HOLD, 0.0, f, 3.0, distances=(400.0,), headings=4)
    assert r is not None and r.stay_clearance == pytest.approx(-10.0, abs=0.5)
    assert abs(r.target[0]) < 1e-6 and abs(r.target[1]) == pytest.approx(400.0)
    assert r.body_clearance >= 0.0 and r.clearance < -5.0                  # deep in a margin, no body
    pts, times = retreat_path(HOLD, r.target, 0.0, 3.0)
    assert float(np.min(f.body_clearance(pts, times))) >= 0.0
    west, wt = retreat_path(HOLD, (-400.0, 0.0, 50.0), 0.0, 3.0)
    assert min_clearance(f, west, wt) > r.clearance                        # what keep-outs alone would pick
    assert float(np.min(f.body_clearance(west, wt))) < 0.0                 # ... through the chart's body
