"""Seeded generator of paper-like waypoint graphs (paper section 3 and 6B/6C).

Waypoints ``x, y ~ U(0, 10000)`` m, ``z ~ U(0, 100)`` m (eq. 4 context); directed edges drawn
uniformly without replacement among the ``N (N - 1)`` ordered node pairs; a task on a fraction of
the edges with priority and duration drawn uniformly from the given ranges.

Paper sizes: Table 1 has 20/50/80/100 nodes with 202/1197/3099/4886 edges (edge density ~0.5);
the mission scenario of section 6C has 40 nodes and 1320 edges (density ~0.85).
"""
from __future__ import annotations

import math

import numpy as np

from .graph import WaypointGraph

__all__ = ["make_paper_graph", "PAPER_TABLE1_SIZES", "PAPER_TABLE1_BUDGETS", "MISSION_NODES",
           "MISSION_EDGES", "MISSION_BUDGET"]

#: (nodes, edges) of the paper's Table 1.
PAPER_TABLE1_SIZES = ((20, 202), (50, 1197), (80, 3099), (100, 4886))
#: "Total Mission Time" [s] of the paper's Table 1, per size.
PAPER_TABLE1_BUDGETS = (21200.0, 32400.0, 39600.0, 45360.0)
#: Mission scenario of section 6C: 40 waypoints, 1320 edges, 10800 s budget, start WP1, end WP40.
MISSION_NODES, MISSION_EDGES, MISSION_BUDGET = 40, 1320, 10800.0


def make_paper_graph(n_nodes: int, rng: np.random.Generator, *, n_edges: int | None = None,
                     edge_density: float = 0.5, task_density: float = 1.0,
                     priority_range: tuple[float, float] = (1.0, 10.0), integer_priority: bool = True,
                     duration_range: tuple[float, float] = (0.0, 300.0),
                     field_size: tuple[float, float, float] = (10000.0, 10000.0, 100.0),
                     first_node_id: int = 1, first_edge_id: int = 1000,
                     name: str = "") -> WaypointGraph:
    """A random paper-like waypoint graph.

    Args:
        n_nodes: number of waypoints N >= 2. Node ids are ``first_node_id .. first_node_id+N-1``
            (so the paper's WP1..WPN by default).
        rng: the random generator (same seed -> same graph).
        n_edges: exact number of directed edges (overrides ``edge_density``); in [0, N (N-1)].
        edge_density: fraction of the N (N-1) ordered pairs that get an edge, in [0, 1].
        task_density: fraction of the edges that carry a task, in [0, 1].
        priority_range: task priority rho range [dimensionless], 0 <= lo <= hi.
        integer_priority: draw integer priorities in [lo, hi] (the paper's weights are integers).
        duration_range: task completion time delta range [s], 0 <= lo <= hi.
        field_size: (X, Y, Z) extent [m]; x ~ U(0, X), y ~ U(0, Y), z (depth) ~ U(0, Z).
        first_node_id, first_edge_id: id of the first node / edge (ids are consecutive).
        name: graph name stored in the GeoJSON.

    Raises:
        ValueError naming the argument when out of range.
    """
    if int(n_nodes) != n_nodes or n_nodes < 2:
        raise ValueError(f"n_nodes must be an integer >= 2, got {n_nodes}")
    n = int(n_nodes)
    pairs = n * (n - 1)
    if n_edges is None:
        if not (0.0 <= edge_density <= 1.0):
            raise ValueError(f"edge_density must be in [0, 1], got {edge_density}")
        n_edges = int(round(edge_density * pairs))
    if int(n_edges) != n_edges or not (0 <= n_edges <= pairs):
        raise ValueError(f"n_edges must be an integer in [0, {pairs}] ({n} nodes have {pairs} ordered pairs), got {n_edges}")
    if not (0.0 <= task_density <= 1.0):
        raise ValueError(f"task_density must be in [0, 1], got {task_density}")
    lo, hi = priority_range
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
        raise ValueError(f"priority_range must satisfy 0 <= min <= max, got {tuple(priority_range)}")
    dlo, dhi = duration_range
    if not (math.isfinite(dlo) and math.isfinite(dhi) and 0 <= dlo <= dhi):
        raise ValueError(f"duration_range must satisfy 0 <= min <= max [s], got {tuple(duration_range)}")
    if len(field_size) != 3 or not all(math.isfinite(v) and v >= 0 for v in field_size):
        raise ValueError(f"field_size (x, y, depth extents) must be finite values >= 0 [m], got {tuple(field_size)}")
    m = int(n_edges)
    pos = rng.uniform(0.0, 1.0, size=(n, 3)) * np.asarray(field_size, dtype=np.float64)
    flat = rng.choice(pairs, size=m, replace=False) if m else np.zeros(0, dtype=np.int64)
    flat = np.sort(flat)
    src = flat // (n - 1)
    off = flat % (n - 1)
    dst = off + (off >= src)               # skip the diagonal
    task = rng.random(m) < task_density
    if integer_priority:
        prio = rng.integers(int(math.ceil(lo)), int(math.floor(hi)) + 1, size=m).astype(np.float64)
    else:
        prio = rng.uniform(lo, hi, size=m)
    dur = rng.uniform(dlo, dhi, size=m)
    prio = np.where(task, prio, 0.0)
    dur = np.where(task, dur, 0.0)
    node_ids = np.arange(first_node_id, first_node_id + n, dtype=np.int64)
    edge_ids = np.arange(first_edge_id, first_edge_id + m, dtype=np.int64)
    return WaypointGraph.build(node_ids, pos, edge_ids, node_ids[src], node_ids[dst], prio, dur, task,
                               name=name or f"paper_graph_{n}n_{m}e", source="make_paper_graph")
