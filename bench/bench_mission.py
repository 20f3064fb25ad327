"""Benchmark of the mission manager (issue 6 targets; paper section 6C, Table 2, Fig. 13-14).

1. Offline 10-mission study (core/offline.py: the mission state machine against the real route
   planner, path planner, world, sonar, estimator and vehicle cores), seeds 1..10 on the paper's
   scenario (40 WPs, 1320 edges, 10800 s, WP1 -> WP40, 3 m/s):
   - share of missions ending at the destination within the budget (target 100 %);
   - mean remaining time / budget (target <= 1 %; paper 52.1 s of 10800 s = 0.48 %);
   - collected priority / hindsight optimum per mission (target mean >= 90 %). The hindsight
     optimum is the best route on the edge times actually flown (measured overrides), by the route
     planner's exact mode (MILP, time limited: the best of its incumbent and a BBO run on the same
     times is used, and the MILP's proven bound is printed so the ratio's worst case is visible).
2. If the node graph runs (every executable installed): one mission through the ROS graph
   (wall time, target <= 90 s) and the plan_route service round trip excluding planning time
   (client-side request->response minus the planner's reported planning_time; target p99 <= 10 ms).

``--ros-missions N`` runs N missions (seeds 1..N) through the ROS graph with the main job's own
driver ``mission_sim.run_ros_mission`` (~75 s wall each at 200x; the default is 1); each is
printed with its priority / hindsight optimum (the flown leg times from its Table 2 log); one with
odom samples inside an obstacle also gets its report, whose folder is printed
(``mission_inside_obstacles.csv``: the leg and position of each sample; ``mission_legs.png``).
``--missions 0`` skips the offline study (the ROS missions and the round trip only).
Never fails on timing. ``--quick``: 3 missions with reduced planner settings, no ROS mission.
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np


def offline_study(n: int, quick: bool, first_seed: int = 1, safety: bool = False) -> list[dict]:
    from auv_mission_manager.core.offline import (DEFAULT_SCENARIO, hindsight_fields, hindsight_optimum,
                                                  load_mission_graph, run_offline_mission)
    from auv_mission_manager.mission_sim import default_graph_file

    # a generous route-planner wall-time limit: on a loaded machine the default 5 s cuts the BBO
    # short (worse routes, and the same seed no longer gives the same mission)
    sc = replace(DEFAULT_SCENARIO, graph_file=default_graph_file(), route_time_limit=60.0)
    if safety:     # offline safety stops: only collision-free paths flown, hold / retreat otherwise
        sc = replace(sc, safety_stops=True, accept_violation=0.0)
    if quick:
        sc = replace(sc, route_population=60, route_iterations=80, path_population=30, path_iterations=40)
    graph = load_mission_graph(sc)
    rows = []
    for seed in range(first_seed, first_seed + n):
        r = run_offline_mission(sc, graph=graph, seed=seed)
        s = r.summary()
        h = hindsight_optimum(graph, sc, r.measured, time_limit=2.0 if quick else 6.0)
        s.update(hindsight_fields(h, s["priority"]))
        rows.append(s)
        print(f"  mission {seed:2d}: {'ok ' if s['success'] else 'FAIL'} remaining {s['remaining_time']:7.1f} s  "
              f"priority {s['priority']:6.1f} / hindsight {h['priority']:6.1f} (bound {h['bound']:.1f})  "
              f"replans {s['replans']}  true-collision steps {s['collision_steps']}  holds {s.get('holds', 0)}  "
              f"evasions {s.get('evasions', 0)}  goals skipped {s.get('goal_skips', 0)}  on-time task skips {s.get('time_skips', 0)}  mid-leg diverts {s.get('midleg_diverts', 0)}  wall {s['wall_time']:.1f} s  "
              f"{s['reason'][:70]}", flush=True)
    return rows, graph, sc


def ros_checks(sc, graph, quick: bool, ros_missions: int = 1) -> dict:
    """``ros_missions`` missions through the ROS graph (``mission_sim.run_ros_mission``, the main
    job's own driver, seeds 1..N) + the route-service round trip; {} when the graph cannot run."""
    out: dict = {}
    try:
        from auv_mission_manager.bringup import Bringup, DomainClaim, NodeSpec, executable_path
        for pkg, exe in (("auv_route_planner", "route_planner"), ("auv_path_planner", "path_planner"),
                         ("auv_obstacle_sim", "sonar_sim"), ("auv_obstacle_sim", "vehicle_sim"),
                         ("auv_obstacle_sim", "obstacle_estimator"), ("auv_mission_manager", "mission_manager")):
            executable_path(pkg, exe)
    except Exception as exc:  # noqa: BLE001
        out["skipped"] = f"node graph not runnable: {exc}"
        return out
    import tempfile

    import rclpy
    from auv_interfaces.srv import PlanRoute
    from auv_route_planner.core.graph import write_geojson

    tmp = Path(tempfile.mkdtemp(prefix="bench_mission_"))
    gfile = sc.graph_file or str(tmp / "mission_graph.geojson")
    if not sc.graph_file:
        write_geojson(graph, gfile)
    # route-service round trip
    try:
        with DomainClaim() as dom, Bringup([NodeSpec("auv_route_planner", "route_planner",
                                                     params={"graph_file": gfile, "seed": 1})],
                                           domain_id=dom.id, log_dir=tmp / "rt_logs") as b:
            rclpy.init(domain_id=dom.id)
            try:
                node = rclpy.create_node("bench_mission_rt")
                b.wait_ready(node, services=["/plan_route"], timeout=30.0)
                cli = node.create_client(PlanRoute, "plan_route")
                cli.wait_for_service(timeout_sec=10.0)
                over = []
                n = 30 if quick else 200
                for i in range(n):
                    req = PlanRoute.Request(start_id=sc.start_id, target_id=sc.target_id, available_time=3000.0,
                                            solver="bbo", seed=i)
                    t0 = time.perf_counter()
                    fut = cli.call_async(req)
                    while not fut.done():
                        rclpy.spin_once(node, timeout_sec=0.01)
                    dt = time.perf_counter() - t0
                    resp = fut.result()
                    over.append(dt - float(resp.planning_time))
                over = np.array(over) * 1000.0
                out.update(rt_p50_ms=float(np.percentile(over, 50)), rt_p99_ms=float(np.percentile(over, 99)),
                           rt_calls=n)
                node.destroy_node()
            finally:
                rclpy.try_shutdown()
    except Exception as exc:  # noqa: BLE001
        out["rt_error"] = str(exc)
    if quick:
        return out
    # missions through the node graph, by the main job's driver (no copy of it here)
    from auv_mission_manager.core.offline import hindsight_fields
    from auv_mission_manager.mission_sim import run_ros_mission
    runs = []
    for seed in range(1, max(int(ros_missions), 1) + 1):
        try:
            with DomainClaim() as dom:
                s, log, legs = run_ros_mission(replace(sc, seed=seed), graph, gfile, tmp / f"ros_mission_{seed}",
                                               200.0, dom.id, quiet=True)
            h = ros_hindsight(graph, sc, log)
            s.update(hindsight_fields(h, s["priority"]))
            runs.append(s)
            ratio = 100.0 * s["priority"] / h["priority"] if h["priority"] > 0 else math.nan
            print(f"  ROS mission seed {seed}: {'ok ' if s['success'] else 'FAIL'} remaining "
                  f"{s['remaining_time']:.1f} s, priority {s['priority']:.1f} / hindsight {h['priority']:.1f} "
                  f"({ratio:.1f} %), replans {s['replans']}, blocked goals skipped {s.get('goal_skips', 0)}, on-time task skips {s.get('time_skips', 0)}, "
                  f"mid-leg diverts {s.get('midleg_diverts', 0)}, "
                  f"wall {s['wall_time']:.1f} s "
                  f"(1x: {_num(s.get('wall_planning'))} s plans, {_num(s.get('wall_busy'))} s busy, "
                  f"{_num(s.get('wall_task_end'))} s task ends, {_num(s.get('wall_sensing'))} s tracks/pings lag), "
                  f"{_num(s.get('between_legs'))} s between legs, ground truth "
                  f"{s['collision_samples']}/{s['truth_samples']} odom samples inside an obstacle  {s['reason'][:60]}",
                  flush=True)
            if s["collision_samples"]:      # where: the mission's report (inside-obstacle CSV, leg plots)
                from auv_mission_manager import report
                report.write_mission_report(tmp / f"ros_mission_{seed}", graph, log, s, legs)
                print(f"    inside an obstacle: {tmp / f'ros_mission_{seed}' / 'mission_inside_obstacles.csv'} "
                      f"and mission_legs.png there", flush=True)
        except Exception as exc:  # noqa: BLE001
            out.setdefault("ros_error", f"seed {seed}: {type(exc).__name__}: {exc}")
    if runs:
        rr = [r["hindsight_percent"] / 100.0 for r in runs if r.get("hindsight_percent") is not None]
        out.update(ros_priority_ratio=float(np.mean(rr)) if rr else math.nan,
                   ros_hindsight_remaining=float(np.nanmean([r["hindsight_remaining"] for r in runs])))
        out.update(ros_runs=len(runs), ros_success=sum(bool(r["success"]) for r in runs),
                   ros_wall=float(np.mean([r["wall_time"] for r in runs])),
                   ros_wall_max=float(np.max([r["wall_time"] for r in runs])),
                   ros_remaining=float(np.mean([r["remaining_time"] for r in runs])),
                   ros_reason=runs[-1]["reason"], ros_replans=float(np.mean([r["replans"] for r in runs])),
                   ros_between_legs=float(np.mean([r["between_legs"] for r in runs if r.get("between_legs") is not None]
                                                  or [math.nan])))
        split = [(r["wall_planning"], r["wall_busy"], r["wall_task_end"]) for r in runs
                 if r.get("wall_planning") is not None]
        if split:
            out.update(ros_wall_planning=float(np.mean([a for a, _, _ in split])),
                       ros_wall_busy=float(np.mean([b for _, b, _ in split])),
                       ros_wall_task_end=float(np.mean([c for _, _, c in split])))
    return out


def _num(v) -> str:
    return "?" if v is None else f"{v:.1f}"


def ros_hindsight(graph, sc, log) -> dict:
    """Hindsight optimum of a ROS mission: the edge times actually flown come from its Table 2
    log (leg rows with a measured flight: flight + the edge's task duration, the override
    semantics of ``WaypointGraph.edge_times``)."""
    from auv_mission_manager.core.offline import hindsight_optimum
    measured = {}
    for p in log.paths:
        if p.midleg or not math.isfinite(float(p.flight_time)) or int(p.start) == int(p.end):
            continue
        if graph.has_edge(int(p.edge_id)):
            measured[int(p.edge_id)] = float(p.flight_time) + float(graph.duration[graph.edge_index(int(p.edge_id))])
    return hindsight_optimum(graph, sc, measured, time_limit=6.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mission manager benchmark")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--missions", type=int, default=None)
    ap.add_argument("--no-ros", action="store_true")
    ap.add_argument("--first-seed", type=int, default=1, help="offline study seeds first..first+N-1")
    ap.add_argument("--safety", action="store_true",
                    help="offline safety stops (safety_stops=True, accept_violation=0)")
    ap.add_argument("--ros-missions", type=int, default=1,
                    help="missions through the ROS graph (seeds 1..N, ~75 s wall each at 200x)")
    a = ap.parse_args(argv)
    n = a.missions if a.missions is not None else (3 if a.quick else 10)   # 0 = ROS missions only
    t0 = time.perf_counter()
    print(f"bench_mission: offline study, {n} missions{' (quick settings)' if a.quick else ''}", flush=True)
    rows, graph, sc = offline_study(n, a.quick, a.first_seed, a.safety)
    if not rows:                      # --missions 0: the ROS missions only
        res = {} if a.no_ros else ros_checks(sc, graph, a.quick, a.ros_missions)
        for k, v in res.items():
            print(f"  {k}: {v}")
        print(f"\nbench_mission: {time.perf_counter() - t0:.0f} s")
        return 0
    ok = [r for r in rows if r["success"] and r["remaining_time"] >= 0]
    rem = np.array([r["remaining_time"] for r in rows])
    ratios = np.array([math.nan if r["hindsight_percent"] is None else r["hindsight_percent"] / 100.0 for r in rows])
    bound_ratios = np.array([r["priority"] / r["hindsight_bound"] if r["hindsight_bound"] and math.isfinite(r["hindsight_bound"]) and r["hindsight_bound"] > 0 else math.nan for r in rows])
    res = {} if a.no_ros else ros_checks(sc, graph, a.quick, a.ros_missions)
    print()
    print(f"{'figure':<58} {'measured':>14} {'target / baseline':>26}")
    print("-" * 100)
    print(f"{'missions at the destination within budget':<58} {100.0 * len(ok) / len(rows):13.0f}% {'100 %':>26}")
    print(f"{'mean remaining time [s]':<58} {rem.mean():14.1f} {'<= 108 s (paper 52.1 s)':>26}")
    print(f"{'mean remaining time / budget':<58} {100 * rem.mean() / sc.budget:13.2f}% {'<= 1 % (paper 0.48 %)':>26}")
    print(f"{'mean time the hindsight route leaves [s]':<58} "
          f"{np.nanmean([r['hindsight_remaining'] for r in rows]):14.1f} {'':>26}")
    print(f"{'mean priority / hindsight best (exact incumbent or BBO)':<58} {100 * np.nanmean(ratios):13.1f}% {'>= 90 %':>26}")
    print(f"{'min  priority / hindsight best':<58} {100 * np.nanmin(ratios):13.1f}% {'':>26}")
    if np.isfinite(bound_ratios).any():
        print(f"{'mean priority / MILP proven bound (worst case)':<58} {100 * np.nanmean(bound_ratios):13.1f}% {'':>26}")
    print(f"{'mean replans per mission':<58} {np.mean([r['replans'] for r in rows]):14.1f} {'paper: 2 (3 route calls)':>26}")
    print(f"{'mean planning CPU per mission [s] (route + path)':<58} "
          f"{np.mean([r['cpu_route'] + r['cpu_path'] for r in rows]):14.2f} {'paper ~380 s':>26}")
    print(f"{'missions with a true collision (ground truth)':<58} {sum(r['collision_steps'] > 0 for r in rows):14d} {'0':>26}")
    print(f"{'  true-collision steps, all missions':<58} {sum(r['collision_steps'] for r in rows):14d} {'0':>26}")
    print(f"{'mean mid-leg holds (safety stops) / hold-guard evasions':<58} "
          f"{format(np.mean([r.get('holds', 0) for r in rows]), '.1f') + ' / ' + format(np.mean([r.get('evasions', 0) for r in rows]), '.1f'):>14}")
    print(f"{'CPU of the study [s] (process_time) / load average':<58} "
          f"{format(time.process_time(), '.0f') + ' / ' + format(__import__('os').getloadavg()[0], '.1f'):>14}")
    if "skipped" in res:
        print(f"{'ROS checks':<58} {'skipped':>14}   {res['skipped'][:60]}")
    else:
        if "rt_p99_ms" in res:
            print(f"{'plan_route round trip minus planning, p50 [ms]':<58} {res['rt_p50_ms']:14.2f} {'':>26}")
            print(f"{'plan_route round trip minus planning, p99 [ms]':<58} {res['rt_p99_ms']:14.2f} {'<= 10 ms':>26}")
        elif "rt_error" in res:
            print(f"{'plan_route round trip':<58} {'error':>14}   {res['rt_error'][:60]}")
        if "ros_wall" in res:
            print(f"{'ROS graph missions run / at the destination':<58} {str(res['ros_runs']) + ' / ' + str(res['ros_success']):>14}")
            print(f"{'one mission through the ROS graph, mean wall [s]':<58} {res['ros_wall']:14.1f} {'<= 90 s':>26}")
            print(f"{'  max wall [s] / mean remaining [s]':<58} {format(res['ros_wall_max'], '.1f') + ' / ' + format(res['ros_remaining'], '.1f'):>14}")
            if "ros_wall_planning" in res:
                print(f"{'  of it at 1x [s]: waiting for plans / planner busy':<58} "
                      f"{format(res['ros_wall_planning'], '.1f') + ' / ' + format(res['ros_wall_busy'], '.1f'):>14}")
                print(f"{'  of it at 1x [s]: after a task end, manager not yet on':<58} {res['ros_wall_task_end']:14.1f}")
            print(f"{'  mission time between the legs, mean [s]':<58} {res['ros_between_legs']:14.1f} {'offline: 0':>26}")
            print(f"{'  ROS mean priority / hindsight best':<58} {100 * res['ros_priority_ratio']:13.1f}% {'>= 90 %':>26}")
            print(f"{'  ROS mean time the hindsight route leaves [s]':<58} {res['ros_hindsight_remaining']:14.1f}")
        if "ros_error" in res:
            print(f"{'one mission through the ROS graph':<58} {'error':>14}   {res['ros_error'][:60]}")
    print()
    print("per mission:")
    from auv_mission_manager.report import study_table
    print(study_table(rows))
    print(f"\nbench_mission: {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
