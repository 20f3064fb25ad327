"""The paper's Table 2 mission log: (A) global-route calls, (B) local-path calls.

Saved as one JSON document (``MissionLog.to_json`` / ``from_json``) and two CSV files
(``<stem>_routes.csv`` and ``<stem>_paths.csv``, ``save_csv`` / ``load_csv``); printed with
``format_tables``. Units: times in seconds, cost dimensionless (route) or seconds (path).
"""
from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import re
import socket
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["RouteCallRow", "PathCallRow", "MissionLog", "TrackLog", "TRACK_FIELDS", "route_text",
           "close_interrupted", "process_identity", "writer_state"]


def route_text(final_route, cut_short=()) -> str:
    """A mission result's route for people: ``1-29-9-21-40 (waypoint 9 not reached: its leg ended
    short of it)``."""
    text = "-".join(str(int(n)) for n in final_route)
    if len(cut_short):
        ids = ", ".join(str(int(n)) for n in cut_short)
        many = len(cut_short) > 1
        text += (f" (waypoints {ids} not reached: their legs ended short of them)" if many else
                 f" (waypoint {ids} not reached: its leg ended short of it)")
    return text


@dataclass
class RouteCallRow:
    """One row of Table 2 A (a route-planner call, or a direct route computed for a divert).

    Attributes:
        call_no: route call number in the mission (1-based).
        route_id: id of the route this call produced (0 when none).
        start, target: node ids.
        tasks: number of tasks on the route; weight: their total priority.
        cost: normalised route cost (eq. 17 without compute term, see decisions.route_cost).
        cpu_time: planning time reported by the planner [s] (its wall time).
        available_time: budget the route was requested with [s].
        route_time: expected time of the route [s].
        valid: the route was accepted for execution.
        sequence: node ids of the route.
        source: "planner" (plan_route call) or "divert" (direct route, no planner call).
        reason: why the call was made ("initial", "overrun", ...) and, when rejected, why.
        error_code: planner error code (0 = success, see PlanRoute.srv), -1 for a timeout.
        solver: solver used as reported by the planner.
        gap: optimality gap (NaN when unknown).
        mission_time: mission time of the answer [s since the mission start].
    """

    call_no: int
    route_id: int
    start: int
    target: int
    tasks: int
    weight: float
    cost: float
    cpu_time: float
    available_time: float
    route_time: float
    valid: bool
    sequence: list[int] = field(default_factory=list)
    source: str = "planner"
    reason: str = ""
    error_code: int = 0
    solver: str = ""
    gap: float = math.nan
    mission_time: float = 0.0


@dataclass
class PathCallRow:
    """One row of Table 2 B (a path-planner call for a leg, or a mid-leg replan).

    Attributes:
        route_id: route the leg belongs to; call_no: path call number within that route.
        edge_id, start, end: the leg (edge id and its end nodes).
        violation: collision/depth violation of the planned path (0 = free).
        cost: path cost [s] (flight time + penalties, eq. 15-16).
        cpu_time: planning time [s] (the planner's wall time).
        planned_flight_time: flight time of the planned path [s].
        flight_time: flight time actually flown [s] (NaN until the leg ends).
        task_time: task duration performed on the edge [s].
        actual_time: flight_time + task_time [s] (the leg's actual time).
        expected_time: the route's expected time of the leg [s].
        available_time: remaining mission time after the leg [s].
        replan_flag: the leg overran and a new route was requested.
        midleg: this row is a mid-leg replan (path planner replanned during the leg).
        valid: the planner's path was collision free.
        divert: the leg was flown as part of a direct return (its task done only if it fit).
        route_calls: Table 2 A rows logged before this row (orders the two tables: a route call
            between two path rows of one route is a reclaim or a call whose answer was not used).
        note: what the manager decided on this call beyond its numbers ('' = nothing): the leg
            blocked and re-routed, its task skipped (on arrival for lack of time, or a blocked goal,
            or the leg ended on the way home), the rest of the route no longer fitting, an error
            answer's message.
    """

    route_id: int
    call_no: int
    edge_id: int
    start: int
    end: int
    violation: float
    cost: float
    cpu_time: float
    planned_flight_time: float
    flight_time: float = math.nan
    task_time: float = 0.0
    actual_time: float = math.nan
    expected_time: float = math.nan
    available_time: float = math.nan
    replan_flag: bool = False
    midleg: bool = False
    valid: bool = True
    divert: bool = False
    route_calls: int = 0
    note: str = ""

    def set_planner_figures(self, violation: float, valid: bool, cost: float, cpu_time: float) -> None:
        """Fill in the planner's numbers of a row logged before they were known (a mid-leg replan
        whose ``path_report`` arrives after its path in the node graph)."""
        self.violation, self.valid, self.cost, self.cpu_time = float(violation), bool(valid), float(cost), float(cpu_time)


def _write_atomic(path: Path, write) -> None:
    """``write(file)`` into ``path`` through a temporary file renamed over it."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _jsonable(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    return v


def _from_json_value(tp: Any, v: Any) -> Any:
    if v is None and tp in (float, "float"):
        return math.nan
    if v in ("inf", "-inf") and tp in (float, "float"):
        return float(v)
    return v


def _coerce(cls, key: str, raw: str) -> Any:
    tp = {f.name: f.type for f in dataclasses.fields(cls)}[key]
    tp = tp if isinstance(tp, str) else getattr(tp, "__name__", str(tp))
    if tp == "int":
        return int(raw)
    if tp == "float":
        return float(raw) if raw not in ("", "nan", "None") else math.nan
    if tp == "bool":
        return raw in ("1", "True", "true", "yes")
    if tp.startswith("list"):
        return [int(x) for x in raw.split("-") if x != ""]
    return raw


@dataclass
class MissionLog:
    """Table 2 of one mission: route calls (A) and path calls (B), plus free-form metadata."""

    routes: list[RouteCallRow] = field(default_factory=list)
    paths: list[PathCallRow] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)

    # ---------------------------------------------------------------- JSON
    def to_dict(self) -> dict[str, Any]:
        return {
            "meta": {k: _jsonable(v) for k, v in self.meta.items()},
            "routes": [{k: _jsonable(v) for k, v in dataclasses.asdict(r).items()} for r in self.routes],
            "paths": [{**{k: _jsonable(v) for k, v in dataclasses.asdict(p).items()}, "pp_flag": pp}
                      for p, pp in zip(self.paths, self.pp_flags())],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MissionLog":
        def rows(kind, items):
            types = {f.name: f.type for f in dataclasses.fields(kind)}
            return [kind(**{k: _from_json_value(types[k], v) for k, v in it.items() if k in types})
                    for it in items]
        return cls(rows(RouteCallRow, d.get("routes", [])), rows(PathCallRow, d.get("paths", [])),
                   dict(d.get("meta", {})))

    def to_json(self, path: str | Path | None = None, indent: int | None = 2) -> str:
        """The log as JSON text, written to ``path`` when given (atomically: a reader, or a
        process killed mid-write, never sees a half-written file)."""
        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            _write_atomic(Path(path), lambda fh: fh.write(text))
        return text

    @classmethod
    def from_json(cls, text_or_path: str | Path) -> "MissionLog":
        p = Path(text_or_path) if not str(text_or_path).lstrip().startswith("{") else None
        text = p.read_text() if p is not None else str(text_or_path)
        return cls.from_dict(json.loads(text))

    # ---------------------------------------------------------------- analysis
    def pp_flags(self) -> list[bool | None]:
        """Table 2 B's "PP Flag" of each path row, derived from the log: True when the path
        planner came next on the same route (its next leg, or the same leg again after an
        unusable or unanswered path), False when the route planner was called next (after an
        overrun, a reclaim, a blocked goal; also when its answer was not used and the route
        kept) or another route came next, or the mission ended there; None for a mid-leg replan
        row (its leg's row carries the flag) and for the last row of a mission still in progress
        or cut off (meta ``in_progress``, ``interrupted``)."""
        legs = [i for i, p in enumerate(self.paths) if not p.midleg]
        flags: list[bool | None] = [None] * len(self.paths)
        for i, j in zip(legs, legs[1:] + [None]):
            p = self.paths[i]
            if j is None and (self.meta.get("in_progress") or self.meta.get("interrupted")):
                continue
            flags[i] = (j is not None and not p.replan_flag and self.paths[j].route_id == p.route_id
                        and self.paths[j].route_calls == p.route_calls)
        return flags

    def end_game(self, budget: float, remaining: float) -> dict[str, float]:
        """Where the remaining time of a finished mission comes from, at its last accepted route
        (a planner route or a direct one): ``end_reserve`` [s] = remaining then minus the
        route's available time (withheld: planning reserve), ``end_unused`` [s] = available
        minus the route's expected time (no further task fitted), ``end_overrun`` [s] = how much
        longer the legs after that call took than planned (``end_reserve + end_unused -
        remaining``; tasks skipped there count as negative). All NaN without such a route."""
        last = next((r for r in reversed(self.routes) if r.valid), None)
        if last is None or not all(math.isfinite(float(v)) for v in
                                   (budget, remaining, last.available_time, last.route_time)):
            return {"end_call": 0, "end_reserve": math.nan, "end_unused": math.nan, "end_overrun": math.nan}
        reserve = float(budget) - float(last.mission_time) - float(last.available_time)
        unused = float(last.available_time) - float(last.route_time)
        return {"end_call": int(last.call_no), "end_reserve": reserve, "end_unused": unused,
                "end_overrun": reserve + unused - float(remaining)}

    def between_legs(self, elapsed: float) -> float:
        """Mission time [s] outside every leg's actual time (flight + task): the waits for a plan
        between legs and the manager's reaction to an arrival or a task's end. 0 offline, where
        planning is free; in the ROS graph it costs the budget as it would on the vehicle. The
        flight of a leg never finished (a failed mission) counts here too."""
        return float(elapsed) - sum(float(r.actual_time) for r in self.paths if math.isfinite(float(r.actual_time)))

    # ---------------------------------------------------------------- CSV
    def save_csv(self, stem: str | Path) -> tuple[Path, Path]:
        """Write ``<stem>_routes.csv`` and ``<stem>_paths.csv``; returns both paths.
        Route sequences are written as ``1-24-7``; the paths file also has the derived
        ``pp_flag`` column (``pp_flags``; empty on mid-leg rows)."""
        stem = Path(stem)
        out = []
        pp = ["" if f is None else f for f in self.pp_flags()]
        for suffix, kind, rows, extra in (("_routes.csv", RouteCallRow, self.routes, {}),
                                          ("_paths.csv", PathCallRow, self.paths, {"pp_flag": pp})):
            p = stem.with_name(stem.name + suffix)
            names = [f.name for f in dataclasses.fields(kind)]

            def write(fh, names=names, rows=rows, extra=extra):
                w = csv.writer(fh)
                w.writerow(names + list(extra))
                for i, r in enumerate(rows):
                    vals = []
                    for n in names:
                        v = getattr(r, n)
                        vals.append("-".join(str(x) for x in v) if isinstance(v, list) else
                                    (repr(v) if isinstance(v, float) else v))
                    w.writerow(vals + [col[i] for col in extra.values()])
            _write_atomic(p, write)
            out.append(p)
        return out[0], out[1]

    @classmethod
    def load_csv(cls, stem: str | Path) -> "MissionLog":
        stem = Path(stem)
        parts = []
        for suffix, kind in (("_routes.csv", RouteCallRow), ("_paths.csv", PathCallRow)):
            names = {f.name for f in dataclasses.fields(kind)}
            with open(stem.with_name(stem.name + suffix), newline="") as fh:
                parts.append([kind(**{k: _coerce(kind, k, v) for k, v in row.items() if k in names})
                              for row in csv.DictReader(fh)])
        return cls(parts[0], parts[1])

    # ---------------------------------------------------------------- tables
    def format_tables(self) -> str:
        """Table 2 A and B as fixed-width text."""
        def f(v, nd=1):
            if isinstance(v, bool):
                return "Yes" if v else "No"
            if isinstance(v, float):
                return "-" if math.isnan(v) else f"{v:.{nd}f}"
            return str(v)

        a_head = ["Call", "Route", "Start", "Target", "Tasks", "Weight", "Cost", "T_CPU", "T_Avail",
                  "T_Route", "Used", "Source", "Sequence / reason"]
        a_rows = [[f(r.call_no), f(r.route_id) if r.route_id else "-", f(r.start), f(r.target), f(r.tasks),
                   f(r.weight, 1), f(r.cost, 3),
                   f(r.cpu_time, 3), f(r.available_time), f(r.route_time), f(r.valid), r.source,
                   ("-".join(str(x) for x in r.sequence) or "-") + (f"  ({r.reason})" if r.reason else "")]
                  for r in self.routes]
        b_head = ["Route", "PP_call", "Edge", "Leg", "Violation", "Cost", "T_CPU", "T_plan", "T_flight",
                  "T_task", "T_actual", "T_Expected", "T_Avail", "Replan", "PP_flag", "Mid", "Divert", "Note"]
        b_rows = [[f(p.route_id), f(p.call_no), f(p.edge_id), f"{p.start}-{p.end}",
                   f"{p.violation:.6f}" if math.isfinite(p.violation) else f(p.violation),
                   f(p.cost), f(p.cpu_time, 3), f(p.planned_flight_time),
                   *(["-"] * 3 if p.midleg else [f(p.flight_time), f(p.task_time), f(p.actual_time)]),
                   f(p.expected_time), "-" if p.midleg else f(p.available_time),
                   "1" if p.replan_flag else "0", "-" if pp is None else ("1" if pp else "0"),
                   "1" if p.midleg else "0", "1" if p.divert else "0", p.note]
                  for p, pp in zip(self.paths, self.pp_flags())]

        def table(title, head, rows):
            # the last column is left-aligned and not padded: a long route sequence or reason
            # does not widen the heading and dash lines
            w = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
            w[-1] = len(head[-1])
            lines = [title, "  ".join(h.rjust(w[i]) if i < len(head) - 1 else h for i, h in enumerate(head)),
                     "  ".join("-" * x for x in w)]
            lines += ["  ".join(c.rjust(w[i]) if i < len(head) - 1 else c for i, c in enumerate(r))
                      for r in rows]
            return "\n".join(lines)

        return (table("Table 2 A. Global route calls (Route: the id Table B and the route plot use; Cost: eq. 17 "
                      "normalised, with the mean of 1/priority over the route's tasks where eq. 17 sums it; "
                      "T_CPU [s]: the planner's wall time for the call; T_Avail [s]: the time the route was asked for, the remaining time less the "
                      "planning reserve; Used: the paper's Validity, adopted for execution; Source: planner = a "
                      "plan_route call, divert = a direct route home the manager computed, no planner call)",
                      a_head, a_rows) + "\n\n"
                + table("Table 2 B. Local path calls (Violation [m]: the path length inside keep-outs weighted "
                        "by how far into the keep-out it runs (1 - distance / keep-out radius), eq. 16, 0 = "
                        "collision free; Cost [s] = flight time + penalty "
                        "(path_planner, 100 s/m by default) x violation; Mid 1 = a "
                        "mid-leg replan: the times flown are on its leg's row; PP_flag 1 = the path planner came next on "
                        "the same route, 0 = the route planner, another route or the end; Replan 1 = the replan flag was raised "
                        "on this call; Note: a re-route or a skipped task)", b_head, b_rows))


#: Columns of the track CSV (``TrackLog``): the odometry stamp and the mission's elapsed time
#: [s], position and velocity in the map frame [m, m/s], the manager's state, the last waypoint
#: whose leg (with its task) is done and the next one, the time left [s].
TRACK_FIELDS = ("stamp", "elapsed", "x", "y", "z", "vx", "vy", "vz", "state", "waypoint",
                "next_waypoint", "remaining")


def _read(path: str) -> str | None:
    try:
        with open(path) as fh:
            return fh.read().strip()
    except OSError:
        return None


def _proc_stat(pid: int) -> tuple[str, str] | None:
    """(state, start time in clock ticks since boot) of process ``pid`` from ``/proc``; None
    when there is no such process (or no ``/proc``)."""
    text = _read(f"/proc/{int(pid)}/stat")
    if not text or ")" not in text:
        return None
    rest = text.rsplit(")", 1)[1].split()      # the name in parentheses may hold spaces
    return (rest[0], rest[19]) if len(rest) > 19 else None


def process_identity() -> dict:
    """Who writes a mission log: ``host``, ``pid``, and on Linux the kernel's ``boot_id``, the
    PID namespace (``pid_ns``) and the process's ``start`` time, so that a later process can tell
    a dead writer from a live one that reuses its pid (:func:`writer_state`)."""
    pid = os.getpid()
    stat = _proc_stat(pid)
    try:
        ns = os.stat("/proc/self/ns/pid").st_ino
    except OSError:
        ns = None
    return {"host": socket.gethostname(), "pid": pid, "boot_id": _read("/proc/sys/kernel/random/boot_id"),
            "pid_ns": ns, "start": stat[1] if stat else None}


def writer_state(writer, me: dict) -> str:
    """``"dead"``, ``"alive"`` or ``"unknown"``: the process ``writer`` (a
    :func:`process_identity` of the past) seen from this one (``me``). Another host, another PID
    namespace (a container) or no identity at all: unknown. Another boot: dead. Else its pid:
    no such process, a zombie, or one started at another time (the pid reused): dead."""
    if not isinstance(writer, dict) or writer.get("host") != me["host"] or not isinstance(writer.get("pid"), int):
        return "unknown"
    if writer.get("boot_id") and me["boot_id"] and writer["boot_id"] != me["boot_id"]:
        return "dead"
    if writer.get("pid_ns") != me["pid_ns"]:
        return "unknown"
    if me["start"] is None:                    # no /proc: the pid alone
        try:
            os.kill(writer["pid"], 0)
        except ProcessLookupError:
            return "dead"
        except (PermissionError, OverflowError, ValueError):
            return "alive"
        return "alive"
    stat = _proc_stat(writer["pid"])
    if stat is None or stat[0] == "Z" or stat[1] != writer.get("start"):
        return "dead"
    return "alive"


#: how many of the most recently written logs :func:`close_interrupted` reads
RECENT_LOGS = 16
_LOG_NAME = re.compile(r"mission_(\d+)\.json", re.ASCII)


def close_interrupted(report_dir: str | Path, me: dict | None = None) -> list[Path]:
    """Mark the mission logs in ``report_dir`` whose writer died mid-mission (SIGKILL, a power
    cut) as interrupted: among the ``RECENT_LOGS`` most recently modified ``mission_NNN.json``,
    those whose meta still says ``in_progress`` and whose ``writer`` is dead
    (:func:`writer_state` from ``me``, this process by default). Each gets ``in_progress``
    false, ``interrupted`` true and, when it had none, the ``reason``, in its JSON and CSV files
    (rewritten atomically). Returns their paths. A log of a live writer, of another host or
    container, one without a writer (written before session 36) or one that cannot be read is
    left as it is."""
    me = me or process_identity()
    files = []
    for f in Path(report_dir).glob("mission_*.json"):
        if _LOG_NAME.fullmatch(f.name):
            with contextlib.suppress(OSError):
                files.append((f.stat().st_mtime, f))
    marked = []
    for _, path in sorted(files, reverse=True)[:RECENT_LOGS]:
        try:
            doc = json.loads(path.read_text())
            meta = doc.get("meta") if isinstance(doc, dict) else None
            if not isinstance(meta, dict) or meta.get("in_progress") is not True \
                    or writer_state(meta.get("writer"), me) != "dead":
                continue
            log = MissionLog.from_dict(doc)
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            continue
        log.meta.update(in_progress=False, interrupted=True)
        if not log.meta.get("reason"):
            log.meta["reason"] = (f"interrupted: the mission manager (pid {meta['writer']['pid']}) ended mid-mission "
                                  "without writing the mission's end; this log is its last save (at most 5 s before)")
        log.to_json(path)
        log.save_csv(path.with_suffix(""))
        marked.append(path)
    return marked


class TrackLog:
    """The vehicle's track during a mission, the mission log's time series (what an alog keeps of
    NAV_X/NAV_Y): one row of :data:`TRACK_FIELDS` every ``period`` s of mission time, appended
    to ``<stem>_track.csv`` by :meth:`append_csv` (rows once written are dropped from memory,
    so a long mission keeps at most one save period of them). ``period`` 0: no track."""

    def __init__(self, period: float) -> None:
        self.period = float(period)
        self.rows: list[tuple] = []
        self.written = 0
        self._next = -math.inf      # the stamp [s] of the next row's slot on the period grid

    def due(self, stamp: float) -> bool:
        """A row at ``stamp`` [s] would be kept (cheap: called on every odometry message). Rows
        have slots on a ``period`` grid and take the first odometry from a tenth of a period
        before their slot, so odometry that comes every ``period`` s, a little early or late,
        gives a row each (not one every second message)."""
        return self.period > 0.0 and stamp >= self._next - 0.1 * self.period

    def add(self, stamp: float, elapsed: float, position, velocity, state: str, waypoint: int,
            next_waypoint: int, remaining: float) -> None:
        stamp = float(stamp)
        # the next slot; a stamp more than half a period past its slot (a gap in the odometry)
        # puts the grid on it
        self._next = self._next + self.period if stamp < self._next + 0.5 * self.period else stamp + self.period
        self.rows.append((stamp, float(elapsed), *(float(x) for x in position),
                          *(float(v) for v in velocity), state, int(waypoint), int(next_waypoint),
                          float(remaining)))

    def append_csv(self, path: str | Path, sync: bool = False) -> Path:
        """Append the rows not yet written to ``path`` (made with the header at the first call);
        ``sync``: also to the disk (``fsync``), not only to the operating system. All or nothing:
        a write or sync that fails (a full disk) cuts the file back to where it ended and keeps
        the rows for the next call, so a retry neither loses nor repeats a row."""
        path = Path(path)
        text = io.StringIO()
        w = csv.writer(text)
        if self.written == 0:
            w.writerow(TRACK_FIELDS)
        for r in self.rows:
            w.writerow([f"{v:.3f}" if isinstance(v, float) else v for v in r])
        data = memoryview(text.getvalue().encode())
        fh = open(path, "wb" if self.written == 0 else "ab", buffering=0)
        end = None
        try:
            end = fh.seek(0, os.SEEK_END)
            while data:
                data = data[fh.write(data):]
            if sync:
                os.fsync(fh.fileno())
            fh.close()              # inside: a write error reported only at the close (NFS) counts
        except BaseException:
            with contextlib.suppress(OSError):
                if end is not None:
                    os.truncate(path, end)
            with contextlib.suppress(OSError):
                fh.close()
            raise
        self.written += len(self.rows)
        self.rows = []
        return path
