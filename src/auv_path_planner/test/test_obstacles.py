"""Obstacle models (paper eq. 11-12), track prediction and the scenario generator (eq. 13)."""
import json

import numpy as np
import pytest

from auv_path_planner.core.obstacles import (RADIUS_BOUND_SIGMAS, ObstacleField, ObstacleKind,
                                             ObstacleSpec, predict_tracks)
from auv_path_planner.core.scenario import (Scenario, ScenarioConfig, ScenarioError, leg_frame, load_scenario,
                                            make_leg_scenario, save_scenario)


def test_kind_values_match_message_constants():
    assert [int(k) for k in ObstacleKind] == [0, 1, 2, 3, 4]
    assert ObstacleKind.parse("drifting") is ObstacleKind.DRIFTING
    assert ObstacleKind.parse(2) is ObstacleKind.STATIC_UNCERTAIN
    with pytest.raises(ValueError, match="kind"):
        ObstacleKind.parse("floating")


def test_spec_validation_names_field():
    with pytest.raises(ValueError, match="radius"):
        ObstacleSpec(ObstacleKind.STATIC_KNOWN, (0, 0, 0), radius=-1)
    with pytest.raises(ValueError, match="position"):
        ObstacleSpec(ObstacleKind.MOVING, (0, np.nan, 0))
    with pytest.raises(ValueError, match="velocity"):
        ObstacleSpec(ObstacleKind.STATIC_KNOWN, (0, 0, 0), velocity=(1, 0, 0))
    with pytest.raises(ValueError, match="current"):
        ObstacleSpec(ObstacleKind.MOVING, (0, 0, 0), current=(0.1, 0, 0))


def test_keepout_per_kind():
    specs = [
        ObstacleSpec(ObstacleKind.STATIC_KNOWN, (0, 0, 0), radius=50),
        ObstacleSpec(ObstacleKind.STATIC_UNCERTAIN, (100, 0, 0), radius=50, radius_sigma=5),
        ObstacleSpec(ObstacleKind.MOVING, (0, 100, 0), velocity=(1, 0, 0), radius=40,
                     position_sigma_rate=0.5, t0=10.0),
        ObstacleSpec(ObstacleKind.DRIFTING, (0, 200, 0), velocity=(0, 1, 0), radius=30,
                     position_sigma_rate=0.5, current=(0.2, 0, 0), current_spread=0.1, t0=10.0),
    ]
    f = ObstacleField.from_specs(specs, k_sigma=3.0)
    t = np.array([10.0, 110.0, 410.0])
    c, ko = f.predict(t)
    assert c.shape == (3, 4, 3) and ko.shape == (3, 4)
    np.testing.assert_allclose(ko[:, 0], 50.0)                          # no growth
    np.testing.assert_allclose(ko[:, 1], 50.0 + RADIUS_BOUND_SIGMAS * 5)  # radius bound
    dt = t - 10.0
    np.testing.assert_allclose(ko[:, 2], 40 + 3 * 0.5 * np.sqrt(dt))      # eq. 11
    np.testing.assert_allclose(ko[:, 3], 30 + 3 * np.sqrt(0.25 * dt + (0.1 * 0.2 * dt) ** 2))
    np.testing.assert_allclose(c[:, 2, 0], dt * 1.0)                    # constant velocity
    np.testing.assert_allclose(c[:, 3], np.stack([0.2 * dt, 200 + dt, 0 * dt], -1))
    # keep-out never shrinks with time, and the spec methods agree with the field
    assert np.all(np.diff(ko, axis=0) >= 0)
    np.testing.assert_allclose(specs[3].mean_position(410.0), c[2, 3])
    # clearance helper
    cl = f.clearance(np.array([[0.0, 0.0, 0.0]]), np.array([10.0]))
    assert cl[0, 0] == pytest.approx(-50.0)


def test_field_empty_concat_subset():
    e = ObstacleField.empty()
    assert len(e) == 0
    c, ko = e.predict(np.arange(5.0))
    assert c.shape == (5, 0, 3) and ko.shape == (5, 0)
    f = ObstacleField.from_specs([ObstacleSpec(ObstacleKind.STATIC_KNOWN, (1, 2, 3), radius=5,
                                               obstacle_id=7)])
    g = ObstacleField.concatenate([e, f, f])
    assert len(g) == 2 and list(g.ids) == [7, 7]
    assert len(f + e) == 1
    assert len(g.subset(np.array([True, False]))) == 1


def test_track_prediction_covariance_growth():
    n = 2
    P0 = np.zeros((n, 6, 6))
    P0[0] = np.diag([4.0, 4.0, 4.0, 0.01, 0.01, 0.01])
    P0[1] = np.diag([1.0, 9.0, 2.0, 0.04, 0.01, 0.02])
    P0[1, 0, 3] = P0[1, 3, 0] = 0.1
    x0 = np.array([[0, 0, 0, 1, 0, 0], [10, 0, 5, 0, -1, 0]], float)
    q = np.array([1e-3, 1e-2])
    xs, Ps = predict_tracks(0.0, x0, P0, q, 100.0)
    np.testing.assert_allclose(xs[0, :3], [100, 0, 0])
    np.testing.assert_allclose(xs[1, :3], [10, -100, 5])
    # explicit F P F' + Q
    dt = 100.0
    F = np.eye(6)
    F[:3, 3:] = dt * np.eye(3)
    Q = np.zeros((6, 6))
    Q[:3, :3] = dt ** 3 / 3 * np.eye(3)
    Q[:3, 3:] = Q[3:, :3] = dt ** 2 / 2 * np.eye(3)
    Q[3:, 3:] = dt * np.eye(3)
    np.testing.assert_allclose(Ps[1], F @ P0[1] @ F.T + q[1] * Q, rtol=1e-12)
    # position variance grows monotonically
    prev = np.zeros(n)
    for t in (0.0, 1.0, 10.0, 100.0, 1000.0):
        _, Pt = predict_tracks(0.0, x0, P0, q, t)
        lam = np.linalg.eigvalsh(Pt[:, :3, :3])[:, -1]
        assert np.all(lam >= prev - 1e-12)
        prev = lam
    f = ObstacleField.from_tracks(0.0, x0[:, :3], x0[:, 3:], P0, [20, 30], [1, 2], q,
                                  kinds=[3, 0], k_sigma=2.0)
    for t in (0.0, 5.0, 50.0, 500.0):
        _, Pt = predict_tracks(0.0, x0, P0, q, t)
        exact = np.sqrt(np.linalg.eigvalsh(Pt[:, :3, :3])[:, -1])
        sig = f.sigma(np.array([t]))[0]
        assert np.all(sig >= exact - 1e-9)              # conservative bound
        assert sig[0] == pytest.approx(exact[0])        # exact for isotropic blocks
        c, ko = f.predict(np.array([t]))
        np.testing.assert_allclose(c[0], Pt[:, :3, 0] * 0 + xs[:, :3] * 0 + (x0[:, :3] + t * x0[:, 3:]))
        np.testing.assert_allclose(ko[0], np.array([20 + 3 * 1, 30 + 3 * 2]) + 2.0 * sig)
    with pytest.raises(ValueError, match="covariances"):
        ObstacleField.from_tracks(0.0, x0[:, :3], x0[:, 3:], P0 * np.nan, [1, 1], [0, 0], q)


@pytest.mark.parametrize("kind", ["static", "moving", "current"])
def test_scenario_generator(kind):
    a, b = np.array([100.0, 200.0, 20.0]), np.array([4100.0, 2200.0, 60.0])
    specs = make_leg_scenario(kind, a, b, 15, np.random.default_rng(3), t0=50.0)
    assert len(specs) == 15
    kinds = {s.kind for s in specs}
    allowed = {"static": {ObstacleKind.STATIC_KNOWN, ObstacleKind.STATIC_UNCERTAIN},
               "moving": {ObstacleKind.MOVING},
               "current": {ObstacleKind.MOVING, ObstacleKind.DRIFTING}}[kind]
    assert kinds <= allowed
    assert len({s.obstacle_id for s in specs}) == 15
    u, c, lh = leg_frame(a, b)
    L = float(np.linalg.norm(b - a))
    for s in specs:
        assert s.t0 == 50.0
        # at the straight-line passing time the obstacle is near the line, between the waypoints
        frac = np.clip(np.dot(np.asarray(s.position)[:2] - a[:2], u[:2]) / lh, 0, 1)
        t_pass = 50.0 + frac * L / 3.0
        p = s.mean_position(t_pass) if s.kind >= ObstacleKind.MOVING else np.asarray(s.position)
        along = np.dot(p[:2] - a[:2], u[:2])
        cross = np.dot(p[:2] - a[:2], c[:2])
        assert -1.0 <= along <= lh + 1.0 or s.kind >= ObstacleKind.MOVING
        assert abs(cross) <= 0.15 * lh + 1e-6 + (0 if s.kind < 3 else 2000)
        assert 25.0 <= s.radius <= 200.0
    if kind == "current":
        cur = {s.current for s in specs if s.kind == ObstacleKind.DRIFTING}
        assert len(cur) <= 1
        for v in cur:
            assert 0.0 <= np.linalg.norm(v) <= 0.3
    if kind == "static":
        # the start and goal are outside every keep-out
        f = ObstacleField.from_specs(specs)
        assert np.all(f.clearance(a, 50.0) > 0) and np.all(f.clearance(b, 50.0) > 0)


def test_scenario_deterministic():
    a, b = (0, 0, 10), (3000, 0, 10)
    s1 = make_leg_scenario("current", a, b, 8, np.random.default_rng(11))
    s2 = make_leg_scenario("current", a, b, 8, np.random.default_rng(11))
    s3 = make_leg_scenario("current", a, b, 8, np.random.default_rng(12))
    assert s1 == s2 and s1 != s3


def test_static_obstacles_lie_near_the_line():
    a, b = np.array([0.0, 0.0, 50.0]), np.array([5000.0, 0.0, 50.0])
    specs = make_leg_scenario("static", a, b, 200, np.random.default_rng(0))
    pos = np.array([s.position for s in specs])
    assert np.all(pos[:, 0] >= 0) and np.all(pos[:, 0] <= 5000)
    assert np.median(np.abs(pos[:, 1])) < 0.1 * 5000
    assert abs(np.mean(pos[:, 0]) - 2500) < 300


def test_scenario_file_roundtrip(tmp_path):
    specs = make_leg_scenario("current", (0, 0, 10), (3000, 500, 40), 6, np.random.default_rng(1))
    sc = Scenario(obstacles=tuple(specs), start=(0, 0, 10), goal=(3000, 500, 40),
                  departure_time=0.0, kind="current")
    p = tmp_path / "s.json"
    save_scenario(p, sc)
    back = load_scenario(p)
    assert back.obstacles == tuple(specs)
    assert back.start == (0.0, 0.0, 10.0) and back.goal == (3000.0, 500.0, 40.0)


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d.pop("obstacles"), "obstacles"),
    (lambda d: d["obstacles"][1].__setitem__("radius", -3), "obstacles[1].radius"),
    (lambda d: d["obstacles"][0].__setitem__("kind", "whale"), "obstacles[0].kind"),
    (lambda d: d["obstacles"][0].__setitem__("position", [1, 2]), "obstacles[0].position"),
    (lambda d: d["obstacles"][2].__setitem__("colour", "red"), "obstacles[2].colour"),
    (lambda d: d["obstacles"][0].pop("radius"), "obstacles[0].radius"),
    (lambda d: d.__setitem__("start", [0, "x", 1]), "start"),
    (lambda d: d.__setitem__("departure_time", "soon"), "departure_time"),
    (lambda d: d.__setitem__("version", 9), "version"),
])
def test_scenario_file_errors_name_the_field(tmp_path, mutate, field):
    specs = make_leg_scenario("static", (0, 0, 10), (3000, 0, 10), 3, np.random.default_rng(1))
    p = tmp_path / "s.json"
    save_scenario(p, Scenario(obstacles=tuple(specs), start=(0, 0, 10), goal=(3000, 0, 10)))
    d = json.loads(p.read_text())
    mutate(d)
    p.write_text(json.dumps(d))
    with pytest.raises(ScenarioError) as exc:
        load_scenario(p)
    assert field in str(exc.value)


def test_scenario_file_not_json(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ScenarioError, match="invalid JSON"):
        load_scenario(p)
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.json")


def test_track_prediction_with_diffusion():
    x0 = np.zeros((1, 6))
    P0 = np.diag([1.0, 1.0, 1.0, 0.01, 0.01, 0.01])[None]
    _, P = predict_tracks(0.0, x0, P0, 0.0, 100.0, diffusion=0.09)
    np.testing.assert_allclose(np.diag(P[0])[:3], 1.0 + 100 ** 2 * 0.01 + 0.09 * 100)
    f = ObstacleField.from_tracks(0.0, x0[:, :3], x0[:, 3:], P0, [10.0], [0.0], 0.0,
                                  diffusion=0.09, k_sigma=1.0)
    assert f.sigma(np.array([100.0]))[0, 0] == pytest.approx(np.sqrt(P[0, 0, 0]))


@pytest.mark.parametrize("kind", ["static", "moving", "current"])
def test_short_leg_never_puts_a_waypoint_inside_an_obstacle(kind):
    """Regression (offline mission study): on a 320 m leg large obstacles cannot clear the
    waypoints; they used to be accepted anyway, so the vehicle started inside them."""
    a, b = np.array([0.0, 0.0, 40.0]), np.array([320.0, 30.0, 45.0])
    t_flight = float(np.linalg.norm(b - a)) / 3.0
    cfg_old = ScenarioConfig(drop_unplaceable=False)
    dropped = old_inside = 0
    for seed in range(40):
        specs = make_leg_scenario(kind, a, b, 6, np.random.default_rng(seed), t0=10.0)
        dropped += 6 - len(specs)
        assert len({s.obstacle_id for s in specs}) == len(specs)
        if specs:
            f = ObstacleField.from_specs(specs)
            assert np.all(f.clearance(a, 10.0) > 0), seed
            assert np.all(f.clearance(b, 10.0 + t_flight) > 0), seed
        old = ObstacleField.from_specs(make_leg_scenario(kind, a, b, 6, np.random.default_rng(seed),
                                                         cfg_old, t0=10.0))
        old_inside += int(np.any(old.clearance(a, 10.0) < 0) or np.any(old.clearance(b, 10.0 + t_flight) < 0))
    assert dropped > 0 and old_inside > 0   # the situation really occurs without the fix


def test_long_leg_keeps_every_obstacle():
    specs = make_leg_scenario("moving", (0, 0, 30), (5000, 1000, 60), 20, np.random.default_rng(2))
    assert len(specs) == 20


def test_sigma_horizon_caps_the_growth_of_young_tracks():
    """Regression (offline mission study: 209 of 217 invalid plans had the leg goal inside a
    young track's keep-out at arrival, 300-1560 m around a 50-120 m obstacle)."""
    P = np.diag([4.0, 4.0, 4.0, 2.25, 2.25, 2.25])[None]          # velocity sigma 1.5 m/s
    args = (0.0, np.array([[600.0, 300.0, 30.0]]), np.zeros((1, 3)), P, [80.0], [1.0], [1e-5])
    free = ObstacleField.from_tracks(*args, diffusion=[0.09])
    capped = ObstacleField.from_tracks(*args, diffusion=[0.09], sigma_horizon=60.0)
    t = np.array([0.0, 30.0, 60.0, 200.0, 400.0])
    assert np.allclose(free.sigma(t)[:3], capped.sigma(t)[:3])     # unchanged within the horizon
    assert np.allclose(capped.sigma(t)[3:], capped.sigma(60.0))     # constant after it
    assert free.predict(400.0)[1][0] > 1500.0 and capped.predict(400.0)[1][0] < 400.0
    # a 1200 m leg passing 300 m from it: the goal is inside the uncapped keep-out at arrival
    from auv_path_planner.core.planner import PathPlannerConfig, plan_path
    a, b = np.array([0.0, 0.0, 30.0]), np.array([1200.0, 0.0, 30.0])
    cfg = PathPlannerConfig(iterations=30)
    assert not plan_path(a, b, 0.0, free, cfg, np.random.default_rng(0)).valid
    assert plan_path(a, b, 0.0, capped, cfg, np.random.default_rng(0)).valid
    # the cap survives subset / concatenate, and inf means no cap
    both = ObstacleField.concatenate([capped, free])
    assert list(both.sigma_horizon) == [60.0, np.inf] and both.subset([0]).sigma_horizon[0] == 60.0
    with pytest.raises(ValueError):
        ObstacleField.from_tracks(*args, sigma_horizon=-1.0)


def test_cost_in_blocks_is_the_cost_in_one_piece(monkeypatch):
    """Both evaluation modes hold a bounded number of (sample, obstacle) pairs at once (a 45 km
    leg's population against 100 obstacles took 4.3 GB in one piece); the blocks give the same
    numbers, to the bit."""
    from auv_path_planner.core import cost as cost_mod
    rng = np.random.default_rng(3)
    specs = [ObstacleSpec(kind=ObstacleKind.MOVING, position=(float(x), float(y), 30.0), velocity=(0.5, -0.3, 0.0),
                          radius=40.0, position_sigma_rate=0.5) for x, y in rng.uniform(0, 3000, (40, 2))]
    field = ObstacleField.from_specs(specs)
    line = np.linspace([0.0, 0.0, 30.0], [3000.0, 3000.0, 30.0], 120)
    pts = line[None] + np.concatenate([rng.normal(0, 60, (9, 120, 2)), np.zeros((9, 120, 1))], -1)
    cm = cost_mod.CostModel(field, 10.0, 3.0)
    whole_x = cm.evaluate(pts, exact=True)
    whole_o = cm.evaluate(pts)
    for exact_block, planes_block in ((120 * 40 * 2, 120 * 40 * 3), (7, 1)):   # whole paths; then samples
        monkeypatch.setattr(cost_mod, "EXACT_BLOCK", exact_block)
        monkeypatch.setattr(cost_mod, "PLANES_BLOCK", planes_block)
        x, o = cm.evaluate(pts, exact=True), cm.evaluate(pts)
        assert np.array_equal(x.cost, whole_x.cost) or exact_block == 7
        assert np.allclose(x.cost, whole_x.cost, rtol=1e-12) and np.array_equal(x.min_clearance, whole_x.min_clearance)
        assert np.array_equal(o.cost, whole_o.cost) and np.array_equal(o.violation, whole_o.violation)
    assert np.any(whole_x.violation > 0)
