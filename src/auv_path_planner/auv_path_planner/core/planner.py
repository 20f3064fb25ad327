"""Local path planner (paper section 4): BBO over clamped B-spline control points.

``plan_path(start, goal, departure_time, field, config, rng) -> PathResult``

Pipeline: corridor (eq. 8-10) -> initial habitats (eq. 10; ``method="improved"`` also seeds the
straight line and lateral detours around each obstacle whose keep-out the straight line cuts at its
passing time) -> BBO on a coarse sampling (``sample_spacing``) with inflated keep-outs (see
core/cost.py) -> exact validation of the best path at ``check_spacing`` with the predicted
keep-outs at the passing times. If the best is not collision free, the final population is
validated too and the best valid one, or else the least-violation one, is returned with
valid = False and the reason; method "improved" then retries up to ``restarts`` times, unless
the goal itself lies inside a predicted keep-out at the path's arrival (a restart cannot fix that).
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field
from typing import Callable, Sequence

import numpy as np
from auv_common.limits import MAX_COORDINATE

from .bbo import METHODS, BBOConfig, bbo_minimise
from .bspline import arc_lengths, basis_matrix, curves, gene_curve_map, make_corridor
from .cost import CostModel
from .obstacles import ObstacleField

__all__ = ["PathPlannerConfig", "PathResult", "plan_path", "evaluate_path", "adopt_replan", "nearest_on_polyline", "rest_of_path", "validate_request", "MAX_COORDINATE",
           "exit_field", "replan_interval", "hold_short", "cut_before_goal_obstacle"]


@dataclass(frozen=True)
class PathPlannerConfig:
    """Planner settings (units in comments; validated in __post_init__)."""

    speed: float = 3.0                 # vehicle speed V [m/s]
    n_control_points: int = 8          # free control points between the waypoints [-]
    order: int = 4                     # B-spline order K (degree K-1) [-]
    sample_spacing: float = 100.0      # BBO sampling along the straight line [m]
    refine_spacing: float = 25.0       # sampling of the local refinement [m]
    min_samples: int = 24              # [-]
    max_samples: int = 160             # [-]
    check_spacing: float = 5.0         # validation sampling [m]
    output_spacing: float = 25.0       # spacing of the returned path points; check_spacing near a keep-out [m]
    population: int = 50               # nPop [-]
    iterations: int = 100              # Iter_max [-]
    keep: int = 10                     # kept habitats [-]
    mutation: float = 0.1              # max mutation rate [-]
    mutation_model: str = "constant"   # "constant" | "species" (eq. 3 per rank, see core/bbo.py)
    alpha: float = 0.9                 # migration step [-]
    mutation_sigma: float = 0.02       # mutation step, fraction of the gene range [-]
    method: str = "improved"           # "paper" | "improved"
    refine_iterations: int = 20        # local refinement rounds (improved) [-]
    refine_population: int = 16        # candidates per refinement round [-]
    depth_floor: float = 100.0         # deepest allowed depth [m]
    max_leg_length: float = 50000.0    # longest start-goal distance planned (validation samples every check_spacing) [m]
    penalty: float = 100.0             # cost per metre of violation [s/m]
    along_margin: float = 1.0          # corridor widening along track [segments]
    cross_frac: float = 0.35           # corridor half-width / leg length [-]
    cross_min: float = 300.0           # minimum corridor half-width [m]
    depth_margin: float = 50.0         # corridor depth widening [m]
    detour_seeds: bool = True          # seed straight line + detours (improved) [-]
    restarts: int = 2                  # extra BBO runs when no collision-free path (improved) [-]
    exit_keepout: bool = True          # plan an exit when the start lies inside a keep-out [-]
    exit_margin: float = 1.0           # the start lies this far outside the shrunk keep-out [m]
    hold_short_wait: float = 0.0       # hold short of a goal inside a predicted keep-out when it clears within this [s]; 0 = off
    hold_short_margin: float = 10.0    # clearance kept by the held-short path, its hold and the cleared goal [m]
    clearance_margin: float = 1.0      # every keep-out grown by this for planning and validation [m]

    def __post_init__(self) -> None:
        pos = ("speed", "sample_spacing", "refine_spacing", "check_spacing", "output_spacing", "depth_floor",
               "max_leg_length")
        for name in pos:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        nonneg = ("penalty", "along_margin", "cross_frac", "cross_min", "depth_margin",
                  "mutation_sigma", "exit_margin", "hold_short_wait", "hold_short_margin", "clearance_margin")
        for name in nonneg:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if int(self.restarts) < 0:
            raise ValueError(f"restarts: must be >= 0, got {self.restarts!r}")
        if int(self.n_control_points) < 1:
            raise ValueError(f"n_control_points: must be >= 1, got {self.n_control_points!r}")
        if not 2 <= int(self.order) <= int(self.n_control_points) + 2:
            raise ValueError(f"order: must be in [2, n_control_points + 2], got {self.order!r}")
        if not 2 <= int(self.min_samples) <= int(self.max_samples):
            raise ValueError("min_samples: need 2 <= min_samples <= max_samples")
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")
        self.bbo_config()  # validates population, iterations, keep, mutation, alpha

    def bbo_config(self) -> BBOConfig:
        return BBOConfig(population=int(self.population), iterations=int(self.iterations),
                         keep=int(self.keep), mutation=float(self.mutation), alpha=float(self.alpha),
                         mutation_sigma=float(self.mutation_sigma), method=self.method,
                         mutation_model=str(self.mutation_model),
                         refine_iterations=int(self.refine_iterations),
                         refine_population=int(self.refine_population))


@dataclass
class PathResult:
    """Planner answer.

    points (M,3) [m] and times (M,) [s] (absolute passing times); length [m]; flight_time [s];
    violation [m] (0 = collision free and within depth); valid; min_clearance [m] (inf without
    obstacles); cost [s]; planning_time [s] (wall time); history (per-iteration arrays, see
    BBOResult, with best_control_points (iterations+1, n+2, 3) the best path of every iteration);
    reason ('' when valid); control_points (n+2, 3); exit_obstacles: ids of the obstacles whose
    predicted keep-out contained the start at departure (exit mode, see ``exit_field``);
    start_clearance [m]: the start's clearance to the predicted keep-outs at departure (below
    ``clearance_margin`` in exit mode; inf without obstacles). ``min_clearance`` and ``start_clearance`` are against the
    full keep-outs as given: the planner grows each by ``clearance_margin``, so a valid path keeps
    at least that from them (and a start closer than that plans an exit).
    short_of_goal [m]: how far short of the goal the path stops (a hold short or a stand-off; 0:
    it reaches the goal). goal_blocked: an obstacle's estimated body covers the goal at the
    arrival and no hold short applies (the path then
    stands off when asked to, else it is the least-violation path into the keep-out; a goal only
    inside the uncertainty margin of a keep-out is not blocked).
    """

    points: np.ndarray
    times: np.ndarray
    length: float
    flight_time: float
    violation: float
    valid: bool
    min_clearance: float
    cost: float
    planning_time: float
    history: dict = field(default_factory=dict)
    reason: str = ""
    control_points: np.ndarray | None = None
    method: str = "improved"
    evaluations: int = 0
    exit_obstacles: tuple = ()
    start_clearance: float = math.inf
    short_of_goal: float = 0.0
    goal_blocked: bool = False

    def to_dict(self, with_history: bool = True) -> dict:
        """JSON-ready dict."""
        out = {
            "path": [{"x": float(p[0]), "y": float(p[1]), "z": float(p[2]), "t": float(t)}
                     for p, t in zip(self.points, self.times)],
            "length": self.length, "flight_time": self.flight_time, "violation": self.violation,
            "valid": self.valid,
            "min_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
            "cost": self.cost, "planning_time": self.planning_time, "reason": self.reason,
            "method": self.method, "evaluations": self.evaluations,
            "exit_obstacles": list(self.exit_obstacles),
            "start_clearance": self.start_clearance if math.isfinite(self.start_clearance) else None,
            "short_of_goal": self.short_of_goal, "goal_blocked": self.goal_blocked,
            "control_points": None if self.control_points is None else self.control_points.tolist(),
        }
        if with_history:
            out["history"] = {k: np.asarray(v).tolist() for k, v in self.history.items()}
        return out


def validate_request(start: Sequence[float], goal: Sequence[float], departure_time: float,
                     config: PathPlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    """Check a planning request; raises ValueError naming the field. Returns start, goal arrays."""
    try:
        a = np.asarray(start, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError("start: expected 3 numbers") from None
    try:
        b = np.asarray(goal, dtype=float).reshape(3)
    except (TypeError, ValueError):
        raise ValueError("goal: expected 3 numbers") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"start: NaN or infinite coordinate, got {a.tolist()}")
    if not np.all(np.isfinite(b)):
        raise ValueError(f"goal: NaN or infinite coordinate, got {b.tolist()}")
    if not math.isfinite(float(departure_time)):
        raise ValueError(f"departure_time: must be finite, got {departure_time!r}")
    if float(np.max(np.abs(np.concatenate([a, b])))) > MAX_COORDINATE:     # first: no overflow below
        raise ValueError(f"start/goal: coordinate beyond {MAX_COORDINATE:g} m (no mission area is that large)")
    leg = float(np.linalg.norm(b - a))
    if leg < 1e-3:
        raise ValueError("goal: start and goal coincide (< 1 mm apart)")
    if leg > config.max_leg_length:
        raise ValueError(f"goal: {leg:.1f} m from the start, more than max_leg_length="
                         f"{config.max_leg_length:g} m")
    for name, p in (("start", a), ("goal", b)):
        if not 0.0 <= p[2] <= config.depth_floor:
            raise ValueError(f"{name}: depth {p[2]:.3f} m outside [0, depth_floor="
                             f"{config.depth_floor:g}] m")
    return a, b


def _n_samples(length: float, spacing: float, lo: int, hi: int) -> int:
    return int(min(max(math.ceil(length / spacing) + 1, lo), hi))


def _detour_seeds(corridor, field: ObstacleField, t_dep: float, cfg: PathPlannerConfig,
                  max_seeds: int) -> np.ndarray:
    """Straight line + lateral detours (genes) around obstacles cutting the straight line."""
    straight = corridor.straight_leg()                        # (n, 3) leg frame
    seeds = [corridor.encode_leg(straight[None])[0]]
    if not len(field) or max_seeds <= 1:
        return np.asarray(seeds)
    a, b = corridor.start, corridor.goal
    L = float(np.linalg.norm(b - a))
    S = max(int(L / max(cfg.sample_spacing, 1.0)) + 1, 16)
    f = np.linspace(0.0, 1.0, S)
    pts = a + f[:, None] * (b - a)
    times = t_dep + f * L / cfg.speed
    c, ko = field.predict(times)                             # (S, N, 3), (S, N)
    d = np.linalg.norm(pts[:, None, :] - c, axis=-1)
    gap = d - ko
    blocking = np.nonzero(np.min(gap, axis=0) < 0.1 * cfg.cross_min)[0]
    if blocking.size == 0:
        return np.asarray(seeds)
    s_idx = np.argmin(gap[:, blocking], axis=0)
    ctr_leg = corridor.world_to_leg(c[s_idx, blocking])       # (B, 3)
    a_j = ctr_leg[:, 0]
    e_j = ctr_leg[:, 1]
    ko_j = ko[s_idx, blocking]
    order = np.argsort(a_j)
    a_j, e_j, ko_j = a_j[order], e_j[order], ko_j[order]
    natural = np.where(e_j > 0, -1.0, 1.0)
    seg = corridor.lh / max(corridor.n_free, 1)
    width = np.maximum(ko_j, 0.75 * seg)
    w_hi = corridor.hi[:, 1]

    def profile(sides: np.ndarray, gain: float) -> np.ndarray:
        ai = straight[:, 0]
        need = e_j + sides * (ko_j * 1.05 + 0.02 * corridor.lh)
        wgt = np.exp(-0.5 * ((ai[:, None] - a_j[None, :]) / width[None, :]) ** 2)  # (n, B)
        # the strongest requirement wins at each control point
        j = np.argmax(wgt * np.abs(need)[None, :], axis=1)
        off = gain * need[j] * wgt[np.arange(ai.size), j]
        leg = straight.copy()
        leg[:, 1] = np.clip(off, -w_hi, w_hi)
        return corridor.encode_leg(leg[None])[0]

    patterns = [natural, np.ones_like(natural), -np.ones_like(natural)]
    for j in range(len(natural)):
        p = natural.copy()
        p[j] = -p[j]
        patterns.append(p)
    for gain in (1.3, 1.7):
        for p in patterns:
            seeds.append(profile(p, gain))
            if len(seeds) >= max_seeds:
                return np.asarray(seeds)
    return np.asarray(seeds)


def exit_field(start: np.ndarray, departure_time: float, field: ObstacleField,
               margin: float = 1.0) -> tuple[ObstacleField, tuple, float]:
    """The field a path from a start inside a keep-out is planned against (exit mode).

    A start inside an obstacle's predicted keep-out (e.g. a late detection, or a young track whose
    velocity sigma makes its keep-out grow faster than the vehicle) makes every path violate it,
    so the planner used to answer ``valid=False`` and the vehicle kept its old path into the
    obstacle. Here each such obstacle's keep-out becomes a constant radius ``d0 - margin``
    around its *predicted* (moving) centre, d0 [m] the start's distance to that centre at
    departure (its sigma growth is not applied: a coasting young track would otherwise outgrow
    any escape); every other obstacle is unchanged. A path valid against this field never gets
    closer to those obstacles' predicted centres than the start was (less ``margin``): it leaves
    instead of going deeper. Returns (field, ids of those obstacles, start clearance [m] against
    the full field).
    """
    if not len(field):
        return field, (), math.inf
    c0 = field.clearance(np.asarray(start, float), float(departure_time))
    inside = c0 < 0.0
    if not inside.any():
        return field, (), float(np.min(c0))
    c, _ = field.predict(float(departure_time))
    d0 = np.linalg.norm(np.asarray(start, float) - c, axis=-1)
    base = np.where(inside, np.maximum(d0 - float(margin), 0.0), field.base_radius)
    k = np.where(inside, 0.0, field.k_sigma)
    var = np.where(inside[:, None], 0.0, field.var_coeffs)
    shrunk = dataclasses.replace(field, base_radius=base, k_sigma=k, var_coeffs=var)
    return shrunk, tuple(int(i) for i in field.ids[inside]), float(np.min(c0))


def evaluate_path(points: np.ndarray, departure_time: float, field: ObstacleField,
                  config: PathPlannerConfig) -> tuple[float, float, float, float, float]:
    """Exact (cost, violation, flight_time, length, min_clearance) of one sampled path."""
    cm = CostModel(field, departure_time, config.speed, config.penalty, config.depth_floor)
    r = cm.evaluate(np.asarray(points, dtype=float)[None], exact=True)
    return (float(r.cost[0]), float(r.violation[0]), float(r.flight_time[0]), float(r.length[0]),
            float(r.min_clearance[0]))


def adopt_replan(res: PathResult, rest: np.ndarray, now: float, field: ObstacleField,
                 config: PathPlannerConfig) -> tuple[bool, float]:
    """Whether a mid-leg replan replaces the active path, and the active path's violation.

    ``rest`` (K, 3) is the rest of the active path from the vehicle's position, flown from
    ``now``. A collision-free replan is adopted; one that is not only when its violation is below
    the rest's (a replan from inside the trouble can be worse than staying on course). Both the
    path planner node and the offline driver decide with this."""
    if res.valid:
        return True, math.nan
    current = evaluate_path(np.asarray(rest, dtype=float), now, field, config)[1]
    return float(res.violation) < float(current), float(current)


def replan_interval(min_interval: float, max_interval: float, failures: int) -> float:
    """Time [s] from one mid-leg replan of a leg to the next: ``min_interval``, doubled after each
    of the leg's consecutive replans that were not adopted (``failures``: no collision-free path
    and none less in conflict than the active leg, see :func:`adopt_replan`), at most
    ``max_interval`` (never below ``min_interval``). A cut that the planner could not resolve is
    mostly still unresolvable 15 s later (a track over the goal, a wall across the corridor)."""
    lo = float(min_interval)
    return min(lo * 2.0 ** min(max(int(failures), 0), 30), max(float(max_interval), lo))


def nearest_on_polyline(points: np.ndarray, position: Sequence[float], max_arc: float = math.inf
                        ) -> tuple[int, float, np.ndarray, float, np.ndarray]:
    """The point of the polyline ``points`` (N >= 2, 3) nearest to ``position`` [m], among the
    projections at most ``max_arc`` [m] of arc length from the start. Returns ``(segment k,
    fraction along it, the point (3,), its arc length [m], the vertices' cumulative arc lengths
    (N,))``; ``k = -1`` (and the start) when no projection is within ``max_arc``."""
    pts = np.asarray(points, dtype=float)
    p = np.asarray(position, dtype=float)
    seg = np.diff(pts, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    frac = np.clip(np.einsum("ij,ij->i", p - pts[:-1], seg) / np.maximum(seg_len ** 2, 1e-12), 0.0, 1.0)
    proj = pts[:-1] + frac[:, None] * seg
    s_proj = cum[:-1] + frac * seg_len
    dist = np.linalg.norm(proj - p, axis=1)
    dist[s_proj > max_arc] = np.inf
    k = int(np.argmin(dist))
    if not np.isfinite(dist[k]):
        return -1, 0.0, pts[0].copy(), 0.0, cum
    return k, float(frac[k]), proj[k], float(s_proj[k]), cum


def rest_of_path(points: np.ndarray, position: Sequence[float], spacing: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The part of a path still to fly: from the point of the polyline ``points`` (N, 3) nearest
    to the vehicle ``position`` [m] to its end, sampled every ``spacing`` [m] of arc length (and
    at the end). Returns ``(samples (K, 3), arc length of each sample from the vehicle's point
    [m])``; the flight times follow at the vehicle's speed. Both the path planner node's and the
    offline driver's mid-leg checks take the rest from here: where the vehicle is, not where its
    plan's stamps say it should be (in the node graph the vehicle runs a few seconds behind its
    plan: the path reaches it after the plan's departure). The nearest point is searched over the
    whole path: a path that came back within reach of the vehicle would be joined at its later
    pass (the B-spline legs between waypoints kilometres apart do not)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return pts[-1:].copy(), np.zeros(min(len(pts), 1))
    _, _, _, s0, cum = nearest_on_polyline(pts, position)
    s = np.append(np.arange(s0, float(cum[-1]), float(spacing)), float(cum[-1]))
    samples = np.stack([np.interp(s, cum, pts[:, i]) for i in range(3)], axis=1)
    return samples, s - s0


def plan_path(start: Sequence[float], goal: Sequence[float], departure_time: float,
              field: ObstacleField, config: PathPlannerConfig | None = None,
              rng: np.random.Generator | None = None, stand_off: bool = False,
              stop: Callable[[], bool] | None = None) -> PathResult:
    """Plan a B-spline path start -> goal departing at ``departure_time`` (absolute s).

    A goal covered by an obstacle's estimated body (its predicted centre and radius, the position
    uncertainty left out) at the arrival with no hold short (:func:`hold_short`: the keep-out
    does not clear within ``hold_short_wait``, or the hold point would be run over, or another
    keep-out is cut first) sets ``goal_blocked``; with
    ``stand_off`` the path then stops short of it (:func:`cut_before_goal_obstacle`: valid,
    collision free, the goal not reached) instead of entering the keep-out, when it cuts no
    other keep-out before. ``stop``: asked after every BBO iteration; when it says True the
    search ends there and the best path so far is returned (a node shutting down mid-plan).
    Raises ValueError (naming the field) for an invalid request; see ``validate_request``.
    """
    t_start = time.perf_counter()
    cfg = config or PathPlannerConfig()
    rng = rng if rng is not None else np.random.default_rng(0)
    a, b = validate_request(start, goal, departure_time, cfg)
    t_dep = float(departure_time)
    margin = float(cfg.clearance_margin) if len(field) else 0.0
    if margin > 0.0:
        # clearances against the grown keep-outs are those against the given ones less the margin
        field = dataclasses.replace(field, base_radius=field.base_radius + margin)
    full_field = field
    exit_ids: tuple = ()
    start_clear = math.inf
    if len(field):
        if cfg.exit_keepout:
            field, exit_ids, start_clear = exit_field(a, t_dep, field, cfg.exit_margin)
        else:
            start_clear = float(np.min(field.clearance(a, t_dep)))
    corridor = make_corridor(a, b, int(cfg.n_control_points), cfg.depth_floor, cfg.along_margin,
                             cfg.cross_frac, cfg.cross_min, cfg.depth_margin)
    n_ctrl = int(cfg.n_control_points) + 2
    order = int(cfg.order)
    L0 = float(np.linalg.norm(b - a))
    S = _n_samples(L0, cfg.sample_spacing, int(cfg.min_samples), int(cfg.max_samples))
    B = basis_matrix(n_ctrl, order, np.linspace(0.0, 1.0, S))
    model = CostModel(field, t_dep, cfg.speed, cfg.penalty, cfg.depth_floor)

    G, G0 = gene_curve_map(corridor, B)

    def evaluate(genes: np.ndarray):
        C = genes @ G + G0
        r = model.evaluate_planes(C, S, depth_checked=True)
        return r.cost, r.violation, r.flight_time

    bcfg = cfg.bbo_config()
    seeds = None
    if cfg.method == "improved" and cfg.detour_seeds:
        seeds = _detour_seeds(corridor, field, t_dep, cfg, max_seeds=int(cfg.population) // 2)
    Sr = _n_samples(L0, cfg.refine_spacing, int(cfg.min_samples), 4 * int(cfg.max_samples))
    Gr, Gr0 = gene_curve_map(corridor, basis_matrix(n_ctrl, order, np.linspace(0.0, 1.0, Sr)))

    def evaluate_fine(genes: np.ndarray):
        C = genes @ Gr + Gr0
        r = model.evaluate_planes(C, Sr, depth_checked=True)
        return r.cost, r.violation, r.flight_time

    # exact validation at the check spacing
    def fine(genes: np.ndarray):
        ctrl = corridor.decode(genes)
        lengths = arc_lengths(curves(B, ctrl))[1][:, -1]
        Sf = _n_samples(float(np.max(lengths)), cfg.check_spacing, 2, 100000)
        Bf = basis_matrix(n_ctrl, order, np.linspace(0.0, 1.0, Sf))
        pts = curves(Bf, ctrl)
        return ctrl, pts, model.evaluate(pts, exact=True)

    restarts = int(cfg.restarts) if cfg.method == "improved" else 0
    best = None
    evaluations = 0
    for attempt in range(restarts + 1):
        att_seeds = seeds
        if attempt and best is not None and seeds is not None:
            # keep the straight line and the detours, plus the previous attempt's best
            att_seeds = np.concatenate([seeds, best[4][None]])
        res = bbo_minimise(evaluate, corridor.n_free * 3, rng, bcfg, seeds=att_seeds,
                           refine_evaluate=evaluate_fine if Sr > S else None, stop=stop)
        evaluations += res.evaluations
        ctrl, pts, ex = fine(res.best_genes[None])
        k = 0
        genes = res.best_genes
        if ex.violation[0] > 0.0:
            ctrl, pts, ex = fine(res.population)
            feasible = ex.violation <= 0.0
            if feasible.any():
                k = int(np.argmin(np.where(feasible, ex.cost, np.inf)))
            else:
                k = int(np.argmin(ex.violation))
            genes = res.population[k]
        cand = (ctrl, pts, ex, k, genes.copy(), res)
        if best is None or (ex.violation[k] < best[2].violation[best[3]]):
            best = cand
        if (best[2].violation[best[3]] <= 0.0 or _goal_blocked(best[1][best[3]], t_dep, field, cfg.speed)
                or (stop is not None and stop())):
            break
    ctrl, pts, ex, k, _, res = best
    reason = ""
    history = dict(res.history)
    history["best_control_points"] = corridor.decode(history.pop("best_genes"))
    valid = bool(ex.violation[k] <= 0.0)
    if not valid:
        reason = _reason(pts[k], t_dep, field, cfg, float(ex.violation[k]))
        if exit_ids:
            reason = (f"start inside the keep-out of obstacle id(s) {', '.join(map(str, exit_ids))} "
                      f"(clearance {start_clear:.1f} m), no exit found; " + reason)
    min_clear = float(ex.min_clearance[k])
    if exit_ids:
        min_clear = float(np.min(full_field.clearance(pts[k], t_dep + arc_lengths(pts[k][None])[1][0]
                                                      / cfg.speed)))
    p = pts[k]
    _, cum = arc_lengths(p[None])
    times = t_dep + cum[0] / cfg.speed
    length, flight, violation, cost = (float(ex.length[k]), float(ex.flight_time[k]),
                                       float(ex.violation[k]), float(ex.cost[k]))
    short_by = 0.0
    # the cut before a keep-out over the goal, once: the hold short and the stand-off both use it
    found = cut_before_goal_obstacle(p, times, field, cfg.hold_short_margin) \
        if not valid and (cfg.hold_short_wait > 0 or stand_off) else None
    hold = hold_short(p, times, field, cfg, found=found) if found is not None and cfg.hold_short_wait > 0 else None
    blocked = hold is None and not valid and bool(np.any(field.body_clearance(p[-1], times[-1]) < 0.0)) \
        if len(field) else False
    cut = found if blocked and stand_off else None
    if hold is not None or cut is not None:
        if hold is not None:
            i, wait, oid = hold
        else:
            i, oid = cut
        short_by = float(np.linalg.norm(b - p[i]))
        reason = (f"goal inside the keep-out of obstacle id {oid} at the arrival, predicted clear in "
                  f"{wait:.0f} s: holding {short_by:.0f} m short of it" if hold is not None else
                  f"goal covered by obstacle id {oid} at the arrival, no hold short of it (not clear "
                  f"within {cfg.hold_short_wait:.0f} s, or the hold point run over): standing off "
                  f"{short_by:.0f} m short of it")
        p, times = p[:i + 1], times[:i + 1]
        length = float(cum[0, i])
        flight = cost = length / cfg.speed
        violation, valid = 0.0, True
        min_clear = float(np.min(full_field.clearance(p, times)))
        if len(p) < 2:                                   # already there: hold where it is
            p, times = np.vstack([p, p]), np.append(times, times)
    idx = _output_indices(p, times, field, cfg)
    planning_time = time.perf_counter() - t_start
    return PathResult(points=p[idx].copy(), times=times[idx].copy(), length=length,
                      flight_time=flight, violation=violation,
                      valid=valid, min_clearance=min_clear + margin, cost=cost,
                      planning_time=planning_time, history=history, reason=reason,
                      control_points=ctrl[k].copy(), method=cfg.method,
                      evaluations=evaluations, exit_obstacles=exit_ids, start_clearance=start_clear + margin,
                      short_of_goal=short_by, goal_blocked=blocked)


def _output_indices(pts: np.ndarray, times: np.ndarray, field: ObstacleField, cfg: PathPlannerConfig) -> np.ndarray:
    """Which of the validated samples ``pts`` (S, 3), flown at ``times``, the returned path keeps:
    every ``output_spacing`` / ``check_spacing``-th, the last, and every sample within
    ``output_spacing`` of a keep-out. The vehicle flies the straight lines between the returned
    points; a 25 m chord of a path hugging a keep-out of radius 100 m cuts 0.8 m into it (the
    sagitta), a 5 m chord 0.03 m, well within ``clearance_margin``."""
    n = pts.shape[0]
    keep = np.zeros(n, dtype=bool)
    keep[::max(int(round(cfg.output_spacing / cfg.check_spacing)), 1)] = True
    keep[-1] = True
    if len(field):
        keep |= np.min(field.clearance(pts, times), axis=1) < float(cfg.output_spacing)
    return np.nonzero(keep)[0]


def hold_short(pts: np.ndarray, times: np.ndarray, field: ObstacleField, cfg: PathPlannerConfig,
               step: float = 5.0, found: tuple[int, int] | None = None) -> tuple[int, float, int] | None:
    """Where to hold short of a goal that lies inside a predicted keep-out at the arrival.

    ``pts`` (S, 3) is the best path found, flown at ``times`` (S,). A vehicle flying it would
    enter the keep-out of an obstacle over the goal (every path to the goal does). Holding short
    instead: the path is cut at its last point before it first comes within ``hold_short_margin``
    of a keep-out over the goal (:func:`cut_before_goal_obstacle`), when (a) no other keep-out is
    cut before, (b) the goal,
    flown to from the cut after a wait (the rest of this path's flight time), is clear by the
    margin after at most ``hold_short_wait`` s (5 s steps), and (c) holding at the cut keeps clear
    of every predicted keep-out until then. Returns (index of the cut, predicted wait [s], id of
    the obstacle over the goal) or None (fly the path as it is). The vehicle stops at the cut;
    its stop recovery then asks for a path again. ``found``: the caller's
    :func:`cut_before_goal_obstacle` of this path (computed here when None).
    """
    m = float(cfg.hold_short_margin)
    if found is None:
        found = cut_before_goal_obstacle(pts, times, field, m)
    if found is None:
        return None
    i, oid = found
    rest = times[-1] - times[i]                                   # flight from the cut to the goal
    waits = np.arange(0.0, float(cfg.hold_short_wait) + step, step)
    t_go = times[i] + waits
    goal_ok = np.min(field.clearance(np.broadcast_to(pts[-1], (waits.size, 3)), t_go + rest), axis=1) >= m
    if not goal_ok.any():
        return None
    j = int(np.argmax(goal_ok))
    if np.min(field.clearance(np.broadcast_to(pts[i], (j + 1, 3)), t_go[:j + 1])) < 0.0:
        return None                                               # the hold itself gets run over
    return i, float(waits[j]), oid


def cut_before_goal_obstacle(pts: np.ndarray, times: np.ndarray, field: ObstacleField,
                             margin: float) -> tuple[int, int] | None:
    """Where a path into a keep-out over its goal stops short of it.

    ``pts`` (S, 3) flown at ``times`` (S,) ends inside a predicted keep-out. Returns (index of the
    last point before the path first comes within ``margin`` [m] of a keep-out over the goal, id
    of the obstacle over the goal) when the path up to there is clear of every keep-out; None
    when the goal is clear or another obstacle's keep-out is cut first. (A path hugging another
    keep-out on the way is cut at the goal's obstacle, not at the hug.)"""
    if not len(field) or len(pts) < 2:
        return None
    cl = field.clearance(pts, times)                              # (S, N)
    over_goal = cl[-1] < 0.0
    if not over_goal.any():
        return None
    first = int(np.nonzero(np.min(cl[:, over_goal], axis=1) < float(margin))[0][0])
    i = max(first - 1, 0)
    if np.min(cl[:i + 1]) < 0.0:
        return None                                               # cut first by another obstacle
    return i, int(field.ids[int(np.argmin(cl[-1]))])


def _goal_blocked(pts: np.ndarray, t_dep: float, field: ObstacleField, speed: float) -> bool:
    """True when the path ``pts`` (S, 3) ends inside a predicted keep-out at its arrival time.
    No restart then: another run cannot move the goal out of the keep-out (measured on offline
    seeds 1-3: 84 such plans, none ever became collision free on a restart, and they cost about
    a third of the path planner's CPU in a mission)."""
    if not len(field):
        return False
    t_arr = t_dep + float(arc_lengths(pts[None])[1][0, -1]) / speed
    return bool(np.any(field.clearance(pts[-1], t_arr) < 0.0))


def _reason(pts: np.ndarray, t_dep: float, field: ObstacleField, cfg: PathPlannerConfig,
            violation: float) -> str:
    """Human-readable cause of an invalid path."""
    _, cum = arc_lengths(pts[None])
    times = t_dep + cum[0] / cfg.speed
    msgs = []
    if len(field):
        cl = field.clearance(pts, times)                      # (S, N)
        bad = np.nonzero(np.min(cl, axis=0) < 0)[0]
        if bad.size:
            c0 = field.clearance(pts[0], times[0])
            c1 = field.clearance(pts[-1], times[-1])
            if np.any(c0 < 0):
                msgs.append(f"start inside the keep-out of obstacle id {int(field.ids[np.argmin(c0)])}")
            if np.any(c1 < 0):
                msgs.append(f"goal inside the keep-out of obstacle id {int(field.ids[np.argmin(c1)])}")
            ids = ", ".join(str(int(field.ids[i])) for i in bad[:10])
            msgs.append(f"no collision-free path found: best path (violation {violation:.4g}) "
                        f"cuts the keep-out of obstacle id(s) {ids}")
    z = pts[:, 2]
    if np.any(z < 0) or np.any(z > cfg.depth_floor):
        msgs.append("path leaves the depth interval [0, depth_floor]")
    return "; ".join(msgs) or f"violation {violation:.4g} > 0"


def config_dict(cfg: PathPlannerConfig) -> dict:
    """Config as a plain dict (for reports)."""
    return asdict(cfg)
