"""Simulated obstacle-avoidance sonar (pure numpy, no rclpy).

Frames (see docs/DESIGN.md):

* world ``map``: NED, x north, y east, z down (depth) [m];
* vehicle body: FRD (x forward, y right, z down); the vehicle pose is its NED position, its yaw
  (heading, rad, clockwise from north seen from above, i.e. from x toward y) and an optional pitch
  (rad, nose up positive); roll is taken as zero (``Rz(yaw) @ Ry(pitch)``, ZYX convention);
* sonar: FLU at the vehicle origin (x forward, y left, z up; ``bearing`` counter-clockwise from x,
  ``elevation`` up from the x-y plane), as ``auv_interfaces/SonarContact`` documents. The sonar
  frame is the body frame rotated by pi about x.

Model of one ping (``SonarModel.ping``):

* an obstacle is *visible* when the nearest point of its sphere is within ``max_range`` (and the
  centre beyond ``min_range``) and its angular disc overlaps the field of view;
* it is *detected* with probability ``p_detect(r) = p_detect_near - (p_detect_near -
  p_detect_far) * (r_surface / max_range) ** 2`` (falls with range);
* the contact reports the obstacle centre in polar sonar coordinates with Gaussian noise whose
  1-sigma grows linearly with the slant range r to the obstacle's surface (where the echo comes
  from; the processing chain fits the centre behind the visible arc): ``sigma_r = range_sigma0 + range_sigma_per_m * r``,
  ``sigma_b = bearing_sigma0 + bearing_sigma_per_m * r`` (same for elevation), and a radius
  estimate with ``sigma_rad = radius_sigma0 + radius_sigma_per_m * r``;
* clutter: a Poisson number (mean ``clutter_rate`` per ping) of false alarms drawn uniformly in the
  field of view (range uniform in [min_range, max_range]), with the noise sigmas of that range.

Defaults describe a forward-looking multibeam obstacle-avoidance sonar (e.g. the class of the
Teledyne BlueView M900 / Blueprint Oculus M370 at low frequency): 150 m maximum range,
130 deg x 20 deg field of view, 0.1 m + 0.5 % range noise, 0.5 deg + 1 deg/100 m angular noise.
The ping rate default (1 Hz of simulated time) is low for such a sensor (they ping at 5-15 Hz)
because the simulation runs 200 times faster than real time; the estimator is sized for 10 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Pose",
    "SonarModel",
    "Ping",
    "rotation_world_from_body",
    "world_to_polar",
    "polar_to_world",
    "polar_to_world_cov",
    "polar_jacobian_world",
    "cov_from_jacobian",
    "in_coverage",
]

_FLU_FROM_FRD = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class Pose:
    """Vehicle/sensor pose: NED position [m], yaw (heading) [rad], pitch [rad]."""

    position: np.ndarray
    yaw: float = 0.0
    pitch: float = 0.0

    def __post_init__(self) -> None:
        p = np.asarray(self.position, dtype=float).reshape(-1)
        if p.shape != (3,):
            raise ValueError(f"Pose.position must have 3 elements, got {p.shape}")
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "yaw", float(self.yaw))
        object.__setattr__(self, "pitch", float(self.pitch))

    def is_finite(self) -> bool:
        """True when the position, yaw and pitch are all finite."""
        return bool(np.all(np.isfinite(self.position)) and math.isfinite(self.yaw)
                    and math.isfinite(self.pitch))


def rotation_world_from_body(yaw: float, pitch: float = 0.0) -> np.ndarray:
    """3x3 rotation NED <- FRD body for ``yaw`` and ``pitch`` [rad] (roll 0): Rz(yaw) @ Ry(pitch)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return rz @ ry


def _rot_world_from_sonar(pose: Pose) -> np.ndarray:
    return rotation_world_from_body(pose.yaw, pose.pitch) @ _FLU_FROM_FRD


def world_to_polar(pose: Pose, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World NED points ``[N, 3]`` -> (range [m], bearing [rad], elevation [rad]) in the sonar frame."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    d = (pts - pose.position) @ _rot_world_from_sonar(pose)  # rows: R^T d
    rng = np.linalg.norm(d, axis=1)
    bearing = np.arctan2(d[:, 1], d[:, 0])
    elevation = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    return rng, bearing, elevation


def polar_to_world(pose: Pose, rng: np.ndarray, bearing: np.ndarray,
                   elevation: np.ndarray, bearing_sigma: np.ndarray | None = None,
                   elevation_sigma: np.ndarray | None = None) -> np.ndarray:
    """Sonar polar (range [m], bearing, elevation [rad]) -> world NED points ``[N, 3]`` [m].

    With the angle sigmas given, the conversion is debiased (unbiased converted measurement):
    E[cos(b + n)] = cos(b) exp(-s_b^2 / 2) for n ~ N(0, s_b^2), so the sonar-frame components are
    divided by lambda_b = exp(-s_b^2/2) (x, y) and lambda_e = exp(-s_e^2/2) (x, y, z). Without the
    correction a filter fusing hundreds of contacts converges on a point biased toward the sensor
    by about r (s_b^2 + s_e^2) / 2.
    """
    r = np.asarray(rng, dtype=float).reshape(-1)
    b = np.asarray(bearing, dtype=float).reshape(-1)
    e = np.asarray(elevation, dtype=float).reshape(-1)
    ce = np.cos(e)
    d = np.stack([r * ce * np.cos(b), r * ce * np.sin(b), r * np.sin(e)], axis=1)
    if bearing_sigma is not None and elevation_sigma is not None:
        lb = np.exp(-0.5 * np.asarray(bearing_sigma, float).reshape(-1) ** 2)
        le = np.exp(-0.5 * np.asarray(elevation_sigma, float).reshape(-1) ** 2)
        d[:, 0] /= lb * le
        d[:, 1] /= lb * le
        d[:, 2] /= le
    return pose.position + d @ _rot_world_from_sonar(pose).T


def polar_jacobian_world(pose: Pose, rng: np.ndarray, bearing: np.ndarray,
                         elevation: np.ndarray) -> np.ndarray:
    """``[N, 3, 3]`` Jacobian d(world xyz)/d(range, bearing, elevation) at the given polar points."""
    r = np.asarray(rng, dtype=float).reshape(-1)
    b = np.asarray(bearing, dtype=float).reshape(-1)
    e = np.asarray(elevation, dtype=float).reshape(-1)
    cb, sb, ce, se = np.cos(b), np.sin(b), np.cos(e), np.sin(e)
    jac = np.empty((r.size, 3, 3))
    # columns: d/dr, d/db, d/de of [r ce cb, r ce sb, r se]
    jac[:, 0, 0] = ce * cb
    jac[:, 1, 0] = ce * sb
    jac[:, 2, 0] = se
    jac[:, 0, 1] = -r * ce * sb
    jac[:, 1, 1] = r * ce * cb
    jac[:, 2, 1] = 0.0
    jac[:, 0, 2] = -r * se * cb
    jac[:, 1, 2] = -r * se * sb
    jac[:, 2, 2] = r * ce
    return _rot_world_from_sonar(pose) @ jac


def cov_from_jacobian(jw: np.ndarray, rng: np.ndarray, range_sigma: np.ndarray,
                      bearing_sigma: np.ndarray, elevation_sigma: np.ndarray) -> np.ndarray:
    """Covariance ``J S J^T`` + r^2 (s_b^4 + s_e^4)/2 u u^T for Jacobians ``jw [..., 3, 3]``.

    All arguments broadcast (e.g. Jacobians ``[T, 1, 3, 3]`` of tracks against sigmas ``[1, C]``
    of contacts give ``[T, C, 3, 3]``); ``u`` is the line-of-sight column of J.
    """
    r = np.asarray(rng, float)
    sb2 = np.asarray(bearing_sigma, float) ** 2
    se2 = np.asarray(elevation_sigma, float) ** 2
    sr2 = np.asarray(range_sigma, float) ** 2
    c0 = jw[..., :, 0]
    c1 = jw[..., :, 1]
    c2 = jw[..., :, 2]
    outer = lambda c: c[..., :, None] * c[..., None, :]  # noqa: E731
    second = 0.5 * r * r * (sb2 * sb2 + se2 * se2)
    cov = ((sr2 + second)[..., None, None] * outer(c0) + sb2[..., None, None] * outer(c1)
           + se2[..., None, None] * outer(c2))
    return 0.5 * (cov + np.swapaxes(cov, -1, -2))


def polar_to_world_cov(pose: Pose, rng: np.ndarray, bearing: np.ndarray, elevation: np.ndarray,
                       range_sigma: np.ndarray, bearing_sigma: np.ndarray,
                       elevation_sigma: np.ndarray) -> np.ndarray:
    """World-frame Cartesian covariance ``[N, 3, 3]`` [m^2] of polar contacts.

    First order J S J^T (J: Jacobian of the polar -> sonar-Cartesian map, rotated into the world
    frame) plus the second-order variance along the line of sight r^2 (s_b^4 + s_e^4) / 2.
    Evaluated at the given (e.g. measured) point. NOTE: a filter that weights contacts with the
    covariance at the *measured* point is biased (the weight correlates with the error); the
    estimator evaluates it at the track's predicted position instead (decorrelated conversion).
    """
    r = np.asarray(rng, dtype=float).reshape(-1)
    jw = polar_jacobian_world(pose, r, bearing, elevation)
    return cov_from_jacobian(jw, r, np.asarray(range_sigma, float).reshape(-1),
                             np.asarray(bearing_sigma, float).reshape(-1),
                             np.asarray(elevation_sigma, float).reshape(-1))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def in_coverage(pose: Pose, points: np.ndarray, max_range: float, horizontal_fov: float,
                vertical_fov: float, radii: np.ndarray | None = None,
                min_range: float = 0.0) -> np.ndarray:
    """Boolean ``[N]``: the sphere (centre ``points``, ``radii`` [m], 0 if None) is inside the coverage.

    The nearest surface point must be within ``max_range`` [m], the centre beyond ``min_range``,
    and the angular disc of the sphere must overlap the field of view (``horizontal_fov`` >= 2 pi
    means all around; FOVs are full angles [rad], centred on the sonar x axis).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    rad = np.zeros(len(pts)) if radii is None else np.asarray(radii, float).reshape(-1)
    rng, bearing, elevation = world_to_polar(pose, pts)
    ok = (rng - rad <= max_range) & (rng >= min_range)
    with np.errstate(divide="ignore", invalid="ignore"):
        ang = np.where(rng > rad, np.arcsin(np.clip(rad / np.maximum(rng, 1e-9), 0.0, 1.0)),
                       np.pi)
    if horizontal_fov < 2.0 * np.pi:
        ok &= np.abs(_wrap(bearing)) <= 0.5 * horizontal_fov + ang
    if vertical_fov < np.pi:
        ok &= np.abs(elevation) <= 0.5 * vertical_fov + ang
    return ok


@dataclass(frozen=True)
class Ping:
    """All contacts of one sonar ping, polar in the sonar frame at ``stamp`` [s].

    Arrays have one entry per contact: ``range`` [m], ``bearing``/``elevation`` [rad],
    ``radius`` [m], the 1-sigma noises, ``intensity`` [0..1]. ``truth_id`` is the id of the
    true obstacle that caused the contact (-1 for clutter); it exists for evaluation only and is
    not published (a real sonar cannot know it).
    """

    stamp: float
    ping_id: int
    sensor_pose: Pose
    max_range: float
    horizontal_fov: float
    vertical_fov: float
    range: np.ndarray
    bearing: np.ndarray
    elevation: np.ndarray
    radius: np.ndarray
    range_sigma: np.ndarray
    bearing_sigma: np.ndarray
    elevation_sigma: np.ndarray
    radius_sigma: np.ndarray
    intensity: np.ndarray
    truth_id: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    min_range: float = 0.0
    world_frame: str | None = None   # frame of sensor_pose (a SonarContacts' world_frame_id); None: not stated

    @property
    def n(self) -> int:
        """Number of contacts."""
        return int(np.asarray(self.range).size)

    def world_positions(self, debias: bool = True) -> np.ndarray:
        """Contact centres in the world frame ``[N, 3]`` [m] (debiased, see :func:`polar_to_world`)."""
        if debias:
            return polar_to_world(self.sensor_pose, self.range, self.bearing, self.elevation,
                                  self.bearing_sigma, self.elevation_sigma)
        return polar_to_world(self.sensor_pose, self.range, self.bearing, self.elevation)

    def world_covariances(self) -> np.ndarray:
        """Contact position covariances in the world frame ``[N, 3, 3]`` [m^2]."""
        return polar_to_world_cov(self.sensor_pose, self.range, self.bearing, self.elevation,
                                  self.range_sigma, self.bearing_sigma, self.elevation_sigma)


def _positive(name: str, value: float, allow_zero: bool = False) -> None:
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"SonarModel.{name} must be {'>= 0' if allow_zero else '> 0'}, got {value}")


@dataclass(frozen=True)
class SonarModel:
    """Sonar configuration (frozen, validated) and measurement model.

    Units: ranges [m], angles [rad], ping_rate [Hz], clutter_rate [false alarms per ping].
    """

    max_range: float = 150.0                    # [m] maximum detection range
    min_range: float = 1.0                      # [m] blanking distance
    horizontal_fov: float = math.radians(130.0)  # [rad] full horizontal FOV (2*pi = 360 deg)
    vertical_fov: float = math.radians(20.0)     # [rad] full vertical FOV (pi = hemisphere-free)
    ping_rate: float = 1.0                      # [Hz] pings per second of (simulated) time
    range_sigma0: float = 0.1                   # [m] range noise at zero range
    range_sigma_per_m: float = 0.005            # [m/m] range noise growth with range
    bearing_sigma0: float = math.radians(0.5)   # [rad] bearing noise at zero range
    bearing_sigma_per_m: float = math.radians(1.0) / 100.0   # [rad/m] growth with range
    elevation_sigma0: float = math.radians(0.5)  # [rad] elevation noise at zero range
    elevation_sigma_per_m: float = math.radians(1.0) / 100.0  # [rad/m]
    p_detect_near: float = 0.98                 # [-] detection probability at zero range
    p_detect_far: float = 0.7                   # [-] detection probability at max range
    clutter_rate: float = 0.2                   # [1/ping] mean number of false alarms per ping
    clutter_radius_mean: float = 2.0            # [m] mean radius of a false alarm (exponential)
    radius_sigma0: float = 0.5                  # [m] radius-estimate noise at zero range
    radius_sigma_per_m: float = 0.005           # [m/m] radius-estimate noise growth with range

    def __post_init__(self) -> None:
        for name in ("max_range", "ping_rate", "range_sigma0", "bearing_sigma0",
                     "elevation_sigma0", "horizontal_fov", "vertical_fov"):
            _positive(name, getattr(self, name))
        for name in ("min_range", "range_sigma_per_m", "bearing_sigma_per_m",
                     "elevation_sigma_per_m", "clutter_rate", "clutter_radius_mean",
                     "radius_sigma0", "radius_sigma_per_m"):
            _positive(name, getattr(self, name), allow_zero=True)
        if self.min_range >= self.max_range:
            raise ValueError(f"SonarModel.min_range must be < max_range, got {self.min_range}")
        if self.horizontal_fov > 2.0 * math.pi + 1e-9:
            raise ValueError(f"SonarModel.horizontal_fov must be <= 2*pi, got {self.horizontal_fov}")
        if self.vertical_fov > math.pi + 1e-9:
            raise ValueError(f"SonarModel.vertical_fov must be <= pi, got {self.vertical_fov}")
        for name in ("p_detect_near", "p_detect_far"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise ValueError(f"SonarModel.{name} must be in [0, 1], got {v}")

    # ----------------------------------------------------------------- noise model
    def range_sigma(self, r: np.ndarray) -> np.ndarray:
        """1-sigma range noise [m] at slant range ``r`` [m]."""
        return self.range_sigma0 + self.range_sigma_per_m * np.asarray(r, float)

    def bearing_sigma(self, r: np.ndarray) -> np.ndarray:
        """1-sigma bearing noise [rad] at slant range ``r`` [m]."""
        return self.bearing_sigma0 + self.bearing_sigma_per_m * np.asarray(r, float)

    def elevation_sigma(self, r: np.ndarray) -> np.ndarray:
        """1-sigma elevation noise [rad] at slant range ``r`` [m]."""
        return self.elevation_sigma0 + self.elevation_sigma_per_m * np.asarray(r, float)

    def radius_sigma(self, r: np.ndarray) -> np.ndarray:
        """1-sigma radius-estimate noise [m] at slant range ``r`` [m]."""
        return self.radius_sigma0 + self.radius_sigma_per_m * np.asarray(r, float)

    def p_detect(self, r_surface: np.ndarray) -> np.ndarray:
        """Detection probability [-] at a range ``r_surface`` [m] to the obstacle surface."""
        x = np.clip(np.asarray(r_surface, float) / self.max_range, 0.0, 1.0)
        return self.p_detect_near - (self.p_detect_near - self.p_detect_far) * x * x

    def coverage(self, pose: Pose, points: np.ndarray, radii: np.ndarray | None = None) -> np.ndarray:
        """Boolean ``[N]``: obstacles (centres, radii) the sonar can see from ``pose``."""
        return in_coverage(pose, points, self.max_range, self.horizontal_fov, self.vertical_fov,
                           radii, self.min_range)

    # ----------------------------------------------------------------- one ping
    def ping(self, t: float, sensor_pose: Pose, truth, rng: np.random.Generator,
             ping_id: int = 0) -> Ping:
        """Simulate one ping at time ``t`` [s] from ``sensor_pose`` against ``truth``.

        ``truth`` is anything with ``positions [N, 3]``, ``radii [N]`` and ``ids [N]`` (e.g. the
        ``Truth`` of ``World.truth_at``). Returns the detections (true obstacles and clutter,
        shuffled) as a :class:`Ping`.
        """
        pos = np.asarray(truth.positions, float).reshape(-1, 3)
        radii = np.asarray(truth.radii, float).reshape(-1)
        ids = np.asarray(truth.ids, dtype=np.int64).reshape(-1)
        visible = self.coverage(sensor_pose, pos, radii) if len(pos) else np.zeros(0, bool)
        r_true, b_true, e_true = world_to_polar(sensor_pose, pos[visible])
        rad_true = radii[visible]
        detected = rng.random(r_true.size) < self.p_detect(np.maximum(r_true - rad_true, 0.0))
        r_true, b_true, e_true = r_true[detected], b_true[detected], e_true[detected]
        rad_true, tid = rad_true[detected], ids[visible][detected]
        n_true = r_true.size
        r_surf = np.maximum(r_true - rad_true, 0.0)  # the echo comes from the surface
        s_r, s_b, s_e = self.range_sigma(r_surf), self.bearing_sigma(r_surf), self.elevation_sigma(r_surf)
        s_rad = self.radius_sigma(r_surf)
        r_m = np.abs(r_true + s_r * rng.standard_normal(n_true))
        b_m = _wrap(b_true + s_b * rng.standard_normal(n_true))
        e_m = np.clip(e_true + s_e * rng.standard_normal(n_true), -0.5 * np.pi, 0.5 * np.pi)
        rad_m = np.maximum(rad_true + s_rad * rng.standard_normal(n_true), 0.0)
        inten = np.clip(1.0 - 0.5 * r_surf / self.max_range + 0.05 * rng.standard_normal(n_true),
                        0.0, 1.0)
        # clutter (Poisson false alarms, uniform in the field of view)
        n_cl = int(rng.poisson(self.clutter_rate)) if self.clutter_rate > 0 else 0
        r_c = rng.uniform(self.min_range, self.max_range, n_cl)
        b_c = rng.uniform(-0.5, 0.5, n_cl) * min(self.horizontal_fov, 2.0 * np.pi)
        e_c = rng.uniform(-0.5, 0.5, n_cl) * self.vertical_fov
        rad_c = rng.exponential(self.clutter_radius_mean, n_cl) if self.clutter_radius_mean > 0 \
            else np.zeros(n_cl)
        inten_c = rng.uniform(0.0, 0.6, n_cl)
        order = rng.permutation(n_true + n_cl)
        cat = lambda a, b: np.concatenate([a, b])[order]  # noqa: E731
        return Ping(
            stamp=float(t), ping_id=int(ping_id), sensor_pose=sensor_pose,
            max_range=self.max_range, horizontal_fov=self.horizontal_fov,
            vertical_fov=self.vertical_fov, min_range=self.min_range,
            range=cat(r_m, r_c), bearing=cat(b_m, b_c), elevation=cat(e_m, e_c),
            radius=cat(rad_m, rad_c),
            range_sigma=cat(s_r, self.range_sigma(r_c)),
            bearing_sigma=cat(s_b, self.bearing_sigma(r_c)),
            elevation_sigma=cat(s_e, self.elevation_sigma(r_c)),
            radius_sigma=cat(s_rad, self.radius_sigma(r_c)),
            intensity=cat(inten, inten_c),
            truth_id=cat(tid, -np.ones(n_cl, dtype=np.int64)),
        )
