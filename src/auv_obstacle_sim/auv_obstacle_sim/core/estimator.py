"""Multi-target Kalman obstacle estimator (pure numpy/scipy/filterpy, no rclpy).

One ``filterpy.kalman.KalmanFilter`` per track, state ``[x y z vx vy vz]`` in the world frame
(NED, m and m/s), constant-velocity model with continuous white-acceleration process noise of
spectral density ``q`` [m^2/s^3]::

    F(dt) = [[I, dt I], [0, I]],   Q(dt) = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]

Measurements are the sonar contacts converted (debiased) to world Cartesian positions with the
polar -> Cartesian covariance ``R = J diag(s_r^2, s_b^2, s_e^2) J^T`` + the second-order
line-of-sight term (:mod:`.sonar`), with J evaluated at the track's predicted position
(decorrelated converted measurement; at the measured point only to start a new track).

Per ping: validate (bad pings/contacts are dropped and counted in :class:`EstimatorStats`),
predict every track to the ping stamp, gate with the squared Mahalanobis distance
``d^2 = y^T (H P H^T + R)^-1 y < chi2.ppf(gate_probability, 3)``, associate globally
(global nearest neighbour, ``scipy.optimize.linear_sum_assignment`` on ``d^2``), update, count
misses only for tracks inside the sonar coverage of that ping (a track outside the field of view
coasts), confirm with M-of-N, delete tentative tracks that can no longer reach M-of-N,
confirmed tracks after ``delete_misses`` consecutive in-coverage misses, and any track that
coasted longer than ``max_coast_time`` or whose position sigma exceeds ``max_position_sigma``.
Unassociated contacts outside every gate start tentative tracks. The radius is smoothed with a
scalar random-walk Kalman filter.

:meth:`TrackManager.tracks` returns :class:`TrackArrays` whose fields are the arguments of
``auv_path_planner.core.obstacles.ObstacleField.from_tracks`` (the one track predictor).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from auv_path_planner.core.obstacles import predict_tracks
from auv_common.limits import MAX_COORDINATE

from .tracks import (KIND_DRIFTING, KIND_MOVING, KIND_STATIC_KNOWN, KIND_STATIC_UNCERTAIN,  # noqa: F401
                     KIND_UNKNOWN, _KINDS, EstimatorStats, TrackArrays)
from .sonar import (Ping, cov_from_jacobian, in_coverage, polar_jacobian_world, polar_to_world,
                    polar_to_world_cov, world_to_polar)

__all__ = [
    "KIND_UNKNOWN", "KIND_STATIC_KNOWN", "KIND_STATIC_UNCERTAIN", "KIND_MOVING", "KIND_DRIFTING",
    "TrackManagerConfig", "EstimatorStats", "TrackArrays", "PingResult", "TrackManager",
    "cv_transition", "cv_process_noise",
]

def cv_transition(dt: float) -> np.ndarray:
    """6x6 constant-velocity transition over ``dt`` [s]."""
    f = np.eye(6)
    f[0, 3] = f[1, 4] = f[2, 5] = dt
    return f


def cv_process_noise(dt: float, q: float, diffusion: float = 0.0) -> np.ndarray:
    """6x6 discrete process noise over ``dt`` [s]: white acceleration of density ``q``
    [m^2/s^3] plus a position random walk of ``diffusion`` [m^2/s] (eq. 11)."""
    i3 = np.eye(3)
    out = q * np.block([[dt ** 3 / 3.0 * i3, dt ** 2 / 2.0 * i3], [dt ** 2 / 2.0 * i3, dt * i3]])
    out[:3, :3] += diffusion * dt * i3
    return out


@dataclass(frozen=True)
class TrackManagerConfig:
    """Estimator configuration (frozen, validated; units in the comments)."""

    process_noise: float = 1e-4            # [m^2/s^3] default white-acceleration density q_a
    position_diffusion: float = 0.09       # [m^2/s] default random-walk position diffusion (eq. 11 q^2)
    # per-kind overrides ((kind, q_a [m^2/s^3], diffusion [m^2/s]), ...); new tracks get
    # ``default_kind`` (the sonar cannot tell kinds; configure the kind you expect). Static and
    # quasi-static obstacles have a fixed centre (only the quasi-static radius varies), so their
    # true motion noise is exactly 0: any q_a > 0 inflates the covariance of a coasting track in
    # the direction the data pin down best (x - v dt) and makes it too conservative.
    noise_by_kind: tuple = ((KIND_STATIC_KNOWN, 0.0, 0.0), (KIND_STATIC_UNCERTAIN, 0.0, 0.0),
                            (KIND_MOVING, 1e-5, 0.09), (KIND_DRIFTING, 1e-5, 0.09))
    default_kind: int = KIND_UNKNOWN       # kind given to new tracks (selects the noise)
    gate_probability: float = 0.99999      # [-] chi-square (3 dof) gate probability (d2 < 25.9)
    confirm_m: int = 3                     # [-] M hits ...
    confirm_n: int = 5                     # [-] ... in the last N in-coverage pings
    delete_misses: int = 8                 # [-] consecutive in-coverage misses that delete a confirmed track
    max_coast_time: float = 120.0          # [s] without an update -> deleted
    max_position_sigma: float = 60.0       # [m] 1-sigma (largest axis) above which a track is deleted
    init_velocity_sigma: float = 0.6       # [m/s] 1-sigma of the unknown initial velocity (see README)
    radius_process_noise: float = 0.05     # [m^2/s] random-walk density of the radius filter
    radius_spread_gain: float = 0.05       # [-] EMA gain of the radius-variation estimate
    max_contacts_per_ping: int = 500       # [-] larger pings are dropped (oversized; cost ~ its square)
    max_tracks: int = 5000                 # [-] no new tracks beyond this
    future_tolerance: float = 10.0         # [s] (the node's default too) stamps later than max(now, last stamp) + this are dropped
    max_ping_age: float = 600.0            # [s] stamps earlier than now - this are dropped (stale: another clock)
    max_contact_range: float = 10000.0     # [m] ranges beyond this are dropped as malformed
    max_coordinate: float = MAX_COORDINATE  # [m] a sensor pose coordinate beyond this drops the ping (malformed)
    world_frame: str | None = None         # frame the sensor poses must be in (pings stating another are dropped); None: any

    def __post_init__(self) -> None:
        def pos(name: str, zero_ok: bool = False) -> None:
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
                raise ValueError(f"TrackManagerConfig.{name} must be {'>=' if zero_ok else '>'} 0, got {v!r}")
        for n in ("process_noise", "max_coast_time", "max_position_sigma", "init_velocity_sigma",
                  "max_contact_range", "max_coordinate", "max_ping_age"):
            pos(n)
        for n in ("radius_process_noise", "future_tolerance", "position_diffusion", "radius_spread_gain"):
            pos(n, zero_ok=True)
        if not 0.0 < self.gate_probability < 1.0:
            raise ValueError(f"TrackManagerConfig.gate_probability must be in (0, 1), got {self.gate_probability}")
        for n in ("confirm_m", "confirm_n", "delete_misses", "max_contacts_per_ping", "max_tracks"):
            v = getattr(self, n)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"TrackManagerConfig.{n} must be an integer >= 1, got {v!r}")
        if self.confirm_m > self.confirm_n:
            raise ValueError("TrackManagerConfig.confirm_m must be <= confirm_n")
        if self.world_frame is not None and not isinstance(self.world_frame, str):
            raise ValueError(f"TrackManagerConfig.world_frame must be a frame name or None, got {self.world_frame!r}")
        if self.default_kind not in _KINDS:
            raise ValueError(f"TrackManagerConfig.default_kind must be one of {_KINDS}")
        try:
            entries = [(int(k), float(q), float(d)) for k, q, d in self.noise_by_kind]
        except (TypeError, ValueError) as exc:
            raise ValueError("TrackManagerConfig.noise_by_kind must be ((kind, q_a, diffusion), ...)") from exc
        for k, q, d in entries:
            if k not in _KINDS or not (math.isfinite(q) and q >= 0 and math.isfinite(d) and d >= 0):
                raise ValueError(f"TrackManagerConfig.noise_by_kind has a bad entry {(k, q, d)!r}")

    def noise_for(self, kind: int) -> tuple[float, float]:
        """(q_a [m^2/s^3], diffusion [m^2/s]) for an obstacle kind (the defaults when not listed)."""
        for k, q, d in self.noise_by_kind:
            if int(k) == int(kind) and kind != KIND_UNKNOWN:
                return float(q), float(d)
        return float(self.process_noise), float(self.position_diffusion)

    @property
    def gate(self) -> float:
        """Squared-Mahalanobis gate threshold (chi-square, 3 dof)."""
        return float(chi2.ppf(self.gate_probability, 3))


@dataclass(frozen=True)
class PingResult:
    """Outcome of :meth:`TrackManager.process`."""

    accepted: bool
    reason: str = ""                 # the counter: pings_<reason> in EstimatorStats
    contacts_used: int = 0
    associated: int = 0
    created: int = 0
    deleted: int = 0
    assignment: dict = field(default_factory=dict)   # contact index (in the ping) -> track id
    detail: str = ""                 # what was wrong with a dropped ping, for a log line


class _Track:
    __slots__ = ("id", "kf", "q", "diff", "kind", "radius", "radius_var", "spread_var", "t", "t_created",
                 "t_update", "hits", "misses", "history", "confirmed")

    def __init__(self, tid: int, z: np.ndarray, r_cov: np.ndarray, radius: float,
                 radius_var: float, t: float, cfg: TrackManagerConfig) -> None:
        kf = KalmanFilter(dim_x=6, dim_z=3)
        kf.x = np.concatenate([z, np.zeros(3)]).reshape(6, 1)
        p = np.zeros((6, 6))
        p[:3, :3] = r_cov
        p[3:, 3:] = np.eye(3) * cfg.init_velocity_sigma ** 2
        kf.P = p
        kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        self.id = tid
        self.kf = kf
        self.kind = cfg.default_kind
        self.q, self.diff = cfg.noise_for(self.kind)
        self.radius = float(radius)
        self.radius_var = float(radius_var)
        self.spread_var = 0.0   # estimated variance of the true radius variation (quasi-static)
        self.t = float(t)
        self.t_created = float(t)
        self.t_update = float(t)
        self.hits = 1
        self.misses = 0
        self.history: deque = deque([True], maxlen=cfg.confirm_n)
        self.confirmed = cfg.confirm_m <= 1


class TrackManager:
    """Track management over sonar pings (see the module docstring for the algorithm).

    ``process(ping, now=None)`` consumes one :class:`~.sonar.Ping`; ``tracks()`` returns the
    current estimate as :class:`TrackArrays`; ``stats`` holds the counters.
    """

    def __init__(self, config: TrackManagerConfig | None = None) -> None:
        self.config = config or TrackManagerConfig()
        self.stats = EstimatorStats()
        self._tracks: list[_Track] = []
        self._next_id = 1
        self._last_stamp: float | None = None
        self._last_ping_id: int | None = None
        self._last_now: float | None = None
        self._unchecked = False          # the last stamp was accepted without a receiver clock
        self._gate = self.config.gate
        self._h = np.hstack([np.eye(3), np.zeros((3, 3))])

    # ------------------------------------------------------------------ validation
    def check_clock(self, now: float, jump_tolerance: float = 1.0) -> str:
        """Called with the receiver's clock ``now`` [s] (started: > 0) before a ping or an expiry: when that clock
        went back by more than ``jump_tolerance`` since the last call (a restarted simulation, a
        clock reset), or when pings accepted before it started left a last stamp more than
        ``future_tolerance`` ahead of it (a bad stamp would otherwise drop every later ping as out
        of order), the tracks and the last ping's stamp and id are forgotten (:meth:`reset`).
        Returns what was reset, for a log line ("" when nothing was)."""
        last, self._last_now = self._last_now, float(now)
        if last is not None and now < last - jump_tolerance:
            return f"the clock jumped back from {last:.3f} s to {now:.3f} s: {self.reset()} track(s) and the last stamp forgotten"
        if self._unchecked and self._last_stamp is not None and self._last_stamp > now + self.config.future_tolerance:
            ahead = self._last_stamp - now
            return (f"pings accepted before the clock started were stamped {ahead:.6g} s ahead of it "
                    f"({now:.3f} s): {self.reset()} track(s) and the last stamp forgotten")
        self._unchecked = False          # the last stamp is checked against this clock from now on
        return ""

    def reset(self) -> int:
        """Forget the tracks and the last ping's stamp and id, keeping the counters and the track
        ids' sequence (ids are not reused); returns the number of tracks forgotten
        (``clock_resets`` counts the resets)."""
        n = len(self._tracks)
        self._tracks = []
        self._last_stamp = self._last_ping_id = None
        self._unchecked = False
        self.stats.clock_resets += 1
        self.stats.tracks_deleted += n
        return n

    def _check_ping(self, ping: Ping, now: float | None) -> tuple[str, str]:
        """("", "") for a usable ping, else (reason: the counter's suffix, detail: what was wrong)."""
        want, frame = self.config.world_frame, getattr(ping, "world_frame", None)
        if want is not None and frame is not None and not (isinstance(frame, str) and frame == want):
            return "wrong_frame", (f"sensor pose in frame {frame!r}, not the estimator's world frame "
                                   f"{want!r} (no transform here)")
        try:
            stamp = float(ping.stamp)
            if not math.isfinite(stamp) or not ping.sensor_pose.is_finite():
                return "malformed", ("non-finite stamp or sensor pose (an orientation quaternion of norm 0 "
                                     "or with NaN gives no heading)")
            if float(np.max(np.abs(ping.sensor_pose.position))) > self.config.max_coordinate:
                return "malformed", f"sensor pose coordinate beyond {self.config.max_coordinate:g} m"
            arrays = [np.asarray(getattr(ping, n), dtype=float).reshape(-1) for n in
                      ("range", "bearing", "elevation", "radius", "range_sigma", "bearing_sigma",
                       "elevation_sigma", "radius_sigma")]
            if len({a.size for a in arrays}) != 1:
                return "malformed", "contact arrays of different lengths"
            if not all(math.isfinite(float(v)) and float(v) > 0 for v in
                       (ping.max_range, ping.horizontal_fov, ping.vertical_fov)):
                return "malformed", "max_range, horizontal_fov and vertical_fov must be finite and > 0"
        except (TypeError, ValueError, AttributeError):
            return "malformed", "fields of the wrong type or shape"
        if arrays[0].size > self.config.max_contacts_per_ping:
            return "oversized", f"{arrays[0].size} contacts > max_contacts_per_ping {self.config.max_contacts_per_ping}"
        if now is not None and math.isfinite(now):
            # measured from the later of the local clock and the last accepted stamp: a local
            # (sim) clock that lags the sonar's under load does not drop a steady ping stream,
            # while a stamp far ahead of both is still garbage
            ref = now if self._last_stamp is None else max(now, self._last_stamp)
            if stamp > ref + self.config.future_tolerance:
                return "future", f"stamp {stamp:.3f} s is more than {self.config.future_tolerance:g} s ahead"
            if stamp < now - self.config.max_ping_age:
                return "stale", (f"stamp {stamp:.3f} s is {now - stamp:.6g} s behind the clock's {now:.3f} s "
                                 f"(more than max_ping_age {self.config.max_ping_age:g} s): the sonar and the "
                                 f"estimator on different clocks (use_sim_time)?")
        if self._last_stamp is not None:
            if stamp < self._last_stamp:
                return "out_of_order", f"stamp {stamp:.3f} s before the last ping's {self._last_stamp:.3f} s"
            if stamp == self._last_stamp:
                return "duplicate", f"stamp {stamp:.3f} s repeated"
        return "", ""

    def _valid_contacts(self, ping: Ping) -> np.ndarray:
        s = self.stats
        r = np.asarray(ping.range, float).reshape(-1)
        b = np.asarray(ping.bearing, float).reshape(-1)
        e = np.asarray(ping.elevation, float).reshape(-1)
        rad = np.asarray(ping.radius, float).reshape(-1)
        sr = np.asarray(ping.range_sigma, float).reshape(-1)
        sb = np.asarray(ping.bearing_sigma, float).reshape(-1)
        se = np.asarray(ping.elevation_sigma, float).reshape(-1)
        srad = np.asarray(ping.radius_sigma, float).reshape(-1)
        allv = np.stack([r, b, e, rad, sr, sb, se, srad], axis=1)
        finite = np.all(np.isfinite(allv), axis=1)
        s.contacts_nonfinite += int(np.count_nonzero(~finite))
        with np.errstate(invalid="ignore"):
            # the echo comes from the surface: within the ping's own max_range, give or take 5 sigma
            good_r = (r > 0) & (r <= self.config.max_contact_range) \
                & (r - np.maximum(rad, 0.0) <= float(ping.max_range) + 5.0 * np.hypot(sr, srad))
            good_a = (np.abs(b) <= math.pi + 1e-9) & (np.abs(e) <= 0.5 * math.pi + 1e-9)
            good_v = (rad >= 0) & (sr > 0) & (sb > 0) & (se > 0) & (srad >= 0)
        bad_r = finite & ~good_r
        s.contacts_bad_range += int(np.count_nonzero(bad_r))
        bad_a = finite & good_r & ~good_a
        s.contacts_bad_angle += int(np.count_nonzero(bad_a))
        bad_v = finite & good_r & good_a & ~good_v
        s.contacts_bad_value += int(np.count_nonzero(bad_v))
        ok = finite & good_r & good_a & good_v
        idx = np.flatnonzero(ok)
        if idx.size > 1:
            _, first = np.unique(allv[idx][:, :3], axis=0, return_index=True)
            keep = np.sort(first)
            s.contacts_duplicate += int(idx.size - keep.size)
            idx = idx[keep]
        return idx

    # ------------------------------------------------------------------ main step
    def process(self, ping: Ping, now: float | None = None) -> PingResult:
        """Consume one ping; ``now`` [s] (the receiver's clock; None: not started) rejects future
        and stale stamps.

        Never raises on bad data: the ping or contacts are dropped and counted in ``stats``.
        """
        reason, detail = self._check_ping(ping, now)
        s = self.stats
        if reason:
            setattr(s, "pings_" + reason, getattr(s, "pings_" + reason) + 1)
            return PingResult(False, reason, detail=detail)
        stamp = float(ping.stamp)
        idx = self._valid_contacts(ping)
        self._last_stamp = stamp
        self._unchecked = now is None or not math.isfinite(now)
        try:
            pid = int(ping.ping_id)
        except (TypeError, ValueError):
            pid = None
        if pid is not None and self._last_ping_id is not None and pid > self._last_ping_id + 1:
            s.pings_missed += pid - self._last_ping_id - 1   # a lower id: the sonar restarted
        self._last_ping_id = pid
        s.pings_processed += 1
        if np.asarray(ping.range).size == 0:
            s.pings_empty += 1
        s.contacts_processed += int(idx.size)
        pose = ping.sensor_pose
        col = lambda name: np.asarray(getattr(ping, name), float).reshape(-1)[idx]  # noqa: E731
        if idx.size:
            z = polar_to_world(pose, col("range"), col("bearing"), col("elevation"),
                               col("bearing_sigma"), col("elevation_sigma"))
            r_cov = polar_to_world_cov(pose, col("range"), col("bearing"), col("elevation"),
                                       col("range_sigma"), col("bearing_sigma"), col("elevation_sigma"))
        else:
            z, r_cov = np.zeros((0, 3)), np.zeros((0, 3, 3))
        rad = np.asarray(ping.radius, float).reshape(-1)[idx]
        rad_var = np.maximum(np.asarray(ping.radius_sigma, float).reshape(-1)[idx] ** 2, 1e-6)
        finite_z = np.all(np.isfinite(z), axis=1) & np.all(np.isfinite(r_cov.reshape(-1, 9)), axis=1)
        if not np.all(finite_z):  # a pose/contact combination that overflowed
            s.contacts_nonfinite += int(np.count_nonzero(~finite_z))
            idx, z, r_cov, rad, rad_var = idx[finite_z], z[finite_z], r_cov[finite_z], rad[finite_z], rad_var[finite_z]

        self._predict_all(stamp)
        tracks = self._tracks
        nt, nc = len(tracks), z.shape[0]
        assigned_track = np.full(nc, -1)
        in_any_gate = np.zeros(nc, bool)
        r_pair = None
        if nt and nc:
            xs = np.array([t.kf.x[:3, 0] for t in tracks])
            ps = np.array([t.kf.P[:3, :3] for t in tracks])
            y = z[None, :, :] - xs[:, None, :]                      # [T, C, 3]
            # decorrelated conversion: the contact covariance is evaluated at each track's
            # predicted position (the Jacobian at the measured point correlates with the error)
            rt, bt, et = world_to_polar(pose, xs)
            jt = polar_jacobian_world(pose, rt, bt, et)[:, None]     # [T, 1, 3, 3]
            r_pair = cov_from_jacobian(jt, rt[:, None], col("range_sigma")[None, :],
                                       col("bearing_sigma")[None, :], col("elevation_sigma")[None, :])
            big = (ps[:, None, :, :] + r_pair)                       # [T, C, 3, 3]
            try:
                sol = np.linalg.solve(big, y[..., None])[..., 0]
            except np.linalg.LinAlgError:   # a singular pair: that pair alone is out of every gate
                with np.errstate(invalid="ignore", over="ignore"):
                    bad = ~(np.abs(np.linalg.det(big)) > 0.0)        # (NaN too)
                sol = np.linalg.solve(np.where(bad[..., None, None], np.eye(3), big), y[..., None])[..., 0]
                sol[bad] = np.nan
            d2 = np.einsum("tci,tci->tc", y, sol)
            d2 = np.where(np.isfinite(d2) & (d2 >= 0), d2, np.inf)
            gated = d2 < self._gate
            in_any_gate = gated.any(axis=0)
            if gated.any():
                cost = np.where(gated, d2, 1e9)
                rows, cols = linear_sum_assignment(cost)
                for ti, ci in zip(rows, cols):
                    if gated[ti, ci]:
                        assigned_track[ci] = ti
        updated = np.zeros(nt, bool)
        assignment = {}
        for ci in np.flatnonzero(assigned_track >= 0):
            tr = tracks[assigned_track[ci]]
            if self._update(tr, z[ci], r_pair[assigned_track[ci], ci], rad[ci], rad_var[ci], stamp):
                updated[assigned_track[ci]] = True
                assignment[int(idx[ci])] = tr.id
                s.contacts_associated += 1
        # misses (only where the sonar could have seen the track) and deletion
        covered = np.zeros(nt, bool)
        if nt:
            xs = np.array([t.kf.x[:3, 0] for t in tracks])
            covered = in_coverage(pose, xs, float(ping.max_range), float(ping.horizontal_fov),
                                  float(ping.vertical_fov), np.array([t.radius for t in tracks]),
                                  float(getattr(ping, "min_range", 0.0)))
        cfg = self.config
        survivors, deleted = [], 0
        for i, tr in enumerate(tracks):
            if not updated[i] and covered[i]:
                tr.misses += 1
                tr.history.append(False)
            sig = math.sqrt(max(float(np.max(np.diag(tr.kf.P)[:3])), 0.0))
            if tr.confirmed:
                dead = tr.misses >= cfg.delete_misses
            else:
                dead = tr.misses >= cfg.confirm_n - cfg.confirm_m + 1
            dead = dead or (stamp - tr.t_update > cfg.max_coast_time) or sig > cfg.max_position_sigma
            if dead:
                deleted += 1
            else:
                survivors.append(tr)
        self._tracks = survivors
        s.tracks_deleted += deleted
        # new tentative tracks from contacts outside every gate
        created = 0
        for ci in np.flatnonzero((assigned_track < 0) & ~in_any_gate):
            if len(self._tracks) >= cfg.max_tracks:
                break
            self._tracks.append(_Track(self._next_id, z[ci], r_cov[ci], rad[ci], rad_var[ci],
                                       stamp, cfg))
            assignment[int(idx[ci])] = self._next_id
            if self._tracks[-1].confirmed:
                s.tracks_confirmed += 1
            self._next_id += 1
            created += 1
        s.tracks_created += created
        return PingResult(True, "", int(idx.size), int(np.count_nonzero(updated)), created,
                          deleted, assignment)

    def _predict_all(self, stamp: float) -> None:
        cache: dict = {}
        for tr in self._tracks:
            dt = stamp - tr.t
            if dt <= 0:
                continue
            key = (dt, tr.q, tr.diff)
            if key not in cache:
                cache[key] = (cv_transition(dt), cv_process_noise(dt, tr.q, tr.diff))
            f, q = cache[key]
            tr.kf.predict(F=f, Q=q)
            tr.radius_var += self.config.radius_process_noise * dt
            tr.t = stamp

    def _update(self, tr: _Track, z: np.ndarray, r_cov: np.ndarray, radius: float,
                radius_var: float, stamp: float) -> bool:
        kf = tr.kf
        x0, p0 = kf.x.copy(), kf.P.copy()
        try:
            kf.update(z.reshape(3, 1), R=r_cov)
            ok = bool(np.all(np.isfinite(kf.x)) and np.all(np.isfinite(kf.P)))
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):
            ok = False
        if not ok:
            kf.x, kf.P = x0, p0
            self.stats.updates_rejected += 1
            return False
        kf.P = 0.5 * (kf.P + kf.P.T)
        # radius: scalar Kalman filter; the measurement variance includes the estimated spread
        # of the true radius (quasi-static obstacles vary independently at every instant)
        innov = radius - tr.radius
        s_var = tr.radius_var + radius_var + tr.spread_var
        a = self.config.radius_spread_gain
        tr.spread_var = max((1.0 - a) * tr.spread_var + a * (innov * innov - tr.radius_var - radius_var), 0.0)
        k = tr.radius_var / s_var
        tr.radius = max(tr.radius + k * innov, 0.0)
        tr.radius_var = (1.0 - k) * tr.radius_var
        tr.hits += 1
        tr.misses = 0
        tr.history.append(True)
        tr.t_update = stamp
        if not tr.confirmed and sum(tr.history) >= self.config.confirm_m:
            tr.confirmed = True
            self.stats.tracks_confirmed += 1
        return True

    # ------------------------------------------------------------------ output
    def expire(self, now: float) -> int:
        """Delete the tracks that coasted past ``max_coast_time`` or whose position sigma,
        predicted to ``now`` [s], exceeds ``max_position_sigma``: the ageing a silent sonar
        gives no ping to trigger. Counted in ``tracks_deleted``; returns the number deleted."""
        if not self._tracks or now is None or not math.isfinite(now):
            return 0
        cfg = self.config
        arr = self.tracks(t=now)                 # every track, in order, predicted to now
        sig = np.sqrt(np.maximum(np.max(np.diagonal(arr.covariance[:, :3, :3], axis1=1, axis2=2),
                                        axis=1), 0.0))
        keep = [tr for tr, sg in zip(self._tracks, sig)
                if not (arr.t_ref - tr.t_update > cfg.max_coast_time or sg > cfg.max_position_sigma)]
        deleted = len(self._tracks) - len(keep)
        self._tracks = keep
        self.stats.tracks_deleted += deleted
        return deleted

    @property
    def last_stamp(self) -> float | None:
        """Stamp [s] of the last processed ping (None before the first)."""
        return self._last_stamp

    def tracks(self, confirmed_only: bool = False, t: float | None = None) -> TrackArrays:
        """Current tracks as arrays at the last ping stamp, or predicted to ``t`` [s] if later.

        The prediction uses ``auv_path_planner.core.obstacles.predict_tracks`` (the one track
        predictor) with the filter's q_a and position diffusion.
        """
        sel = [tr for tr in self._tracks if tr.confirmed or not confirmed_only]
        t_ref = self._last_stamp if self._last_stamp is not None else 0.0
        if t is not None and math.isfinite(t) and t > t_ref:
            t_ref = float(t)
        if not sel:
            return TrackArrays.empty(t_ref)
        x0 = np.array([tr.kf.x[:, 0] for tr in sel])
        p0 = np.array([tr.kf.P for tr in sel])
        t_tr = np.array([tr.t for tr in sel])
        x, ps = predict_tracks(t_tr, x0, p0, np.array([tr.q for tr in sel]), t_ref,
                               diffusion=np.array([tr.diff for tr in sel]))
        rv = np.array([tr.radius_var + tr.spread_var
                       + self.config.radius_process_noise * max(t_ref - tr.t, 0.0) for tr in sel])
        return TrackArrays(
            t_ref=float(t_ref),
            ids=np.array([tr.id for tr in sel], dtype=np.int64),
            position=x[:, :3].copy(), velocity=x[:, 3:].copy(), covariance=ps,
            radius=np.array([tr.radius for tr in sel]), radius_sigma=np.sqrt(rv),
            process_noise=np.array([tr.q for tr in sel]),
            diffusion=np.array([tr.diff for tr in sel]),
            kind=np.array([tr.kind for tr in sel], dtype=np.int64),
            age=np.array([t_ref - tr.t_created for tr in sel]),
            hits=np.array([tr.hits for tr in sel], dtype=np.int64),
            misses=np.array([tr.misses for tr in sel], dtype=np.int64),
            confirmed=np.array([tr.confirmed for tr in sel], dtype=bool),
        )

    def __len__(self) -> int:
        return len(self._tracks)
