#!/usr/bin/env python3
"""Run every benchmark (bench/bench_*.py) and print its figures next to its named baseline.

    make bench                      # full runs (each a few minutes at most)
    make bench BENCH_ARGS=--quick   # reduced runs, for a smoke check
    make bench BENCH_ARGS="--only route"

A benchmark reports; it never fails a build on a timing. The exit code is non-zero only when
a benchmark crashed.
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import importlib.util
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="reduced runs (< 1 min each)")
    ap.add_argument("--only", action="append", default=[], help="run only bench_<NAME>.py (repeatable)")
    args = ap.parse_args(argv)
    files = sorted(HERE.glob("bench_*.py"))
    if args.only:
        files = [f for f in files if f.stem[len("bench_"):] in args.only]
    crashed = []
    for f in files:
        print(f"\n=== {f.stem} {'(quick)' if args.quick else ''}", flush=True)
        spec = importlib.util.spec_from_file_location(f.stem, f)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[f.stem] = mod   # picklable functions (process pools) need the module by name
        t0 = time.perf_counter()
        try:
            spec.loader.exec_module(mod)
            mod.main(["--quick"] if args.quick else [])
        except Exception:  # a crashed benchmark is reported, the others still run
            traceback.print_exc()
            crashed.append(f.stem)
        print(f"=== {f.stem}: {time.perf_counter() - t0:.1f} s wall", flush=True)
    if not files:
        print("no benchmarks found")
    if crashed:
        print(f"\ncrashed: {', '.join(crashed)}")
    return 1 if crashed else 0


if __name__ == "__main__":
    sys.exit(main())
