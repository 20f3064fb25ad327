"""Pure decision functions of the mission manager (paper section 5, Fig. 5 and 7).

Time accounting (all in mission seconds, the simulation / ROS clock):

* ``elapsed = now - t_start``; ``remaining = budget - elapsed``. The clock is the single source
  of truth: flying, performing tasks and any wait for a planner all consume mission time.
* A leg is one directed edge ``q_ij`` of the route. Its **expected time** is the route planner's
  edge time ``t_ij = d_ij / v + delta_ij`` (eq. 4), or a measured override.
* Its **actual time** = the flight time actually flown from ``WP^i`` to ``WP^j`` (arrival minus
  departure, measured on the clock) + the task duration ``delta_ij`` spent on the edge.
  The paper subtracts ``T_path-flight`` from ``T_Available`` after each leg (Table 2 B); here the
  task time is part of the leg, so a leg on a clear corridor has actual ~= expected.
* The measured actual time of a flown edge becomes an *override* for the route planner
  (``WaypointGraph.edge_times(overrides=...)`` semantics: flight + task duration).

Every function here is pure (no clock, no state) and has its own tests.
"""
from __future__ import annotations

import heapq
import math
from typing import Iterable, Mapping, Sequence

import numpy as np

__all__ = [
    "replan_tolerance", "should_replan", "must_divert", "update_remaining", "leg_actual_time",
    "edges_to_exclude", "simple_route_exclusions", "route_fits", "rest_of_route_time", "fastest_route_nodes", "route_cost",
    "validate_route", "arrival_time", "path_start", "start_offset", "start_refusal", "replan_is_for_leg",
    "route_speed", "path_speed", "speed_disagreement",
]


def replan_tolerance(expected_time: float, rel_tol: float, abs_tol: float) -> float:
    """Allowed overrun [s] of a leg before the replan flag is raised: ``max(abs_tol, rel_tol * T_exp)``."""
    return max(float(abs_tol), float(rel_tol) * max(float(expected_time), 0.0))


def should_replan(flight_time: float, expected_time: float, tolerance: float) -> bool:
    """Paper section 5: raise the replan flag when the leg's actual time exceeds its expected time.

    Args:
        flight_time: actual time of the leg [s] (flight flown + task duration).
        expected_time: the route's expected time of the leg [s] (eq. 4 or override).
        tolerance: allowed overrun [s], >= 0 (see :func:`replan_tolerance`).

    Returns:
        True when ``flight_time > expected_time + tolerance``. A non-finite flight time (a leg
        that could not be measured) always asks for a replan; a non-finite expected time too.
    """
    if not (math.isfinite(flight_time) and math.isfinite(expected_time)):
        return True
    return float(flight_time) > float(expected_time) + max(0.0, float(tolerance))


def must_divert(remaining_time: float, fastest_time_to_target: float, margin: float) -> bool:
    """On-time termination first: go directly to the destination when there is no room left.

    Returns True when ``fastest_time_to_target + margin > remaining_time`` (the fastest way to the
    destination no longer fits the remaining time plus a safety margin), or when the target is
    unreachable (``inf``) or any input is NaN.
    """
    if not (math.isfinite(remaining_time) and not math.isnan(fastest_time_to_target)):
        return True
    return float(fastest_time_to_target) + max(0.0, float(margin)) > float(remaining_time)


def arrival_time(stamp: float, departure: float, now: float) -> float:
    """When the vehicle reached the leg goal [s]: the stamp of the odometry that showed it there,
    when that stamp lies within ``[departure, now]``; else ``now`` (no stamp, a stamp from
    another clock or in the future). The manager notices the odometry later than its stamp (at
    200x on two cores by 0-21 s of mission time), and that delay is not part of the leg's
    flight."""
    stamp, departure, now = float(stamp), float(departure), float(now)
    if math.isfinite(stamp) and math.isfinite(departure) and departure <= stamp <= now:
        return stamp
    return now


#: Default of mission_manager's ``start_tolerance`` [m] (see :func:`start_refusal`).
START_TOLERANCE = 1000.0


def start_offset(vehicle: Sequence[float] | None, graph, start_id: int) -> float | None:
    """Distance [m] of the vehicle's last known position from waypoint ``start_id``; None when no
    finite 3-D position is known."""
    if vehicle is None:
        return None
    p = np.asarray(vehicle, float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        return None
    return float(np.linalg.norm(graph.positions[graph.node_index(int(start_id))] - p))


def start_refusal(vehicle: Sequence[float] | None, graph, start_id: int,
                  tolerance: float) -> str | None:
    """Why a goal from waypoint ``start_id`` is refused, or None: the vehicle's last known
    position lies more than ``tolerance`` [m] from it (a route planned from a waypoint the vehicle
    is not at flies its first leg from elsewhere, against the wrong expected time); the reason
    names the waypoint nearest to the vehicle. No check with ``tolerance`` 0 or no position known."""
    d = start_offset(vehicle, graph, start_id) if tolerance > 0 else None
    if d is None or d <= float(tolerance):
        return None
    p = np.asarray(vehicle, float).reshape(-1)
    dist = np.linalg.norm(graph.positions - p, axis=1)
    k = int(np.argmin(dist))
    return (f"the vehicle is {d:.0f} m from start waypoint {start_id} (odometry at ({p[0]:.0f}, {p[1]:.0f}, "
            f"{p[2]:.0f})), more than start_tolerance {float(tolerance):.0f} m; the waypoint nearest to it "
            f"is {int(graph.node_ids[k])} ({float(dist[k]):.0f} m)")


def path_start(planned: Sequence[float], vehicle: Sequence[float] | None, radius: float) -> tuple[float, ...]:
    """Where a leg's path starts [m]: the vehicle's position when it is known and farther than
    ``radius`` from the planned start (it moved off the waypoint: a hold-guard retreat), else the
    planned start. A path from a waypoint the vehicle is not at would begin with an unchecked
    straight line to it."""
    a = tuple(float(v) for v in planned)
    if vehicle is None:
        return a
    p = tuple(float(v) for v in vehicle)
    if len(p) == len(a) and all(math.isfinite(v) for v in p) and math.dist(p, a) > float(radius):
        return p
    return a


def replan_is_for_leg(end: Sequence[float], leg_from: Sequence[float] | None, goal: Sequence[float],
                      near: float) -> bool:
    """Whether a path replanned during a leg, ending at ``end`` [m], belongs to the active leg
    from ``leg_from`` to ``goal``: it ends within ``near`` of the goal, or closer to the goal than
    to the leg's start (a path held short of a goal inside a keep-out). A late replan of the
    previous leg ends at that leg's goal, the active leg's start."""
    e = np.asarray(end, float)
    d_goal = float(np.linalg.norm(e - np.asarray(goal, float)))
    if d_goal <= float(near):
        return True
    return leg_from is not None and d_goal < float(np.linalg.norm(e - np.asarray(leg_from, float)))


def update_remaining(budget: float, t_start: float, now: float) -> float:
    """Remaining mission time [s] = budget - (now - t_start)."""
    return float(budget) - (float(now) - float(t_start))


def leg_actual_time(flight_time: float, task_duration: float) -> float:
    """Actual time of a leg [s] = flight time flown + task duration spent on the edge."""
    return float(flight_time) + float(task_duration)


def edges_to_exclude(visited_edges: Iterable[int], blocked_edges: Iterable[int] = ()) -> tuple[int, ...]:
    """Edges the next route may not use: the visited ones (paper section 5: "the passed edges get
    eliminated from the operation network") plus edges found blocked (no collision-free path).
    Sorted, unique."""
    return tuple(sorted({int(e) for e in visited_edges} | {int(e) for e in blocked_edges}))


def simple_route_exclusions(
    graph,
    visited_nodes: Iterable[int],
    visited_edges: Iterable[int],
    blocked_edges: Iterable[int] = (),
) -> tuple[int, ...]:
    """Edges a re-planned route may not use so that the whole mission route stays a simple path.

    The paper (section 5): "multiple appearance of the same node in a route makes it invalid
    because this implies wasting time repeating a task". Excluding only the flown edges lets a new
    route come back through a waypoint already visited (1-29-36-29-15...). Excluded here: every
    edge that *enters* an already visited waypoint (this includes the reverse of every flown edge
    and every edge back into the current waypoint), the flown edges themselves, and the blocked
    edges. Edges leaving the current waypoint stay usable.

    Args:
        graph: the ``WaypointGraph`` (``edge_ids``, ``edge_dst``, ``node_ids`` arrays).
        visited_nodes: waypoint ids visited so far (start and current included).
        visited_edges, blocked_edges: edge ids flown / found blocked.

    Returns:
        Sorted unique edge ids.
    """
    visited = {int(n) for n in visited_nodes}
    dst_ids = np.asarray(graph.node_ids)[np.asarray(graph.edge_dst, dtype=int)]
    entering = np.asarray(graph.edge_ids)[np.isin(dst_ids, list(visited))] if visited else []
    return tuple(sorted({int(e) for e in entering} | {int(e) for e in visited_edges}
                        | {int(e) for e in blocked_edges}))


def rest_of_route_time(leg_times: Sequence[float], next_leg_index: int) -> float:
    """Expected time [s] of the legs of a route from ``next_leg_index`` on."""
    return float(sum(float(t) for t in leg_times[next_leg_index:]))


def route_fits(route_time: float, remaining_time: float, margin: float = 0.0) -> bool:
    """True when a route of ``route_time`` [s] can be executed: ``route_time + margin <= remaining``.
    Never execute a route that does not fit (non-finite inputs never fit)."""
    if not (math.isfinite(route_time) and math.isfinite(remaining_time)):
        return False
    return float(route_time) + max(0.0, float(margin)) <= float(remaining_time) + 1e-9


def fastest_route_nodes(
    graph,
    start_id: int,
    target_id: int,
    speed: float,
    excluded_edges: Iterable[int] = (),
    overrides: Mapping[int, float] | None = None,
    transit_only: bool = True,
) -> tuple[float, list[int], list[int]]:
    """Fastest start-to-target route through ``graph`` (a :class:`WaypointGraph`), Dijkstra.

    Args:
        graph: the waypoint graph (``node_ids``, ``edge_ids``, ``edge_src``, ``edge_dst``,
            ``length``, ``duration`` arrays; node/edge index lookups).
        speed: vehicle speed [m/s].
        excluded_edges: edge ids that may not be used.
        overrides: {edge_id: measured time [s]} replacing the nominal time (flight + task).
            With ``transit_only`` the override's task share is removed (time - delta, >= d/v).
        transit_only: True -> edge time = d/v (go directly, tasks not counted: the divert case);
            False -> d/v + delta (eq. 4).

    Returns:
        ``(time [s], node ids, edge ids)``; ``(inf, [], [])`` when the target is unreachable,
        ``(0, [start], [])`` when start == target.
    """
    start_id, target_id = int(start_id), int(target_id)
    if not (graph.has_node(start_id) and graph.has_node(target_id)):
        return math.inf, [], []
    if start_id == target_id:
        return 0.0, [start_id], []
    excl = {int(e) for e in excluded_edges}
    times = graph.length / float(speed)
    if not transit_only:
        times = times + graph.duration
    times = np.array(times, dtype=float)
    for eid, t in (overrides or {}).items():
        if graph.has_edge(eid):
            k = graph.edge_index(eid)
            t = float(t)
            if transit_only:
                t = max(t - float(graph.duration[k]), float(graph.length[k]) / float(speed))
            times[k] = t
    n = graph.n_nodes
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for k in range(graph.n_edges):
        if int(graph.edge_ids[k]) in excl:
            continue
        adj[int(graph.edge_src[k])].append((int(graph.edge_dst[k]), k))
    s, g = graph.node_index(start_id), graph.node_index(target_id)
    dist = [math.inf] * n
    prev_edge = [-1] * n
    dist[s] = 0.0
    heap = [(0.0, s)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist[u]:
            continue
        if u == g:
            break
        for v, k in adj[u]:
            nd = d + times[k]
            if nd < dist[v] - 1e-12:
                dist[v] = nd
                prev_edge[v] = k
                heapq.heappush(heap, (nd, v))
    if not math.isfinite(dist[g]):
        return math.inf, [], []
    edges: list[int] = []
    nodes = [g]
    u = g
    while u != s:
        k = prev_edge[u]
        edges.append(k)
        u = int(graph.edge_src[k])
        nodes.append(u)
    nodes.reverse()
    edges.reverse()
    return float(dist[g]), [int(graph.node_ids[i]) for i in nodes], [int(graph.edge_ids[k]) for k in edges]


def route_cost(route_time: float, available_time: float, priorities: Sequence[float]) -> float:
    """Normalised route cost after the paper's eq. 17 (without the compute-time term):

    ``|T_route - T_available| / T_available + mean(1 / rho)`` over the route's tasks (rho > 0).
    Dimensionless, lower is better; comparable across calls like Table 2 A's "Route Cost".
    """
    if not (math.isfinite(available_time) and available_time > 0):
        return math.nan
    term = abs(float(route_time) - float(available_time)) / float(available_time)
    inv = [1.0 / float(p) for p in priorities if float(p) > 0]
    return term + (float(np.mean(inv)) if inv else 0.0)


#: appended where a route planner's ids do not fit this graph (the usual cause of unknown ids)
GRAPH_MISMATCH_HINT = " (route_planner on another graph_file than mission_manager?)"


def leg_times_problem(leg_times: Sequence[float], route_time: float, rel_tol: float = 1e-6) -> str | None:
    """Why a route's leg times cannot be flown on, or None: each finite and >= 0 s, and their sum
    the route's time (the on-time check adds the leg times; a negative one made an over-budget
    route fit, and Table 2 A then showed a route longer than the time left)."""
    times = [float(t) for t in leg_times]
    bad = next((i for i, t in enumerate(times) if not (math.isfinite(t) and t >= 0)), None)
    if bad is not None:
        return f"route leg time {bad + 1} is {times[bad]} s (not finite and >= 0)"
    total, rt = float(sum(times)), float(route_time)
    if not (math.isfinite(rt) and abs(total - rt) <= rel_tol * max(1.0, abs(total)) + 1e-6):
        return f"route time {rt} s is not the sum of its leg times ({total:.3f} s)"
    return None


def validate_route(
    graph,
    node_ids: Sequence[int],
    edge_ids: Sequence[int],
    start_id: int,
    target_id: int,
    excluded_edges: Iterable[int] = (),
) -> str | None:
    """Check a planner's route before executing it. Returns None when it is a simple path from
    ``start_id`` to ``target_id`` along existing, non-excluded edges; else the reason."""
    node_ids = [int(n) for n in node_ids]
    edge_ids = [int(e) for e in edge_ids]
    if not node_ids or node_ids[0] != int(start_id) or node_ids[-1] != int(target_id):
        return f"route {node_ids} does not go from {start_id} to {target_id}"
    if len(edge_ids) != len(node_ids) - 1:
        return f"route has {len(node_ids)} nodes but {len(edge_ids)} edges"
    if len(set(node_ids)) != len(node_ids) or len(set(edge_ids)) != len(edge_ids):
        return "route repeats a node or an edge"
    excl = {int(e) for e in excluded_edges}
    for i, eid in enumerate(edge_ids):
        if not graph.has_edge(eid):
            return f"route uses unknown edge {eid}{GRAPH_MISMATCH_HINT}"
        if eid in excl:
            return f"route uses excluded edge {eid}"
        k = graph.edge_index(eid)
        if int(graph.node_ids[graph.edge_src[k]]) != node_ids[i] or int(graph.node_ids[graph.edge_dst[k]]) != node_ids[i + 1]:
            return f"edge {eid} does not join {node_ids[i]} -> {node_ids[i + 1]}{GRAPH_MISMATCH_HINT}"
    return None


#: Relative difference between a planner's speed and the manager's beyond which they disagree.
SPEED_TOLERANCE = 0.02


def route_speed(graph, route, overridden: Iterable[int] = ()) -> float:
    """The speed [m/s] a planned route's leg times were priced at (eq. 4: leg time = edge length /
    v + the task's duration when the route does it): the median of length / transit over its
    legs of positive length and transit, but the ``overridden`` edges (the request gave their
    time: a measured one); NaN when no leg tells (or an edge is not the graph's)."""
    v, skip = [], {int(e) for e in overridden}
    for eid, t in zip(route.edge_ids, route.leg_times):
        if not graph.has_edge(int(eid)):
            return math.nan
        if int(eid) in skip:
            continue
        k = graph.edge_index(int(eid))
        transit = float(t) - (float(graph.duration[k]) if route.does_task(graph, int(eid)) else 0.0)
        if graph.length[k] > 0.0 and transit > 0.0 and math.isfinite(transit):
            v.append(float(graph.length[k]) / transit)
    return float(np.median(v)) if v else math.nan


def path_speed(points, times) -> float:
    """The speed [m/s] a planned path's pose stamps were made at (departure + arc length / v): the
    median over its segments that move and take time (a hold's poses do not move); NaN when none."""
    p, t = np.asarray(points, float), np.asarray(times, float)
    if len(p) < 2 or len(t) != len(p):
        return math.nan
    d, dt = np.linalg.norm(np.diff(p, axis=0), axis=1), np.diff(t)
    ok = (d > 1e-6) & (dt > 1e-9)
    return float(np.median(d[ok] / dt[ok])) if ok.any() else math.nan


def speed_disagreement(service: str, measured: float, speed: float, tol: float = SPEED_TOLERANCE) -> str | None:
    """What to tell the operator when the answers of ``service`` (``plan_route``, ``plan_path``)
    were made at ``measured`` m/s and the manager flies at ``speed`` m/s; None when they agree
    within ``tol`` (relative) or ``measured`` is unknown (NaN). Each node has its own ``speed``
    parameter: set differently, the legs' expected times, the way home and the passing times at
    which moving obstacles are avoided do not fit the vehicle."""
    if not math.isfinite(measured) or abs(measured / float(speed) - 1.0) <= tol:
        return None
    return (f"{service} answers at {measured:.2f} m/s but mission_manager's speed is {float(speed):.2f} m/s: the legs' "
            f"expected times, the way home and the passing times of moving obstacles do not fit; give route_planner, "
            f"path_planner, the vehicle (vehicle_sim) and mission_manager the same speed")
