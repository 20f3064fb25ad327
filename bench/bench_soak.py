"""Soak benchmark (issue 7 item 5): missions back to back, no exception, bounded memory, invariants.

1. Offline soak: ``--offline-missions`` (default 200) offline missions back to back in this process
   (``auv_mission_manager.core.offline.run_offline_mission``, seeds 1..N). The scenario is the
   paper's 6C graph (40 WPs, 1320 edges, 3 m/s) with a SMALLER mission than the paper's so that
   200 missions fit in ~15-25 min on this 2-core machine: budget ``--offline-budget`` (default
   3600 s instead of 10800 s) and reduced planner settings (route BBO 60 x 80, path BBO 30 x 40;
   paper 150 x 300 and 50 x 100). A full-size offline mission costs ~17 s CPU.
2. ROS soak: the node graph (``mission_sim.mission_node_specs``: vehicle_sim, route_planner,
   path_planner, sonar_sim, obstacle_estimator, mission_manager) started ONCE and fed missions
   back to back through the ``execute_mission`` action for ``--ros-minutes`` (default 30) of wall
   time, in sim time (vehicle_sim clock, ``--time-scale`` default 200x). Missions alternate
   1 -> 40 and 40 -> 1 (the vehicle is where the last one ended), budget ``--ros-budget``.

Checked per mission (an "invariant break" is counted and printed):
- it ends at the destination within the budget, or fails with a stated reason;
- result remaining_time == budget - elapsed_time;
- every route the Table 2 log marks executed (valid) fits the remaining time when adopted
  (route_time <= budget - mission_time);
- the Table 2 log accounts for every plan_route call (planner rows == route_calls; one call may
  be pending when a mission fails) and every leg flown has a path row with its flight time;
- (ROS) every node process is alive after every mission and its log has no Python traceback.
Memory: RSS (VmRSS) of this process (offline) / of every node process (ROS) after a warm-up
(``--warmup`` missions) and at the end; target growth < 10 %.

Sizes: ``--soak`` (``make soak``) = the issue's figures: 200 offline missions + 30 min of the ROS
graph (~1 h on an idle 2-core machine). Without it (``make bench``) a ~5 min run: 20 offline
missions + 3 min ROS. ``--quick``: 3 offline missions + one short ROS mission (budget 2500 s),
< 60 s. Explicit ``--offline-missions`` / ``--ros-minutes`` override. Never fails on timing;
the exit code is non-zero only on a crash. ``--json FILE`` writes the figures.
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import json
import math
import os
import resource
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path


def check_mission(summary: dict, log, budget: float, target: int) -> list[str]:
    """Invariant breaks of one finished mission (empty list = none). ``summary`` has the keys of
    ``OfflineMissionResult.summary()``; ``log`` is its Table 2 ``MissionLog``."""
    bad: list[str] = []
    ok, reason = bool(summary["success"]), str(summary.get("reason", ""))
    elapsed, remaining = float(summary["elapsed_time"]), float(summary["remaining_time"])
    route = list(summary["final_route"])
    if ok:
        if not route or route[-1] != target:
            bad.append(f"success but final route {route} does not end at {target}")
        if elapsed > budget + 1e-6:
            bad.append(f"success but elapsed {elapsed:.1f} s > budget {budget:.1f} s")
    elif not reason:
        bad.append("failed without a stated reason")
    if abs(remaining - (budget - elapsed)) > 1e-3:
        bad.append(f"remaining {remaining:.3f} != budget - elapsed {budget - elapsed:.3f}")
    for row in log.routes:
        if row.valid and row.route_time > budget - row.mission_time + 1e-6:
            bad.append(f"route row {row.call_no} executed with {row.route_time:.1f} s > remaining "
                       f"{budget - row.mission_time:.1f} s")
    planner_rows = sum(1 for r in log.routes if r.source == "planner")
    calls = int(summary["route_calls"])
    if not (planner_rows == calls or (not ok and planner_rows == calls - 1)):
        bad.append(f"Table 2 A has {planner_rows} planner rows for {calls} route calls")
    flown_rows = [p for p in log.paths if math.isfinite(p.flight_time)]
    n_legs = max(len(route) - 1, 0)
    if len(flown_rows) < n_legs:
        bad.append(f"{n_legs} legs flown but only {len(flown_rows)} path rows with a flight time")
    return bad


# ----------------------------------------------------------------------------------- offline
def offline_soak(n: int, budget: float, warmup: int) -> dict:
    from auv_mission_manager.bringup import rss_mb
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph, run_offline_mission
    from auv_mission_manager.mission_sim import default_graph_file

    sc = replace(DEFAULT_SCENARIO, graph_file=default_graph_file(), budget=float(budget),
                 route_population=60, route_iterations=80, path_population=30, path_iterations=40)
    graph = load_mission_graph(sc)
    rss0 = rss_mb()
    rss_warm = math.nan
    breaks: list[str] = []
    exceptions = 0
    n_ok = 0
    collisions = 0
    wall0, cpu0 = time.perf_counter(), time.process_time()
    per_mission = []
    for i in range(n):
        seed = i + 1
        t0 = time.perf_counter()
        try:
            r = run_offline_mission(sc, graph=graph, seed=seed)
        except Exception:  # noqa: BLE001 - counted, the soak goes on
            exceptions += 1
            traceback.print_exc()
            continue
        s = r.summary()
        b = check_mission(s, r.log, sc.budget, sc.target_id)
        n_ok += bool(s["success"])
        collisions += int(s["collision_steps"] > 0)
        breaks += [f"seed {seed}: {x}" for x in b]
        per_mission.append(time.perf_counter() - t0)
        if i + 1 == warmup:
            rss_warm = rss_mb()
        if (i + 1) % 10 == 0 or i + 1 == n:
            print(f"  offline {i + 1:4d}/{n}: ok {n_ok}, breaks {len(breaks)}, exceptions {exceptions}, "
                  f"RSS {rss_mb():.1f} MB, wall {time.perf_counter() - wall0:.0f} s", flush=True)
        del r
    if not math.isfinite(rss_warm):
        rss_warm = rss0
    rss_end = rss_mb()
    for b in breaks[:20]:
        print(f"  BREAK {b}")
    return {"missions": n, "success": n_ok, "exceptions": exceptions, "invariant_breaks": len(breaks),
            "missions_with_true_collision": collisions,
            "rss_start_mb": rss0, "rss_after_warmup_mb": rss_warm, "rss_end_mb": rss_end,
            "rss_growth": (rss_end - rss_warm) / rss_warm, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "wall_s": time.perf_counter() - wall0, "cpu_s": time.process_time() - cpu0,
            "mean_mission_wall_s": sum(per_mission) / max(len(per_mission), 1), "budget": sc.budget,
            "breaks": breaks}


# ----------------------------------------------------------------------------------- ROS
def ros_soak(minutes: float, budget: float, time_scale: float, warmup: int, log_root: Path) -> dict:
    import numpy as np
    import rclpy
    from rclpy.action import ActionClient

    from auv_interfaces.action import ExecuteMission
    from auv_mission_manager.bringup import Bringup, DomainClaim, rss_mb
    from auv_mission_manager.core.decisions import START_TOLERANCE
    from auv_mission_manager.core.log import MissionLog
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph
    from auv_mission_manager.mission_sim import default_graph_file, mission_node_specs

    gfile = default_graph_file()
    sc = replace(DEFAULT_SCENARIO, graph_file=gfile, budget=float(budget))
    graph = load_mission_graph(sc)
    start = graph.positions[graph.node_index(sc.start_id)]
    report = log_root / "report"
    specs = mission_node_specs(sc, gfile, report, time_scale, sc.seed, start)
    out: dict = {"minutes": minutes, "budget": budget, "time_scale": time_scale}
    rows = []
    breaks: list[str] = []
    rss_warm: dict[str, float] = {}
    wall0 = time.monotonic()
    with DomainClaim() as dom:
        rclpy.init(domain_id=dom.id)
        try:
            with Bringup(specs, domain_id=dom.id, log_dir=log_root / "logs") as b:
                node = rclpy.create_node("soak_probe")
                from nav_msgs.msg import Odometry
                vehicle = {"p": None}

                def on_odom(m):
                    q = m.pose.pose.position
                    vehicle["p"] = np.array([q.x, q.y, q.z])
                node.create_subscription(Odometry, "odom", on_odom, 10)
                b.wait_ready(node, services=["/plan_route", "/plan_path"], topics=["/clock", "/odom"],
                             actions=["/execute_mission"], timeout=60.0)
                client = ActionClient(node, ExecuteMission, "execute_mission")
                if not client.wait_for_server(timeout_sec=30.0):
                    raise RuntimeError("execute_mission not available")
                rss0 = {k: rss_mb(p.popen.pid) for k, p in b.processes.items()}
                here, there = sc.start_id, sc.target_id
                k = fails = 0
                while time.monotonic() - wall0 < minutes * 60.0:
                    k += 1
                    goal = ExecuteMission.Goal(start_id=here, target_id=there, budget=float(budget))
                    send = client.send_goal_async(goal)
                    deadline = time.monotonic() + 120.0 + 4.0 * budget / time_scale
                    while not send.done() and time.monotonic() < deadline:
                        rclpy.spin_once(node, timeout_sec=0.1)
                    gh = send.result() if send.done() else None
                    if gh is None or not gh.accepted:
                        breaks.append(f"mission {k}: goal {'not answered' if gh is None else 'rejected'}")
                        break
                    rf = gh.get_result_async()
                    while not rf.done() and time.monotonic() < deadline:
                        rclpy.spin_once(node, timeout_sec=0.1)
                        b.check_alive()
                    if not rf.done():
                        breaks.append(f"mission {k}: no result within {deadline - wall0:.0f} s wall")
                        gh.cancel_goal_async()
                        break
                    r = rf.result().result
                    f = report / f"mission_{k:03d}.json"
                    t_end = time.monotonic() + 10.0
                    while not f.is_file() and time.monotonic() < t_end:
                        rclpy.spin_once(node, timeout_sec=0.1)
                    log = MissionLog.from_json(f) if f.is_file() else MissionLog()
                    if not f.is_file():
                        breaks.append(f"mission {k}: report {f.name} not written")
                    s = {"success": r.success, "reason": r.reason, "final_route": list(r.final_route),
                         "elapsed_time": r.elapsed_time, "remaining_time": r.remaining_time,
                         "route_calls": r.route_calls}
                    breaks += [f"mission {k}: {x}" for x in check_mission(s, log, budget, there)]
                    b.check_alive()
                    rows.append(s)
                    print(f"  ros mission {k:3d} {here}->{there}: {'ok ' if r.success else 'FAIL'} "
                          f"{r.reason[:70]}; priority {r.priority_collected:.1f}; wall "
                          f"{time.monotonic() - wall0:.0f} s", flush=True)
                    if k == warmup:
                        rss_warm = {n: rss_mb(p.popen.pid) for n, p in b.processes.items()}
                    if r.success or (len(r.final_route) and r.final_route[-1] == there):
                        here, there = there, here       # at the destination (on time or not)
                        fails = 0 if r.success else fails + 1
                    else:               # the vehicle is somewhere on the way: fly on to the same target
                        # from the waypoint nearest to it (mission_manager refuses a start farther
                        # than its start_tolerance from the vehicle); back when that is the target
                        if vehicle["p"] is not None:
                            d = np.linalg.norm(graph.positions - vehicle["p"], axis=1)
                            i = int(np.argmin(d))
                            if d[i] > START_TOLERANCE:
                                out["stopped"] = (f"mission {k}: the vehicle ended {d[i]:.0f} m from every "
                                                  f"waypoint, no mission can start there; soak stopped")
                                print(f"  {out['stopped']}")
                                break
                            near = int(graph.node_ids[i])
                            here, there = (there, here) if near == there else (near, there)
                        fails += 1
                        if fails >= 3:
                            out["stopped"] = f"mission {k}: 3 failures in a row, soak stopped ({r.reason})"
                            print(f"  {out['stopped']}")
                            break
                rss_end = {n: rss_mb(p.popen.pid) for n, p in b.processes.items()}
                node.destroy_node()
                tracebacks = {}
                for n, p in b.processes.items():
                    text = p.log_path.read_text(errors="replace") if p.log_path.is_file() else ""
                    tracebacks[n] = text.count("Traceback")
        finally:
            rclpy.try_shutdown()
    out["warmup_reached"] = bool(rss_warm)
    if not rss_warm:            # fewer missions than the warm-up: growth from the start (not meaningful)
        rss_warm = rss0
    out.update(missions=len(rows), success=sum(bool(r["success"]) for r in rows), invariant_breaks=len(breaks),
               breaks=breaks, rss_start_mb=rss0, rss_after_warmup_mb=rss_warm, rss_end_mb=rss_end,
               rss_growth={n: (rss_end[n] - rss_warm[n]) / rss_warm[n] for n in rss_end},
               tracebacks=tracebacks, wall_s=time.monotonic() - wall0, log_dir=str(log_root))
    for x in breaks[:20]:
        print(f"  BREAK {x}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 offline missions + one short ROS mission")
    ap.add_argument("--soak", action="store_true", help="the full soak: 200 offline missions + 30 min ROS")
    ap.add_argument("--offline-missions", type=int, default=None, help="default 20 (--soak 200, --quick 3)")
    ap.add_argument("--offline-budget", type=float, default=3600.0, help="[s]")
    ap.add_argument("--ros-minutes", type=float, default=None,
                    help="wall minutes of the ROS soak, 0 = skip; default 3 (--soak 30, --quick 0.3)")
    ap.add_argument("--ros-budget", type=float, default=None, help="[s] default 10800 (--quick 2500)")
    ap.add_argument("--time-scale", type=float, default=200.0, help="sim s per wall s")
    ap.add_argument("--warmup", type=int, default=None, help="missions before the RSS reference")
    ap.add_argument("--no-offline", action="store_true")
    ap.add_argument("--log-dir", default=None, help="ROS soak logs (default: a temp dir)")
    ap.add_argument("--json", default=None, help="write the figures to this JSON file")
    a = ap.parse_args(argv)
    n_def, m_def, b_def = (3, 0.3, 2500.0) if a.quick else (200, 30.0, 10800.0) if a.soak else (20, 3.0, 10800.0)
    a.offline_missions = n_def if a.offline_missions is None else a.offline_missions
    a.ros_minutes = m_def if a.ros_minutes is None else a.ros_minutes
    a.ros_budget = b_def if a.ros_budget is None else a.ros_budget
    import tempfile
    log_root = Path(a.log_dir) if a.log_dir else Path(tempfile.mkdtemp(prefix="bench_soak_"))
    log_root.mkdir(parents=True, exist_ok=True)
    print(f"load average at start: {os.getloadavg()}")
    res: dict = {}
    if not a.no_offline and a.offline_missions > 0:
        w = a.warmup if a.warmup is not None else min(10, max(a.offline_missions // 5, 1))
        print(f"offline soak: {a.offline_missions} missions, budget {a.offline_budget:.0f} s, warm-up {w}", flush=True)
        res["offline"] = o = offline_soak(a.offline_missions, a.offline_budget, w)
        print(f"\n{'offline soak':<34}{'measured':>22}{'target':>14}")
        print(f"{'missions / at destination':<34}{o['missions']:>12d} / {o['success']:<7d}{'-':>14}")
        print(f"{'exceptions':<34}{o['exceptions']:>22d}{'0':>14}")
        print(f"{'invariant breaks':<34}{o['invariant_breaks']:>22d}{'0':>14}")
        print(f"{'RSS warm-up -> end [MB]':<34}{o['rss_after_warmup_mb']:>12.1f} -> {o['rss_end_mb']:<7.1f}{'':>14}")
        print(f"{'RSS growth after warm-up':<34}{100 * o['rss_growth']:>21.1f}%{'< 10 %':>14}")
        print(f"{'wall / CPU [s]':<34}{o['wall_s']:>12.0f} / {o['cpu_s']:<7.0f}{'-':>14}")
        print(f"{'missions with a true collision':<34}{o['missions_with_true_collision']:>22d}{'(reported)':>14}")
    if a.ros_minutes > 0:
        w = a.warmup if a.warmup is not None else 2
        print(f"\nROS soak: {a.ros_minutes:.0f} min wall, budget {a.ros_budget:.0f} s, {a.time_scale:g}x, "
              f"logs {log_root}", flush=True)
        try:
            res["ros"] = r = ros_soak(a.ros_minutes, a.ros_budget, a.time_scale, w, log_root)
        except Exception as exc:  # noqa: BLE001 - reported
            traceback.print_exc()
            res["ros"] = {"error": f"{type(exc).__name__}: {exc}"}
            r = None
        if r is not None:
            print(f"\n{'ROS soak':<34}{'measured':>22}{'target':>14}")
            print(f"{'missions / at destination':<34}{r['missions']:>12d} / {r['success']:<7d}{'-':>14}")
            print(f"{'invariant breaks':<34}{r['invariant_breaks']:>22d}{'0':>14}")
            print(f"{'tracebacks in node logs':<34}{sum(r['tracebacks'].values()):>22d}{'0':>14}")
            if not r["warmup_reached"]:
                print("  (fewer missions than the warm-up: RSS growth below is from the start, not meaningful)")
            for n in r["rss_end_mb"]:
                print(f"  RSS {n:<20} {r['rss_start_mb'][n]:7.1f} / {r['rss_after_warmup_mb'][n]:7.1f} -> "
                      f"{r['rss_end_mb'][n]:7.1f} MB  growth {100 * r['rss_growth'][n]:5.1f} % (target < 10 %)")
            print(f"{'wall [s]':<34}{r['wall_s']:>22.0f}")
    print(f"load average at end: {os.getloadavg()}")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
