"""vehicle_sim: kinematic AUV following ``local_path``, publishing ``odom`` and driving ``/clock``.

This node runs with ``use_sim_time: false``: a wall-clock timer at ``clock_rate`` Hz advances the
simulated time by ``time_scale`` x the wall time since the last tick (nominally ``time_scale /
clock_rate``; at most ``MAX_TICK_LAG`` nominal ticks' worth, so a stalled process does not jump
the vehicle), publishes ``/clock``, steps the vehicle and publishes ``odom`` stamped with the
simulated time. Every other node uses sim time. (A fixed step per tick ran the sim slower than
``time_scale`` whenever the timer fell behind: a loaded 2-core machine ticked at about 70 % of
``clock_rate``, and a 10800 s mission at 200x took 75 s of ticks for 100 s of wall time.)

While the mission manager says it is planning (``mission/status`` state PLANNING_ROUTE,
PLANNING_PATH or REPLANNING), the clock runs at ``idle_time_scale`` (default 1: real time)
instead, so that planning costs the mission time it would cost on the vehicle (a 2 s route plan
costs 2 s of the budget, not 2 s x 200), also when the vehicle still moves meanwhile (a hold-guard
retreat that a task's end overtook: at 200x it flew on for the 60-100 s a 0.3-0.5 s route plan
stands for, before session 18); the same while
``path_planner/busy`` is true (a mid-leg replan). Holding for a task, or without a mission
manager, runs at ``time_scale``, but only up to the task's end (``mission/status``
``task_end_time``): the clock stops exactly there and runs at ``idle_time_scale`` until the
manager has moved on. The same while the obstacle tracks lag the clock by more than
``max_sensing_lag`` (the stamp of the last ``obstacles/tracks`` message, read from its serialized
header without decoding the rest): at 200x sonar_sim pings 200 times a wall second, and on a
loaded 2-core machine obstacle_estimator fell behind by a median 18-21 s and up to 180 s of
mission time (its subscription queue full), so the path planner learnt of obstacles after the
vehicle had reached them; on the vehicle, at 1x, the estimator takes 2 ms of a 1 s ping period.
And the same while the last sonar ping (``sonar/contacts``, its stamp read the same way) is
older than ``max_sensing_lag`` plus the sonar's ping period: a sonar_sim whose callbacks
stalled for a wall second (its first route placement imported scipy.stats) sent no ping for
75-200 s of mission time at 200x while the vehicle flew on, into obstacles placed ahead of it
that no track ever showed.
At ``idle_time_scale`` the ticks still run at
``clock_rate`` but ``/clock`` and ``odom`` go out at ``idle_clock_rate`` (default 10 Hz): every
node on sim time spends CPU on each ``/clock`` and ``odom`` message: at 100 Hz the six idle nodes
of the main job took 43-46 % of this 2-core machine, at 10 Hz 9 %, CPU the planners then wait on.
"""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass

from nav_msgs.msg import Odometry, Path
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool

from auv_common.limits import SPEED_RANGE
from auv_interfaces.msg import MissionStatus, ObstacleTracks, SonarContacts

from .node_main import spin_node
from .conversions import path_to_points, sec_to_stamp, stats_to_diagnostics, vehicle_state_to_odom
from .core.vehicle import VehicleConfig, VehicleFollower
from diagnostic_msgs.msg import DiagnosticArray

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
ODOM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
ODOM_BEST_EFFORT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
#: obstacles/tracks and sonar/contacts read for their stamp only: best effort, so this reader
#: never holds the estimator or the sonar back
STAMP_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
#: Most nominal tick periods one tick may stand for (a longer stall is not caught up).
MAX_TICK_LAG = 3.0
#: [s sim] tracks or a ping stamped farther than this behind the clock do not slow it: another
#: clock (path_planner drops such tracks: its TRACKS_MAX_OFFSET)
MAX_STAMP_LAG = 600.0


@dataclass(frozen=True)
class VehicleSimParams:
    """Parameters of vehicle_sim (see config/vehicle_sim.yaml)."""

    initial_position: tuple
    initial_yaw: float
    speed: float
    time_scale: float
    idle_time_scale: float
    busy_timeout: float
    max_sensing_lag: float
    clock_rate: float
    idle_clock_rate: float
    start_time: float
    publish_clock: bool
    follow_times: bool
    frame_id: str
    child_frame_id: str


def _fr(lo: float, hi: float) -> list:
    return [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]


def header_stamp(data: bytes) -> float | None:
    """The header stamp [s] of a serialized message that starts with a ``std_msgs/Header`` (4
    bytes of encapsulation: 0 and the representation, 0/1 CDR or 6/7 XCDR2, the lowest bit 1 for
    little endian; then ``int32 sec``, ``uint32 nanosec``), without decoding the rest; None for
    bytes that are not such a message."""
    try:
        if data[0] != 0 or data[1] not in (0, 1, 6, 7):    # plain CDR / XCDR2, big or little endian
            return None
        sec, nsec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    except Exception:  # noqa: BLE001 - a callback never raises (not the bytes of a message)
        return None
    return sec + 1e-9 * nsec


def _keep_wall_clock(params) -> SetParametersResult:
    """Refuse ``use_sim_time`` true at run time: this node publishes /clock from the wall clock
    (a ROS conventions audit found the change accepted, against the README)."""
    if any(p.name == "use_sim_time" and p.value for p in params):
        return SetParametersResult(successful=False,
                                   reason="use_sim_time: vehicle_sim drives /clock from the wall clock; it stays false")
    return SetParametersResult(successful=True)


class VehicleSimNode(Node):
    """Thin node around :class:`VehicleFollower`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("vehicle_sim", **kwargs)
        if self.get_parameter("use_sim_time").value:
            # this node IS the clock: it must run on wall time
            self.get_logger().warning("vehicle_sim drives /clock; forcing use_sim_time false")
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, False)])
        self.add_on_set_parameters_callback(_keep_wall_clock)     # and later too (ros2 param set)
        d = self.declare_parameter
        d("initial_position", [0.0, 0.0, 0.0], ParameterDescriptor(
            description="initial vehicle position [m] NED (x north, y east, z depth)"))
        d("initial_yaw", 0.0, ParameterDescriptor(description="initial heading [rad]",
                                                  floating_point_range=_fr(-math.pi, math.pi)))
        d("speed", 3.0, ParameterDescriptor(description="constant along-path speed [m/s]",
                                            floating_point_range=_fr(*SPEED_RANGE)))
        d("time_scale", 200.0, ParameterDescriptor(
            description="simulated seconds per wall second [-]", floating_point_range=_fr(0.01, 10000.0)))
        d("idle_time_scale", 1.0, ParameterDescriptor(
            description="simulated seconds per wall second while a planner computes: the manager "
                        "waits for a plan, path_planner/busy is true, or the manager's task "
                        "has ended (mission/status task_end_time) and it has not moved on yet; and "
                        "while the obstacle tracks or the sonar pings lag the clock (max_sensing_lag) [-]",
            floating_point_range=_fr(0.01, 10000.0)))
        d("busy_timeout", 10.0, ParameterDescriptor(
            description="a path_planner/busy true, a task end passed, or a late tracks message or sonar "
                        "ping, longer ago than this is ignored (a dead planner, manager, estimator or "
                        "sonar) [s wall]",
            floating_point_range=_fr(0.1, 3600.0)))
        d("max_sensing_lag", 5.0, ParameterDescriptor(
            description="the clock runs at idle_time_scale while the last obstacles/tracks message came "
                        "stamped more than this behind it (the estimator catching up with the sonar), "
                        "or the last sonar/contacts ping is older than this plus the sonar's ping "
                        "period (a stalled sonar); for "
                        "busy_timeout at most after the message; 0 = never [s sim]",
            floating_point_range=_fr(0.0, 3600.0)))
        d("clock_rate", 100.0, ParameterDescriptor(
            description="wall-clock rate of /clock and odom ticks [Hz]", floating_point_range=_fr(1.0, 1000.0)))
        d("idle_clock_rate", 10.0, ParameterDescriptor(
            description="wall-clock rate of /clock and odom while the clock runs at idle_time_scale "
                        "(at most clock_rate) [Hz]", floating_point_range=_fr(1.0, 1000.0)))
        d("start_time", 0.0, ParameterDescriptor(
            description="simulated time at start [s]", floating_point_range=_fr(0.0, 1e9)))
        d("publish_clock", True, ParameterDescriptor(description="publish /clock (bool)"))
        d("follow_times", False, ParameterDescriptor(
            description="follow the path's pose stamps instead of the constant speed (bool)"))
        d("frame_id", "map", ParameterDescriptor(description="odom frame (world, NED)"))
        d("child_frame_id", "base_link", ParameterDescriptor(description="vehicle body frame (FRD)"))
        d("odom_best_effort", False, ParameterDescriptor(
            description="publish odom best effort (SensorDataQoS, as many navigation and DVL drivers do) "
                        "instead of reliable; the stack's subscriptions take either (bool)"))
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        pos = list(g("initial_position"))
        if len(pos) != 3 or not all(math.isfinite(float(x)) for x in pos):
            raise ValueError(f"initial_position must be 3 finite numbers [m], got {pos}")
        self.params = VehicleSimParams(tuple(float(x) for x in pos), float(g("initial_yaw")),
                                       float(g("speed")), float(g("time_scale")),
                                       float(g("idle_time_scale")), float(g("busy_timeout")),
                                       float(g("max_sensing_lag")), float(g("clock_rate")),
                                       min(float(g("idle_clock_rate")), float(g("clock_rate"))),
                                       float(g("start_time")),
                                       bool(g("publish_clock")), bool(g("follow_times")),
                                       str(g("frame_id")), str(g("child_frame_id")))
        p = self.params
        self.vehicle = VehicleFollower(p.initial_position, p.initial_yaw,
                                       VehicleConfig(speed=p.speed, follow_times=p.follow_times),
                                       t0=p.start_time)
        self.sim_time = p.start_time
        self.planning = False  # the mission manager waits for a planner (mission/status)
        self.planner_busy_since = math.nan   # wall time path_planner/busy turned true (nan: not busy)
        self.task_end = math.nan  # sim time [s] the manager's task or hold ends (mission/status; nan: none)
        self.task_end_since = math.nan       # wall time the sim clock reached task_end (nan: not yet)
        self.tracks_lag = math.nan           # [s sim] how far the last obstacles/tracks message was stamped behind the clock when it came
        self.tracks_wall = math.nan          # wall time it came (nan: none yet)
        self.ping_stamp = math.nan           # [s sim] stamp of the last sonar/contacts ping
        self.ping_period = 0.0               # [s sim] between its last two pings (the sonar's ping period)
        self.ping_wall = math.nan            # wall time it came (nan: none yet)
        self.paths_received = 0
        self.paths_dropped = 0
        self.ticks = 0
        self.slow_wall = {"planning": 0.0, "busy": 0.0, "task_end": 0.0, "sensing": 0.0}   # wall s at idle_time_scale, by cause
        self.tick_wall = 0.0                              # wall seconds the ticks covered
        self._last_tick = math.nan                        # time.monotonic() of the last tick
        self._last_publish = math.nan                     # time.monotonic() of the last /clock + odom
        self._stepped_to = p.start_time                   # sim time the vehicle was last stepped to
        self._ended = False    # mission/status last said DONE, FAILED or ABORTED
        group = MutuallyExclusiveCallbackGroup()
        self.clock_pub = self.create_publisher(Clock, "/clock", CLOCK_QOS)
        self.odom_pub = self.create_publisher(Odometry, "odom", ODOM_BEST_EFFORT_QOS if g("odom_best_effort")
                                              else ODOM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(Path, "local_path", self._on_path, LATCHED, callback_group=group)
        self.create_subscription(MissionStatus, "mission/status", self._on_status, LATCHED,
                                 callback_group=group)
        self.create_subscription(Bool, "path_planner/busy", self._on_busy, LATCHED, callback_group=group)
        if p.max_sensing_lag > 0.0:
            self.create_subscription(ObstacleTracks, "obstacles/tracks", self._on_tracks, STAMP_QOS,
                                     callback_group=group, raw=True)
            self.create_subscription(SonarContacts, "sonar/contacts", self._on_ping, STAMP_QOS,
                                     callback_group=group, raw=True)
        self.create_timer(1.0 / p.clock_rate, self._tick, callback_group=group)
        self.get_logger().info(f"vehicle_sim: {p.speed} m/s, time scale {p.time_scale}x (holding: "
                               f"{p.idle_time_scale}x), "
                               f"clock {p.clock_rate} Hz, start {p.initial_position}")

    def _on_path(self, msg: Path) -> None:
        try:
            pts, times = path_to_points(msg)
            if len(pts) == 0:       # no path (the manager's at a mission's end): hold where it is
                self.vehicle.set_path(self.vehicle.state().pose.position[None, :])
                self.paths_received += 1
                self.get_logger().info("empty path: holding where it is")
                return
            self.vehicle.set_path(pts, times)
            self.paths_received += 1
            self.get_logger().info(f"following a new path of {len(pts)} points")
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            self.paths_dropped += 1
            self.get_logger().warning(f"local_path dropped ({self.paths_dropped}): {exc}")

    def _on_status(self, msg: MissionStatus) -> None:
        try:
            self.planning = msg.state in (MissionStatus.STATE_PLANNING_ROUTE, MissionStatus.STATE_PLANNING_PATH,
                                          MissionStatus.STATE_REPLANNING)
            ended = msg.state in (MissionStatus.STATE_DONE, MissionStatus.STATE_FAILED, MissionStatus.STATE_ABORTED)
            end = float(msg.task_end_time)
            end = end if math.isfinite(end) and end > 0.0 and not ended else math.nan
            if end != self.task_end:       # a new task end (nan != nan: also when there is none)
                self.task_end, self.task_end_since = end, math.nan
            was_ended, self._ended = self._ended, ended
            if ended and not was_ended:
                w = self.slow_wall
                self.get_logger().info(
                    f"mission ended: the clock ran at idle_time_scale for {w['planning']:.1f} s wall while "
                    f"the manager waited for a plan, {w['busy']:.1f} s while path_planner/busy and "
                    f"{w['task_end']:.1f} s after a task's end, {w['sensing']:.1f} s while the tracks or the pings lagged "
                    f"({self.tick_wall:.1f} s of wall time so far, {self.ticks} ticks)")
                self._publish_diagnostics(self.vehicle.state())   # the final split, at once
        except Exception as exc:  # noqa: BLE001 - a callback never raises (malformed message)
            self.get_logger().warning(f"mission/status dropped: {exc}", throttle_duration_sec=5.0)

    def _on_busy(self, msg: Bool) -> None:
        try:
            busy = bool(msg.data)
        except Exception:  # noqa: BLE001 - a callback never raises (malformed message)
            busy = False
        if not busy:
            self.planner_busy_since = math.nan
        elif math.isnan(self.planner_busy_since):
            self.planner_busy_since = time.monotonic()

    def _on_tracks(self, data: bytes) -> None:
        """A serialized obstacles/tracks message: how late its header stamp is. The lag is taken
        when the message comes, so a gap between messages (a slow or silent sonar: the
        estimator's heartbeat is stamped now) is not a lag; a stalled sonar is
        :meth:`_on_ping`'s."""
        stamp = header_stamp(data)
        if stamp is not None:
            self.tracks_lag, self.tracks_wall = self.sim_time - stamp, time.monotonic()

    def _on_ping(self, data: bytes) -> None:
        """A serialized sonar/contacts ping: its stamp (its age is taken at every tick, so a gap
        in the pings is a lag) and the period since the one before (a slow sonar's pings are
        that far apart anyway)."""
        stamp = header_stamp(data)
        if stamp is not None:
            if 0.0 < stamp - self.ping_stamp < MAX_STAMP_LAG:      # False for the first (nan)
                self.ping_period = stamp - self.ping_stamp
            self.ping_stamp, self.ping_wall = stamp, time.monotonic()

    def slow_cause(self) -> str | None:
        """Why the clock must run at ``idle_time_scale`` now: ``"planning"`` (the manager waits
        for a plan, the vehicle holding or still moving), ``"busy"`` (the path planner computes, for at most
        ``busy_timeout`` s), ``"task_end"`` (the manager's task or hold has ended on the sim
        clock and the manager has not moved on yet, for at most ``busy_timeout`` s), ``"sensing"``
        (the last obstacle tracks came stamped more than ``max_sensing_lag`` behind the clock, or
        the last sonar ping is older than that plus the ping period, within ``busy_timeout`` s of
        the message, while a sonar publishes), or None (full ``time_scale``)."""
        if self.planning:
            return "planning"
        now = time.monotonic()
        if now - self.planner_busy_since < self.params.busy_timeout:   # False for nan
            return "busy"
        # False for a nan task end; a task end not yet stamped as reached counts as just reached
        if self.sim_time >= self.task_end and not now - self.task_end_since >= self.params.busy_timeout:
            return "task_end"
        lag = self.params.max_sensing_lag

        def late(wall: float, behind: float, allowed: float) -> bool:   # False for nan
            return lag > 0.0 and now - wall < self.params.busy_timeout and allowed < behind < MAX_STAMP_LAG
        if late(self.tracks_wall, self.tracks_lag, lag):
            return "sensing"
        # a sonar that has left the graph (stopped) is no stall: no wait for busy_timeout
        if late(self.ping_wall, self.sim_time - self.ping_stamp, lag + self.ping_period) and \
                self.count_publishers("sonar/contacts") > 0:
            return "sensing"
        return None

    def advance(self, wall: float) -> str | None:
        """Advance the sim clock by ``wall`` seconds of wall time; returns the slow cause. At full
        ``time_scale`` the clock stops exactly at the manager's task end when this tick would
        pass it (at 200x a 10 ms tick is 2 s of mission time, and the manager's supervision tick
        saw a task end up to 10 s late: mission time spent on nothing, 4-5 s a leg)."""
        if self.sim_time >= self.task_end and math.isnan(self.task_end_since):
            self.task_end_since = time.monotonic()      # the clock reached the task's end
        cause = self.slow_cause()
        if cause is not None:
            self.slow_wall[cause] += wall
            self.sim_time += self.params.idle_time_scale * wall
        elif self.sim_time < self.task_end < self.sim_time + self.params.time_scale * wall:
            self.sim_time = self.task_end
        else:
            self.sim_time += self.params.time_scale * wall
        self.tick_wall += wall
        return cause

    def _tick_wall(self) -> float:
        """Wall seconds [s] this tick stands for: the time since the last tick, at most
        ``MAX_TICK_LAG`` nominal periods (the first tick: one period)."""
        now = time.monotonic()
        period = 1.0 / self.params.clock_rate
        dt = period if math.isnan(self._last_tick) else min(max(now - self._last_tick, 0.0),
                                                            MAX_TICK_LAG * period)
        self._last_tick = now
        return dt

    def _tick(self) -> None:
        try:
            cause = self.advance(self._tick_wall())
            now = self._last_tick                         # this tick's time.monotonic()
            if cause is not None and now - self._last_publish < 1.0 / self.params.idle_clock_rate:
                return    # at idle_time_scale /clock and odom go out at idle_clock_rate only
            self._last_publish = now
            dt, self._stepped_to = self.sim_time - self._stepped_to, self.sim_time
            if self.params.publish_clock:
                self.clock_pub.publish(Clock(clock=sec_to_stamp(self.sim_time)))
            state = self.vehicle.step(dt)
            self.odom_pub.publish(vehicle_state_to_odom(state, self.sim_time, self.params.frame_id,
                                                        self.params.child_frame_id))
            self.ticks += 1
            if self.ticks % int(max(self.params.clock_rate, 1)) == 0:
                self._publish_diagnostics(state)
        except Exception as exc:  # noqa: BLE001
            if self.context.ok():          # else SIGTERM: the context went away under a publish
                self.get_logger().error(f"tick failed: {exc}")

    def _publish_diagnostics(self, state) -> None:
        """``diagnostics``: sim time, paths, and the wall seconds at idle_time_scale by cause
        (``slow_wall_planning``, ``slow_wall_busy``, ``slow_wall_task_end``, ``slow_wall_sensing``; ``mission_sim`` reports the ones published
        when ``mission/status`` ended, ``mission_ended`` True)."""
        self.diag_pub.publish(stats_to_diagnostics(
            "vehicle_sim", self.get_fully_qualified_name(),
            {"sim_time": f"{self.sim_time:.1f}", "paths_received": self.paths_received,
             "paths_dropped": self.paths_dropped, "done": state.done,
             "distance_along": f"{state.distance_along:.1f}", "mission_ended": self._ended,
             **{f"slow_wall_{k}": f"{v:.2f}" for k, v in self.slow_wall.items()}},
            self.sim_time))


def main(args=None) -> None:
    """Entry point (Jazzy pattern)."""
    spin_node(VehicleSimNode, args, "vehicle_sim")


if __name__ == "__main__":
    main()
