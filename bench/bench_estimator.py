"""Benchmark of the Kalman obstacle estimator (issue 5) on the paper's three obstacle scenarios.

For each scenario (static known + uncertain; moving; moving + drifting with the current) and
each seed, one leg (0,0,50) -> (1500,0,50) m with ``--obstacles`` obstacles placed by the eq. 13
generator is flown at 3 m/s by the kinematic vehicle, the simulated forward-looking sonar pings
at ``--ping-rate`` with clutter, and the TrackManager tracks the contacts (configured with the
scenario's obstacle kind, which selects the process noise). Metrics: see
``auv_obstacle_sim.core.simulate.evaluate``; pooled over all seeds. CPU time per ping is
measured with ``time.process_time`` on a synthetic all-round sonar with 10 and 100 targets.

Targets (issue 5): track RMSE <= 0.5 x raw contact RMSE; NEES inside the 95 % chi-square band on
>= 90 % of steps; >= 95 % of true obstacles in range held by one id; <= 1 false confirmed track
per 1000 pings with clutter on; 100 contacts/ping at 10 Hz <= 20 % of one core.

Run: ``python bench/bench_estimator.py [--quick] [--seeds N] [--ping-rate HZ] [--json]``.
Never fails on timing (exit code 0 unless it crashes).
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from types import SimpleNamespace

import numpy as np

SCENARIOS = ("static", "moving", "current")


def _run_one(job: tuple) -> dict:
    kind, seed, ping_rate, clutter, n_obst = job
    from auv_obstacle_sim.core.estimator import (KIND_DRIFTING, KIND_MOVING, KIND_STATIC_UNCERTAIN,
                                                 TrackManager, TrackManagerConfig)
    from auv_obstacle_sim.core.simulate import evaluate, run_offline
    from auv_obstacle_sim.core.sonar import SonarModel
    from auv_obstacle_sim.core.vehicle import VehicleFollower
    from auv_obstacle_sim.core.world import World

    default_kind = {"static": KIND_STATIC_UNCERTAIN, "moving": KIND_MOVING, "current": KIND_DRIFTING}[kind]
    start, goal = np.array([0.0, 0.0, 50.0]), np.array([1500.0, 0.0, 50.0])
    world = World.from_seed(kind, seed, start, goal, n_obst)
    vehicle = VehicleFollower(start)
    vehicle.set_path([start, goal])
    manager = TrackManager(TrackManagerConfig(default_kind=default_kind))
    log = run_offline(world, SonarModel(ping_rate=ping_rate, clutter_rate=clutter), manager,
                      vehicle, 500.0, np.random.default_rng(10_000 + seed))
    m = evaluate(log)
    m["kind"], m["seed"] = kind, seed
    return m


def _pool(rows: list[dict]) -> dict:
    def pooled_rms(key: str, count: str) -> float:
        num = sum(r[key] ** 2 * r[count] for r in rows if r[count] and math.isfinite(r[key]))
        den = sum(r[count] for r in rows if r[count] and math.isfinite(r[key]))
        return math.sqrt(num / den) if den else float("nan")

    samples = sum(r["track_samples"] for r in rows)
    nees_n = [r for r in rows if r["nees_samples"] and math.isfinite(r["nees_in_band"])]
    eligible = sum(r["obstacles_in_range"] for r in rows)
    pings = sum(r["pings"] for r in rows)
    out = {
        "runs": len(rows),
        "raw_rmse": pooled_rms("raw_rmse", "raw_contacts"),
        "track_rmse": pooled_rms("track_rmse", "track_samples"),
        "velocity_rmse": pooled_rms("velocity_rmse", "track_samples"),
        # NEES fractions pooled over all (track, ping) samples of all runs
        "nees_in_band": (sum(r["nees_in_band"] * r["nees_samples"] for r in nees_n)
                         / max(sum(r["nees_samples"] for r in nees_n), 1)),
        "nees_below_upper": (sum(r["nees_below_upper"] * r["nees_samples"] for r in nees_n)
                             / max(sum(r["nees_samples"] for r in nees_n), 1)),
        "nees_in_band_observed": (
            sum(r["nees_in_band_observed"] * r["nees_samples_observed"] for r in nees_n
                if r["nees_samples_observed"])
            / max(sum(r["nees_samples_observed"] for r in nees_n), 1)),
        "nees_mean": float(np.mean([r["nees_mean"] for r in nees_n])) if nees_n else float("nan"),
        "continuity": sum(r["obstacles_single_id"] for r in rows) / eligible if eligible else float("nan"),
        "false_per_1000": 1000.0 * sum(r["false_tracks"] for r in rows) / max(pings, 1),
        "pings": pings,
        "track_samples": samples,
    }
    out["ratio"] = out["track_rmse"] / out["raw_rmse"] if out["raw_rmse"] else float("nan")
    return out


def cpu_per_ping(n_targets: int, pings: int = 200, seed: int = 0) -> float:
    """Estimator CPU seconds per ping with ``n_targets`` contacts per ping (after warm-up)."""
    from auv_obstacle_sim.core.estimator import KIND_MOVING, TrackManager, TrackManagerConfig
    from auv_obstacle_sim.core.sonar import Pose, SonarModel

    rng = np.random.default_rng(seed)
    sonar = SonarModel(horizontal_fov=2 * math.pi, vertical_fov=math.pi, clutter_rate=0.0,
                       p_detect_near=1.0, p_detect_far=1.0, max_range=150.0, ping_rate=10.0)
    ang = rng.uniform(0, 2 * math.pi, n_targets)
    rad = rng.uniform(20.0, 130.0, n_targets)
    p0 = np.stack([rad * np.cos(ang), rad * np.sin(ang), 50.0 + rng.uniform(-5, 5, n_targets)], axis=1)
    v = rng.normal(0.0, 0.5, (n_targets, 3)) * [1, 1, 0]
    pose = Pose([0.0, 0.0, 50.0])
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING))
    pings_list = []
    for k in range(pings + 20):
        t = 0.1 * (k + 1)
        truth = SimpleNamespace(positions=p0 + v * t, radii=np.full(n_targets, 2.0),
                                ids=np.arange(n_targets))
        pings_list.append(sonar.ping(t, pose, truth, rng, k))
    for p in pings_list[:20]:
        tm.process(p)
    c0 = time.process_time()
    for p in pings_list[20:]:
        tm.process(p)
        tm.tracks(confirmed_only=True)
    return (time.process_time() - c0) / pings


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="reduced run (< 60 s) for CI smoke")
    ap.add_argument("--seeds", type=int, default=None, help="seeds per scenario (default 50, quick 4)")
    ap.add_argument("--ping-rate", type=float, default=2.0, help="sonar ping rate [Hz] (default 2)")
    ap.add_argument("--clutter", type=float, default=0.2, help="false alarms per ping (default 0.2)")
    ap.add_argument("--obstacles", type=int, default=10, help="obstacles on the leg (default 10)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--json", action="store_true", help="also print the results as JSON")
    args = ap.parse_args(argv)
    seeds = args.seeds if args.seeds is not None else (4 if args.quick else 50)
    t_start = time.perf_counter()
    jobs = [(k, s, args.ping_rate, args.clutter, args.obstacles) for k in SCENARIOS for s in range(seeds)]
    heavy = [("moving", s, args.ping_rate, 1.0, args.obstacles) for s in range(max(seeds // 5, 2))]
    with ProcessPoolExecutor(max_workers=max(args.workers, 1)) as pool:
        rows = list(pool.map(_run_one, jobs + heavy, chunksize=2))
    res = {k: _pool([r for r in rows[:len(jobs)] if r["kind"] == k]) for k in SCENARIOS}
    res["moving+clutter1"] = _pool(rows[len(jobs):])
    cpu = {n: cpu_per_ping(n, pings=100 if args.quick else 300) for n in (10, 100)}

    cols = list(SCENARIOS) + ["moving+clutter1"]
    print(f"bench_estimator: {seeds} seeds x 3 scenarios, ping rate {args.ping_rate} Hz, "
          f"clutter {args.clutter}/ping, {args.obstacles} obstacles per leg "
          f"(+ {len(heavy)} moving runs with clutter 1.0/ping)")
    hdr = f"{'metric':34s}" + "".join(f"{c:>16s}" for c in cols) + "   target"
    print(hdr)
    print("-" * len(hdr))

    def row(name, key, fmt, target):
        print(f"{name:34s}" + "".join(f"{format(res[c][key], fmt):>16s}" for c in cols) + f"   {target}")

    row("raw contact position RMSE [m]", "raw_rmse", ".3f", "-")
    row("confirmed track position RMSE [m]", "track_rmse", ".3f", "-")
    row("track / raw RMSE ratio", "ratio", ".3f", "<= 0.5")
    row("velocity RMSE [m/s]", "velocity_rmse", ".3f", "-")
    row("NEES (6 dof) mean", "nees_mean", ".2f", "6 if consistent")
    row("NEES in 95% band, all [frac]", "nees_in_band", ".3f", ">= 0.90")
    row("NEES in 95% band, in coverage", "nees_in_band_observed", ".3f", "(>= 0.90)")
    row("NEES <= chi2(0.95) [frac]", "nees_below_upper", ".3f", "(one-sided)")
    row("continuity (one id) [frac]", "continuity", ".3f", ">= 0.95")
    row("false confirmed / 1000 pings", "false_per_1000", ".2f", "<= 1")
    row("pings", "pings", "d", "-")
    print()
    for n, c in cpu.items():
        print(f"estimator CPU per ping, {n:3d} contacts: {1e3 * c:8.3f} ms  -> at 10 Hz "
              f"{100 * c * 10:6.2f} % of one core" + ("   (target <= 20 %)" if n == 100 else ""))
    print(f"wall time {time.perf_counter() - t_start:.1f} s")
    if args.json:
        print(json.dumps({"scenarios": res, "cpu_per_ping": {str(k): v for k, v in cpu.items()}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
