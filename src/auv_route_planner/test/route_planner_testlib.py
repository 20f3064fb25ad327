"""Shared helpers for the auv_route_planner tests."""
import numpy as np


from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.graph import WaypointGraph


def brute_force(graph: WaypointGraph, start: int, target: int, budget: float, times: np.ndarray,
                excluded=()):
    """Best (priority, route_time, edge ids) over every simple start->target path (DFS)."""
    s, g = graph.node_index(start), graph.node_index(target)
    excl = {graph.edge_index(e) for e in excluded}
    out = {}
    for k in range(graph.n_edges):
        if k not in excl:
            out.setdefault(int(graph.edge_src[k]), []).append(k)
    best = (-1.0, 0.0, None)
    stack = [(s, frozenset([s]), 0.0, 0.0, ())]
    while stack:
        v, seen, t, p, path = stack.pop()
        if v == g:
            if p > best[0] + 1e-9 or (abs(p - best[0]) <= 1e-9 and t > best[1]):
                best = (p, t, path)
            continue
        for k in out.get(v, []):
            w = int(graph.edge_dst[k])
            if w in seen or t + times[k] > budget + 1e-9:
                continue
            stack.append((w, seen | {w}, t + times[k], p + graph.priority[k], path + (k,)))
    if best[2] is None:
        return None
    return best[0], best[1], [int(graph.edge_ids[k]) for k in best[2]]


def hand_graph() -> WaypointGraph:
    """Hand-checked graph (all nodes at one point; every edge time = its task duration, v any).

    Edges (id: src->dst, priority, duration [s]):
      100: 1->4, 0, 10   101: 1->2, 5, 10   102: 2->4, 0, 10   103: 1->3, 3, 10
      104: 3->4, 3, 10   105: 2->3, 1, 10   106: 1->5, 2, 12   107: 5->4, 4, 12
    Routes: 1-4 (p 0, 10 s), 1-2-4 (5, 20), 1-3-4 (6, 20), 1-5-4 (6, 24), 1-2-3-4 (9, 30).
    """
    ids = [1, 2, 3, 4, 5]
    pos = np.zeros((5, 3))
    e = [(100, 1, 4, 0, 10), (101, 1, 2, 5, 10), (102, 2, 4, 0, 10), (103, 1, 3, 3, 10),
         (104, 3, 4, 3, 10), (105, 2, 3, 1, 10), (106, 1, 5, 2, 12), (107, 5, 4, 4, 12)]
    return WaypointGraph.build(ids, pos, [x[0] for x in e], [x[1] for x in e], [x[2] for x in e],
                               [x[3] for x in e], [x[4] for x in e], [True] * len(e))


def random_graph(seed: int, n: int, density: float, multi: bool) -> WaypointGraph:
    """A paper-like random graph; ``multi``: a third of the edges get a parallel edge (another task)."""
    g = make_paper_graph(n, np.random.default_rng(seed), edge_density=density, task_density=0.7)
    if not multi or g.n_edges == 0:
        return g
    rng = np.random.default_rng(seed + 1)
    k = max(1, g.n_edges // 3)
    pick = rng.choice(g.n_edges, size=k, replace=False)
    src = np.concatenate([g.edge_src, g.edge_src[pick]])
    dst = np.concatenate([g.edge_dst, g.edge_dst[pick]])
    prio = np.concatenate([g.priority, rng.integers(0, 10, k).astype(float)])
    dur = np.concatenate([g.duration, rng.uniform(0, 900, k)])
    ids = np.arange(src.size) + 5000
    return WaypointGraph.build(g.node_ids, g.positions, ids, g.node_ids[src], g.node_ids[dst], prio, dur)
