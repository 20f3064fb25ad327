"""The estimator's output types, without the filter: kind codes, :class:`EstimatorStats` and
:class:`TrackArrays` (numpy only). The nodes that only convert tracks (``conversions``, so
``vehicle_sim`` and ``sonar_sim``) import this and not ``core.estimator``, whose filterpy and
scipy imports took 1.4 of the 2.4 s a ``vehicle_sim`` process needed to start (the mission clock
waits for it). ``core.estimator`` re-exports all of it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

__all__ = ["KIND_UNKNOWN", "KIND_STATIC_KNOWN", "KIND_STATIC_UNCERTAIN", "KIND_MOVING", "KIND_DRIFTING",
           "EstimatorStats", "TrackArrays"]

# Kind codes == auv_interfaces/msg/ObstacleTrack KIND_* constants.
KIND_UNKNOWN = 0
KIND_STATIC_KNOWN = 1
KIND_STATIC_UNCERTAIN = 2
KIND_MOVING = 3
KIND_DRIFTING = 4
_KINDS = (KIND_UNKNOWN, KIND_STATIC_KNOWN, KIND_STATIC_UNCERTAIN, KIND_MOVING, KIND_DRIFTING)


@dataclass
class EstimatorStats:
    """Counters of what the estimator used and dropped (never reset by the manager)."""

    pings_processed: int = 0
    pings_empty: int = 0             # processed pings without contacts (silent sonar; not dropped)
    pings_out_of_order: int = 0      # stamp earlier than the last processed ping
    pings_duplicate: int = 0         # same stamp as the last processed ping (duplicate burst)
    pings_future: int = 0            # stamp later than now + future_tolerance
    pings_oversized: int = 0         # more contacts than max_contacts_per_ping
    pings_malformed: int = 0         # non-finite stamp/pose, a pose beyond max_coordinate, arrays of different lengths
    pings_wrong_frame: int = 0       # sensor pose in another frame than the estimator's world frame
    pings_stale: int = 0             # stamp earlier than now - max_ping_age (the sonar on another clock)
    clock_resets: int = 0            # tracks and the last stamp forgotten (TrackManager.check_clock)
    pings_missed: int = 0            # gaps in ping_id between processed pings (lost in transport;
                                     # not dropped here, so not in pings_dropped)
    contacts_processed: int = 0
    contacts_nonfinite: int = 0      # NaN/inf in any field
    contacts_bad_range: int = 0      # range <= 0, > max_contact_range, or its surface (range - radius) beyond the ping's max_range by > 5 sigma
    contacts_bad_angle: int = 0      # bearing outside [-pi, pi] or elevation outside [-pi/2, pi/2]
    contacts_bad_value: int = 0      # negative radius, non-positive sigma
    contacts_duplicate: int = 0      # identical contact repeated within a ping
    contacts_associated: int = 0
    tracks_created: int = 0
    tracks_confirmed: int = 0
    tracks_deleted: int = 0
    updates_rejected: int = 0        # a filter update that would have made the state non-finite

    @property
    def pings_dropped(self) -> int:
        """All dropped pings."""
        return (self.pings_out_of_order + self.pings_duplicate + self.pings_future
                + self.pings_oversized + self.pings_malformed + self.pings_wrong_frame
                + self.pings_stale)

    @property
    def contacts_dropped(self) -> int:
        """All dropped contacts."""
        return (self.contacts_nonfinite + self.contacts_bad_range + self.contacts_bad_angle
                + self.contacts_bad_value + self.contacts_duplicate)

    def as_dict(self) -> dict:
        """All counters plus the two totals."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["pings_dropped"] = self.pings_dropped
        d["contacts_dropped"] = self.contacts_dropped
        return d


@dataclass(frozen=True)
class TrackArrays:
    """Tracks as arrays (one row per track) at the common time ``t_ref`` [s].

    ``position [N,3]`` [m], ``velocity [N,3]`` [m/s], ``covariance [N,6,6]``, ``radius [N]`` and
    ``radius_sigma [N]`` [m] (estimate uncertainty and estimated true radius variation),
    ``process_noise [N]`` [m^2/s^3] (white-acceleration q_a the filter used) and ``diffusion
    [N]`` [m^2/s] (its eq. 11 position random walk): the arguments of
    ``ObstacleField.from_tracks`` (see :meth:`from_tracks_kwargs`); plus ``ids``, ``kind``,
    ``age`` [s], ``hits``, ``misses``, ``confirmed``. ``process_noise`` and ``diffusion`` travel
    in ``ObstacleTrack.process_noise`` / ``position_diffusion``.
    """

    t_ref: float
    ids: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    radius: np.ndarray
    radius_sigma: np.ndarray
    process_noise: np.ndarray
    diffusion: np.ndarray
    kind: np.ndarray
    age: np.ndarray
    hits: np.ndarray
    misses: np.ndarray
    confirmed: np.ndarray

    @property
    def n(self) -> int:
        """Number of tracks."""
        return int(self.ids.size)

    def from_tracks_kwargs(self) -> dict:
        """Keyword arguments for ``ObstacleField.from_tracks`` (the filter's own noise model:
        ``process_noise`` q_a [m^2/s^3] and ``diffusion`` [m^2/s] per track)."""
        return dict(t_ref=self.t_ref, positions=self.position, velocities=self.velocity,
                    covariances=self.covariance, radii=self.radius,
                    radius_sigmas=self.radius_sigma, process_noise=self.process_noise,
                    kinds=self.kind, ids=self.ids, diffusion=self.diffusion)

    def to_field(self, **kwargs):
        """``ObstacleField.from_tracks`` of these tracks for planning (kwargs: k_sigma, k_radius,
        sigma_horizon [s], default ``DEFAULT_TRACK_SIGMA_HORIZON`` = 60 s: the position sigma
        stops growing 60 s after ``t_ref``, a receding-horizon cap that keeps a young track's
        keep-out from swallowing the leg goal; pass ``sigma_horizon=math.inf`` for none)."""
        from auv_path_planner.core.obstacles import DEFAULT_TRACK_SIGMA_HORIZON, ObstacleField
        kwargs.setdefault("sigma_horizon", DEFAULT_TRACK_SIGMA_HORIZON)
        return ObstacleField.from_tracks(**self.from_tracks_kwargs(), **kwargs)

    @staticmethod
    def empty(t_ref: float = 0.0) -> "TrackArrays":
        """No tracks."""
        z = np.zeros(0)
        return TrackArrays(float(t_ref), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)),
                           np.zeros((0, 6, 6)), z, z.copy(), z.copy(), z.copy(), np.zeros(0, np.int64),
                           z.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, bool))
