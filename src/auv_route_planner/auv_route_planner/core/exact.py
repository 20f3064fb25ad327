"""Exact route planning: a MILP of the same problem solved by HiGHS (``scipy.optimize.milp``).

Directed-edge flow formulation of a simple start->target path (the edges into the start and out of
the target are already removed by :func:`build_problem`):

    max  sum_e rho_e x_e                                    (collected priority)
    s.t. out(start) = 1, in(target) = 1
         in(v) = out(v) <= 1                 for every other node v   (flow, at most one visit)
         sum_e t_e x_e <= T_available                       (eq. 5/6 budget)
         u_j >= u_i + 1 - N (1 - x_e)        for every edge e = (i, j)  (MTZ subtour elimination)
         x_ij + x_ji <= 1                    (2-cycle cuts, redundant but tightening)
         x_e in {0, 1}, u_start = 0, u_v in [0, N - 1]

``formulation="mtz-sec"`` adds, before the MILP solve, the connectivity cuts
``x(delta^-(S)) >= y_k`` (S a node set holding k but not the start: a route that visits k enters S)
that the LP optimum violates, found by LP cutting-plane rounds with a start->k max-flow / min-cut
per node; they are the generalised subtour-elimination constraints, which the MTZ rows imply only
weakly (20-node bench instance 9: root LP bound 145.4 -> 141.0 with all of them, optimum 137).
``formulation="auto"`` (the default): ``"mtz-sec"`` up to ``SEC_MAX_NODES`` nodes, where the cuts
make the proofs faster, ``"mtz"`` above (on the 100-node Table 1 graph under a time limit the LP
rounds can cost the incumbent); see the README (exact mode) for the figures.

Edges that cannot be on any feasible route (shortest time start->i + t_e + shortest time j->target
> budget) are dropped before solving. Returns the optimum, or under the time limit the incumbent and
HiGHS's proven dual bound (so every answer carries an optimality gap). Eq. 6 tie-break (among
equal priority the route with the most time within the budget): a lexicographic second solve,
see :func:`solve_exact`.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from .problem import Problem

#: MILP formulations by name (``solve_exact(formulation=...)``); "-sec": with the LP-separated
#: connectivity cuts (module docstring).
FORMULATIONS = ("auto", "mtz", "mtz-lifted", "cuts", "mtz-sec", "mtz-lifted-sec", "cuts-sec")
#: ``formulation="auto"`` uses ``"mtz-sec"`` up to this many nodes, ``"mtz"`` above.
SEC_MAX_NODES = 45

__all__ = ["FORMULATIONS", "SEC_MAX_NODES", "EXACT_OBJECTIVES", "EXACT_OBJECTIVE_REFUSAL", "ExactResult", "solve_exact"]

#: ``tie_break="auto"`` (the default) uses the one-solve weighted eq. 6 model up to this many nodes
#: (where it proves fastest) and the lexicographic second solve otherwise (better incumbents under
#: a time limit); the same size as the route planner's ``auto_max_nodes``.
WEIGHTED_MAX_NODES = 45
#: Objectives the MILP optimises: only the collected priority (eq. 6 tie-break), not eq. 17.
EXACT_OBJECTIVES = ("priority",)
#: Why solver "exact" refuses objective "paper" (the CLI and the route_planner node say this).
EXACT_OBJECTIVE_REFUSAL = ("the exact solver maximises the collected priority only (objective "
                           "'priority'); objective 'paper' (eq. 17) needs solver 'bbo' or 'auto'")


@dataclass
class ExactResult:
    """``nodes``/``edges`` (indices; empty when no incumbent), priority, time [s], proven upper
    bound on the priority (inf when none), ``optimal`` (proven), ``status`` text, wall time [s],
    ``tie_break`` (eq. 6 second stage): ``"proven"`` (the route has the most time among the routes
    of optimal priority), ``"incumbent"`` (the time limit stopped the second stage: best time found),
    ``"skipped"`` (no time left or no proven priority optimum), ``"off"``; ``prove_time`` [s]: wall
    time at which the priority optimum was proven (nan when not proven)."""

    nodes: list[int]
    edges: list[int]
    priority: float
    time: float
    bound: float
    optimal: bool
    status: str
    wall_time: float
    tie_break: str = "off"
    prove_time: float = math.nan


def solve_exact(prob: Problem, time_limit: float = 10.0, mip_rel_gap: float = 1e-7,
                formulation: str = "auto", tie_break: bool | str = True,
                tie_break_gap: float = 1e-4, tie_break_time: float | None = None,
                sec_rounds: int = 3) -> ExactResult:
    """Solve ``prob`` exactly (module docstring) within ``time_limit`` [s].

    ``formulation``: ``"cuts"`` solves the flow model without subtour constraints and
    adds generalised subtour-elimination cuts ``sum_{e in E(S)} x_e <= sum_{v in S} y_v - y_k``
    for every subtour S found, re-solving until the solution is a simple path (each relaxed optimum
    is a valid upper bound; when time runs out the s->t path part of the last solution is the
    incumbent). ``"auto"`` (default): ``"mtz-sec"`` on graphs of at most ``SEC_MAX_NODES`` nodes,
    else ``"mtz"``. ``"mtz"`` solves the complete MTZ model once (``"mtz-lifted"``: with the
    Desrochers-Laporte lifting; usually slower here). A ``"-sec"`` suffix (``"mtz-sec"``,
    ``"mtz-lifted-sec"``, ``"cuts-sec"``) first runs up to ``sec_rounds`` (default 3; 20-node
    instances: 3 rounds proved faster than running to no violated cut) LP rounds that add the
    violated connectivity cuts (module docstring; at most a quarter of ``time_limit``), then solves
    that model the same way.

    ``tie_break`` (eq. 6: among equal priority, the route that uses the budget most fully; without
    it HiGHS returns any optimal route). ``True`` / ``"auto"`` (default): ``"weighted"`` on graphs
    of at most ``WEIGHTED_MAX_NODES`` nodes, else ``"lexicographic"``. ``"lexicographic"``: once the
    priority optimum p* is proven, a second solve with ``sum rho_e x_e >= p*`` (minus 0.5 for
    integral priorities, else a 1e-9 relative tolerance) maximises ``sum t_e x_e`` (still
    <= T_available) to the relative gap ``tie_break_gap``, within ``tie_break_time`` [s] (default
    max(0.5 s, 2x the first stage's time), never beyond ``time_limit``); its route
    replaces the first one only when it is a simple path with at least p* and more time. The first
    stage is the plain priority model, so incumbents and bounds under a time limit are unchanged;
    ``prove_time`` is the wall time at which the priority optimum was proven.
    ``"weighted"`` (integral priorities only, else lexicographic): one solve of
    ``max sum rho_e x_e + (0.5 / T_available) sum t_e x_e``; the time term is below half a
    priority unit, so it can never trade priority, and the route time is proven to within
    ``tie_break_gap * T_available``. Cheaper when it proves (20 nodes: CPU median 0.29 s vs 0.70 s
    lexicographic) but under a time limit HiGHS finds far worse incumbents (100-node Table 1
    graph, 20 s: 111 vs 709), so ``"auto"`` uses it on small graphs only. ``False`` / ``"off"``: no tie-break.
    """
    t0 = time.perf_counter()
    g = prob.graph
    B = prob.budget
    s, tgt, N = prob.start, prob.target, prob.n
    e_idx = np.flatnonzero(prob.usable)
    src, dst, t = g.edge_src[e_idx], g.edge_dst[e_idx], prob.times[e_idx]
    keep = prob.dfs[src] + t + prob.dtt[dst] <= B + 1e-9
    e_idx, src, dst, t = e_idx[keep], src[keep], dst[keep], t[keep]
    rho = g.priority[e_idx]
    K = e_idx.size
    if K == 0 or not np.isfinite(prob.dtt[s]) or prob.dtt[s] > B:
        return ExactResult([], [], 0.0, 0.0, 0.0, True, "infeasible", time.perf_counter() - t0)
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {formulation!r}")
    if formulation == "auto":
        formulation = "mtz-sec" if N <= SEC_MAX_NODES else "mtz"
    sec = formulation.endswith("-sec")
    formulation = formulation.removesuffix("-sec")
    mtz = formulation.startswith("mtz")
    # variables: x (K), y (N: node v entered), [u (N) for MTZ]
    nv = K + N + (N if mtz else 0)
    rows, cols, vals, lo, hi = [], [], [], [], []
    r = 0

    def add(cidx, cval, lb, ub):
        nonlocal r
        rows.extend([r] * len(cidx))
        cols.extend(int(c) for c in cidx)
        vals.extend(float(v) for v in cval)
        lo.append(lb)
        hi.append(ub)
        r += 1

    def solve(cost, limit, gap, integ=None):
        A = coo_matrix((vals, (rows, cols)), shape=(r, nv)).tocsr()
        return milp(cost, integrality=integrality if integ is None else integ, bounds=Bounds(lb, ub),
                    constraints=LinearConstraint(A, np.array(lo), np.array(hi)),
                    options={"time_limit": limit, "mip_rel_gap": gap, "disp": False})

    def cut(cycles):
        for cyc in cycles:          # GSEC: x(E(S)) <= y(S) - y_k, for each k in S
            S = set(cyc)
            inner = [int(k) for k in k_all if int(src[k]) in S and int(dst[k]) in S]
            for kk in cyc:
                add(inner + [K + v for v in cyc if v != kk], [1.0] * len(inner) + [-1.0] * (len(cyc) - 1),
                    -np.inf, 0.0)

    k_all = np.arange(K)
    for v in range(N):
        ins = k_all[dst == v]
        outs = k_all[src == v]
        b = -1.0 if v == s else (1.0 if v == tgt else 0.0)
        # in - out = b
        add(list(ins) + list(outs), [1.0] * ins.size + [-1.0] * outs.size, b, b)
        # y_v = in(v)  (y_start = 0)
        add(list(ins) + [K + v], [1.0] * ins.size + [-1.0], 0.0, 0.0)
    add(list(k_all), list(t), -np.inf, B)
    pair: dict = {}
    for k in range(K):
        pair.setdefault((int(src[k]), int(dst[k])), []).append(k)
    for (i, j), ks in pair.items():
        if i < j and (j, i) in pair:
            back = pair[(j, i)]
            add(ks + back, [1.0] * (len(ks) + len(back)), 0.0, 1.0)
    if mtz:
        U = K + N
        for k in range(K) if formulation == "mtz" else ():
            i, j = int(src[k]), int(dst[k])
            add([U + i, U + j, k], [1.0, -1.0, float(N)], -np.inf, float(N - 1))
        # Desrochers-Laporte lifted MTZ: u_i - u_j + (N-1) x_ij + (N-3) x_ji <= N - 2
        for (i, j), ks in (pair.items() if formulation == "mtz-lifted" else ()):
            back = pair.get((j, i), []) if i != s and j != s else []
            add([U + i, U + j] + ks + back, [1.0, -1.0] + [float(N - 1)] * len(ks)
                + [float(N - 3)] * len(back), -np.inf, float(N - 2))
        for v in range(N):       # y_v <= u_v <= (N-1) y_v
            if v != s and formulation == "mtz-lifted":
                add([U + v, K + v], [1.0, -1.0], 0.0, np.inf)
                add([U + v, K + v], [1.0, -float(N - 1)], -np.inf, 0.0)
    c = np.concatenate([-rho, np.zeros(nv - K)])
    integrality = np.concatenate([np.ones(K + N), np.zeros(nv - K - N)])
    lb = np.zeros(nv)
    ub = np.concatenate([np.ones(K + N), np.full(nv - K - N, N - 1.0)])
    ub[K + s] = 0.0
    if mtz:
        ub[K + N + s] = 0.0
    # integral priorities: the optimum is proven once bound - incumbent < 1, so a relative gap of
    # 0.99 / (largest possible objective) is exact and lets HiGHS stop much earlier
    integral = bool(np.all(np.abs(rho - np.round(rho)) < 1e-9))
    # eq. 6 with integral priorities: one solve of  max sum rho x + (0.5 / B) sum t x. The time term
    # is < 0.5 (route time <= B), less than one priority unit, so it never trades priority; an
    # absolute gap <= 0.5 * tie_break_gap proves the priority optimum and the route time to within
    # tie_break_gap * B of the longest optimal route. (Non-integral priorities: lexicographic
    # second solve below.)
    mode = {True: "auto", False: "off"}.get(tie_break, tie_break)
    if mode not in ("auto", "lexicographic", "weighted", "off"):
        raise ValueError(f"tie_break must be True/False, 'auto', 'lexicographic', 'weighted' or 'off', "
                         f"got {tie_break!r}")
    if mode == "auto":
        mode = "weighted" if N <= WEIGHTED_MAX_NODES else "lexicographic"
    tie_break = mode != "off"
    weighted = mode == "weighted" and integral
    eps_t = 0.5 / B if weighted else 0.0
    if weighted:
        c[:K] -= eps_t * t
    if integral:
        top = float(np.sort(rho)[::-1][:max(1, N - 1)].sum())
        if top > 0:
            # |objective| <= top + 0.5, so this relative gap bounds the absolute gap
            mip_rel_gap = max(mip_rel_gap, (0.5 * tie_break_gap / (top + 0.5)) if weighted
                              else 0.99 / max(top, 1.0))
    if sec:
        _separate_connectivity(add, solve, c, K, N, s, src, dst, integrality, sec_rounds,
                               t0 + 0.25 * time_limit)
    bound = math.inf
    prove_time = math.nan
    best: tuple[list[int], list[int]] | None = None
    status = "time limit"
    optimal = False
    while True:
        remaining = time_limit - (time.perf_counter() - t0)
        if remaining <= 1e-3:
            break
        res = solve(c, remaining, mip_rel_gap)
        if res.status == 2:
            return ExactResult([], [], 0.0, 0.0, 0.0, True, "infeasible", time.perf_counter() - t0)
        dual = getattr(res, "mip_dual_bound", None)
        if dual is not None and np.isfinite(dual):
            d = -float(dual)
            bound = min(bound, math.floor(d + 1e-6) if integral else d)
        if res.x is None:
            status = f"no incumbent ({res.message})"
            break
        nodes, edges, cycles = _path_and_cycles(res.x, K, src, dst, e_idx, s, tgt, N)
        if nodes[-1] == tgt:
            pr = float(g.priority[edges].sum()) + eps_t * float(prob.times[edges].sum())
            if best is None or pr > float(g.priority[best[1]].sum()) + eps_t * float(prob.times[best[1]].sum()):
                best = (nodes, edges)
        if not cycles:
            inc = float(g.priority[best[1]].sum()) if best is not None else -math.inf
            optimal = res.status == 0 or (integral and bound <= inc + 1e-9)
            status = "optimal" if optimal else "time limit (incumbent)"
            if optimal:
                prove_time = time.perf_counter() - t0
            break
        cut(cycles)
        if res.status != 0:   # time limit hit with subtours: keep the path part as the incumbent
            status = "time limit (incumbent)"
            break
    tb = "off" if not tie_break else "skipped"
    if weighted and best is not None:
        tb = "proven" if optimal and res.status == 0 else ("incumbent" if optimal else "skipped")
    if tie_break and not weighted and optimal and best is not None:
        # eq. 6, lexicographic second stage: keep priority >= p*, maximise the route time
        p_star = float(g.priority[best[1]].sum())
        t_best = float(prob.times[best[1]].sum())
        p_tol = 0.5 if integral else 1e-9 * max(1.0, abs(p_star))
        add(list(k_all), list(rho), p_star - p_tol, np.inf)
        c2 = np.concatenate([-t, np.zeros(nv - K)])
        # the second stage gets at most max(0.5 s, 2x the first stage's time) of the limit, so
        # the tie-break cannot turn a 0.2 s proof into a full-time-limit answer
        t_first = time.perf_counter() - t0
        t_end = t0 + min(time_limit, t_first + (max(0.5, 2.0 * t_first) if tie_break_time is None
                                                else tie_break_time))
        while True:
            remaining = t_end - time.perf_counter()
            if remaining <= 1e-3:
                break
            res = solve(c2, remaining, tie_break_gap)
            if res.x is None:
                tb = "incumbent"
                break
            nodes2, edges2, cycles2 = _path_and_cycles(res.x, K, src, dst, e_idx, s, tgt, N)
            if not cycles2:
                if nodes2[-1] == tgt:
                    p2 = float(g.priority[edges2].sum())
                    t2 = float(prob.times[edges2].sum())
                    if p2 >= p_star - 1e-9 * max(1.0, abs(p_star)) and t_best + 1e-9 < t2 <= B + 1e-9:
                        best, t_best = (nodes2, edges2), t2
                tb = "proven" if res.status == 0 else "incumbent"
                break
            cut(cycles2)             # the "cuts" formulation: same GSECs as above
            if res.status != 0:
                tb = "incumbent"
                break
    wall = time.perf_counter() - t0
    if best is None:
        return ExactResult([], [], 0.0, 0.0, bound, False, status, wall, tb, prove_time)
    nodes, edges = best
    prio = float(g.priority[edges].sum())
    if optimal:
        bound = prio
    return ExactResult(nodes, edges, prio, float(prob.times[edges].sum()), max(bound, prio), optimal,
                       status, wall, tb, prove_time)


def _path_and_cycles(x: np.ndarray, K: int, src: np.ndarray, dst: np.ndarray, e_idx: np.ndarray,
                     s: int, tgt: int, N: int) -> tuple[list[int], list[int], list[list[int]]]:
    """Split a MILP solution into the start->target path (node / edge indices; it ends before the
    target when the chosen edges do not reach it) and the disjoint cycles (node lists)."""
    chosen = np.flatnonzero(x[:K] > 0.5)
    nxt = {int(src[k]): int(k) for k in chosen}
    nodes, edges = [s], []
    while nodes[-1] != tgt and nodes[-1] in nxt and len(nodes) <= N:
        k = nxt[nodes[-1]]
        edges.append(int(e_idx[k]))
        nodes.append(int(dst[k]))
    on_path = set(nodes)
    cycles = []
    left = {int(src[k]) for k in chosen} - on_path
    while left:
        v0 = left.pop()
        cyc = [v0]
        v = int(dst[nxt[v0]])
        while v != v0 and v in nxt and len(cyc) <= N:
            left.discard(v)
            cyc.append(v)
            v = int(dst[nxt[v]])
        cycles.append(cyc)
    return nodes, edges, cycles


def _separate_connectivity(add, solve, c, K, N, s, src, dst, integrality, rounds, deadline):
    """LP cutting-plane rounds before the MILP: solve the LP relaxation of the current rows, add
    the connectivity cuts ``x(delta^-(S)) >= y_k`` it violates (by more than 1e-3) and repeat, at
    most ``rounds`` times and not past ``deadline`` (perf_counter). Per node k with y_k > 0, a
    start->k max-flow on the capacities x (scaled to integers) gives the min cut S = the nodes
    not reachable from the start in the residual graph. Valid for every simple start->target path:
    a route that visits k (y_k = 1) starts outside S and so enters S at least once."""
    zero = np.zeros_like(integrality)
    scale = 1_000_000
    seen = set()
    for _ in range(rounds):
        left = deadline - time.perf_counter()
        if left <= 1e-3:
            return
        res = solve(c, left, 1e-9, zero)
        if res.status != 0 or res.x is None:
            return
        x, y = res.x[:K], res.x[K:K + N]
        cap = np.zeros((N, N))
        np.add.at(cap, (src, dst), x)
        C = csr_matrix(np.round(cap * scale).astype(np.int32))
        added = 0
        for k in np.argsort(-y):
            k = int(k)
            if k == s or y[k] < 1e-3:
                continue
            f = maximum_flow(C, s, k)
            if f.flow_value >= (y[k] - 1e-3) * scale:
                continue
            resid = C - f.flow
            resid.data[resid.data < 0] = 0
            resid.eliminate_zeros()
            in_s = np.ones(N, dtype=bool)
            in_s[breadth_first_order(resid, s, directed=True, return_predecessors=False)] = False
            key = (k, in_s.tobytes())
            if key in seen:
                continue
            seen.add(key)
            ks = np.flatnonzero(~in_s[src] & in_s[dst])
            add(list(ks) + [K + k], [1.0] * ks.size + [-1.0], 0.0, np.inf)
            added += 1
        if not added:
            return
