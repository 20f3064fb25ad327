"""Path cost (paper eq. 15-16): flight time + penalty * violation, vectorised over (P, S, N).

* Flight time (eq. 15): T = L / V, L = sum of the chord lengths of the sampled curve.
* Passing time of sample s: t_s = departure + (arc length to s) / V.
* Collision violation (eq. 16, as a penalty): with d_sn the distance of sample s from obstacle
  n's predicted centre at t_s and R_sn its keep-out radius at t_s,
      V_col = sum_s w_s sum_n max(0, 1 - d_sn / R_sn)                          [m]
  w_s = the arc length a sample stands for (trapezoid weights, at least 1e-6 m), so V approximates
  the path integral of the fractional keep-out penetration and does not depend on the sampling.
* Depth violation: V_depth = sum_s w_s max(0, -z_s, z_s - floor) / floor                [m]
* violation = V_col + V_depth; it is 0 exactly when every sample clears every keep-out at its
  passing time (d >= R) and lies within [0, floor].  cost = T + penalty * violation [s].

Two evaluation modes:
* ``exact`` (validation, reporting): direct differences to ``ObstacleField.predict``, keep-out
  as predicted; also gives the minimum clearance min(d - R).
* optimisation (default, used by the BBO on a coarse sampling): the same violation computed with
  the squared-distance expansion (BLAS matmuls) and an inflated keep-out
  R_eff^2 = R^2 + (h (1 + |v|/V) / 2)^2 (h = the longer chord next to the sample, v the obstacle
  velocity), so that when two neighbouring samples clear R_eff the chord between them clears R.
  Its keep-outs grow with their position sigma until the vehicle passes: the cap of a track's
  growth (``ObstacleField.sigma_horizon``, 60 s after the track's stamp) applies to the exact
  mode only, so the optimiser keeps a berth from a track's uncertainty far ahead that the
  validation does not require (where a young track's uncapped keep-out covers the goal, the
  validation still finds the path valid). On purpose: with the cap in both modes (session 31,
  offline seeds 1-40) the legs flew closer to moving tracks and grew through their mid-leg
  replans: 30/40 missions at the destination (39/40), 72.7 % of the hindsight priority (89.2 %).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .bspline import arc_lengths
from .obstacles import ObstacleField

__all__ = ["CostModel", "CostResult", "EXACT_BLOCK", "PLANES_BLOCK"]

#: (sample, obstacle) pairs the exact evaluation holds at once (its (.., 3) arrays ~100 MB each):
#: whole paths per block while one path fits, else one path in blocks of samples. In one piece, a
#: 45 km leg's 50 paths against 100 obstacles took 4.3 GB, 20 000 tracks took a node past 24 GB.
EXACT_BLOCK = 4_000_000
#: (sample, obstacle) pairs of the optimisation mode's distance matrix at once (64 MB): more paths
#: are evaluated in blocks of whole paths, with the same results as in one piece
PLANES_BLOCK = 8_000_000


@dataclass(frozen=True)
class CostResult:
    """Per-path figures, each (P,): cost [s], violation [m], flight_time [s], length [m],
    min_clearance [m] (exact mode only, +inf without obstacles; else None)."""

    cost: np.ndarray
    violation: np.ndarray
    flight_time: np.ndarray
    length: np.ndarray
    min_clearance: np.ndarray | None = None


class CostModel:
    """Cost of sampled paths against an obstacle field for one departure time."""

    def __init__(self, field: ObstacleField, departure_time: float, speed: float,
                 penalty: float = 100.0, depth_floor: float = 100.0) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed: must be > 0, got {speed!r}")
        if not (math.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"penalty: must be >= 0, got {penalty!r}")
        if not (math.isfinite(depth_floor) and depth_floor > 0):
            raise ValueError(f"depth_floor: must be > 0, got {depth_floor!r}")
        self.field = field
        self.t_dep = float(departure_time)
        self.speed = float(speed)
        self.penalty = float(penalty)
        self.depth_floor = float(depth_floor)
        f = field
        # local origin (the first centre) keeps the squared-distance expansion well conditioned
        self._origin = f.centres[0].copy() if len(f) else np.zeros(3)
        self._dt0 = self.t_dep - f.t_ref                                  # (N,)
        v = f.velocities
        c = f.centres + self._dt0[:, None] * v - self._origin             # centres at departure
        self._M = np.concatenate([-2.0 * c.T, -2.0 * v.T, (2.0 * np.sum(c * v, axis=1))[None],
                                  np.sum(v * v, axis=1)[None], np.sum(c * c, axis=1)[None]], 0)
        self._MT = np.ascontiguousarray(self._M.T)
        self._a = f.var_coeffs
        self._a_up = f.var_coeffs.copy()
        self._a_up[:, 1] = np.maximum(self._a_up[:, 1], 0.0)             # monotone upper bound
        self._base = f.base_radius
        self._k = f.k_sigma
        self._grow = (1.0 + np.sqrt(np.sum(v * v, axis=1)) / self.speed) ** 2

    @staticmethod
    def _weights(seg: np.ndarray) -> np.ndarray:
        p = seg.shape[0]
        w = np.zeros((p, seg.shape[1] + 1))
        w[:, :-1] += 0.5 * seg
        w[:, 1:] += 0.5 * seg
        return np.maximum(w, 1e-6)

    def _depth_violation(self, z: np.ndarray, w: np.ndarray) -> np.ndarray:
        exc = np.maximum(np.maximum(-z, z - self.depth_floor), 0.0) / self.depth_floor
        return np.sum(exc * w, axis=1)

    def evaluate(self, pts: np.ndarray, exact: bool = False, inflate: bool = True) -> CostResult:
        """Cost of sampled paths ``pts`` (P, S, 3) (S >= 2) departing at the model's time.

        Args:
            pts: path samples [m], from start (s = 0) to goal (s = S-1).
            exact: direct evaluation with the predicted keep-outs (validation, min clearance).
            inflate: (optimisation mode) inflate keep-outs for the chords between samples.
        """
        pts = np.asarray(pts, dtype=float)
        if pts.ndim == 2:
            pts = pts[None]
        if not exact:
            return self.evaluate_xyz(pts[..., 0], pts[..., 1], pts[..., 2], inflate=inflate)
        P, S, _ = pts.shape
        seg, cum = arc_lengths(pts)
        length = cum[:, -1]
        flight = length / self.speed
        w = self._weights(seg)
        viol = self._depth_violation(pts[..., 2], w)
        times = self.t_dep + cum / self.speed
        if len(self.field):
            pen, mincl = np.zeros(P), np.full(P, np.inf)
            n_obs = len(self.field)
            if S * n_obs <= EXACT_BLOCK:      # whole paths per block: the same sums as in one piece
                nb = max(1, EXACT_BLOCK // (S * n_obs))
                for a in range(0, P, nb):
                    pen[a:a + nb], mincl[a:a + nb] = self._exact_part(pts[a:a + nb], times[a:a + nb], w[a:a + nb])
            else:
                nb = max(1, EXACT_BLOCK // n_obs)
                for p in range(P):
                    for a in range(0, S, nb):
                        v, m = self._exact_part(pts[p:p + 1, a:a + nb], times[p:p + 1, a:a + nb], w[p:p + 1, a:a + nb])
                        pen[p] += v[0]
                        mincl[p] = min(mincl[p], m[0])
            viol = viol + pen
        else:
            mincl = np.full(P, np.inf)
        return CostResult(flight + self.penalty * viol, viol, flight, length, mincl)

    def _exact_part(self, pts: np.ndarray, times: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sum of w x keep-out penetration, min clearance) per path of samples ``pts`` (B, S, 3)
        passed at ``times`` (B, S) with weights ``w`` (B, S), against the predicted keep-outs."""
        c, ko = self.field.predict(times)                           # (B,S,N,3), (B,S,N)
        d = np.linalg.norm(pts[:, :, None, :] - c, axis=-1)
        pen = np.where(d < ko, 1.0 - d / np.where(ko > 0, ko, 1.0), 0.0)
        return np.sum(pen * w[:, :, None], axis=(1, 2)), np.min(d - ko, axis=(1, 2))

    def evaluate_xyz(self, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                     inflate: bool = True) -> CostResult:
        """Optimisation-mode cost from coordinate planes x, y, z, each (P, S) [m]."""
        return self.evaluate_planes(np.concatenate([x, y, z], axis=1), x.shape[1], inflate)

    def evaluate_planes(self, C: np.ndarray, S: int, inflate: bool = True,
                        depth_checked: bool = False) -> CostResult:
        """Optimisation-mode cost of sampled paths given as planes C (P, 3S) = [x | y | z] [m].

        d^2 = |p|^2 + [p, tau p, tau, tau^2, 1] . M (one BLAS matmul over all obstacles); a
        monotone upper bound of each keep-out over the batch's time window selects candidate
        (sample, obstacle) pairs and the exact (inflated) keep-out is evaluated only there.
        ``depth_checked``: the caller guarantees depths within [0, floor] (corridor genes).
        """
        P = C.shape[0]
        n_obs = len(self.field)
        if P > 1 and n_obs * P * S > PLANES_BLOCK:
            nb = max(1, PLANES_BLOCK // (n_obs * S))
            parts = [self.evaluate_planes(C[a:a + nb], S, inflate, depth_checked) for a in range(0, P, nb)]
            return CostResult(*(np.concatenate([getattr(r, f) for r in parts])
                                for f in ("cost", "violation", "flight_time", "length")), None)
        Cv = C.reshape(P, 3, S)
        d = Cv[:, :, 1:] - Cv[:, :, :-1]
        seg = np.sqrt(np.einsum("pks,pks->ps", d, d))
        cum = np.zeros((P, S))
        np.cumsum(seg, axis=1, out=cum[:, 1:])
        length = cum[:, -1].copy()
        flight = length * (1.0 / self.speed)
        z = Cv[:, 2]
        # depth: the curve lies in the convex hull of its control points, so it only needs a
        # check when a control point may be out of [0, floor]
        if not depth_checked and (z.min() < 0.0 or z.max() > self.depth_floor):
            viol = self._depth_violation(z, self._weights(seg))
        else:
            viol = np.zeros(P)
        if len(self.field):
            PS = P * S
            tau = cum.reshape(PS) * (1.0 / self.speed)
            A = np.empty((9, PS))
            np.subtract(Cv.transpose(1, 0, 2), self._origin[:, None, None],
                        out=A[0:3].reshape(3, P, S))
            np.multiply(A[0:3], tau, out=A[3:6])
            A[6] = tau
            np.multiply(tau, tau, out=A[7])
            A[8] = 1.0
            d2 = self._MT @ A                                        # (N, P*S)
            d2 += np.einsum("kq,kq->q", A[0:3], A[0:3])
            hmax = 0.25 * float(seg.max()) ** 2 if inflate else 0.0
            dtm = float(tau.max()) + np.maximum(self._dt0, 0.0)
            am = self._a_up
            ko_up = self._base + self._k * np.sqrt(am[:, 0] + dtm * (am[:, 1] + dtm * (am[:, 2] + dtm * am[:, 3])))
            thr_up = ko_up * ko_up + hmax * self._grow
            flat = np.flatnonzero(d2 < thr_up[:, None])
            if flat.size:
                col, r = np.divmod(flat, PS)
                dt = np.maximum(tau[r] + self._dt0[col], 0.0)
                a = self._a[col]
                var = a[:, 0] + dt * (a[:, 1] + dt * (a[:, 2] + dt * a[:, 3]))
                ko = self._base[col] + self._k[col] * np.sqrt(np.maximum(var, 0.0))
                thr2 = ko * ko
                pidx, s_idx = np.divmod(r, S)
                segf = seg.reshape(-1)
                base = pidx * (S - 1) + s_idx
                left = np.where(s_idx > 0, segf[np.maximum(base - 1, 0)], 0.0)
                right = np.where(s_idx < S - 1, segf[np.minimum(base, segf.size - 1)], 0.0)
                if inflate:
                    h = np.maximum(left, right)
                    thr2 = thr2 + 0.25 * h * h * self._grow[col]
                dd = d2.reshape(-1)[flat]
                ins = dd < thr2
                if ins.any():
                    frac = 1.0 - np.sqrt(np.maximum(dd[ins], 0.0) / thr2[ins])
                    wr = np.maximum(0.5 * (left[ins] + right[ins]), 1e-6)   # trapezoid weight
                    viol = viol + np.bincount(pidx[ins], weights=frac * wr, minlength=P)
        return CostResult(flight + self.penalty * viol, viol, flight, length, None)
