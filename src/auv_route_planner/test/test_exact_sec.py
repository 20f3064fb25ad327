"""The connectivity-cut formulations ("-sec"): the cuts are valid for every simple route, they
tighten the LP, and the proven optima equal enumeration and the plain MTZ model."""
import numpy as np
import pytest

from auv_route_planner.core import exact as exact_mod
from auv_route_planner.core.exact import solve_exact
from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.problem import build_problem

import os, sys  # noqa: E401
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import brute_force, random_graph  # noqa: E402


def _record_cuts(monkeypatch):
    """Wrap the separation so every cut row it adds (and its LP values) is recorded."""
    calls = []
    orig = exact_mod._separate_connectivity

    def wrapped(add, solve, c, K, N, s, src, dst, integrality, rounds, deadline):
        rec = {"K": K, "N": N, "s": s, "src": src.copy(), "dst": dst.copy(), "cuts": [], "lp": []}

        def add2(cidx, cval, lb, ub):
            rec["cuts"].append((list(cidx), list(cval), lb, ub))
            add(cidx, cval, lb, ub)

        def solve2(cost, limit, gap, integ=None):
            res = solve(cost, limit, gap, integ)
            rec["lp"].append(float(res.fun))
            return res

        calls.append(rec)
        return orig(add2, solve2, c, K, N, s, src, dst, integrality, rounds, deadline)

    monkeypatch.setattr(exact_mod, "_separate_connectivity", wrapped)
    return calls


def _simple_paths(src, dst, s, t):
    """Every simple s->t node sequence over the model's edges (DFS)."""
    out = {}
    for i, j in zip(src.tolist(), dst.tolist()):
        out.setdefault(i, set()).add(j)
    paths, stack = [], [(s, (s,))]
    while stack:
        v, p = stack.pop()
        if v == t:
            paths.append(p)
            continue
        for w in out.get(v, ()):
            if w not in p:
                stack.append((w, p + (w,)))
    return paths


def test_connectivity_cuts_valid_for_every_simple_route(monkeypatch):
    calls = _record_cuts(monkeypatch)
    n_cuts = n_paths = 0
    for seed in range(10):
        n = 7 + seed % 2
        g = make_paper_graph(n, np.random.default_rng(100 + seed), edge_density=0.7)
        times = g.edge_times(3.0)
        budget = 0.6 * float(times.sum()) / max(1, g.n_edges) * n   # room for long routes
        calls.clear()
        solve_exact(build_problem(g, 0, n - 1, budget, times), formulation="mtz-sec", tie_break="off")
        if not calls:
            continue
        rec = calls[0]
        K, src, dst = rec["K"], rec["src"], rec["dst"]
        paths = _simple_paths(src, dst, rec["s"], n - 1)
        n_paths += len(paths)
        for cidx, cval, lb, ub in rec["cuts"]:
            n_cuts += 1
            for p in paths:
                arcs = set(zip(p[:-1], p[1:]))
                # x_k of the route (any one of parallel edges: the cut holds all of them)
                x = np.array([1.0 if (int(src[k]), int(dst[k])) in arcs else 0.0 for k in range(K)])
                val = sum(v * (x[i] if i < K else float(i - K in p[1:])) for i, v in zip(cidx, cval))
                assert lb - 1e-9 <= val <= ub + 1e-9, (seed, cidx, p)
    # the check must have bitten: cuts were found and routes enumerated
    assert n_cuts >= 5 and n_paths >= 100


def test_connectivity_cuts_tighten_the_lp_bound(monkeypatch):
    """20-node paper-size instance (the bench's exact block, instance 9): root LP bound 145.4
    without the cuts, about 141 with them (optimum 137); the bound never rises over the rounds."""
    calls = _record_cuts(monkeypatch)
    g = make_paper_graph(20, np.random.default_rng(7009), n_edges=202)
    r = solve_exact(build_problem(g, 0, 19, 21200.0, g.edge_times(3.0)), formulation="mtz-sec",
                    tie_break="off", sec_rounds=20)
    lp = [-v for v in calls[0]["lp"]]
    assert len(calls[0]["cuts"]) > 0 and len(lp) >= 2
    assert all(b <= a + 1e-6 for a, b in zip(lp, lp[1:]))
    assert lp[-1] < lp[0] - 2.0 and lp[-1] >= r.priority - 1e-6
    assert r.optimal and r.priority == 137.0


@pytest.mark.parametrize("formulation", ["mtz-sec", "cuts-sec", "mtz-lifted-sec"])
def test_sec_formulations_equal_brute_force(formulation):
    for seed in range(8):
        n = 6 + seed % 3
        g = random_graph(200 + seed, n, 0.7, multi=seed % 2 == 1)
        budget = 9000.0 + 1500 * (seed % 4)
        times = g.edge_times(3.0)
        bf = brute_force(g, 1, n, budget, times)
        ex = solve_exact(build_problem(g, 0, n - 1, budget, times), time_limit=30.0,
                         formulation=formulation)
        if bf is None:
            assert ex.nodes == []
            continue
        assert ex.optimal and ex.priority == pytest.approx(bf[0]) and ex.bound == pytest.approx(bf[0])
        assert ex.tie_break == "proven" and bf[1] - 1e-4 * budget <= ex.time <= bf[1] + 1e-9
        assert ex.nodes[0] == 0 and ex.nodes[-1] == n - 1 and len(set(ex.nodes)) == len(ex.nodes)


def test_sec_matches_mtz_on_random_graphs():
    """mtz-sec vs the plain MTZ model on graphs too big to enumerate: same proven
    priority, and the eq. 6 route time agrees to the tie-break tolerance (1e-4 of the budget)."""
    for seed, n, dens, budget in ((1, 14, 0.5, 12000.0), (2, 16, 0.4, 14000.0), (3, 18, 0.35, 15000.0),
                                  (4, 15, 0.6, 11000.0)):
        g = make_paper_graph(n, np.random.default_rng(300 + seed), edge_density=dens)
        prob = build_problem(g, 0, n - 1, budget, g.edge_times(3.0))
        a = solve_exact(prob, time_limit=60.0, formulation="mtz")
        b = solve_exact(prob, time_limit=60.0, formulation="mtz-sec")
        assert a.optimal and b.optimal and a.tie_break == b.tie_break == "proven"
        assert b.priority == a.priority
        assert abs(b.time - a.time) <= 1e-4 * budget + 1e-9 and b.time <= budget + 1e-9


def test_unknown_formulation_rejected():
    g = make_paper_graph(6, np.random.default_rng(0), edge_density=0.6)
    with pytest.raises(ValueError):
        solve_exact(build_problem(g, 0, 5, 9000.0, g.edge_times(3.0)), formulation="flow")


def test_auto_formulation_uses_the_cuts_up_to_sec_max_nodes_only(monkeypatch):
    calls = []
    orig = exact_mod._separate_connectivity
    monkeypatch.setattr(exact_mod, "_separate_connectivity", lambda *a: calls.append(a[4]) or orig(*a))
    for n in (12, exact_mod.SEC_MAX_NODES + 5):
        g = make_paper_graph(n, np.random.default_rng(3), n_edges=4 * n)
        solve_exact(build_problem(g, 0, n - 1, 3000.0 * n / 4, g.edge_times(3.0)), time_limit=2.0)
    assert calls == [12]                       # the 50-node solve ran plain mtz
