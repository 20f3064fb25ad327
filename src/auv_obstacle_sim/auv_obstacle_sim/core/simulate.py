"""Offline world + sonar + estimator loop and its evaluation metrics (pure, no rclpy).

Used by the ``simulate_sonar`` CLI and ``bench/bench_estimator.py``; the mission manager's
offline mode can drive the same pieces (World, SonarModel, VehicleFollower, TrackManager) itself.

Metrics (:func:`evaluate`): every confirmed track is labelled with the true obstacle that caused
most of the contacts associated to it (clutter label -1 = a false track).

* ``raw_rmse``: 3-D position RMSE of the true contacts (world frame) [m];
* ``track_rmse``: 3-D position RMSE of the confirmed, truly labelled tracks at every ping where
  their obstacle is in sonar coverage (the same samples the raw contacts come from) [m];
* ``velocity_rmse``: their velocity RMSE against the mean true velocity [m/s];
* ``coast_rmse``: position RMSE of the same tracks while their obstacle is out of coverage [m];
* ``nees_in_band``: fraction of (track, ping) samples whose 6-D NEES lies in the two-sided 95 %
  chi-square band [chi2(0.025, 6), chi2(0.975, 6)] (all samples, coasting ones included);
  ``nees_in_band_observed``: the same over the samples whose obstacle is in sonar coverage;
  ``nees_below_upper``: fraction <= chi2(0.95, 6);
  ``nees_mean``: mean NEES (6 for a consistent filter);
* ``continuity``: fraction of true obstacles that were in sonar coverage for at least
  ``min_pings_in_range`` pings and were held by exactly one confirmed track id;
* ``false_tracks_per_1000_pings``: distinct confirmed tracks labelled clutter per 1000 pings.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .sonar import SonarModel
from .vehicle import VehicleFollower
from .world import World

if TYPE_CHECKING:
    from .estimator import TrackManager

__all__ = ["SimLog", "run_offline", "evaluate", "SonarSimulation"]


@dataclass
class SimLog:
    """Per-ping records of an offline run (lists, one entry per processed ping)."""

    t: list = field(default_factory=list)
    vehicle: list = field(default_factory=list)          # [3] per ping
    truth_ids: list = field(default_factory=list)        # [N] per ping
    truth_pos: list = field(default_factory=list)        # [N, 3]
    truth_vel: list = field(default_factory=list)        # [N, 3]
    in_range: list = field(default_factory=list)         # [N] bool coverage
    contact_pos: list = field(default_factory=list)      # [C, 3] world
    contact_truth: list = field(default_factory=list)    # [C]
    track_ids: list = field(default_factory=list)        # [T] confirmed
    track_state: list = field(default_factory=list)      # [T, 6]
    track_cov: list = field(default_factory=list)        # [T, 6, 6]
    labels: dict = field(default_factory=lambda: defaultdict(Counter))  # track id -> truth ids
    cpu_time: list = field(default_factory=list)         # estimator time per ping [s]

    @property
    def n_pings(self) -> int:
        """Number of pings processed."""
        return len(self.t)


def run_offline(world: World, sonar: SonarModel, manager: TrackManager,
                vehicle: VehicleFollower, duration: float, rng: np.random.Generator,
                t0: float = 0.0) -> SimLog:
    """Fly ``vehicle`` for ``duration`` [s] from ``t0``, pinging at ``sonar.ping_rate``.

    The vehicle must have its path set. Returns the per-ping log (truth, contacts, tracks).
    """
    log = SimLog()
    period = 1.0 / sonar.ping_rate
    n = int(np.floor(duration / period + 1e-9))
    t = t0
    for k in range(n):
        state = vehicle.step(period)
        t = t0 + (k + 1) * period
        truth = world.truth_at(t)
        ping = sonar.ping(t, state.pose, truth, rng, k)
        c0 = time.perf_counter()
        res = manager.process(ping, now=t)
        log.cpu_time.append(time.perf_counter() - c0)
        for ci, tid in res.assignment.items():
            log.labels[tid][int(ping.truth_id[ci])] += 1
        tr = manager.tracks(confirmed_only=True)
        log.t.append(t)
        log.vehicle.append(state.pose.position.copy())
        log.truth_ids.append(truth.ids.copy())
        log.truth_pos.append(truth.positions.copy())
        log.truth_vel.append(truth.velocities.copy())
        log.in_range.append(sonar.coverage(state.pose, truth.positions, truth.radii))
        log.contact_pos.append(ping.world_positions())
        log.contact_truth.append(ping.truth_id.copy())
        log.track_ids.append(tr.ids.copy())
        log.track_state.append(np.hstack([tr.position, tr.velocity]))
        log.track_cov.append(tr.covariance.copy())
    return log


def _label(log: SimLog, tid: int) -> int:
    c = log.labels.get(int(tid))
    return c.most_common(1)[0][0] if c else -1


def evaluate(log: SimLog, min_pings_in_range: int = 10, warmup_updates: int = 0) -> dict:
    """Metrics of an offline run (see the module docstring)."""
    raw_sq, trk_sq, vel_sq, nees, coast_sq, nees_obs = [], [], [], [], [], []
    from scipy.stats import chi2   # here: a sonar_sim on a scenario file needs none of scipy.stats (1 s)
    lo, hi, up = chi2.ppf(0.025, 6), chi2.ppf(0.975, 6), chi2.ppf(0.95, 6)
    held: dict[int, set] = defaultdict(set)
    false_ids: set = set()
    in_range_count: Counter = Counter()
    for k in range(log.n_pings):
        ids = log.truth_ids[k]
        index = {int(i): j for j, i in enumerate(ids)}
        for j, i in enumerate(ids):
            if log.in_range[k][j]:
                in_range_count[int(i)] += 1
        ct = log.contact_truth[k]
        for ci, lab in enumerate(ct):
            if lab >= 0 and int(lab) in index:
                d = log.contact_pos[k][ci] - log.truth_pos[k][index[int(lab)]]
                raw_sq.append(float(d @ d))
        for ti, tid in enumerate(log.track_ids[k]):
            lab = _label(log, tid)
            if lab < 0 or lab not in index:
                false_ids.add(int(tid))
                continue
            held[lab].add(int(tid))
            j = index[lab]
            e = np.concatenate([log.track_state[k][ti, :3] - log.truth_pos[k][j],
                                log.track_state[k][ti, 3:] - log.truth_vel[k][j]])
            if log.in_range[k][j]:
                trk_sq.append(float(e[:3] @ e[:3]))
                vel_sq.append(float(e[3:] @ e[3:]))
            else:
                coast_sq.append(float(e[:3] @ e[:3]))
            try:
                nees.append(float(e @ np.linalg.solve(log.track_cov[k][ti], e)))
            except np.linalg.LinAlgError:
                nees.append(float("inf"))
            nees_obs.append(bool(log.in_range[k][j]))
    eligible = [i for i, c in in_range_count.items() if c >= min_pings_in_range]
    single = sum(1 for i in eligible if len(held.get(i, ())) == 1)
    nees_a = np.array(nees)
    obs = np.array(nees_obs, dtype=bool)
    rms = lambda a: float(np.sqrt(np.mean(a))) if len(a) else float("nan")  # noqa: E731
    return {
        "pings": log.n_pings,
        "raw_contacts": len(raw_sq),
        "track_samples": len(trk_sq),
        "raw_rmse": rms(raw_sq),
        "track_rmse": rms(trk_sq),
        "velocity_rmse": rms(vel_sq),
        "coast_rmse": rms(coast_sq),
        "nees_mean": float(np.mean(nees_a)) if nees_a.size else float("nan"),
        "nees_in_band": float(np.mean((nees_a >= lo) & (nees_a <= hi))) if nees_a.size else float("nan"),
        "nees_below_upper": float(np.mean(nees_a <= up)) if nees_a.size else float("nan"),
        "nees_in_band_observed": (float(np.mean(((nees_a >= lo) & (nees_a <= hi))[obs]))
                                  if obs.any() else float("nan")),
        "nees_samples_observed": int(obs.sum()),
        "nees_samples": int(nees_a.size),
        "obstacles_in_range": len(eligible),
        "obstacles_single_id": single,
        "continuity": single / len(eligible) if eligible else float("nan"),
        "false_tracks": len(false_ids),
        "false_tracks_per_1000_pings": 1000.0 * len(false_ids) / max(log.n_pings, 1),
        "cpu_per_ping_mean": float(np.mean(log.cpu_time)) if log.cpu_time else float("nan"),
    }


class SonarSimulation:
    """World + sonar as the ``sonar_sim`` node runs them (shared with offline mission runs).

    * :meth:`place_route` populates every leg ``(edge_id, start, goal, depart_time)`` whose edge
      id has not been populated yet with :meth:`World.add_random_leg` (eq. 13): with
      ``leg_probability`` the leg gets obstacles, of one kind drawn from ``kinds`` and a count
      drawn from ``obstacles_per_leg`` (an int or an inclusive ``(lo, hi)``), the draw the offline
      mission uses too; :meth:`release_before` lets the legs populated before a time be
      populated again (their obstacles retired, ``World.forget_before``);
    * :meth:`pings_until` generates the pings due on the grid ``k / ping_rate`` up to ``t_now``
      with the vehicle pose extrapolated from the last known pose (``pose`` at ``pose_t`` moving
      with ``velocity``); at most ``max_pings`` per call (a larger backlog is skipped).
    """

    def __init__(self, world: World, sonar: SonarModel, rng: np.random.Generator,
                 kinds: str | tuple = "moving", obstacles_per_leg: int | tuple = 5, speed: float = 3.0,
                 max_pings: int = 50, max_pose_age: float = 60.0, leg_probability: float = 1.0) -> None:
        self.world, self.sonar, self.rng = world, sonar, rng
        self.kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
        n = obstacles_per_leg
        self.count = (int(n), int(n)) if np.isscalar(n) else (int(n[0]), int(n[1]))
        self.leg_probability, self.speed = float(leg_probability), float(speed)
        self.max_pings, self.max_pose_age = int(max_pings), float(max_pose_age)
        self.populated_edges: dict[int, float] = {}    # edge id -> departure time [s] it was populated for
        self.next_ping_t: float | None = None
        self.ping_id = 0
        self.pings_skipped = 0

    def place_route(self, legs) -> int:
        """Place obstacles on the new legs; returns the number of obstacles added."""
        added = 0
        for eid, start, goal, t_dep in legs:
            if eid in self.populated_edges:
                continue
            if not (np.all(np.isfinite(start)) and np.all(np.isfinite(goal))):
                continue
            added += len(self.world.add_random_leg(start, goal, self.rng, self.kinds, self.count,
                                                   self.leg_probability, depart_time=t_dep,
                                                   speed=self.speed))
            self.populated_edges[eid] = float(t_dep)
        return added

    def release_before(self, t: float) -> int:
        """Forget that the legs populated for a departure before ``t`` [s] were populated (their
        obstacles, placed then, are retired: a corridor left empty is populated again by the next
        route over it, instead of staying empty for the rest of the run). Returns how many."""
        old = [e for e, t_dep in self.populated_edges.items() if t_dep < t]
        for e in old:
            del self.populated_edges[e]
        return len(old)

    def pings_until(self, t_now: float, pose, velocity: np.ndarray, pose_t: float) -> list:
        """The pings due up to ``t_now`` [s] (see the class docstring)."""
        from .sonar import Pose

        period = 1.0 / self.sonar.ping_rate
        if self.next_ping_t is None:
            self.next_ping_t = float(np.ceil(t_now / period - 1e-9)) * period
        elif self.next_ping_t < t_now - self.max_pings * period:
            self.pings_skipped += 1
            self.next_ping_t = t_now
        out = []
        while self.next_ping_t <= t_now + 1e-9 and len(out) < self.max_pings:
            t = self.next_ping_t
            self.next_ping_t = t + period
            if abs(t - pose_t) > self.max_pose_age:
                continue
            p = Pose(pose.position + np.asarray(velocity, float) * (t - pose_t), pose.yaw, pose.pitch)
            out.append(self.sonar.ping(t, p, self.world.truth_at(t), self.rng, self.ping_id))
            self.ping_id += 1
        return out
