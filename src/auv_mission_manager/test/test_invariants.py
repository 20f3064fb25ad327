"""Issue 7 item 3: mission invariants as property tests over seeds, offline mode.

A few small-scenario seeds (the default run stays well under a minute); the benchmark
``bench/bench_invariants.py --missions N`` runs the same checks over many more seeds.
The checks themselves (``core/invariants.py``) are also tested here against doctored results,
so a check that can never fail would be caught.
"""
import copy
import dataclasses
import math

import pytest

from auv_mission_manager.core.invariants import (INVARIANTS, check_collisions_flagged, check_invariants,
                                                 check_replans_logged, check_route_budget, check_stated_end,
                                                 check_time_accounting, small_scenario)
from auv_mission_manager.core.offline import load_mission_graph, run_offline_mission

# the small scenario (10 WPs, 50 edges, 5000 s; see core.invariants.small_scenario)
TINY = small_scenario()
SEEDS = (1, 2, 3, 4)


@pytest.fixture(scope="module")
def missions():
    graph = load_mission_graph(TINY)
    return {s: run_offline_mission(TINY, graph=graph, seed=s) for s in SEEDS}


@pytest.mark.parametrize("seed", SEEDS)
def test_all_invariants_hold(missions, seed):
    res = missions[seed]
    breaks = check_invariants(res)
    assert set(breaks) == set(INVARIANTS)
    assert not any(breaks.values()), {k: v for k, v in breaks.items() if v}
    # the mission did something: at least one route call and one leg
    assert res.log.routes and res.legs


def test_no_ground_truth_collision_over_the_seeds(missions):
    steps = {s: r.collision_steps for s, r in missions.items()}
    assert all(v == 0 for v in steps.values()), steps


# ---------------------------------------------------------------- the checks can fail
def _doctored(res):
    return copy.deepcopy(res)


def test_route_budget_check_catches_an_over_budget_route(missions):
    res = _doctored(missions[SEEDS[0]])
    row = next(r for r in res.log.routes if r.valid)
    row.route_time = res.scenario.budget - row.mission_time + 1.0
    assert check_route_budget(res)


def test_stated_end_check_catches_silent_failure_and_false_success(missions):
    res = _doctored(missions[SEEDS[0]])
    res.result = dataclasses.replace(res.result, success=False, reason="")
    assert check_stated_end(res)
    res.result = dataclasses.replace(res.result, success=True, final_route=(TINY.start_id,), reason="x")
    assert check_stated_end(res)
    res.result = dataclasses.replace(res.result, final_route=(TINY.target_id,), remaining_time=-3.0)
    assert check_stated_end(res)


def test_collision_check_catches_an_unflagged_collision(missions):
    res = _doctored(missions[SEEDS[0]])
    leg = res.legs[0]
    leg["collision_steps"] = 3
    leg["min_clearance"] = -2.0
    # flagged in the summary (collision_legs comes from the legs) but flown on valid paths: a break
    for p in res.log.paths:
        if p.edge_id == leg["edge_id"]:
            p.valid = True
    assert any("reported collision free" in b for b in check_collisions_flagged(res))
    # known violation (a path row of the leg marked not collision free): allowed, it is flagged
    flown = next(p for p in res.log.paths if p.edge_id == leg["edge_id"] and math.isfinite(p.actual_time))
    flown.valid = False
    assert check_collisions_flagged(res) == []
    # a rejected attempt (no actual time, not mid-leg) marked invalid does not flag it
    flown.valid = True
    res.log.paths.append(dataclasses.replace(flown, valid=False, actual_time=math.nan, midleg=False))
    assert any("reported collision free" in b for b in check_collisions_flagged(res))


def test_time_accounting_check_catches_lost_seconds(missions):
    res = _doctored(next(r for r in missions.values() if r.result.success))
    res.result = dataclasses.replace(res.result, remaining_time=res.result.remaining_time + 5.0)
    assert check_time_accounting(res)
    res = _doctored(next(r for r in missions.values() if r.result.success))
    row = next(p for p in res.log.paths if math.isfinite(p.actual_time))
    row.flight_time += 7.0
    row.actual_time += 7.0
    assert check_time_accounting(res)


def test_replans_check_catches_a_flag_missing_from_table_2b(missions):
    res = _doctored(next(r for r in missions.values() if r.result.replans > 0))
    assert not check_replans_logged(res)
    next(p for p in res.log.paths if p.replan_flag).replan_flag = False
    assert check_replans_logged(res)


def test_a_blocked_leg_and_a_task_skipped_for_time_are_on_table_2b():
    """A paper-scale offline mission with a blocked leg and a task skipped on arrival for lack of
    time (seed 39; seed 14 until session 38's path clearance margin, seed 8 until session 35): a blocked
    leg's row showed Replan 0 while the replans counter had it, and the skipped task was in no
    count and no row (a new user's trial of the ROS graph, session 30). Its rows now say both."""
    from dataclasses import replace

    from auv_mission_manager.core.offline import DEFAULT_SCENARIO
    from auv_route_planner.route_planner_node import default_graph_file
    sc = replace(DEFAULT_SCENARIO, graph_file=default_graph_file())
    res = run_offline_mission(sc, graph=load_mission_graph(sc), seed=39)
    assert check_replans_logged(res) == []
    blocked = [p for p in res.log.paths if "blocked: replan flag raised" in p.note]
    skipped = [p for p in res.log.paths if p.note.startswith("task skipped (")]
    assert blocked and all(p.replan_flag for p in blocked)
    assert res.counters["time_skips"] == len(skipped) == 1 and skipped[0].task_time == 0.0
    assert skipped[0].edge_id not in res.result.tasks_done
