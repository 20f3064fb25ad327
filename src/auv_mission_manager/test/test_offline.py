"""Offline mission: the state machine against the real cores; same seed -> same decisions."""
import dataclasses

import pytest

from auv_mission_manager.core.decisions import simple_route_exclusions
from auv_mission_manager.core.offline import MissionScenario, load_mission_graph, run_offline_mission

# reduced planner settings keep the test short; the decisions are the machine's, unchanged
SMALL = MissionScenario(name="test", graph_nodes=25, graph_edges=300, graph_seed=4, target_id=25,
                        budget=8000.0, route_population=40, route_iterations=40, path_population=20,
                        path_iterations=25, obstacle_leg_probability=0.7, obstacles_per_leg=(2, 4))


@pytest.fixture(scope="module")
def graph():
    return load_mission_graph(SMALL)


def test_same_seed_same_mission_decision_for_decision(graph):
    a = run_offline_mission(SMALL, graph=graph, seed=11)
    b = run_offline_mission(SMALL, graph=graph, seed=11)
    assert a.trace == b.trace
    assert len(a.trace) > 5
    assert a.result == b.result
    assert [r.sequence for r in a.log.routes] == [r.sequence for r in b.log.routes]
    assert [(p.edge_id, p.flight_time) for p in a.log.paths] == [(p.edge_id, p.flight_time) for p in b.log.paths]


def test_mission_ends_at_destination_or_with_stated_failure_never_overrun(graph):
    for seed in (1, 2, 3):
        r = run_offline_mission(SMALL, graph=graph, seed=seed)
        res = r.result
        assert res.reason
        if res.success:
            assert res.final_route[-1] == SMALL.target_id
            assert res.remaining_time >= 0.0
        # no executed route ever exceeded the remaining time when it was accepted
        for row in r.log.routes:
            if row.valid:
                assert row.route_time <= row.available_time + 1e-6 or row.source == "divert"
        # paper section 5: a waypoint appears at most once in the mission route
        assert len(set(res.final_route)) == len(res.final_route), res.final_route
        # every route request starts where the vehicle was; it excludes the flown edges and every
        # edge into a waypoint visited before (the whole mission route stays simple)
        assert r.route_requests[0].start_id == SMALL.start_id
        assert set(r.route_requests[0].excluded_edge_ids) == set(
            simple_route_exclusions(graph, [SMALL.start_id], [], []))
        for req in r.route_requests[1:]:
            k = res.final_route.index(req.start_id)
            want = simple_route_exclusions(graph, res.final_route[:k + 1], r.visited_edges[:k], [])
            assert set(want) <= set(req.excluded_edge_ids)
            assert set(req.excluded_edge_ids) - set(want) <= set(r.blocked_edges)
            assert req.available_time <= SMALL.budget


def test_different_seed_changes_the_mission(graph):
    a = run_offline_mission(SMALL, graph=graph, seed=1)
    b = run_offline_mission(SMALL, graph=graph, seed=2)
    assert a.trace != b.trace


def _driver_after_first_route(graph, seed=5):
    import numpy as np

    from auv_mission_manager.core.offline import _OfflineDriver
    from auv_mission_manager.core.state_machine import AnnounceRoute, GoalReceived, RequestRoute
    sc = dataclasses.replace(SMALL, obstacle_leg_probability=1.0, seed=seed)
    drv = _OfflineDriver(graph, sc, np.random.default_rng(seed))
    cmds = drv.sm.handle(GoalReceived(0.0, sc.start_id, sc.target_id, sc.budget))
    req = next(c for c in cmds if isinstance(c, RequestRoute))
    for c in drv._execute(req):
        if isinstance(c, AnnounceRoute):
            drv._execute(c)
    return drv


def test_every_leg_of_a_route_is_populated_with_its_planned_departure(graph):
    import numpy as np
    drv = _driver_after_first_route(graph)
    assert drv.routes, "the first route request must succeed on the test graph"
    route = drv.routes[-1]
    assert len(route.edge_ids) >= 2
    assert set(route.edge_ids) <= set(drv.worlds)          # the NEXT legs exist before they are flown
    departs = np.concatenate([[0.0], np.cumsum(route.leg_times)[:-1]])
    for e, t_dep in zip(route.edge_ids, departs):
        w = drv.worlds[e]
        assert len(w) > 0                                    # probability 1 -> every leg has obstacles
        assert all(s.t0 == pytest.approx(t_dep) for s in w.specs)


def test_a_route_answer_not_adopted_places_no_obstacles(graph):
    import numpy as np

    from auv_mission_manager.core.offline import _OfflineDriver
    from auv_mission_manager.core.state_machine import Cancel, GoalReceived, RequestRoute
    sc = dataclasses.replace(SMALL, obstacle_leg_probability=1.0, seed=5)
    drv = _OfflineDriver(graph, sc, np.random.default_rng(5))
    req = next(c for c in drv.sm.handle(GoalReceived(0.0, sc.start_id, sc.target_id, sc.budget))
               if isinstance(c, RequestRoute))
    drv.sm.handle(Cancel(0.0))              # the answer comes to a machine that no longer wants it
    drv._execute(req)
    assert drv.routes and not drv.worlds


def test_truth_holds_every_leg_world_keyed_by_edge_and_id(graph):
    """One world, as sonar_sim has it: the obstacles of every populated leg are sensed and scored,
    also those far from the vehicle's leg (a moving one is met wherever it has gone; until
    2026-12-14 only the worlds of corridors within sonar range + 250 m were evaluated)."""
    import numpy as np
    drv = _driver_after_first_route(graph)
    truth = drv._truth()
    n = sum(len(w) for w in drv.worlds.values())
    assert truth.n == n and truth.positions.shape == (n, 3)
    assert len(set(truth.ids.tolist())) == n                 # ids repeat across worlds, keys do not
    raw = [int(s.obstacle_id) for w in drv.worlds.values() for s in w.specs]
    assert len(set(raw)) < n                                 # (the raw ids do repeat)
    far = np.linalg.norm(truth.positions - drv.vehicle.position, axis=1) > drv.sonar.max_range + 250.0
    assert far.any()                                         # the test route has far legs, and they count


def test_hold_guard_moves_a_holding_vehicle_out_of_the_way(graph):
    """Moving obstacles on every leg: without the hold guard they run over the vehicle while it
    holds at a waypoint for a task (the cause of most ground-truth collisions measured in the
    paper-scale study); with it the vehicle retreats, through the state machine (Evade)."""
    sc = dataclasses.replace(SMALL, obstacle_kinds=("moving",), obstacle_leg_probability=1.0,
                             obstacles_per_leg=(4, 6))
    on = [run_offline_mission(sc, graph=graph, seed=s) for s in (1, 2)]
    off = [run_offline_mission(dataclasses.replace(sc, hold_guard=False), graph=graph, seed=s) for s in (1, 2)]
    assert all(r.counters["evasions"] == 0 for r in off)
    assert sum(r.counters["evasions"] for r in on) >= 2
    assert any("during the task" in t for r in on for t in r.trace if "evasion" in t)
    hits_on, hits_off = sum(r.collision_steps for r in on), sum(r.collision_steps for r in off)
    assert hits_off > 0 and hits_on <= 0.5 * hits_off, (hits_on, hits_off)
