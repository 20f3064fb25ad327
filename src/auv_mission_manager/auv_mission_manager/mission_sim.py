"""The main job ``mission_sim``: a simulated mission on the embedded default scenario.

ROS mode (default): starts route_planner, path_planner, sonar_sim, vehicle_sim,
obstacle_estimator and mission_manager as processes (``bringup.Bringup``), sends the
``execute_mission`` goal with an rclpy action client, shows progress, prints the Table 2 log and a
summary, writes a report folder, exits 0 on success.

``--offline``: the same missions through ``core.offline`` (the same state machine, the planner
and simulator cores in one process, no ROS). ``--missions N`` runs the paper's study (Fig. 13,
Fig. 14, summary table) with seeds seed .. seed+N-1.

Exit codes: 0 every mission succeeded, 1 a mission failed, 2 bad arguments / scenario,
3 the node graph did not come up or a node died.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

from auv_path_planner.core.planner import PathPlannerConfig

from .core.log import MissionLog, route_text
from .core.offline import (DEFAULT_SCENARIO, TRAIL_PERIOD, MissionScenario, hindsight_fields, hindsight_optimum,
                           load_mission_graph, run_offline_mission)
from . import report
from .mission_goal import progress_printer


#: [m] the path planner's depth floor in both modes (the offline planner's default, passed to the
#: path_planner node); a graph with a waypoint below it is refused
DEPTH_FLOOR = PathPlannerConfig().depth_floor


def default_graph_file() -> str:
    """The route planner's installed mission graph, or "" when it is not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        p = Path(get_package_share_directory("auv_route_planner")) / "config" / "mission_graph.geojson"
        return str(p) if p.is_file() else ""
    except Exception:  # noqa: BLE001
        return ""


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="mission_sim", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", help="mission scenario JSON (any of the fields --print-scenario shows; a relative "
                                       "graph_file is relative to this file); default: the paper's 6C")
    ap.add_argument("--print-scenario", action="store_true",
                    help="print the scenario (default or --scenario, with --seed) as JSON, every field (but "
                         "graph_nodes, graph_edges, graph_seed, unused with a graph_file), and exit")
    ap.add_argument("--seed", type=int, default=None, help="mission seed (default: the scenario's)")
    ap.add_argument("--time-scale", type=float, default=200.0, help="simulated seconds per wall second (ROS mode; default 200)")
    ap.add_argument("--missions", type=int, default=1, help="number of missions (seeds seed..seed+N-1; default 1)")
    ap.add_argument("--offline", action="store_true", help="run without ROS through core/offline.py")
    ap.add_argument("--report-dir", default="reports/mission", help="report folder (default reports/mission)")
    ap.add_argument("--hindsight", action="store_true", help="offline: also compute the hindsight optimum")
    ap.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID, 0..101 (default: a free one)")
    ap.add_argument("--require-collision-free", action="store_true",
                    help="exit 1 also when a mission reached the destination but its ground truth put the vehicle "
                         "inside an obstacle (odom samples in ROS mode, simulation steps offline); default: exit 0 "
                         "for every mission at the destination within the budget, collisions said in the summary")
    ap.add_argument("--quiet", action="store_true", help="less output: no progress lines, no Table 2 on the console (it is in the report folder)")
    a = ap.parse_args(argv)
    if a.missions < 1:
        ap.error("--missions must be >= 1")
    if not (math.isfinite(a.time_scale) and a.time_scale > 0):
        ap.error("--time-scale must be > 0")
    if a.seed is not None and a.seed < 0:
        ap.error("--seed must be >= 0")
    if a.domain_id is not None and not 0 <= a.domain_id <= 101:
        # Bringup refuses higher ids (on Linux they reach the ephemeral ports)
        ap.error("--domain-id must be in 0..101")
    return a


#: scenario fields of the generated graph, used only when ``graph_file`` is empty
GENERATED_GRAPH_FIELDS = ("graph_nodes", "graph_edges", "graph_seed")


def load_scenario(a: argparse.Namespace) -> MissionScenario:
    sc = MissionScenario.from_file(a.scenario) if a.scenario else DEFAULT_SCENARIO
    if a.seed is not None:
        sc = replace(sc, seed=int(a.seed))
    if not sc.graph_file:
        sc = replace(sc, graph_file=default_graph_file())
    return sc


def print_summary(summary: dict, log: MissionLog, tables: bool = True) -> None:
    """The Table 2 log (unless ``tables`` is False: ``--quiet``; it is in the report folder) and
    the summary lines."""
    if tables:
        print(log.format_tables())
        print()
    print("Summary")
    inside = inside_count(summary)
    print(f"  success          : {summary['success']} ({summary['reason']})"
          + ("; NOT collision free: see ground truth below" if inside else ""))
    print(f"  final route      : {route_text(summary['final_route'], summary.get('cut_short') or ())}")
    hind, pct = summary.get("hindsight_priority"), summary.get("hindsight_percent")
    print(f"  tasks / priority : {summary['n_tasks']} / {summary['priority']:.1f}"
          + (f" ({pct:.1f} % of the hindsight optimum {hind:.1f}: the best "
             f"route on the edge times flown, exact MILP or BBO)" if pct is not None else ""))
    print(f"  mission time     : {summary['elapsed_time']:.1f} s of {summary['budget']:.1f} s "
          f"(remaining {summary['remaining_time']:.1f} s)")
    print(f"  calls            : {summary['route_calls']} route, {summary['path_calls']} path, "
          f"{summary['replans']} replans")
    if summary.get("goal_skips"):
        print(f"  blocked goals    : {summary['goal_skips']} task(s) skipped, the leg goal covered by an obstacle "
              f"(skip_blocked_goals)")
    if summary.get("time_skips"):
        print(f"  on-time skips    : {summary['time_skips']} task(s) skipped on arrival, the way home would not have "
              f"fitted after them (Table 2 B notes)")
    if summary.get("midleg_diverts"):
        print(f"  mid-leg diverts  : {summary['midleg_diverts']} leg(s) ended on the way to go directly home "
              f"(midleg_divert)")
    if summary.get("returns"):
        print("  return           : flown back to the destination after a hold-guard retreat during its task")
    print(f"  planning time    : route {summary['cpu_route']:.2f} s, path {summary['cpu_path']:.2f} s "
          f"(as the planners report it); wall {summary['wall_time']:.1f} s")
    if summary.get("wall_planning") is not None:     # ROS mode: vehicle_sim's clock at 1x
        print(f"  wall at 1x       : {summary['wall_planning']:.1f} s waiting for a plan, "
              f"{summary['wall_busy']:.1f} s while path_planner/busy (mid-leg replans), "
              f"{summary.get('wall_task_end') or 0.0:.1f} s from a task's end until the manager moved on, "
              f"{summary.get('wall_sensing') or 0.0:.1f} s while the obstacle tracks or the sonar pings lagged the clock")
    if summary.get("between_legs") is not None:
        print(f"  between legs     : {summary['between_legs']:.1f} s of mission time outside the legs' flights "
              f"and tasks (waits for plans, reactions)")
    if math.isfinite(summary.get("end_reserve", math.nan)):
        print(f"  end game         : at route call {summary['end_call']}, {summary['end_reserve']:.1f} s withheld "
              f"(planning reserve) + {summary['end_unused']:.1f} s the route left unused (no further task "
              f"fitted); the legs after it took {summary['end_overrun']:.1f} s more than planned")
    mc = summary.get("min_true_clearance")
    mc = "none in range" if mc is None else f"{mc:.1f} m"
    where = (" (where: mission_inside_obstacles.csv and the red x on mission_legs.png of the report)"
             if inside_count(summary) else "")
    if "collision_samples" in summary and not summary.get("truth_samples"):
        print("  ground truth     : no obstacle on sonar/ground_truth while the mission ran (none placed): "
              "no odom sample to check")
    elif "collision_samples" in summary:     # ROS mode: odom samples against sonar/ground_truth
        print(f"  ground truth     : {summary['collision_samples']} of {summary['truth_samples']} odom samples "
              f"inside an obstacle, min clearance {mc}" + where)
    elif "collision_steps" in summary:     # offline: every simulation step
        print(f"  ground truth     : {summary['collision_steps']} steps inside an obstacle, min clearance {mc}" + where)


def inside_count(summary: dict) -> int:
    """Ground truth inside an obstacle: odom samples (ROS mode) or simulation steps (offline); 0
    when the summary has neither."""
    return int(report.collision_count(summary, missing=0))


def mission_ok(s: dict, a: argparse.Namespace) -> bool:
    """A mission counts for the exit code: at the destination within the budget, and with
    ``--require-collision-free`` nothing of its ground truth inside an obstacle."""
    return bool(s["success"]) and not (a.require_collision_free and inside_count(s) > 0)


# ------------------------------------------------------------------------------ offline
def run_offline(a: argparse.Namespace, sc: MissionScenario, graph) -> int:
    out = Path(a.report_dir)
    rows, logs, ok = [], [], True
    for i in range(a.missions):
        seed = sc.seed + i
        res = run_offline_mission(sc, graph=graph, seed=seed)
        s = res.summary()
        if a.hindsight:
            s.update(hindsight_fields(hindsight_optimum(graph, sc, res.measured), s["priority"]))
        rows.append(s)
        logs.append(res.log)
        ok &= mission_ok(s, a)
        sub = out if a.missions == 1 else out / f"mission_{i + 1:02d}"
        report.write_mission_report(sub, graph, res.log, s, res.legs, res.route_histories, res.path_histories)
        if a.missions == 1 or not a.quiet:
            print(f"--- mission {i + 1}/{a.missions} (seed {seed}) ---")
            print_summary(s, res.log, tables=not a.quiet) if a.missions == 1 else print(
                f"  {'ok' if s['success'] else 'FAILED'}: {s['reason']}; priority {s['priority']:.1f}, "
                f"remaining {s['remaining_time']:.1f} s, replans {s['replans']}, wall {s['wall_time']:.1f} s")
    if a.missions > 1:
        report.write_study_report(out, rows, logs, graph)
        print(report.study_table(rows))
    print(f"report: {out.resolve()}")
    return 0 if ok else 1


# ------------------------------------------------------------------------------ ROS
def mission_node_specs(scenario: MissionScenario, graph_file: str, report_dir: str | Path, time_scale: float,
                       seed: int, start_pos, overrides: dict[str, dict] | None = None) -> list:
    """The node graph the main job starts, as ``bringup.NodeSpec`` objects (public: the system
    tests start exactly this graph with their own parameters).

    Args:
        scenario: the mission scenario (speed, obstacle placement, sonar range and field of view,
            and its MISSION_PARAMETERS: the mission core runs with the offline configuration).
        graph_file: GeoJSON mission graph handed to route_planner and mission_manager.
        report_dir: mission_manager's ``report_dir`` (Table 2 log JSON + CSV).
        time_scale: vehicle_sim's clock factor [sim s / wall s].
        seed: seed of the planners and the sonar simulator.
        start_pos: (x, y, z) [m] initial vehicle position (the start waypoint).
        overrides: {executable name: {parameter: value}} merged over the defaults, e.g.
            ``{"mission_manager": {"divert_margin": 100.0}}``. An unknown executable name raises
            ``ValueError``.

    Returns:
        ``[vehicle_sim, route_planner, path_planner, sonar_sim, obstacle_estimator,
        mission_manager]`` with their installed parameter files (when installed).
    """
    from .bringup import NodeSpec, installed_config

    def cfg(pkg, name):
        try:
            return str(installed_config(pkg, f"{name}.yaml"))
        except FileNotFoundError:
            return None
    sc = scenario
    lo, hi = (int(v) for v in sc.obstacles_per_leg)
    # the scenario's obstacle placement and sonar, as the offline mission has them
    # (World.add_random_leg: leg probability, count range, one kind per leg)
    placement = {"obstacles_per_leg": lo, "obstacles_per_leg_max": hi,
                 "leg_probability": float(sc.obstacle_leg_probability),
                 "scenario_kind": ",".join(sc.obstacle_kinds) if sc.obstacle_kinds else "moving",
                 "max_range": float(sc.sonar_max_range),
                 "horizontal_fov": math.radians(float(sc.sonar_fov_deg))}
    if not sc.obstacle_kinds:
        placement["obstacles_per_leg"] = placement["obstacles_per_leg_max"] = 0
    base = [
        ("auv_obstacle_sim", "vehicle_sim",
         {"initial_position": [float(v) for v in start_pos], "time_scale": float(time_scale),
          "speed": float(sc.speed)}),
        ("auv_route_planner", "route_planner",
         {"graph_file": graph_file, "seed": int(seed), "speed": float(sc.speed),
          "population": int(sc.route_population), "iterations": int(sc.route_iterations),
          "stall_iterations": int(sc.route_stall_iterations), "solver": sc.route_solver,
          "time_limit": float(sc.route_time_limit), "use_sim_time": True}),
        ("auv_path_planner", "path_planner",
         {"seed": int(seed), "speed": float(sc.speed), "depth_floor": DEPTH_FLOOR, "max_track_sigma": float(sc.max_track_sigma),
          "population": int(sc.path_population), "iterations": int(sc.path_iterations),
          "replan_rate": 1.0 / float(sc.replan_check_interval),     # the offline driver's check period
          "replan_horizon": float(sc.midleg_horizon), "replan_min_interval": float(sc.midleg_min_interval),
          "replan_max_interval": float(sc.midleg_max_interval),
          "hold_guard": bool(sc.hold_guard), "evade_horizon": float(sc.evade_horizon),
          "evade_margin": float(sc.evade_margin), "hold_short_wait": float(sc.hold_short_wait),
          "use_sim_time": True}),
        ("auv_obstacle_sim", "sonar_sim",
         {"seed": int(seed), **placement, "vehicle_speed": float(sc.speed), "use_sim_time": True}),
        ("auv_obstacle_sim", "obstacle_estimator", {"use_sim_time": True}),
        ("auv_mission_manager", "mission_manager",
         {"graph_file": graph_file, "report_dir": str(report_dir), **sc.mission_parameters(),
          "arrival_radius": float(sc.arrival_radius), "use_sim_time": True}),
    ]
    overrides = dict(overrides or {})
    unknown = set(overrides) - {exe for _, exe, _ in base}
    if unknown:
        raise ValueError(f"mission_node_specs: unknown executable(s) in overrides: {sorted(unknown)}")
    return [NodeSpec(pkg, exe, cfg(pkg, exe), {**params, **dict(overrides.get(exe, {}))})
            for pkg, exe, params in base]


def legs_from_local_paths(paths: list[tuple[float, list]], graph, obstacles: list[dict],
                          node_tolerance: float = 50.0, margin_fraction: float = 0.1,
                          min_margin: float = 100.0,
                          track: list[tuple[float, list, bool]] | None = None) -> list[dict]:
    """The per-leg panels of ``report.plot_legs`` from the ``local_path`` messages of a ROS run.

    ``paths``: (stamp [s], points [[x, y, z], ...] NED [m]) in arrival order. A path whose last
    point is nearest the same waypoint as the current leg's end, and whose first point is not
    within ``node_tolerance`` [m] of another waypoint (or is at the leg's start), is a mid-leg
    replan of that leg (one more entry of its ``plans``); any other path opens a new leg titled by its start and end waypoint
    ids (nearest graph nodes of its first / last point) with the edge between them (0 if none).
    Each leg gets only the ``obstacles`` (``{"position", "radius"}``, optionally ``"trail"``:
    ``[[t, x, y, z], ...]`` the true centre over the mission) whose circle meets the leg's
    bounding box grown by ``max(min_margin, margin_fraction * span)`` [m] (an obstacle with a
    trail: at a sample of the leg's time, from its first path to the next leg's; the leg's copy
    keeps those samples) and that box as ``"bbox"`` = (x_min, x_max, y_min, y_max), so a panel
    shows its leg, not the whole field. ``track``: (stamp [s], position [x, y, z], inside an
    obstacle) of the odometry received; each sample goes to the leg whose first path came last at
    or before its stamp (``"track"``, the flown line, its stamps ``"track_t"``, and ``"inside"``,
    the positions that were inside a true obstacle).
    """
    import bisect

    import numpy as np

    pos = np.asarray(graph.positions, dtype=float)
    ids = [int(v) for v in graph.node_ids]

    def nearest(p) -> tuple[int, float]:
        d = np.linalg.norm(pos - np.asarray(p, dtype=float)[None, :], axis=1)
        k = int(np.argmin(d))
        return ids[k], float(d[k])

    legs: list[dict] = []
    for t, pts in paths:
        if len(pts) < 2:
            continue
        end, _ = nearest(pts[-1])
        start, d0 = nearest(pts[0])
        if legs and legs[-1]["end"] == end and (d0 > node_tolerance or start in (end, legs[-1]["start"])):
            legs[-1]["plans"].append(pts)
            continue
        between = graph.edges_between(start, end) if start != end else []
        edge_id = int(graph.edge_ids[between[0]]) if len(between) else 0
        legs.append({"start": start, "end": end, "edge_id": edge_id, "plans": [pts], "track": [],
                     "track_t": [], "inside": [], "obstacles": [], "t": float(t)})
    starts = [lg["t"] for lg in legs]
    for t, p, inside in track or ():
        k = bisect.bisect_right(starts, float(t)) - 1
        if k >= 0:
            legs[k]["track"].append(list(p))
            legs[k]["track_t"].append(float(t))
            if inside:
                legs[k]["inside"].append(list(p))
    trail_t = {id(ob): [s[0] for s in ob["trail"]] for ob in obstacles if "trail" in ob}
    for k, lg in enumerate(legs):
        xy = np.concatenate([np.asarray(p, dtype=float)[:, :2] for p in lg["plans"]])
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        m = max(min_margin, margin_fraction * float(np.max(hi - lo)))
        lo, hi = lo - m, hi + m
        lg["bbox"] = (float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))
        t_end = starts[k + 1] if k + 1 < len(legs) else math.inf
        keep = []
        for ob in obstacles:
            r = float(ob.get("radius", 0.0))
            if "trail" in ob:      # (samples in time order: the leg's are one slice)
                times = trail_t[id(ob)]
                trail = ob["trail"][bisect.bisect_left(times, lg["t"]):bisect.bisect_left(times, t_end)]
                c = np.asarray(trail, dtype=float).reshape(-1, 4)[:, 1:3]
                if len(c) and np.min(np.linalg.norm(c - np.clip(c, lo, hi), axis=1)) <= r:
                    keep.append({**ob, "position": list(trail[-1][1:]), "trail": trail})
                continue
            c = np.asarray(ob.get("position", [0.0, 0.0, 0.0]), dtype=float)[:2]
            if np.linalg.norm(c - np.clip(c, lo, hi)) <= r:
                keep.append(ob)
        lg["obstacles"] = keep
    return legs


def ground_truth_clearance(position, obstacles, t: float) -> float:
    """Smallest true clearance [m] of the vehicle at ``position`` (NED [m]) at time ``t`` [s]:
    ``obstacles`` as (stamp, centre, velocity, radius) from ``sonar/ground_truth``, each centre
    moved on at its velocity from its stamp to ``t``; negative = inside an obstacle; inf if none."""
    import numpy as np

    if not obstacles:
        return math.inf
    stamp = np.array([o[0] for o in obstacles], dtype=float)
    c = np.array([o[1] for o in obstacles], dtype=float) + \
        np.array([o[2] for o in obstacles], dtype=float) * (t - stamp)[:, None]
    r = np.array([o[3] for o in obstacles], dtype=float)
    return float(np.min(np.linalg.norm(c - np.asarray(position, dtype=float)[None, :], axis=1) - r))


def run_ros_mission(sc: MissionScenario, graph, graph_file: str, out: Path, time_scale: float,
                    domain_id: int, quiet: bool = False,
                    overrides: dict[str, dict] | None = None) -> tuple[dict, MissionLog, list[dict]]:
    """One mission through the node graph (:func:`mission_node_specs`, ``overrides`` per
    executable). Returns (summary, Table 2 log, legs for the plots)."""
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import Odometry
    from nav_msgs.msg import Path as PathMsg
    from rclpy.action import ActionClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message

    from auv_interfaces.action import ExecuteMission
    from auv_interfaces.msg import ObstacleTracks

    from .bringup import Bringup, wait_manager_sees, wait_sensing
    from .conversions import result_info, time_to_sec
    from .core.state_machine import COUNTERS

    out.mkdir(parents=True, exist_ok=True)
    mm_dir = out / "mission_manager"
    # the manager never overwrites a report: this run's is the one that was not there before (a
    # mission flown by hand with logs/start_nodes.sh leaves its report here too, and keeps it)
    before = set(mm_dir.glob("mission_*.json"))

    def new_reports() -> list:
        return sorted(set(mm_dir.glob("mission_*.json")) - before)
    start_pos = graph.positions[graph.node_index(sc.start_id)]
    specs = mission_node_specs(sc, graph_file, mm_dir, time_scale, sc.seed, start_pos, overrides)
    wall0 = time.monotonic()
    paths: list[tuple[float, list]] = []   # (stamp, points) of every local_path, for the leg plots
    truth: dict[int, dict] = {}        # obstacle id -> radius and trail (for the leg plots)
    now_truth: list[tuple] = []        # the last ground-truth message: (stamp, centre, velocity, radius)
    truth_raw: list[bytes | None] = [None]   # the last ground-truth message, serialized, not decoded yet
    clear = {"active": False, "samples": 0, "collisions": 0, "min": math.inf}
    flown: list[tuple[float, list, bool]] = []   # odometry for the leg plots (every 5th sample)
    slow: dict[str, float] = {}        # vehicle_sim's wall seconds at idle_time_scale, by cause
    rclpy.init(domain_id=domain_id)
    try:
        with Bringup(specs, domain_id=domain_id, log_dir=out / "logs") as b:
            node = rclpy.create_node("mission_sim")
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)

            def on_path(msg):
                pts = [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses]
                if len(pts) > 1:
                    paths.append((time_to_sec(msg.header.stamp), pts))

            def on_truth(data: bytes):
                truth_raw[0] = data

            def decode_truth():
                """The last ground-truth message, decoded once, when an odometry sample needs it:
                sonar_sim sends one of all its obstacles every clock tick with pings (up to 100 a
                wall second at 200x), and a message of 90 tracks took this machine 2.5 ms of CPU
                to decode, against 1 ms to take it raw."""
                data, truth_raw[0] = truth_raw[0], None
                if data is None:
                    return
                msg = deserialize_message(data, ObstacleTracks)
                t = time_to_sec(msg.header.stamp)
                now_truth.clear()
                for tr in msg.tracks:
                    ob = truth.setdefault(int(tr.track_id), {"radius": float(tr.radius), "trail": []})
                    if not ob["trail"] or t - ob["trail"][-1][0] >= TRAIL_PERIOD:
                        ob["trail"].append([t, tr.position.x, tr.position.y, tr.position.z])
                    now_truth.append((t, [tr.position.x, tr.position.y, tr.position.z],
                                      [tr.velocity.x, tr.velocity.y, tr.velocity.z], float(tr.radius)))

            def on_odom(msg):
                decode_truth()
                if not clear["active"] or not now_truth:
                    return
                t = time_to_sec(msg.header.stamp)
                p = msg.pose.pose.position
                c = ground_truth_clearance(np.array([p.x, p.y, p.z]), now_truth, t)
                clear["samples"] += 1
                clear["min"] = min(clear["min"], c)
                clear["collisions"] += c < 0.0
                if c < 0.0 or clear["samples"] % 5 == 0:
                    flown.append((t, [p.x, p.y, p.z], c < 0.0))
            def on_diag(msg):
                for st in msg.status:
                    if st.name == "vehicle_sim":
                        kv = {v.key: v.value for v in st.values}
                        try:
                            slow.update(planning=float(kv["slow_wall_planning"]), busy=float(kv["slow_wall_busy"]),
                                        task_end=float(kv["slow_wall_task_end"]),
                                        sensing=float(kv.get("slow_wall_sensing", 0.0)),
                                        ended=kv.get("mission_ended") == "True")
                        except (KeyError, ValueError):
                            pass
            node.create_subscription(PathMsg, "local_path", on_path, latched)
            node.create_subscription(DiagnosticArray, "diagnostics", on_diag, QoSProfile(depth=10))
            node.create_subscription(ObstacleTracks, "sonar/ground_truth", on_truth, QoSProfile(depth=10), raw=True)
            node.create_subscription(Odometry, "odom", on_odom, QoSProfile(depth=50))
            b.wait_ready(node, services=["/plan_route", "/plan_path"], topics=["/clock", "/odom"],
                         actions=["/execute_mission"], timeout=60.0)
            client = ActionClient(node, ExecuteMission, "execute_mission")
            if not client.wait_for_server(timeout_sec=20.0):
                raise RuntimeError("execute_mission action server not available")
            wait_manager_sees(node, 20.0, b.check_alive)
            wait_sensing(node, 30.0, b.check_alive)
            goal = ExecuteMission.Goal(start_id=sc.start_id, target_id=sc.target_id, budget=float(sc.budget))
            send = client.send_goal_async(goal, feedback_callback=progress_printer(0.0 if quiet else 2.0, wall0))
            deadline = time.monotonic() + 60.0 + 3.0 * sc.budget / time_scale
            while not send.done():
                rclpy.spin_once(node, timeout_sec=0.1)
                b.check_alive()
                if time.monotonic() > deadline:
                    raise TimeoutError("goal not answered")
            gh = send.result()
            if not gh.accepted:
                raise RuntimeError("mission goal rejected by mission_manager")
            clear["active"] = True
            res_f = gh.get_result_async()
            while not res_f.done():
                rclpy.spin_once(node, timeout_sec=0.1)
                b.check_alive()
                if time.monotonic() > deadline:
                    gh.cancel_goal_async()
                    raise TimeoutError(f"mission not finished after {deadline - wall0:.0f} s wall")
            r = res_f.result().result
            clear["active"] = False
            # let the manager write its report (and vehicle_sim send its final wall split)
            t_end = time.monotonic() + 5.0
            while time.monotonic() < t_end and not (new_reports() and slow.get("ended")):
                rclpy.spin_once(node, timeout_sec=0.1)
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    wall = time.monotonic() - wall0
    files = new_reports()
    log = MissionLog.from_json(files[-1]) if files else MissionLog()
    legs = legs_from_local_paths(paths, graph, list(truth.values()), track=flown)
    summary = {
        **result_info(r).summary(), **{name: int(log.meta.get(name, 0)) for name in COUNTERS},
        "cpu_route": float(sum(x.cpu_time for x in log.routes)),
        "cpu_path": float(sum(x.cpu_time for x in log.paths)), "wall_time": wall,
        "seed": sc.seed, "budget": sc.budget, "time_scale": time_scale, "mode": "ros",
        "truth_samples": clear["samples"], "collision_samples": clear["collisions"],
        "min_true_clearance": clear["min"] if math.isfinite(clear["min"]) else None,
        "wall_planning": slow.get("planning"), "wall_busy": slow.get("busy"), "wall_task_end": slow.get("task_end"),
        "wall_sensing": slow.get("sensing"),
        # None without the manager's report (not written within 5 s): no legs to subtract
        "between_legs": log.between_legs(float(r.elapsed_time)) if files else None,
        **log.end_game(float(r.elapsed_time) + float(r.remaining_time), float(r.remaining_time)),
    }
    return summary, log, legs


#: scenario fields only the offline driver reads (the node graph has no counterpart for them)
OFFLINE_ONLY = ("dt", "safety_stops", "midleg_hold_lead")


def offline_only_changes(sc: MissionScenario) -> list[str]:
    """The :data:`OFFLINE_ONLY` fields ``sc`` sets to other than the default (no effect in ROS mode)."""
    return [n for n in OFFLINE_ONLY if getattr(sc, n) != getattr(DEFAULT_SCENARIO, n)]


def run_ros(a: argparse.Namespace, sc: MissionScenario, graph) -> int:
    from .bringup import DomainClaim, NodeDied, NotReady
    from auv_route_planner.core.graph import write_geojson

    ignored = offline_only_changes(sc)
    if ignored:
        print(f"mission_sim: note: scenario field(s) {', '.join(ignored)} apply to --offline only; "
              f"the node graph runs without them", file=sys.stderr)
    out = Path(a.report_dir)
    out.mkdir(parents=True, exist_ok=True)
    graph_file = sc.graph_file
    if not graph_file:                       # generated graph: hand the same file to the nodes
        graph_file = str((out / "mission_graph.geojson").resolve())
        write_geojson(graph, graph_file)
    rows, logs, ok = [], [], True
    for i in range(a.missions):
        msc = replace(sc, seed=sc.seed + i)
        sub = out if a.missions == 1 else out / f"mission_{i + 1:02d}"
        print(f"--- mission {i + 1}/{a.missions} (seed {msc.seed}, time scale {a.time_scale:g}x) ---", flush=True)
        try:
            # --domain-id: that id claimed as the tests and other runs claim theirs (a run on an id
            # a test holds met the test's nodes)
            with (DomainClaim(a.domain_id, a.domain_id) if a.domain_id is not None else DomainClaim()) as dom:
                s, log, legs = run_ros_mission(msc, graph, graph_file, sub.resolve(), a.time_scale, dom.id, a.quiet)
        except (NodeDied, NotReady, TimeoutError, RuntimeError, FileNotFoundError) as exc:
            print(f"mission_sim: the node graph failed in mission {i + 1}: {exc}", file=sys.stderr)
            if rows:        # the missions flown before it keep their study table
                report.write_study_report(out, rows, logs, graph)
                print(report.study_table(rows))
                print(f"mission_sim: the study stopped after {len(rows)} of {a.missions} missions; report: "
                      f"{out.resolve()}", file=sys.stderr)
            return 3
        rows.append(s)
        logs.append(log)
        ok &= mission_ok(s, a)
        report.write_mission_report(sub, graph, log, s, legs, log.meta.get("route_convergence", []),
                                    [{"best_cost": h} for h in log.meta.get("path_convergence", [])])
        print_summary(s, log, tables=not a.quiet)
    if a.missions > 1:
        report.write_study_report(out, rows, logs, graph)
        print(report.study_table(rows))
    print(f"report: {out.resolve()}")
    script = sub / "logs" / "start_nodes.sh"               # the last mission's graph
    if script.is_file():
        print(f"the node graph by hand: {script.resolve()} (then mission_goal; docs/integration.md 4.2)")
    return 0 if ok else 1


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        sc = load_scenario(a)
        if a.print_scenario:            # a start for a scenario file of one's own
            d = sc.to_dict()
            if sc.graph_file:           # the generated graph's fields: unused with a graph file
                for name in GENERATED_GRAPH_FIELDS:
                    d.pop(name)
            print(json.dumps(d, indent=2))
            return 0
        where = f"scenario {a.scenario}" if a.scenario else "the default scenario"
        try:
            graph = load_mission_graph(sc)      # a bad graph file is a bad scenario: exit 2
        except (ValueError, OSError) as exc:
            raise ValueError(f"graph_file of {where}: {exc}") from None
        for name in ("start_id", "target_id"):
            if int(getattr(sc, name)) not in graph.node_ids:
                raise ValueError(f"{where}: {name} {getattr(sc, name)} is not a waypoint of its graph "
                                 f"{sc.graph_file or '(generated)'} ({len(graph.node_ids)} waypoints)")
        deep = [(int(i), float(z)) for i, z in zip(graph.node_ids, graph.positions[:, 2])
                if not 0.0 <= z <= DEPTH_FLOOR]
        if deep:    # any waypoint (a route may pass it): every leg to it would be refused, and the
            #         mission end on a misleading reason
            raise ValueError(f"waypoint {deep[0][0]} at depth {deep[0][1]:g} m is outside the path planner's "
                             f"[0, depth_floor={DEPTH_FLOOR:g}] m, no leg could reach it ({len(deep)} such "
                             f"waypoint(s))")
        Path(a.report_dir).mkdir(parents=True, exist_ok=True)
        lock = report_dir_lock(Path(a.report_dir))
    except (ValueError, OSError) as exc:         # GraphError / ScenarioError are ValueErrors
        print(f"mission_sim: {exc}", file=sys.stderr)
        return 2
    try:
        return run_offline(a, sc, graph) if a.offline else run_ros(a, sc, graph)
    finally:
        os.close(lock)


def report_dir_lock(report_dir: Path) -> int:
    """An exclusive lock on ``report_dir`` for one run (two ``make demo`` at once in one clone
    wrote one report folder over each other). Raises ValueError naming the folder when another
    mission_sim holds it; returns the lock's descriptor (closing it releases the lock)."""
    from .bringup import try_lock
    path = report_dir / ".mission_sim.lock"
    fd = try_lock(path)
    if fd is None:
        raise ValueError(f"another mission_sim is writing its report to {report_dir} (it holds {path}); "
                         f"wait for it, or give this run its own --report-dir")
    return fd


def _entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    _entry()
