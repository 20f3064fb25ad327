"""Node ``mission_manager``: the ROS driver of :class:`MissionStateMachine` (asynchronous).

Action server ``execute_mission``; clients ``plan_route`` / ``plan_path`` (call_async, timeouts,
retries; its route calls are queries); publishes ``local_path`` (the one commander of the
vehicle), ``route`` (each route it adopts, and its direct routes home), ``mission/status``,
``mission/replan_flag``; subscribes ``odom``, ``path_planner/replanned_path`` (with its
``path_report``: violation, cost and CPU time of the Table 2 B row of a mid-leg replan) and
``mission/set_budget`` (std_msgs/Float64: a new total budget, e.g. a budget cut). Every state
machine call happens under one lock; callbacks never block (a steady-clock timer drives
timeouts, task completion, ticks and feedback).
"""
from __future__ import annotations

import math
import os
import re
import threading
import time
from collections import deque
from dataclasses import dataclass, fields, replace
from pathlib import Path as FsPath

import numpy as np
from action_msgs.msg import GoalStatus  # noqa: F401  (documented dependency)
from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

from auv_interfaces.action import ExecuteMission
from auv_interfaces.msg import MissionStatus, PathReport, ReplanFlag, Route
from auv_interfaces.srv import PlanPath, PlanRoute
from auv_common.frames import odom_world_velocity
from auv_common.limits import SPEED_RANGE, position_ok
from auv_common.node_main import ODOM_SUB_QOS, OffloadingExecutor, run_node

from . import conversions as conv
from .core import decisions as dec
from .core.log import TrackLog, close_interrupted, process_identity
from .core import state_machine as smod
from .core.state_machine import (
    AnnounceRoute, BudgetChanged, Cancel, Evade, Finish, FlyPath, GoalReceived, LegArrived, MidLegReplan, MissionConfig,
    MissionStateMachine, PathAnswer, PerformTask, RaiseReplanFlag, RequestPath, RequestRoute,
    RouteAnswer, StopVehicle, TaskCompleted, Tick, VehicleStopped)

NODE_NAME = "mission_manager"
#: [s] (wall) between two saves of a running mission's report, when it changed
SAVE_PERIOD = 5.0
#: [s] of steady time between two supervision ticks while no goal is in hand (the status heartbeat)
IDLE_TICK = 1.0
#: [s] (wall) a mission aborted by a signal keeps the node up after its execute callback ended,
#: for the action server's task that sends the result to the client
RESULT_GRACE = 1.0
#: wall seconds without odometry while following (since it or the last local_path) before a warning
ODOM_SILENCE = 5.0


def _latched(depth: int) -> QoSProfile:
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


DEFAULT_REPORT_DIR = "$ROS_HOME/auv_mission_manager"


def resolve_report_dir(value: str) -> str:
    """``report_dir`` as a path: ``$ROS_HOME`` / ``${ROS_HOME}`` is ROS's home directory (the
    ``ROS_HOME`` environment variable, ``~/.ros`` when unset, as rcl's logging takes it), then
    other environment variables and ``~`` are expanded, and the path made absolute (a variable
    that is not set stays as ``$NAME``: the start-up check refuses it); '' stays '' (no log)."""
    if not value:
        return ""
    home = os.environ.get("ROS_HOME") or "~/.ros"
    value = re.sub(r"\$(\{ROS_HOME\}|ROS_HOME(?![A-Za-z0-9_]))", lambda _: home, value)
    return os.path.abspath(os.path.expanduser(os.path.expandvars(value)))


@dataclass(frozen=True)
class NodeConfig:
    graph_file: str
    arrival_radius: float
    start_tolerance: float
    stop_speed: float
    stop_time: float
    route_timeout: float
    clock_timeout: float
    path_timeout: float
    service_retries: int
    tick_period: float
    report_dir: str
    track_period: float
    route_solver: str
    route_time_limit: float
    seed: int
    frame_id: str
    mission: MissionConfig


_FLOAT = "float"
_INT = "int"
_BOOL = "bool"
_STR = "str"
_PARAMS = [
    # name, default, type, description, (lo, hi)
    ("graph_file", "", _STR, "mission graph GeoJSON; empty = the route planner's installed mission_graph.geojson", None),
    ("speed", 3.0, _FLOAT, "vehicle speed v [m/s] (eq. 4); the planners must plan at the same: their answers are checked, a 2 % difference is warned about", SPEED_RANGE),
    ("replan_rel_tol", 0.01, _FLOAT, "relative leg overrun tolerated before the replan flag [-]", (0.0, 10.0)),
    ("replan_abs_tol", 5.0, _FLOAT, "absolute leg overrun tolerated before the replan flag [s]", (0.0, 10000.0)),
    ("divert_margin", 30.0, _FLOAT, "on-time termination margin: go directly when fastest + margin > remaining [s]", (0.0, 100000.0)),
    ("route_reserve", 60.0, _FLOAT, "time withheld from the route planner's budget (planning waits) [s]", (0.0, 100000.0)),
    ("route_reserve_fraction", 0.04, _FLOAT, "fraction of the remaining time also withheld from plan_route (detour slack) [-]", (0.0, 0.5)),
    ("reserve_prior_time", 3600.0, _FLOAT, "prior weight of route_reserve_fraction in the measured overrun ratio that sets the detour slack [s]", (0.0, 1e6)),
    ("reclaim_slack", 60.0, _FLOAT, "ask plan_route again at a waypoint when the route leaves this much more unused time than when planned, 0 = never [s]", (0.0, 1e5)),
    ("blocked_holds", 10, _INT, "holds at a waypoint with no usable path out (then its blocked edges are released and a new route asked), 0 = fail at once [-]", (0, 100)),
    ("blocked_hold_time", 60.0, _FLOAT, "duration of each such hold [s] (mission time)", (0.0, 100000.0)),
    ("fill_slack", 0.0, _FLOAT, "ask plan_route again at a waypoint when the route leaves this much of the remaining time unused; the answer is used only if it collects more priority, 0 = never [s]", (0.0, 1e5)),
    ("optional_tasks", False, _BOOL, "ask plan_route for routes that may fly an edge without doing its task (PlanRoute.optional_tasks) [-]", None),
    ("skip_blocked_goals", True, _BOOL, "a leg goal (not the destination) covered by an obstacle that does not clear within the path planner's hold_short_wait (PlanPath.goal_blocked): stand off short of it (PlanPath.stand_off) and, still blocked there, end the leg with its task skipped; false = fly into the keep-out and do the task [-]", None),
    ("stand_off_destination", True, _BOOL, "the destination covered so: stand off short of it too, hold there blocked_hold_time at a time while the hold, the straight way in, divert_margin and one more blocked_hold_time fit the remaining time, then fly in on the least-violation path; false = fly in at once [-]", None),
    ("blocked_goal_wait", 300.0, _FLOAT, "before skipping a blocked goal's task, hold blocked_hold_time at a time in front of it and ask again, up to this much per leg, 0 = skip at once [s]", (0.0, 100000.0)),
    ("midleg_divert", True, _BOOL, "on-time termination during a leg: when a replanned path leaves no time for the way home from the leg goal, and the direct route home from the vehicle is shorter by more than divert_margin, end the leg there (task skipped) and go directly home [-]", None),
    ("path_outage_limit", 600.0, _FLOAT, "while plan_path goes unanswered (before a leg, or from where the vehicle stopped short mid-leg) the vehicle holds at most this much mission time from the first unanswered call, then the mission fails with the reason; 0 = until the destination no longer fits or the leg times out [s]", (0.0, 1e6)),
    ("path_retries", 1, _INT, "extra plan_path attempts for a leg without a usable path [-]", (0, 10)),
    ("max_path_failures", 3, _INT, "consecutive legs without a usable path before failing [-]", (1, 100)),
    ("leg_timeout_factor", 3.0, _FLOAT, "a leg fails after factor * expected + leg_timeout_abs [-]", (1.01, 100.0)),
    ("leg_timeout_abs", 600.0, _FLOAT, "see leg_timeout_factor [s]", (0.0, 100000.0)),
    ("override_reverse_edges", True, _BOOL, "send a flown corridor's measured time also for its reverse edge [-]", None),
    ("accept_violation", 15.0, _FLOAT, "on the last attempt a path with at most this violation is flown even if not collision free [m]", (0.0, 1000.0)),
    ("escape_violation", 60.0, _FLOAT, "after max_path_failures legs, a path with at most this violation is flown as an escape [m]", (0.0, 1000.0)),
    ("arrival_radius", 10.0, _FLOAT, "leg done within this distance of the leg goal [m]", (0.1, 1000.0)),
    ("start_tolerance", dec.START_TOLERANCE, _FLOAT, "a goal is refused when the vehicle's odometry is farther than this from its start waypoint [m]; 0 = no check", (0.0, 1e6)),
    ("stop_speed", 0.05, _FLOAT, "odom speed below which the vehicle counts as stopped [m/s]", (0.0, 10.0)),
    ("stop_time", 10.0, _FLOAT, "a vehicle that moved on its new path and then stayed stopped this long short of the leg goal gets a re-planned path [s] (mission/sim time)", (0.1, 10000.0)),
    ("route_timeout", 20.0, _FLOAT, "wall time to wait for a plan_route answer before a retry [s]", (0.1, 600.0)),
    ("path_timeout", 10.0, _FLOAT, "wall time to wait for a plan_path answer before a retry [s]", (0.1, 600.0)),
    ("clock_timeout", 30.0, _FLOAT, "wall time an accepted goal waits for the first /clock message (use_sim_time) "
     "and the first odometry before it is aborted [s]", (0.1, 600.0)),
    ("service_retries", 2, _INT, "extra service calls after a timeout [-]", (0, 20)),
    ("tick_period", 0.05, _FLOAT, "steady-clock period of the supervision timer while a goal is in hand "
     "(idle: 1 s) [s]", (0.005, 5.0)),
    ("report_dir", DEFAULT_REPORT_DIR, _STR, "directory for the Table 2 log (JSON + CSV); $ROS_HOME is ROS's "
     "home (~/.ros when unset), ~ and other $VARS are expanded; empty = do not write", None),
    ("track_period", 2.0, _FLOAT, "mission-time interval of the vehicle track rows written beside the Table 2 log "
     "(mission_NNN_track.csv: odometry, state, waypoints, time left) [s]; 0 = no track", (0.0, 3600.0)),
    ("route_solver", "", _STR, "solver asked of plan_route: bbo | exact | auto | '' (planner's parameter)", None),
    ("route_time_limit", 0.0, _FLOAT, "solver time limit asked of plan_route, 0 = planner's parameter [s]", (0.0, 600.0)),
    ("seed", -1, _INT, "seed sent to the planners (a leg's retry k sends seed + k), -1 = their own "
     "random streams [-]", (-1, 2 ** 31 - 1)),
    ("frame_id", "map", _STR, "world frame of paths and status", None),
]


class MissionManagerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.cfg = self._read_params()
        self._lock = threading.RLock()
        self._cb_services = ReentrantCallbackGroup()
        self._cb_action = ReentrantCallbackGroup()
        self._cb_timer = MutuallyExclusiveCallbackGroup()
        self._cb_topics = MutuallyExclusiveCallbackGroup()
        self.graph = None
        self.graph_error = ""
        self._load_graph()
        self.sm = MissionStateMachine(self.graph, self.cfg.mission) if self.graph is not None else None
        self.pub_status = self.create_publisher(MissionStatus, "mission/status", _latched(1))
        self.pub_flag = self.create_publisher(ReplanFlag, "mission/replan_flag", _latched(10))
        self.pub_path = self.create_publisher(Path, "local_path", _latched(1))
        # the route the mission flies (its own plan_route calls are queries: an answer it does
        # not adopt is not published, so sonar_sim places no obstacles on legs nobody flies)
        self.pub_route = self.create_publisher(Route, "route", _latched(1))
        self.create_subscription(Odometry, "odom", self._on_odom, ODOM_SUB_QOS, callback_group=self._cb_topics)
        self.create_subscription(Path, "path_planner/replanned_path", self._on_replanned, QoSProfile(depth=10),
                                 callback_group=self._cb_topics)
        self.create_subscription(Path, "path_planner/evasion_path", self._on_evasion, QoSProfile(depth=10),
                                 callback_group=self._cb_topics)
        self.create_subscription(PathReport, "path_report", self._on_path_report, QoSProfile(depth=50),
                                 callback_group=self._cb_topics)
        self.create_subscription(Float64, "mission/set_budget", self._on_budget, _latched(1),
                                 callback_group=self._cb_topics)
        self.cli_route = self.create_client(PlanRoute, "plan_route", callback_group=self._cb_services)
        self.cli_path = self.create_client(PlanPath, "plan_path", callback_group=self._cb_services)
        self._action = ActionServer(self, ExecuteMission, "execute_mission", execute_callback=self._execute,
                                    goal_callback=self._on_goal_request, cancel_callback=self._on_cancel_request,
                                    callback_group=self._cb_action)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # supervision at tick_period while a goal is in hand; idle, the status is republished once
        # a second (the 20 Hz tick of an idle manager was 1.6 CPU s a minute on a vehicle computer)
        self._tick = self.create_timer(self.cfg.tick_period, self._on_timer, callback_group=self._cb_timer,
                                       clock=self._steady)
        self._idle_tick = self.create_timer(IDLE_TICK, self._on_timer, callback_group=self._cb_timer,
                                            clock=self._steady)
        self._idle_tick.cancel()                # the first tick finds the manager idle and swaps them
        self._pending: dict | None = None          # in-flight service call
        self._leg_goal: np.ndarray | None = None
        self._depart = math.nan
        self._task_until = math.nan
        self._position: np.ndarray | None = None
        self._goal_handle = None
        self._done: threading.Event | None = None
        self._stop_reason = ""      # set by a SIGINT/SIGTERM (stop_for_signal)
        self._cancelled_early: set[bytes] = set()   # goal ids cancelled before their execute callback ran
        self._closing = False                  # destroy_node has begun
        self._execute_idle = threading.Event()  # no execute_mission callback is running
        self._execute_idle.set()
        self._waiting_goal: tuple[int, int, float] | None = None   # accepted, waiting for the clock
        self._waiting_since = math.nan
        self._clock_warned = False
        self._last_status = -1.0
        self._mission_no = 0
        self._report_stem: FsPath | None = None   # this mission's report files (chosen at the first save)
        self._saved_at = None                     # (rows, decisions) of the last save
        self._track = TrackLog(0.0)               # the running mission's vehicle track
        self._last_save = -math.inf               # steady time [s] of the last save
        self._last_track = -math.inf              # ... and of the last track append
        self.dropped_odom = 0
        self._writer = process_identity()     # in each saved log's meta (close_interrupted)
        self._odom_wall = -math.inf       # steady time [s] of the last odometry
        self._path_wall = -math.inf       # steady time [s] of the last local_path published
        self._moving_at = math.nan        # mission time [s] the vehicle last moved on the active path
        self._started = False             # it moved since the last local_path was published
        self._path_end = math.inf         # mission time [s] that path's flight time is over
        self._leg_from = None             # [m] where the active leg's first path starts
        self._recovered_at = -math.inf    # mission time [s] of the last stop report
        self.stop_recoveries = 0
        self.dropped_paths = 0
        # mid-leg replans: path_planner sends the path (replanned_path) and its numbers (path_report)
        # on two topics; whichever comes second completes the Table 2 B row (paired by flight time)
        self._midleg_reports: deque = deque(maxlen=8)   # reports not yet matched to a path
        self._midleg_rows: deque = deque(maxlen=8)      # (flight time, row) not yet reported
        graph = (f"mission graph {self.graph.n_nodes} nodes, {self.graph.n_edges} edges" if self.graph is not None
                 else "mission graph MISSING (every goal is rejected)")
        report = self._report_dir_problem()
        if report:      # said once here; no save tries it again (each would log the same error)
            self.cfg = replace(self.cfg, report_dir="")
        else:
            if self.cfg.report_dir:
                self._close_interrupted()
            report = (f"Table 2 log to {self.cfg.report_dir}" if self.cfg.report_dir
                      else "no Table 2 log (report_dir is empty)")
        self.get_logger().info(f"mission_manager ready: execute_mission action server, {graph}, {report}")
        self._publish_status()

    # ------------------------------------------------------------------ setup
    def _read_params(self) -> NodeConfig:
        vals = {}
        for name, default, kind, desc, rng in _PARAMS:
            d = ParameterDescriptor(description=desc)
            if kind == _FLOAT and rng:
                d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]), to_value=float(rng[1]))]
            if kind == _INT and rng:
                d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
            vals[name] = self.declare_parameter(name, default, d).value
        if str(vals["route_solver"]) not in ("", "bbo", "exact", "auto"):
            # else every plan_route call of the mission would be answered INVALID_REQUEST
            raise ValueError(f"parameter route_solver must be '', 'bbo', 'exact' or 'auto', "
                             f"got {vals['route_solver']!r}")
        # every MissionConfig field is a parameter of the same name
        cast = {_FLOAT: float, _INT: int, _BOOL: bool, _STR: str}
        kinds = {name: cast[kind] for name, _, kind, _, _ in _PARAMS}
        mission = MissionConfig(**{f.name: kinds[f.name](vals[f.name]) for f in fields(MissionConfig)})
        return NodeConfig(
            graph_file=str(vals["graph_file"]), arrival_radius=float(vals["arrival_radius"]),
            start_tolerance=float(vals["start_tolerance"]),
            stop_speed=float(vals["stop_speed"]), stop_time=float(vals["stop_time"]),
            route_timeout=float(vals["route_timeout"]), path_timeout=float(vals["path_timeout"]),
            clock_timeout=float(vals["clock_timeout"]),
            service_retries=int(vals["service_retries"]), tick_period=float(vals["tick_period"]),
            report_dir=resolve_report_dir(str(vals["report_dir"])), track_period=float(vals["track_period"]),
            route_solver=str(vals["route_solver"]),
            route_time_limit=float(vals["route_time_limit"]), seed=int(vals["seed"]),
            frame_id=str(vals["frame_id"]), mission=mission)

    def _close_interrupted(self) -> None:
        """A log left ``in_progress`` by a manager that died mid-mission (SIGKILL, power loss)
        is marked interrupted, with a warning naming it (``core.log.close_interrupted``)."""
        try:
            marked = close_interrupted(self.cfg.report_dir)
        except Exception as exc:  # noqa: BLE001 - a report directory never stops the manager
            self.get_logger().warning(f"cannot mark an interrupted mission log in {self.cfg.report_dir}: {exc}")
            return
        for path in marked:
            self.get_logger().warning(f"{path}: its mission manager ended mid-mission without writing the "
                                      "end; marked interrupted (meta interrupted: true, in_progress: false)")

    def _report_dir_problem(self) -> str:
        """Why the Table 2 log cannot be written to ``report_dir`` (it is created if missing),
        said once at start-up, or ''."""
        if not self.cfg.report_dir:
            return ""
        if "$" in self.cfg.report_dir:
            msg = f"report_dir {self.cfg.report_dir} names an environment variable that is not set"
        else:
            try:
                FsPath(self.cfg.report_dir).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                msg = f"cannot create report_dir {self.cfg.report_dir}: {exc}"
            else:
                if os.access(self.cfg.report_dir, os.W_OK | os.X_OK):
                    return ""
                msg = f"report_dir {self.cfg.report_dir} is not writable"
        self.get_logger().error(f"{msg}; no Table 2 log will be saved")
        return f"NO Table 2 log ({msg})"

    def _load_graph(self) -> None:
        from auv_route_planner.core.graph import load_geojson
        f = self.cfg.graph_file
        try:
            if not f:
                from ament_index_python.packages import get_package_share_directory
                f = str(FsPath(get_package_share_directory("auv_route_planner")) / "config" / "mission_graph.geojson")
            self.graph = load_geojson(f)
        except Exception as exc:  # noqa: BLE001 - reported, goals rejected
            self.graph_error = f"cannot load mission graph '{f}': {exc}"
            self.get_logger().error(self.graph_error)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ action
    def _on_goal_request(self, goal) -> GoalResponse:
        try:
            if self.sm is None:
                self._reject(self.graph_error)
                return GoalResponse.REJECT
            why = self.sm.validate_goal(goal.start_id, goal.target_id, goal.budget)
            with self._lock:
                if not why and self._stop_reason:
                    why = f"{self._stop_reason}: shutting down"
                if not why and self._done is not None and not self._done.is_set():
                    why = "a mission is already running"
                if not why:
                    why = dec.start_refusal(self._position, self.graph, int(goal.start_id), self.cfg.start_tolerance)
                if not why:   # reserved now: a second goal before this one executes is refused
                    self._done = threading.Event()
            if why:
                self._reject(why)
                return GoalResponse.REJECT
            return GoalResponse.ACCEPT
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"goal check failed: {exc}")
            return GoalResponse.REJECT

    def _reject(self, why: str) -> None:
        """Log a rejected goal and say why on ``mission/status`` (its ``message``): the action
        protocol carries no reason to the client (``mission_goal`` prints it from there)."""
        self.get_logger().warn(f"goal rejected: {why}")
        self._publish_status(message=f"goal rejected: {why}")

    def _start_when_clock(self) -> None:
        """Start the accepted mission once the clock runs and the vehicle's position is known
        (caller holds the lock). Under ``use_sim_time`` the clock reads 0 until the first
        ``/clock`` message: a mission started then would be charged all the simulated time
        before that message (the mission clock jumps), so it waits; and without odometry the
        start check (``start_tolerance``) cannot be made and no leg could ever be seen to end.
        Either wait ends the goal ABORTED with the reason after ``clock_timeout`` seconds; a
        vehicle that is then too far from the start waypoint ends it so too."""
        if self._waiting_goal is None:
            return
        now = self._now()
        no_fix = self._position is None and self.cfg.start_tolerance > 0.0
        if (now <= 0.0 or no_fix) and self._steady_now() - self._waiting_since < self.cfg.clock_timeout:
            if not self._clock_warned:
                self._clock_warned = True
                self.get_logger().info(
                    "mission accepted, waiting for /clock (use_sim_time is set and no clock message has arrived: "
                    "is vehicle_sim running?)" if now <= 0.0 else
                    "mission accepted, waiting for the first odometry on odom (the start check needs the "
                    "vehicle's position: is its driver running?)")
            return
        if now <= 0.0:
            why = (f"no /clock message within {self.cfg.clock_timeout:.1f} s of the goal (use_sim_time is set: "
                   f"is vehicle_sim running?)")
        elif no_fix:
            why = (f"no odometry on odom within {self.cfg.clock_timeout:.1f} s of the goal: the vehicle's position "
                   f"is unknown (is its driver running? start_tolerance 0 starts without it)")
        else:       # the goal's start check, again with the position now known
            why = dec.start_refusal(self._position, self.graph, self._waiting_goal[0], self.cfg.start_tolerance) or ""
        self._begin(now, why)

    def _begin(self, now: float, abort: str = "") -> None:
        """Hand the accepted goal to the state machine (caller holds the lock): the mission starts,
        or with ``abort`` it ends at once with that reason."""
        start = self._waiting_goal[0]
        off = dec.start_offset(self._position, self.graph, start) if not abort and self.graph is not None \
            and self.graph.has_node(start) else None
        if off is not None and off > self.cfg.arrival_radius:     # within start_tolerance, not at the waypoint
            self.get_logger().warn(f"the vehicle is {off:.0f} m from start waypoint {start} (within "
                                   f"start_tolerance {self.cfg.start_tolerance:g} m): the first leg is "
                                   f"flown from where the vehicle is, not from the waypoint")
        self._dispatch(GoalReceived(now, *self._waiting_goal, abort=abort))
        self._waiting_goal = None

    def _on_cancel_request(self, goal_handle) -> CancelResponse:
        try:
            with self._lock:
                if self.sm is not None and self._goal_handle is goal_handle:
                    if self._waiting_goal is not None:      # cancelled before the clock ran
                        self._begin(self._now(), abort="cancelled by the client")
                    else:
                        self._dispatch(Cancel(self._now(), reason="cancelled by the client"))
                else:   # accepted and its execute callback not run yet (rclpy takes a goal and a
                    #     cancel in one pass): _run_goal ends it at once
                    self._cancelled_early.add(bytes(goal_handle.goal_id.uuid))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"cancel failed: {exc}")
        return CancelResponse.ACCEPT

    def stop_for_signal(self, signame: str, wait: float = 3.0) -> None:
        """On SIGINT/SIGTERM, before the context goes down (``run_node(on_signal=)``): a mission
        in progress is aborted as a cancel is - the vehicle is sent a stop (hold) path, the goal
        ends ABORTED with the reason, the Table 2 log is written. Then it waits at most ``wait``
        wall seconds for the execute callback to end, and ``RESULT_GRACE`` more: rclpy's action
        server sends the result from a task of the executor after the callback has returned (a
        review measured the client without its result in 3 of 4 runs when the node went down at
        once). A goal accepted whose execute callback has not run yet ends at once when it runs
        (it was lost without a word), and no goal is accepted after the signal."""
        why = f"mission_manager stopped by {signame}"
        with self._lock:
            self._stop_reason = why
            done = self._done
            if self._goal_handle is None or self.sm is None:
                if done is None or done.is_set():
                    return      # idle
            elif self._waiting_goal is not None:
                self._begin(self._now(), abort=why)
            elif self.sm.state not in smod.TERMINAL:
                st = self.sm.status()
                self.get_logger().warn(f"{why} mid-mission in state {st.state_name} at waypoint "
                                       f"{st.current_node_id} with {st.remaining_time:.1f} s left: the vehicle "
                                       f"is told to stop and the goal is aborted")
                self._dispatch(Cancel(self._now(), reason=why))
        if done is not None and done.wait(wait) and self._execute_idle.wait(wait):
            time.sleep(RESULT_GRACE)

    def destroy_node(self):
        """End a running ``execute_mission`` callback first (its goal is aborted while the action
        server still exists), then destroy the node."""
        self._closing = True
        with self._lock:
            done = self._done
        if done is not None:
            done.set()
            self._execute_idle.wait(2.0)
        return super().destroy_node()

    def _execute(self, goal_handle):
        # A plain callback that blocks its pool thread on an Event. An ``async`` callback awaiting
        # a Future for the whole mission made rclpy 7.1's MultiThreadedExecutor spin on it: it
        # yields a waiting task on every pass and keeps a copy per pass in its list of futures
        # (measured: 45.7 s of CPU in one 88 s mission, 30 s of it in Task.done()).
        self._execute_idle.clear()
        try:
            return self._run_goal(goal_handle)
        finally:
            self._execute_idle.set()

    def _run_goal(self, goal_handle):
        result = ExecuteMission.Result()
        with self._lock:
            done = self._done       # made when the goal was accepted
            self._goal_handle = goal_handle
            self._mission_no += 1
            self._report_stem, self._saved_at = None, None
            self._track = TrackLog(self.cfg.track_period if self.cfg.report_dir else 0.0)
            g = goal_handle.request
            self._waiting_goal = (int(g.start_id), int(g.target_id), float(g.budget))
            self._waiting_since = self._steady_now()
            self._idle_tick.cancel()
            self._tick.reset()
            if self.executor is not None:
                self.executor.wake()            # its wait may be on the idle tick's second
            self._clock_warned = False
            early = bytes(goal_handle.goal_id.uuid) in self._cancelled_early or goal_handle.is_cancel_requested
            self._cancelled_early.clear()
            if early or self._stop_reason:      # cancelled, or the node stopped, since its acceptance
                self._begin(self._now(), abort=self._stop_reason or "cancelled by the client")
            else:
                self._start_when_clock()
        while not done.wait(0.2) and self.context.ok():
            pass
        if self._closing or not self.context.ok():     # the node goes away mid-mission
            with self._lock:
                if self._waiting_goal is not None:
                    # never started (no /clock yet): no log of it to keep; the machine still holds
                    # the previous mission's, which is already saved under its own name
                    start, target, budget = self._waiting_goal
                    self.get_logger().warn(f"stopped before the mission {start}->{target} ({budget:.1f} s) "
                                           f"started: no /clock message had arrived; no report written")
                else:
                    if self.sm.state not in smod.TERMINAL:
                        # (SIGINT/SIGTERM: the context is down, nothing can be published) the log is
                        # written with what the mission had done and where it stood
                        st = self.sm.status()
                        self.sm.log.meta.update(stopped=f"mission_manager stopped mid-mission in state {st.state_name} "
                                                        f"at waypoint {st.current_node_id} with {st.remaining_time:.1f} s "
                                                        f"left; the vehicle was not told")
                    self._write_report()
                self._goal_handle = None
            try:
                goal_handle.abort()
            except Exception:  # noqa: BLE001 - the context is already down: nobody to tell
                pass
            return result
        with self._lock:
            res = self.sm.result()
            conv.fill_result(result, res, self.graph)
            self._write_report()
            state = self.sm.state
            if self._goal_handle is goal_handle:    # (not a next goal's, accepted meanwhile)
                self._goal_handle = None
        if state == smod.State.ABORTED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif res.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    # ------------------------------------------------------------------ dispatch
    def _dispatch(self, event) -> None:
        """Feed one event to the machine and execute its commands (caller holds the lock)."""
        self._execute_all(list(self.sm.handle(event)))
        self._publish_status()

    def _execute_all(self, pending: list) -> None:
        """Execute the machine's commands in order, and the ones they return; a command that
        fails is logged and the rest still run."""
        while pending:
            cmd = pending.pop(0)
            try:
                pending.extend(self._run(cmd))
            except Exception as exc:  # noqa: BLE001 - a driver error ends the mission with a reason
                self.get_logger().error(f"command {type(cmd).__name__} failed: {exc}")

    def _run(self, cmd) -> list:
        now = self._now()
        if isinstance(cmd, RequestRoute):
            req = PlanRoute.Request()
            req.start_id, req.target_id = int(cmd.start_id), int(cmd.target_id)
            req.available_time = float(cmd.available_time)
            req.excluded_edge_ids = [int(e) for e in cmd.excluded_edge_ids]
            req.override_edge_ids = [int(e) for e in cmd.override_edge_ids]
            req.override_edge_times = [float(t) for t in cmd.override_edge_times]
            req.optional_tasks = bool(cmd.optional_tasks)
            req.query_only = True
            req.solver = self.cfg.route_solver
            req.time_limit = self.cfg.route_time_limit
            req.seed = self.cfg.seed
            self._call("route", self.cli_route, req, cmd.request_id, self.cfg.route_timeout)
            self.get_logger().info(f"plan_route #{cmd.call_no}: {cmd.start_id}->{cmd.target_id} "
                                   f"available {cmd.available_time:.1f} s, {len(cmd.excluded_edge_ids)} excluded ({cmd.reason})")
            return []
        if isinstance(cmd, RequestPath):
            req = PlanPath.Request()
            start = dec.path_start(cmd.start, self._position, self.cfg.arrival_radius)
            req.start, req.goal = conv.point(start), conv.point(cmd.goal)
            req.departure_time = conv.sec_to_time(0.0)      # zero = the planner's now (the call takes time)
            req.expected_time = float(cmd.expected_time)
            req.edge_id = int(cmd.edge_id)
            req.seed = -1 if self.cfg.seed < 0 else self.cfg.seed + int(cmd.attempt)
            req.stand_off = bool(cmd.stand_off)
            self._call("path", self.cli_path, req, cmd.request_id, self.cfg.path_timeout)
            return []
        if isinstance(cmd, AnnounceRoute):
            self.pub_route.publish(conv.route_msg(cmd.route, cmd.route_id, self.graph,
                                                  self.get_clock().now().to_msg(), self.cfg.frame_id))
            return []
        if isinstance(cmd, FlyPath):
            self._leg_goal = np.asarray(cmd.goal, float)
            if not cmd.midleg:
                self._depart = now
                self._leg_from = np.asarray(cmd.path.points[0], float)
            self._path_published(now, float(cmd.path.flight_time))
            self.pub_path.publish(conv.path_msg(cmd.path, now, self.cfg.frame_id))
            return []
        if isinstance(cmd, PerformTask):
            self._task_until = float(cmd.until)
            return []
        if isinstance(cmd, RaiseReplanFlag):
            self.pub_flag.publish(conv.replan_flag_msg(cmd, self.get_clock().now().to_msg(), self.cfg.frame_id))
            self.get_logger().info(f"replan flag at {cmd.at_node_id}: {cmd.reason}")
            return []
        if isinstance(cmd, StopVehicle):
            self._leg_goal = None
            if self._position is not None:
                self._path_published(now)
                self.pub_path.publish(conv.hold_path_msg(self._position, now, self.cfg.frame_id))
            return []
        if isinstance(cmd, Finish):
            self._leg_goal = None
            self._pending = None
            self._task_until = math.nan      # a mission ended during a task or hold leaves none
            self.get_logger().info(f"mission finished: success={cmd.success}: {cmd.reason}")
            try:
                # the latched local_path becomes "no path: hold where you are", so a follower that
                # (re)starts after the mission never flies its last leg or its hold point
                self.pub_path.publish(conv.empty_path_msg(now, self.cfg.frame_id))
            finally:            # the goal is answered whatever the publish did
                if self._done is not None:
                    self._done.set()
            return []
        return []

    def _steady_now(self) -> float:
        """Steady (wall) clock [s]: timeouts and periods that must not follow the sim clock."""
        return self._steady.now().nanoseconds * 1e-9

    def _path_published(self, now: float, flight_time: float = math.inf) -> None:
        """A new local_path restarts the stop detection: the vehicle must first move on it, or its
        ``flight_time`` [s] pass (a path too short to show in odometry at 200x, down to two equal
        points: the path planner holding the vehicle short of a goal inside a keep-out)."""
        self._started = False
        self._moving_at = now
        self._path_wall = self._steady_now()
        self._path_end = now + (flight_time if math.isfinite(flight_time) and flight_time >= 0 else math.inf)

    def _call(self, kind: str, client, req, request_id: int, timeout: float, attempt: int = 0) -> None:
        """Start a service call; it is sent as soon as the server is matched (a request sent
        before DDS matched client and server is lost), the timeout runs from the call."""
        steady = self._steady_now()
        self._pending = {"kind": kind, "client": client, "req": req, "id": request_id, "future": None,
                         "deadline": steady + timeout, "timeout": timeout, "attempt": attempt, "t_sent": steady}
        self._send_if_ready(self._pending)

    def _send_if_ready(self, p: dict) -> None:
        if p["future"] is not None or not p["client"].service_is_ready():
            return
        fut = p["client"].call_async(p["req"])
        p["future"] = fut
        kind, rid = p["kind"], p["id"]
        fut.add_done_callback(lambda f, kind=kind, rid=rid: self._on_response(kind, rid, f))

    def _on_response(self, kind: str, request_id: int, fut) -> None:
        try:
            with self._lock:
                p = self._pending
                if p is None or p["id"] != request_id or p["future"] is not fut:
                    return                      # a timed-out call answered late
                self._pending = None
                try:
                    resp = fut.result()
                except Exception as exc:  # noqa: BLE001
                    resp, err = None, str(exc)
                now = self._now()
                if kind == "route":
                    if resp is None:
                        self._dispatch(RouteAnswer(now, request_id, smod.ERR_TIMEOUT, f"plan_route failed: {err}"))
                        return
                    info = conv.route_info_from_msg(resp.route, resp.planning_time, resp.solver_used,
                                                    resp.optimality_gap)
                    self._keep_convergence("route", resp.convergence)
                    if int(resp.error_code) in smod.ERR_UNKNOWN_IDS:    # a configuration error: said loud
                        self.get_logger().error(f"plan_route answered error {resp.error_code}: {resp.error_msg}"
                                                f"{dec.GRAPH_MISMATCH_HINT}")
                    self._dispatch(RouteAnswer(now, request_id, int(resp.error_code), resp.error_msg,
                                               route=info if resp.error_code == 0 else None,
                                               cpu_time=float(resp.planning_time)))
                    if info is not None and resp.error_code == 0:
                        self._check_speed("plan_route", lambda: dec.route_speed(
                            self.graph, info, p["req"].override_edge_ids))
                else:
                    if resp is None:
                        self._dispatch(PathAnswer(now, request_id, smod.ERR_TIMEOUT, f"plan_path failed: {err}"))
                        return
                    info = conv.path_info_from_msg(resp.path, resp.violation, resp.valid, resp.cost,
                                                   resp.planning_time, resp.min_clearance, resp.flight_time,
                                                   resp.length, resp.goal_blocked)
                    self._keep_convergence("path", resp.convergence)
                    self._dispatch(PathAnswer(now, request_id, int(resp.error_code), resp.error_msg, path=info))
                    if info is not None and resp.error_code == 0:
                        self._check_speed("plan_path", lambda: dec.path_speed(info.points, info.times))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"{kind} response handling failed: {exc}")

    def _check_speed(self, service: str, speed) -> None:
        """Say once a mission, in a warning and the log's meta ``speed_disagreements`` (the mission's
        log: the services already said), that the answers of ``service`` were made at another
        speed than the manager's (``speed()``: theirs; after the answer was dispatched; caller
        holds the lock)."""
        if service in self.sm.log.meta.get("speed_disagreements", {}):
            return
        try:
            measured = float(speed())
            text = dec.speed_disagreement(service, measured, self.cfg.mission.speed)
        except Exception as exc:  # noqa: BLE001 - a check, never in the way of the answer
            self.get_logger().error(f"{service} speed check failed: {exc}")
            return
        if text is not None:
            self.get_logger().warning(text)
            self.sm.log.meta.setdefault("speed_disagreements", {})[service] = round(measured, 3)

    # ------------------------------------------------------------------ inputs
    def _on_odom(self, msg: Odometry) -> None:
        """One odometry sample: the vehicle's position, a track row, the stop evidence, and the
        leg's end (arrival, or a stop short of the leg goal)."""
        self._odom_wall = self._steady_now()
        try:
            p = msg.pose.pose.position
            pos = np.array([p.x, p.y, p.z], float)
            if not position_ok(pos):
                self.dropped_odom += 1          # NaN, or farther than any mission area (1e7 m)
                return
            v = msg.twist.twist.linear
            speed = math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)
            frame = msg.header.frame_id
            if frame and frame != self.cfg.frame_id:    # no TF here: taken as it is, said
                self.get_logger().warn(f"odom is in frame '{frame}', the stack's world frame (frame_id) is "
                                       f"'{self.cfg.frame_id}': its positions are taken as {self.cfg.frame_id} "
                                       f"NED coordinates (no TF lookup; docs/integration.md 2)",
                                       throttle_duration_sec=30.0)
            with self._lock:
                self._position = pos
                now = self._now()
                self._track_odom(now, pos, msg)
                if not math.isfinite(speed):    # no speed in it: no evidence of a stop either
                    self._moving_at = now
                elif speed >= self.cfg.stop_speed:
                    self._moving_at = now
                    self._started = True
                self._leg_progress(now, pos, msg.header.stamp)
        except Exception as exc:  # noqa: BLE001
            self.dropped_odom += 1
            self.get_logger().warn(f"odom dropped: {exc}")

    def _track_odom(self, now: float, pos: np.ndarray, msg: Odometry) -> None:
        """A row of the mission's track (``<stem>_track.csv``) every ``track_period`` while a
        goal is in hand. Under the lock."""
        if not self._track.due(now) or self.sm is None or self._waiting_goal is not None \
                or self._goal_handle is None or self.sm.state in smod.TERMINAL:
            return
        st = self.sm.status()       # its times are those of the last decision: now's here
        vel = odom_world_velocity(msg)      # the twist is in child_frame_id (REP 105)
        self._track.add(now, now - self.sm.t0, pos, vel, st.state_name, st.current_node_id,
                        st.next_node_id, dec.update_remaining(self.sm.budget, self.sm.t0, now))

    def _leg_progress(self, now: float, pos: np.ndarray, stamp) -> None:
        """While a leg is flown (no task under way): the arrival within ``arrival_radius`` of the
        leg goal, at the odometry's ``stamp`` (builtin_interfaces Time, converted only then), or
        a stop short of it for ``stop_time``. Under the lock."""
        if self.sm is None or self.sm.state != smod.State.FOLLOWING or self._leg_goal is None \
                or math.isfinite(self._task_until):
            return
        dist = float(np.linalg.norm(pos - self._leg_goal))
        # stopped = moved on the path last published, then held for stop_time (mission time)
        stopped = (self._started or now >= self._path_end) and now - self._moving_at > self.cfg.stop_time
        if stopped and dist > self.cfg.arrival_radius and now - self._recovered_at > self.cfg.stop_time:
            # short of the leg goal (a path that does not end there): never an unchecked
            # straight line; the state machine asks plan_path from here to the leg goal
            self._recovered_at = now
            self.stop_recoveries += 1
            self.get_logger().warn(f"vehicle stopped {dist:.1f} m from the leg goal for "
                                   f"{now - self._moving_at:.1f} s; requesting a path from its position")
            self._dispatch(VehicleStopped(now, position=(float(pos[0]), float(pos[1]), float(pos[2]))))
            return
        if dist <= self.cfg.arrival_radius:
            self._leg_goal = None
            t = dec.arrival_time(conv.time_to_sec(stamp), self._depart, now)
            self._dispatch(LegArrived(t, flight_time=t - self._depart))

    def _on_replanned(self, msg: Path) -> None:
        try:
            info = conv.path_info_from_msg(msg)
            with self._lock:
                if info is None or self.sm is None or self.sm.state != smod.State.FOLLOWING or self._leg_goal is None:
                    self.dropped_paths += 1
                    return
                if not dec.replan_is_for_leg(info.points[-1], self._leg_from, self._leg_goal, 4 * self.cfg.arrival_radius):
                    self.dropped_paths += 1      # not for the active leg
                    return
                report = next((r for r in self._midleg_reports if _same_flight(r.flight_time, info.flight_time)), None)
                if report is not None:
                    self._midleg_reports.remove(report)
                    info = conv.path_info_from_msg(msg, **_report_fields(report))
                n_rows = len(self.sm.log.paths)
                self._dispatch(MidLegReplan(self._now(), path=info))
                if report is None and len(self.sm.log.paths) > n_rows:
                    self._midleg_rows.append((info.flight_time, self.sm.log.paths[-1]))
        except Exception as exc:  # noqa: BLE001
            self.dropped_paths += 1
            self.get_logger().warn(f"replanned path dropped: {exc}")

    def _keep_convergence(self, planner: str, history) -> None:
        """A plan's BBO convergence (best cost per iteration) into the mission log's meta
        (``route_convergence`` / ``path_convergence``, one list per plan; the main job's
        convergence plot). Caller holds the lock."""
        if self.sm is not None and len(history):
            self.sm.log.meta.setdefault(f"{planner}_convergence", []).append([float(v) for v in history])

    def _on_path_report(self, msg: PathReport) -> None:
        """The numbers of a mid-leg replan: fill its Table 2 B row (logged when the path came
        first), else keep them for the path."""
        try:
            if not msg.replanned_midleg:
                return
            with self._lock:
                self._keep_convergence("path", msg.convergence)
                hit = next((x for x in self._midleg_rows if _same_flight(x[0], msg.flight_time)), None)
                if hit is None:
                    self._midleg_reports.append(msg)
                    return
                self._midleg_rows.remove(hit)
                f = _report_fields(msg)
                hit[1].set_planner_figures(f["violation"], f["valid"], f["cost"], f["cpu_time"])
        except Exception as exc:  # noqa: BLE001 - a callback never raises (malformed message)
            self.get_logger().warn(f"path_report dropped: {exc}", throttle_duration_sec=5.0)

    def _on_evasion(self, msg: Path) -> None:
        """A hold-guard retreat from the path planner (the vehicle holds still and a predicted
        keep-out comes over it); the state machine flies it in FOLLOWING only."""
        try:
            info = conv.path_info_from_msg(msg)
            with self._lock:
                if info is None or self.sm is None:
                    self.dropped_paths += 1
                    return
                n = self.sm.evasions
                self._dispatch(Evade(self._now(), path=info,
                                     reason=f"hold-guard retreat of {info.length:.0f} m from the path planner"))
                if self.sm.evasions == n:
                    self.dropped_paths += 1
                else:
                    self.get_logger().warn(f"evasion {self.sm.evasions}: flying a {info.length:.0f} m retreat "
                                           "from a predicted keep-out")
        except Exception as exc:  # noqa: BLE001
            self.dropped_paths += 1
            self.get_logger().warn(f"evasion path dropped: {exc}")

    def _on_budget(self, msg: Float64) -> None:
        try:
            with self._lock:
                if self.sm is not None:
                    self._dispatch(BudgetChanged(self._now(), budget=float(msg.data)))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().warn(f"budget message dropped: {exc}")

    def _on_timer(self) -> None:
        try:
            with self._lock:
                if self.sm is None:             # no graph: every goal is refused
                    self._go_idle()
                    return
                self._start_when_clock()
                steady = self._steady_now()
                p = self._pending
                if p is not None and p["future"] is None:
                    self._send_if_ready(p)
                if p is not None and steady > p["deadline"] and (p["future"] is None or not p["future"].done()):
                    if p["future"] is not None:
                        p["client"].remove_pending_request(p["future"])
                    # say whether the server is there at all: a dead planner node is not a slow one
                    gone = "" if p["client"].service_is_ready() else \
                        f" - no plan_{p['kind']} server, is {p['kind']}_planner running?"
                    if p["attempt"] < self.cfg.service_retries:
                        note = f"plan_{p['kind']} timed out{gone}; retry {p['attempt'] + 1} of {self.cfg.service_retries}"
                        self.get_logger().warn(note)
                        self._call(p["kind"], p["client"], p["req"], p["id"], p["timeout"], p["attempt"] + 1)
                        self._pending["note"] = note        # on every status until the call ends
                        self._publish_status()
                    else:
                        self._pending = None
                        ev = RouteAnswer if p["kind"] == "route" else PathAnswer
                        why = f"plan_{p['kind']} timed out after {p['attempt'] + 1} calls{gone}"
                        self.get_logger().warn(why)
                        self._dispatch(ev(self._now(), p["id"], smod.ERR_TIMEOUT, why))
                now = self._now()
                # (1 us of slack: vehicle_sim stops its clock at the task's end, and the /clock
                # stamp, rounded to the nanosecond, can read a hair before it)
                if math.isfinite(self._task_until) and now + 1e-6 >= self._task_until:
                    # the task ended at its `until` (mission time); this tick only sees it up to
                    # tick_period x the sim's time scale later (10 s at 200x), time the mission
                    # did not spend on the task: a main-job mission whose last task at the
                    # destination fitted by a few seconds was charged it and ended 4.0 s over
                    until, self._task_until = self._task_until, math.nan
                    self._dispatch(TaskCompleted(until))
                if self.sm.state in (smod.State.PLANNING_ROUTE, smod.State.PLANNING_PATH,
                                     smod.State.FOLLOWING, smod.State.REPLANNING):
                    out = list(self.sm.handle(Tick(now)))
                    if out:
                        self._execute_all(out)
                        self._publish_status()
                silent = steady - max(self._odom_wall, self._path_wall)
                if self.sm.state == smod.State.FOLLOWING and silent > ODOM_SILENCE:
                    self.get_logger().warn(f"no odometry on odom for {silent:.0f} s (wall) while following: the "
                                           "manager cannot see the vehicle arrive (is its driver running?)",
                                           throttle_duration_sec=10.0)
                idle = self._goal_handle is None and self._waiting_goal is None and self._pending is None
                if idle or steady - self._last_status >= 1.0:     # (idle: the heartbeat every IDLE_TICK)
                    self._publish_status()
                if self._goal_handle is not None and self._waiting_goal is None and \
                        self._save_marker() != self._saved_at and steady - self._last_save >= SAVE_PERIOD:
                    self._save_report(final=False)       # a killed manager loses at most SAVE_PERIOD of its log
                elif self._track.rows and steady - self._last_track >= SAVE_PERIOD:
                    self._append_track(final=False)      # the track alone: one append
                if idle:
                    self._go_idle()
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"timer failed: {exc}")

    def _go_idle(self) -> None:
        """No goal in hand: the IDLE_TICK timer instead of the tick_period one (caller holds the
        lock; ``_run_goal`` swaps them back)."""
        if not self._tick.is_canceled():
            self._tick.cancel()
            self._idle_tick.reset()

    # ------------------------------------------------------------------ outputs
    def _publish_status(self, message: str | None = None) -> None:
        """Publish ``mission/status`` (and the running goal's feedback); ``message`` replaces the
        status message, and such a status is not sent as feedback (it is not the goal's event)."""
        if self.sm is None:
            st = smod.MissionStatusInfo(smod.State.IDLE, "IDLE", 0, 0, 0.0, 0.0, 0.0, 0, 0, 0, 0, 0.0, (), (),
                                        self.graph_error)
        else:
            st = self.sm.status()
        msg = conv.status_msg(st, self.get_clock().now().to_msg(), self.cfg.frame_id)
        # when the task or hold in progress ends (0: none): vehicle_sim runs its fast clock only up
        # to it, so that the supervision tick does not see it ended up to tick_period x time_scale late
        if self.sm is not None and self.sm.state == smod.State.FOLLOWING and math.isfinite(self._task_until):
            msg.task_end_time = self._task_until
        if message is not None:
            msg.message = message
        elif self._pending is not None and "note" in self._pending:     # a planner call being retried
            msg.message = f"{msg.message} [{self._pending['note']}]" if msg.message else self._pending["note"]
        self.pub_status.publish(msg)
        self._last_status = self._steady_now()
        gh = self._goal_handle
        if gh is not None and message is None:
            try:
                fb = ExecuteMission.Feedback()
                fb.status = msg
                gh.publish_feedback(fb)
            except Exception:  # noqa: BLE001 - goal already finished
                pass

    def _write_report(self) -> None:
        """The mission's end: the Table 2 log printed and saved (``_save_report``)."""
        self.get_logger().info("Table 2 log\n" + self._save_report(final=True))

    def _save_marker(self) -> tuple[int, int]:
        """What a save of the log would change: its rows and the machine's decisions (a leg's
        times and a budget change update the log without a new row, and each is a decision)."""
        return len(self.sm.log.routes) + len(self.sm.log.paths), len(self.sm.trace)

    def _save_report(self, final: bool) -> str:
        """Write the mission's log to ``report_dir`` (``mission_NNN.json`` + CSV, each replaced
        atomically; meta ``in_progress`` until ``final``); returns the tables as text. During the
        mission the timer saves it every ``SAVE_PERIOD`` s when it changed, over the same files
        (unindented JSON: 15 ms for a whole mission's log, under the node's lock)."""
        log = self.sm.log
        r = self.sm.result()
        summary = r.summary()
        if not summary["reason"] and log.meta.get("stopped"):
            summary["reason"] = log.meta["stopped"]     # stopped mid-mission: say so, not ''
        # the writer, for close_interrupted: a manager started after this one was killed marks it
        log.meta.update(mode="ros", **summary, **self.sm.counters(), in_progress=not final, writer=self._writer)
        self._saved_at = self._save_marker()
        self._last_save = self._steady_now()
        text = log.format_tables() if final else ""
        if not self.cfg.report_dir:
            return text
        try:
            stem = self._stem()
            log.to_json(stem.with_suffix(".json"), indent=2 if final else None)
            log.save_csv(stem)
            if final:
                text += (f"\nreport: {stem}.json, {stem}_routes.csv, _paths.csv"
                         + (", _track.csv" if self._track.period > 0.0 else ""))
        except OSError as exc:
            self.get_logger().error(f"cannot write report to {self.cfg.report_dir}: {exc}", throttle_duration_sec=60.0)
        self._append_track(final)
        return text

    def _stem(self) -> FsPath:
        """This mission's report files without their suffixes, chosen at the first save: the
        first ``mission_NNN`` whose JSON is not there (a restarted node never writes over an
        earlier report)."""
        if self._report_stem is None:
            d = FsPath(self.cfg.report_dir)
            d.mkdir(parents=True, exist_ok=True)
            stem = d / f"mission_{self._mission_no:03d}"
            while stem.with_suffix(".json").exists():
                self._mission_no += 1
                stem = d / f"mission_{self._mission_no:03d}"
            self._report_stem = stem
        return self._report_stem

    def _append_track(self, final: bool) -> None:
        """Append the track's new rows to ``<stem>_track.csv`` (synced to disk at the end only;
        during the mission every ``SAVE_PERIOD`` s, so a killed manager loses at most that)."""
        self._last_track = self._steady_now()
        if self._track.period <= 0.0:      # no track, or no report_dir (a TrackLog(0) then)
            return
        try:
            stem = self._stem()
            self._track.append_csv(stem.with_name(stem.name + "_track.csv"), sync=final)
        except OSError as exc:
            self.get_logger().error(f"cannot write the track to {self.cfg.report_dir}: {exc}", throttle_duration_sec=60.0)


def executor_for(node: MissionManagerNode) -> OffloadingExecutor:
    """The manager's executor: subscriptions, timers and service responses on the spin thread;
    the ``execute_mission`` callback (it blocks for the whole mission) and the done callbacks of
    the planner calls on two pool threads."""
    return OffloadingExecutor(tasks=True, workers=2, context=node.context)


def _same_flight(a: float, b: float) -> bool:
    """A replanned path and its PathReport carry the same planned flight time [s]."""
    return math.isfinite(a) and math.isfinite(b) and abs(float(a) - float(b)) <= 1e-6 * max(1.0, abs(float(b)))


def _report_fields(r: PathReport) -> dict:
    v = float(r.violation)
    return dict(violation=v, valid=bool(v <= 0.0), cost=float(r.cost), cpu_time=float(r.cpu_time),
                min_clearance=float(r.min_clearance))


def main(args=None) -> None:
    """Jazzy main (:func:`auv_common.node_main.run_node`): a bad parameter exits 2; SIGINT /
    SIGTERM abort a mission in progress (:meth:`MissionManagerNode.stop_for_signal`) before the
    node goes down."""
    run_node(MissionManagerNode, args, name="mission_manager", executor=executor_for,
             on_signal=lambda node, signame: node.stop_for_signal(signame))


if __name__ == "__main__":
    main()
