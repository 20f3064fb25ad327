"""Kinematic AUV that follows a path at constant speed (pure numpy, no rclpy).

Used by the ``vehicle_sim`` node and by the mission manager's offline mode. The vehicle moves
along the polyline of the path at ``speed`` [m/s] (default 3 m/s, the paper's), its heading is
the direction of the current segment (NED yaw = atan2(east, north)), its pitch the climb angle
(positive nose up, i.e. decreasing depth). When the path is done it holds the last point.

A new path starts from the vehicle's current position: the part of the path the vehicle has
already flown past (a path replanned mid-leg starts where the vehicle was when the planner read
its position) is skipped by joining the path at its point nearest to the vehicle; if that point
is farther than ``join_tolerance`` [m], the vehicle first flies straight to it. Optionally (``follow_times``) the
vehicle follows the path's per-point times instead (position interpolated in time, clamped to the
path's time span; the first stamp is taken relative to the time the path was set).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv_path_planner.core.planner import nearest_on_polyline

from .sonar import Pose

__all__ = ["VehicleConfig", "VehicleState", "VehicleFollower"]


@dataclass(frozen=True)
class VehicleConfig:
    """Vehicle follower configuration."""

    speed: float = 3.0              # [m/s] constant along-path speed
    join_tolerance: float = 0.5     # [m] first path point closer than this is replaced by the vehicle position
    follow_times: bool = False      # follow the per-point times instead of the constant speed

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"VehicleConfig.speed must be > 0 [m/s], got {self.speed}")
        if not (math.isfinite(self.join_tolerance) and self.join_tolerance >= 0):
            raise ValueError(f"VehicleConfig.join_tolerance must be >= 0 [m], got {self.join_tolerance}")


@dataclass(frozen=True)
class VehicleState:
    """Vehicle state after a step.

    ``t`` [s] follower time, ``pose`` (NED position, yaw, pitch), ``velocity`` [m/s] NED,
    ``distance_along`` [m] flown on the current path, ``path_length`` [m] of the current path
    (incl. the join segment), ``index_reached``: index (in the given points) of the last path
    point passed (-1 before the first), ``done``: the end of the path has been reached (or there
    is no path).
    """

    t: float
    pose: Pose
    velocity: np.ndarray
    distance_along: float
    path_length: float
    index_reached: int
    done: bool


class VehicleFollower:
    """Constant-speed kinematic path follower.

    >>> v = VehicleFollower([0, 0, 10])
    >>> v.set_path([[0, 0, 10], [30, 0, 10]])
    >>> round(v.step(5.0).pose.position[0], 6)
    15.0
    """

    def __init__(self, position, yaw: float = 0.0, config: VehicleConfig | None = None,
                 t0: float = 0.0) -> None:
        self.config = config or VehicleConfig()
        p = np.asarray(position, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise ValueError("VehicleFollower: initial position must be finite")
        self._pos = p.copy()
        self._yaw = float(yaw)
        self._pitch = 0.0
        self._t = float(t0)
        self._vel = np.zeros(3)
        self._pts = np.zeros((0, 3))
        self._cum = np.zeros(0)
        self._idx_map = np.zeros(0, dtype=int)
        self._times: np.ndarray | None = None
        self._s = 0.0
        self._t_start = self._t
        self._done = True

    # ------------------------------------------------------------------ path
    def set_path(self, points, times=None) -> None:
        """Start following ``points [N, 3]`` [m] (NED); ``times [N]`` [s] optional.

        Raises ValueError for non-finite or badly shaped input (the current path is kept).
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0 or not np.all(np.isfinite(pts)):
            raise ValueError("VehicleFollower.set_path: points must be a finite [N, 3] array, N >= 1")
        tms = None
        if times is not None:
            tms = np.asarray(times, dtype=float).reshape(-1)
            if tms.size != len(pts) or not np.all(np.isfinite(tms)) or np.any(np.diff(tms) < 0):
                raise ValueError("VehicleFollower.set_path: times must be finite, non-decreasing, one per point")
        idx_map = np.arange(len(pts))
        pts, tms, idx_map = self._skip_passed_part(pts, tms, idx_map)
        if np.linalg.norm(pts[0] - self._pos) <= self.config.join_tolerance:
            pts = pts.copy()
            pts[0] = self._pos
        else:
            pts = np.vstack([self._pos, pts])
            idx_map = np.concatenate([[-1], idx_map])
            if tms is not None:
                tms = np.concatenate([[tms[0]], tms])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        self._pts = pts
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self._idx_map = idx_map
        self._times = tms
        self._s = 0.0
        self._t_start = self._t
        self._done = self._cum[-1] <= 0.0
        self._vel = np.zeros(3)
        self._update_attitude(0)

    def _skip_passed_part(self, pts: np.ndarray, tms: np.ndarray | None, idx_map: np.ndarray):
        """Drop the beginning of a path the vehicle has already flown past.

        A path replanned mid-leg starts where the vehicle was when the planner read its position;
        by the time the path arrives the vehicle has moved on along (nearly) the same curve. The
        vehicle joins the new path at its point nearest to the vehicle, searched only within an
        arc length of twice the distance to the path's first point (so a path that loops back near
        its start is never short-cut).
        """
        if len(pts) < 2:
            return pts, tms, idx_map
        reach = 2.0 * float(np.linalg.norm(pts[0] - self._pos)) + self.config.join_tolerance
        k, frac, proj, _, _ = nearest_on_polyline(pts, self._pos, max_arc=reach)
        if k < 0 or (k == 0 and frac == 0.0):
            return pts, tms, idx_map
        new_pts = np.vstack([proj, pts[k + 1:]])
        new_idx = np.concatenate([[idx_map[k]], idx_map[k + 1:]])
        new_tms = None
        if tms is not None:
            t_proj = tms[k] + frac * (tms[k + 1] - tms[k])
            new_tms = np.concatenate([[t_proj], tms[k + 1:]])
        return new_pts, new_tms, new_idx

    def _update_attitude(self, seg_i: int) -> None:
        if len(self._pts) < 2:
            return
        seg_i = int(min(max(seg_i, 0), len(self._pts) - 2))
        d = self._pts[seg_i + 1] - self._pts[seg_i]
        h = math.hypot(d[0], d[1])
        if h > 1e-9:
            self._yaw = math.atan2(d[1], d[0])
        if h > 1e-9 or abs(d[2]) > 1e-9:
            self._pitch = math.atan2(-d[2], h)

    def _s_at_time(self, t: float) -> float:
        tms = self._times
        rel = t - self._t_start + tms[0]
        return float(np.interp(rel, tms, self._cum))

    # ------------------------------------------------------------------ stepping
    def step(self, dt: float) -> VehicleState:
        """Advance ``dt`` [s] (>= 0) and return the new state."""
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"VehicleFollower.step: dt must be finite and >= 0, got {dt}")
        self._t += dt
        if self._done or len(self._pts) < 2:
            self._vel = np.zeros(3)
            return self.state()
        s_old = self._s
        if self.config.follow_times and self._times is not None:
            s_new = self._s_at_time(self._t)
        else:
            s_new = s_old + self.config.speed * dt
        total = float(self._cum[-1])
        if s_new >= total:
            s_new = total
            self._done = True
        seg_i = int(np.searchsorted(self._cum, s_new, side="right") - 1)
        seg_i = min(max(seg_i, 0), len(self._pts) - 2)
        seg_len = self._cum[seg_i + 1] - self._cum[seg_i]
        frac = 0.0 if seg_len <= 0 else (s_new - self._cum[seg_i]) / seg_len
        new_pos = self._pts[seg_i] + frac * (self._pts[seg_i + 1] - self._pts[seg_i])
        self._vel = (new_pos - self._pos) / dt if dt > 0 else np.zeros(3)
        if self._done:
            self._vel = np.zeros(3)
        self._pos = new_pos
        self._s = s_new
        self._update_attitude(seg_i)
        return self.state()

    def state(self) -> VehicleState:
        """The current state without moving."""
        if len(self._cum):
            k = int(np.searchsorted(self._cum, self._s + 1e-9, side="right") - 1)
            reached = int(self._idx_map[min(k, len(self._idx_map) - 1)]) if k >= 0 else -1
            total = float(self._cum[-1])
        else:
            reached, total = -1, 0.0
        return VehicleState(self._t, Pose(self._pos.copy(), self._yaw, self._pitch),
                            self._vel.copy(), float(self._s), total, reached, bool(self._done))

    @property
    def t(self) -> float:
        """Follower time [s]."""
        return self._t

    @property
    def position(self) -> np.ndarray:
        """Current NED position [m]."""
        return self._pos.copy()

    @property
    def path_points(self) -> np.ndarray:
        """The path being followed [N, 3] [m], from the point where the vehicle joined it
        (empty before the first path)."""
        return self._pts.copy()

    @property
    def done(self) -> bool:
        """True when the current path has been completed (or no path was given)."""
        return self._done
