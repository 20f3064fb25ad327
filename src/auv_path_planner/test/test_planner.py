"""B-spline, cost (eq. 15-16), BBO and the planner."""
import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from auv_path_planner.core.bbo import BBOConfig, bbo_minimise
from auv_path_planner.core.bspline import arc_lengths, basis_matrix, curves, make_corridor
from auv_path_planner.core.cost import CostModel
from auv_path_planner.core.obstacles import ObstacleField, ObstacleKind, ObstacleSpec
from auv_path_planner.core.planner import (PathPlannerConfig, nearest_on_polyline, plan_path, replan_interval,
                                           rest_of_path)
from auv_path_planner.core.scenario import make_leg_scenario

FAST = PathPlannerConfig(iterations=40)


@pytest.mark.parametrize("order", [2, 3, 4, 5])
def test_bspline_endpoints_and_bounds(order):
    a, b = np.array([100.0, -50.0, 10.0]), np.array([2100.0, 950.0, 70.0])
    cor = make_corridor(a, b, n_free=8, depth_floor=100.0)
    rng = np.random.default_rng(0)
    genes = rng.random((30, 24))
    ctrl = cor.decode(genes)
    assert ctrl.shape == (30, 10, 3)
    B = basis_matrix(10, order, np.linspace(0, 1, 101))
    assert B.shape == (101, 10)
    np.testing.assert_allclose(B.sum(axis=1), 1.0)
    assert np.all(B >= 0)
    pts = curves(B, ctrl)
    np.testing.assert_allclose(pts[:, 0], np.broadcast_to(a, (30, 3)), atol=1e-9)
    np.testing.assert_allclose(pts[:, -1], np.broadcast_to(b, (30, 3)), atol=1e-9)
    # control points inside the corridor; curve depth within [0, floor]
    leg = cor.world_to_leg(ctrl[:, 1:-1])
    assert np.all(leg >= cor.lo - 1e-6) and np.all(leg <= cor.hi + 1e-6)
    assert np.all(pts[..., 2] >= 0) and np.all(pts[..., 2] <= 100.0)
    # planes decoding agrees with the (P, n, 3) decoding
    xc, yc, zc = cor.decode_planes(genes)
    np.testing.assert_allclose(np.stack([xc, yc, zc], -1), ctrl)
    # the straight-line genes give the straight segment
    sp = curves(B, cor.decode(cor.straight_genes()[None]))[0]
    d = sp - a
    cross = np.cross(d, (b - a) / np.linalg.norm(b - a))
    assert np.max(np.linalg.norm(cross, axis=1)) < 1e-6
    seg, cum = arc_lengths(sp[None])
    assert cum[0, -1] == pytest.approx(np.linalg.norm(b - a))


def test_corridor_eq8_10_along_bounds():
    cor = make_corridor((0, 0, 0), (8000, 0, 0), n_free=8, along_margin=0.0)
    np.testing.assert_allclose(cor.lo[:, 0], np.arange(8) * 1000.0)
    np.testing.assert_allclose(cor.hi[:, 0], np.arange(1, 9) * 1000.0)


def test_straight_line_when_nothing_in_the_way():
    a, b = (0.0, 0.0, 20.0), (4000.0, 3000.0, 40.0)
    far = ObstacleSpec(ObstacleKind.STATIC_KNOWN, (0.0, 4000.0, 30.0), radius=100.0)
    for field in (ObstacleField.empty(), ObstacleField.from_specs([far])):
        r = plan_path(a, b, 100.0, field, FAST, np.random.default_rng(1))
        assert r.valid and r.violation == 0.0 and r.reason == ""
        L = np.linalg.norm(np.subtract(b, a))
        assert r.length == pytest.approx(L, rel=1e-3)
        assert r.flight_time == pytest.approx(r.length / 3.0)
        np.testing.assert_allclose(r.points[0], a)
        np.testing.assert_allclose(r.points[-1], b)
        assert r.times[0] == 100.0 and r.times[-1] == pytest.approx(100.0 + r.flight_time)
        assert np.all(np.diff(r.times) > 0)


def _random_field(rng, n):
    specs = []
    for i in range(n):
        kind = ObstacleKind(int(rng.integers(1, 5)))
        kw = {}
        if kind == ObstacleKind.STATIC_UNCERTAIN:
            kw["radius_sigma"] = float(rng.uniform(0, 10))
        if kind >= ObstacleKind.MOVING:
            kw["velocity"] = tuple(rng.uniform(-1, 1, 3))
            kw["position_sigma_rate"] = float(rng.uniform(0, 1))
        if kind == ObstacleKind.DRIFTING:
            kw["current"] = tuple(rng.uniform(-0.3, 0.3, 3))
            kw["current_spread"] = 0.2
        specs.append(ObstacleSpec(kind, tuple(rng.uniform([0, -300, 0], [2000, 300, 100])),
                                  radius=float(rng.uniform(5, 150)), t0=float(rng.uniform(-50, 50)),
                                  **kw))
    return ObstacleField.from_specs(specs)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n=st.integers(0, 6))
def test_violation_zero_iff_clear_of_every_keepout(seed, n):
    """Penalty is 0 exactly when every sample clears every keep-out at its passing time."""
    rng = np.random.default_rng(seed)
    field = _random_field(rng, n)
    cor = make_corridor((0, 0, 50), (2000, 0, 50), 8)
    B = basis_matrix(10, 4, np.linspace(0, 1, 40))
    pts = curves(B, cor.decode(rng.random((8, 24))))
    # include the straight line: often clear
    pts[0] = curves(B, cor.decode(cor.straight_genes()[None]))[0]
    model = CostModel(field, 0.0, 3.0, penalty=100.0, depth_floor=100.0)
    ex = model.evaluate(pts, exact=True)
    _, cum = arc_lengths(pts)
    times = cum / 3.0
    clear = np.all(field.clearance(pts, times) >= 0, axis=(1, 2)) if n else np.ones(8, bool)
    np.testing.assert_array_equal(ex.violation == 0.0, clear)
    np.testing.assert_allclose(ex.cost, ex.flight_time + 100.0 * ex.violation)
    # the fast optimisation mode agrees when not inflated
    fast = model.evaluate(pts, inflate=False)
    np.testing.assert_allclose(fast.violation, ex.violation, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fast.length, ex.length)
    # and inflation is conservative: never less violation
    infl = model.evaluate(pts)
    assert np.all(infl.violation >= fast.violation - 1e-9)
    if n:
        np.testing.assert_allclose(ex.min_clearance, np.min(field.clearance(pts, times), axis=(1, 2)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), n=st.integers(1, 6))
def test_the_optimiser_keeps_the_growth_the_check_caps(seed, n):
    """A track's keep-out stops growing ``sigma_horizon`` after its stamp in the validation
    (exact mode) only; the optimisation mode lets it grow until the vehicle passes (see the
    module docstring of core.cost for why): it never sees less violation than the check, and the
    same without a cap."""
    rng = np.random.default_rng(seed)
    free = _random_field(rng, n)
    capped = dataclasses.replace(free, sigma_horizon=np.where(rng.random(n) < 0.5, rng.uniform(0.0, 400.0, n), np.inf))
    cor = make_corridor((0, 0, 50), (2000, 0, 50), 8)
    B = basis_matrix(10, 4, np.linspace(0, 1, 40))
    pts = curves(B, cor.decode(rng.random((8, 24))))
    for field in (free, capped):
        model = CostModel(field, 0.0, 3.0, penalty=100.0, depth_floor=100.0)
        fast, ex = model.evaluate(pts, inflate=False), model.evaluate(pts, exact=True)
        assert np.all(fast.violation >= ex.violation - 1e-6 * (1.0 + ex.violation))
    free_fast = CostModel(free, 0.0, 3.0, penalty=100.0, depth_floor=100.0).evaluate(pts, inflate=False)
    np.testing.assert_allclose(fast.violation, free_fast.violation)      # the optimiser ignores the cap


def test_depth_violation_counted():
    model = CostModel(ObstacleField.empty(), 0.0, 3.0, depth_floor=100.0)
    pts = np.array([[[0, 0, 10.0], [100, 0, 120.0], [200, 0, 10.0]]])
    for exact in (True, False):
        assert model.evaluate(pts, exact=exact).violation[0] > 0
    pts[0, 1, 2] = 50.0
    assert model.evaluate(pts, exact=True).violation[0] == 0.0


def _crossing_obstacle(t_cross_offset):
    """A moving obstacle crossing the straight line x in [0, 3000] at x = 1500 at time
    (vehicle passing time + t_cross_offset)."""
    t_pass = 1500.0 / 3.0
    t_cross = t_pass + t_cross_offset
    v = np.array([0.0, 1.0, 0.0])
    p0 = np.array([1500.0, 0.0, 50.0]) - v * t_cross   # at t0 = 0
    return ObstacleSpec(ObstacleKind.MOVING, tuple(p0), velocity=tuple(v), radius=60.0,
                        position_sigma_rate=0.2)


def test_moving_obstacle_crossing_at_passing_time_forces_detour():
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    field = ObstacleField.from_specs([_crossing_obstacle(0.0)])
    # the straight line collides
    model = CostModel(field, 0.0, 3.0)
    S = np.linspace(0, 1, 301)[:, None]
    straight = np.asarray(a) + S * (np.subtract(b, a))
    assert model.evaluate(straight[None], exact=True).violation[0] > 0
    r = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(2))
    assert r.valid and r.violation == 0.0 and r.min_clearance >= 0.0
    # it leaves the straight line by a good part of the keep-out radius (~73 m)
    assert np.max(np.hypot(r.points[:, 1], r.points[:, 2] - 50.0)) > 40.0
    # checked at the passing times of the returned points
    assert np.all(field.clearance(r.points, r.times) >= 0)


def test_moving_obstacle_that_has_passed_does_not_force_detour():
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    # it crossed the line 900 s before the vehicle gets there: 900 m away by then
    field = ObstacleField.from_specs([_crossing_obstacle(-900.0)])
    r = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(2))
    assert r.valid
    assert r.length == pytest.approx(3000.0, rel=1e-3)
    assert np.max(np.hypot(r.points[:, 1], r.points[:, 2] - 50.0)) < 5.0


def test_static_obstacle_on_the_line_forces_detour():
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    wall = ObstacleSpec(ObstacleKind.STATIC_UNCERTAIN, (1500.0, 10.0, 50.0), radius=150.0,
                        radius_sigma=10.0)
    field = ObstacleField.from_specs([wall])
    r = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(4))
    assert r.valid
    d = np.linalg.norm(r.points - np.array([1500.0, 10.0, 50.0]), axis=1)
    assert d.min() >= 180.0 - 1e-6
    assert r.min_clearance >= 0


def _polyline(points: np.ndarray, step: float = 0.5) -> np.ndarray:
    """The straight lines between ``points`` (what the vehicle flies), sampled every ``step`` m."""
    out = [points[:1]]
    for p, q in zip(points[:-1], points[1:]):
        n = max(int(np.ceil(np.linalg.norm(q - p) / step)), 1)
        out.append(p + (q - p) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def test_the_flown_polyline_keeps_the_clearance_margin_from_a_keep_out_it_hugs():
    """Regression (offline seeds 12 and 14): a plan reported collision free whose 25 m pose
    spacing cut 0.1-0.7 m into a charted obstacle it went round (the chord's sagitta); the
    keep-outs had no margin either, so the spline itself touched them."""
    centre = np.array([1500.0, 0.0, 50.0])
    rock = ObstacleSpec(ObstacleKind.STATIC_KNOWN, tuple(centre), radius=100.0)
    field = ObstacleField.from_specs([rock])
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    for margin in (1.0, 3.0):
        cfg = dataclasses.replace(FAST, clearance_margin=margin)
        r = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(4))
        assert r.valid and r.min_clearance >= margin - 1e-6    # against the keep-out as given
        flown = _polyline(r.points)
        clear = np.linalg.norm(flown - centre, axis=1) - 100.0
        assert clear.min() >= 0.5 * margin, clear.min()
        # dense poses only near the keep-out: every check_spacing there, output_spacing elsewhere
        gaps = np.linalg.norm(np.diff(r.points, axis=0), axis=1)
        close = np.linalg.norm(r.points - centre, axis=1) - 100.0 < cfg.output_spacing
        near = close[:-1] & close[1:]
        assert np.all(gaps[near] <= cfg.check_spacing * 1.5) and gaps[~near].max() > 4 * cfg.check_spacing
    bare = plan_path(a, b, 0.0, field, dataclasses.replace(FAST, clearance_margin=0.0), np.random.default_rng(4))
    assert bare.valid and 0.0 <= bare.min_clearance < 1.0                # the paper's keep-out: touched


def test_unreachable_goal_is_invalid_with_reason():
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    blocker = ObstacleSpec(ObstacleKind.STATIC_KNOWN, (3000.0, 0.0, 50.0), radius=200.0,
                           obstacle_id=42)
    r = plan_path(a, b, 0.0, ObstacleField.from_specs([blocker]), FAST, np.random.default_rng(0))
    assert not r.valid and r.violation > 0
    assert "goal inside the keep-out of obstacle id 42" in r.reason
    assert r.points.shape[1] == 3 and len(r.times) == len(r.points)


def _crossing_goal(vy: float):
    """A moving obstacle (radius 150 m, no position noise) that crosses the goal of a 600 m leg
    (flown in 200 s; too short for a detour that waits it out) eastward at ``vy`` m/s, centred on
    the goal 200 s after departure."""
    spec = ObstacleSpec(ObstacleKind.MOVING, (3000.0, -200.0 * vy, 50.0), radius=150.0,
                        velocity=(0.0, vy, 0.0), position_sigma_rate=0.0, obstacle_id=9)
    return ObstacleField.from_specs([spec])


def test_hold_short_of_a_goal_an_obstacle_is_passing_over():
    """The goal lies inside a moving keep-out at the arrival: with ``hold_short_wait`` the path
    stops short of it (collision free, the goal not reached) when the obstacle is predicted to
    have passed within the wait; without it (or when it passes too late) the least-violation path
    to the goal comes back as before."""
    a, b = (2400.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    field = _crossing_goal(0.2)                       # the goal is clear again ~800 s after arrival
    off = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(1))
    assert not off.valid and "goal inside the keep-out of obstacle id 9" in off.reason
    assert off.short_of_goal == 0.0
    cfg = PathPlannerConfig(iterations=40, hold_short_wait=900.0)
    r = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(1))
    assert r.valid and r.violation == 0.0 and r.short_of_goal > 0.0
    assert "holding" in r.reason and "obstacle id 9" in r.reason
    end = r.points[-1]
    assert np.linalg.norm(end - np.array(b)) == pytest.approx(r.short_of_goal)
    assert r.min_clearance >= cfg.hold_short_margin - 1e-6
    # the hold at the end stays clear until the goal has cleared
    assert np.all(field.clearance(np.broadcast_to(end, (30, 3)), r.times[-1] + np.arange(30) * 5.0) > 0)
    assert r.flight_time == pytest.approx(r.length / cfg.speed)
    slow = plan_path(a, b, 0.0, _crossing_goal(0.05), cfg, np.random.default_rng(1))   # passes in ~3200 s
    assert not slow.valid and slow.short_of_goal == 0.0


def test_stand_off_from_a_goal_that_stays_blocked():
    """The goal lies inside a keep-out that clears only long after the wait: the path reports
    ``goal_blocked``; asked to stand off, it stops short of the keep-out (collision free, the
    goal not reached) instead of entering it. A goal that clears within the wait is held short
    of, not blocked; a clear goal is neither."""
    a, b = (2400.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    cfg = PathPlannerConfig(iterations=40, hold_short_wait=120.0)
    slow = _crossing_goal(0.05)                                    # passes in ~3200 s
    into = plan_path(a, b, 0.0, slow, cfg, np.random.default_rng(1))
    assert into.goal_blocked and not into.valid and into.short_of_goal == 0.0
    r = plan_path(a, b, 0.0, slow, cfg, np.random.default_rng(1), stand_off=True)
    assert r.goal_blocked and r.valid and r.violation == 0.0 and r.short_of_goal > 0.0
    assert "standing off" in r.reason and "covered by obstacle id 9" in r.reason
    assert np.linalg.norm(r.points[-1] - np.array(b)) == pytest.approx(r.short_of_goal)
    assert r.min_clearance >= cfg.hold_short_margin - 1e-6
    assert r.flight_time == pytest.approx(r.length / cfg.speed)
    held = plan_path(a, b, 0.0, _crossing_goal(0.2), PathPlannerConfig(iterations=40, hold_short_wait=900.0),
                     np.random.default_rng(1), stand_off=True)
    assert held.valid and not held.goal_blocked and "holding" in held.reason
    clear = plan_path(a, (2400.0, -600.0, 50.0), 0.0, slow, cfg, np.random.default_rng(1), stand_off=True)
    assert clear.valid and not clear.goal_blocked and clear.short_of_goal == 0.0
    # only the uncertainty margin of a keep-out covers the goal (the body is 200 m off): not
    # blocked, the path goes in as before
    vague = ObstacleField.from_specs([ObstacleSpec(ObstacleKind.MOVING, (3200.0, 0.0, 50.0), radius=150.0,
                                                   velocity=(0.0, 0.001, 0.0), position_sigma_rate=5.0,
                                                   obstacle_id=5)])
    assert np.all(vague.clearance(np.array(b), 200.0) < 0) and np.all(vague.body_clearance(np.array(b), 200.0) > 0)
    r = plan_path(a, b, 0.0, vague, cfg, np.random.default_rng(1), stand_off=True)
    assert not r.goal_blocked and not r.valid and r.short_of_goal == 0.0
    assert np.allclose(r.points[-1], b)


def test_cut_before_the_goal_obstacle_not_at_a_keep_out_passed_close_by():
    """The cut of a hold short / stand-off is where the path first comes within the margin of
    the keep-out over the goal; passing another keep-out within the margin on the way does not
    cut it there, entering one does (no cut)."""
    from auv_path_planner.core.planner import cut_before_goal_obstacle
    pts = np.stack([np.linspace(0.0, 1000.0, 201), np.zeros(201), np.full(201, 50.0)], axis=1)
    times = np.linspace(0.0, 1000.0 / 3.0, 201)
    goal_obs = ObstacleSpec(ObstacleKind.STATIC_KNOWN, (1000.0, 0.0, 50.0), radius=100.0, obstacle_id=1)
    for passed_at, expect in ((105.0, True), (95.0, False)):          # 5 m clear / 5 m inside
        side = ObstacleSpec(ObstacleKind.STATIC_KNOWN, (500.0, passed_at, 50.0), radius=100.0, obstacle_id=2)
        got = cut_before_goal_obstacle(pts, times, ObstacleField.from_specs([goal_obs, side]), 10.0)
        if expect:
            i, oid = got
            assert oid == 1 and pts[i, 0] == pytest.approx(890.0)     # the last point 10 m from it
        else:
            assert got is None


def test_hold_short_where_the_vehicle_already_is():
    """The vehicle is already within the margin of a keep-out that covers the goal and moves off
    it slowly: the path holds where the vehicle is (two equal points, zero length)."""
    spec = ObstacleSpec(ObstacleKind.MOVING, (3000.0, 0.0, 50.0), radius=150.0, velocity=(0.0, 0.05, 0.0),
                        position_sigma_rate=0.0, obstacle_id=4)
    field = ObstacleField.from_specs([spec])
    a = (3000.0, -155.0, 50.0)                           # 5 m behind it
    cfg = PathPlannerConfig(iterations=40, hold_short_wait=1500.0)
    r = plan_path(a, (3000.0, -100.0, 50.0), 0.0, field, cfg, np.random.default_rng(1))
    assert r.valid and r.length == 0.0 and r.flight_time == 0.0
    assert len(r.points) == 2 and np.allclose(r.points, np.array(a))
    assert r.short_of_goal == pytest.approx(55.0)


def test_restarts_only_when_a_restart_could_help():
    """No collision-free path: the planner restarts (``restarts`` extra BBO runs) when the best
    path cuts a keep-out on the way, but not when the goal itself is inside one at the arrival."""
    a, b = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)

    def evaluations(centre, radius, restarts):
        spec = ObstacleSpec(ObstacleKind.STATIC_KNOWN, centre, radius=radius, obstacle_id=7)
        cfg = PathPlannerConfig(iterations=10, restarts=restarts)
        r = plan_path(a, b, 0.0, ObstacleField.from_specs([spec]), cfg, np.random.default_rng(0))
        assert not r.valid
        return r.evaluations

    one_run = evaluations((3000.0, 0.0, 50.0), 200.0, 0)
    assert evaluations((3000.0, 0.0, 50.0), 200.0, 2) == one_run          # goal blocked: one run
    wall = ((1500.0, 0.0, 50.0), 1400.0)                                  # wider than the corridor
    assert evaluations(*wall, 2) == 3 * evaluations(*wall, 0)


def test_rest_of_path_starts_where_the_vehicle_is_not_where_the_plan_stamps_put_it():
    pts = np.array([[0.0, 0.0, 10.0], [100.0, 0.0, 10.0], [100.0, 100.0, 10.0]])
    # 3 m off the first segment at x = 42: the rest begins at its foot, 158 m to go
    samples, ahead = rest_of_path(pts, [42.0, 3.0, 10.0], 25.0)
    np.testing.assert_allclose(samples[0], [42.0, 0.0, 10.0])
    np.testing.assert_allclose(samples[-1], pts[-1])
    assert ahead[0] == 0.0 and ahead[-1] == pytest.approx(158.0)
    assert np.all(np.diff(ahead) > 0) and np.all(np.diff(ahead)[:-1] == pytest.approx(25.0))
    # samples lie on the path: the corner is passed at 58 m
    k = int(np.argmin(np.abs(ahead - 75.0)))
    np.testing.assert_allclose(samples[k], [100.0, 17.0, 10.0])
    # at (or beyond) the end: one sample, nothing left to fly
    samples, ahead = rest_of_path(pts, [130.0, 120.0, 10.0], 25.0)
    np.testing.assert_allclose(samples, pts[-1:])
    assert ahead.tolist() == [0.0]
    samples, ahead = rest_of_path(pts[:1], [5.0, 0.0, 0.0], 25.0)
    assert samples.shape == (1, 3) and ahead.tolist() == [0.0]


def test_nearest_on_polyline_searches_only_within_max_arc_of_the_start():
    # a path that comes back: its later pass (1 m away, arc 397.5 m) is nearer than its start (2.5 m)
    pts = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [100.0, 100.0, 0.0], [0.0, 100.0, 0.0], [0.0, 2.0, 0.0]])
    k, frac, point, s, cum = nearest_on_polyline(pts, [1.0, 2.5, 0.0])
    assert (k, s) == (3, pytest.approx(397.5))
    np.testing.assert_allclose(point, [0.0, 2.5, 0.0])
    np.testing.assert_allclose(cum, [0.0, 100.0, 200.0, 300.0, 398.0])
    k, frac, point, s, _ = nearest_on_polyline(pts, [1.0, 2.5, 0.0], max_arc=50.0)
    assert (k, frac, s) == (0, pytest.approx(0.01), pytest.approx(1.0))
    np.testing.assert_allclose(point, [1.0, 0.0, 0.0])
    k, frac, point, s, _ = nearest_on_polyline(pts, [1.0, 2.5, 0.0], max_arc=-1.0)
    assert (k, s) == (-1, 0.0)
    np.testing.assert_allclose(point, pts[0])


def test_replan_interval_doubles_after_each_replan_not_adopted_up_to_the_cap():
    assert [replan_interval(15.0, 60.0, k) for k in range(5)] == [15.0, 30.0, 60.0, 60.0, 60.0]
    assert replan_interval(15.0, 5.0, 3) == 15.0          # a cap below the minimum: the minimum
    assert replan_interval(0.0, 60.0, 4) == 0.0
    assert replan_interval(15.0, 60.0, 10 ** 6) == 60.0   # no overflow


def test_determinism_under_seed():
    a, b = np.array([0.0, 0.0, 30.0]), np.array([4000.0, 800.0, 50.0])
    specs = make_leg_scenario("current", a, b, 10, np.random.default_rng(5))
    field = ObstacleField.from_specs(specs)
    r1 = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(9))
    r2 = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(9))
    r3 = plan_path(a, b, 0.0, field, FAST, np.random.default_rng(10))
    np.testing.assert_array_equal(r1.points, r2.points)
    assert r1.cost == r2.cost
    for k in r1.history:
        np.testing.assert_array_equal(r1.history[k], r2.history[k])
    assert not np.array_equal(r1.control_points, r3.control_points)


def test_paper_method_and_history():
    a, b = np.array([0.0, 0.0, 30.0]), np.array([3000.0, 0.0, 30.0])
    field = ObstacleField.from_specs(make_leg_scenario("static", a, b, 8, np.random.default_rng(1)))
    cfg = PathPlannerConfig(method="paper", iterations=30)
    r = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(3))
    h = r.history
    assert len(h["best_cost"]) == 31
    assert np.all(np.diff(h["best_cost"]) <= 1e-9)          # elitism: best never worsens
    assert np.all(h["cost_min"] <= h["cost_mean"]) and np.all(h["cost_mean"] <= h["cost_max"])
    assert r.evaluations == 50 * 31
    bcp = h["best_control_points"]
    assert bcp.shape == (31, 10, 3)
    np.testing.assert_allclose(bcp[-1], r.control_points)


def test_bbo_minimises_a_quadratic():
    target = np.linspace(0.2, 0.8, 6)

    def f(g):
        c = np.sum((g - target) ** 2, axis=1)
        return c, np.zeros(len(g)), c

    for method in ("paper", "improved"):
        for model in ("constant", "species"):
            res = bbo_minimise(f, 6, np.random.default_rng(0), BBOConfig(method=method, mutation_model=model))
            assert res.best_cost < 1e-3
    # the model is used: with migration off, mutation alone moves the habitats
    a, b = (bbo_minimise(f, 6, np.random.default_rng(0), BBOConfig(method="paper", alpha=0.0, mutation=0.5,
                                                                    mutation_model=m)) for m in ("constant", "species"))
    assert not np.array_equal(a.best_genes, b.best_genes)


def test_a_stop_ends_the_search_at_the_next_iteration_and_keeps_the_best_so_far():
    """``stop`` (a node shutting down mid-plan) is asked after every iteration: the search ends
    there with the best habitat so far and no local refinement; a stop that never says True
    changes nothing (same seed, same path)."""
    a, b = np.array([0.0, 0.0, 30.0]), np.array([3000.0, 0.0, 30.0])
    field = ObstacleField.from_specs(make_leg_scenario("static", a, b, 8, np.random.default_rng(1)))
    cfg = PathPlannerConfig(iterations=200, restarts=2)
    asked = []

    def stop():
        asked.append(1)
        return len(asked) >= 3
    cut = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(3), stop=stop)
    assert len(cut.history["best_cost"]) == 4                   # the initial population + 3 iterations
    assert cut.evaluations == cfg.population * 4                # no refinement, no restart
    assert np.isfinite(cut.cost) and len(cut.points) >= 2
    whole = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(3))
    again = plan_path(a, b, 0.0, field, cfg, np.random.default_rng(3), stop=lambda: False)
    np.testing.assert_array_equal(whole.points, again.points)
    assert len(whole.history["best_cost"]) == 201


@pytest.mark.parametrize("kw, field", [
    ({"speed": 0.0}, "speed"), ({"order": 1}, "order"), ({"keep": 50}, "keep"),
    ({"population": 1}, "population"), ({"method": "ga"}, "method"),
    ({"sample_spacing": float("nan")}, "sample_spacing"), ({"mutation": 2.0}, "mutation"),
    ({"max_leg_length": 0.0}, "max_leg_length"), ({"mutation_model": "eq3"}, "mutation_model"),
])
def test_config_validation_names_field(kw, field):
    with pytest.raises(ValueError, match=field):
        PathPlannerConfig(**kw)


@pytest.mark.parametrize("start, goal, dep, field", [
    ((np.nan, 0, 0), (1, 0, 0), 0.0, "start"),
    ((0, 0, 0), (np.inf, 0, 0), 0.0, "goal"),
    ((5, 5, 5), (5, 5, 5), 0.0, "goal"),
    ((0, 0, 0), (100, 0, 0), np.nan, "departure_time"),
    ((0, 0, -5), (100, 0, 0), 0.0, "start"),
    ((0, 0, 0), (100, 0, 500), 0.0, "goal"),
    ((0, 0, 0), (60000, 0, 0), 0.0, "more than max_leg_length=50000 m"),
])
def test_bad_requests_raise(start, goal, dep, field):
    with pytest.raises(ValueError, match=field):
        plan_path(start, goal, dep, ObstacleField.empty(), FAST, np.random.default_rng(0))


def _start_inside_field():
    """A quasi-static obstacle whose keep-out (radius 100 + 3 x radius sigma 10 = 130 m) contains
    the start, which lies 115 m from its centre (outside the 100 m body), between start and goal."""
    return ObstacleField.from_specs([
        ObstacleSpec(kind=ObstacleKind.STATIC_UNCERTAIN, position=(115.0, 0.0, 30.0), radius=100.0,
                     radius_sigma=10.0, obstacle_id=7)])


def test_start_inside_keepout_plans_a_valid_exit():
    """Regression (mission engineer): a start inside a predicted keep-out used to give
    valid=False forever, so the vehicle kept its old path into the obstacle."""
    a, b = np.array([0.0, 0.0, 30.0]), np.array([2000.0, 100.0, 30.0])
    f = _start_inside_field()
    assert f.clearance(a, 0.0)[0] < 0
    old = plan_path(a, b, 0.0, f, PathPlannerConfig(iterations=40, exit_keepout=False), np.random.default_rng(1))
    assert not old.valid
    res = plan_path(a, b, 0.0, f, FAST, np.random.default_rng(1))
    assert res.valid and res.exit_obstacles == (7,)
    assert res.start_clearance < 0 and res.min_clearance < 0     # honest: the start is inside
    # the exit never goes deeper than the start: distance to the predicted centre never
    # drops below the start's (less the 1 m margin), and the path ends outside the keep-out
    c, ko = f.predict(res.times)
    d = np.linalg.norm(res.points - c[:, 0], axis=1)
    d0 = float(np.linalg.norm(a - c[0, 0]))
    assert np.all(d >= d0 - 1.0 - 1e-6)
    assert f.clearance(res.points[-1], res.times[-1])[0] > 0
    assert res.violation == 0.0


def test_exit_mode_changes_nothing_when_the_start_is_clear():
    a, b = np.array([0.0, 0.0, 30.0]), np.array([3000.0, 0.0, 30.0])
    f = ObstacleField.from_specs(make_leg_scenario("moving", a, b, 5, np.random.default_rng(4)))
    assert np.all(f.clearance(a, 0.0) > 0)
    r1 = plan_path(a, b, 0.0, f, FAST, np.random.default_rng(3))
    r2 = plan_path(a, b, 0.0, f, PathPlannerConfig(iterations=40, exit_keepout=False), np.random.default_rng(3))
    assert r1.exit_obstacles == () and np.array_equal(r1.points, r2.points) and r1.valid == r2.valid


def test_exit_from_a_young_track_whose_keepout_outgrows_the_vehicle():
    """Regression (mission seed 1 after the scenario fix): a fresh track (velocity sigma 1.5 m/s,
    keep-out growing at 4.5 m/s > 3 m/s) 5 m from the vehicle: no path could leave its
    keep-out, the replan was invalid and the vehicle flew on into the obstacle."""
    P = np.diag([4.0, 4.0, 4.0, 2.25, 2.25, 2.25])[None]
    f = ObstacleField.from_tracks(0.0, np.array([[125.0, 0.0, 30.0]]), np.array([[-0.8, 0.0, 0.0]]),
                                  P, [120.0], [1.0], [1e-5], ids=[3], diffusion=[0.09])
    a, b = np.array([0.0, 0.0, 30.0]), np.array([1500.0, 50.0, 30.0])
    assert f.clearance(a, 0.0)[0] < 0 and f.predict(10.0)[1][0] - f.predict(0.0)[1][0] > 30.0
    res = plan_path(a, b, 0.0, f, FAST, np.random.default_rng(2))
    assert res.valid and res.exit_obstacles == (3,)
    c, _ = f.predict(res.times)
    d = np.linalg.norm(res.points - c[:, 0], axis=1)
    assert np.all(d >= np.linalg.norm(a - c[0, 0]) - 1.0 - 1e-6)
    assert np.all(d - 120.0 > 0)          # never into the body itself


def test_a_midleg_replan_is_adopted_only_when_valid_or_less_in_conflict():
    from auv_path_planner.core.planner import PathResult, adopt_replan, evaluate_path
    f = ObstacleField.from_specs([ObstacleSpec(kind=ObstacleKind.STATIC_KNOWN, position=(1000.0, 0.0, 30.0),
                                               radius=100.0)])
    rest = np.stack([np.linspace(0.0, 2000.0, 401), np.zeros(401), np.full(401, 30.0)], axis=1)  # through it
    cfg = PathPlannerConfig()
    current = evaluate_path(rest, 0.0, f, cfg)[1]
    assert current > 0

    def res(valid, violation):
        return PathResult(points=rest, times=np.linspace(0.0, 1.0, 401), length=2000.0, flight_time=1.0,
                          violation=violation, valid=valid, min_clearance=-1.0, cost=0.0, planning_time=0.0)
    assert adopt_replan(res(True, 0.0), rest, 0.0, f, cfg)[0]
    ok, cur = adopt_replan(res(False, 0.5 * current), rest, 0.0, f, cfg)
    assert ok and cur == pytest.approx(current)
    assert not adopt_replan(res(False, 2.0 * current), rest, 0.0, f, cfg)[0]
    assert not adopt_replan(res(False, current), rest, 0.0, f, cfg)[0]
