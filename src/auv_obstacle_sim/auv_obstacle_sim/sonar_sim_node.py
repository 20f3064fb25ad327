"""sonar_sim: ground-truth obstacle world + simulated sonar.

Subscribes ``odom`` (vehicle pose) and ``route`` (transient local; obstacles are placed on each
new leg with the eq. 13 generator unless ``scenario_file`` is given); publishes
``sonar/contacts`` (sensor-data QoS) at ``ping_rate`` in ROS time and ``sonar/ground_truth``
(ObstacleTracks with the true states; for tests and evaluation only: after every ping cycle,
after obstacles are placed, and at least once per wall second even without clock or odometry),
``obstacles/known`` (ObstacleTracks, transient local: the chart, i.e. the STATIC_KNOWN obstacles,
the paper's kind known before the mission; republished when obstacles are placed; what the
path planner plans around besides the sonar tracks, as the offline mission's planner does) and
``diagnostics`` (1 Hz wall).

Pings are generated on a fixed grid of stamps ``k / ping_rate`` of ROS time; when the (simulated)
clock advances by more than one period between callbacks, the missed pings are generated with
the vehicle pose extrapolated from the last odometry (at most ``max_pings_per_cycle``), so the
ping rate holds in simulated time whatever the clock granularity.
"""

from __future__ import annotations

import math
import time

import numpy as np
from auv_interfaces.msg import ObstacleTracks, Route, SonarContacts
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from auv_common.limits import MAX_COORDINATE, SPEED_RANGE, position_ok
from auv_common.node_main import ODOM_SUB_QOS
from auv_path_planner.core.obstacles import ObstacleKind
from auv_path_planner.core.scenario import load_sampler

from .node_main import RELIABLE_QOS, SENSOR_QOS, spin_node
from .conversions import (odom_to_pose, ping_to_msg, route_to_legs, stats_to_diagnostics,
                          truth_to_msg)
from .core.sonar import Pose, SonarModel
from .core.simulate import SonarSimulation
from .core.world import LEG_KINDS, CurrentField, ScenarioError, World

#: wall seconds after start before a sonar that does not ping says why (``idle_reason``)
IDLE_GRACE = 5.0

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)

# name -> (default, description, (lo, hi)); every float field of SonarModel
SONAR_PARAMS = {
    "max_range": (150.0, "sonar maximum range [m]", (1.0, 2000.0)),
    "min_range": (1.0, "sonar blanking distance [m]", (0.0, 100.0)),
    "horizontal_fov": (math.radians(130.0), "full horizontal field of view [rad] (2*pi = 360 deg)",
                       (0.01, 2.0 * math.pi)),
    "vertical_fov": (math.radians(20.0), "full vertical field of view [rad]", (0.01, math.pi)),
    "ping_rate": (1.0, "pings per second of ROS (simulated) time [Hz]", (0.01, 100.0)),
    "range_sigma0": (0.1, "range noise 1-sigma at zero range [m]", (1e-6, 100.0)),
    "range_sigma_per_m": (0.005, "range noise growth with range [m/m]", (0.0, 1.0)),
    "bearing_sigma0": (math.radians(0.5), "bearing noise 1-sigma at zero range [rad]", (1e-6, 1.0)),
    "bearing_sigma_per_m": (math.radians(1.0) / 100.0, "bearing noise growth [rad/m]", (0.0, 0.1)),
    "elevation_sigma0": (math.radians(0.5), "elevation noise 1-sigma at zero range [rad]", (1e-6, 1.0)),
    "elevation_sigma_per_m": (math.radians(1.0) / 100.0, "elevation noise growth [rad/m]", (0.0, 0.1)),
    "p_detect_near": (0.98, "detection probability at zero range [-]", (0.0, 1.0)),
    "p_detect_far": (0.7, "detection probability at max range [-]", (0.0, 1.0)),
    "clutter_rate": (0.2, "mean false alarms per ping (Poisson) [1/ping]", (0.0, 1000.0)),
    "clutter_radius_mean": (2.0, "mean radius of a false alarm [m]", (0.0, 100.0)),
    "radius_sigma0": (0.5, "radius estimate noise 1-sigma at zero range [m]", (0.0, 100.0)),
    "radius_sigma_per_m": (0.005, "radius estimate noise growth [m/m]", (0.0, 1.0)),
}


#: Every parameter of sonar_sim: (name, default, description with unit, range or None). The type is
#: the default's (float -> FloatingPointRange, int -> IntegerRange); see config/sonar_sim.yaml.
PARAMS = [
    ("scenario_file", "",
     "scenario JSON file (auv_path_planner format); empty: place obstacles per route leg", None),
    ("seed", 0, "random seed [-]", (0, 2**31 - 1)),
    ("obstacles_per_leg", 5, "obstacles placed on each new route leg (eq. 13); the least count when "
     "obstacles_per_leg_max is set [-]", (0, 200)),
    ("obstacles_per_leg_max", -1, "most obstacles on a leg: the count is drawn uniformly from "
     "[obstacles_per_leg, obstacles_per_leg_max]; -1 = exactly obstacles_per_leg [-]", (-1, 200)),
    ("leg_probability", 1.0, "probability that a new route leg gets obstacles at all [-]", (0.0, 1.0)),
    ("scenario_kind", "moving", "obstacle scenario per leg: static | moving | current, or a comma "
     "list of them (each leg draws one uniformly, e.g. 'static,moving,current')", None),
    ("vehicle_speed", 3.0, "vehicle speed used by the placement (passing times) [m/s]", SPEED_RANGE),
    ("world_step", 1.0, "ground-truth integration step [s]", (0.01, 60.0)),
    ("current_variation_amplitude", 0.0, "amplitude of the spatial current variation [m/s]", (0.0, 5.0)),
    ("current_variation_wavelength", 2000.0, "wavelength of the spatial current variation [m]", (1.0, 1e6)),
    *[(name, float(default), desc, rng) for name, (default, desc, rng) in SONAR_PARAMS.items()],
    ("max_pings_per_cycle", 50, "most pings generated in one callback when the clock jumps [-]", (1, 10000)),
    ("max_odom_age", 60.0, "no pings when the last odometry is older than this [s]", (0.0, 1e6)),
    ("history_window", 600.0, "ground-truth history kept behind now; 0 = all (memory of long runs) [s]",
     (0.0, 1e9)),
    ("retire_after", 43200.0,
     "obstacles placed longer ago than this are removed from the world; 0 = never [s]", (0.0, 1e9)),
    ("publish_ground_truth", True, "publish sonar/ground_truth (bool)", None),
    ("publish_known", True, "publish the STATIC_KNOWN obstacles on obstacles/known, the chart the "
     "path planner plans around (bool)", None),
    ("frame_id", "sonar", "sonar frame id of the contacts", None),
    ("world_frame_id", "map", "world frame id (NED)", None),
]


def _fr(lo: float, hi: float) -> list:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


def _ir(lo: int, hi: int) -> list:
    return [IntegerRange(from_value=lo, to_value=hi, step=1)]


class SonarSimNode(Node):
    """Thin node around :class:`World` and :class:`SonarModel`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sonar_sim", **kwargs)
        for name, default, desc, rng in PARAMS:
            d = ParameterDescriptor(description=desc)
            if rng is not None and isinstance(default, float):
                d.floating_point_range = _fr(*rng)
            elif rng is not None:
                d.integer_range = _ir(*rng)
            self.declare_parameter(name, default, d)
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        self.sonar = SonarModel(**{n: float(g(n)) for n in SONAR_PARAMS})
        self.kinds = tuple(k.strip() for k in str(g("scenario_kind")).split(","))
        if not self.kinds or any(k not in LEG_KINDS for k in self.kinds):
            raise ValueError(f"scenario_kind {g('scenario_kind')!r} unknown (expected "
                             f"{' | '.join(LEG_KINDS)} or a comma list of them)")
        lo, hi = int(g("obstacles_per_leg")), int(g("obstacles_per_leg_max"))
        if 0 <= hi < lo:
            raise ValueError(f"obstacles_per_leg_max {hi} < obstacles_per_leg {lo} (-1 = exactly obstacles_per_leg)")
        self.count = (lo, max(lo, hi))
        self.leg_probability = float(g("leg_probability"))
        self.speed = float(g("vehicle_speed"))
        self.max_pings = int(g("max_pings_per_cycle"))
        self.max_odom_age = float(g("max_odom_age"))
        self.history_window = float(g("history_window"))
        self.retire_after = float(g("retire_after"))
        self.publish_truth = bool(g("publish_ground_truth"))
        self.publish_known = bool(g("publish_known"))
        self.frame_id, self.world_frame = str(g("frame_id")), str(g("world_frame_id"))
        self.rng = np.random.default_rng(int(g("seed")))
        amp = float(g("current_variation_amplitude"))
        cur = CurrentField(amplitude=amp, wavelength=float(g("current_variation_wavelength"))) \
            if amp > 0 else None
        self.scenario_file = str(g("scenario_file"))
        if self.scenario_file:
            self.world = World.from_file(self.scenario_file, rng=self.rng, step=float(g("world_step")))
            self.get_logger().info(f"scenario {self.scenario_file}: {len(self.world)} obstacles")
        else:
            self.world = World((), rng=self.rng, current=cur, step=float(g("world_step")))
            if self.count[1] > 0 and self.leg_probability > 0.0:
                load_sampler()      # now, not at the first route (a wall second without pings)
        self.sim = SonarSimulation(self.world, self.sonar, self.rng, self.kinds, self.count,
                                   self.speed, self.max_pings, self.max_odom_age, self.leg_probability)
        self.pose: Pose | None = None
        self.pose_t = 0.0
        self.vel = np.zeros(3)
        self._last_truth_wall = 0.0
        self._started = time.monotonic()
        self.counts = {"pings": 0, "odom_dropped": 0, "routes": 0, "routes_dropped": 0,
                       "pings_skipped": 0, "obstacles_retired": 0}
        group = MutuallyExclusiveCallbackGroup()
        self.contacts_pub = self.create_publisher(SonarContacts, "sonar/contacts", SENSOR_QOS)
        self.truth_pub = self.create_publisher(ObstacleTracks, "sonar/ground_truth", RELIABLE_QOS)
        self.known_pub = self.create_publisher(ObstacleTracks, "obstacles/known", LATCHED)
        self._publish_known(0.0)   # a scenario file's chart, or (placement per route) none yet
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(Odometry, "odom", self._on_odom, ODOM_SUB_QOS, callback_group=group)
        self.create_subscription(Route, "route", self._on_route, LATCHED, callback_group=group)
        self.create_timer(1.0 / self.sonar.ping_rate, self._on_timer, callback_group=group)
        self.create_timer(1.0, self._on_diag, callback_group=group,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        where = (f"scenario file {self.scenario_file}" if self.scenario_file else
                 f"{'-'.join(map(str, sorted(set(self.count))))} obstacles ({', '.join(self.kinds)}) placed "
                 f"on each leg of the routes published on route")
        self.get_logger().info(f"sonar_sim ready: odom -> sonar/contacts at {self.sonar.ping_rate:g} Hz of "
                               f"{'sim' if g('use_sim_time') else 'system'} time; {where}")

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def idle_reason(self) -> str | None:
        """Why the sonar does not ping (no clock yet, no odometry yet), or None."""
        if self._now() <= 0.0:
            return ("no pings: waiting for /clock (use_sim_time is set and no clock message has arrived: "
                    "vehicle_sim publishes it; beside another vehicle start sonar_sim with --ros-args -p use_sim_time:=false)")
        if self.pose is None:
            return "no pings: no odometry on odom yet"
        return None

    def _on_odom(self, msg: Odometry) -> None:
        try:
            t, pose, vel = odom_to_pose(msg)
            if not position_ok(pose.position):
                raise ValueError(f"position not finite or beyond {MAX_COORDINATE:g} m")
            if not (math.isfinite(pose.yaw) and math.isfinite(pose.pitch) and np.all(np.isfinite(vel))
                    and math.isfinite(t)):
                raise ValueError("attitude, velocity or stamp not finite")
            self.pose, self.pose_t, self.vel = pose, t, vel
        except Exception as exc:  # noqa: BLE001
            self.counts["odom_dropped"] += 1
            self.get_logger().warning(f"odom dropped: {exc}", throttle_duration_sec=5.0)

    def _on_route(self, msg: Route) -> None:
        try:
            if self.scenario_file:
                return
            added = self.sim.place_route(route_to_legs(msg, self._now()))
            self.get_logger().info(f"route {msg.route_id}: placed {added} obstacles "
                                   f"({len(self.world)} in the world)")
            if added:
                self._publish_truth(self._now())
                self._publish_known(self._now())
        except Exception as exc:  # noqa: BLE001
            self.counts["routes_dropped"] += 1
            self.get_logger().error(f"route dropped: {exc}")
        finally:            # counted once handled: a reader of the count sees its obstacles placed
            self.counts["routes"] += 1

    def _on_timer(self) -> None:
        try:
            now = self._now()
            if self.pose is None or now <= 0.0:
                return
            pings = self.sim.pings_until(now, self.pose, self.vel, self.pose_t)
            for ping in pings:
                self.contacts_pub.publish(ping_to_msg(ping, self.frame_id, self.world_frame))
            self.counts["pings"] += len(pings)
            self.counts["pings_skipped"] = self.sim.pings_skipped
            if pings:
                self._publish_truth(pings[-1].stamp)
        except Exception as exc:  # noqa: BLE001
            if self.context.ok():   # else SIGINT / SIGTERM: the context went away under a publish
                self.get_logger().error(f"ping failed: {exc}", throttle_duration_sec=5.0)

    def _publish_known(self, t: float) -> None:
        if self.publish_known:
            self.known_pub.publish(truth_to_msg(self.world.truth_at(t).of_kind(ObstacleKind.STATIC_KNOWN),
                                                self.world_frame))

    def _publish_truth(self, t: float) -> None:
        if self.publish_truth:
            self.truth_pub.publish(truth_to_msg(self.world.truth_at(t), self.world_frame))
            self._last_truth_wall = time.monotonic()

    def _on_diag(self) -> None:
        try:
            now = self._now()
            if now > 0:   # bounded memory in long runs; a scenario file's obstacles are never retired
                keep = now - self.history_window if self.history_window > 0 else -math.inf
                retire = now - self.retire_after if self.retire_after > 0 and not self.scenario_file else None
                self.counts["obstacles_retired"] += self.world.forget_before(keep, retire)
                if retire is not None:
                    self.sim.release_before(retire)     # their corridors are populated again
            if time.monotonic() - self._last_truth_wall > 0.9:
                self._publish_truth(max(self._now(), 0.0))   # also when no clock/odom runs
            why = self.idle_reason()
            if why and time.monotonic() - self._started > IDLE_GRACE:
                self.get_logger().warning(why, throttle_duration_sec=10.0)
            vals = dict(self.counts)
            vals["obstacles"] = len(self.world)
            self.diag_pub.publish(stats_to_diagnostics("sonar_sim", self.get_fully_qualified_name(), vals,
                                                       self._now()))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"diagnostics failed: {exc}")


def main(args=None) -> None:
    """Entry point (Jazzy pattern)."""
    spin_node(SonarSimNode, args, "sonar_sim", fatal=(ScenarioError,), fatal_prefix="bad scenario")


if __name__ == "__main__":
    main()
