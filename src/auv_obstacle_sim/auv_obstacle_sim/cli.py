"""simulate_sonar: run the world, the sonar and the estimator offline for one scenario and seed.

Examples::

    simulate_sonar --scenario moving --seed 3 --obstacles 10 --duration 500 --json
    simulate_sonar --scenario my_scenario.json --start 0,0,50 --goal 1500,0,50 --plot out.png

Prints a summary (``--json``: one JSON object with the metrics of
``auv_obstacle_sim.core.simulate.evaluate`` and the final tracks) and plots the true vs measured
vs estimated trajectories (``--plot FILE.png``, top view x north up, y east right).
Exit codes: 0 ok, 2 bad arguments or scenario file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from .core.estimator import (KIND_DRIFTING, KIND_MOVING, KIND_STATIC_UNCERTAIN, KIND_UNKNOWN,
                             TrackManager, TrackManagerConfig)
from .core.simulate import evaluate, run_offline
from .core.sonar import SonarModel
from .core.vehicle import VehicleConfig, VehicleFollower
from .core.world import CurrentField, ScenarioError, World

_DEFAULT_KIND = {"static": KIND_STATIC_UNCERTAIN, "moving": KIND_MOVING, "current": KIND_DRIFTING}


def _vec(text: str) -> np.ndarray:
    try:
        v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y,Z, got {text!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected 3 finite numbers X,Y,Z, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    """The argument parser."""
    p = argparse.ArgumentParser(prog="simulate_sonar", description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="moving",
                   help="static | moving | current | FILE.json (default moving)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--obstacles", type=int, default=10, help="obstacles on the leg (generated scenarios)")
    p.add_argument("--start", type=_vec, default=np.array([0.0, 0.0, 50.0]), help="X,Y,Z [m] NED")
    p.add_argument("--goal", type=_vec, default=np.array([1500.0, 0.0, 50.0]), help="X,Y,Z [m] NED")
    p.add_argument("--speed", type=float, default=3.0, help="vehicle speed [m/s]")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated time [s] (default: leg length / speed)")
    p.add_argument("--ping-rate", type=float, default=2.0, help="sonar ping rate [Hz]")
    p.add_argument("--clutter", type=float, default=0.2, help="false alarms per ping")
    p.add_argument("--max-range", type=float, default=150.0, help="sonar max range [m]")
    p.add_argument("--fov", type=float, default=130.0, help="horizontal FOV [deg] (360 = all round)")
    p.add_argument("--current-variation", type=float, default=0.0,
                   help="amplitude of the spatial current variation [m/s]")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the trajectories")
    return p


def main(argv=None) -> int:
    """CLI entry point."""
    args = build_parser().parse_args(argv)
    if not (args.speed > 0 and args.ping_rate > 0 and args.obstacles >= 0):
        print("simulate_sonar: --speed, --ping-rate must be > 0 and --obstacles >= 0", file=sys.stderr)
        return 2
    bad = ("--seed must be >= 0" if args.seed < 0 else
           f"--duration must be finite and > 0 [s], got {args.duration}"
           if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0) else
           f"--fov must be in (0, 360] degrees, got {args.fov}" if not 0 < args.fov <= 360 else
           f"--current-variation must be finite and >= 0 [m/s], got {args.current_variation}"
           if not (math.isfinite(args.current_variation) and args.current_variation >= 0) else "")
    if bad:
        print(f"simulate_sonar: {bad}", file=sys.stderr)
        return 2
    rng = np.random.default_rng(args.seed)
    cur = CurrentField(amplitude=args.current_variation) if args.current_variation > 0 else None
    try:
        if args.scenario in _DEFAULT_KIND:
            world = World.from_seed(args.scenario, args.seed, args.start, args.goal, args.obstacles,
                                    current=cur, speed=args.speed)
            kind = _DEFAULT_KIND[args.scenario]
        else:
            world = World.from_file(args.scenario, rng=np.random.default_rng(args.seed))
            kind = KIND_UNKNOWN
        sonar = SonarModel(ping_rate=args.ping_rate, clutter_rate=args.clutter,
                           max_range=args.max_range,
                           horizontal_fov=math.radians(args.fov))
    except (ScenarioError, ValueError) as exc:
        print(f"simulate_sonar: {exc}", file=sys.stderr)
        return 2
    vehicle = VehicleFollower(args.start, config=VehicleConfig(speed=args.speed))
    vehicle.set_path([args.start, args.goal])
    duration = args.duration if args.duration is not None else \
        float(np.linalg.norm(args.goal - args.start)) / args.speed
    manager = TrackManager(TrackManagerConfig(default_kind=kind))
    log = run_offline(world, sonar, manager, vehicle, duration, rng)
    metrics = evaluate(log)
    tracks = manager.tracks(confirmed_only=True)
    out = {"scenario": args.scenario, "seed": args.seed, "duration": duration,
           "obstacles": len(world), "metrics": metrics, "stats": manager.stats.as_dict(),
           "tracks": [{"id": int(tracks.ids[i]), "position": tracks.position[i].tolist(),
                       "velocity": tracks.velocity[i].tolist(), "radius": float(tracks.radius[i]),
                       "radius_sigma": float(tracks.radius_sigma[i]), "age": float(tracks.age[i])}
                      for i in range(tracks.n)]}
    if args.plot is not None:
        try:
            _plot(log, args.plot, f"{args.scenario} seed {args.seed}")
            out["plot"] = str(args.plot)
        except Exception as exc:  # noqa: BLE001 - a failed plot must not lose the results
            print(f"simulate_sonar: plot failed: {exc}", file=sys.stderr)
    if args.json:
        print(json.dumps(out, default=float))
    else:
        m = metrics
        print(f"{args.scenario} seed {args.seed}: {m['pings']} pings, {len(world)} obstacles, "
              f"{tracks.n} confirmed tracks at the end")
        print(f"  raw contact RMSE {m['raw_rmse']:.2f} m, track RMSE {m['track_rmse']:.2f} m, "
              f"velocity RMSE {m['velocity_rmse']:.3f} m/s")
        print(f"  NEES mean {m['nees_mean']:.2f}, in 95% band {100 * m['nees_in_band']:.1f}%, "
              f"continuity {m['continuity']:.2f}, false tracks {m['false_tracks']}")
    return 0


def _plot(log, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 7))
    veh = np.array(log.vehicle)
    ax.plot(veh[:, 1], veh[:, 0], "k-", lw=1.5, label="vehicle")
    truth: dict = {}
    for k in range(log.n_pings):
        for j, i in enumerate(log.truth_ids[k]):
            truth.setdefault(int(i), []).append(log.truth_pos[k][j])
    for n, (i, pts) in enumerate(truth.items()):
        pts = np.array(pts)
        ax.plot(pts[:, 1], pts[:, 0], "g-", lw=2, alpha=0.6, label="true" if n == 0 else None)
    cp = [c for c in log.contact_pos if len(c)]
    if cp:
        c = np.vstack(cp)
        ax.plot(c[:, 1], c[:, 0], ".", color="tab:orange", ms=2, alpha=0.4, label="contacts")
    tracks: dict = {}
    for k in range(log.n_pings):
        for ti, tid in enumerate(log.track_ids[k]):
            tracks.setdefault(int(tid), []).append(log.track_state[k][ti, :3])
    for n, (tid, pts) in enumerate(tracks.items()):
        pts = np.array(pts)
        ax.plot(pts[:, 1], pts[:, 0], "b-", lw=1, label="confirmed tracks" if n == 0 else None)
        ax.annotate(str(tid), (pts[-1, 1], pts[-1, 0]), fontsize=7, color="b")
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_title(f"simulate_sonar: {title}")
    ax.axis("equal")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
