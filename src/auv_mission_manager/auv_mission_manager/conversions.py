"""Messages <-> mission core dataclasses (pure functions; message types, no rclpy)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from auv_common.paths import set_headings
from auv_common.stamps import sec_to_time, time_to_sec
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path

from auv_interfaces.msg import MissionStatus, ReplanFlag, Route, Task

from .core.state_machine import MissionResultInfo, MissionStatusInfo, PathInfo, RaiseReplanFlag, RouteInfo

__all__ = ["time_to_sec", "sec_to_time", "route_info_from_msg", "route_msg", "path_info_from_msg", "path_msg", "empty_path_msg",
           "status_msg", "replan_flag_msg", "task_msgs", "point"]


def point(p: Sequence[float]) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def route_info_from_msg(route, planning_time: float = 0.0, solver: str = "", gap: float = math.nan) -> RouteInfo | None:
    """RouteInfo from an ``auv_interfaces/msg/Route`` (None when it has no nodes)."""
    nodes = tuple(int(n) for n in route.node_ids)
    if not nodes:
        return None
    return RouteInfo(node_ids=nodes, edge_ids=tuple(int(e) for e in route.edge_ids),
                     leg_times=tuple(float(t) for t in route.leg_times), route_time=float(route.route_time),
                     priority=float(route.priority), n_tasks=len(route.tasks), valid=bool(route.valid),
                     available_time=float(route.available_time), cpu_time=float(planning_time),
                     planner_route_id=int(route.route_id), solver=str(solver), gap=float(gap),
                     task_edge_ids=tuple(int(t.edge_id) for t in route.tasks))


def route_msg(info: RouteInfo, route_id: int, graph, stamp: TimeMsg, frame_id: str = "map") -> Route:
    """The ``auv_interfaces/msg/Route`` of a route the mission flies (``route_id``: the mission's
    route number, as Table 2 B counts routes): node positions from ``graph``, the tasks it does."""
    m = Route()
    m.header.stamp, m.header.frame_id = stamp, frame_id
    m.route_id = int(route_id)
    m.node_ids = [int(n) for n in info.node_ids]
    m.edge_ids = [int(e) for e in info.edge_ids]
    m.points = [point(graph.positions[graph.node_index(int(n))]) for n in info.node_ids]
    m.leg_times = [float(t) for t in info.leg_times]
    m.tasks = task_msgs(graph, [e for e in info.edge_ids if info.does_task(graph, int(e))])
    m.route_time, m.priority = float(info.route_time), float(info.priority)
    m.available_time, m.valid = float(info.available_time), bool(info.valid)
    return m


def path_info_from_msg(path: Path, violation: float = 0.0, valid: bool = True, cost: float = math.nan,
                       cpu_time: float = 0.0, min_clearance: float = math.inf,
                       flight_time: float | None = None, length: float | None = None,
                       goal_blocked: bool = False) -> PathInfo | None:
    """PathInfo from a ``nav_msgs/Path`` whose poses are stamped with passing times.
    None when the path is empty or has non-finite points."""
    if not path.poses:
        return None
    pts = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses], float)
    times = np.array([time_to_sec(p.header.stamp) for p in path.poses], float)
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(times))):
        return None
    seg = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1))) if len(pts) > 1 else 0.0
    ft = float(times[-1] - times[0]) if flight_time is None else float(flight_time)
    return PathInfo(points=pts, times=times, flight_time=ft, length=seg if length is None else float(length),
                    violation=float(violation), valid=bool(valid), cost=float(cost), cpu_time=float(cpu_time),
                    min_clearance=float(min_clearance), goal_blocked=bool(goal_blocked))


def path_msg(info: PathInfo, depart: float, frame_id: str = "map", stamp: TimeMsg | None = None) -> Path:
    """``nav_msgs/Path`` for the vehicle: the planned points, stamps shifted so the first point is
    at ``depart`` [s] (planning may have taken time since the request), each pose heading along
    the path (``auv_common.paths.set_headings``)."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp if stamp is not None else sec_to_time(depart)
    times = np.asarray(info.times, float)
    shift = float(depart) - float(times[0]) if times.size else 0.0
    for p, t in zip(np.asarray(info.points, float), times):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.header.stamp = sec_to_time(t + shift)
        ps.pose.position = point(p)
        ps.pose.orientation.w = 1.0
        msg.poses.append(ps)
    set_headings(msg.poses, info.points)
    return msg


def empty_path_msg(now: float, frame_id: str = "map") -> Path:
    """A path without poses: no path to follow, the vehicle holds where it is (a mission's end)."""
    msg = Path()
    msg.header.frame_id = frame_id
    msg.header.stamp = sec_to_time(now)
    return msg


def hold_path_msg(position: Sequence[float], now: float, frame_id: str = "map") -> Path:
    """A one-pose path at ``position``: the vehicle holds (stop command)."""
    msg = empty_path_msg(now, frame_id)
    ps = PoseStamped()
    ps.header = msg.header
    ps.pose.position = point(position)
    ps.pose.orientation.w = 1.0
    msg.poses.append(ps)
    return msg


def status_msg(st: MissionStatusInfo, stamp: TimeMsg, frame_id: str = "map") -> MissionStatus:
    m = MissionStatus()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.state = int(st.state)
    m.state_name = st.state_name
    m.current_node_id = int(st.current_node_id)
    m.next_node_id = int(st.next_node_id)
    m.budget = float(st.budget)
    m.elapsed_time = float(st.elapsed_time)
    m.remaining_time = float(st.remaining_time)
    m.route_calls, m.path_calls, m.replans = int(st.route_calls), int(st.path_calls), int(st.replans)
    m.tasks_done = int(st.tasks_done)
    m.priority_collected = float(st.priority_collected)
    m.route = [int(n) for n in st.route]
    m.visited = [int(n) for n in st.visited]
    m.message = st.message[:1000]
    return m


def replan_flag_msg(cmd: RaiseReplanFlag, stamp: TimeMsg, frame_id: str = "map") -> ReplanFlag:
    m = ReplanFlag()
    m.header.stamp = stamp
    m.header.frame_id = frame_id
    m.replan = True
    m.at_node_id = int(cmd.at_node_id)
    m.edge_id = int(cmd.edge_id)
    m.flight_time = float(cmd.flight_time) if math.isfinite(cmd.flight_time) else 0.0
    m.expected_time = float(cmd.expected_time)
    m.remaining_time = float(cmd.remaining_time)
    m.reason = cmd.reason[:1000]
    return m


def task_msgs(graph, edge_ids: Sequence[int]) -> list[Task]:
    out = []
    for eid in edge_ids:
        k = graph.edge_index(int(eid))
        out.append(Task(edge_id=int(eid), start_id=int(graph.node_ids[graph.edge_src[k]]),
                        end_id=int(graph.node_ids[graph.edge_dst[k]]), priority=float(graph.priority[k]),
                        duration=float(graph.duration[k])))
    return out


def result_info(result_msg) -> MissionResultInfo:
    """An ``ExecuteMission`` result as the core's :class:`MissionResultInfo` (the reverse of
    :func:`fill_result`; tasks by their edge ids)."""
    r = result_msg
    return MissionResultInfo(
        success=bool(r.success), reason=r.reason, final_route=tuple(int(n) for n in r.final_route),
        tasks_done=tuple(int(t.edge_id) for t in r.tasks_done), priority_collected=float(r.priority_collected),
        elapsed_time=float(r.elapsed_time), remaining_time=float(r.remaining_time), route_calls=int(r.route_calls),
        path_calls=int(r.path_calls), replans=int(r.replans), cut_short=tuple(int(n) for n in r.cut_short))


def fill_result(result_msg, res: MissionResultInfo, graph):
    result_msg.success = bool(res.success)
    result_msg.reason = res.reason
    result_msg.final_route = [int(n) for n in res.final_route]
    result_msg.cut_short = [int(n) for n in res.cut_short]
    result_msg.tasks_done = task_msgs(graph, res.tasks_done) if graph is not None else []
    result_msg.priority_collected = float(res.priority_collected)
    result_msg.elapsed_time = float(res.elapsed_time)
    rem = float(res.remaining_time)
    result_msg.remaining_time = rem if math.isfinite(rem) else 0.0
    result_msg.route_calls, result_msg.path_calls, result_msg.replans = (
        int(res.route_calls), int(res.path_calls), int(res.replans))
    return result_msg
