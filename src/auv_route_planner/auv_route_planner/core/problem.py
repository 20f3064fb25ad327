"""Dense, preprocessed form of one route-planning instance, shared by the BBO and exact solvers.

A simple start->target path never enters the start node and never leaves the target node, so those
edges are dropped. For every ordered node pair the *fastest* parallel edge and the *most valuable*
parallel edge (max priority, then min time) are kept in dense (N, N) matrices, which is what the
vectorised decode works on.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from .graph import WaypointGraph

__all__ = ["Problem", "build_problem", "route_edges_time_priority"]


@dataclass(frozen=True, eq=False)
class Problem:
    """One instance: graph, start/target *indices*, budget [s], edge times [s], usable edges.

    Dense matrices (N, N): ``t_fast``/``e_fast`` time [s] / edge index of the fastest parallel edge
    (inf / -1 when none); ``t_val``/``p_val``/``e_val`` time, priority, edge index of the most valuable
    parallel edge. ``dtt`` (N,) shortest time to the target [s] (inf when unreachable), ``dfs`` (N,)
    shortest time from the start [s].
    """

    graph: WaypointGraph
    start: int
    target: int
    budget: float
    times: np.ndarray
    usable: np.ndarray
    t_fast: np.ndarray
    e_fast: np.ndarray
    t_val: np.ndarray
    p_val: np.ndarray
    e_val: np.ndarray
    dtt: np.ndarray
    dfs: np.ndarray

    @property
    def n(self) -> int:
        """Number of nodes."""
        return self.graph.n_nodes

    @property
    def multigraph(self) -> bool:
        """True when some ordered pair has several usable edges."""
        return bool(np.any(self.e_fast != self.e_val))


def build_problem(graph: WaypointGraph, start: int, target: int, budget: float, times: np.ndarray,
                  excluded: np.ndarray | None = None) -> Problem:
    """Preprocess an instance. ``start``/``target`` are node indices, ``excluded`` edge indices."""
    n, m = graph.n_nodes, graph.n_edges
    usable = np.ones(m, dtype=bool)
    if excluded is not None and len(excluded):
        usable[np.asarray(excluded, dtype=np.int64)] = False
    usable &= (graph.edge_dst != start) & (graph.edge_src != target)
    idx = np.flatnonzero(usable)
    src, dst, t, p = graph.edge_src[idx], graph.edge_dst[idx], times[idx], graph.priority[idx]
    t_fast = np.full((n, n), np.inf)
    e_fast = np.full((n, n), -1, dtype=np.int64)
    t_val = np.full((n, n), np.inf)
    p_val = np.zeros((n, n))
    e_val = np.full((n, n), -1, dtype=np.int64)
    if idx.size:
        # fastest: sort by time descending so the last write (the fastest) wins
        o = np.lexsort((-idx, -t))
        t_fast[src[o], dst[o]] = t[o]
        e_fast[src[o], dst[o]] = idx[o]
        # most valuable: priority ascending, time descending -> last write is max priority, min time
        o = np.lexsort((-idx, -t, p))
        t_val[src[o], dst[o]] = t[o]
        p_val[src[o], dst[o]] = p[o]
        e_val[src[o], dst[o]] = idx[o]
    w = np.where(np.isfinite(t_fast), t_fast, 0.0)
    has = np.isfinite(t_fast)
    # csgraph treats explicit zeros as edges only in csr with stored entries; use a tiny epsilon
    w = np.where(has, np.maximum(w, 1e-12), 0.0)
    r, c = np.nonzero(has)
    a = csr_matrix((w[r, c], (r, c)), shape=(n, n))
    dtt = dijkstra(a.T.tocsr(), directed=True, indices=target)
    dfs = dijkstra(a, directed=True, indices=start)
    return Problem(graph, int(start), int(target), float(budget), times, usable, t_fast, e_fast,
                   t_val, p_val, e_val, dtt, dfs)


def route_edges_time_priority(prob: Problem, nodes: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Edge indices (most valuable parallel edge), time [s] and priority of a node-index route."""
    nodes = np.asarray(nodes, dtype=np.int64)
    a, b = nodes[:-1], nodes[1:]
    e = prob.e_val[a, b]
    return e, float(prob.t_val[a, b].sum()), float(prob.p_val[a, b].sum())
