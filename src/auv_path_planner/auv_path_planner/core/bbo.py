"""Biogeography-based optimisation (paper section 2 / Fig. 2, settings of section 6A).

Genes live in [0, 1]^D (the planner scales them into the corridor). One iteration
(``method="paper"``, the paper's settings, in the form of the reference MATLAB implementation
whose parameters the paper lists - keep count, mu = linspace(1, 0, nPop), lambda = 1 - mu):

1. the population is sorted by cost (best first); emigration mu_i = linspace(1, 0, nPop)_i,
   immigration lambda_i = 1 - mu_i;
2. migration: every SIV k of habitat i immigrates with probability lambda_i from a source habitat
   j != i chosen by roulette wheel on mu: x_ik += alpha (x_jk - x_ik);
3. mutation: every SIV mutates with probability ``mutation`` (the maximum mutation rate, 0.1):
   x_ik += sigma N(0, 1), sigma = ``mutation_sigma`` (fraction of the range)
   (``mutation_model="constant"``, the reference implementation's; ``"species"``: each SIV of
   habitat i mutates with eq. 3's m_i = ``mutation`` (1 - P_S / P_max), P_S the steady state of eqs. 1-2 with
   E = I = 1 (the binomial law; ``auv_common.bbo_species``), rank i holding S = nPop - 1 - i
   species: the middle ranks mutate least, the best and the worst at up to ``mutation``);
4. clip to [0, 1], evaluate, next population = ``keep`` best old habitats + the best
   nPop - keep new ones (elitism: the best is transferred to the next generation).

``method="improved"`` (default of the planner) keeps exactly that loop and adds: seeded initial
habitats (the caller passes e.g. the straight line and detours), a mutation step that decays
linearly to ``sigma_final`` of its start over the iterations, and a final feasibility-preserving
local refinement ((1 + lambda) evolution strategy around the best: a candidate replaces the best
only when its cost is lower and, if the best is collision free, it is collision free too).

Everything is vectorised over the population; the only randomness is the injected generator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from auv_common.bbo_species import species_mutation_rates

__all__ = ["BBOConfig", "BBOResult", "bbo_minimise", "METHODS", "MUTATION_MODELS"]

METHODS = ("paper", "improved")
#: mutation probability of a SIV: ``constant`` = ``mutation``; ``species`` = eq. 3 per rank
MUTATION_MODELS = ("constant", "species")

#: evaluate(genes (P, D)) -> (cost (P,), violation (P,), flight_time (P,))
Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class BBOConfig:
    """BBO settings (paper section 6A defaults)."""

    population: int = 50
    iterations: int = 100
    keep: int = 10
    mutation: float = 0.1
    alpha: float = 0.9
    mutation_sigma: float = 0.02
    method: str = "improved"
    sigma_final: float = 0.2
    refine_iterations: int = 20
    refine_sigma: float = 0.01
    refine_population: int = 16
    mutation_model: str = "constant"

    def __post_init__(self) -> None:
        if int(self.population) < 2:
            raise ValueError(f"population: must be >= 2, got {self.population!r}")
        if int(self.iterations) < 0:
            raise ValueError(f"iterations: must be >= 0, got {self.iterations!r}")
        if not 0 <= int(self.keep) < int(self.population):
            raise ValueError(f"keep: must be in [0, population), got {self.keep!r}")
        for name in ("mutation", "alpha", "sigma_final"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name}: must be in [0, 1], got {v!r}")
        for name in ("mutation_sigma", "refine_sigma"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name}: must be >= 0, got {v!r}")
        if int(self.refine_population) < 1:
            raise ValueError(f"refine_population: must be >= 1, got {self.refine_population!r}")
        if int(self.refine_iterations) < 0:
            raise ValueError(f"refine_iterations: must be >= 0, got {self.refine_iterations!r}")
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {METHODS}, got {self.method!r}")
        if self.mutation_model not in MUTATION_MODELS:
            raise ValueError(f"mutation_model: expected one of {MUTATION_MODELS}, got {self.mutation_model!r}")


@dataclass
class BBOResult:
    """Best habitat, final population and per-iteration history (paper Fig. 8-10 b-d).

    history arrays have one entry per iteration (index 0 = initial population):
    best_cost, best_violation, best_flight_time, cost_mean, cost_std, cost_min, cost_max,
    violation_mean, violation_std, violation_min, violation_max, flight_time_mean;
    best_genes (iterations+1, D): the best habitat of every iteration (the best-path history).
    """

    best_genes: np.ndarray
    best_cost: float
    best_violation: float
    best_flight_time: float
    population: np.ndarray
    costs: np.ndarray
    violations: np.ndarray
    history: dict = field(default_factory=dict)
    evaluations: int = 0
    refine_accepted: int = 0


def _history(costs: np.ndarray, viols: np.ndarray, fts: np.ndarray) -> dict:
    """Per-iteration statistics from (iterations+1, P) arrays (row 0 = initial population)."""
    return {
        "best_cost": costs[:, 0], "best_violation": viols[:, 0], "best_flight_time": fts[:, 0],
        "cost_mean": costs.mean(1), "cost_std": costs.std(1), "cost_min": costs.min(1),
        "cost_max": costs.max(1), "violation_mean": viols.mean(1), "violation_std": viols.std(1),
        "violation_min": viols.min(1), "violation_max": viols.max(1),
        "flight_time_mean": fts.mean(1),
    }


def bbo_minimise(evaluate: Evaluator, dim: int, rng: np.random.Generator, config: BBOConfig,
                 seeds: np.ndarray | None = None,
                 refine_evaluate: Evaluator | None = None,
                 stop: Callable[[], bool] | None = None) -> BBOResult:
    """Minimise ``evaluate`` over [0, 1]^dim with BBO.

    Args:
        evaluate: vectorised objective, see ``Evaluator``.
        dim: number of genes (SIVs).
        rng: random generator.
        config: settings.
        seeds: optional (M, dim) initial habitats (used by ``method="improved"`` only; at most
            population - 1 of them, the rest are drawn uniformly as eq. 10).
        refine_evaluate: objective of the local refinement (default ``evaluate``), e.g. the same
            cost on a finer sampling with a smaller keep-out inflation.
        stop: asked after every iteration; when it says True the run ends there with the best
            habitats so far, without the local refinement (a node shutting down mid-plan).
    """
    cfg = config
    P, D, K = int(cfg.population), int(dim), int(cfg.keep)
    pop = rng.random((P, D))
    if cfg.method == "improved" and seeds is not None and len(seeds):
        s = np.clip(np.asarray(seeds, dtype=float).reshape(-1, D), 0.0, 1.0)[: P - 1]
        pop[: s.shape[0]] = s
    cost, viol, ft = evaluate(pop)
    nevals = P
    order = np.argsort(cost, kind="stable")
    pop, cost, viol, ft = pop[order], cost[order], viol[order], ft[order]
    iters = int(cfg.iterations)
    # state Z = [genes | cost | violation | flight time], sorted by cost (best first)
    Z = np.empty((P, D + 3))
    Z[:, :D], Z[:, D], Z[:, D + 1], Z[:, D + 2] = pop, cost, viol, ft
    hist = np.empty((iters + 1, P, 3))
    h_genes = np.empty((iters + 1, D))
    hist[0], h_genes[0] = Z[:, D:], Z[0, :D]
    mu = np.linspace(1.0, 0.0, P)
    lam_c = (1.0 - mu)[:, None]
    # roulette wheel on mu excluding habitat i: draw r in [0, 1 - p_i) on the cdf of mu and
    # skip the slot of i (exact, vectorised)
    p_mu = mu / mu.sum()
    cdf = np.cumsum(p_mu)
    cdf[-1] = 1.0
    before_c = (cdf - p_mu)[:, None]                              # cumulative before i
    pm_c = p_mu[:, None]
    om_c = (1.0 - p_mu)[:, None]
    cols = np.arange(D)[None, :]
    n_new = P - K
    if cfg.mutation_model == "species":
        m_c = species_mutation_rates(P, float(cfg.mutation))[:, None]
    else:
        m_c = float(cfg.mutation)
    Zn = np.empty((P, D + 3))
    stopped = False
    for it in range(iters):
        sigma = cfg.mutation_sigma
        if cfg.method == "improved" and iters > 1:
            sigma *= 1.0 - (1.0 - cfg.sigma_final) * it / (iters - 1)
        G = Z[:, :D]
        u = rng.random((3, P, D))
        r = u[1] * om_c
        r += pm_c * (r >= before_c)
        src = np.searchsorted(cdf, r.ravel(), side="right").reshape(P, D)
        np.minimum(src, P - 1, out=src)
        new = G + (cfg.alpha * (u[0] <= lam_c)) * (G[src, cols] - G)
        new += (u[2] <= m_c) * (sigma * rng.standard_normal((P, D)))
        np.clip(new, 0.0, 1.0, out=new)
        nc, nv, nf = evaluate(new)
        nevals += P
        Zn[:, :D], Zn[:, D], Zn[:, D + 1], Zn[:, D + 2] = new, nc, nv, nf
        o = np.argsort(nc, kind="stable")[:n_new]
        Zc = np.concatenate([Z[:K], Zn[o]])
        Z = Zc[np.argsort(Zc[:, D], kind="stable")]
        hist[it + 1], h_genes[it + 1] = Z[:, D:], Z[0, :D]
        if stop is not None and stop():
            stopped = True
            hist, h_genes = hist[:it + 2], h_genes[:it + 2]
            break
    pop, cost, viol, ft = Z[:, :D].copy(), Z[:, D].copy(), Z[:, D + 1].copy(), Z[:, D + 2].copy()
    h_cost, h_viol, h_ft = hist[:, :, 0], hist[:, :, 1], hist[:, :, 2]

    accepted = 0
    if cfg.method == "improved" and cfg.refine_iterations > 0 and not stopped:
        fev = refine_evaluate or evaluate
        best = pop[0].copy()
        if refine_evaluate is not None:
            bc, bv, bf = (float(v[0]) for v in fev(best[None]))
            nevals += 1
        else:
            bc, bv, bf = cost[0], viol[0], ft[0]
        step = cfg.refine_sigma
        R = int(cfg.refine_population)
        for _ in range(int(cfg.refine_iterations)):
            cand = np.clip(best + step * rng.standard_normal((R, D)), 0.0, 1.0)
            cc, cv, cf = fev(cand)
            nevals += R
            ok = cc < bc
            if bv <= 0.0:
                ok &= cv <= 0.0
            if ok.any():
                j = int(np.argmin(np.where(ok, cc, np.inf)))
                best, bc, bv, bf = cand[j].copy(), cc[j], cv[j], cf[j]
                accepted += 1
                step = min(step * 1.5, 0.1)
            else:
                step *= 0.6
        pop[0], cost[0], viol[0], ft[0] = best, bc, bv, bf
    hist_np = _history(h_cost, h_viol, h_ft)
    hist_np["best_genes"] = h_genes
    return BBOResult(best_genes=pop[0].copy(), best_cost=float(cost[0]),
                     best_violation=float(viol[0]), best_flight_time=float(ft[0]),
                     population=pop, costs=cost, violations=viol, history=hist_np,
                     evaluations=nevals, refine_accepted=accepted)
