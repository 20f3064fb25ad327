"""Hold guard: a vehicle holding still moves out of the way of a predicted keep-out.

A vehicle that holds at a waypoint (performing the edge's task, or waiting out a blocked hold)
or that stopped short of its leg goal does not move, so the path planner's active-leg check never
sees it threatened; a moving or drifting obstacle (eq. 11-12) whose predicted keep-out comes over
it runs it over. Measured in the offline study (seeds 1-10, before this guard): 1194 simulation
steps inside an obstacle, about 80 % of them while holding for a task.

``plan_retreat(position, now, field, speed, ...)`` predicts the clearance of staying where the
vehicle is over the next ``horizon`` seconds; when it falls below ``margin`` it searches short
straight retreats at the same depth (``headings`` directions x ``distances``) and scores each by
the smallest predicted clearance along the flight and while holding at its end for the horizon.
A retreat that enters an obstacle's estimated body (``ObstacleField.body_clearance``: a charted
obstacle, or a track's best estimate without its uncertainty margin) ranks below every one that
does not, however deep the latter stays in the margins (offline seed 33 before this rule: a
retreat out of a moving track's predicted margin crossed 28 m into a charted obstacle). The
shortest distance ring that has a retreat clearing the margin wins (the best score in it);
without one, the best ranked overall if it ranks above staying. Pure numpy; used by the path
planner node's hold guard and by the offline driver.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .obstacles import ObstacleField

__all__ = ["Retreat", "plan_retreat", "retreat_path"]


@dataclass(frozen=True)
class Retreat:
    """A planned retreat. ``target`` [m] is where to go, ``clearance`` [m] its score (the
    smallest predicted clearance flying there and holding there for the horizon), and
    ``stay_clearance`` [m] the score of staying put. ``obstacle_id`` is the track whose keep-out
    threatens the held position. ``body_clearance`` [m] is the same score to the estimated
    bodies (negative: the retreat enters one, as the best of bad options)."""

    target: np.ndarray
    clearance: float
    stay_clearance: float
    obstacle_id: int
    body_clearance: float = math.inf

    def body_note(self) -> str:
        """'' or, for a retreat that enters an estimated body, a clause saying so (for the logs)."""
        if self.body_clearance >= 0:
            return ""
        return f"; it enters an estimated body by {-self.body_clearance:.1f} m (no retreat stays out of all)"


def _hold_times(t: float, horizon: float, step: float) -> np.ndarray:
    return t + np.arange(0.0, horizon + 1e-9, step)


def plan_retreat(position: Sequence[float], now: float, field: ObstacleField, speed: float,
                 horizon: float = 60.0, margin: float = 10.0,
                 distances: Sequence[float] = (100.0, 200.0, 400.0), headings: int = 16,
                 step: float = 5.0, spacing: float = 10.0, depth_floor: float = 100.0
                 ) -> Retreat | None:
    """The retreat of a vehicle holding at ``position`` [m] at time ``now`` [s], or None.

    Args:
        field: the obstacles' predicted keep-outs (``ObstacleField.clearance``).
        speed: vehicle speed [m/s] (> 0) for the passing times of a retreat.
        horizon: look-ahead [s] of the hold and of the holding at a retreat's end.
        margin: a held position whose predicted clearance stays at least this [m] needs none.
        distances, headings: the candidate retreats (same depth, clamped to [0, depth_floor]).
        step: time step [s] of the hold prediction; spacing: sampling [m] of a retreat's flight.

    Returns:
        None when staying is clear by ``margin`` over the horizon (or the field is empty), or when
        no candidate ranks above staying (rank: the body clearance up to 0, then the score);
        else the :class:`Retreat`.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: must be > 0, got {speed!r}")
    if not len(field):
        return None
    pos = np.asarray(position, dtype=float).reshape(3)
    th = _hold_times(float(now), float(horizon), float(step))
    stay_all, stay_body = field.clearances(np.broadcast_to(pos, (th.size, 3)), th)   # (T, N)
    stay = float(np.min(stay_all))
    if stay >= margin:
        return None
    threat = int(field.ids[int(np.argmin(np.min(stay_all, axis=0)))])
    ang = np.linspace(0.0, 2.0 * math.pi, int(headings), endpoint=False)
    unit = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)   # (H, 3)
    best_body = float(np.min(stay_body))
    best_score, best_target = stay, None
    for r in sorted(float(d) for d in distances):
        targets = pos + r * unit
        targets[:, 2] = min(max(pos[2], 0.0), depth_floor)
        u = np.linspace(0.0, 1.0, max(int(r / spacing), 1) + 1)[1:]           # (S,)
        pts = pos + u[None, :, None] * (targets - pos)[:, None, :]             # (H, S, 3)
        t_fly = np.broadcast_to(float(now) + u * r / speed, pts.shape[:2])
        t_hold = _hold_times(float(now) + r / speed, float(horizon), float(step))
        hold_pts = np.broadcast_to(targets[:, None, :], (targets.shape[0], t_hold.size, 3))
        t_hold = np.broadcast_to(t_hold, hold_pts.shape[:2])
        fly_ko, fly_body = field.clearances(pts, t_fly)
        hold_ko, hold_body = field.clearances(hold_pts, t_hold)
        score = np.minimum(np.min(fly_ko, axis=(1, 2)), np.min(hold_ko, axis=(1, 2)))
        body = np.minimum(np.min(fly_body, axis=(1, 2)), np.min(hold_body, axis=(1, 2)))
        # rank: no body entered first (body clearance up to 0), then the keep-out score; the
        # first heading of equal rank
        k = int(np.lexsort((-score, -np.minimum(body, 0.0)))[0])
        if (min(body[k], 0.0), score[k]) > (min(best_body, 0.0), best_score):
            best_body, best_score, best_target = float(body[k]), float(score[k]), targets[k].copy()
        if best_body >= 0.0 and best_score >= margin:
            break
    if best_target is None:
        return None
    return Retreat(target=best_target, clearance=best_score, stay_clearance=stay, obstacle_id=threat,
                   body_clearance=best_body)


def retreat_path(position: Sequence[float], target: Sequence[float], now: float, speed: float,
                 spacing: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """The straight retreat as (points (K, 3) every ``spacing`` m, passing times (K,) [s])."""
    a = np.asarray(position, dtype=float).reshape(3)
    b = np.asarray(target, dtype=float).reshape(3)
    length = float(np.linalg.norm(b - a))
    u = np.linspace(0.0, 1.0, max(int(math.ceil(length / spacing)), 1) + 1)
    return a + u[:, None] * (b - a), float(now) + u * length / float(speed)
