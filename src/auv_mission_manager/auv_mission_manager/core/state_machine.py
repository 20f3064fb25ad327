"""Event-driven mission state machine (paper section 5, Fig. 5 and 7). Pure: no rclpy, no clock.

The machine consumes :class:`Event` objects (each carrying the mission clock ``now`` [s]) and
returns lists of :class:`Command` objects that a *driver* executes: the ROS node
(``mission_manager_node``) asynchronously, the offline mission (``core.offline``) synchronously
against the planner and simulator cores. Both drivers use this one class, so they share every
decision.

States (values equal ``auv_interfaces/msg/MissionStatus`` ``STATE_*``)::

    IDLE --Goal--> PLANNING_ROUTE --RouteAnswer ok--> PLANNING_PATH --PathAnswer ok--> FOLLOWING
    FOLLOWING --LegArrived [task]--> FOLLOWING (PerformTask) --TaskCompleted--> (waypoint decision)
    waypoint decision:
        at destination                         -> DONE
        leg overran (should_replan)            -> REPLANNING (RaiseReplanFlag + RequestRoute)
        rest of route no longer fits           -> REPLANNING (RaiseReplanFlag + RequestRoute)
        otherwise                              -> PLANNING_PATH (next leg)
    whenever a new route is needed: fastest way unreachable / over remaining -> FAILED;
        must_divert (no room for tasks)        -> direct route (fastest; tasks only if they fit), no planner call
    REPLANNING --RouteAnswer ok--> PLANNING_PATH
    RouteAnswer error / timeout / infeasible / over remaining -> direct route (or FAILED)
    PathAnswer error or no collision-free path (after retries) -> edge blocked -> new route
    Tick: remaining < 0 or a leg far over its expected time -> FAILED (StopVehicle)
    Cancel (any active state) -> ABORTED (StopVehicle)
    terminal states DONE / FAILED / ABORTED accept a new Goal (the machine is reset).

Answers carry the ``request_id`` of the command they answer; stale answers (a timed-out request
answered late, a replanned path of a leg already done) are ignored and counted in ``dropped``.

Time accounting: see :mod:`auv_mission_manager.core.decisions`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Sequence

import numpy as np

from . import decisions as dec
from .log import MissionLog, PathCallRow, RouteCallRow

__all__ = [
    "State", "MissionConfig", "RouteInfo", "PathInfo", "MissionStatusInfo", "MissionResultInfo", "COUNTERS",
    "Event", "GoalReceived", "RouteAnswer", "PathAnswer", "LegArrived", "TaskCompleted",
    "MidLegReplan", "Evade", "VehicleStopped", "BudgetChanged", "Tick", "Cancel",
    "Command", "RequestRoute", "RequestPath", "AnnounceRoute", "FlyPath", "PerformTask", "RaiseReplanFlag",
    "StopVehicle", "Finish", "MissionStateMachine", "ERR_TIMEOUT", "ERR_UNKNOWN_IDS", "ERR_UNREACHABLE", "ERR_NO_FEASIBLE_ROUTE",
    "ERR_NO_COLLISION_FREE_PATH",
]

ERR_TIMEOUT = -1                   # driver-side: no answer within timeout after all retries
ERR_UNKNOWN_IDS = (2, 3)           # PlanRoute.srv UNKNOWN_NODE, UNKNOWN_EDGE: ids of this graph it has not
ERR_UNREACHABLE = 4                # PlanRoute.srv UNREACHABLE
ERR_NO_FEASIBLE_ROUTE = 5          # PlanRoute.srv NO_FEASIBLE_ROUTE
ERR_NO_COLLISION_FREE_PATH = 2     # PlanPath.srv NO_COLLISION_FREE_PATH
RETURN_RADIUS = 10.0               # [m] a retreat during the destination's task ending farther away is flown back
RETURN_FLOOR = 5.0                 # [s] a return to the destination still under way with less left (or with
                                   # less than 2 tick intervals) ends there


class State(IntEnum):
    """Mission states; values equal ``MissionStatus.STATE_*``."""

    IDLE = 0
    PLANNING_ROUTE = 1
    PLANNING_PATH = 2
    FOLLOWING = 3
    REPLANNING = 4
    DONE = 5
    FAILED = 6
    ABORTED = 7


TERMINAL = (State.DONE, State.FAILED, State.ABORTED)


@dataclass(frozen=True)
class MissionConfig:
    """Decision parameters of the mission manager.

    Attributes:
        speed: vehicle speed v [m/s] (eq. 4), > 0.
        replan_rel_tol: relative leg overrun tolerated before the replan flag [-], >= 0.
        replan_abs_tol: absolute leg overrun tolerated before the replan flag [s], >= 0.
        divert_margin: on-time termination margin [s], >= 0: divert when
            fastest-to-destination + margin > remaining (when a new route is needed).
        route_reserve: time withheld from the route planner's budget [s], >= 0
            (covers planning waits and small overruns; available = remaining - reserve).
        route_reserve_fraction: fraction of the remaining time also withheld [-], in [0, 0.5]
            (slack for obstacle detours; it shrinks as the mission nears its end).
        path_retries: extra plan_path attempts for a leg after an error / no collision-free path.
        max_path_failures: consecutive legs without a usable path before the mission fails.
        leg_timeout_factor: a leg fails when it lasts longer than factor * expected +
            leg_timeout_abs [s] (vehicle stuck), > 1.
        leg_timeout_abs: see above [s], >= 0.
        override_reverse_edges: also send the measured time of a flown corridor as an override
            for the reverse edge (j -> i) in the next route request.
        accept_violation: on the last attempt for a leg, a path the planner marks not collision
            free is still flown when its violation is at most this [m] (typically the vehicle
            waits at a waypoint just inside a predicted keep-out - radius + k-sigma margin - and
            the least-violation path is the way out); 0 = only collision-free paths.
        escape_violation: after ``max_path_failures`` consecutive legs without a usable path, the
            least-violation path of the last leg is flown when its violation is at most this [m]
            (an escape, noted in the trace); otherwise the mission fails with the reason.
        reserve_prior_time: weight [s] of ``route_reserve_fraction`` as the prior of the overrun
            ratio: the detour slack withheld from a route request is
            ``(reserve_prior_time * route_reserve_fraction + sum of leg overruns) /
            (reserve_prior_time + sum of expected times of the flown legs)`` x remaining, i.e. it
            follows the overruns measured in this mission; 0 = the overrun ratio alone. >= 0.
        reclaim_slack: at a waypoint, when the current route leaves more than this [s] unused
            beyond the planning reserve compared with when it was planned (legs faster than
            expected, the reserve shrinking toward the end), the route planner is asked again with
            the remaining time (no replan flag); 0 = never. >= 0.
        fill_slack: end-of-budget fill (paper section 5: the route planner is called again from
            the current waypoint with the remaining time): at a waypoint, when the rest of the
            current route leaves more than this [s] of the remaining time unused (``remaining -
            rest (with its path waits) - route_reserve - route wait``), the route planner is asked once from that
            waypoint with ``available = remaining - route_reserve - waits - f x rest`` (f = the
            measured overrun ratio, applied only to what is left to fly, not to the whole
            remaining time); the answer replaces the route only when it collects MORE priority
            than the rest of the current route. 0 = never. >= 0.
        blocked_hold_time, blocked_holds: when ``max_path_failures`` legs in a row out of the
            current waypoint have no usable path (typically a moving obstacle's keep-out covers
            the waypoint) and no escape applies, the vehicle holds at the waypoint for
            ``blocked_hold_time`` [s] (a ``PerformTask`` without a task: the drivers wait on the
            mission clock), the edges blocked at this waypoint are released and a new route is
            requested from it; at most ``blocked_holds`` holds per waypoint, and only while the
            fastest way home + the hold + ``divert_margin`` fits the remaining time; then the
            mission fails with the reason as before. ``blocked_holds`` = 0: fail at once.
        optional_tasks: ask the route planner for routes that may fly an edge without doing its
            task (``PlanRoute.optional_tasks``); False (default): the paper's model, every edge
            flown carries its task. Either way the vehicle does the tasks the route does
            (``Route.tasks``), each only when it still fits on arrival. Measured offline on seeds
            1-40 as not better than the paper's model (README of the package), so off.
        skip_blocked_goals: a leg goal (not the destination) that an obstacle's estimated body
            covers at the arrival, with no hold short of it (the path planner's ``hold_short_wait``;
            ``PathInfo.goal_blocked``): the paths of the leg stand off short
            of it (``RequestPath.stand_off``); a first plan that does is unusable (the edge is
            blocked); when the vehicle, stopped at the stand-off, still finds it blocked, it waits
            (``blocked_goal_wait``) and else the leg ends where the vehicle is with its task
            skipped (the edge counts as flown, its priority not collected; the next leg starts
            from the vehicle). False: the least-violation path into the keep-out is flown and the
            task done inside it, as before session 20.
        blocked_goal_wait: before skipping a blocked goal's task, the vehicle holds at the stop
            position for ``blocked_hold_time`` at a time and asks again, up to this much [s] per
            leg and only while the hold, the straight way on to the goal, its task and the
            fastest way home from there + ``divert_margin`` fit the remaining time; 0 = skip at
            once. >= 0.
        stand_off_destination: the destination covered so (``PathInfo.goal_blocked``): its paths
            stand off too, and the first plan that does is flown (no other way ends the mission
            there); stopped short of it, the vehicle holds ``blocked_hold_time`` at a time (less
            when less is left) and asks again while the hold, the straight way in,
            ``divert_margin`` and one more ``blocked_hold_time`` (to spare for the way in's
            detour) fit the remaining time, with no ``blocked_goal_wait`` cap; then it flies in
            on the least-violation path, as with the option off (a stated failure, where it
            holds, only when not even the straight way in and ``divert_margin`` fit). False: the
            least-violation path into the keep-out is flown at once (offline seed 23 flew 36
            steps inside a moving track over the destination; session 39).
        midleg_divert: on-time termination during a leg: when a replanned path of the active leg
            (a mid-leg replan, a path from where the vehicle stopped) leaves no time for the way
            home from the leg goal (as the waypoint checks count it: the fastest way scaled by the
            measured transit overrun, + ``divert_margin``), and the direct route home from where
            the vehicle is is shorter than the way through the goal by more than
            ``divert_margin``, the leg ends there (its task skipped) and the vehicle goes directly
            home from there. False: the leg goes on to its goal (before session 21).
        path_outage_limit: while ``plan_path`` goes unanswered before a leg (the path planner
            down), the vehicle holds at the waypoint and asks again for at most this much mission
            time [s], counted from the first unanswered request; then the mission fails with the
            reason (a vehicle held for hours by a dead planner helps nobody). 0 = hold until the
            destination no longer fits the remaining time. >= 0. The same for the path from where
            the vehicle stopped short mid-leg (a stop recovery): it holds there, asked again at
            each stop report.
    """

    speed: float = 3.0
    replan_rel_tol: float = 0.01
    replan_abs_tol: float = 5.0
    divert_margin: float = 30.0
    route_reserve: float = 0.0
    route_reserve_fraction: float = 0.0
    path_retries: int = 1
    max_path_failures: int = 3
    leg_timeout_factor: float = 3.0
    leg_timeout_abs: float = 600.0
    override_reverse_edges: bool = True
    accept_violation: float = 15.0
    escape_violation: float = 60.0
    reserve_prior_time: float = 3600.0
    reclaim_slack: float = 0.0
    fill_slack: float = 0.0
    blocked_hold_time: float = 60.0
    blocked_holds: int = 10
    optional_tasks: bool = False
    skip_blocked_goals: bool = True
    blocked_goal_wait: float = 300.0
    stand_off_destination: bool = True
    midleg_divert: bool = True
    path_outage_limit: float = 600.0

    def __post_init__(self) -> None:
        for name in ("speed",):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"MissionConfig.{name} must be finite and > 0, got {v}")
        for name in ("replan_rel_tol", "replan_abs_tol", "divert_margin", "route_reserve",
                     "leg_timeout_abs", "accept_violation", "escape_violation", "reserve_prior_time",
                     "reclaim_slack", "fill_slack", "blocked_hold_time", "blocked_goal_wait", "path_outage_limit"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"MissionConfig.{name} must be finite and >= 0, got {v}")
        if not (0.0 <= self.route_reserve_fraction <= 0.5):
            raise ValueError(f"MissionConfig.route_reserve_fraction must be in [0, 0.5], got {self.route_reserve_fraction}")
        if not (math.isfinite(self.leg_timeout_factor) and self.leg_timeout_factor > 1):
            raise ValueError(f"MissionConfig.leg_timeout_factor must be > 1, got {self.leg_timeout_factor}")
        if self.path_retries < 0:
            raise ValueError(f"MissionConfig.path_retries must be >= 0, got {self.path_retries}")
        if self.blocked_holds < 0:
            raise ValueError(f"MissionConfig.blocked_holds must be >= 0, got {self.blocked_holds}")
        if self.max_path_failures < 1:
            raise ValueError(f"MissionConfig.max_path_failures must be >= 1, got {self.max_path_failures}")


# ------------------------------------------------------------------------------------ payloads
def _number(v) -> float:
    """``v`` as a float, NaN when it is not a number (a malformed event's payload is dropped, not
    an internal error that ends the mission)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _position(v) -> tuple[float, float, float] | None:
    """``v`` as 3 finite floats, or None."""
    try:
        pos = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        return None
    return pos if len(pos) == 3 and all(math.isfinite(x) for x in pos) else None


def _points(path) -> np.ndarray | None:
    """A path's points as an (N >= 1, 3) array, or None when it has none or another shape."""
    pts = np.asarray(path.points, float)
    return pts if pts.ndim == 2 and len(pts) and pts.shape[1] == 3 else None


@dataclass(frozen=True, eq=False)
class RouteInfo:
    """A planned route as the machine needs it (from PlanRoute or the route planner core).

    ``leg_times`` [s] per edge (eq. 4 or override); ``route_time`` their sum [s];
    ``priority`` total task priority; ``cpu_time`` planning time [s]; ``task_edge_ids`` the edges
    whose task the route does (``None``: every task edge on it; with optional tasks the planner
    may fly an edge without its task, and that leg's time is then its transit)."""

    node_ids: tuple[int, ...]
    edge_ids: tuple[int, ...]
    leg_times: tuple[float, ...]
    route_time: float
    priority: float = 0.0
    n_tasks: int = 0
    valid: bool = True
    available_time: float = math.nan
    cpu_time: float = 0.0
    planner_route_id: int = 0
    solver: str = ""
    gap: float = math.nan
    task_edge_ids: tuple[int, ...] | None = None

    def does_task(self, graph, edge_id: int) -> bool:
        """The route does the task of its edge ``edge_id`` (``graph``: the mission's graph)."""
        k = graph.edge_index(edge_id)
        return bool(graph.has_task[k]) and (self.task_edge_ids is None or edge_id in self.task_edge_ids)


@dataclass(frozen=True, eq=False)
class PathInfo:
    """A planned local path: ``points`` (N, 3) [m], ``times`` (N,) absolute passing times [s]."""

    points: np.ndarray
    times: np.ndarray
    flight_time: float
    length: float
    violation: float = 0.0
    valid: bool = True
    cost: float = math.nan
    cpu_time: float = 0.0
    min_clearance: float = math.inf
    history: Any = None          # planner convergence history (offline plots), optional
    goal_blocked: bool = False   # an obstacle covers the goal at the arrival, no hold short of it


# ------------------------------------------------------------------------------------ events
@dataclass(frozen=True, eq=False)
class Event:
    now: float                    # mission clock [s] (ROS time in seconds / sim time)


@dataclass(frozen=True, eq=False)
class GoalReceived(Event):
    start_id: int
    target_id: int
    budget: float
    abort: str = ""     # non-empty: the driver cannot start the mission (why); it ends ABORTED, no call made


@dataclass(frozen=True, eq=False)
class RouteAnswer(Event):
    request_id: int
    error_code: int               # 0 success, PlanRoute.srv codes, ERR_TIMEOUT
    message: str = ""
    route: RouteInfo | None = None
    cpu_time: float = 0.0


@dataclass(frozen=True, eq=False)
class PathAnswer(Event):
    request_id: int
    error_code: int               # 0 success, PlanPath.srv codes, ERR_TIMEOUT
    message: str = ""
    path: PathInfo | None = None


@dataclass(frozen=True, eq=False)
class LegArrived(Event):
    """The vehicle is within the arrival radius of the leg goal. ``flight_time`` [s] measured
    (NaN: the machine uses now - departure). ``now`` may be the (earlier) instant the vehicle
    was there, e.g. its odometry stamp, when the driver notices it later: the leg's task starts
    then (the machine's own clock still never runs backwards)."""

    flight_time: float = math.nan


@dataclass(frozen=True, eq=False)
class TaskCompleted(Event):
    pass


@dataclass(frozen=True, eq=False)
class MidLegReplan(Event):
    """The path planner replanned the rest of the active leg (new/moved obstacle)."""

    path: PathInfo = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class Evade(Event):
    """The vehicle holds still (a task, a blocked hold, stopped short) and a predicted keep-out
    comes over it: the path planner's hold guard sends a checked straight retreat
    (``auv_path_planner.core.retreat``). Flown in FOLLOWING only; the leg, its task clock and
    departure keep running, and the next path starts where the vehicle is."""

    path: PathInfo = None  # type: ignore[assignment]
    reason: str = ""


@dataclass(frozen=True, eq=False)
class VehicleStopped(Event):
    """The vehicle stopped short of the active leg goal (it started on its path, then held for
    the driver's stop time farther than the arrival radius from the goal). ``position`` [m]."""

    position: tuple[float, float, float] = (math.nan, math.nan, math.nan)


@dataclass(frozen=True, eq=False)
class BudgetChanged(Event):
    budget: float = math.nan      # new total mission budget [s]


@dataclass(frozen=True, eq=False)
class Tick(Event):
    pass


@dataclass(frozen=True, eq=False)
class Cancel(Event):
    reason: str = "cancelled"


# ------------------------------------------------------------------------------------ commands
@dataclass(frozen=True, eq=False)
class Command:
    pass


@dataclass(frozen=True, eq=False)
class RequestRoute(Command):
    request_id: int
    call_no: int
    start_id: int
    target_id: int
    available_time: float
    excluded_edge_ids: tuple[int, ...]
    override_edge_ids: tuple[int, ...]
    override_edge_times: tuple[float, ...]
    reason: str
    optional_tasks: bool = False


@dataclass(frozen=True, eq=False)
class RequestPath(Command):
    request_id: int
    route_no: int
    call_no: int
    edge_id: int
    start_id: int
    end_id: int
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    departure_time: float
    expected_time: float
    attempt: int
    stand_off: bool = False       # stop short of a goal that stays inside a keep-out (skip_blocked_goals)


@dataclass(frozen=True, eq=False)
class AnnounceRoute(Command):
    """The route the mission now flies (a planner route it adopted, or a direct route home):
    the ROS driver publishes it on ``route`` (sonar_sim places its obstacles on those legs), the
    offline driver places the legs' obstacles the same way. A route answer the machine does not
    adopt (a reclaim that did not help, a rejected answer) is never announced."""
    route: RouteInfo
    route_id: int


@dataclass(frozen=True, eq=False)
class FlyPath(Command):
    edge_id: int
    start_id: int
    end_id: int
    goal: tuple[float, float, float]
    path: PathInfo
    midleg: bool = False


@dataclass(frozen=True, eq=False)
class PerformTask(Command):
    edge_id: int
    duration: float               # [s]
    until: float                  # mission time when the task is done [s]


@dataclass(frozen=True, eq=False)
class RaiseReplanFlag(Command):
    at_node_id: int
    edge_id: int
    flight_time: float
    expected_time: float
    remaining_time: float
    reason: str


@dataclass(frozen=True, eq=False)
class StopVehicle(Command):
    reason: str


@dataclass(frozen=True, eq=False)
class Finish(Command):
    success: bool
    reason: str


@dataclass(frozen=True)
class MissionStatusInfo:
    """Mirror of ``MissionStatus.msg``."""

    state: State
    state_name: str
    current_node_id: int
    next_node_id: int
    budget: float
    elapsed_time: float
    remaining_time: float
    route_calls: int
    path_calls: int
    replans: int
    tasks_done: int
    priority_collected: float
    route: tuple[int, ...]
    visited: tuple[int, ...]
    message: str


@dataclass(frozen=True)
class MissionResultInfo:
    """Mirror of the ExecuteMission result."""

    success: bool
    reason: str
    final_route: tuple[int, ...]
    tasks_done: tuple[int, ...]          # edge ids of completed tasks
    priority_collected: float
    elapsed_time: float
    remaining_time: float
    route_calls: int
    path_calls: int
    replans: int
    cut_short: tuple[int, ...] = ()      # final_route goals whose leg ended before reaching them

    def summary(self) -> dict:
        """The result as the flat dict of a mission summary (both modes; JSON-ready)."""
        return {"success": bool(self.success), "reason": self.reason, "final_route": [int(n) for n in self.final_route],
                "cut_short": [int(n) for n in self.cut_short], "tasks_done": [int(e) for e in self.tasks_done],
                "n_tasks": len(self.tasks_done), "priority": float(self.priority_collected),
                "elapsed_time": float(self.elapsed_time), "remaining_time": float(self.remaining_time),
                "route_calls": int(self.route_calls), "path_calls": int(self.path_calls), "replans": int(self.replans)}


#: the machine's event counters a mission's summary and report carry (``MissionStateMachine.counters``)
COUNTERS = ("evasions", "goal_skips", "time_skips", "midleg_diverts", "returns")


# ------------------------------------------------------------------------------------ machine
class MissionStateMachine:
    """The mission logic. ``handle(event) -> list[Command]``; never raises on a bad event
    (it is dropped and counted in ``dropped``).

    Args:
        graph: the mission's ``WaypointGraph`` (auv_route_planner.core.graph), used for node
            positions, task data and the on-time-termination decisions (fastest way home).
        config: decision parameters.
    """

    def __init__(self, graph, config: MissionConfig | None = None) -> None:
        self.graph = graph
        self.config = config or MissionConfig()
        self._req = 0        # request ids: never reset, so a late answer to an earlier mission's request is stale
        self._reset()
        self.state = State.IDLE

    # ------------------------------------------------------------------ bookkeeping
    def _reset(self) -> None:
        self.state = State.IDLE
        self.start_id = 0
        self.target_id = 0
        self.budget = math.nan
        self.t0 = 0.0
        self.now = 0.0
        self.current = 0
        self.visited_nodes: list[int] = []
        self.cut_short: list[int] = []           # leg goals not reached (the leg ended short)
        self.visited_edges: list[int] = []
        self.blocked_edges: list[int] = []
        self.tasks_done: list[int] = []
        self.priority = 0.0
        self.measured: dict[int, float] = {}        # edge id -> actual leg time [s]
        self.route: RouteInfo | None = None
        self.route_no = 0
        self.leg = 0
        self.diverting = False
        self.path_call_no = 0
        self.route_calls = 0
        self.path_calls = 0
        self.replans = 0
        self._pending_id = -1
        self._pending_route_req: RequestRoute | None = None
        self._attempt = 0
        self._path_failures = 0
        self._departure = math.nan
        self._arrival = math.nan
        self._flight = math.nan
        self._in_task = False
        self._task_performed = False
        self._t_request = 0.0
        self._path_delays: list[float] = []
        self._route_rejections = 0
        self._route_delays: list[float] = []
        self._leg_row: PathCallRow | None = None
        self._recovering = False
        self._stop_pos: tuple[float, float, float] | None = None
        self.recoveries = 0
        self.evasions = 0                # hold-guard retreats flown (Evade)
        self._overrun_sum = 0.0          # sum of max(actual - expected, 0) over flown legs [s]
        self._expected_sum = 0.0         # sum of expected times of the flown legs [s]
        self._flight_over_sum = 0.0      # sum of max(flight - expected transit, 0) over flown legs [s]
        self._transit_sum = 0.0          # sum of expected transit times (expected - task) [s]
        self._off_note = ""              # why no return flew the vehicle back
        self._off_at: tuple[float, float, float] | None = None   # where a retreat during the destination's task ends
        self._returning = False          # flying back to the destination after its task (a retreat)
        self._return_task = 0.0          # the destination's task time [s] (the return comes after it)
        self._return_since = math.nan    # mission time the return began
        self._back = 0.0                 # [s] flown back: in the leg's flight, not in its measured time
        self._last_tick = math.nan       # mission time of the last Tick
        self.returns = 0                 # returns to the destination flown to it
        self._route_slack = math.nan     # unused time [s] of the current route when it was accepted
        self.reclaims = 0
        self.route_outages = 0           # route calls that timed out / failed while a route was kept
        self.path_outages = 0            # plan_path calls unanswered (path planner down): vehicle held
        self._outage_since = math.nan    # mission time of the first of the unanswered plan_path calls
        self._reclaiming = False         # the pending route call is a reclaim (keep the route on failure)
        self._filling = False            # the pending reclaim is an end-of-budget fill (needs more priority)
        self._fill_tried: set[int] = set()   # waypoints a fill call was made from
        self.fills = 0                   # fill calls made
        self.fills_used = 0              # fill answers that replaced the route
        self._blocked_here: list[int] = []   # edges blocked at the current waypoint since arriving
        self._holds_here = 0             # blocked holds at the current waypoint
        self._holding = False            # the pending PerformTask is a blocked hold (no task)
        self._goal_hold = False          # the pending PerformTask is a hold in front of a blocked leg goal
        self._goal_waited = 0.0          # time held in front of the active leg's blocked goal [s]
        self._flying_in = False          # the holds at the destination's stand-off are over: no stand-off
        self._hold_start = math.nan
        self.waypoint_holds = 0          # blocked holds in the mission
        self.goal_skips = 0              # legs ended short of a blocked goal, task skipped
        self.time_skips = 0              # tasks skipped on arrival: the way home would not have fitted
        self.midleg_diverts = 0          # legs ended on the way for a direct route home (midleg_divert)
        self._leg_start: tuple[float, float, float] | None = None   # the leg starts off its waypoint (there)
        self._short_of: tuple[int, tuple[float, float, float]] | None = None   # (goal, where) of a leg ended short
        self.reason = ""
        self.message = ""
        self.success = False
        self.dropped = 0
        self.trace: list[str] = []
        self.log = MissionLog()

    @property
    def remaining(self) -> float:
        """Remaining mission time [s] at the last event."""
        if not math.isfinite(self.budget):
            return math.nan
        return dec.update_remaining(self.budget, self.t0, self.now)

    @property
    def path_delay(self) -> float:
        """Median mission time [s] of the recent plan_path calls (0 offline: planning is free)."""
        return float(np.median(self._path_delays)) if self._path_delays else 0.0

    @property
    def route_delay(self) -> float:
        """Median mission time [s] of the recent plan_route calls (0 offline)."""
        return float(np.median(self._route_delays)) if self._route_delays else 0.0

    def planning_reserve(self) -> float:
        """Time [s] withheld from a route request: ``route_reserve`` +
        ``route_reserve_fraction`` x remaining (slack for detours, shrinking toward the end of
        the mission) + the planning waits: median route-call delay + median path-call delay for
        every leg of the last route, capped at a quarter of the remaining time (planning happens
        on the mission clock in the ROS graph; the waits are zero offline)."""
        n_legs = len(self.route.edge_ids) if self.route is not None else 10
        rem = self.remaining
        if not (math.isfinite(rem) and rem > 0):
            return self.config.route_reserve
        frac = self.overrun_fraction() * rem
        waits = min(self.route_delay + n_legs * self.path_delay, 0.25 * rem)
        return self.config.route_reserve + frac + waits

    def overrun_fraction(self) -> float:
        """Detour slack [-] withheld from a route request, a fraction of the remaining time: the
        overrun ratio measured in this mission, ``sum(max(actual - expected, 0)) / sum(expected)``
        over the flown legs, with ``route_reserve_fraction`` as its prior weighted by
        ``reserve_prior_time`` seconds of expected flight. Capped at 0.5."""
        return self._measured_ratio(self._overrun_sum, self._expected_sum)

    def transit_overrun_fraction(self) -> float:
        """The same ratio over the transit part only: ``sum(max(flight - (expected - task), 0)) /
        sum(expected - task)`` over the flown legs, same prior and cap. The way home is flown
        without tasks, so its detours are this fraction of its time; the task-diluted
        ``overrun_fraction`` undercounts them (a 2.3x leg in the fault scenario)."""
        return self._measured_ratio(self._flight_over_sum, self._transit_sum)

    def _measured_ratio(self, over: float, expected: float) -> float:
        w = self.config.reserve_prior_time
        num = w * self.config.route_reserve_fraction + over
        den = w + expected
        if den <= 0:
            return self.config.route_reserve_fraction
        return min(max(num / den, 0.0), 0.5)

    @property
    def elapsed(self) -> float:
        return self.now - self.t0 if self.state != State.IDLE else 0.0

    def _pos(self, node_id: int) -> tuple[float, float, float]:
        p = self.graph.positions[self.graph.node_index(node_id)]
        return (float(p[0]), float(p[1]), float(p[2]))

    def _edge(self, edge_id: int) -> int:
        return self.graph.edge_index(edge_id)

    def _note(self, text: str) -> None:
        self.message = text
        self.trace.append(f"t={self.now - self.t0:.3f} {self.state.name}: {text}")

    @staticmethod
    def _row_note(row: PathCallRow | None, text: str) -> None:
        """Add ``text`` to a Table 2 B row's note (what the manager decided on it beyond its
        numbers: a task skipped, a re-route)."""
        if row is not None:
            row.note = f"{row.note}; {text}" if row.note else text

    def _next_id(self) -> int:
        self._req += 1
        self._pending_id = self._req
        return self._req

    # ------------------------------------------------------------------ public
    def validate_goal(self, start_id: int, target_id: int, budget: float) -> str | None:
        """Reason a goal cannot be accepted, or None."""
        try:
            budget = float(budget)
        except (TypeError, ValueError):
            return f"budget {budget!r} is not a number"
        if not (math.isfinite(budget) and budget > 0):
            return f"budget must be finite and > 0 s, got {budget}"
        for name, nid in (("start", start_id), ("target", target_id)):
            try:
                known = self.graph.has_node(int(nid))
            except (TypeError, ValueError, OverflowError):
                return f"{name} waypoint {nid!r} is not an id"
            if not known:
                return f"unknown {name} waypoint {nid}"
        if int(start_id) == int(target_id):
            return f"start and target are the same waypoint {start_id}"
        return None

    def handle(self, event: Event) -> list[Command]:
        """Consume one event; return the commands to execute (in order)."""
        try:
            now = float(event.now)
            if not math.isfinite(now):
                self.dropped += 1
                return []
            if isinstance(event, GoalReceived):     # a new mission starts on its own clock (a sim
                return self._on_goal(event, now)    # restarted since the last one may be behind it)
            if self.state != State.IDLE and now < self.now:
                now = self.now                      # the clock never runs backwards here
            if self.state == State.IDLE or self.state in TERMINAL:
                self.dropped += 1
                return []
            self.now = now
            handler = {
                RouteAnswer: self._on_route, PathAnswer: self._on_path, LegArrived: self._on_arrived,
                TaskCompleted: self._on_task_done, MidLegReplan: self._on_midleg,
                Evade: self._on_evade, VehicleStopped: self._on_stopped,
                BudgetChanged: self._on_budget, Tick: self._on_tick, Cancel: self._on_cancel,
            }.get(type(event))
            if handler is None:
                self.dropped += 1
                return []
            return handler(event)
        except Exception as exc:  # noqa: BLE001 - a bug must end the mission with a stated reason
            if self.state in TERMINAL or self.state == State.IDLE:
                self.dropped += 1
                return []
            return self._fail(f"internal error: {type(exc).__name__}: {exc}")

    def status(self) -> MissionStatusInfo:
        # the last waypoint reached: a leg that ended short of its goal (cut_short) did not reach
        # it, although the route goes on from there (no waypoint is visited twice)
        cur = next((n for n in reversed(self.visited_nodes) if n not in self.cut_short), self.current)
        nxt = cur
        if self.route is not None and self.state in (State.PLANNING_PATH, State.FOLLOWING) \
                and self.leg < len(self.route.node_ids) - 1:
            nxt = self.route.node_ids[self.leg + 1]
        rem = self.remaining
        return MissionStatusInfo(
            state=self.state, state_name=self.state.name, current_node_id=cur,
            next_node_id=nxt, budget=self.budget if math.isfinite(self.budget) else 0.0,
            elapsed_time=self.elapsed, remaining_time=rem if math.isfinite(rem) else 0.0,
            route_calls=self.route_calls, path_calls=self.path_calls, replans=self.replans,
            tasks_done=len(self.tasks_done), priority_collected=self.priority,
            route=tuple(self.route.node_ids) if self.route else (), visited=tuple(self.visited_nodes),
            message=self.message)

    def counters(self) -> dict[str, int]:
        """The :data:`COUNTERS` of this mission by name."""
        return {name: int(getattr(self, name)) for name in COUNTERS}

    def result(self) -> MissionResultInfo:
        return MissionResultInfo(
            success=self.success, reason=self.reason, final_route=tuple(self.visited_nodes),
            tasks_done=tuple(self.tasks_done), priority_collected=self.priority,
            elapsed_time=self.elapsed, remaining_time=self.remaining, route_calls=self.route_calls,
            path_calls=self.path_calls, replans=self.replans, cut_short=tuple(self.cut_short))

    # ------------------------------------------------------------------ handlers
    def _on_goal(self, ev: GoalReceived, now: float) -> list[Command]:
        if self.state not in TERMINAL and self.state != State.IDLE:
            self.dropped += 1
            return []
        self._reset()
        self.now = self.t0 = now
        why = self.validate_goal(ev.start_id, ev.target_id, ev.budget)
        if why is not None:
            self.budget = float(ev.budget) if isinstance(ev.budget, (int, float)) else math.nan
            self.state = State.PLANNING_ROUTE
            return self._fail(f"goal rejected: {why}", stop=False)
        self.start_id, self.target_id, self.budget = int(ev.start_id), int(ev.target_id), float(ev.budget)
        self.current = self.start_id
        self.visited_nodes = [self.start_id]
        self.state = State.PLANNING_ROUTE
        self.log.meta.update(start=self.start_id, target=self.target_id, budget=self.budget)
        self._note(f"goal {self.start_id} -> {self.target_id}, budget {self.budget:.1f} s")
        if ev.abort:
            return self._on_cancel(Cancel(now, reason=ev.abort))
        return self._need_route("initial", replan=False)

    def _exclusions(self) -> tuple[int, ...]:
        """Edges a new route may not use: every edge into a visited waypoint (the whole mission
        route stays simple), the flown and the blocked edges."""
        return dec.simple_route_exclusions(self.graph, self.visited_nodes, self.visited_edges, self.blocked_edges)

    def _fastest(self, start: int, extra_excl: Sequence[int] = ()) -> tuple[float, list[int], list[int]]:
        """Fastest transit to the destination avoiding visited waypoints; when no such way exists,
        avoiding only the flown / blocked edges (on-time termination before route simplicity)."""
        excl = set(self._exclusions()) | {int(e) for e in extra_excl}
        best = dec.fastest_route_nodes(self.graph, start, self.target_id, self.config.speed,
                                       excluded_edges=excl, overrides=self.measured, transit_only=True)
        if math.isfinite(best[0]):
            return best
        excl = dec.edges_to_exclude(self.visited_edges, list(self.blocked_edges) + list(extra_excl))
        return dec.fastest_route_nodes(self.graph, start, self.target_id, self.config.speed,
                                       excluded_edges=excl, overrides=self.measured, transit_only=True)

    def _overrides(self) -> tuple[tuple[int, ...], tuple[float, ...]]:
        ov: dict[int, float] = {}
        excl = set(self.visited_edges) | set(self.blocked_edges)
        for eid, t in self.measured.items():
            ov[eid] = t
            if self.config.override_reverse_edges:
                k = self._edge(eid)
                src, dst = int(self.graph.node_ids[self.graph.edge_src[k]]), int(self.graph.node_ids[self.graph.edge_dst[k]])
                flight = t - float(self.graph.duration[k])
                for kr in self.graph.edges_between(dst, src):
                    rid = self._edge_id_from(kr)
                    if rid in excl or rid in ov:
                        continue
                    ov[rid] = max(flight, 0.0) + float(self.graph.duration[self._edge(rid)])
        ids = tuple(sorted(ov))
        return ids, tuple(float(ov[i]) for i in ids)

    def _edge_id_from(self, k) -> int:
        """``edges_between`` returns edge indices; map to an edge id."""
        return int(self.graph.edge_ids[int(k)])

    def _need_route(self, reason: str, replan: bool = True, reserve: float | None = None) -> list[Command]:
        rem = self.remaining
        fastest, _, _ = self._fastest(self.current)
        if not math.isfinite(fastest):
            cut = " without the visited/blocked edges" if self.visited_edges or self.blocked_edges else \
                " (no way along the graph's edges)"
            return self._fail(f"destination {self.target_id} unreachable from {self.current}{cut}")
        if fastest > rem:
            return self._fail(f"cannot reach destination {self.target_id} within the budget: "
                              f"fastest {fastest:.1f} s > remaining {rem:.1f} s")
        home = self._home_estimate(fastest)
        if dec.must_divert(rem, home, self.config.divert_margin):
            return self._start_divert(f"{reason}; on-time termination: fastest {fastest:.1f} s x (1 + transit "
                                      f"overrun {self.transit_overrun_fraction():.3f}) + margin {self.config.divert_margin:.1f} s "
                                      f"> remaining {rem:.1f} s")
        available = max(rem - (self.planning_reserve() if reserve is None else reserve), 0.0)
        if not dec.route_fits(fastest, available):
            return self._start_divert(f"{reason}; the planning reserve leaves {available:.1f} s, "
                                      f"fastest {fastest:.1f} s")
        self.route_calls += 1
        ids, times = self._overrides()
        cmd = RequestRoute(
            request_id=self._next_id(), call_no=self.route_calls, start_id=self.current,
            target_id=self.target_id, available_time=available,
            excluded_edge_ids=self._exclusions(),
            override_edge_ids=ids, override_edge_times=times, reason=reason,
            optional_tasks=self.config.optional_tasks)
        self._pending_route_req = cmd
        self._t_request = self.now
        self.state = State.REPLANNING if replan else State.PLANNING_ROUTE
        self._note(f"route call {cmd.call_no} from {cmd.start_id}, available {cmd.available_time:.1f} s, "
                   f"{len(cmd.excluded_edge_ids)} excluded ({reason})")
        return [cmd]

    def _direct_route(self, frm: int, start: Sequence[float] | None = None
                      ) -> tuple[float, list[int], list[int], list[float]]:
        """The direct route home from waypoint ``frm``: ``(time [s], node ids, edge ids, leg
        transit times [s])``, each leg at its measured transit or nominal ``d/v``; with ``start``
        (a position off the waypoint) the first leg is flown from there instead, at its straight
        ``d/v``. ``(inf, [], [], [])`` when the destination is unreachable."""
        _, nodes, edges = self._fastest(frm)
        if not nodes:
            return math.inf, [], [], []
        legs = []
        for eid in edges:
            k = self._edge(eid)
            m = self.measured.get(eid)
            base = float(self.graph.length[k]) / self.config.speed
            legs.append(max(m - float(self.graph.duration[k]), base) if m is not None else base)
        if start is not None and legs:
            legs[0] = math.dist(start, self._pos(nodes[1])) / self.config.speed
        return float(sum(legs)), nodes, edges, legs

    def _start_divert(self, reason: str, start: Sequence[float] | None = None) -> list[Command]:
        """Go directly home from the current waypoint (``start``: from that position, off the
        waypoint, after a leg ended on the way; by default where the active leg starts, so that a
        direct route recomputed before its first leg is flown still starts off the waypoint)."""
        start = self._leg_start if start is None else start
        rem = self.remaining
        t, nodes, edges, legs = self._direct_route(self.current, start)
        if not math.isfinite(t):
            return self._fail(f"destination {self.target_id} unreachable from {self.current}")
        if t > rem:
            return self._fail(f"cannot reach destination {self.target_id} within the budget: "
                              f"fastest {t:.1f} s > remaining {rem:.1f} s")
        info = RouteInfo(node_ids=tuple(nodes), edge_ids=tuple(edges), leg_times=tuple(legs),
                         route_time=float(sum(legs)), priority=0.0, n_tasks=0, valid=True,
                         available_time=rem, solver="divert", task_edge_ids=())
        self.log.routes.append(RouteCallRow(
            call_no=len(self.log.routes) + 1, route_id=self.route_no + 1, start=self.current,
            target=self.target_id, tasks=0, weight=0.0, cost=dec.route_cost(info.route_time, rem, []),
            cpu_time=0.0, available_time=rem, route_time=info.route_time, valid=True,
            sequence=list(nodes), source="divert", reason=reason, mission_time=self.elapsed))
        self.diverting = True
        self._leg_start = None if start is None or not edges else tuple(float(v) for v in start)
        frm = "" if self._leg_start is None else " from ({:.1f}, {:.1f}, {:.1f})".format(*self._leg_start)
        self._note(f"direct route {'-'.join(map(str, nodes))}{frm} ({t:.1f} s): {reason}")
        return self._accept_route(info)

    def _accept_route(self, info: RouteInfo) -> list[Command]:
        self.route = info
        self.route_no += 1
        self.leg = 0
        self.path_call_no = 0
        return [AnnounceRoute(info, self.route_no)] + self._next_leg()

    def _leg_ids(self) -> tuple[int, int, int]:
        """(edge id, from waypoint, to waypoint) of the current leg of the route."""
        assert self.route is not None
        r, k = self.route, self.leg
        return r.edge_ids[k], r.node_ids[k], r.node_ids[k + 1]

    def _next_leg(self) -> list[Command]:
        assert self.route is not None
        eid, a, b = self._leg_ids()
        self._attempt = 0
        self._goal_waited = 0.0
        self._flying_in = False
        return self._request_path(eid, a, b)

    def _request_path(self, eid: int, a: int, b: int) -> list[Command]:
        assert self.route is not None
        self.path_call_no += 1
        self.path_calls += 1
        self.state = State.PLANNING_PATH
        self._t_request = self.now
        expected = float(self.route.leg_times[self.leg])
        start = self._pos(a) if self._leg_start is None else self._leg_start
        if self._recovering and self._stop_pos is not None:
            # recovery: from where the vehicle stopped to the leg goal, the rest of the leg's time
            start = self._stop_pos
            expected = max(expected - (self.now - self._departure), 0.0)
        cmd = RequestPath(
            request_id=self._next_id(), route_no=self.route_no, call_no=self.path_call_no, edge_id=eid,
            start_id=a, end_id=b, start=start, goal=self._pos(b), departure_time=self.now,
            expected_time=expected, attempt=self._attempt, stand_off=self._stands_off(b))
        self._note(f"path call {self.route_no}.{self.path_call_no} edge {eid} ({a}-{b}) attempt {self._attempt}"
                   f"{' (recovery from the stop position)' if self._recovering else ''}")
        return [cmd]

    def _on_stopped(self, ev: VehicleStopped) -> list[Command]:
        """The vehicle stopped short of the leg goal: never fly an unchecked straight line; ask the
        path planner for a path from the stop position to the leg goal (same leg, its departure
        and flight time keep running)."""
        pos = _position(ev.position)
        if self.state != State.FOLLOWING or self._in_task or self.route is None or pos is None:
            self.dropped += 1
            return []
        eid, a, b = self._leg_ids()
        self._stop_pos = pos
        self._short_of = None              # the vehicle moved on from where the last leg ended
        self.recoveries += 1
        self._note(f"vehicle stopped short of {b} at ({pos[0]:.1f}, {pos[1]:.1f}, {pos[2]:.1f}) on edge {eid}; "
                   f"requesting a path from there")
        return self._request_recovery()

    def _request_recovery(self) -> list[Command]:
        """Ask for a path of the active leg from where the vehicle stopped (``_stop_pos``)."""
        self._recovering = True
        self._attempt = 0
        return self._request_path(*self._leg_ids())

    def _still_valid_rest(self) -> int | None:
        """Index of the next leg of the current route when its rest can still be flown from the
        current waypoint (no blocked edge, fits the remaining time with the path waits, no
        on-time termination due), else None."""
        r = self.route
        if r is None or self.diverting:
            return None
        if self.leg + 1 < len(r.edge_ids) and r.node_ids[self.leg + 1] == self.current:
            nxt = self.leg + 1
        elif r.node_ids[self.leg] == self.current:
            nxt = self.leg
        else:
            return None
        rest_edges = r.edge_ids[nxt:]
        if not rest_edges or any(e in self.blocked_edges for e in rest_edges):
            return None
        rem = self.remaining
        rest = dec.rest_of_route_time(r.leg_times, nxt) + len(rest_edges) * self.path_delay
        fastest = self._fastest(self.current)[0]
        if not math.isfinite(fastest) or dec.must_divert(rem, self._home_estimate(fastest), self.config.divert_margin) \
                or not dec.route_fits(rest, rem):
            return None
        return nxt

    def _home_estimate(self, fastest: float, floor: float = 0.0) -> float:
        """The fastest way home [s] as the on-time termination checks count it: its nominal time
        scaled by the transit overrun ratio measured in this mission
        (``transit_overrun_fraction``), since its legs are flown around the same obstacles as the
        legs so far (a direct run planned at nominal time that then overran was how a mission
        exhausted its budget); ``floor``: a smallest ratio to use instead (the task check passes
        the overrun of the leg just flown)."""
        return fastest * (1.0 + max(self.transit_overrun_fraction(), floor))

    def _log_path_row(self, eid: int, a: int, b: int, p: PathInfo | None = None, **fields) -> None:
        """Append the Table 2 B row of a path call for edge ``eid`` (``a`` -> ``b``) of the current
        route leg: violation, cost, CPU and validity from the answer ``p`` (none: NaN / 0 / invalid),
        the leg's expected time; ``fields`` set or override any other column."""
        assert self.route is not None
        row = dict(route_id=self.route_no, call_no=self.path_call_no, edge_id=eid, start=a, end=b,
                   violation=math.nan if p is None else float(p.violation),
                   cost=math.nan if p is None else float(p.cost),
                   cpu_time=0.0 if p is None else float(p.cpu_time), planned_flight_time=math.nan,
                   expected_time=float(self.route.leg_times[self.leg]),
                   valid=False if p is None else bool(p.valid), divert=self.diverting,
                   route_calls=len(self.log.routes))
        self.log.paths.append(PathCallRow(**{**row, **fields}))

    def _path_planner_down(self, eid: int, a: int, b: int, why: str) -> list[Command]:
        """plan_path went unanswered (the path planner is down or late): no leg is flown without
        a checked path, so the vehicle holds at waypoint ``a`` and the path is asked again; the
        mission fails with the reason once the destination no longer fits the remaining time or
        the planner has been silent for ``path_outage_limit``."""
        assert self.route is not None
        self._log_path_row(eid, a, b)
        over = self._count_outage()
        rem, fastest = self.remaining, self._fastest(self.current)[0]
        down = f"path planner not answering ({why}) while holding at {self._held_at(a)}"
        if not math.isfinite(fastest) or fastest > rem:
            return self._fail(f"{down}: the destination no longer fits (fastest {fastest:.1f} s > remaining "
                              f"{rem:.1f} s)")
        if over:
            return self._fail(f"{down}: {over}")
        cmds = self._request_path(eid, a, b)
        self._note(f"{down}, no leg flown without a checked path; asking again ({self.path_outages} unanswered)")
        return cmds

    def _count_outage(self) -> str:
        """Count an unanswered plan_path (its silence from the first unanswered request); returns
        why the outage ends the mission ("no answer for ... (path_outage_limit ...)"), or ""."""
        self.path_outages += 1
        if not math.isfinite(self._outage_since):
            self._outage_since = self._t_request
        silent, limit = self.now - self._outage_since, self.config.path_outage_limit
        return f"no answer for {silent:.1f} s (path_outage_limit {limit:g} s)" if 0 < limit <= silent else ""

    def _held_at(self, a: int) -> str:
        """Where the vehicle holds before leg ``a``-...: the waypoint; the position off it that
        the first leg of a direct route from the middle of a leg starts from; or where the leg into
        ``a`` ended short of it (a blocked goal skipped)."""
        if self._leg_start is not None:
            return "({:.1f}, {:.1f}, {:.1f}) off waypoint {}".format(*self._leg_start, a)
        if self._short_of is not None and self._short_of[0] == a:     # the leg into a ended short of it
            return "({:.1f}, {:.1f}, {:.1f}) short of waypoint {}".format(*self._short_of[1], a)
        return f"waypoint {a}"

    def _stands_off(self, b: int) -> bool:
        """Whether the paths to leg goal ``b`` stop short of it when it stays blocked."""
        if b == self.target_id:
            return self.config.stand_off_destination and not self._flying_in
        return self.config.skip_blocked_goals

    def _path_usable(self, ev: PathAnswer) -> bool:
        """A path answer can be flown: collision free, or on the last attempt for the leg a
        violation within ``accept_violation``; not a stand-off short of a blocked leg goal (the goal
        cannot be reached; the destination's stand-off is flown, no other way ends there)."""
        p = ev.path
        b = self._leg_ids()[2]
        last_try = self._attempt >= self.config.path_retries
        return bool(ev.error_code in (0, ERR_NO_COLLISION_FREE_PATH) and p is not None
                    and math.isfinite(p.flight_time)
                    and not (p.goal_blocked and self._stands_off(b) and b != self.target_id)
                    and (p.valid or (last_try and math.isfinite(p.violation)
                                     and p.violation <= self.config.accept_violation)))

    def _on_recovery_path(self, ev: PathAnswer) -> list[Command]:
        assert self.route is not None
        eid, a, b = self._leg_ids()
        p = ev.path
        usable = self._path_usable(ev)
        if p is not None:
            self._log_path_row(eid, a, b, p, planned_flight_time=(self.now - self._departure) + float(p.flight_time),
                               midleg=True)
        else:       # an error answer (a timeout too): its row, as a first plan's
            self._log_path_row(eid, a, b, midleg=True, note=f"error {ev.error_code}: {ev.message}"[:160])
        if p is not None and p.goal_blocked and self._stands_off(b):
            if b != self.target_id:
                return self._hold_for_goal(ev.message) or self._skip_blocked_goal(ev.message)
            if p.flight_time > self.config.blocked_hold_time:
                # farther from the destination than its stand-off (a stop mid-leg): fly there first
                self._recovering = False
                self.state = State.FOLLOWING
                self._note(f"destination {b} blocked ({ev.message or 'inside a predicted keep-out'}): "
                           f"{p.flight_time:.1f} s to its stand-off")
                return [FlyPath(eid, a, b, self._pos(b), p, midleg=True)]
            held = self._hold_for_goal(ev.message)
            if held is not None:
                return held
            at = self._stop_at()
            if self._way_in() <= self.remaining:
                self._flying_in = True
                self._note(f"destination {b} still blocked ({ev.message or 'inside a predicted keep-out'}) after "
                           f"{self._goal_waited:.0f} s of holds, {math.dist(at, self._pos(b)):.0f} m from it: no "
                           f"further hold leaves time to spare for the way in; flying in ({self.remaining:.1f} s left)")
                return self._request_recovery()
            return self._fail(
                f"destination {b} blocked ({ev.message or 'inside a predicted keep-out'}): the vehicle holds at "
                f"({at[0]:.1f}, {at[1]:.1f}, {at[2]:.1f}), {math.dist(at, self._pos(b)):.0f} m from it; the "
                f"way in and the {self.config.divert_margin:g} s margin do not fit the remaining "
                f"{self.remaining:.1f} s")
        if not usable and self._attempt < self.config.path_retries:
            self._attempt += 1
            self._note(f"recovery path for edge {eid} unusable; retry")
            return self._request_path(eid, a, b)
        if self._returning and not usable:
            return self._finish_return(f"no usable path back ({ev.message or f'error {ev.error_code}'})")
        if self._returning and p.flight_time + self.config.divert_margin > self.remaining:
            return self._finish_return(f"the path back ({p.flight_time:.0f} s) + {self.config.divert_margin:g} s "
                                       f"margin > remaining {self.remaining:.0f} s")
        over = self._count_outage() if ev.error_code == ERR_TIMEOUT and p is None else ""   # planner down
        if over:
            at = "({:.1f}, {:.1f}, {:.1f})".format(*self._stop_pos) if self._stop_pos is not None else "?"
            return self._fail(f"path planner not answering ({ev.message}) while stopped at {at} short of "
                              f"waypoint {b}: {over}")
        self._recovering = False
        self.state = State.FOLLOWING
        if not usable:
            # the vehicle holds where it is; the driver asks again later (bounded by the leg
            # timeout, and by path_outage_limit while the path planner does not answer)
            self._note(f"no usable recovery path for edge {eid}: the vehicle holds")
            return []
        self._note(f"recovery path for edge {eid}: {p.flight_time:.1f} s to {b}")
        return self._divert_midleg(p) or [FlyPath(eid, a, b, self._pos(b), p, midleg=True)]

    def _hold_for_goal(self, why: str) -> list[Command] | None:
        """The leg goal is blocked where the vehicle stopped short of it: hold there for
        ``blocked_hold_time`` and ask again (``blocked_goal_wait``), while the hold, the straight
        way on to the goal, its task and the fastest way home from there (as the on-time checks
        count it) + ``divert_margin`` fit the remaining time. None: no hold. The destination
        (``stand_off_destination``): no ``blocked_goal_wait`` cap, no task or way home counted
        (the mission ends on the arrival), one more ``blocked_hold_time`` kept for the way in's
        detour, and the last hold is what is left before it."""
        eid, a, b = self._leg_ids()
        hold = self.config.blocked_hold_time
        way_in = self._way_in()
        if b == self.target_id:
            hold = min(hold, self.remaining - way_in - self.config.blocked_hold_time)
            if hold < 1.0:
                return None
        else:
            fastest = self._fastest(b)[0]
            after = way_in + self._planned_task(eid) + self._home_estimate(fastest)
            if hold <= 0 or self._goal_waited + hold > self.config.blocked_goal_wait + 1e-9 \
                    or not math.isfinite(fastest) or hold + after > self.remaining:
                return None
        self._goal_waited += hold
        self._recovering = False
        self.state = State.FOLLOWING
        self._goal_hold = True
        self._in_task = True
        of = "" if b == self.target_id else f" of {self.config.blocked_goal_wait:.0f}"
        self._note(f"goal {b} of edge {eid} blocked ({why or 'inside a predicted keep-out'}): holding "
                   f"{hold:.1f} s at the stop position ({self._goal_waited:.0f}{of} s)")
        return [PerformTask(eid, hold, self.now + hold)]

    def _way_in(self) -> float:
        """The straight way from where the vehicle stopped on to the leg goal [s] + ``divert_margin``."""
        return math.dist(self._stop_at(), self._pos(self._leg_ids()[2])) / self.config.speed + self.config.divert_margin

    def _stop_at(self) -> tuple[float, float, float]:
        """Where the vehicle stopped short of the leg goal (the leg's start when not known)."""
        return self._stop_pos if self._stop_pos is not None else self._pos(self._leg_ids()[1])

    def _skip_blocked_goal(self, why: str) -> list[Command]:
        """The vehicle stopped short of the leg goal, and the goal is still covered and does not
        clear in time: end the leg where the vehicle is, its task skipped (``skip_blocked_goals``)."""
        eid, a, b = self._leg_ids()
        self.state = State.FOLLOWING
        self._end_short(self._stop_pos)
        self.goal_skips += 1
        self._note(f"goal {b} of edge {eid} blocked ({why or 'inside a predicted keep-out'}): "
                   f"leg ended at the stop position, task skipped")
        self._row_note(self._leg_row, f"task skipped: goal {b} blocked")
        return self._leg_done(0.0)

    def _end_short(self, at: tuple[float, float, float] | None) -> None:
        """The active leg ends where the vehicle is (``at``), short of its goal, the task not done:
        the flight so far is the leg's flight, and the goal goes into ``cut_short``."""
        b = self._leg_ids()[2]
        self._recovering = False
        self._flight = self.now - self._departure
        self._arrival = self.now
        self._task_performed = False
        self.cut_short.append(b)
        self._short_of = (b, at) if at is not None else None

    def _on_route(self, ev: RouteAnswer) -> list[Command]:
        if self.state not in (State.PLANNING_ROUTE, State.REPLANNING) or ev.request_id != self._pending_id:
            self.dropped += 1
            return []
        req = self._pending_route_req
        assert req is not None
        self._pending_id = -1
        self._route_delays = (self._route_delays + [self.now - self._t_request])[-5:]
        r = ev.route
        rem = self.remaining
        row = RouteCallRow(
            call_no=len(self.log.routes) + 1, route_id=0, start=req.start_id, target=req.target_id,
            tasks=int(r.n_tasks) if r else 0, weight=float(r.priority) if r else 0.0,
            cost=dec.route_cost(r.route_time, req.available_time,
                                [float(self.graph.priority[self._edge(e)]) for e in r.edge_ids
                                 if self.graph.has_edge(e) and r.does_task(self.graph, e)])
            if r else math.nan,
            cpu_time=float(ev.cpu_time), available_time=req.available_time,
            route_time=float(r.route_time) if r else math.nan, valid=False,
            sequence=list(r.node_ids) if r else [], source="planner", reason=req.reason,
            error_code=int(ev.error_code), solver=r.solver if r else "", gap=r.gap if r else math.nan,
            mission_time=self.elapsed)
        self.log.routes.append(row)
        problem = None
        if ev.error_code != 0 or r is None:
            problem = f"route planner error {ev.error_code}: {ev.message or 'no route'}"
            if ev.error_code in ERR_UNKNOWN_IDS:   # the ids come from this manager's graph
                problem += dec.GRAPH_MISMATCH_HINT
        elif not r.valid:
            problem = "route marked invalid by the planner"
        else:
            problem = dec.validate_route(self.graph, r.node_ids, r.edge_ids, self.current, self.target_id,
                                         req.excluded_edge_ids)
            if problem is None and len(r.leg_times) != len(r.edge_ids):
                problem = "route leg times do not match its edges"
            if problem is None:
                problem = dec.leg_times_problem(r.leg_times, r.route_time)
            total = float(sum(r.leg_times))
            if problem is None and not dec.route_fits(total, rem):
                problem = f"route time {total:.1f} s exceeds the remaining {rem:.1f} s"
        reclaim, self._reclaiming = self._reclaiming, False
        if problem is None and reclaim and self.route is not None:
            rest_priority = float(sum(float(self.graph.priority[self._edge(e)])
                                      for e in self.route.edge_ids[self.leg + 1:]
                                      if self.route.does_task(self.graph, e)))
            if float(r.priority) < rest_priority:
                problem = f"priority {r.priority:.1f} below the current route's rest {rest_priority:.1f}"
            elif self._filling and float(r.priority) <= rest_priority:
                problem = f"priority {r.priority:.1f} not above the current route's rest {rest_priority:.1f}"
        filling, self._filling = self._filling, False
        if problem is None and filling:
            self.fills_used += 1
        if problem is not None and not reclaim and ev.error_code not in (0, ERR_UNREACHABLE, ERR_NO_FEASIBLE_ROUTE) \
                and self.state == State.REPLANNING:
            keep = self._still_valid_rest()
            if keep is not None:
                # the route planner is down or late: the current route still fits, keep flying it
                # (the next waypoint decision asks the planner again). Not for a definitive answer:
                # "no route fits the available time" means the rest of the current route does not
                # fit it either (it only fits the remaining time without the reserve), so the
                # vehicle goes directly (a mission that kept its route then ended 2.8 s over)
                self.route_outages += 1
                row.reason = f"{req.reason}; kept the current route: {problem}"
                self.leg = keep
                cmds = self._next_leg()
                self._note(f"route call {req.call_no} failed ({problem}); the current route still fits "
                           f"the remaining {rem:.1f} s: keep flying it")
                return cmds
        if problem is not None and reclaim and self.route is not None:
            # a reclaim that does not help: keep flying the current route (it still fits)
            row.reason = f"{req.reason}; kept the current route: {problem}"
            self._note(f"route call {req.call_no} ({'fill' if filling else 'reclaim'}) not used: {problem}")
            if not filling:
                self._route_slack = math.inf
            self.leg += 1
            return self._next_leg()
        if problem is not None:
            row.reason = f"{req.reason}; rejected: {problem}"
            self._note(f"route call {req.call_no} rejected: {problem}")
            if ev.error_code in ERR_UNKNOWN_IDS and self.route is None and not self.visited_edges:
                # the planner does not know ids of this graph: a configuration error, not a
                # passing one, and nothing has been flown yet (mid-mission, and for a malformed
                # route, the mission goes on as below)
                return self._fail(f"route call {req.call_no}: {problem}; nothing flown")
            if "exceeds the remaining" in problem and self._route_rejections < 1:
                self._route_rejections += 1
                return self._need_route(f"{req.reason}; retry with a larger planning reserve",
                                        replan=self.state == State.REPLANNING)
            return self._start_divert(f"route call {req.call_no} unusable ({problem})")
        row.valid = True
        self._route_rejections = 0
        self._route_slack = max(rem - self.planning_reserve() - float(sum(r.leg_times))
                                - len(r.edge_ids) * self.path_delay, 0.0)
        row.route_id = self.route_no + 1
        self.diverting = False
        self._note(f"route {row.route_id} accepted: {'-'.join(map(str, r.node_ids))} "
                   f"({r.route_time:.1f} s, priority {r.priority:.1f})")
        return self._accept_route(r)

    def _on_path(self, ev: PathAnswer) -> list[Command]:
        if self.state != State.PLANNING_PATH or ev.request_id != self._pending_id:
            self.dropped += 1
            return []
        self._pending_id = -1
        self._path_delays = (self._path_delays + [self.now - self._t_request])[-5:]
        assert self.route is not None
        if not (ev.error_code == ERR_TIMEOUT and ev.path is None):
            self._outage_since = math.nan            # the path planner answered
        if self._recovering:
            return self._on_recovery_path(ev)
        eid, a, b = self._leg_ids()
        p = ev.path
        usable = self._path_usable(ev)
        if ev.error_code == ERR_TIMEOUT and p is None:
            return self._path_planner_down(eid, a, b, ev.message)
        if p is not None:
            self._log_path_row(eid, a, b, p, planned_flight_time=float(p.flight_time))
        else:       # an error answer: its row too (the Replan column counts the re-route it causes)
            self._log_path_row(eid, a, b, note=f"error {ev.error_code}: {ev.message}"[:160])
        if not usable:
            why = ev.message or ("no collision-free path" if p is not None else f"error {ev.error_code}")
            if self._attempt < self.config.path_retries:
                self._attempt += 1
                self._note(f"path for edge {eid} unusable ({why}); retry")
                return self._request_path(eid, a, b)
            self._path_failures += 1
            escape = (self._path_failures >= self.config.max_path_failures and p is not None
                      and math.isfinite(p.flight_time) and math.isfinite(p.violation)
                      and p.violation <= self.config.escape_violation)
            if self._path_failures >= self.config.max_path_failures and not escape:
                hold = self._try_hold(eid, a, why)
                if hold is not None:
                    return hold
                return self._fail(f"no usable path for {self._path_failures} consecutive legs (last: edge {eid}: {why})")
        if not usable and not escape and p is not None and math.isfinite(p.violation) \
                and self._only_way_home(eid, a):
            # a path that cuts a keep-out, and blocking this edge would leave no way home within
            # the remaining time (a sure failure): wait here for the keep-out to move on, then fly
            # the least-violation path (an error or a malformed answer is blocked as before)
            hold = self._try_hold(eid, a, why, cause=f"edge {eid} is the only way home in time", last_chance=True)
            if hold is not None:
                return hold
            escape = math.isfinite(p.flight_time) and p.violation <= self.config.escape_violation
        if not usable and escape:
            # every way out of this waypoint cuts a predicted keep-out (typically the vehicle waits
            # inside the k-sigma margin of a track): fly the least-violation path rather than stop
            self._note(f"escape: flying edge {eid} with violation {p.violation:.1f} m after "
                       f"{self._path_failures} legs without a collision-free path")
        elif not usable:
            self.blocked_edges.append(eid)
            self._blocked_here.append(eid)
            self.replans += 1
            reason = f"edge {eid} ({a}-{b}) blocked: {why}"
            self.log.paths[-1].replan_flag = True
            self._row_note(self.log.paths[-1], "blocked: replan flag raised")
            cmds: list[Command] = [RaiseReplanFlag(a, eid, math.nan, float(self.route.leg_times[self.leg]),
                                                   self.remaining, reason)]
            # a direct route from off the waypoint (after a mid-leg divert) is recomputed from there
            return cmds + (self._start_divert(reason) if self._leg_start is not None else self._need_route(reason))
        self._path_failures = 0
        task = self._planned_task(eid)
        if not self.diverting:
            after = self.remaining - (p.flight_time + task)
            f_after, _, _ = self._fastest(b, extra_excl=[eid])
            if b != self.target_id and not dec.route_fits(f_after, after):
                why = (f"leg {a}-{b} would take {p.flight_time + task:.1f} s leaving {after:.1f} s, "
                       f"fastest onward {f_after:.1f} s")
                self._row_note(self.log.paths[-1], f"not flown: {why}")
                return self._start_divert(why)
        # a last leg longer than the time left is said when it is known (in mission/status), not
        # only when the budget runs out on it
        late = (f"; it takes longer than the remaining {self.remaining:.1f} s: the budget runs out on it "
                f"unless a replan shortens it" if b == self.target_id and p.flight_time > self.remaining else "")
        self._leg_row = self.log.paths[-1]
        self._departure = self.now
        self._flight = math.nan
        self._in_task = False
        self.state = State.FOLLOWING
        self._note(f"flying edge {eid} ({a}-{b}), planned {p.flight_time:.1f} s, expected "
                   f"{self.route.leg_times[self.leg]:.1f} s{late}")
        return [FlyPath(eid, a, b, self._pos(b), p)]

    def _on_midleg(self, ev: MidLegReplan) -> list[Command]:
        if self.state != State.FOLLOWING or self._in_task or ev.path is None:
            self.dropped += 1
            return []
        assert self.route is not None
        p = ev.path
        eid, a, b = self._leg_ids()
        self.path_calls += 1
        self.path_call_no += 1
        predicted = (self.now - self._departure) + float(p.flight_time)
        self._log_path_row(eid, a, b, p, planned_flight_time=predicted, midleg=True)
        self._note(f"mid-leg replan of edge {eid}: predicted flight {predicted:.1f} s")
        return self._divert_midleg(p) or [FlyPath(eid, a, b, self._pos(b), p, midleg=True)]

    def _divert_midleg(self, p: PathInfo) -> list[Command] | None:
        """On-time termination during a leg (``midleg_divert``): ``p``, the new path of the active
        leg from where the vehicle is to goal ``b``, leaves no time for the way home from b (as
        the waypoint checks count it); when the direct route home from here is shorter than the
        way through b by more than ``divert_margin``, the leg ends here (its task skipped; the
        edge counts as visited, not as measured), the vehicle stops and goes directly home from
        here. None: fly on to b. (Only the way home is counted, not b's task: through b the
        vehicle may still do the task of the edge into the destination, which a direct route from
        off the waypoint does not fly.)"""
        eid, a, b = self._leg_ids()
        pts = _points(p)
        if not self.config.midleg_divert or b == self.target_id or pts is None \
                or not (np.all(np.isfinite(pts[0])) and math.isfinite(p.flight_time)):
            return None
        rem, margin = self.remaining, self.config.divert_margin
        home_b = self._home_estimate(self._fastest(b)[0])
        if p.flight_time + home_b + margin <= rem:
            return None
        here = tuple(float(v) for v in pts[0])
        direct = self._home_estimate(self._direct_route(b, here)[0])
        via = p.flight_time + home_b
        if not direct + margin < via:
            return None
        why = (f"on-time termination during leg {a}-{b}: {p.flight_time:.1f} s more to {b} and the way home "
               f"from it {home_b:.1f} s + margin {margin:.1f} s > remaining {rem:.1f} s; directly home from "
               f"here {direct:.1f} s")
        self._end_short(here)
        self.midleg_diverts += 1
        self._row_note(self._leg_row, "task skipped: ended on the way for a direct route home")
        self._close_leg(0.0, measured=False)
        self._note(f"leg {a}-{b} ended at ({here[0]:.1f}, {here[1]:.1f}, {here[2]:.1f}) after {self._flight:.1f} s, "
                   f"task skipped: {why}")
        return [StopVehicle(why)] + self._start_divert(why, start=here)

    def _on_evade(self, ev: Evade) -> list[Command]:
        if self.state != State.FOLLOWING or ev.path is None or self.route is None:
            self.dropped += 1
            return []
        eid, a, b = self._leg_ids()
        self.evasions += 1
        self._note(f"evasion {self.evasions} on edge {eid}"
                   f"{' during the task' if self._in_task else ''}: {ev.reason or 'predicted keep-out'}")
        pts = _points(ev.path)
        if self._in_task and not (self._holding or self._goal_hold) and b == self.target_id \
                and pts is not None and np.all(np.isfinite(pts[-1])):
            # the task at the destination: after it the vehicle flies back from there (_start_return)
            self._off_at = tuple(float(v) for v in pts[-1])
        return [FlyPath(eid, a, b, self._pos(b), ev.path, midleg=True)]

    def _on_arrived(self, ev: LegArrived) -> list[Command]:
        if self.state != State.FOLLOWING or self._in_task:
            self.dropped += 1
            return []
        assert self.route is not None
        self._short_of = None              # at a waypoint again: a hold is worded there
        if self._returning:
            self.returns += 1
            return self._finish_return(until=min(float(ev.now), self.now))
        # the vehicle was there at ev.now (clamped to the leg's departure); noticed at self.now
        self._arrival = min(max(float(ev.now), self._departure), self.now)
        flight = _number(ev.flight_time)
        if not math.isfinite(flight) or flight < 0:
            flight = self._arrival - self._departure    # up to the arrival, where the task starts
        self._flight = flight
        eid = self.route.edge_ids[self.leg]
        k = self._edge(eid)
        self._task_performed = False
        if self._task_on_arrival(eid):
            # on a direct route home too, a task on the edge flown is done when it still fits
            d = float(self.graph.duration[k])
            b = self.route.node_ids[self.leg + 1]
            # the way home as the other on-time checks count it (scaled by the measured transit
            # overrun), and at least at this leg's overrun: it leaves among the obstacles this leg met
            transit = float(self.route.leg_times[self.leg]) - self._planned_task(eid)
            leg_ratio = max(flight - transit, 0.0) / transit if transit > 0 else 0.0
            onward = 0.0 if b == self.target_id else self._home_estimate(self._fastest(b)[0], leg_ratio)
            margin = 0.0 if b == self.target_id else self.config.divert_margin
            if not dec.route_fits(d + onward, self.remaining, margin):
                # on-time termination first: a task that would leave no time to get home is skipped
                self.time_skips += 1
                self._note(f"task on edge {eid} ({d:.1f} s) skipped: remaining {self.remaining:.1f} s, "
                           f"fastest onward {onward:.1f} s (measured overrun included)")
                self._row_note(self._leg_row, f"task skipped ({d:.1f} s): {onward:.1f} s onward, "
                                              f"{self.remaining:.1f} s left")
                return self._leg_done(0.0)
            self._task_performed = True
            if d <= 0:
                return self._leg_done(0.0)
            self._in_task = True
            self._note(f"arrived at {self.route.node_ids[self.leg + 1]} after {flight:.1f} s; task on edge {eid} ({d:.1f} s)")
            return [PerformTask(eid, d, self._arrival + d)]
        return self._leg_done(0.0)

    def _task_on_arrival(self, eid: int) -> bool:
        """Whether the active leg's task (edge ``eid``) is done on arrival when it still fits: the
        route does it, or a direct route home passes a task edge; never on a leg flown from off
        its waypoint (the edge itself was not flown)."""
        assert self.route is not None
        return self._leg_start is None and ((self.diverting and bool(self.graph.has_task[self._edge(eid)]))
                                            or self.route.does_task(self.graph, eid))

    def _on_task_done(self, ev: TaskCompleted) -> list[Command]:
        if self.state != State.FOLLOWING or not self._in_task:
            self.dropped += 1
            return []
        self._in_task = False
        if self._goal_hold:
            # held in front of a blocked goal: ask for a path from where the vehicle is again
            self._goal_hold = False
            return self._request_recovery()
        if self._holding:
            return self._hold_done()
        task_time = max(self.now - self._arrival, 0.0)
        return self._start_return(task_time) or self._leg_done(task_time)

    def _off_target(self) -> float:
        """[m] from the destination to where a retreat during its task ended (0: none)."""
        return 0.0 if self._off_at is None else math.dist(self._off_at, self._pos(self.target_id))

    def _start_return(self, task_time: float) -> list[Command] | None:
        """The task at the destination is done where a hold-guard retreat during it left the vehicle,
        ``_off_target()`` m from the destination: ask for a path back from there (a recovery path of
        the last leg) when its straight time, scaled by the measured transit overrun, +
        ``divert_margin`` fits the remaining time. None: no return (the vehicle is within
        ``RETURN_RADIUS``, or the return does not fit and the mission ends where the vehicle is)."""
        b = self._leg_ids()[2]
        if b != self.target_id or self._off_target() <= RETURN_RADIUS:
            return None
        need = self._home_estimate(self._off_target() / self.config.speed)
        if need + self.config.divert_margin > self.remaining:
            self._off_note = f"no time to fly back: {need:.0f} s + {self.config.divert_margin:g} s margin > " \
                             f"remaining {self.remaining:.0f} s"
            return None
        self._returning = True
        self._return_task = task_time
        self._return_since = self.now
        self._stop_pos = self._off_at
        self._note(f"task at destination {b} done {self._off_target():.0f} m from it (a hold-guard retreat): "
                   f"flying back (about {need:.0f} s)")
        return self._request_recovery()

    def _finish_return(self, why: str = "", until: float | None = None) -> list[Command]:
        """The return to the destination ends: back there at ``until`` (mission time), or short of it
        (``why``: the mission ends where the vehicle is, stopped, as without a return). The flight
        back is in the last leg's flight (``_back``)."""
        self._returning = False
        self._recovering = False
        self.state = State.FOLLOWING
        self._back = max((self.now if until is None else until) - self._return_since, 0.0)
        if not why:
            return self._leg_done(self._return_task)
        self._off_note = why
        return [StopVehicle(why)] + self._leg_done(self._return_task)

    def _only_way_home(self, eid: int, a: int) -> bool:
        """True when edge ``eid`` out of waypoint ``a`` is the only way to the destination within
        the remaining time: without it the fastest way (nominal transit) is longer than what is
        left, or there is none."""
        return self.current == a and not self._fastest(a, extra_excl=[eid])[0] <= self.remaining

    def _try_hold(self, eid: int, a: int, why: str, cause: str = "", last_chance: bool = False
                  ) -> list[Command] | None:
        """No usable path out of waypoint ``a`` for ``max_path_failures`` legs: hold there for
        ``blocked_hold_time`` (the obstacle may move on, its track settle), release the edges
        blocked here and ask for a new route afterwards. None when no hold is allowed (the caller
        fails the mission as before). The hold must fit with the way home as the on-time checks
        count it (scaled by the measured overrun); with ``last_chance`` (blocking the edge is a
        sure failure) with its nominal time, since the hold is then the only way to still make it."""
        hold = self.config.blocked_hold_time
        if self.config.blocked_holds <= 0 or hold <= 0 or self._holds_here >= self.config.blocked_holds \
                or self.route is None or self.current != a:
            return None
        kept = [e for e in self.blocked_edges if e not in self._blocked_here]
        saved, self.blocked_edges = self.blocked_edges, kept
        fastest = self._fastest(self.current)[0]
        home = fastest if last_chance else self._home_estimate(fastest)
        if not math.isfinite(fastest) or home + hold + self.config.divert_margin > self.remaining:
            self.blocked_edges = saved
            return None
        released, self._blocked_here = self._blocked_here, []
        self._holds_here += 1
        self.waypoint_holds += 1
        self._path_failures = 0
        self._holding = True
        self._in_task = True
        self._hold_start = self.now
        self.state = State.FOLLOWING
        cause = cause or f"no usable path for {self.config.max_path_failures} legs"
        self._note(f"hold {self._holds_here}/{self.config.blocked_holds} at {self._held_at(a)} for {hold:.1f} s: "
                   f"{cause} (last: edge {eid}: {why}); released blocked edges {released}")
        return [PerformTask(eid, hold, self.now + hold)]

    def _hold_done(self) -> list[Command]:
        """A blocked hold ended: account its time (a path row with no flight) and re-route from
        the waypoint with the released edges."""
        assert self.route is not None
        self._holding = False
        held = max(self.now - self._hold_start, 0.0)
        eid = self.route.edge_ids[self.leg]
        self._log_path_row(eid, self.current, self.current, violation=0.0, planned_flight_time=0.0,
                           flight_time=0.0, task_time=held, actual_time=held, expected_time=0.0,
                           available_time=self.remaining, valid=True, replan_flag=not self.diverting)
        reason = f"held {held:.1f} s at {self._held_at(self.current)} (no usable path out)"
        if self.remaining < 0:
            return self._fail(f"budget exhausted while holding at {self._held_at(self.current)}")
        if self.diverting:
            return self._start_divert(reason)
        self.replans += 1
        flag = RaiseReplanFlag(self.current, eid, math.nan, float(self.route.leg_times[self.leg]), self.remaining, reason)
        return [flag] + self._need_route(reason)

    def _planned_task(self, eid: int) -> float:
        """The task time [s] in the current route's expected time of its edge ``eid``: the task's
        duration when the route does it, 0 on a direct route (its legs are transits, the tasks
        are chosen on arrival) or when the planner left the task out (optional tasks)."""
        assert self.route is not None
        if self.diverting or not self.route.does_task(self.graph, eid):
            return 0.0
        return float(self.graph.duration[self._edge(eid)])

    def _close_leg(self, task_time: float, measured: bool = True) -> tuple[float, float, float, PathCallRow | None]:
        """The bookkeeping of the active leg ending: its edge and goal visited, its task counted
        when performed, its Table 2 B row completed; with ``measured`` (the edge was flown from
        its waypoint: to its goal, or to the stop short of a blocked goal whose task was then
        skipped, the holds there included: they are waits the way home meets too, docs/
        study_history.md session 21) its time becomes an override and enters the overrun ratios.
        The flight back to the destination after its task (a retreat) is in the leg's flight and
        actual time, not in its measured time. Returns ``(actual, expected, remaining, row)``."""
        assert self.route is not None
        eid, a, b = self._leg_ids()
        k = self._edge(eid)
        performed = self._task_performed
        actual = dec.leg_actual_time(self._flight + self._back, task_time)
        expected = float(self.route.leg_times[self.leg])
        if self.diverting and performed:
            expected += task_time   # a direct leg's time is its transit; the task was chosen on arrival
        measured = measured and self._leg_start is None
        self._leg_start = None
        self.visited_edges.append(eid)
        self.visited_nodes.append(b)
        self._blocked_here = []
        self._holds_here = 0
        self.current = b
        if performed:
            self.tasks_done.append(eid)
            self.priority += float(self.graph.priority[k])
        if measured:
            # measured time of the edge (flight + task duration, WaypointGraph override semantics)
            self.measured[eid] = self._flight + float(self.graph.duration[k])
        rem = self.remaining
        row = self._leg_row
        if row is not None:
            row.flight_time, row.task_time, row.actual_time, row.available_time = \
                self._flight + self._back, task_time, actual, rem
        if measured and not self.diverting and math.isfinite(actual) and math.isfinite(expected):
            self._overrun_sum += max(actual - expected, 0.0)
            self._expected_sum += max(expected, 0.0)
            transit = max(expected - self._planned_task(eid), 0.0)
            if math.isfinite(self._flight):
                self._flight_over_sum += max(self._flight - transit, 0.0)
                self._transit_sum += transit
        return actual, expected, rem, row

    def _leg_done(self, task_time: float) -> list[Command]:
        assert self.route is not None
        eid, a, b = self._leg_ids()
        actual, expected, rem, row = self._close_leg(task_time)
        tol = dec.replan_tolerance(expected, self.config.replan_rel_tol, self.config.replan_abs_tol)
        over = dec.should_replan(actual, expected, tol)
        back = f" + back {self._back:.1f}" if self._back else ""
        self._note(f"leg {a}-{b} done: actual {actual:.1f} s (flight {self._flight:.1f}{back} + task {task_time:.1f}) "
                   f"vs expected {expected:.1f} s, remaining {rem:.1f} s{' OVERRUN' if over else ''}")
        if b == self.target_id:
            if rem < 0:
                # every end past the budget says "budget exhausted" first (the tick's words), here
                # an arrival noticed after the budget ran out but before a tick did
                return self._fail(f"budget exhausted: reached destination {b} {-rem:.1f} s over the budget", stop=True)
            self.state = State.DONE
            self.success = True
            self.reason = f"reached destination {b} with {rem:.1f} s remaining"
            if self.returns:
                self.reason += (f" (flew back: a hold-guard retreat during the task there ended "
                                f"{self._off_target():.0f} m from it)")
            elif self._off_target() > RETURN_RADIUS:
                self.reason += (f" (a hold-guard retreat during the task there ended "
                                f"{self._off_target():.0f} m from it; {self._off_note})")
            self._note(self.reason)
            return [Finish(True, self.reason)]
        if rem < 0:
            return self._fail(f"budget exhausted at waypoint {b} ({rem:.1f} s)")
        if over:
            if row is not None:
                row.replan_flag = not self.diverting
            if not self.diverting:
                self.replans += 1
                reason = f"leg {a}-{b} overran: {actual:.1f} s > expected {expected:.1f} s + {tol:.1f} s"
                return [RaiseReplanFlag(b, eid, actual, expected, rem, reason)] + self._need_route(reason)
            return self._start_divert(f"direct leg {a}-{b} overran, recomputed")
        legs_left = len(self.route.edge_ids) - (self.leg + 1)
        rest = dec.rest_of_route_time(self.route.leg_times, self.leg + 1) + legs_left * self.path_delay
        if not dec.route_fits(rest, rem):
            reason = f"rest of route {rest:.1f} s no longer fits remaining {rem:.1f} s"
            if self.diverting:
                return self._start_divert(reason)
            if row is not None:
                row.replan_flag = True
            self._row_note(row, reason)
            self.replans += 1
            return [RaiseReplanFlag(b, eid, actual, expected, rem, reason)] + self._need_route(reason)
        if not self.diverting and self.config.fill_slack > 0 and b not in self._fill_tried:
            waits = min(self.route_delay + legs_left * self.path_delay, 0.25 * rem)
            reserve = self.config.route_reserve + waits + self.overrun_fraction() * (rest - legs_left * self.path_delay)
            unused = rem - rest - self.config.route_reserve - self.route_delay   # rest has the path waits
            fastest = self._fastest(b)[0]
            # only a real chance to add tasks: never let the fill call itself cause a divert
            if unused > self.config.fill_slack and math.isfinite(fastest) \
                    and not dec.must_divert(rem, self._home_estimate(fastest), self.config.divert_margin) \
                    and dec.route_fits(fastest, rem - reserve):
                self._fill_tried.add(b)
                self.fills += 1
                cmds = self._need_route(f"fill: the route leaves {unused:.1f} s of the remaining "
                                        f"{rem:.1f} s unused", reserve=reserve)
                self._reclaiming = self._filling = any(isinstance(c, RequestRoute) for c in cmds)
                return cmds
        if not self.diverting and self.config.reclaim_slack > 0 and math.isfinite(self._route_slack):
            slack = rem - rest - self.planning_reserve()
            if slack - max(self._route_slack, 0.0) > self.config.reclaim_slack:
                self.reclaims += 1
                cmds = self._need_route(f"reclaim: the route leaves {slack:.1f} s unused "
                                        f"(planned with {self._route_slack:.1f} s)")
                self._reclaiming = any(isinstance(c, RequestRoute) for c in cmds)
                return cmds
        self.leg += 1
        return self._next_leg()

    def _on_budget(self, ev: BudgetChanged) -> list[Command]:
        b = _number(ev.budget)
        if not math.isfinite(b) or b < 0:
            self.dropped += 1
            return []
        # the log's budget is the one in force; each change is kept (elapsed mission time, from, to [s])
        self.log.meta.setdefault("budget_changes", []).append([self.elapsed, self.budget, b])
        self.log.meta["budget"] = self.budget = b
        self._note(f"budget changed to {b:.1f} s (remaining {self.remaining:.1f} s)")
        if self.remaining < 0:
            return self._fail(f"budget cut to {b:.1f} s is already used up")
        return []

    def _on_tick(self, ev: Tick) -> list[Command]:
        # the tick interval on the way back (the offline driver ticks only while the vehicle flies)
        gap = self.now - self._last_tick if self._last_tick >= self._return_since else 0.0
        self._last_tick = self.now
        if self.remaining < 0:
            return self._fail(f"budget exhausted ({self.remaining:.1f} s) in state {self.state.name}")
        if self._returning:
            # the return never overruns the budget: the mission ends short of the destination
            # first, ahead of the next tick (10 s of mission time apart in the main job at 200x)
            if self.remaining < max(RETURN_FLOOR, 2.0 * gap):
                return self._finish_return(f"the return ran out of time with {self.remaining:.1f} s left")
            return []
        if self.state == State.FOLLOWING and not self._in_task and self.route is not None:
            exp = float(self.route.leg_times[self.leg])
            limit = self.config.leg_timeout_factor * exp + self.config.leg_timeout_abs
            if self.now - self._departure > limit:
                return self._fail(f"leg {self.route.node_ids[self.leg]}-{self.route.node_ids[self.leg + 1]} "
                                  f"not done after {self.now - self._departure:.1f} s (limit {limit:.1f} s)")
        return []

    def _on_cancel(self, ev: Cancel) -> list[Command]:
        self.state = State.ABORTED
        self.success = False
        self.reason = f"aborted: {ev.reason}"
        self._note(self.reason)
        self._pending_id = -1
        return [StopVehicle(self.reason), Finish(False, self.reason)]

    def _fail(self, reason: str, stop: bool = True) -> list[Command]:
        self.state = State.FAILED
        self.success = False
        self.reason = reason
        self._pending_id = -1
        self._note(f"FAILED: {reason}")
        return ([StopVehicle(reason)] if stop else []) + [Finish(False, reason)]
