"""The BBO speed paths (issue 3, 100-node target): each must give exactly what the slower path gives.

* ``_decode_route``: a re-encoded route evaluated directly == ``decode`` of its encoded habitat;
* the ILS local-search memo: a repeated kick reuses the memo and returns the same route;
* ``_ls_best`` on slot storage with a rank permutation == on rank-ordered arrays;
* the local search's free-column blocks: its first insertion is the full-matrix best insertion.
"""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from auv_route_planner.core import bbo
from auv_route_planner.core.bbo import BBOSettings, decode, encode_route, local_search, route_costs
from auv_route_planner.core.planner import _fastest_from_problem
from auv_route_planner.core.problem import build_problem

import os, sys  # noqa: E401
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import random_graph as _random_graph  # noqa: E402


FIELDS = ("routes", "edges", "length", "time", "priority", "inv_rho")


def _same(d1, d2) -> bool:
    return all(getattr(d1, f).shape == getattr(d2, f).shape and np.array_equal(getattr(d1, f), getattr(d2, f))
               for f in FIELDS)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 30), density=st.floats(0.1, 1.0),
       budget=st.floats(1000.0, 50_000.0), multi=st.booleans())
def test_decode_route_equals_decode_of_encoded_route(seed, n, density, budget, multi):
    g = _random_graph(seed, n, density, multi)
    prob = build_problem(g, 0, n - 1, budget, g.edge_times(3.0), np.arange(0, g.n_edges, 9))
    fn, fe, ft = _fastest_from_problem(prob)
    if not fn:
        return
    rng = np.random.default_rng(seed)
    d = decode(prob, rng.uniform(-100, 100, (6, n)), True, (fn, fe), 5.0)
    direct = 0
    for i in range(6):
        nodes = d.routes[i, :d.length[i]].tolist()
        cands = [nodes, fn]
        if d.time[i] <= budget:
            cands.append(local_search(prob, nodes))
        for r in cands:
            h = encode_route(r, n, rng, 5.0)[None, :]
            ref = decode(prob, h, True, (fn, fe), 0.0)
            got = bbo._decode_route(prob, r)
            if got is not None:
                direct += 1
                assert _same(got, ref)
            else:   # only routes the decode cannot follow (over budget) fall back
                assert not (ref.length[0] == len(r) and ref.routes[0, :len(r)].tolist() == r
                            and ref.time[0] < budget - 1e-6)
    if ft <= budget:
        assert direct > 0


def test_decode_route_rejects_over_budget_and_foreign_routes():
    g = _random_graph(3, 12, 1.0, False)
    times = g.edge_times(3.0)
    prob = build_problem(g, 0, 11, 1e9, times)
    fn, fe, _ = _fastest_from_problem(prob)
    long = local_search(prob, fn)                      # huge budget: visits every node
    assert len(long) == 12 and bbo._decode_route(prob, long) is not None
    t_long = float(prob.t_val[np.array(long[:-1]), np.array(long[1:])].sum())
    tight = build_problem(g, 0, 11, 0.5 * t_long, times)
    assert bbo._decode_route(tight, long) is None      # over budget: the decode would not follow it
    assert bbo._decode_route(prob, long[::-1]) is None  # not start -> target
    assert bbo._decode_route(prob, [0, 5, 5, 11]) is None


def test_ils_memo_reuses_local_search_results(monkeypatch):
    g = _random_graph(11, 30, 0.5, False)
    prob = build_problem(g, 0, 29, 20_000.0, g.edge_times(3.0))
    fn, fe, _ = _fastest_from_problem(prob)
    route = local_search(prob, fn)
    calls = []
    real = bbo.local_search

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    monkeypatch.setattr(bbo, "local_search", counting)
    plain = bbo._ils(prob, route, np.random.default_rng(4), 12, False, False, 0.0, None, memo=None)
    n_plain = len(calls)
    memo: dict = {}
    first = bbo._ils(prob, route, np.random.default_rng(4), 12, False, False, 0.0, None, memo=memo)
    n_first = len(calls) - n_plain
    again = bbo._ils(prob, route, np.random.default_rng(4), 12, False, False, 0.0, None, memo=memo)
    assert first == plain == again
    assert n_plain > 0 and 0 < n_first <= n_plain and len(memo) == n_first
    assert len(calls) == n_plain + n_first             # the repeated run was served by the memo
    # what the memo holds is what the ILS uses: a memo answering the start route for every
    # candidate leaves nothing to improve (and the local search is never called)

    class StartRoute(dict):
        def get(self, key, default=None):
            return list(route)

    assert first != route
    n_before = len(calls)
    assert bbo._ils(prob, route, np.random.default_rng(4), 12, False, False, 0.0, None,
                    memo=StartRoute()) == route
    assert len(calls) == n_before


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), pop=st.integers(2, 45))
def test_ls_best_on_slots_with_rank_permutation_equals_rank_ordered(seed, pop):
    g = _random_graph(seed, 18, 0.6, bool(seed % 2))
    prob = build_problem(g, 0, 17, 16_000.0, g.edge_times(3.0))
    fn, fe, _ = _fastest_from_problem(prob)
    if not fn:
        return
    rng = np.random.default_rng(seed)
    H = rng.uniform(-100, 100, (pop, 18))
    dec = decode(prob, H, True, (fn, fe), 5.0)
    cost = route_costs(prob, dec, "priority", 1000.0)
    st_ = BBOSettings(population=max(pop, 2), iterations=1, ils_kicks=3)
    order = np.argsort(cost, kind="stable")
    # reference: rows physically in rank order
    H1, c1, d1 = H[order].copy(), cost[order].copy(), bbo._take(dec, order)
    bbo._ls_best(prob, H1, c1, d1, st_, np.random.default_rng(1), (fn, fe), 3, cache={})
    # slots: rows in a shuffled storage order, ranks through rk
    perm = rng.permutation(pop)
    H2 = H[order][perm].copy()
    c2 = cost[order][perm].copy()
    d2 = bbo._take(bbo._take(dec, order), perm)
    rk = np.argsort(perm, kind="stable")                # rank r lives in slot rk[r]
    bbo._ls_best(prob, H2, c2, d2, st_, np.random.default_rng(1), (fn, fe), 3, cache={}, rk=rk)
    assert np.array_equal(H2[rk], H1) and np.array_equal(c2[rk], c1)
    assert _same(bbo._take(d2, rk), d1)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(5, 40), budget=st.floats(3000.0, 60_000.0))
def test_local_search_first_insertion_is_full_matrix_best(seed, n, budget):
    """The free-column insertion block picks the same (leg, node) as the full (L-1, N) matrix with
    the route's nodes masked (first maximum in row-major order)."""
    g = _random_graph(seed, n, 0.6, False)
    prob = build_problem(g, 0, n - 1, budget, g.edge_times(3.0))
    fn, fe, ft = _fastest_from_problem(prob)
    if not fn or ft > budget:
        return
    T, Pm = prob.t_val, prob.p_val
    r = np.asarray(fn)
    a, b = r[:-1], r[1:]
    slack = budget - T[a, b].sum() + bbo._TOL
    free = np.ones(n, dtype=bool)
    free[r] = False
    with np.errstate(invalid="ignore"):
        dT = T[a] + T[:, b].T - T[a, b][:, None]
        dP = Pm[a] + Pm[:, b].T - Pm[a, b][:, None]
        ok = free[None, :] & (dT <= slack) & (dP > 1e-12)
        if not ok.any():
            return
        ratio = np.where(ok, dP / np.maximum(dT, 1e-6), -np.inf)
    k, v = np.unravel_index(np.argmax(ratio), ratio.shape)
    expect = [int(x) for x in np.insert(r, k + 1, v)]
    assert local_search(prob, fn, max_moves=1) == expect
