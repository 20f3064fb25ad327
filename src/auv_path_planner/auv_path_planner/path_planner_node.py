"""Node ``path_planner``: the ``plan_path`` service, path reports, markers, mid-leg replanning.

Subscribes ``obstacles/tracks`` (auv_interfaces/ObstacleTracks; each track is predicted with the
estimator's own ``process_noise``/``position_diffusion``, the ``track_*`` parameters being only the
fallback for tracks that do not carry them), ``obstacles/known`` (ObstacleTracks, transient local:
the chart of obstacles known before the mission, planned around together with the tracks) and
``odom`` (nav_msgs/Odometry);
serves ``plan_path`` (auv_interfaces/srv/PlanPath); publishes ``path_report``
(auv_interfaces/PathReport, one per plan), ``path_planner/markers`` (MarkerArray) and
``path_planner/replanned_path`` (nav_msgs/Path) when the active leg is replanned because new tracks
make its remaining part violate a keep-out at its passing times, ``path_planner/evasion_path``
(nav_msgs/Path) when the hold guard moves a vehicle that holds still out of the way of a predicted
keep-out (``core.retreat``; not while ``mission/status`` says no mission runs or its manager is
gone), and
``path_planner/busy``
(std_msgs/Bool, transient local: true while a plan is being computed, for a simulator that runs
faster than real time - vehicle_sim then slows its clock so that a plan costs the mission the time
it would cost on the vehicle). Planning and the replan checks
run in one mutually exclusive callback group, on the worker thread of an
:class:`~auv_common.node_main.OffloadingExecutor`; subscriptions and the diagnostics timer
run on the spin thread, so tracks, odometry and ``/clock`` keep arriving while a plan computes.
(A SingleThreadedExecutor used half the CPU of rclpy's MultiThreadedExecutor at 200x, 25.4 s
against 45.9 s in one main-job mission, but its missions fared worse - 7 of 8 against 8 of 8,
13.25 replans against 11.0 - as the tracks and odometry that came during a plan waited for it.)
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from auv_interfaces.msg import MissionStatus, ObstacleTracks, PathReport
from auv_interfaces.srv import PlanPath
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Bool
from visualization_msgs.msg import MarkerArray

from .conversions import (convergence, markers_for, message_refusal, point_to_array, result_to_path,
                          result_to_report, time_to_sec, tracks_to_field)
from .core.obstacles import ObstacleField
from .core.restart_hold import RestartHold
from .core.planner import (PathPlannerConfig, PathResult, adopt_replan, plan_path, replan_interval, rest_of_path,
                           validate_request)
from .core.retreat import plan_retreat, retreat_path
from auv_common.limits import SPEED_RANGE, position_ok
from auv_common.node_main import ODOM_SUB_QOS, OffloadingExecutor, run_node
from auv_common.throttle import KindThrottle

#: requests queue while a plan runs: the default depth (10) loses the 11th concurrent request
SERVICE_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

_F, _I, _B, _S = "float", "int", "bool", "str"
_MAX_STAMP = float(2 ** 31 - 1)  # [s] latest builtin_interfaces/Time (int32 seconds)
#: [s] (wall) without an obstacles/tracks message, after a first one, before the tracks are called
#: stale (logged, diagnostics WARN): obstacle_estimator publishes at least every 1.5 wall seconds
TRACKS_STALE = 5.0
#: pings a restarted obstacle_estimator processes before its tracks alone are planned on (the
#: old one's last tracks are kept beside them until then: core.restart_hold; its confirm_n default)
RESTART_WARMUP_PINGS = 5
#: [s] a tracks message stamped farther than this from the node clock is dropped: the estimator
#: is on another clock (its tracks would be predicted decades ahead of their stamp)
TRACKS_MAX_OFFSET = 600.0
#: the diagnostics message and warning while obstacle_estimator's tracks come from no ping yet
BLIND = "obstacle_estimator has processed no sonar ping: planning blind to unsensed obstacles"
#: mission/status states in which no mission runs (the hold guard rests)
_NO_MISSION = (MissionStatus.STATE_IDLE, MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED,
               MissionStatus.STATE_ABORTED)

#: name, default, type, description (with unit), range
PARAMS = [
    ("speed", 3.0, _F, "vehicle speed V [m/s]", SPEED_RANGE),
    ("n_control_points", 8, _I, "free B-spline control points between the waypoints [-]", (1, 30)),
    ("order", 4, _I, "B-spline order K (degree K-1) [-]", (2, 10)),
    ("sample_spacing", 100.0, _F, "BBO sampling along the leg [m]", (1.0, 1000.0)),
    ("refine_spacing", 25.0, _F, "sampling of the local refinement [m]", (1.0, 1000.0)),
    ("refine_iterations", 20, _I, "local refinement rounds of method 'improved' [-]", (0, 1000)),
    ("check_spacing", 5.0, _F, "validation sampling [m]", (0.1, 100.0)),
    ("output_spacing", 25.0, _F, "spacing of the published path poses; within this of a keep-out they come "
     "every check_spacing (the vehicle flies straight between them) [m]", (0.1, 1000.0)),
    ("population", 50, _I, "BBO population nPop [-]", (2, 1000)),
    ("iterations", 100, _I, "BBO iterations Iter_max [-]", (0, 10000)),
    ("keep", 10, _I, "BBO kept habitats (must be < population) [-]", (0, 999)),
    ("mutation", 0.1, _F, "BBO maximum mutation rate [-]", (0.0, 1.0)),
    ("mutation_model", "constant", _S, "BBO mutation probability of a SIV: 'constant' (mutation) or 'species' "
     "(eq. 3 per habitat rank: mutation x (1 - P_S / P_max), P_S the steady state of eqs. 1-2) [-]", None),
    ("method", "improved", _S, "BBO variant: 'improved' or 'paper' [-]", None),
    ("seed", 0, _I, "seed of the node's random stream, which every plan with request seed -1 draws on "
     "(seeded once at start: the same requests in the same order get the same plans) [-]", (0, 2 ** 31 - 1)),
    ("k_sigma", 3.0, _F, "keep-out multiplier of the largest position sigma [-]", (0.0, 10.0)),
    ("k_radius", 3.0, _F, "keep-out multiplier of the radius sigma [-]", (0.0, 10.0)),
    ("depth_floor", 100.0, _F, "deepest allowed depth [m]", (1.0, 11000.0)),
    ("max_leg_length", 50000.0, _F, "a request whose goal is farther than this from its start is "
     "refused (a path is checked every check_spacing: memory and time grow with the leg) [m]",
     (100.0, 1e6)),
    ("penalty", 100.0, _F, "cost per metre of violation [s/m]", (0.0, 1e9)),
    ("past_tolerance", 5.0, _F, "accepted age of a request's departure time [s]", (0.0, 1e6)),
    ("exit_keepout", True, _B, "when the start lies inside a predicted keep-out, plan an exit against "
     "that keep-out shrunk to just exclude the start (never deeper) instead of failing [-]", None),
    ("exit_margin", 1.0, _F, "exit mode: the start lies this far outside the shrunk keep-out [m]",
     (0.0, 1000.0)),
    ("hold_short_wait", 120.0, _F, "a path to a goal inside a predicted keep-out at the arrival stops "
     "short of it (valid, not reaching the goal) when the goal is predicted clear within this; 0 = "
     "off: the least-violation path to the goal is returned [s]", (0.0, 3600.0)),
    ("hold_short_margin", 10.0, _F, "hold short: clearance kept by the path, by the hold and by the "
     "cleared goal [m]", (0.0, 1000.0)),
    ("clearance_margin", 1.0, _F, "every keep-out is grown by this for planning and validation: a "
     "collision-free path keeps at least this from the keep-outs (min_clearance is reported against "
     "them as given) [m]", (0.0, 1000.0)),
    ("track_process_noise", 1e-4, _F,
     "FALLBACK white-noise acceleration of moving/unknown tracks, used only for a track whose "
     "process_noise/position_diffusion fields are NaN or both 0 (otherwise the estimator's "
     "own value is used) [m^2/s^3]", (0.0, 100.0)),
    ("track_process_noise_static", 0.0, _F,
     "FALLBACK white-noise acceleration of static tracks, used only for a track whose "
     "process_noise/position_diffusion fields are NaN or both 0 [m^2/s^3]", (0.0, 100.0)),
    ("track_position_diffusion", 0.09, _F,
     "FALLBACK position random walk (eq. 11, q^2) of moving/unknown tracks, used only for a "
     "track whose position_diffusion is NaN or whose two noise fields are both 0 [m^2/s]",
     (0.0, 100.0)),
    ("track_sigma_horizon", 60.0, _F, "tracks' position sigma stops growing this long after the "
     "tracks' stamp (receding-horizon cap; replans re-extend it) [s]", (0.0, 1e6)),
    ("max_track_sigma", 20.0, _F, "a track whose largest position 1-sigma exceeds this is left out "
     "of the planner's field (coasted out of coverage; its keep-out would block the area) [m]",
     (0.1, 1e5)),
    ("confirmed_only", True, _B, "plan around confirmed tracks only [-]", None),
    ("replan_checks", True, _B, "check the active leg against new tracks and replan [-]", None),
    ("replan_rate", 1.0, _F, "rate of the active-leg checks [Hz]", (0.01, 100.0)),
    ("replan_horizon", 180.0, _F, "only a keep-out cut of the active leg within this many seconds "
     "ahead triggers a mid-leg replan (a far cut is re-checked as the vehicle nears it) [s]",
     (1.0, 1e6)),
    ("replan_min_interval", 15.0, _F, "minimum time between two mid-leg replans of a leg [s]",
     (0.0, 3600.0)),
    ("replan_max_interval", 60.0, _F, "after a mid-leg replan that is not adopted (nothing less in "
     "conflict found) the interval to the next doubles, up to this; reset by an adopted replan or "
     "a new leg [s]", (0.0, 3600.0)),
    ("hold_guard", True, _B, "hold guard: a vehicle holding still (speed below hold_speed for "
     "hold_time) whose position is predicted within evade_margin of a keep-out in the next "
     "evade_horizon s is sent a checked straight retreat on path_planner/evasion_path; not while "
     "mission/status says no mission runs (idle, done, failed, aborted) or, once a manager was heard, "
     "while no node publishes mission/status [-]", None),
    ("hold_speed", 0.2, _F, "hold guard: below this speed the vehicle holds still [m/s]", (0.0, 20.0)),
    ("hold_time", 10.0, _F, "hold guard: the vehicle holds after this long below hold_speed [s]",
     (0.0, 3600.0)),
    ("evade_horizon", 60.0, _F, "hold guard: look-ahead of the held position and of a retreat's "
     "end [s]", (1.0, 3600.0)),
    ("evade_margin", 10.0, _F, "hold guard: a held position predicted closer than this to a "
     "keep-out is left [m]", (0.0, 1000.0)),
    ("evade_interval", 5.0, _F, "hold guard: time between two checks of a held position [s]",
     (0.1, 3600.0)),
    ("frame_id", "map", _S, "world frame of paths and markers, and of the tracks planned on (a tracks or "
     "chart message stating another frame is dropped; not empty) [-]", None),
]


@dataclass(frozen=True)
class NodeConfig:
    """Node parameters, read once (see PARAMS)."""

    planner: PathPlannerConfig
    seed: int
    k_sigma: float
    k_radius: float
    past_tolerance: float
    track_process_noise: float
    track_process_noise_static: float
    track_position_diffusion: float
    track_sigma_horizon: float
    max_track_sigma: float
    confirmed_only: bool
    replan_checks: bool
    replan_rate: float
    replan_horizon: float
    replan_min_interval: float
    replan_max_interval: float
    hold_guard: bool
    hold_speed: float
    hold_time: float
    evade_horizon: float
    evade_margin: float
    evade_interval: float
    frame_id: str


@dataclass
class ActiveLeg:
    goal: np.ndarray
    points: np.ndarray
    times: np.ndarray
    edge_id: int
    expected_time: float
    stand_off: bool = False         # the request's stand_off: its mid-leg replans stand off too


class PathPlannerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("path_planner", **kwargs)
        for name, default, typ, desc, rng in PARAMS:
            d = ParameterDescriptor(description=desc)
            if rng is not None and typ == _F:
                d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]),
                                                             to_value=float(rng[1]))]
            elif rng is not None and typ == _I:
                d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]),
                                                step=1)]
            self.declare_parameter(name, default, d)
        g = {n: self.get_parameter(n).value for n, *_ in PARAMS}
        self.cfg = NodeConfig(
            planner=PathPlannerConfig(
                speed=g["speed"], n_control_points=g["n_control_points"], order=g["order"],
                sample_spacing=g["sample_spacing"], refine_spacing=g["refine_spacing"],
                refine_iterations=g["refine_iterations"], check_spacing=g["check_spacing"],
                output_spacing=g["output_spacing"], population=g["population"],
                iterations=g["iterations"], keep=g["keep"], mutation=g["mutation"],
                mutation_model=g["mutation_model"], method=g["method"], depth_floor=g["depth_floor"], max_leg_length=g["max_leg_length"],
                penalty=g["penalty"],
                exit_keepout=bool(g["exit_keepout"]), exit_margin=g["exit_margin"],
                hold_short_wait=g["hold_short_wait"], hold_short_margin=g["hold_short_margin"],
                clearance_margin=g["clearance_margin"]),
            seed=int(g["seed"]), k_sigma=g["k_sigma"], k_radius=g["k_radius"],
            past_tolerance=g["past_tolerance"], track_process_noise=g["track_process_noise"],
            track_process_noise_static=g["track_process_noise_static"],
            track_position_diffusion=g["track_position_diffusion"],
            track_sigma_horizon=g["track_sigma_horizon"], max_track_sigma=g["max_track_sigma"],
            confirmed_only=bool(g["confirmed_only"]), replan_checks=bool(g["replan_checks"]),
            replan_rate=g["replan_rate"], replan_horizon=g["replan_horizon"],
            replan_min_interval=g["replan_min_interval"], replan_max_interval=g["replan_max_interval"],
            hold_guard=bool(g["hold_guard"]),
            hold_speed=g["hold_speed"], hold_time=g["hold_time"], evade_horizon=g["evade_horizon"],
            evade_margin=g["evade_margin"], evade_interval=g["evade_interval"],
            frame_id=str(g["frame_id"]))
        if not self.cfg.frame_id.strip():
            raise ValueError("frame_id must name the world frame (paths and markers are stamped with it), got ''")
        self._lock = threading.Lock()
        self._tracks_field = ObstacleField.empty()   # from obstacles/tracks
        self._restart_hold = RestartHold(RESTART_WARMUP_PINGS)
        self._warn = KindThrottle(self.get_logger().warning)   # bad tracks: one warning per kind every 5 s
        self._known_field = ObstacleField.empty()    # from obstacles/known (the chart)
        self._tracks_version = 0
        self._checked_version = 0
        self._odom_pos: np.ndarray | None = None
        self._still_since = math.nan      # ROS time [s] since the vehicle holds still (nan: moving)
        self._mission_runs: bool | None = None   # from mission/status; None: no manager heard (guard on)
        self._manager_gone = False        # the manager that said a mission runs has no publisher left
        self._last_guard = -math.inf      # ROS time [s] of the last hold-guard check
        self._active: ActiveLeg | None = None
        self._last_replan = -math.inf     # ROS time [s] of the last mid-leg replan
        self._replan_failures = 0         # the active leg's consecutive mid-leg replans not adopted
        self._call_no = 0
        self.tracks_dropped = 0
        self.odom_dropped = 0
        self._tracks_wall = math.nan      # monotonic time [s] of the last obstacles/tracks message
        self._estimator_pings: int | None = None   # its pings_processed (None: no message yet)
        self._tracks_stale = False        # said so (TRACKS_STALE)
        # the last obstacles/tracks message, serialized, and the node clock at its arrival: decoded
        # when a plan, a check or the diagnostics need it (_decode_tracks, under _decode_lock)
        self._tracks_raw: tuple[bytes, float] | None = None
        self._decode_lock = threading.Lock()

        self.plan_group = MutuallyExclusiveCallbackGroup()   # the rest: the default group
        # one stream for the plans with request seed -1 (mid-leg replans, retries): a fresh draw
        # each plan, as the offline driver's generator; used only in plan_group (never concurrently)
        self._rng = np.random.default_rng(self.cfg.seed)
        reliable10 = QoSProfile(reliability=ReliabilityPolicy.RELIABLE,
                                history=HistoryPolicy.KEEP_LAST, depth=10)
        self.create_subscription(ObstacleTracks, "obstacles/tracks", self._on_tracks, reliable10, raw=True)
        self.create_subscription(Odometry, "odom", self._on_odom, ODOM_SUB_QOS)
        self._status_sub = self.create_subscription(
            MissionStatus, "mission/status", self._on_mission_status,
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_subscription(
            ObstacleTracks, "obstacles/known", self._on_known,
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub_report = self.create_publisher(
            PathReport, "path_report",
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=50))
        self.pub_replanned = self.create_publisher(Path, "path_planner/replanned_path", reliable10)
        self.pub_evasion = self.create_publisher(Path, "path_planner/evasion_path", reliable10)
        self.pub_markers = self.create_publisher(
            MarkerArray, "path_planner/markers",
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub_diag = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.pub_busy = self.create_publisher(
            Bool, "path_planner/busy",
            QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub_busy.publish(Bool(data=False))
        self.plans = 0
        self.replans = 0
        self.evasions = 0
        self.last_planning_time = float("nan")
        self.create_service(PlanPath, "plan_path", self._on_plan, qos_profile=SERVICE_QOS,
                            callback_group=self.plan_group)
        # wall: not 40 Hz at 200x; 1 Hz as diagnostic_updater's (a main job waits on it: bringup.wait_sensing)
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self._check_tracks_age, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._timer = None
        if self.cfg.replan_checks or self.cfg.hold_guard:
            self._timer = self.create_timer(1.0 / self.cfg.replan_rate, self._on_check_timer,
                                            callback_group=self.plan_group)
        self.get_logger().info("path_planner ready (method=%s, pop=%d, iter=%d)" % (
            self.cfg.planner.method, self.cfg.planner.population, self.cfg.planner.iterations))

    # ------------------------------------------------------------------ inputs
    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_tracks(self, data: bytes) -> None:
        """A serialized obstacles/tracks message: kept (the one before it, not decoded yet, is
        superseded). The estimator sends one a sonar ping, 200 a wall second at 200x, and the
        planner reads the tracks only at a plan, at an active-leg check (40 a wall second at
        200x) and at the diagnostics (1 a wall second), which decode the last one first."""
        self._tracks_wall = time.monotonic()
        if self._tracks_stale:
            self._tracks_stale = False
            self.get_logger().info("obstacles/tracks received again")
        with self._decode_lock:
            self._tracks_raw = (data, self._now())

    def _decode_tracks(self) -> None:
        """The last obstacles/tracks message received, if not decoded yet, into the tracks of
        the field (malformed entries dropped and named as they were at their arrival). Never
        called under ``_lock``; decoders take turns, so an older message is never stored after a
        newer one."""
        with self._decode_lock:
            if self._tracks_raw is None:
                return
            (data, now), self._tracks_raw = self._tracks_raw, None
            try:
                msg = deserialize_message(data, ObstacleTracks)
            except Exception as exc:  # noqa: BLE001 - a callback never raises
                self.tracks_dropped += 1
                self._warn("obstacles/tracks:error", f"obstacles/tracks message dropped: {exc}")
                return
            # per-track noise from the message; the track_* parameters are the fallback only
            self._store_obstacles("obstacles/tracks", msg, tracks=True, now=now,
                                  process_noise=self.cfg.track_process_noise,
                                  process_noise_static=self.cfg.track_process_noise_static,
                                  confirmed_only=self.cfg.confirmed_only,
                                  diffusion=self.cfg.track_position_diffusion,
                                  sigma_horizon=self.cfg.track_sigma_horizon, max_sigma=self.cfg.max_track_sigma)

    def _on_known(self, msg: ObstacleTracks) -> None:
        """The chart: obstacles known before the mission (the paper's static known kind), planned
        around from a leg's first path on, with their given radius and covariance."""
        self._store_obstacles("obstacles/known", msg, tracks=False, confirmed_only=False)

    def _store_obstacles(self, topic: str, msg: ObstacleTracks, tracks: bool, now: float = 0.0, **kw) -> None:
        """``tracks_to_field`` of one message (malformed entries dropped, counted and named); it
        replaces the tracks (``tracks``; ``now``: the node clock at its arrival, which its stamp is
        checked against) or the chart part of the planner's field."""
        reasons: list[str] = []
        try:
            why = message_refusal(msg, self.cfg.frame_id, now if tracks else 0.0, TRACKS_MAX_OFFSET)
            if why:
                self.tracks_dropped += len(msg.tracks)
                self._warn(f"{topic}:message", f"{topic} message of {len(msg.tracks)} track(s) dropped: {why}")
                return
            if tracks:
                self._estimator_pings = int(msg.pings_processed)
            field, _, dropped = tracks_to_field(msg, self.cfg.k_sigma, self.cfg.k_radius, reasons=reasons, **kw)
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            self.tracks_dropped += 1
            self._warn(f"{topic}:error", f"{topic} message dropped: {exc}")
            return
        if dropped:
            self.tracks_dropped += dropped
            shown = "; ".join(reasons[:3]) + (f"; and {len(reasons) - 3} more" if len(reasons) > 3 else "")
            self._warn(f"{topic}:malformed", f"{topic}: {dropped} malformed track(s) dropped ({shown}; "
                                             f"{self.tracks_dropped} so far)")
        with self._lock:
            if tracks:
                note = self._restart_hold.update(msg.pings_processed, self._tracks_field)
                self._tracks_field = field
            else:
                note = ""
                self._known_field = field
            self._tracks_version += 1
        if note and self._restart_hold.holding:
            self.get_logger().warning(note)
        elif note:
            self.get_logger().info(note)

    @property
    def _field(self) -> ObstacleField:
        """What is planned on: the tracks (+ a restarted estimator's predecessor's, while it warms
        up) + the chart (read under ``_lock``; built when a plan or a check needs it, not on every
        tracks message)."""
        return ObstacleField.concatenate([self._tracks_field, self._restart_hold.held, self._known_field])

    def _on_odom(self, msg: Odometry) -> None:
        try:
            p = point_to_array(msg.pose.pose.position)
        except Exception:  # noqa: BLE001 - a callback never raises (malformed message)
            p = np.full(3, np.nan)
        if not position_ok(p):
            self.odom_dropped += 1          # NaN, or farther than any mission area (1e7 m)
            return
        try:
            v = msg.twist.twist.linear
            speed = math.sqrt(v.x * v.x + v.y * v.y + v.z * v.z)
        except Exception:  # noqa: BLE001 - a callback never raises (malformed message)
            speed = math.nan
        with self._lock:
            self._odom_pos = p
            if not (speed < self.cfg.hold_speed):       # moving (or no speed): not holding
                self._still_since = math.nan
            elif math.isnan(self._still_since):
                self._still_since = self._now()

    # ------------------------------------------------------------------ planning
    def _plan(self, start, goal, departure: float, seed: int, stand_off: bool) -> PathResult:
        self._decode_tracks()
        with self._lock:
            field = self._field
        rng = np.random.default_rng(seed) if seed >= 0 else self._rng
        # plans never overlap (one mutually exclusive group), so a flag suffices
        self.pub_busy.publish(Bool(data=True))
        try:
            # SIGINT/SIGTERM mid-plan: the search ends at its next iteration (nobody to answer)
            res = plan_path(start, goal, departure, field, self.cfg.planner, rng, stand_off,
                            stop=lambda: not self.context.ok())
        finally:
            self.pub_busy.publish(Bool(data=False))
        if res.short_of_goal > 0:
            self.get_logger().info(res.reason)          # held or standing off short of a goal inside a keep-out
        return res, field

    def _tracks_age(self) -> float:
        """Wall seconds since the last obstacles/tracks message (nan: none yet)."""
        return time.monotonic() - self._tracks_wall

    def _check_tracks_age(self) -> None:
        """Say once when obstacles/tracks stops (TRACKS_STALE): a dead estimator was silent, and
        every plan went on with its last tracks."""
        age = self._tracks_age()
        if age > TRACKS_STALE and not self._tracks_stale:
            self._tracks_stale = True
            self._decode_tracks()
            with self._lock:
                n = len(self._tracks_field)
            self.get_logger().warning(f"no obstacles/tracks message for {age:.1f} s (is obstacle_estimator "
                                      f"running?): planning on the last {n} track(s), predicted on")

    def _publish_diagnostics(self) -> None:
        """Counters on ``diagnostics`` every wall second (the last tracks decoded first, so that
        their drops are counted and said within a second)."""
        try:
            self._decode_tracks()
            st = DiagnosticStatus(name="path_planner", hardware_id=self.get_fully_qualified_name())
            age = self._tracks_age()
            if age > TRACKS_STALE:
                st.level, st.message = DiagnosticStatus.WARN, f"obstacle tracks stale ({age:.0f} s)"
            elif self._estimator_pings == 0:
                st.level, st.message = DiagnosticStatus.WARN, BLIND
            elif self.tracks_dropped:
                st.level, st.message = DiagnosticStatus.WARN, "malformed tracks dropped"
            else:
                st.level, st.message = DiagnosticStatus.OK, "ok"
            with self._lock:
                n_obs = len(self._field)
                active = self._active is not None
            vals = {"plans": self.plans, "midleg_replans": self.replans, "evasions": self.evasions,
                    "tracks_dropped": self.tracks_dropped, "odom_dropped": self.odom_dropped,
                    "obstacles": n_obs, "active_leg": active, "tracks_age_s": round(age, 1),
                    "estimator_pings": "none" if self._estimator_pings is None else self._estimator_pings,
                    "last_planning_time_s": self.last_planning_time}
            st.values = [KeyValue(key=k, value=str(v)) for k, v in vals.items()]
            msg = DiagnosticArray(status=[st])
            msg.header.stamp = self.get_clock().now().to_msg()
            self.pub_diag.publish(msg)
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            self.get_logger().error(f"diagnostics failed: {exc}", throttle_duration_sec=30.0)

    def _publish(self, res: PathResult, field: ObstacleField, edge_id: int, expected_time: float,
                 midleg: bool) -> None:
        self._call_no += 1
        self.plans += 1
        self.replans += int(midleg)
        self.last_planning_time = float(res.planning_time)
        stamp = self.get_clock().now().to_msg()
        self.pub_report.publish(result_to_report(res, stamp, self.cfg.frame_id, edge_id,
                                                 self._call_no, expected_time, midleg))
        self.pub_markers.publish(markers_for(res.points, res.times, field, self.cfg.frame_id,
                                             stamp, res.valid))

    def _on_plan(self, req: PlanPath.Request, resp: PlanPath.Response) -> PlanPath.Response:
        resp.min_clearance = math.inf
        try:
            start = point_to_array(req.start)
            goal = point_to_array(req.goal)
            now = self._now()
            dep = time_to_sec(req.departure_time)
            if dep == 0.0:
                dep = now
            err = None
            try:
                # NaN, coordinate > 1e7 m, start = goal, leg > max_leg_length, depth: refused before 'busy'
                validate_request(start, goal, dep, self.cfg.planner)
            except ValueError as exc:
                err = str(exc)
            if err is None and dep < now - self.cfg.past_tolerance:
                err = (f"departure_time: {dep:.3f} s is {now - dep:.3f} s in the past "
                       f"(tolerance {self.cfg.past_tolerance:g} s)")
            elif err is None and not (math.isfinite(req.expected_time) and req.expected_time >= 0.0):
                err = "expected_time: must be finite and >= 0"
            elif err is None and req.seed < -1:      # as plan_route: -1 is the node's stream
                err = f"seed must be >= 0 or -1 (node parameter), got {req.seed}"
            if err is not None:
                resp.error_code = PlanPath.Response.INVALID_REQUEST
                resp.error_msg = err
                self.get_logger().warning(f"plan_path rejected: {err}")
                return resp
            self._decode_tracks()           # the last message's pings_processed, not the one decoded before
            if self._estimator_pings == 0:
                self._warn("blind", f"plan_path: {BLIND} (pings_processed 0 on obstacles/tracks: is its "
                                    f"sonar/contacts subscription matched?)")
            try:
                res, field = self._plan(start, goal, dep, int(req.seed), bool(req.stand_off))
            except ValueError as exc:
                resp.error_code = PlanPath.Response.INVALID_REQUEST
                resp.error_msg = str(exc)
                self.get_logger().warning(f"plan_path rejected: {exc}")
                return resp
            if not (len(res.times) and np.all(np.isfinite(res.times)) and float(np.max(res.times)) < _MAX_STAMP):
                # pose stamps beyond builtin_interfaces/Time (int32 s) would fail serialising the
                # response inside the executor and kill the node
                resp.error_code = PlanPath.Response.INVALID_REQUEST
                resp.error_msg = (f"departure_time: {dep:.0f} s + the flight time is beyond the "
                                  f"builtin_interfaces/Time range ({_MAX_STAMP:.0f} s)")
                return resp
            resp.path = result_to_path(res.points, res.times, self.cfg.frame_id)
            resp.valid = bool(res.valid)
            resp.flight_time = float(res.flight_time)
            resp.length = float(res.length)
            resp.violation = float(res.violation)
            resp.min_clearance = float(res.min_clearance)
            resp.cost = float(res.cost)
            resp.planning_time = float(res.planning_time)
            resp.goal_blocked = bool(res.goal_blocked)
            resp.convergence = convergence(res)
            if res.valid:
                resp.error_code = PlanPath.Response.SUCCESS
                resp.error_msg = res.reason         # "" unless the path stops short of the goal
            else:
                resp.error_code = PlanPath.Response.NO_COLLISION_FREE_PATH
                resp.error_msg = res.reason
            with self._lock:
                self._active = ActiveLeg(goal=goal, points=res.points, times=res.times,
                                         edge_id=int(req.edge_id),
                                         expected_time=float(req.expected_time), stand_off=bool(req.stand_off))
                self._checked_version = self._tracks_version
                self._last_replan = -math.inf
                self._replan_failures = 0
            self._publish(res, field, int(req.edge_id), float(req.expected_time), False)
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            resp.error_code = PlanPath.Response.INTERNAL_ERROR
            resp.error_msg = f"internal error: {type(exc).__name__}: {exc}"
            if self.context.ok():   # else: shutting down (SIGINT during a plan), nobody to answer
                self.get_logger().error(resp.error_msg)
        return resp

    def _on_check_timer(self) -> None:
        self._decode_tracks()
        now = self._now()
        if self.cfg.hold_guard:
            self._guard_hold(now)
        if self.cfg.replan_checks:
            self._check_active(now)

    def _on_mission_status(self, msg: MissionStatus) -> None:
        try:
            runs = int(msg.state) not in _NO_MISSION
        except (AttributeError, TypeError, ValueError):     # a callback never raises
            self.get_logger().warn("mission/status message without a state: ignored", throttle_duration_sec=5.0)
            return
        with self._lock:
            self._mission_runs = runs

    def _guard_hold(self, now: float) -> None:
        """The hold guard (``core.retreat``): a vehicle that holds still is not flying its path,
        so the active-leg check does not see a moving keep-out coming over it; every
        ``evade_interval`` s of holding the held position is predicted over ``evade_horizon`` s
        and, when it comes within ``evade_margin`` of a keep-out, a checked straight retreat is
        published on ``path_planner/evasion_path`` (the mission manager flies it). Not while
        ``mission/status`` says that no mission runs: the manager would drop the retreat (after
        a mission's end it used to be computed and logged at the destination), nor once the
        manager that said a mission runs is gone (no publisher of ``mission/status`` left: its
        last status stays latched, and no one would fly the retreat)."""
        try:
            with self._lock:
                pos, still = self._odom_pos, self._still_since
                if pos is None or self._mission_runs is False or not now - still >= self.cfg.hold_time \
                        or now - self._last_guard < self.cfg.evade_interval:
                    return
                self._last_guard = now
                field, heard = self._field, self._mission_runs
            gone = heard is True and self.count_publishers(self._status_sub.topic_name) == 0
            if gone != self._manager_gone:
                self._manager_gone = gone
                log = self.get_logger()
                if gone:
                    log.warn("hold guard: no mission manager publishes mission/status any more; resting until one does")
                else:
                    log.info("hold guard: a mission manager publishes mission/status again")
            if gone:
                return
            r = plan_retreat(pos, now, field, self.cfg.planner.speed, horizon=self.cfg.evade_horizon,
                             margin=self.cfg.evade_margin, depth_floor=self.cfg.planner.depth_floor)
            if r is None:
                return
            pts, times = retreat_path(pos, r.target, now, self.cfg.planner.speed)
            with self._lock:
                self._still_since = math.nan            # a new hold starts once the retreat is flown
            self.evasions += 1
            self.get_logger().info(
                f"hold guard: track {r.obstacle_id} predicted {r.stay_clearance:.1f} m from the held "
                f"position ({pos[0]:.0f}, {pos[1]:.0f}, {pos[2]:.0f}) within {self.cfg.evade_horizon:.0f} s; "
                f"retreat to ({r.target[0]:.0f}, {r.target[1]:.0f}, {r.target[2]:.0f}) clears {r.clearance:.1f} m"
                f"{r.body_note()}")
            self.pub_evasion.publish(result_to_path(pts, times, self.cfg.frame_id))
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            if self.context.ok():
                self.get_logger().error(f"hold guard failed: {type(exc).__name__}: {exc}",
                                        throttle_duration_sec=5.0)

    def _check_active(self, now: float) -> None:
        """Replan the rest of the active leg when new tracks make it violate."""
        try:
            with self._lock:
                leg, field, pos = self._active, self._field, self._odom_pos
                version = self._tracks_version
                if leg is None or version == self._checked_version:
                    return
                if now - self._last_replan < replan_interval(self.cfg.replan_min_interval,
                                                             self.cfg.replan_max_interval,
                                                             self._replan_failures):
                    return                  # checked again (same tracks) once the interval is over
                self._checked_version = version
            if pos is None:             # no odometry yet: where the plan's stamps put the vehicle
                rem = leg.times >= now
                pos = leg.points[rem][0] if rem.any() else leg.points[-1]
            # the rest of the leg from where the vehicle is, flown from now on
            pts, ahead_s = rest_of_path(leg.points, pos, self.cfg.planner.check_spacing)
            if ahead_s[-1] < 1.0:
                with self._lock:
                    if self._active is leg:
                        self._active = None
                return
            if not len(field):
                return
            ts = now + ahead_s / self.cfg.planner.speed
            keep = ts <= now + self.cfg.replan_horizon
            cl = field.clearance(pts[keep], ts[keep])
            if np.min(cl) >= 0.0:
                return
            start = np.array(pos, dtype=float)
            start[2] = min(max(start[2], 0.0), self.cfg.planner.depth_floor)
            if np.linalg.norm(leg.goal - start) < 1.0:
                return
            bad = np.nonzero(np.min(cl, axis=0) < 0)[0]
            self.get_logger().info(
                "active leg cut by track(s) %s: replanning from the vehicle position" %
                [int(field.ids[i]) for i in bad[:10]])
            res, field = self._plan(start, leg.goal, now, -1, leg.stand_off)
            self._last_replan = now
            adopt, current = adopt_replan(res, np.vstack([start, pts]), now, field, self.cfg.planner)
            if not adopt:
                with self._lock:
                    if self._active is leg:
                        self._replan_failures += 1
                    wait = replan_interval(self.cfg.replan_min_interval, self.cfg.replan_max_interval,
                                           self._replan_failures)
                self.get_logger().info(
                    f"mid-leg replan not collision free (violation {res.violation:.3g}) and no better than "
                    f"the active leg's rest ({current:.3g}): the active leg is kept, next replan in "
                    f">= {wait:.0f} s")
                return
            with self._lock:
                if self._active is leg:
                    self._replan_failures = 0
                    self._active = replace(leg, points=res.points, times=res.times)
            # the report first: mission_manager completes the replan's Table 2 B row with it
            self._publish(res, field, leg.edge_id, leg.expected_time, True)
            self.pub_replanned.publish(result_to_path(res.points, res.times, self.cfg.frame_id))
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            if not self.context.ok():   # shutting down during a check
                return
            self.get_logger().error(f"active-leg check failed: {type(exc).__name__}: {exc}",
                                    throttle_duration_sec=5.0)


def main(args=None) -> None:
    """Jazzy main (:func:`auv_common.node_main.run_node`): a bad parameter exits 2."""
    run_node(PathPlannerNode, args, name="path_planner",
             executor=lambda node: OffloadingExecutor([node.plan_group], context=node.context))


if __name__ == "__main__":  # pragma: no cover
    main()
