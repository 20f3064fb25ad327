"""plan_route: validation statuses, objectives on a hand-checked graph, re-planning, determinism."""
import math

import numpy as np
import pytest

from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.planner import (PlannerConfig, RouteRequest, RouteStatus, fastest_route,
                                            plan_route)

import os, sys  # noqa: E401
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import brute_force, hand_graph  # noqa: E402

FAST = PlannerConfig(population=40, iterations=60)


@pytest.mark.parametrize("solver", ["bbo", "exact", "auto"])
def test_priority_objective_hand_graph(solver):
    g = hand_graph()
    cfg = PlannerConfig(solver=solver, population=30, iterations=40)
    r = plan_route(g, RouteRequest(1, 4, 35.0), cfg, np.random.default_rng(0))
    assert r.ok and r.valid
    assert r.node_ids == (1, 2, 3, 4) and r.priority == 9 and r.tasks == 3
    assert r.route_time == pytest.approx(30.0) and r.leg_times == (10.0, 10.0, 10.0)
    r = plan_route(g, RouteRequest(1, 4, 25.0), cfg, np.random.default_rng(0))
    assert r.priority == 6 and r.valid
    # eq. 6 tie-break (every solver): 1-5-4 (6, 24 s) uses more of the 25 s than 1-3-4 (6, 20 s)
    assert r.node_ids == (1, 5, 4) and r.route_time == pytest.approx(24.0)


def test_paper_objective_hand_graph():
    """Eq. 17 (normalised): |T - Ta|/Ta + sum 1/rho (+ penalty). With Ta = 35 s:
    1-4: 25/35 = 0.714; 1-2-4: 15/35 + 1/5 = 0.629; 1-3-4: 15/35 + 2/3 = 1.095;
    1-5-4: 11/35 + 1/2 + 1/4 = 1.064; 1-2-3-4: 5/35 + 1/5 + 1 + 1/3 = 1.676 -> 1-2-4."""
    g = hand_graph()
    for method in ("paper", "improved"):
        cfg = PlannerConfig(objective="paper", method=method, population=30, iterations=40)
        r = plan_route(g, RouteRequest(1, 4, 35.0), cfg, np.random.default_rng(1))
        assert r.ok and r.node_ids == (1, 2, 4)
        assert r.cost == pytest.approx(15 / 35 + 1 / 5)


def test_validation_statuses():
    g = hand_graph()
    cases = [
        (RouteRequest(9, 4, 30.0), RouteStatus.UNKNOWN_NODE),
        (RouteRequest(1, 9, 30.0), RouteStatus.UNKNOWN_NODE),
        (RouteRequest(1, 1, 30.0), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, 0.0), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, -5.0), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, math.nan), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, math.inf), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, 30.0, speed=0.0), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, 30.0, excluded_edge_ids=(999,)), RouteStatus.UNKNOWN_EDGE),
        (RouteRequest(1, 4, 30.0, edge_time_overrides={999: 1.0}), RouteStatus.UNKNOWN_EDGE),
        (RouteRequest(1, 4, 30.0, edge_time_overrides={100: -1.0}), RouteStatus.INVALID_REQUEST),
        (RouteRequest(1, 4, 30.0, edge_time_overrides={100: math.nan}), RouteStatus.INVALID_REQUEST),
        (RouteRequest(4, 1, 30.0), RouteStatus.UNREACHABLE),
        (RouteRequest(1, 4, 5.0), RouteStatus.NO_FEASIBLE_ROUTE),
    ]
    for req, status in cases:
        r = plan_route(g, req, FAST)
        assert r.status == status, (req, r.status, r.message)
        assert r.message and not r.valid and r.node_ids == ()
    r = plan_route(None, RouteRequest(1, 4, 30.0), FAST)
    assert r.status == RouteStatus.NO_GRAPH
    r = plan_route(g, RouteRequest(1, 4, 5.0), FAST)
    assert r.fastest.node_ids == (1, 4) and r.fastest.time == pytest.approx(10.0)   # information
    r = plan_route(g, RouteRequest(1, 4, 30.0, excluded_edge_ids=(100, 102, 104, 107)), FAST)
    assert r.status == RouteStatus.UNREACHABLE


def test_replan_exclusions_and_overrides():
    g = hand_graph()
    r = plan_route(g, RouteRequest(1, 4, 35.0, excluded_edge_ids=(105,)), FAST)
    assert r.ok and 105 not in r.edge_ids and r.priority == 6
    # measured override makes 2->3 slow: 1-2-3-4 no longer fits 35 s
    r = plan_route(g, RouteRequest(1, 4, 35.0, edge_time_overrides={105: 30.0}), FAST)
    assert r.ok and r.priority == 6 and r.route_time <= 35.0
    # re-plan from a mid-route node with the visited edge excluded
    r = plan_route(g, RouteRequest(2, 4, 25.0, excluded_edge_ids=(101,)), FAST)
    assert r.ok and r.node_ids == (2, 3, 4) and r.priority == 4


def test_optional_tasks_fly_an_edge_without_its_task():
    """Hand graph, 25 s: with every task done the best is 6 (1-5-4, 24 s); with optional tasks
    1-2-3-4 doing the tasks of 101 and 104 but not 105 (a 0 s transit here) collects 8 in 20 s."""
    g = hand_graph()
    cfg = PlannerConfig(solver="exact")
    mandatory = plan_route(g, RouteRequest(1, 4, 25.0), cfg)
    assert mandatory.priority == 6 and set(mandatory.task_edge_ids) == set(mandatory.edge_ids)
    r = plan_route(g, RouteRequest(1, 4, 25.0, optional_tasks=True), cfg)
    assert r.ok and r.valid and r.node_ids == (1, 2, 3, 4) and r.edge_ids == (101, 105, 104)
    assert r.task_edge_ids == (101, 104) and r.tasks == 2 and r.priority == 8
    assert r.leg_times == (10.0, 0.0, 10.0) and r.route_time == pytest.approx(20.0)
    # the BBO collects at least what it collects with every task done
    bbo = PlannerConfig(population=30, iterations=40)
    assert plan_route(g, RouteRequest(1, 4, 25.0, optional_tasks=True), bbo).priority >= \
        plan_route(g, RouteRequest(1, 4, 25.0), bbo).priority
    # an excluded edge is excluded with its task or without it
    r = plan_route(g, RouteRequest(1, 4, 25.0, excluded_edge_ids=(105,), optional_tasks=True), cfg)
    assert 105 not in r.edge_ids and r.priority == 6
    # a measured override (flight + task) counts without the task duration on a pass-through:
    # 25 s on 105 leaves its 15 s flight, and 1-2-3-4 (10 + 15 + 10) no longer fits
    r = plan_route(g, RouteRequest(1, 4, 25.0, edge_time_overrides={105: 25.0}, optional_tasks=True), cfg)
    assert r.priority == 6 and r.node_ids == (1, 5, 4) and r.route_time == pytest.approx(24.0)
    # the fastest route skips every task: 1-4 takes its 0 s transit
    f = r.fastest
    assert f.time == 0.0 and f.task_edge_ids == () and f.leg_times == (0.0,)


def test_best_parallel_edges_chooses_which_tasks_to_do_on_a_route():
    """On 1-2-3-4 (25 s) a greedy choice that does the tasks of 101 and 105 leaves no time for
    104's (priority 6); doing 101 and 104 instead collects 8, the most on that node sequence."""
    from auv_route_planner.core.graph import pass_through_graph
    from auv_route_planner.core.planner import best_parallel_edges
    from auv_route_planner.core.problem import build_problem
    g = hand_graph()
    aug, origin = pass_through_graph(g)
    times = np.maximum(g.edge_times(3.0)[origin] - g.duration[origin] + aug.duration, 0.0)
    prob = build_problem(aug, 0, 3, 25.0, times)
    twin = {int(g.edge_ids[origin[k]]): k for k in range(g.n_edges, aug.n_edges)}
    greedy = [g.edge_index(101), g.edge_index(105), twin[104]]
    best = best_parallel_edges(prob, [0, 1, 2, 3], greedy)
    assert best == [g.edge_index(101), twin[105], g.edge_index(104)]
    assert best_parallel_edges(prob, [0, 1, 2, 3], best) == best      # already the best: kept


def test_optional_tasks_match_brute_force_on_the_pass_through_graph():
    from auv_route_planner.core.graph import pass_through_graph
    for seed in range(4):
        g = make_paper_graph(7, np.random.default_rng(seed), edge_density=0.6)
        aug, origin = pass_through_graph(g)
        assert pass_through_graph(g)[0] is aug      # cached
        assert aug.n_edges == g.n_edges + int(g.has_task.sum())
        assert not aug.has_task[g.n_edges:].any() and np.all(aug.priority[g.n_edges:] == 0)
        t = g.edge_times(3.0)
        times = np.maximum(t[origin] - g.duration[origin] + aug.duration, 0.0)
        ids = [int(n) for n in g.node_ids]
        budget = 0.6 * float(t.sum()) / 4
        best = brute_force(aug, ids[0], ids[-1], budget, times)
        r = plan_route(g, RouteRequest(ids[0], ids[-1], budget, optional_tasks=True),
                       PlannerConfig(solver="exact"))
        if best is None:
            assert not r.ok
            continue
        assert r.ok and r.priority == pytest.approx(best[0]) and r.route_time <= budget + 1e-9
        mandatory = plan_route(g, RouteRequest(ids[0], ids[-1], budget), PlannerConfig(solver="exact"))
        assert not mandatory.ok or mandatory.priority <= r.priority + 1e-9


def test_fastest_route():
    g = hand_graph()
    f = fastest_route(g, 1, 4)
    assert f.node_ids == (1, 4) and f.edge_ids == (100,) and f.time == pytest.approx(10.0)
    f = fastest_route(g, 1, 4, excluded=(100,))
    assert f.time == pytest.approx(20.0) and f.node_ids[0] == 1 and f.node_ids[-1] == 4
    f = fastest_route(g, 1, 4, overrides={100: 50.0})
    assert f.time == pytest.approx(20.0)
    assert fastest_route(g, 4, 1).time == math.inf
    with pytest.raises(KeyError):
        fastest_route(g, 1, 99)


def test_determinism_and_seed_sensitivity():
    g = make_paper_graph(30, np.random.default_rng(7), edge_density=0.5)
    req = RouteRequest(1, 30, 15000.0)
    a = plan_route(g, req, FAST, np.random.default_rng(42))
    b = plan_route(g, req, FAST, np.random.default_rng(42))
    assert a.ok and a.node_ids == b.node_ids and a.edge_ids == b.edge_ids and a.priority == b.priority
    for method in ("paper", "improved"):
        cfg = PlannerConfig(method=method, population=30, iterations=30)
        a = plan_route(g, req, cfg, np.random.default_rng(3))
        b = plan_route(g, req, cfg, np.random.default_rng(3))
        assert a.node_ids == b.node_ids


def test_never_over_budget_and_consistent():
    for seed in range(8):
        g = make_paper_graph(15, np.random.default_rng(seed), edge_density=0.4)
        budget = 6000.0 + 1000 * seed
        for method in ("paper", "improved"):
            for obj in ("priority", "paper"):
                cfg = PlannerConfig(method=method, objective=obj, population=30, iterations=30)
                r = plan_route(g, RouteRequest(1, 15, budget), cfg, np.random.default_rng(seed))
                if not r.ok:
                    assert r.status in (RouteStatus.UNREACHABLE, RouteStatus.NO_FEASIBLE_ROUTE)
                    continue
                assert r.valid and r.route_time <= budget
                t = g.edge_times(3.0)
                idx = [g.edge_index(e) for e in r.edge_ids]
                assert r.route_time == pytest.approx(t[idx].sum())
                assert r.priority == pytest.approx(g.priority[idx].sum())
                assert len(set(r.node_ids)) == len(r.node_ids)


def test_bbo_matches_brute_force_on_small_graphs():
    """The improved BBO reaches the enumerated optimum on small random graphs."""
    hits = 0
    for seed in range(10):
        g = make_paper_graph(8, np.random.default_rng(100 + seed), edge_density=0.5)
        budget = 12000.0
        bf = brute_force(g, 1, 8, budget, g.edge_times(3.0))
        r = plan_route(g, RouteRequest(1, 8, budget), PlannerConfig(population=40, iterations=50),
                       np.random.default_rng(seed))
        if bf is None:
            assert not r.ok
            continue
        assert r.ok and r.priority <= bf[0] + 1e-9
        hits += r.priority >= bf[0] - 1e-9
    assert hits >= 9


def test_a_stop_ends_the_search_with_the_best_valid_route_so_far():
    """``stop`` (a node passes "shutting down") is asked after every BBO iteration: True ends the
    search there, the route still valid, its solver marked; a stop that never says True changes
    nothing (the same route as without it, same seed)."""
    g = make_paper_graph(25, np.random.default_rng(3), edge_density=0.5)
    req = RouteRequest(1, 25, 15000.0)
    cfg = PlannerConfig(solver="bbo", iterations=200, population=40)
    calls = []

    def stop_after_3():
        calls.append(1)
        return len(calls) >= 3

    r = plan_route(g, req, cfg, np.random.default_rng(1), stop=stop_after_3)
    assert r.ok and r.valid and r.route_time <= 15000.0
    assert r.solver.endswith("(stopped)") and r.iterations == 3 and len(calls) == 3
    full = plan_route(g, req, cfg, np.random.default_rng(1))
    never = plan_route(g, req, cfg, np.random.default_rng(1), stop=lambda: False)
    assert never.node_ids == full.node_ids and never.solver == full.solver and never.iterations == 200


def test_a_response_reads_back_as_the_result_it_was_filled_from():
    """``route_request --json`` prints the result read back from the PlanRoute response: the same
    keys and values as ``plan_route --json`` on the same result, but for the objective's cost,
    which the message does not carry."""
    from dataclasses import replace

    from auv_interfaces.srv import PlanRoute
    from std_msgs.msg import Header

    from auv_route_planner.conversions import fill_response, result_from_response
    g = make_paper_graph(20, np.random.default_rng(5), edge_density=0.5)
    ok = plan_route(g, RouteRequest(1, 20, 9000.0), FAST, np.random.default_rng(2))
    short = plan_route(g, RouteRequest(1, 20, 10.0), FAST, np.random.default_rng(2))
    assert ok.ok and short.status == RouteStatus.NO_FEASIBLE_ROUTE
    for res in (ok, short):
        back = result_from_response(fill_response(PlanRoute.Response(), res, g, 7, Header()))
        assert back.to_dict() == replace(res, cost=math.nan).to_dict()
    odd = PlanRoute.Response(error_code=42, error_msg="from a newer planner")
    back = result_from_response(odd)
    assert back.status == RouteStatus.INTERNAL_ERROR and "unknown error code 42" in back.message
