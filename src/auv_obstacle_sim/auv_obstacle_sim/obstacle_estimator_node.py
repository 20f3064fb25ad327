"""obstacle_estimator: Kalman multi-target tracker over ``sonar/contacts``.

Publishes ``obstacles/tracks`` (ObstacleTracks with the drop counters; one message per processed
ping, or at most ``max_tracks_rate`` Hz of wall time; and after a wall second without one (the
sonar silent, a rate below 1 Hz), the tracks predicted to now with their grown covariance, after deleting those past
``max_coast_time`` / ``max_position_sigma``), ``obstacles/markers`` (MarkerArray, at most ``marker_rate`` Hz of wall time) and
``diagnostics`` (1 Hz wall time, every EstimatorStats counter).
"""

from __future__ import annotations

import time

from auv_common.throttle import KindThrottle
from auv_interfaces.msg import ObstacleTracks, SonarContacts
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from .node_main import RELIABLE_QOS, SENSOR_QOS, spin_node
from .conversions import msg_to_ping, stats_to_diagnostics, tracks_to_markers, tracks_to_msg
from .core.estimator import TrackManager, TrackManagerConfig


_KIND_NAMES = {"unknown": 0, "static_known": 1, "static_uncertain": 2, "moving": 3, "drifting": 4}
#: why a contact is dropped, by its EstimatorStats counter (one throttled warning per counter)
CONTACT_DROPS = {
    "contacts_nonfinite": "NaN or inf in a field",
    "contacts_bad_range": "range <= 0, beyond max_contact_range, or its surface beyond the ping's max_range",
    "contacts_bad_angle": "bearing outside [-pi, pi] or elevation outside [-pi/2, pi/2]",
    "contacts_bad_value": "negative radius or a sigma <= 0",
    "contacts_duplicate": "the same contact twice in the ping",
}
#: the counters of dropped or missed input (and resets) that make diagnostics WARN while they grow
WATCHED = ("pings_out_of_order", "pings_duplicate", "pings_future", "pings_stale", "pings_oversized",
           "pings_malformed", "pings_wrong_frame", "pings_missed", *CONTACT_DROPS, "clock_resets",
           "callback_errors")
#: [s] of wall time diagnostics stay WARN after the last dropped or missed input
DIAG_RECENT = 10.0

# name -> (default, description, range) for float parameters of TrackManagerConfig
FLOAT_PARAMS = {
    "process_noise": (1e-4, "default white-acceleration density q_a [m^2/s^3] (> 0)", (1e-12, 100.0)),
    "position_diffusion": (0.09, "default random-walk position diffusion [m^2/s]", (0.0, 100.0)),
    "gate_probability": (0.99999, "chi-square (3 dof) gate probability [-]", (0.5, 0.999999)),
    "max_coast_time": (120.0, "delete a track without update for this long [s]", (0.1, 1e6)),
    "max_position_sigma": (60.0, "delete a track whose position 1-sigma exceeds this [m]", (0.1, 1e5)),
    "init_velocity_sigma": (0.6, "1-sigma of the unknown initial velocity [m/s]", (0.01, 100.0)),
    "radius_process_noise": (0.05, "random-walk density of the radius filter [m^2/s]", (0.0, 100.0)),
    "radius_spread_gain": (0.05, "EMA gain of the radius-variation estimate [-]", (0.0, 1.0)),
    "future_tolerance": (10.0, "pings stamped later than max(now, last accepted stamp) + this are dropped [s]", (0.0, 1e6)),
    "max_ping_age": (600.0, "pings stamped earlier than now - this are dropped (stale: the sonar on another clock) [s]", (0.1, 1e9)),
    "max_contact_range": (10000.0, "contacts beyond this range are dropped [m]", (1.0, 1e6)),
}
INT_PARAMS = {
    "confirm_m": (3, "M of the M-of-N confirmation [-]", (1, 100)),
    "confirm_n": (5, "N of the M-of-N confirmation [-]", (1, 100)),
    "delete_misses": (8, "consecutive in-coverage misses deleting a confirmed track [-]", (1, 10000)),
    "max_contacts_per_ping": (500, "pings with more contacts are dropped (the association cost grows with the square of it) [-]", (1, 1000000)),
    "max_tracks": (5000, "no new tracks beyond this [-]", (1, 1000000)),
}


def _fr(lo: float, hi: float) -> list:
    return [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]


def _ir(lo: int, hi: int) -> list:
    return [IntegerRange(from_value=lo, to_value=hi, step=1)]


class ObstacleEstimatorNode(Node):
    """Thin node around :class:`TrackManager`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("obstacle_estimator", **kwargs)
        d = self.declare_parameter
        for name, (default, desc, (lo, hi)) in FLOAT_PARAMS.items():
            d(name, float(default), ParameterDescriptor(description=desc, floating_point_range=_fr(lo, hi)))
        for name, (default, desc, (lo, hi)) in INT_PARAMS.items():
            d(name, int(default), ParameterDescriptor(description=desc, integer_range=_ir(lo, hi)))
        d("default_kind", "unknown", ParameterDescriptor(
            description="kind given to new tracks, selects the process noise: unknown | "
                        "static_known | static_uncertain | moving | drifting"))
        d("publish_tentative", False, ParameterDescriptor(
            description="also publish tentative (unconfirmed) tracks on obstacles/tracks (bool)"))
        d("max_tracks_rate", 0.0, ParameterDescriptor(
            description="maximum obstacles/tracks rate [Hz, wall time] of the per-ping messages; 0 = one "
                        "message per ping; at least one message every wall second whatever the rate",
            floating_point_range=_fr(0.0, 1000.0)))
        d("marker_rate", 2.0, ParameterDescriptor(
            description="maximum MarkerArray rate [Hz, wall time]", floating_point_range=_fr(0.0, 100.0)))
        d("world_frame_id", "map", ParameterDescriptor(
            description="frame of the published tracks (NED); pings whose world_frame_id differs are dropped"))
        g = lambda n: self.get_parameter(n).value  # noqa: E731
        kind_name = str(g("default_kind")).lower()
        if kind_name not in _KIND_NAMES:
            raise ValueError(f"default_kind {kind_name!r} unknown (expected one of {', '.join(sorted(_KIND_NAMES))})")
        if not str(g("world_frame_id")).strip():
            raise ValueError("world_frame_id must name the world frame (pings stating another are dropped), got ''")
        kw = {n: float(g(n)) for n in FLOAT_PARAMS}
        kw.update({n: int(g(n)) for n in INT_PARAMS})
        # sensor poses must be in the frame the tracks are published in (no TF lookup here)
        cfg = TrackManagerConfig(default_kind=_KIND_NAMES[kind_name], world_frame=str(g("world_frame_id")),
                                 **kw)    # ValueError: refused
        self.manager = TrackManager(cfg)
        self.publish_tentative = bool(g("publish_tentative"))
        self.marker_period = 1.0 / float(g("marker_rate")) if float(g("marker_rate")) > 0 else None
        self.frame = str(g("world_frame_id"))
        self._last_marker = 0.0
        rate = float(g("max_tracks_rate"))
        self.tracks_period = 1.0 / rate if rate > 0 else 0.0
        self._last_tracks = 0.0
        self.callback_errors = 0
        self._warn = KindThrottle(self.get_logger().warning)   # one warning per drop reason every 5 s
        self._diag_prev: dict[str, int] = {}
        self._diag_recent: list[tuple[float, dict[str, int]]] = []   # (wall time, counters that grew)
        group = MutuallyExclusiveCallbackGroup()
        self.tracks_pub = self.create_publisher(ObstacleTracks, "obstacles/tracks", RELIABLE_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, "obstacles/markers", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "diagnostics", 10)
        self.create_subscription(SonarContacts, "sonar/contacts", self._on_contacts, SENSOR_QOS,
                                 callback_group=group)
        self.create_timer(1.0, self._on_diag, callback_group=group,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self._on_silence, callback_group=group,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"obstacle_estimator ready: sonar/contacts -> obstacles/tracks (frame {self.frame}, "
                               f"default kind {kind_name}, {'all' if self.publish_tentative else 'confirmed'} tracks)")

    def _checked_now(self) -> float:
        """The node clock [s]; 0 before a sim clock started. A jump back (a restarted
        simulation) or a bad stamp accepted before the clock started resets the tracks, said."""
        now = self.get_clock().now().nanoseconds * 1e-9
        note = self.manager.check_clock(now) if now > 0 else ""
        if note:
            self.get_logger().warning(f"tracks reset: {note}")
        return now

    def _on_contacts(self, msg: SonarContacts) -> None:
        try:
            now = self._checked_now()
            ping = msg_to_ping(msg)
            s = self.manager.stats
            before = {k: getattr(s, k) for k in (*CONTACT_DROPS, "pings_missed")}
            res = self.manager.process(ping, now=now if now > 0 else None)
            if not res.accepted:
                self._warn(res.reason, f"ping {msg.ping_id} dropped ({res.reason}): {res.detail}")
                return
            for k, why in CONTACT_DROPS.items():
                if getattr(s, k) > before[k]:
                    self._warn(k, f"ping {msg.ping_id}: {getattr(s, k) - before[k]} contact(s) dropped "
                                  f"({k[len('contacts_'):]}: {why})")
            if s.pings_missed > before["pings_missed"]:
                self._warn("pings_missed", f"{s.pings_missed - before['pings_missed']} ping(s) missed before ping "
                                           f"{msg.ping_id} (ids skipped: lost in transport, or the subscription "
                                           f"queue overflowed)")
            wall = time.monotonic()
            if self.tracks_period == 0.0 or wall - self._last_tracks >= self.tracks_period:
                self._last_tracks = wall
                tracks = self.manager.tracks(confirmed_only=not self.publish_tentative)
                self.tracks_pub.publish(tracks_to_msg(tracks, self.manager.stats, self.frame))
            if self.marker_period is not None and wall - self._last_marker >= self.marker_period:
                self._last_marker = wall
                self.marker_pub.publish(tracks_to_markers(self.manager.tracks(), self.frame))
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            if not self.context.ok():      # SIGTERM: the context went away under a publish
                return
            self.callback_errors += 1
            self.get_logger().error(f"contacts callback failed: {exc}", throttle_duration_sec=5.0)

    def _on_silence(self) -> None:
        """No tracks message for a wall second (the sonar silent, or a ``max_tracks_rate`` below
        1 Hz): age the tracks to now (growing keep-out, expiry past max_coast_time /
        max_position_sigma) and publish them, so the planners see the coasting; with no track the
        (empty) message is the estimator's heartbeat (path_planner calls tracks stale after
        TRACKS_STALE wall seconds without one)."""
        try:
            now = self._checked_now()
            # (0.5 s: this 1 s timer's tick after a message sent just over a second ago still sends)
            if time.monotonic() - self._last_tracks < 0.5 or now <= 0:
                return
            self._last_tracks = time.monotonic()
            deleted = self.manager.expire(now)
            if deleted:
                self.get_logger().info(f"{deleted} track(s) expired (coasted past max_coast_time / max_position_sigma)")
            tracks = self.manager.tracks(confirmed_only=not self.publish_tentative, t=now)
            self.tracks_pub.publish(tracks_to_msg(tracks, self.manager.stats, self.frame))
        except Exception as exc:  # noqa: BLE001 - a callback never raises
            if not self.context.ok():      # SIGTERM: the context went away under a publish
                return
            self.callback_errors += 1
            self.get_logger().error(f"silence check failed: {exc}", throttle_duration_sec=5.0)

    def _on_diag(self) -> None:
        """``diagnostics``: every counter; WARN while input was dropped or missed (or the tracks
        reset) in the last ``DIAG_RECENT`` wall seconds, naming what grew, else OK."""
        try:
            vals = self.manager.stats.as_dict()
            vals["tracks"] = len(self.manager)
            vals["callback_errors"] = self.callback_errors
            watched = {k: int(vals[k]) for k in WATCHED}
            wall = time.monotonic()
            grew = {k: v - self._diag_prev.get(k, 0) for k, v in watched.items() if v > self._diag_prev.get(k, 0)}
            self._diag_prev = watched
            if grew:
                self._diag_recent.append((wall, grew))
            self._diag_recent = [(w, g) for w, g in self._diag_recent if wall - w <= DIAG_RECENT]
            total: dict[str, int] = {}
            for _, g in self._diag_recent:
                for k, d in g.items():
                    total[k] = total.get(k, 0) + d
            level = 1 if total else 0
            message = ("dropped or missed input in the last %g s: " % DIAG_RECENT
                       + ", ".join(f"{k} +{d}" for k, d in sorted(total.items()))) if total else "ok"
            self.diag_pub.publish(stats_to_diagnostics(
                "obstacle_estimator", self.get_fully_qualified_name(), vals,
                self.get_clock().now().nanoseconds * 1e-9, level, message))
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"diagnostics failed: {exc}")


def main(args=None) -> None:
    """Entry point (Jazzy pattern)."""
    spin_node(ObstacleEstimatorNode, args, "obstacle_estimator")


if __name__ == "__main__":
    main()
