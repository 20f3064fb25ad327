"""Mission invariants (issue 7 item 3), checked on an offline mission's outputs.

Pure functions over an :class:`~auv_mission_manager.core.offline.OfflineMissionResult` (no ROS),
used by the property tests (``test/test_invariants.py``) and ``bench/bench_invariants.py``:

1. ``route_over_budget``: no route is executed whose time exceeds the remaining time when it
   was accepted. Every Table 2 route row marked ``valid`` (= adopted for execution, planner or
   divert) must have ``route_time <= budget - mission_time`` (the remaining time at its answer).
2. ``no_stated_end``: every mission ends at the destination within the budget (success, last
   visited waypoint = target, remaining >= 0) or with ``success = False`` and a non-empty reason.
3. ``unflagged_collision``: no leg is flown on a path with a ground-truth collision unless the
   report flags it: a leg with true-collision steps must be flagged in the mission summary
   (``collision_legs``) AND have been flown on a path the Table 2 log marks not collision free
   (``valid = False`` on the leg's flown row or a mid-leg row; a rejected attempt does not count:
   the manager knowingly accepted a violation, e.g. an escape). A
   collision on a leg whose paths were all reported collision free is a break.
4. ``time_accounting``: the final log accounts for every second of the budget: elapsed +
   remaining = budget, and the legs' actual times (flight + task) sum to the elapsed time (a
   mission that ended mid-leg: the finished legs sum to no more than the elapsed time). Offline,
   planning takes no mission time, so nothing else may consume the budget.
5. ``replans_logged``: the ``replans`` counter (the summary's, the action result's) equals the
   Table 2 B rows with the Replan flag: every raised replan flag is on the row of the call that
   raised it (an overrun, a blocked leg, a hold, the rest of the route no longer fitting).

Each check returns a list of human-readable break descriptions (empty = invariant holds).
"""
from __future__ import annotations

import math
from typing import Any

__all__ = ["INVARIANTS", "small_scenario", "check_invariants", "check_route_budget", "check_stated_end",
           "check_collisions_flagged", "check_time_accounting", "check_replans_logged"]

#: names of the invariants, in the order of the module docstring
INVARIANTS = ("route_over_budget", "no_stated_end", "unflagged_collision", "time_accounting", "replans_logged")

_EPS = 1e-6      # [s] float tolerance of the time sums


def small_scenario():
    """The small scenario of the invariant property tests and ``bench_invariants.py``: a
    10-waypoint, 50-edge paper graph (10 km x 10 km x 100 m field, graph seed 7), WP 1 -> WP 10,
    5000 s budget, reduced planner settings (route BBO 24 x 25, path BBO 16 x 20), obstacles on
    80 % of the legs (2-5 each), a 120 s route time limit (so the BBO is not cut by wall time
    under load and the same seed gives the same mission), the offline safety stops on
    (``safety_stops=True``, ``accept_violation=0``: only collision-free paths flown, hold /
    retreat otherwise). ~3-5 s CPU per mission."""
    from .offline import MissionScenario
    return MissionScenario(name="invariants-small", graph_nodes=10, graph_edges=50, graph_seed=7,
                           target_id=10, budget=5000.0, route_population=24, route_iterations=25,
                           path_population=16, path_iterations=20, obstacle_leg_probability=0.8,
                           obstacles_per_leg=(2, 5), route_time_limit=120.0,
                           safety_stops=True, accept_violation=0.0)





def check_route_budget(res: Any) -> list[str]:
    """Invariant 1: every adopted route fitted the remaining time at its acceptance."""
    budget = float(res.scenario.budget)
    out = []
    for row in res.log.routes:
        if not row.valid:
            continue
        remaining = budget - float(row.mission_time)
        if not (float(row.route_time) <= remaining + _EPS):
            out.append(f"route call {row.call_no} ({row.source}) executed with route time "
                       f"{row.route_time:.3f} s > remaining {remaining:.3f} s")
    return out


def check_stated_end(res: Any) -> list[str]:
    """Invariant 2: the mission ends at the destination within the budget, or with a reason."""
    r = res.result
    target = int(res.scenario.target_id)
    if r.success:
        out = []
        if not r.final_route or int(r.final_route[-1]) != target:
            out.append(f"success without reaching the destination {target}: route {list(r.final_route)}")
        if not (r.remaining_time >= -_EPS):
            out.append(f"success with remaining time {r.remaining_time:.3f} s < 0")
        return out
    if not (isinstance(r.reason, str) and r.reason.strip()):
        return ["mission ended without success and without a stated reason"]
    return []


def check_collisions_flagged(res: Any) -> list[str]:
    """Invariant 3: a leg with a ground-truth collision is flagged in the summary and was flown
    on a path the log marks not collision free."""
    flagged = {(int(a), int(b)) for a, b in res.summary().get("collision_legs", [])}
    out = []
    for k, leg in enumerate(res.legs):
        if int(leg.get("collision_steps", 0)) <= 0:
            continue
        eid = int(leg["edge_id"])
        if (k, eid) not in flagged:
            out.append(f"leg {k} (edge {eid}): {leg['collision_steps']} true-collision steps not flagged "
                       f"in the report")
        # the paths actually flown on the leg: its leg row (actual time filled in when the leg
        # ended; the last row when the mission ended on it) and its mid-leg rows; rejected
        # attempts (no actual time, not mid-leg) do not flag a collision
        rows = [p for p in res.log.paths if int(p.edge_id) == eid]
        flown = [p for p in rows if p.midleg or math.isfinite(float(p.actual_time))]
        if rows and not any(math.isfinite(float(p.actual_time)) for p in rows):
            flown.append(rows[-1])
        if flown and all(bool(p.valid) for p in flown):
            out.append(f"leg {k} (edge {eid}): true collision (min clearance "
                       f"{leg.get('min_clearance', math.nan):.1f} m) on paths all reported collision free")
    return out


def check_time_accounting(res: Any) -> list[str]:
    """Invariant 4: elapsed + remaining = budget; leg actual times sum to the elapsed time."""
    r = res.result
    budget = float(res.scenario.budget)
    out = []
    if not abs(r.elapsed_time + r.remaining_time - budget) <= _EPS * max(1.0, budget):
        out.append(f"elapsed {r.elapsed_time:.3f} + remaining {r.remaining_time:.3f} != budget {budget:.3f}")
    legs = [p for p in res.log.paths if math.isfinite(float(p.actual_time))]
    total = r.elapsed_time - res.log.between_legs(r.elapsed_time)
    tol = 1e-3 * max(1, len(legs))
    if r.success:
        if not abs(total - r.elapsed_time) <= tol:
            out.append(f"legs' actual times sum to {total:.3f} s, elapsed {r.elapsed_time:.3f} s")
    elif not total <= r.elapsed_time + tol:
        out.append(f"legs' actual times sum to {total:.3f} s > elapsed {r.elapsed_time:.3f} s")
    for p in legs:
        if not (p.flight_time >= 0 and p.task_time >= 0
                and abs(p.flight_time + p.task_time - p.actual_time) <= 1e-6):
            out.append(f"path row {p.route_id}.{p.call_no} edge {p.edge_id}: flight {p.flight_time} + task "
                       f"{p.task_time} != actual {p.actual_time}")
    return out


def check_replans_logged(res: Any) -> list[str]:
    """Invariant 5: the replans counter equals the Table 2 B rows flagged Replan."""
    flagged = sum(1 for p in res.log.paths if p.replan_flag)
    n = int(res.result.replans)
    return [] if flagged == n else [f"{n} replans counted, {flagged} Table 2 B rows flagged Replan"]


def check_invariants(res: Any) -> dict[str, list[str]]:
    """All invariants of one offline mission: ``{name: [break descriptions]}`` (empty lists = ok)."""
    return {"route_over_budget": check_route_budget(res), "no_stated_end": check_stated_end(res),
            "unflagged_collision": check_collisions_flagged(res),
            "time_accounting": check_time_accounting(res), "replans_logged": check_replans_logged(res)}
