"""Ground-truth world: determinism, kinds (eq. 11-12), placement per leg (eq. 13), files."""
import json

import numpy as np
import pytest

from auv_obstacle_sim.core.world import CurrentField, ScenarioError, World
from auv_path_planner.core.obstacles import RADIUS_BOUND_SIGMAS, ObstacleKind, ObstacleSpec

START, GOAL = np.array([0.0, 0.0, 50.0]), np.array([2000.0, 500.0, 60.0])


def test_same_seed_same_truth_whatever_the_query_order():
    a = World.from_seed("current", 5, START, GOAL, n=8)
    b = World.from_seed("current", 5, START, GOAL, n=8)
    ta = [a.truth_at(t).positions for t in (10.0, 333.3, 50.0, 1000.0)]
    tb = [b.truth_at(t).positions for t in (1000.0, 50.0, 333.3, 10.0)][::-1]
    for x, y in zip(ta, tb):
        assert np.array_equal(x, y)
    c = World.from_seed("current", 6, START, GOAL, n=8)
    assert not np.allclose(c.truth_at(10.0).positions, ta[0])


def test_static_known_is_fixed_and_uncertain_radius_stays_in_its_bound():
    specs = [ObstacleSpec(kind="static_known", position=(100, 0, 50), radius=30.0, obstacle_id=1),
             ObstacleSpec(kind="static_uncertain", position=(300, 0, 50), radius=40.0,
                          radius_sigma=4.0, obstacle_id=2)]
    w = World(specs, rng=np.random.default_rng(0))
    radii, pos = [], []
    for t in np.arange(0.0, 500.0, 1.0):
        tr = w.truth_at(t)
        radii.append(tr.radii[1])
        pos.append(tr.positions.copy())
        assert tr.radii[0] == 30.0
    assert np.allclose(np.array(pos), pos[0])
    radii = np.array(radii)
    assert np.all(np.abs(radii - 40.0) <= RADIUS_BOUND_SIGMAS * 4.0 + 1e-9)
    assert radii.std() == pytest.approx(4.0, rel=0.2)
    assert np.corrcoef(radii[:-1], radii[1:])[0, 1] < 0.2   # independent of the previous value


def test_moving_uncertainty_grows_with_time_eq11():
    q = 0.3
    specs = [ObstacleSpec(kind="moving", position=(0, 0, 50), velocity=(0.5, 0, 0), radius=5.0,
                          position_sigma_rate=q, obstacle_id=i) for i in range(400)]
    w = World(specs, rng=np.random.default_rng(1))
    for t in (100.0, 400.0):
        tr = w.truth_at(t)
        dev = tr.positions - (np.array([0, 0, 50.0]) + np.array([0.5, 0, 0]) * t)
        assert dev.std(axis=0) == pytest.approx(np.full(3, q * np.sqrt(t)), rel=0.15)
        assert np.allclose(tr.velocities, [0.5, 0, 0])


def test_drifting_obstacles_follow_the_current_with_spread_eq12():
    cur = (0.2, 0.1, 0.0)
    specs = [ObstacleSpec(kind="drifting", position=(0, 0, 50), velocity=(0.0, 0.3, 0.0),
                          radius=5.0, current=cur, current_spread=0.5, obstacle_id=i)
             for i in range(400)]
    w = World(specs, rng=np.random.default_rng(2))
    v = w.truth_at(10.0).velocities
    assert v.mean(axis=0) == pytest.approx([0.2, 0.4, 0.0], abs=0.02)
    assert v.std(axis=0)[:2] == pytest.approx(np.full(2, 0.5 * np.hypot(*cur[:2])), rel=0.15)
    # a spatially varying current adds its variation on top
    cf = CurrentField(amplitude=0.2, wavelength=1000.0, phase_x=np.pi / 2)
    w2 = World(specs[:1], rng=np.random.default_rng(2), current=cf)
    w3 = World(specs[:1], rng=np.random.default_rng(2))
    assert w2.truth_at(0.0).velocities[0, 0] == pytest.approx(w3.truth_at(0.0).velocities[0, 0] + 0.2)
    assert cf.velocity(np.array([[0.0, 0.0, 0.0]]))[0] == pytest.approx([0.2, 0.0, 0.0])


def test_add_leg_places_obstacles_between_the_waypoints():
    w = World(rng=np.random.default_rng(3))
    first = w.add_leg(START, GOAL, "moving", 6, depart_time=100.0)
    second = w.add_leg(GOAL, GOAL + [1000, 0, 0], "static", 4, depart_time=900.0)
    assert len(w) == 10 and len({s.obstacle_id for s in w.specs}) == 10
    assert all(s.t0 == 100.0 and s.kind == ObstacleKind.MOVING for s in first)
    assert all(s.t0 == 900.0 for s in second)
    # static obstacles lie in the corridor of their leg
    for s in second:
        assert GOAL[0] - 1 <= s.position[0] <= GOAL[0] + 1001
    # the truth exists for all of them
    assert w.truth_at(500.0).n == 10 and w.truth_at(500.0, active_only=True).n == 6
    with pytest.raises(ValueError, match="obstacle_id"):
        w.add(first[0])


def test_scenario_file_roundtrip_and_errors_name_the_field(tmp_path):
    w = World.from_seed("current", 9, START, GOAL, n=5, current=CurrentField(amplitude=0.1))
    p = tmp_path / "sc.json"
    p.write_text(json.dumps(w.to_dict()))
    w2 = World.from_file(p, rng=np.random.default_rng(0))
    assert [s.to_dict() for s in w2.specs] == [s.to_dict() for s in w.specs]
    assert w2.current is not None and w2.current.amplitude == 0.1
    bad = w.to_dict()
    bad["obstacles"][2]["radius"] = -3.0
    p.write_text(json.dumps(bad))
    with pytest.raises(ScenarioError, match=r"obstacles\[2\]\.radius"):
        World.from_file(p)
    bad = w.to_dict()
    bad["meta"]["current_variation"]["amplitude"] = -1.0
    p.write_text(json.dumps(bad))
    with pytest.raises(ScenarioError, match="current_variation"):
        World.from_file(p)
    with pytest.raises(ScenarioError, match="cannot read"):
        World.from_file(tmp_path / "missing.json")


def test_truth_before_t0_extrapolates_the_mean_motion():
    s = ObstacleSpec(kind="moving", position=(100, 0, 50), velocity=(1, 0, 0), radius=5.0,
                     position_sigma_rate=0.3, t0=50.0, obstacle_id=1)
    w = World([s], rng=np.random.default_rng(0))
    assert w.truth_at(40.0).positions[0] == pytest.approx([90, 0, 50])
    with pytest.raises(ValueError):
        w.truth_at(float("nan"))


def test_sonar_simulation_places_each_leg_once_and_pings_on_a_grid():
    from auv_obstacle_sim.core.simulate import SonarSimulation
    from auv_obstacle_sim.core.sonar import Pose, SonarModel
    w = World(rng=np.random.default_rng(0))
    sim = SonarSimulation(w, SonarModel(ping_rate=2.0), np.random.default_rng(1), "moving", 3)
    legs = [(7, START, GOAL, 0.0), (8, GOAL, GOAL + [500, 0, 0], 700.0)]
    assert sim.place_route(legs) == 6
    assert sim.place_route(legs[1:] + [(9, START, GOAL, 10.0)]) == 3   # edge 8 already populated
    assert len(w) == 9
    # the obstacles placed for a departure before 500 s retired: those corridors (7, 9) are
    # populated again by the next route over them (they stayed empty for the rest of the run)
    assert w.forget_before(-np.inf, 500.0) == 6 and sim.release_before(500.0) == 2
    assert sim.place_route(legs + [(9, START, GOAL, 900.0)]) == 6 and len(w) == 9
    pose = Pose(START)
    first = sim.pings_until(10.2, pose, np.array([3.0, 0, 0]), 10.2)
    assert [p.stamp for p in first] == []                              # grid starts at 10.5
    batch = sim.pings_until(12.0, pose, np.array([3.0, 0, 0]), 10.2)   # the clock jumped 1.8 s
    assert [p.stamp for p in batch] == [10.5, 11.0, 11.5, 12.0]
    assert batch[-1].sensor_pose.position[0] == pytest.approx(START[0] + 3.0 * 1.8)
    assert [p.ping_id for p in batch] == [0, 1, 2, 3]


def test_leg_draw_is_shared_and_follows_probability_kinds_and_count():
    from auv_obstacle_sim.core.simulate import SonarSimulation
    from auv_obstacle_sim.core.sonar import SonarModel
    from auv_obstacle_sim.core.world import draw_leg_obstacles
    draws = [draw_leg_obstacles(np.random.default_rng(s), ("static", "moving", "current"), (2, 6), 0.5)
             for s in range(400)]
    placed = [d for d in draws if d is not None]
    assert 0.4 < len(placed) / len(draws) < 0.6
    assert {k for k, _ in placed} == {"static", "moving", "current"}
    assert {n for _, n in placed} == {2, 3, 4, 5, 6}
    assert draw_leg_obstacles(np.random.default_rng(0), (), (2, 6), 1.0) is None
    assert draw_leg_obstacles(np.random.default_rng(0), ("moving",), (0, 0), 1.0) is None
    # the node's simulation and World.add_random_leg draw the same legs from the same stream
    legs = [(e, START, GOAL, 0.0) for e in range(30)]
    w1 = World(rng=np.random.default_rng(0))
    sim = SonarSimulation(w1, SonarModel(), np.random.default_rng(5), ("static", "moving", "current"),
                          (2, 6), leg_probability=0.5)
    added = sim.place_route(legs)
    w2, rng = World(rng=np.random.default_rng(0)), np.random.default_rng(5)
    for _ in legs:
        w2.add_random_leg(START, GOAL, rng, ("static", "moving", "current"), (2, 6), 0.5, speed=3.0)
    assert added == len(w1) == len(w2) > 0
    assert [s.kind for s in w1.specs] == [s.kind for s in w2.specs]
    assert sim.place_route(legs) == 0                                  # every edge populated once


def test_forget_before_bounds_memory_keeps_recent_truth_and_retires_old_obstacles():
    a = World.from_seed("moving", 3, [0, 0, 40], [3000, 0, 40], n=6)
    b = World.from_seed("moving", 3, [0, 0, 40], [3000, 0, 40], n=6)
    a.add_leg([3000, 0, 40], [3000, 3000, 40], "moving", 4, depart_time=5000.0)
    b.add_leg([3000, 0, 40], [3000, 3000, 40], "moving", 4, depart_time=5000.0)
    for t in np.arange(0.0, 20000.0, 7.0):     # a long run, trimmed as the sonar node does
        a.truth_at(float(t))
        a.forget_before(float(t) - 600.0)
    kept = [body.n - body.k0 for body in a._bodies]
    assert max(kept) < 600 + 64 + 256          # window + trim block + one allocation chunk
    recent = a.truth_at(19990.0)
    assert np.array_equal(recent.positions, b.truth_at(19990.0).positions)   # same history as untrimmed
    # older than the window: the first kept state, never an error
    assert np.all(np.isfinite(a.truth_at(100.0).positions))
    assert a.forget_before(20000.0, retire_before=1000.0) == 6 and len(a) == 4
    assert a.next_id() == 11                   # ids are never reused after retirement
    with pytest.raises(ValueError):
        a.forget_before(float("nan"))
