"""Messages <-> core dataclasses for the route planner (pure functions; no rclpy import).

* :func:`request_from_msg`: ``PlanRoute.Request`` -> :class:`RouteRequest` + per-request solver,
  time limit and seed, or a (status, message) error for what only the message can get wrong
  (override length mismatch, unknown solver, bad time limit / seed).
* :func:`route_to_msg`, :func:`fastest_to_msg`, :func:`fill_response`: results -> messages;
  :func:`result_from_response` back (``route_request --json`` prints what ``plan_route --json``
  does).
* :func:`graph_markers`, :func:`route_markers`: ``visualization_msgs/MarkerArray`` for RViz.
"""
from __future__ import annotations

import math
from collections import Counter

from auv_interfaces.msg import Route, Task
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from .core.graph import WaypointGraph
from .core.planner import SOLVERS, FastestRoute, RouteRequest, RouteResult, RouteStatus

__all__ = ["request_from_msg", "route_to_msg", "fastest_to_msg", "fill_response", "result_from_response",
           "graph_markers", "route_markers"]


#: [s] the largest time_limit a request may ask for, and the top of the node's time_limit and
#: auto_time_limit parameter ranges (a request of 1e300 s held the node's service until killed)
MAX_TIME_LIMIT = 3600.0


def request_from_msg(msg, speed: float):
    """(RouteRequest, solver or None, time_limit or None, seed or None, error or None).

    ``error`` is ``(RouteStatus, message)`` when the message itself is malformed; the rest of the
    validation (ids, budget) is :func:`plan_route`'s.
    """
    ov_ids = [int(e) for e in msg.override_edge_ids]
    ov_t = [float(t) for t in msg.override_edge_times]
    bad = None
    if len(ov_ids) != len(ov_t):
        bad = (RouteStatus.INVALID_REQUEST,
               f"override_edge_ids ({len(ov_ids)}) and override_edge_times ({len(ov_t)}) differ in length")
    elif len(set(ov_ids)) != len(ov_ids):
        dup = sorted(e for e, n in Counter(ov_ids).items() if n > 1)
        bad = (RouteStatus.INVALID_REQUEST, f"duplicate id(s) in override_edge_ids: {dup[:10]}")
    solver = str(msg.solver).strip()
    if bad is None and solver and solver not in SOLVERS:
        bad = (RouteStatus.INVALID_REQUEST, f"solver must be one of {SOLVERS} or empty, got {solver!r}")
    tl = float(msg.time_limit)
    if bad is None and not (math.isfinite(tl) and 0 <= tl <= MAX_TIME_LIMIT):
        bad = (RouteStatus.INVALID_REQUEST, f"time_limit must be in [0, {MAX_TIME_LIMIT:g}] s (0: the node's "
                                            f"time_limit parameter), got {tl}")
    seed = int(msg.seed)
    if bad is None and seed < -1:
        bad = (RouteStatus.INVALID_REQUEST, f"seed must be >= 0 or -1 (node parameter), got {seed}")
    req = RouteRequest(start=int(msg.start_id), target=int(msg.target_id),
                       available_time=float(msg.available_time), speed=speed,
                       excluded_edge_ids=tuple(int(e) for e in msg.excluded_edge_ids),
                       edge_time_overrides=dict(zip(ov_ids, ov_t)) if bad is None else {},
                       optional_tasks=bool(msg.optional_tasks))
    return (req, solver or None, tl if tl > 0 else None, seed if seed >= 0 else None, bad)


def _point(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _route_msg(node_ids, edge_ids, leg_times, task_edge_ids, graph: WaypointGraph, header: Header,
               available_time: float, route_time: float, valid: bool) -> Route:
    m = Route()
    m.header = header
    m.available_time = float(available_time)
    m.node_ids = [int(n) for n in node_ids]
    m.edge_ids = [int(e) for e in edge_ids]
    m.points = [_point(graph.positions[graph.node_index(n)]) for n in node_ids]
    m.leg_times = [float(t) for t in leg_times]
    for e in task_edge_ids:
        k = graph.edge_index(e)
        m.tasks.append(Task(edge_id=int(e), start_id=int(graph.node_ids[graph.edge_src[k]]),
                            end_id=int(graph.node_ids[graph.edge_dst[k]]),
                            priority=float(graph.priority[k]), duration=float(graph.duration[k])))
    m.route_time = float(route_time)
    m.priority = float(sum(t.priority for t in m.tasks))
    m.valid = bool(valid)
    return m


def route_to_msg(res: RouteResult, graph: WaypointGraph | None, route_id: int, header: Header) -> Route:
    """The ``auv_interfaces/Route`` of a result (empty, ``valid=false`` without a route). Its
    ``tasks`` are the tasks the route does (``res.task_edge_ids``)."""
    if not res.node_ids or graph is None:
        return Route(header=header, available_time=float(res.available_time))
    m = _route_msg(res.node_ids, res.edge_ids, res.leg_times, res.task_edge_ids, graph, header,
                   res.available_time, res.route_time, res.valid)
    m.route_id = int(route_id)
    return m


def fastest_to_msg(f: FastestRoute, graph: WaypointGraph | None, available_time: float,
                   header: Header) -> Route:
    """The fastest route as a ``Route`` (route_id 0; ``valid`` when it fits the budget)."""
    if not f.node_ids or graph is None:
        return Route(header=header, available_time=float(available_time))
    return _route_msg(f.node_ids, f.edge_ids, f.leg_times, f.task_edge_ids, graph, header,
                      available_time, f.time, f.time <= available_time)


def fill_response(resp, res: RouteResult, graph: WaypointGraph | None, route_id: int, header: Header):
    """Fill a ``PlanRoute.Response`` from a result. Returns the response."""
    resp.error_code = int(res.status)
    resp.error_msg = str(res.message)
    resp.route = route_to_msg(res, graph, route_id, header)
    resp.fastest_route = fastest_to_msg(res.fastest, graph, res.available_time, header)
    resp.solver_used = str(res.solver)
    resp.planning_time = float(res.planning_time)
    resp.upper_bound = float(res.upper_bound)
    resp.optimality_gap = float(res.gap)
    resp.convergence = [float(h) for h in res.history]
    return resp


def result_from_response(resp) -> RouteResult:
    """The :class:`RouteResult` of a ``PlanRoute.Response`` (the inverse of :func:`fill_response`,
    but for the objective's ``cost``, which the message does not carry: NaN). An error code
    outside :class:`RouteStatus` reads as INTERNAL_ERROR with the code in the message."""
    try:
        status = RouteStatus(int(resp.error_code))
        message = str(resp.error_msg)
    except ValueError:
        status, message = RouteStatus.INTERNAL_ERROR, f"unknown error code {resp.error_code}: {resp.error_msg}"
    r, f = resp.route, resp.fastest_route
    history = tuple(float(h) for h in resp.convergence)
    return RouteResult(
        status=status, message=message, node_ids=tuple(int(n) for n in r.node_ids),
        edge_ids=tuple(int(e) for e in r.edge_ids), leg_times=tuple(float(t) for t in r.leg_times),
        route_time=float(r.route_time), priority=float(r.priority), tasks=len(r.tasks),
        task_edge_ids=tuple(int(t.edge_id) for t in r.tasks), valid=bool(r.valid),
        available_time=float(r.available_time), solver=str(resp.solver_used),
        planning_time=float(resp.planning_time), upper_bound=float(resp.upper_bound),
        gap=float(resp.optimality_gap),
        fastest=FastestRoute(node_ids=tuple(int(n) for n in f.node_ids), edge_ids=tuple(int(e) for e in f.edge_ids),
                             time=float(f.route_time) if f.node_ids else math.inf,
                             leg_times=tuple(float(t) for t in f.leg_times),
                             task_edge_ids=tuple(int(t.edge_id) for t in f.tasks)),
        iterations=max(len(history) - 1, 0), history=history)


def _color(r, g, b, a=1.0) -> ColorRGBA:
    return ColorRGBA(r=float(r), g=float(g), b=float(b), a=float(a))


def graph_markers(graph: WaypointGraph, header: Header, node_scale: float = 150.0,
                  edge_width: float = 15.0) -> MarkerArray:
    """Nodes (sphere list), edges (line list; task edges orange, others grey) and node id labels."""
    arr = MarkerArray()
    clear = Marker(header=header, action=Marker.DELETEALL)
    arr.markers.append(clear)
    nodes = Marker(header=header, ns="graph_nodes", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
    nodes.scale.x = nodes.scale.y = nodes.scale.z = float(node_scale)
    nodes.color = _color(0.2, 0.6, 1.0)
    nodes.pose.orientation.w = 1.0
    nodes.points = [_point(p) for p in graph.positions]
    arr.markers.append(nodes)
    for ns, mask, col in (("graph_task_edges", graph.has_task, _color(1.0, 0.6, 0.1, 0.35)),
                          ("graph_edges", ~graph.has_task, _color(0.6, 0.6, 0.6, 0.35))):
        m = Marker(header=header, ns=ns, id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        m.scale.x = float(edge_width)
        m.color = col
        m.pose.orientation.w = 1.0
        for k in range(graph.n_edges):
            if mask[k]:
                m.points.append(_point(graph.positions[graph.edge_src[k]]))
                m.points.append(_point(graph.positions[graph.edge_dst[k]]))
        arr.markers.append(m)
    for i, nid in enumerate(graph.node_ids.tolist()):
        t = Marker(header=header, ns="graph_labels", id=int(i), type=Marker.TEXT_VIEW_FACING,
                   action=Marker.ADD, text=str(nid))
        t.pose.position = _point(graph.positions[i] + [0.0, 0.0, -2.0 * node_scale])
        t.pose.orientation.w = 1.0
        t.scale.z = float(2.0 * node_scale)
        t.color = _color(1.0, 1.0, 1.0)
        arr.markers.append(t)
    return arr


def route_markers(route: Route, header: Header, width: float = 60.0) -> MarkerArray:
    """The route as a line strip (green when valid, red otherwise) and its waypoints."""
    arr = MarkerArray()
    arr.markers.append(Marker(header=header, action=Marker.DELETEALL))
    if not route.node_ids:
        return arr
    line = Marker(header=header, ns="route", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    line.scale.x = float(width)
    line.color = _color(0.1, 0.9, 0.2) if route.valid else _color(0.9, 0.1, 0.1)
    line.pose.orientation.w = 1.0
    line.points = list(route.points)
    line.lifetime = Duration(sec=0, nanosec=0)
    arr.markers.append(line)
    wp = Marker(header=header, ns="route_waypoints", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
    wp.scale.x = wp.scale.y = wp.scale.z = float(3.0 * width)
    wp.color = line.color
    wp.pose.orientation.w = 1.0
    wp.points = list(route.points)
    arr.markers.append(wp)
    return arr
