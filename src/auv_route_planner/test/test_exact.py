"""Exact MILP vs brute-force enumeration; bounds and gaps."""
import numpy as np
import pytest

from auv_route_planner.core.exact import solve_exact
from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.planner import PlannerConfig, RouteRequest, plan_route
from auv_route_planner.core.problem import build_problem

import os, sys  # noqa: E401
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import brute_force, hand_graph  # noqa: E402


@pytest.mark.parametrize("formulation", ["mtz", "mtz-lifted", "cuts", "mtz-sec", "cuts-sec"])
def test_exact_equals_brute_force(formulation):
    for seed in range(12):
        n = 5 + seed % 4
        g = make_paper_graph(n, np.random.default_rng(seed), edge_density=0.6)
        budget = 8000.0 + 1500 * (seed % 5)
        times = g.edge_times(3.0)
        bf = brute_force(g, 1, n, budget, times)
        prob = build_problem(g, 0, n - 1, budget, times)
        ex = solve_exact(prob, time_limit=30.0, formulation=formulation)
        if bf is None:
            assert ex.nodes == []
            continue
        assert ex.optimal and ex.priority == pytest.approx(bf[0])
        assert ex.bound == pytest.approx(bf[0])
        # eq. 6 tie-break: the most time among the optimal-priority routes (brute force keeps it)
        assert ex.tie_break == "proven" and bf[1] - 1e-4 * budget <= ex.time <= bf[1] + 1e-9
        assert ex.time <= budget + 1e-9
        assert ex.nodes[0] == 0 and ex.nodes[-1] == n - 1 and len(set(ex.nodes)) == len(ex.nodes)


def test_exact_with_exclusions_matches_brute_force():
    g = make_paper_graph(7, np.random.default_rng(11), edge_density=0.7)
    times = g.edge_times(3.0)
    excl = [int(e) for e in g.edge_ids[::3]]
    bf = brute_force(g, 1, 7, 15000.0, times, excl)
    r = plan_route(g, RouteRequest(1, 7, 15000.0, excluded_edge_ids=tuple(excl)), PlannerConfig(solver="exact"))
    assert bf is not None and r.ok and r.priority == pytest.approx(bf[0])
    assert not set(r.edge_ids) & set(excl) and r.gap == 0.0 and r.solver == "exact"


def test_time_limited_exact_reports_bound_and_gap():
    g = make_paper_graph(40, np.random.default_rng(1), n_edges=1320)
    # 2 s (not less): on the loaded shared machine HiGHS may not reach a first bound in 0.3 s
    r = plan_route(g, RouteRequest(1, 40, 10800.0), PlannerConfig(solver="exact", time_limit=2.0))
    assert r.ok and r.valid
    assert np.isfinite(r.upper_bound) and r.upper_bound >= r.priority
    assert 0.0 <= r.gap <= 1.0


def test_auto_carries_bound():
    g = make_paper_graph(10, np.random.default_rng(2), edge_density=0.5)
    # a generous exact limit: the test checks the bound plumbing, not speed (shared, loaded machine)
    r = plan_route(g, RouteRequest(1, 10, 12000.0), PlannerConfig(solver="auto", auto_time_limit=20.0,
                                                                  time_limit=30.0))
    assert r.ok and r.gap == 0.0 and r.upper_bound == pytest.approx(r.priority)
    r = plan_route(g, RouteRequest(1, 10, 12000.0), PlannerConfig(solver="bbo", population=20, iterations=20))
    assert np.isnan(r.gap) and np.isnan(r.upper_bound)


def _scaled(g, k: float):
    """The graph with every priority multiplied by k (k = 0.5: non-integral priorities, so the
    exact mode takes the lexicographic second solve instead of the weighted one)."""
    from auv_route_planner.core.graph import WaypointGraph
    return WaypointGraph.build(g.node_ids, g.positions, g.edge_ids, g.node_ids[g.edge_src],
                               g.node_ids[g.edge_dst], g.priority * k, g.duration, g.has_task)


@pytest.mark.parametrize("mode", ["lexicographic", "weighted"])
@pytest.mark.parametrize("scale", [1.0, 0.5])
@pytest.mark.parametrize("formulation", ["mtz", "mtz-lifted", "cuts", "mtz-sec", "cuts-sec"])
def test_exact_eq6_tie_break_hand_checked(formulation, scale, mode):
    """hand_graph: 1-3-4 and 1-5-4 both collect priority 6 (20 s and 24 s); 1-2-3-4 (9, 30 s) does
    not fit 25 s. Eq. 6 picks 1-5-4 (uses 24 of 25 s); with 22 s only 1-3-4 (6, 20 s) fits.
    scale 0.5: the same with priorities 3 / 4.5 (non-integral: "weighted" falls back to the
    lexicographic second solve)."""
    g = _scaled(hand_graph(), scale)
    times = g.edge_times(1.0)                       # = durations (all nodes at one point)
    for budget, want_nodes, want_t in ((25.0, [1, 5, 4], 24.0), (22.0, [1, 3, 4], 20.0)):
        prob = build_problem(g, g.node_index(1), g.node_index(4), budget, times)
        ex = solve_exact(prob, time_limit=10.0, formulation=formulation, tie_break=mode)
        assert ex.optimal and ex.priority == 6.0 * scale and ex.tie_break == "proven"
        assert 0.0 < ex.prove_time <= ex.wall_time
        assert [int(g.node_ids[i]) for i in ex.nodes] == want_nodes and ex.time == want_t
    # without the second stage the answer still has priority 6 (either route)
    prob = build_problem(g, g.node_index(1), g.node_index(4), 25.0, times)
    ex = solve_exact(prob, time_limit=10.0, formulation=formulation, tie_break=False)
    assert ex.optimal and ex.priority == 6.0 * scale and ex.tie_break == "off" and ex.time in (20.0, 24.0)


def test_tie_break_mode_validated():
    prob = build_problem(hand_graph(), 0, 3, 25.0, hand_graph().edge_times(1.0))
    with pytest.raises(ValueError):
        solve_exact(prob, tie_break="longest")


def test_plan_route_exact_applies_eq6():
    g = hand_graph()
    r = plan_route(g, RouteRequest(1, 4, 25.0, speed=1.0), PlannerConfig(solver="exact"))
    assert r.ok and r.valid and r.priority == 6.0 and list(r.node_ids) == [1, 5, 4]
    assert r.route_time == pytest.approx(24.0) and r.gap == 0.0


def _tied_graph(seed: int, n: int, scale: float = 1.0):
    """Paper-like graph with few distinct priorities (0-3 times ``scale``), so optima tie."""
    from auv_route_planner.core.graph import WaypointGraph
    g = make_paper_graph(n, np.random.default_rng(seed), edge_density=0.6)
    pr = np.floor(g.priority / 3.0)
    return WaypointGraph.build(g.node_ids, g.positions, g.edge_ids, g.node_ids[g.edge_src],
                               g.node_ids[g.edge_dst], pr * scale, g.duration, pr > 0)


@pytest.mark.parametrize("mode", ["lexicographic", "weighted"])
@pytest.mark.parametrize("scale", [1.0, 0.5])
@pytest.mark.parametrize("formulation", ["mtz", "mtz-lifted", "cuts", "mtz-sec", "cuts-sec"])
def test_exact_eq6_tie_break_vs_brute_force_on_tied_priorities(formulation, scale, mode):
    """With tied optima the exact mode returns the brute-force longest optimal route (without the
    tie-break HiGHS returned a shorter optimal route on 5 of the 36 scale-1 instance/formulation
    pairs, by 80-3919 s; measured with HiGHS of scipy 1.17). Both modes; with scale 0.5
    (non-integral) "weighted" falls back to the lexicographic solve."""
    for seed in range(12):
        n = 5 + seed % 4
        g = _tied_graph(seed, n, scale)
        budget = 8000.0 + 1500 * (seed % 5)
        times = g.edge_times(3.0)
        bf = brute_force(g, 1, n, budget, times)
        if bf is None:
            continue
        ex = solve_exact(build_problem(g, 0, n - 1, budget, times), time_limit=30.0,
                         formulation=formulation, tie_break=mode)
        assert ex.optimal and ex.priority == pytest.approx(bf[0]) and ex.tie_break == "proven"
        # proven to tie_break_gap (1e-4) * budget
        assert bf[1] - 1e-4 * budget <= ex.time <= bf[1] + 1e-9 and ex.time <= budget + 1e-9
