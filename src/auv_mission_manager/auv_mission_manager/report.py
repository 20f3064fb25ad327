"""Report folder of a mission / a study: JSON, CSV and PNG plots (matplotlib Agg)."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .core.log import MissionLog


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _jsonable(o: Any):
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return _jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        f = float(o)
        return f if math.isfinite(f) else None
    if isinstance(o, np.integer):
        return int(o)
    return o


def write_json(path: Path, data: Any) -> None:
    Path(path).write_text(json.dumps(_jsonable(data), indent=2))


def plot_route(graph, log: MissionLog, final_route: Sequence[int], cut_short: Sequence[int], out: Path) -> None:
    """The graph, every accepted route (dashed) and the route actually flown (bold; its legs
    ended short of their goal, ``cut_short``, marked at those goals); replanned parts start
    where a later route starts."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9.5, 7))
    pos = {int(n): graph.positions[i] for i, n in enumerate(graph.node_ids)}
    src = graph.positions[graph.edge_src]
    dst = graph.positions[graph.edge_dst]
    for a, b in zip(src[:: max(1, len(src) // 400)], dst[:: max(1, len(src) // 400)]):
        ax.plot([a[1], b[1]], [a[0], b[0]], color="0.88", lw=0.4, zorder=0)
    xy = graph.positions
    ax.scatter(xy[:, 1], xy[:, 0], s=14, c="k", zorder=3)
    for n, p in pos.items():
        ax.annotate(str(n), (p[1], p[0]), fontsize=6, xytext=(2, 2), textcoords="offset points")
    colors = [c for k, c in enumerate(plt.cm.tab10.colors) if k != 3]   # no red: red is the flown route
    styles = ("--", "-.", ":")
    for i, r in enumerate([r for r in log.routes if r.valid]):
        pts = np.array([pos[n] for n in r.sequence if n in pos])
        if len(pts) > 1:
            ax.plot(pts[:, 1], pts[:, 0], styles[i // len(colors) % 3], color=colors[i % len(colors)], lw=1.2,
                    label=f"route {r.route_id} ({r.source}, from {r.start})")
    fr = np.array([pos[n] for n in final_route if n in pos])
    if len(fr) > 1:
        ax.plot(fr[:, 1], fr[:, 0], "-", color="crimson", lw=2.5, alpha=0.7, label="flown")
    cut = np.array([pos[n] for n in cut_short if n in pos])
    if len(cut):
        ax.scatter(cut[:, 1], cut[:, 0], s=90, marker="x", c="crimson", zorder=4,
                   label="waypoint not reached (its leg ended short of it)")
    first = next((r for r in log.routes if r.valid and r.sequence), None)
    ends = (first.sequence[0], first.sequence[-1]) if first is not None else tuple(final_route[:1]) + tuple(final_route[-1:])
    for n, marker, name in zip(ends, ("^", "*"), ("start", "destination")):
        if n in pos:
            ax.scatter([pos[n][1]], [pos[n][0]], s=160, marker=marker, c="gold", edgecolors="k", zorder=4,
                       label=f"{name} WP {n}")
    ax.set_xlabel("y east [m]")
    ax.set_ylabel("x north [m]")
    ax.set_title("Route on the mission graph (dashed: planned routes; red: flown)")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)   # beside the graph
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def obstacle_on_leg(ob: dict, track: np.ndarray, track_t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Where a leg panel draws obstacle ``ob``: (centre (x, y), its trail (K, 2) or None).

    With a ``"trail"`` (``[[t, x, y, z], ...]``, the true centre during the leg), the centre is
    the trail sample nearest the vehicle at the same time (the flown ``track`` (N, 3) at its
    stamps ``track_t`` (N,), interpolated), or the last sample without stamped track; without a
    trail (charted, static) it is ``"position"``."""
    trail = np.asarray(ob.get("trail", ()), float).reshape(-1, 4)
    if not len(trail):
        return np.asarray(ob.get("position", (0.0, 0.0, 0.0)), float)[:2], None
    k = len(trail) - 1
    if len(track) and len(track) == len(track_t):
        veh = np.column_stack([np.interp(trail[:, 0], track_t, track[:, i]) for i in range(2)])
        k = int(np.argmin(np.linalg.norm(trail[:, 1:3] - veh, axis=1)))
    return trail[k, 1:3], trail[:, 1:3]


def plot_legs(legs: Sequence[dict], out: Path, max_legs: int = 24) -> None:
    """Each leg's local path(s) among its obstacles: true radius circles where each obstacle came
    nearest the vehicle during the leg, and the moving ones' trails (``obstacle_on_leg``). At most
    ``max_legs`` panels (24: a paper-scale mission flies 15-23 legs; 16 left out its last legs,
    the way home where the overruns are)."""
    plt = _plt()
    legs = list(legs)
    shown = f" - the first {max_legs} of {len(legs)} legs" if len(legs) > max_legs else ""
    legs = legs[:max_legs]
    if not legs:
        return
    n = len(legs)
    cols = min(4, n)
    rows = int(math.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.4 * rows), squeeze=False)
    for ax, leg in zip(axes.ravel(), legs):
        tr = np.asarray(leg.get("track", []), float).reshape(-1, 3)
        track_t = np.asarray(leg.get("track_t", []), float)
        for ob in leg.get("obstacles", []):
            c, trail = obstacle_on_leg(ob, tr, track_t)
            ax.add_patch(plt.Circle((c[1], c[0]), float(ob.get("radius", 0.0)), color="tab:gray", alpha=0.35))
            if trail is not None and len(trail) > 1:
                ax.plot(trail[:, 1], trail[:, 0], "-", color="tab:gray", lw=0.6)
        for k, pl in enumerate(leg.get("plans", [])):
            pl = np.asarray(pl, float)
            if len(pl):
                ax.plot(pl[:, 1], pl[:, 0], "-", lw=0.8 if k else 1.2,
                        color="tab:blue" if k == 0 else "tab:orange", alpha=0.8)
        if len(tr):
            ax.plot(tr[:, 1], tr[:, 0], ":", color="k", lw=1.0)
        hit = np.asarray(leg.get("inside", []), float)
        if len(hit):
            ax.plot(hit[:, 1], hit[:, 0], "x", color="tab:red", ms=3)
        ax.set_title(f"{leg.get('start')}-{leg.get('end')} (edge {leg.get('edge_id')}), "
                     f"{len(leg.get('plans', [])) - 1} later paths", fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("y east [m]", fontsize=6)
        ax.set_ylabel("x north [m]", fontsize=6)
        if "bbox" in leg:      # (x_min, x_max, y_min, y_max) NED; the panel shows east across, north up
            ax.set_xlim(leg["bbox"][2], leg["bbox"][3])
            ax.set_ylim(leg["bbox"][0], leg["bbox"][1])
        # "box": keep the zoom limits and shrink the panel (with "datalim" matplotlib drops the
        # limits and warns on every panel)
        ax.set_aspect("equal", adjustable="box" if "bbox" in leg else "datalim")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle("Local paths per leg (blue: first plan, orange: later paths - mid-leg replans, stop recoveries, "
                 "retreats -, dotted: flown, red x: "
                 f"inside a true obstacle; grey: obstacles where they came nearest the vehicle, grey lines: their "
                 f"motion during the leg){shown}", fontsize=8)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_leg_times(log: MissionLog, out: Path) -> None:
    """Actual vs expected time of every flown leg; replan flags marked."""
    plt = _plt()
    rows = [p for p in log.paths if not p.midleg and math.isfinite(p.actual_time)]
    fig, ax = plt.subplots(figsize=(8, 3.8))
    if rows:
        x = np.arange(len(rows))
        ax.bar(x - 0.2, [p.expected_time for p in rows], 0.4, label="expected (route)")
        ax.bar(x + 0.2, [p.actual_time for p in rows], 0.4, label="actual (flight + task)")
        for i, p in enumerate(rows):
            if p.replan_flag:
                ax.annotate("replan", (i + 0.2, p.actual_time), ha="center", fontsize=7, color="crimson")
        ax.set_xticks(x)
        ax.set_xticklabels([f"{p.start}-{p.end}" for p in rows], rotation=60, fontsize=7)
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no leg flown", ha="center", va="center", transform=ax.transAxes)
    ax.set_ylabel("leg time [s]")
    ax.set_title("Actual vs expected leg times")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def plot_convergence(route_histories: Sequence[Sequence[float]], path_histories: Sequence[dict],
                     log: MissionLog, out: Path) -> None:
    """Convergence of both planners: BBO best cost per iteration when the planner reports its
    history, else the planning time of every call from the log."""
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    rh = [h for h in route_histories if h]
    if rh:
        for i, h in enumerate(rh):
            a1.plot(h, lw=1, label=f"call {i + 1}")
        a1.set_xlabel("iteration")
        # the BBO's own objective (route_planner objective "priority": -priority; not Table 2 A's
        # normalised eq. 17 Cost)
        a1.set_ylabel("best BBO objective (-priority)")
        a1.legend(fontsize=6, ncol=1 + len(rh) // 8)        # about 15 calls a mission
    else:
        a1.bar(np.arange(len(log.routes)) + 1, [r.cpu_time for r in log.routes])
        a1.set_xlabel("route call")
        a1.set_ylabel("planning time [s]")
        a1.set_title("(route planner history not reported)", fontsize=7)
    a1.set_title("Route planner", loc="left")
    ph = [h for h in path_histories if h and "best_cost" in h]
    if ph:
        for h in ph[:40]:
            a2.plot(np.asarray(h["best_cost"]) / max(float(h["best_cost"][-1]), 1e-9), lw=0.6, alpha=0.6)
        a2.set_yscale("log")
        a2.set_xlabel("iteration")
        a2.set_ylabel("best cost / final best cost")
    else:
        a2.bar(np.arange(len(log.paths)) + 1, [p.cpu_time for p in log.paths])
        a2.set_xlabel("path call")
        a2.set_ylabel("planning time [s]")
    a2.set_title("Path planner", loc="left")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def write_mission_report(out_dir: Path, graph, log: MissionLog, summary: dict, legs: Sequence[dict] = (),
                         route_histories: Sequence = (), path_histories: Sequence = (), stem: str = "mission") -> list[Path]:
    """JSON (log + summary), CSV (Table 2 A/B; when the vehicle was inside a true obstacle,
    ``<stem>_inside_obstacles.csv``: the leg and the position of each such sample, offline every
    simulation step (at most 2000 a leg), ROS every odometry message during a leg) and the four PNG plots of one mission."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log.meta.update({k: v for k, v in summary.items() if k not in ("tasks_done",)})
    files = [out_dir / f"{stem}_log.json", out_dir / f"{stem}_summary.json"]
    log.to_json(files[0])
    write_json(files[1], summary)
    files += list(log.save_csv(out_dir / stem))
    inside = [(lg.get("edge_id", 0), lg.get("start", 0), lg.get("end", 0), p) for lg in legs for p in lg.get("inside", ())]
    inside_csv = out_dir / f"{stem}_inside_obstacles.csv"
    inside_csv.unlink(missing_ok=True)      # not an earlier run's, in the same folder
    if inside:      # where the vehicle was inside a true obstacle (the leg plots mark them too)
        files.append(inside_csv)
        with open(inside_csv, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["edge_id", "from", "to", "x", "y", "z"])
            w.writerows([e, a, b, *(f"{float(v):.2f}" for v in p)] for e, a, b, p in inside)
    plots = [(plot_route, (graph, log, summary.get("final_route", []), summary.get("cut_short", [])), "route.png"),
             (plot_legs, (legs,), "legs.png"), (plot_leg_times, (log,), "leg_times.png"),
             (plot_convergence, (route_histories, path_histories, log), "convergence.png")]
    for fn, args, name in plots:
        p = out_dir / f"{stem}_{name}"
        try:
            fn(*args, p)
            if p.exists():
                files.append(p)
        except Exception as exc:  # noqa: BLE001 - a plot must not lose the mission's data
            print(f"warning: plot {name} failed: {exc}")
    return files


def final_route_cost(row: dict, graph) -> float:
    """The paper's "total cost of the final route" (Fig. 14's reference, Table 2's 1.128): eq. 17,
    normalised (``decisions.route_cost``), of the mission time against the budget and the
    priorities of the tasks done."""
    from .core.decisions import route_cost
    prios = [float(graph.priority[graph.edge_index(int(e))]) for e in row.get("tasks_done", ())]
    return route_cost(float(row["elapsed_time"]), float(row["budget"]), prios)


def write_study_report(out_dir: Path, rows: Sequence[dict], logs: Sequence[MissionLog], graph=None) -> list[Path]:
    """The 10-experiment study: Fig. 13 (mission time vs budget, CPU time per experiment),
    Fig. 14 (cost spread of both planners per experiment, with each final route's cost when the
    ``graph`` is given), summary JSON/CSV."""
    plt = _plt()
    from matplotlib.ticker import MaxNLocator
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    write_json(out_dir / "study_summary.json", list(rows))
    files.append(out_dir / "study_summary.json")
    import csv
    keys = [k for k in rows[0].keys() if not isinstance(rows[0][k], (list, dict))] if rows else []
    with open(out_dir / "study_summary.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    files.append(out_dir / "study_summary.csv")
    x = np.arange(1, len(rows) + 1)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.plot(x, [r["elapsed_time"] for r in rows], "o-", label="mission time")
    a1.plot(x, [r["budget"] for r in rows], "r--", label="T_Available")
    a1.set_xlabel("experiment")
    a1.xaxis.set_major_locator(MaxNLocator(integer=True))      # experiment numbers, never 1.25
    a1.set_ylabel("time [s]")
    a1.set_title("Fig. 13(a) mission time vs budget")
    a1.legend(fontsize=8)
    a2.bar(x - 0.2, [r["cpu_route"] for r in rows], 0.4, label="route planner")
    a2.bar(x + 0.2, [r["cpu_path"] for r in rows], 0.4, label="path planner")
    a2.set_xlabel("experiment")
    a2.xaxis.set_major_locator(MaxNLocator(integer=True))
    a2.set_ylabel("CPU time [s]")
    a2.set_title("Fig. 13(b) planning CPU time")
    a2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "fig13_mission_time.png", dpi=110)
    plt.close(fig)
    files.append(out_dir / "fig13_mission_time.png")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    rc = [[r.cost for r in lg.routes if r.valid and math.isfinite(r.cost)] or [math.nan] for lg in logs]
    # each leg's first plan: its cost [s] (flight time + penalty x violation); a collision-free
    # path costs its flight time (a ratio to the flight time was 1.0 for all of them)
    pc = [[p.cost for p in lg.paths if not p.midleg and math.isfinite(p.cost) and p.cost > 0]
          or [math.nan] for lg in logs]
    a1.boxplot(rc)
    if graph is not None:       # the paper's reference: the spread centres on the final route's cost
        a1.plot(np.arange(1, len(rows) + 1), [final_route_cost(r, graph) for r in rows], "rx",
                label="final route (mission time, tasks done)")
        a1.legend(fontsize=7)
    a1.set_title("Fig. 14 route cost spread (eq. 17, normalised)")
    a1.set_xlabel("experiment")
    a1.set_ylabel("route cost of the adopted routes [-]")
    a2.boxplot(pc)
    a2.set_title("Fig. 14 path cost per leg [s] (first plans)")
    a2.set_xlabel("experiment")
    a2.set_ylabel("flight time + penalty x violation [s]")
    a2.set_yscale("log")
    fig.tight_layout()
    fig.savefig(out_dir / "fig14_cost_spread.png", dpi=110)
    plt.close(fig)
    files.append(out_dir / "fig14_cost_spread.png")
    return files


def collision_count(summary: dict, missing: float = math.nan) -> float:
    """Ground truth inside an obstacle in a mission summary: simulation steps (offline,
    ``collision_steps``) or odom samples (ROS mode, ``collision_samples``); ``missing`` when the
    summary has neither."""
    v = summary.get("collision_steps", summary.get("collision_samples"))
    return missing if v is None else v


def study_table(rows: Sequence[dict]) -> str:
    """Summary table of a study: one line per mission, the mean, and what the columns are.
    ``unused`` + ``reserve`` - ``overrun`` = ``T_remain``: the remaining time's sources at the
    last accepted route (``MissionLog.end_game``)."""
    head = ["exp", "seed", "ok", "T_mission[s]", "T_remain[s]", "unused[s]", "reserve[s]", "overrun[s]",
            "tasks", "priority", "hindsight", "%hind", "hind_left[s]", "collisions", "routes", "paths", "replans",
            "cpu_route[s]", "cpu_path[s]", "wall[s]"]

    def num(v, nd=1):
        return f"{v:.{nd}f}" if isinstance(v, (int, float)) and math.isfinite(v) else "-"

    counts = ("n_tasks", "route_calls", "path_calls", "replans")
    cols = [("elapsed_time", 1), ("remaining_time", 1), ("end_unused", 1), ("end_reserve", 1), ("end_overrun", 1),
            ("n_tasks", 1), ("priority", 1), ("hindsight_priority", 1), ("hindsight_percent", 1),
            ("hindsight_remaining", 1), (collision_count, 0),
            ("route_calls", 1), ("path_calls", 1), ("replans", 1), ("cpu_route", 2), ("cpu_path", 2),
            ("wall_time", 1)]

    def value(r, key):
        v = key(r) if callable(key) else r.get(key, math.nan)
        return float(v) if isinstance(v, (int, float)) else math.nan

    table = [head]
    for i, r in enumerate(rows, 1):
        vals = [i, r.get("seed", ""), "yes" if r["success"] else "NO"]
        vals += [r[k] if k in counts else num(value(r, k), nd) for k, nd in cols]
        table.append([str(v) for v in vals])
    if len(rows) > 1:
        ok = sum(1 for r in rows if r["success"])
        vals = ["mean", "", f"{ok}/{len(rows)}"]
        for k, nd in cols:
            xs = [x for x in (value(r, k) for r in rows) if math.isfinite(x)]
            vals.append(num(sum(xs) / len(xs), nd if k not in counts else 1) if xs else "-")
        table.append(vals)
    w = [max(len(t[i]) for t in table) for i in range(len(head))]
    lines = ["  ".join(v.rjust(w[i]) for i, v in enumerate(t)) for t in table]
    return "\n".join(lines + [
        "ok: at the destination within the budget; unused + reserve - overrun = T_remain (at the last adopted "
        "route: time it left unused, withheld as the planning reserve, and overrun by the legs after it); "
        "hindsight: the best route on the edge times flown (exact MILP or BBO), %hind the priority's share "
        "of it, hind_left the time that route leaves (the MILP prefers, among routes of its priority, "
        "the one that uses the budget most); collisions: simulation steps (offline) or odom samples (ROS) inside a true obstacle; routes: "
        "plan_route calls (Table 2 A also lists the direct routes computed without one); wall: the "
        "mission's own wall time"])
