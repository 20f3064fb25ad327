#!/usr/bin/env python3
"""Measure the memory and CPU of each node process of the stack (Linux /proc, no psutil).

Two scenarios, both on a private ROS_DOMAIN_ID with discovery on localhost:

* ``idle``: the six installed nodes started as processes with their installed parameter files
  (vehicle_sim on wall time driving /clock, the others on sim time), no mission; after
  ``--settle`` seconds every process is sampled for ``--duration`` seconds.
* ``mission``: the main job ``mission_sim`` (it starts the same six nodes and flies the default
  mission); its node processes are sampled from the start until the job ends (or ``--timeout``).

Per node: RSS at the end and the peak RSS (VmHWM) [MiB], PSS (shared libraries split between the
processes that map them) [MiB], threads, and CPU [% of one core] = (utime + stime) / wall time
over the sampled window (mean) and the highest over any 1-second window (peak).

    source ros2_ws/env.sh
    python3 docker/measure_nodes.py idle --duration 20
    python3 docker/measure_nodes.py idle --wall-time --only route_planner,path_planner,obstacle_estimator,mission_manager
    python3 docker/measure_nodes.py mission --timeout 180
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

NODES = [  # (package, executable, use_sim_time)
    ("auv_obstacle_sim", "vehicle_sim", False),
    ("auv_obstacle_sim", "sonar_sim", True),
    ("auv_obstacle_sim", "obstacle_estimator", True),
    ("auv_route_planner", "route_planner", True),
    ("auv_path_planner", "path_planner", True),
    ("auv_mission_manager", "mission_manager", True),
]
CLK_TCK = os.sysconf("SC_CLK_TCK")
_EXE = re.compile(r"/lib/(auv_\w+)/(\w+)$")


def read_cpu_seconds(pid: int) -> float | None:
    """utime + stime of a process (all its threads) [s], None when it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) "
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # fields 14, 15 of proc(5)


def read_memory(pid: int) -> dict[str, float]:
    """VmRSS, VmHWM [MiB], Threads, and Pss [MiB] (smaps_rollup) of a process; {} when gone."""
    out: dict[str, float] = {}
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            key, _, val = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                out[key] = int(val.split()[0]) / 1024.0
            elif key == "Threads":
                out[key] = int(val)
    except OSError:
        return {}
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                out["Pss"] = int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return out


@dataclass
class Series:
    """Samples of one process: (wall time [s], cpu seconds, memory dict)."""

    name: str
    pid: int
    samples: list[tuple[float, float, dict]] = field(default_factory=list)

    def sample(self) -> bool:
        cpu = read_cpu_seconds(self.pid)
        mem = read_memory(self.pid)
        if cpu is None or "VmRSS" not in mem:  # gone, or a zombie (no memory left to report)
            return False
        self.samples.append((time.monotonic(), cpu, mem))
        return True

    def summary(self) -> dict[str, float] | None:
        if len(self.samples) < 2:
            return None
        t0, c0, _ = self.samples[0]
        t1, c1, m1 = self.samples[-1]
        peak = 0.0
        j = 0
        for i in range(1, len(self.samples)):  # highest CPU over any window of >= 1 s
            while j < i and self.samples[i][0] - self.samples[j + 1][0] >= 1.0:
                j += 1
            dt = self.samples[i][0] - self.samples[j][0]
            if dt >= 1.0:
                peak = max(peak, 100.0 * (self.samples[i][1] - self.samples[j][1]) / dt)
        return dict(window=t1 - t0, cpu_mean=100.0 * (c1 - c0) / (t1 - t0), cpu_peak=peak,
                    rss=m1.get("VmRSS", float("nan")),
                    rss_peak=max(s[2].get("VmHWM", 0.0) for s in self.samples),
                    pss=m1.get("Pss", float("nan")), threads=m1.get("Threads", float("nan")))


def machine() -> str:
    """CPU count and the 1-minute load average (other work on the machine skews CPU figures)."""
    try:
        load = Path("/proc/loadavg").read_text().split()[0]
    except OSError:
        load = "?"
    return f"{os.cpu_count()} CPUs, load average {load}"


def print_table(title: str, series: list[Series]) -> None:
    print(f"\n{title}; at the end: {machine()}")
    print(f"| node | RSS [MiB] | peak RSS [MiB] | PSS [MiB] | threads | CPU mean [% core] | CPU peak 1 s [% core] | window [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for s in series:
        r = s.summary()
        if r is None:
            print(f"| {s.name} | not measured (process ended before two samples) | | | | | | |")
            continue
        print(f"| {s.name} | {r['rss']:.0f} | {r['rss_peak']:.0f} | {r['pss']:.0f} | {r['threads']:.0f} | "
              f"{r['cpu_mean']:.1f} | {r['cpu_peak']:.0f} | {r['window']:.1f} |")


def idle(args: argparse.Namespace) -> int:
    from auv_mission_manager.bringup import Bringup, DomainClaim, NodeSpec

    only = set(args.only.split(",")) if args.only else {exe for _, exe, _ in NODES}
    specs = [NodeSpec(pkg, exe, params_file=f"{exe}.yaml", params={"use_sim_time": sim and not args.wall_time})
             for pkg, exe, sim in NODES if exe in only]
    log_dir = Path(tempfile.mkdtemp(prefix="auv_measure_"))
    with DomainClaim() as domain, Bringup(specs, domain_id=domain.id, log_dir=log_dir) as b:
        end_settle = time.monotonic() + args.settle
        while time.monotonic() < end_settle:
            b.check_alive()
            time.sleep(0.2)
        series = [Series(label, p.popen.pid) for label, p in b.processes.items()]
        end = time.monotonic() + args.duration
        while time.monotonic() < end:
            for s in series:
                s.sample()
            time.sleep(args.period)
        b.check_alive()
    clock = "system clock" if args.wall_time else "sim clock from vehicle_sim"
    print_table(f"idle graph: {len(specs)} nodes up ({clock}), no mission; {args.settle:.0f} s settle, then {args.duration:.0f} s "
                f"sampled every {args.period} s (logs: {log_dir})", series)
    return 0


def children_nodes(parent: int) -> dict[int, str]:
    """Direct children of ``parent`` that are installed node executables: pid -> executable."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat[stat.rindex(")") + 2:].split()[1])
            if ppid != parent:
                continue
            argv = (d / "cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError):
            continue
        for a in argv[:3]:
            m = _EXE.search(a.decode(errors="replace"))
            if m:
                out[int(d.name)] = m.group(2)
                break
    return out


def mission(args: argparse.Namespace) -> int:
    from ament_index_python.packages import get_package_prefix

    exe = Path(get_package_prefix("auv_mission_manager")) / "lib" / "auv_mission_manager" / "mission_sim"
    report = Path(tempfile.mkdtemp(prefix="auv_measure_mission_"))
    cmd = [str(exe), "--quiet", "--report-dir", str(report), *args.mission_args]
    t0 = time.monotonic()
    job = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    series: dict[int, Series] = {}
    job_series = Series("mission_sim (main job)", job.pid)
    while job.poll() is None and time.monotonic() - t0 < args.timeout:
        for pid, name in children_nodes(job.pid).items():
            series.setdefault(pid, Series(name, pid))
        job_series.sample()
        for s in series.values():
            s.sample()
        time.sleep(args.period)
    if job.poll() is None:
        job.terminate()
    out, _ = job.communicate(timeout=30)
    wall = time.monotonic() - t0
    order = {exe: i for i, (_, exe, _) in enumerate(NODES)}
    ordered = sorted(series.values(), key=lambda s: order.get(s.name, 99))
    print_table(f"mission: `mission_sim {' '.join(args.mission_args)}` (exit code {job.returncode}, "
                f"{wall:.0f} s wall), every node process sampled every {args.period} s while it ran",
                ordered + [job_series])
    tail = "\n".join(out.strip().splitlines()[-12:])
    print(f"\nmission_sim output (last lines):\n{tail}")
    return 0 if job.returncode == 0 else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    a = sub.add_parser("idle", help="the six nodes up, no mission")
    a.add_argument("--settle", type=float, default=8.0, help="seconds before sampling starts")
    a.add_argument("--duration", type=float, default=20.0, help="seconds sampled")
    a.add_argument("--period", type=float, default=0.25, help="sampling period [s]")
    a.add_argument("--only", default="", help="comma-separated subset of the nodes")
    a.add_argument("--wall-time", action="store_true", help="every node on the system clock (use_sim_time false)")
    m = sub.add_parser("mission", help="the main job mission_sim, sampled while it runs")
    m.add_argument("--timeout", type=float, default=300.0, help="stop the job after this many seconds")
    m.add_argument("--period", type=float, default=0.25, help="sampling period [s]")
    m.add_argument("mission_args", nargs="*", help="extra mission_sim arguments (after --)")
    args = ap.parse_args(argv)
    return idle(args) if args.mode == "idle" else mission(args)


if __name__ == "__main__":
    sys.exit(main())
