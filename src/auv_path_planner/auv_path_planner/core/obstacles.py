"""The ONE obstacle model of the stack (paper section 4, eq. 11-12): kinds, prediction, keep-out.

Frames/units: world frame ``map`` (NED, z = depth >= 0), metres, seconds (absolute mission
time), m/s.

Obstacle kinds (values equal ``auv_interfaces/msg/ObstacleTrack`` ``KIND_*``):

* ``STATIC_KNOWN`` (1): from the offline map. Fixed centre, fixed radius, no uncertainty growth.
  keep-out = radius.
* ``STATIC_UNCERTAIN`` (2): quasi-static "no-fly zone". Fixed centre; the radius varies within a
  bound, r(t) ~ N(radius, radius_sigma^2) truncated to +-``RADIUS_BOUND_SIGMAS`` sigma,
  independently at every instant (paper: "independent of its previous value").
  keep-out = radius + k_r * radius_sigma (k_r defaults to ``RADIUS_BOUND_SIGMAS`` so the keep-out
  covers the whole bound).
* ``MOVING`` (3): self-motivated velocity v in a random direction plus a random-walk position
  uncertainty (eq. 11): ground truth p(t+dt) = p(t) + v dt + q sqrt(dt) xi, xi ~ N(0, I3), with
  q = ``position_sigma_rate`` [m/sqrt(s)]. Per-axis position sigma after dt = t - t0:
  sigma(dt) = q sqrt(dt). keep-out = radius + k_sigma * sigma(dt).
* ``DRIFTING`` (4): as MOVING and additionally carried by the ocean current Vc (eq. 12), whose
  effect on the obstacle is known only to a fraction: ground truth velocity = v + Vc + dv with a
  constant (per obstacle, drawn once at t0) error dv ~ N(0, (c |Vc|)^2 I3), c =
  ``current_spread`` [-]. The uncertainty therefore spreads in proportion to |Vc| and to time:
  sigma(dt)^2 = q^2 dt + (c |Vc| dt)^2.  keep-out = radius + k_sigma * sigma(dt).

``auv_obstacle_sim.core.world`` evolves ``ObstacleSpec`` s with exactly this ground-truth process.

Tracks from the Kalman estimator (``ObstacleField.from_tracks``) use a constant-velocity
prediction, state [x y z vx vy vz], x(t) = F x, P(t) = F P F' + Q(dt), with white-noise
acceleration of spectral density ``process_noise`` q_a [m^2/s^3]:
Q = q_a [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]].  ``predict_tracks`` is the single function for
"the prediction of a track to a future time" (used by the estimator too). The keep-out of a track
uses sigma_max(dt) = sqrt(lambda_max(P_pos(dt))), bounded from above (exact for isotropic
blocks) by the cubic sqrt(l0 + l1 dt + l2 dt^2 + q_a dt^3 / 3) with l0 = lambda_max(P_pp),
l1 = lambda_max(P_pv + P_vp), l2 = lambda_max(P_vv) (Weyl's inequality), so that the cost can
evaluate it vectorised at any (population, sample) time.

Internally every obstacle is represented by: centre c_n at reference time t_n, constant velocity
u_n, fixed radius part r_n (radius + k_r radius_sigma), multiplier k_n and position variance
polynomial var_n(dt) = a0 + a1 dt + a2 dt^2 + a3 dt^3 (dt = max(t - t_n, 0)), so
keep-out_n(t) = r_n + k_n sqrt(var_n(dt)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Iterable, Sequence

import numpy as np

__all__ = [
    "ObstacleKind",
    "ObstacleSpec",
    "ObstacleField",
    "predict_tracks",
    "RADIUS_BOUND_SIGMAS",
    "DEFAULT_K_SIGMA",
    "DEFAULT_PROCESS_NOISE",
]

#: Bound of the quasi-static radius variation, in radius sigmas (truth truncation and default k_r).
RADIUS_BOUND_SIGMAS = 3.0
#: Default keep-out multiplier of the position sigma.
DEFAULT_K_SIGMA = 3.0
#: Suggested white-noise-acceleration spectral density per kind [m^2/s^3] for Kalman tracks.
DEFAULT_PROCESS_NOISE = {1: 0.0, 2: 0.0, 3: 1e-4, 4: 1e-4, 0: 1e-3}
#: default receding-horizon cap [s] of the position-sigma growth of fields made from Kalman
#: tracks for planning (``TrackArrays.to_field``, the path_planner node's ``track_sigma_horizon``)
DEFAULT_TRACK_SIGMA_HORIZON = 60.0


class ObstacleKind(IntEnum):
    """Obstacle kinds (paper section 4); values equal ObstacleTrack.KIND_*."""

    UNKNOWN = 0
    STATIC_KNOWN = 1
    STATIC_UNCERTAIN = 2
    MOVING = 3
    DRIFTING = 4

    @classmethod
    def parse(cls, value: "ObstacleKind | int | str") -> "ObstacleKind":
        """Accept an ObstacleKind, its int value or its (case-insensitive) name."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            try:
                return cls[value.strip().upper()]
            except KeyError:
                raise ValueError(
                    f"kind: unknown obstacle kind {value!r}; expected one of "
                    f"{[k.name.lower() for k in cls]}") from None
        if isinstance(value, (bool, np.bool_)):
            raise ValueError(f"kind: expected an obstacle kind, got {value!r}")
        try:
            return cls(int(value))
        except (ValueError, TypeError):
            raise ValueError(f"kind: unknown obstacle kind {value!r}") from None


def _vec3(name: str, value: Sequence[float]) -> tuple[float, float, float]:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected 3 numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name}: expected 3 numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: must be finite, got {arr.tolist()}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _nonneg(name: str, value: float, positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0.0 or (positive and v == 0.0):
        raise ValueError(f"{name}: must be finite and {'>' if positive else '>='} 0, got {value!r}")
    return v


@dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle of a scenario, as the ground truth and the planner's prior both see it.

    Attributes:
        kind: ObstacleKind.
        position: centre [m] (x north, y east, z depth) at time ``t0``.
        velocity: self-motivated velocity [m/s] (zero for static kinds).
        radius: nominal radius [m] (> 0).
        radius_sigma: 1-sigma of the quasi-static radius variation [m] (STATIC_UNCERTAIN; 0 else).
        position_sigma_rate: random-walk position diffusion q [m/sqrt(s)] (eq. 11): per-axis
            sigma after dt seconds = q sqrt(dt) (MOVING, DRIFTING; 0 for static kinds).
        current: ocean current velocity Vc [m/s] that carries a DRIFTING obstacle (zero else).
        current_spread: c [-]: per-axis 1-sigma of the drift-velocity error = c |Vc| (eq. 12).
        t0: absolute mission time [s] at which ``position`` holds.
        obstacle_id: identifier (ground truth id; unique within a scenario).
    """

    kind: ObstacleKind
    position: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 50.0
    radius_sigma: float = 0.0
    position_sigma_rate: float = 0.0
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    current_spread: float = 0.0
    t0: float = 0.0
    obstacle_id: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ObstacleKind.parse(self.kind))
        object.__setattr__(self, "position", _vec3("position", self.position))
        object.__setattr__(self, "velocity", _vec3("velocity", self.velocity))
        object.__setattr__(self, "current", _vec3("current", self.current))
        object.__setattr__(self, "radius", _nonneg("radius", self.radius, positive=True))
        object.__setattr__(self, "radius_sigma", _nonneg("radius_sigma", self.radius_sigma))
        object.__setattr__(self, "position_sigma_rate",
                           _nonneg("position_sigma_rate", self.position_sigma_rate))
        object.__setattr__(self, "current_spread", _nonneg("current_spread", self.current_spread))
        try:
            t0 = float(self.t0)
        except (TypeError, ValueError):
            raise ValueError(f"t0: expected a number, got {self.t0!r}") from None
        if not math.isfinite(t0):
            raise ValueError(f"t0: must be finite, got {self.t0!r}")
        object.__setattr__(self, "t0", t0)
        try:
            object.__setattr__(self, "obstacle_id", int(self.obstacle_id))
        except (TypeError, ValueError):
            raise ValueError(f"obstacle_id: expected an integer, got {self.obstacle_id!r}") from None
        k = self.kind
        if k in (ObstacleKind.STATIC_KNOWN, ObstacleKind.STATIC_UNCERTAIN):
            if any(self.velocity) or any(self.current) or self.position_sigma_rate:
                raise ValueError(
                    "velocity: static obstacles must have zero velocity, current and "
                    "position_sigma_rate")
        if k == ObstacleKind.STATIC_KNOWN and self.radius_sigma:
            raise ValueError("radius_sigma: must be 0 for a static known obstacle")
        if k != ObstacleKind.DRIFTING and any(self.current):
            raise ValueError("current: only DRIFTING obstacles are carried by the current")

    @property
    def total_velocity(self) -> np.ndarray:
        """Mean velocity of the centre [m/s]: self-motivated + current (DRIFTING)."""
        return np.asarray(self.velocity) + np.asarray(self.current)

    def mean_position(self, t: float | np.ndarray) -> np.ndarray:
        """Mean centre [m] at absolute time(s) ``t`` [s]; shape (..., 3)."""
        dt = np.asarray(t, dtype=float) - self.t0
        return np.asarray(self.position) + dt[..., None] * self.total_velocity

    def position_sigma(self, t: float | np.ndarray) -> np.ndarray:
        """Per-axis 1-sigma of the centre [m] at absolute time(s) ``t`` (0 before t0)."""
        dt = np.maximum(np.asarray(t, dtype=float) - self.t0, 0.0)
        spread = self.current_spread * float(np.linalg.norm(self.current))
        return np.sqrt(self.position_sigma_rate ** 2 * dt + (spread * dt) ** 2)

    def to_dict(self) -> dict:
        """JSON-ready dict (kind as lower-case name)."""
        return {
            "id": self.obstacle_id,
            "kind": self.kind.name.lower(),
            "position": list(self.position),
            "velocity": list(self.velocity),
            "radius": self.radius,
            "radius_sigma": self.radius_sigma,
            "position_sigma_rate": self.position_sigma_rate,
            "current": list(self.current),
            "current_spread": self.current_spread,
            "t0": self.t0,
        }


def predict_tracks(t_ref: np.ndarray | float, states: np.ndarray, covariances: np.ndarray,
                   process_noise: np.ndarray | float, t: np.ndarray | float,
                   diffusion: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity prediction of Kalman tracks to time(s) ``t`` (THE track prediction).

    Args:
        t_ref: time [s] the states refer to, scalar or (N,).
        states: (N, 6) [x y z vx vy vz] [m, m/s].
        covariances: (N, 6, 6) [m^2, m^2/s, m^2/s^2].
        process_noise: white-noise acceleration spectral density q_a [m^2/s^3], scalar or (N,).
        t: prediction time(s) [s], scalar or (N,) (one per track).
        diffusion: optional position random walk d [m^2/s] (eq. 11, d = q^2), scalar or (N,):
            adds d dt I to the position block of Q.

    Returns:
        (states (N, 6), covariances (N, 6, 6)) at ``t``: x = F x, P = F P F' + Q(dt) with
        F = [[I, dt I], [0, I]], Q = q_a [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]. For dt < 0 the
        mean is extrapolated backwards and the covariance is returned unchanged.
    """
    x = np.asarray(states, dtype=float).reshape(-1, 6)
    P = np.asarray(covariances, dtype=float).reshape(-1, 6, 6)
    n = x.shape[0]
    dt = np.broadcast_to(np.asarray(t, dtype=float) - np.asarray(t_ref, dtype=float), (n,))
    q = np.broadcast_to(np.asarray(process_noise, dtype=float), (n,))
    eye = np.eye(3)
    F = np.zeros((n, 6, 6))
    F[:, :3, :3] = eye
    F[:, 3:, 3:] = eye
    F[:, :3, 3:] = dt[:, None, None] * eye
    xs = np.einsum("nij,nj->ni", F, x)
    dtp = np.maximum(dt, 0.0)
    Fp = F.copy()
    Fp[:, :3, 3:] = dtp[:, None, None] * eye
    Q = np.zeros((n, 6, 6))
    Q[:, :3, :3] = (q * dtp ** 3 / 3.0)[:, None, None] * eye
    Q[:, :3, 3:] = (q * dtp ** 2 / 2.0)[:, None, None] * eye
    Q[:, 3:, :3] = Q[:, :3, 3:]
    Q[:, 3:, 3:] = (q * dtp)[:, None, None] * eye
    dif = np.broadcast_to(np.asarray(diffusion, dtype=float), (n,))
    Q[:, :3, :3] += (dif * dtp)[:, None, None] * eye
    Ps = Fp @ P @ np.transpose(Fp, (0, 2, 1)) + Q
    return xs, 0.5 * (Ps + np.transpose(Ps, (0, 2, 1)))


@dataclass(frozen=True, eq=False)
class ObstacleField:
    """Vectorised set of N obstacles with prediction of centre and keep-out at any time.

    Arrays (read-only): ``centres`` (N,3) at ``t_ref`` (N,), ``velocities`` (N,3),
    ``base_radius`` (N,) = radius + k_r radius_sigma, ``k_sigma`` (N,), ``var_coeffs`` (N,4)
    (position variance polynomial in dt >= 0), ``kinds`` (N,), ``ids`` (N,), ``radii`` (N,)
    nominal radii, ``radius_sigmas`` (N,).
    """

    centres: np.ndarray
    t_ref: np.ndarray
    velocities: np.ndarray
    base_radius: np.ndarray
    k_sigma: np.ndarray
    var_coeffs: np.ndarray
    kinds: np.ndarray
    ids: np.ndarray
    radii: np.ndarray
    radius_sigmas: np.ndarray = field(default=None)  # type: ignore[assignment]
    sigma_horizon: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        n = np.asarray(self.centres).reshape(-1, 3).shape[0]
        shapes = {"centres": (n, 3), "t_ref": (n,), "velocities": (n, 3), "base_radius": (n,),
                  "k_sigma": (n,), "var_coeffs": (n, 4), "kinds": (n,), "ids": (n,),
                  "radii": (n,), "radius_sigmas": (n,), "sigma_horizon": (n,)}
        for name, shape in shapes.items():
            val = getattr(self, name)
            if val is None and name == "radius_sigmas":
                val = np.zeros(n)
            if val is None and name == "sigma_horizon":
                val = np.full(n, np.inf)
            arr = np.array(val, dtype=np.int64 if name in ("kinds", "ids") else float)
            try:
                arr = arr.reshape(shape)
            except ValueError:
                raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}") from None
            if name == "sigma_horizon":
                if np.any(np.isnan(arr)) or np.any(arr < 0):
                    raise ValueError("sigma_horizon: must be >= 0 (inf = no cap)")
            elif arr.dtype == float and not np.all(np.isfinite(arr)):
                raise ValueError(f"{name}: must be finite")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if np.any(self.base_radius < 0) or np.any(self.k_sigma < 0):
            raise ValueError("base_radius: radii and k_sigma must be >= 0")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def empty(cls) -> "ObstacleField":
        """A field without obstacles."""
        z = np.zeros(0)
        return cls(np.zeros((0, 3)), z, np.zeros((0, 3)), z, z, np.zeros((0, 4)),
                   np.zeros(0, np.int64), np.zeros(0, np.int64), z, z)

    @classmethod
    def from_specs(cls, specs: Iterable[ObstacleSpec], k_sigma: float = DEFAULT_K_SIGMA,
                   k_radius: float = RADIUS_BOUND_SIGMAS) -> "ObstacleField":
        """The planner's prior model of scenario obstacles (see the module docstring).

        Args:
            specs: obstacles.
            k_sigma: keep-out multiplier of the per-axis position sigma [-].
            k_radius: keep-out multiplier of radius_sigma [-] (STATIC_UNCERTAIN).
        """
        specs = list(specs)
        _nonneg("k_sigma", k_sigma)
        _nonneg("k_radius", k_radius)
        if not specs:
            return cls.empty()
        n = len(specs)
        coeffs = np.zeros((n, 4))
        for i, s in enumerate(specs):
            spread = s.current_spread * float(np.linalg.norm(s.current))
            coeffs[i, 1] = s.position_sigma_rate ** 2
            coeffs[i, 2] = spread ** 2
        return cls(
            centres=np.array([s.position for s in specs]),
            t_ref=np.array([s.t0 for s in specs]),
            velocities=np.array([s.total_velocity for s in specs]),
            base_radius=np.array([s.radius + k_radius * s.radius_sigma for s in specs]),
            k_sigma=np.full(n, float(k_sigma)),
            var_coeffs=coeffs,
            kinds=np.array([int(s.kind) for s in specs]),
            ids=np.array([s.obstacle_id for s in specs]),
            radii=np.array([s.radius for s in specs]),
            radius_sigmas=np.array([s.radius_sigma for s in specs]),
        )

    @classmethod
    def from_obstacles(cls, specs: Iterable[ObstacleSpec], k_sigma: float = DEFAULT_K_SIGMA,
                       k_radius: float = RADIUS_BOUND_SIGMAS) -> "ObstacleField":
        """Alias of :meth:`from_specs` (name used in DESIGN.md)."""
        return cls.from_specs(specs, k_sigma=k_sigma, k_radius=k_radius)

    @classmethod
    def from_tracks(cls, t_ref: float | np.ndarray, positions: np.ndarray, velocities: np.ndarray,
                    covariances: np.ndarray, radii: np.ndarray, radius_sigmas: np.ndarray,
                    process_noise: np.ndarray | float, kinds: np.ndarray | None = None,
                    ids: np.ndarray | None = None, k_sigma: float = DEFAULT_K_SIGMA,
                    k_radius: float = RADIUS_BOUND_SIGMAS,
                    diffusion: np.ndarray | float = 0.0,
                    sigma_horizon: np.ndarray | float = math.inf) -> "ObstacleField":
        """Field from Kalman tracks (constant-velocity prediction, see :func:`predict_tracks`).

        Args:
            t_ref: time [s] the track states refer to (scalar or (N,)).
            positions: (N,3) [m]; velocities: (N,3) [m/s].
            covariances: (N,6,6) of [x y z vx vy vz] (or (N,36) row-major).
            radii, radius_sigmas: (N,) [m].
            process_noise: white-noise acceleration spectral density [m^2/s^3], scalar or (N,).
            kinds: (N,) ObstacleKind values (default UNKNOWN); ids: (N,) track ids.
            k_sigma: multiplier of the largest position sigma; k_radius: of radius_sigma.
            diffusion: optional position random walk [m^2/s] (eq. 11), scalar or (N,).
            sigma_horizon: the position sigma stops growing this long [s] after ``t_ref``
                (scalar or (N,); inf = never). A receding-horizon cap: the keep-out of a young
                track (velocity sigma 1.5 m/s, the estimator's default until session 35) grew at k_sigma x
                1.5 m/s without it and covered the leg goal at arrival (measured: 209 of 217 invalid mission plans, keep-outs
                300-1560 m around 50-120 m obstacles). The caller must re-check and replan with
                fresh tracks well within the horizon (the mid-leg checks do).
        """
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        n = pos.shape[0]
        if n == 0:
            return cls.empty()
        vel = np.asarray(velocities, dtype=float).reshape(n, 3)
        P = np.asarray(covariances, dtype=float).reshape(n, 6, 6)
        if not np.all(np.isfinite(P)):
            raise ValueError("covariances: must be finite")
        P = 0.5 * (P + np.transpose(P, (0, 2, 1)))
        q = np.broadcast_to(np.asarray(process_noise, dtype=float), (n,)).copy()
        if np.any(q < 0) or not np.all(np.isfinite(q)):
            raise ValueError("process_noise: must be finite and >= 0")
        r = np.asarray(radii, dtype=float).reshape(n)
        rs = np.asarray(radius_sigmas, dtype=float).reshape(n)
        if np.any(r < 0) or np.any(rs < 0):
            raise ValueError("radii: radii and radius_sigmas must be >= 0")
        lmax = lambda m: np.linalg.eigvalsh(m)[:, -1]  # noqa: E731
        coeffs = np.zeros((n, 4))
        coeffs[:, 0] = np.maximum(lmax(P[:, :3, :3]), 0.0)
        dif = np.broadcast_to(np.asarray(diffusion, dtype=float), (n,))
        if np.any(dif < 0) or not np.all(np.isfinite(dif)):
            raise ValueError("diffusion: must be finite and >= 0")
        coeffs[:, 1] = lmax(P[:, :3, 3:] + P[:, 3:, :3]) + dif
        coeffs[:, 2] = np.maximum(lmax(P[:, 3:, 3:]), 0.0)
        coeffs[:, 3] = q / 3.0
        kinds_arr = np.zeros(n, np.int64) if kinds is None else np.asarray(kinds).reshape(n)
        ids_arr = np.arange(n) if ids is None else np.asarray(ids).reshape(n)
        return cls(
            centres=pos, t_ref=np.broadcast_to(np.asarray(t_ref, dtype=float), (n,)),
            velocities=vel, base_radius=r + k_radius * rs, k_sigma=np.full(n, float(k_sigma)),
            var_coeffs=coeffs, kinds=kinds_arr, ids=ids_arr, radii=r, radius_sigmas=rs,
            sigma_horizon=np.broadcast_to(np.asarray(sigma_horizon, dtype=float), (n,)))

    @classmethod
    def concatenate(cls, fields: Sequence["ObstacleField"]) -> "ObstacleField":
        """One field holding the obstacles of all ``fields`` in order."""
        fields = [f for f in fields if len(f)]
        if not fields:
            return cls.empty()
        names = ["centres", "t_ref", "velocities", "base_radius", "k_sigma", "var_coeffs",
                 "kinds", "ids", "radii", "radius_sigmas", "sigma_horizon"]
        return cls(**{nm: np.concatenate([getattr(f, nm) for f in fields]) for nm in names})

    def __add__(self, other: "ObstacleField") -> "ObstacleField":
        return ObstacleField.concatenate([self, other])

    def __len__(self) -> int:
        return int(self.centres.shape[0])

    def subset(self, index: np.ndarray) -> "ObstacleField":
        """Field of the obstacles selected by ``index`` (bool mask or integer indices)."""
        names = ["centres", "t_ref", "velocities", "base_radius", "k_sigma", "var_coeffs",
                 "kinds", "ids", "radii", "radius_sigmas", "sigma_horizon"]
        return ObstacleField(**{nm: getattr(self, nm)[index] for nm in names})

    # ------------------------------------------------------------------ queries
    def sigma(self, times: np.ndarray | float) -> np.ndarray:
        """Largest per-axis position sigma [m] at absolute times ``times`` (...,) -> (..., N)."""
        dt = np.minimum(np.maximum(np.asarray(times, dtype=float)[..., None] - self.t_ref, 0.0),
                        self.sigma_horizon)
        a = self.var_coeffs
        var = a[:, 0] + dt * (a[:, 1] + dt * (a[:, 2] + dt * a[:, 3]))
        return np.sqrt(np.maximum(var, 0.0))

    def predict(self, times: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Predicted centres and keep-out radii at absolute times ``times`` [s].

        Args:
            times: any shape (...,), typically (S,).
        Returns:
            centres (..., N, 3) [m] and keepout (..., N) [m]:
            keepout = radius + k_r radius_sigma + k_sigma * sigma(t).
        """
        t = np.asarray(times, dtype=float)
        dt = t[..., None] - self.t_ref
        centres = self.centres + dt[..., None] * self.velocities
        keepout = self.base_radius + self.k_sigma * self.sigma(t)
        return centres, keepout

    def clearance(self, points: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Distance [m] from ``points`` (...,3) at ``times`` (...) to each keep-out boundary.

        Returns (..., N); negative inside a keep-out.
        """
        d, ko = self._centre_distances(points, times)
        return d - ko

    def body_clearance(self, points: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Like :meth:`clearance`, to the obstacles' estimated bodies (radius + k_r radius_sigma
        around the predicted centre) without the position uncertainty: negative where the best
        estimate of an obstacle covers the point."""
        return self._centre_distances(points, times)[0] - self.base_radius

    def clearances(self, points: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`clearance`, :meth:`body_clearance`) from one prediction of the centres."""
        d, ko = self._centre_distances(points, times)
        return d - ko, d - self.base_radius

    def _centre_distances(self, points: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance [m] from ``points`` (...,3) to each predicted centre at ``times``, the
        keep-out radii), both (..., N)."""
        c, ko = self.predict(times)
        return np.linalg.norm(np.asarray(points, dtype=float)[..., None, :] - c, axis=-1), ko
