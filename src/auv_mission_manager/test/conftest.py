"""Shared fixtures: a small hand-checked waypoint graph (speed 1 m/s so times == lengths)."""
import pytest

from auv_route_planner.core.graph import WaypointGraph


def small_graph() -> WaypointGraph:
    """Nodes 1..5 on a line-ish layout. Edge times at v = 1 m/s are length (+ task duration).

    1 -> 2 (e12, 100 m, task rho 5, delta 10)     2 -> 1 (e21, 100 m)
    2 -> 3 (e23, 100 m)                            3 -> 5 (e35, 100 m, task rho 3, delta 5)
    1 -> 5 (e15, 300 m)                            2 -> 5 (e25, 200 m)
    3 -> 4 (e34, 100 m, task rho 7, delta 20)      4 -> 5 (e45, 100 m)
    """
    pos = {1: (0, 0, 10), 2: (100, 0, 10), 3: (200, 0, 10), 4: (200, 100, 10), 5: (300, 0, 10)}
    node_ids = sorted(pos)
    positions = [pos[n] for n in node_ids]
    edges = [  # id, src, dst, prio, dur
        (12, 1, 2, 5.0, 10.0), (21, 2, 1, 0.0, 0.0), (23, 2, 3, 0.0, 0.0), (35, 3, 5, 3.0, 5.0),
        (15, 1, 5, 0.0, 0.0), (25, 2, 5, 0.0, 0.0), (34, 3, 4, 7.0, 20.0), (45, 4, 5, 0.0, 0.0),
    ]
    g = WaypointGraph.build(node_ids, positions, [e[0] for e in edges], [e[1] for e in edges],
                            [e[2] for e in edges], [e[3] for e in edges], [e[4] for e in edges])
    return g


@pytest.fixture
def graph():
    return small_graph()
