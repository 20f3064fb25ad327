"""Exact MILP vs brute-force enumeration; bounds and gaps."""
import numpy as np
import pytest

from auv_route_planner.core.exact import solve_exact
from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.planner import PlannerConfig, RouteRequest, plan_route
from auv_route_planner.core.problem import build_problem

import os, sys  # noqa: E401
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import brute_force  # noqa: E402


@pytest.mark.parametrize("formulation", ["mtz", "mtz-lifted", "cuts"])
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
    r = plan_route(g, RouteRequest(1, 40, 10800.0), PlannerConfig(solver="exact", time_limit=0.3))
    assert r.ok and r.valid
    assert np.isfinite(r.upper_bound) and r.upper_bound >= r.priority
    assert 0.0 <= r.gap <= 1.0


def test_auto_carries_bound():
    g = make_paper_graph(10, np.random.default_rng(2), edge_density=0.5)
    r = plan_route(g, RouteRequest(1, 10, 12000.0), PlannerConfig(solver="auto"))
    assert r.ok and r.gap == 0.0 and r.upper_bound == pytest.approx(r.priority)
    r = plan_route(g, RouteRequest(1, 10, 12000.0), PlannerConfig(solver="bbo", population=20, iterations=20))
    assert np.isnan(r.gap) and np.isnan(r.upper_bound)
