"""Clamped 3-D B-spline paths (paper eq. 7) with control points in the corridor of eq. 8-10.

Control points. ``n_free`` (default 8, the paper's "number of control points") FREE control points
lie between the two waypoints, which are the fixed first and last control points; the curve has
n_free + 2 control points, order K (degree K - 1, default K = 4: cubic) and a clamped uniform knot
vector, so it starts exactly at the start waypoint and ends exactly at the goal.

Corridor (our reading of eq. 8-10). The paper bounds control point i between the (i-1)-th and
i-th points of a subdivision of the start-goal segment (L_i = theta_(i-1), U_i = theta_i) and
draws it uniformly in between (eq. 10). Taken per world axis this degenerates for axis-aligned
legs (zero width across track), so we apply it in the leg frame: along-track coordinate a_i of
free point i (i = 1..n) in [(i-1)/n, i/n] * L_h, widened by ``along_margin`` segment lengths on
each side; cross-track offset in [-W, W] with W = max(``cross_min``, ``cross_frac`` * L_h);
depth in [min(z_a, z_b) - ``depth_margin``, max(z_a, z_b) + ``depth_margin``] clipped to
[0, ``depth_floor``]. The genes of a habitat are the free control points' (a, e, z) scaled to
[0, 1] in these bounds; eq. 10 is then gene ~ U(0, 1). Because B-spline basis functions are
non-negative and sum to one, the curve stays in the convex hull of its control points, so its
depth is always within [0, depth_floor] when the waypoints are.

Evaluation. The basis matrix B[S, n_free + 2] for the sample parameters is computed once
(scipy.interpolate.BSpline.design_matrix), so the curves of a whole population are one matmul
(P, S, n+2) x (n+2, 3) -> (P, S, 3). Arc length per sample by chords; passing time per sample
t_s = departure + cumulative arc length / speed (eq. 15).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.interpolate import BSpline

from .scenario import leg_frame

__all__ = ["Corridor", "make_corridor", "clamped_knots", "basis_matrix", "curves", "arc_lengths",
           "passing_times", "gene_curve_map"]


def clamped_knots(n_ctrl: int, order: int) -> np.ndarray:
    """Clamped uniform knot vector on [0, 1] for ``n_ctrl`` control points and order K."""
    if order < 2 or n_ctrl < order:
        raise ValueError(f"order: need 2 <= order <= n_ctrl, got order={order}, n_ctrl={n_ctrl}")
    n_inner = n_ctrl - order
    inner = np.linspace(0.0, 1.0, n_inner + 2)[1:-1]
    return np.concatenate([np.zeros(order), inner, np.ones(order)])


def basis_matrix(n_ctrl: int, order: int, u: np.ndarray) -> np.ndarray:
    """Dense basis matrix B[S, n_ctrl] of the clamped B-spline at parameters ``u`` in [0, 1]."""
    t = clamped_knots(n_ctrl, order)
    uu = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    B = BSpline.design_matrix(uu, t, order - 1).toarray()
    # design_matrix leaves u == 1 well defined for clamped knots; guard rounding anyway.
    B /= B.sum(axis=1, keepdims=True)
    return B


@dataclass(frozen=True, eq=False)
class Corridor:
    """Bounds of the free control points in the leg frame and the gene <-> world mapping.

    Attributes:
        start, goal: waypoints (3,) [m].
        u, c: horizontal along-track and cross-track unit vectors.
        lh: horizontal leg length [m].
        lo, hi: (n_free, 3) bounds of (along [m], cross [m], depth [m]).
    """

    start: np.ndarray
    goal: np.ndarray
    u: np.ndarray
    c: np.ndarray
    lh: float
    lo: np.ndarray
    hi: np.ndarray

    @property
    def n_free(self) -> int:
        return int(self.lo.shape[0])

    @property
    def width(self) -> np.ndarray:
        return self.hi - self.lo

    def leg_to_world(self, aez: np.ndarray) -> np.ndarray:
        """(..., 3) leg-frame (along, cross, depth) -> world points (..., 3)."""
        aez = np.asarray(aez, dtype=float)
        xy = (self.start[:2] + aez[..., 0:1] * self.u[:2] + aez[..., 1:2] * self.c[:2])
        return np.concatenate([xy, aez[..., 2:3]], axis=-1)

    def world_to_leg(self, pts: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> leg-frame (along, cross, depth)."""
        d = np.asarray(pts, dtype=float)[..., :2] - self.start[:2]
        return np.stack([d @ self.u[:2], d @ self.c[:2], np.asarray(pts, dtype=float)[..., 2]], -1)

    def decode(self, genes: np.ndarray) -> np.ndarray:
        """Genes (P, n_free*3) or (P, n_free, 3) in [0,1] -> control points (P, n_free+2, 3)."""
        g = np.asarray(genes, dtype=float).reshape(-1, self.n_free, 3)
        free = self.leg_to_world(self.lo + g * self.width)
        p = g.shape[0]
        ends0 = np.broadcast_to(self.start, (p, 1, 3))
        ends1 = np.broadcast_to(self.goal, (p, 1, 3))
        return np.concatenate([ends0, free, ends1], axis=1)

    def decode_planes(self, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Genes (P, n_free*3) -> control-point coordinate planes x, y, z, each (P, n_free+2)."""
        g = np.asarray(genes, dtype=float).reshape(-1, self.n_free, 3)
        aez = self.lo + g * self.width
        p = g.shape[0]
        out = []
        for k in range(3):
            arr = np.empty((p, self.n_free + 2))
            arr[:, 0] = self.start[k]
            arr[:, -1] = self.goal[k]
            if k < 2:
                arr[:, 1:-1] = self.start[k] + aez[..., 0] * self.u[k] + aez[..., 1] * self.c[k]
            else:
                arr[:, 1:-1] = aez[..., 2]
            out.append(arr)
        return out[0], out[1], out[2]

    def encode_leg(self, aez: np.ndarray) -> np.ndarray:
        """Leg-frame free control points (..., n_free, 3) -> genes (..., n_free*3), clipped."""
        w = np.where(self.width > 0, self.width, 1.0)
        g = np.clip((np.asarray(aez, dtype=float) - self.lo) / w, 0.0, 1.0)
        return g.reshape(*g.shape[:-2], self.n_free * 3)

    def straight_leg(self) -> np.ndarray:
        """Leg-frame free control points (n_free, 3) evenly on the straight start-goal segment."""
        f = np.arange(1, self.n_free + 1) / (self.n_free + 1)
        za, zb = self.start[2], self.goal[2]
        return np.stack([f * self.lh, np.zeros_like(f), za + f * (zb - za)], axis=-1)

    def straight_genes(self) -> np.ndarray:
        """Genes (n_free*3,) of the straight line."""
        return self.encode_leg(self.straight_leg())


def make_corridor(start: Sequence[float], goal: Sequence[float], n_free: int = 8,
                  depth_floor: float = 100.0, along_margin: float = 1.0, cross_frac: float = 0.35,
                  cross_min: float = 300.0, depth_margin: float = 50.0) -> Corridor:
    """Corridor bounds of eq. 8-10 in the leg frame (see the module docstring).

    Args:
        start, goal: waypoints [m]; depths must lie in [0, depth_floor].
        n_free: number of free control points (>= 1).
        depth_floor: deepest allowed depth [m].
        along_margin: widening of each along-track interval, in segment lengths L_h / n [-].
        cross_frac, cross_min: cross-track half-width W = max(cross_min, cross_frac * L_h) [-, m].
        depth_margin: widening of the waypoint depth interval [m].
    """
    a = np.asarray(start, dtype=float).reshape(3)
    b = np.asarray(goal, dtype=float).reshape(3)
    if n_free < 1:
        raise ValueError(f"n_free: must be >= 1, got {n_free}")
    u, c, lh = leg_frame(a, b)
    seg = lh / n_free
    i = np.arange(1, n_free + 1)
    a_lo = (i - 1) * seg - along_margin * seg
    a_hi = i * seg + along_margin * seg
    w = max(cross_min, cross_frac * lh)
    z_lo = max(0.0, min(a[2], b[2]) - depth_margin)
    z_hi = min(depth_floor, max(a[2], b[2]) + depth_margin)
    z_hi = max(z_hi, z_lo)
    lo = np.stack([a_lo, np.full(n_free, -w), np.full(n_free, z_lo)], axis=-1)
    hi = np.stack([a_hi, np.full(n_free, w), np.full(n_free, z_hi)], axis=-1)
    return Corridor(start=a, goal=b, u=u, c=c, lh=lh, lo=lo, hi=hi)


def gene_curve_map(corridor: Corridor, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Affine map genes -> sampled curve: planes = genes @ G + offset.

    The decoding of eq. 10 (genes -> control points) and the B-spline evaluation (eq. 7) are both
    affine, so the curve samples of a whole population are one matmul. Returns G (D, 3S) and
    offset (3S,), the columns ordered [x_0..x_{S-1}, y_0..y_{S-1}, z_0..z_{S-1}].
    """
    D = corridor.n_free * 3
    basis = np.concatenate([np.zeros((1, D)), np.eye(D)])
    xc, yc, zc = corridor.decode_planes(basis)
    planes = np.concatenate([xc @ B.T, yc @ B.T, zc @ B.T], axis=1)       # (D+1, 3S)
    off = planes[0].copy()
    return planes[1:] - off, off


def curves(B: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
    """Curve samples (P, S, 3) from basis B (S, n) and control points (P, n, 3)."""
    return np.matmul(B, ctrl)


def arc_lengths(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord lengths (P, S-1) and cumulative arc length (P, S) [m] of sampled curves."""
    seg = np.sqrt(np.sum(np.diff(pts, axis=-2) ** 2, axis=-1))
    cum = np.concatenate([np.zeros(seg.shape[:-1] + (1,)), np.cumsum(seg, axis=-1)], axis=-1)
    return seg, cum


def passing_times(cum: np.ndarray, departure_time: float, speed: float) -> np.ndarray:
    """Per-sample passing times [s]: departure + cumulative arc length / speed."""
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: must be > 0, got {speed!r}")
    return departure_time + cum / speed
