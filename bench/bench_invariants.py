"""Benchmark: mission invariants over many seeded offline missions (issue 7 item 3).

Runs N offline missions (``core/offline.py``: the mission state machine against the real route
planner, path planner, world, sonar, estimator and vehicle cores) with seeds 1..N and checks the
four invariants of ``core/invariants.py`` on each:

  route_over_budget    no route executed whose time exceeds the remaining time
  no_stated_end        every mission ends at the destination or with a stated reason
  unflagged_collision  no leg flown on a path with a ground-truth collision unless flagged
  time_accounting      the final log accounts for every second of the budget

Scenario: by default the SMALL one (``core.invariants.small_scenario``: 10 WPs, 50 edges, 10 km
field, 5000 s budget, reduced planner settings, ~3-5 s CPU per mission); ``--paper`` runs the
paper's 6C scenario (40 WPs, 1320 edges, ~20 s CPU per mission). Target: 0 breaks over 1000
missions. Prints counts per invariant, missions with any ground-truth collision step (the
offline measurement; 0 is the target too), success share, CPU per mission. ``--quick``: 5
missions. ``--budget-s`` stops starting new missions after that many wall seconds (the count
run is then reported as such). Never fails on timing; exit 0 unless an invariant broke.
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import os
import sys
import time
from dataclasses import replace


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="mission invariants over seeded offline missions")
    ap.add_argument("--missions", type=int, default=200, help="number of missions (seeds first..first+N-1)")
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="5 missions")
    ap.add_argument("--paper", action="store_true", help="the paper's 6C scenario instead of the small one")
    ap.add_argument("--budget-s", type=float, default=280.0, help="wall-time limit [s] for starting missions")
    ap.add_argument("--verbose", action="store_true", help="one line per mission")
    a = ap.parse_args(argv)
    from auv_mission_manager.core.invariants import INVARIANTS, check_invariants, small_scenario
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph, run_offline_mission

    n = 5 if a.quick else max(int(a.missions), 1)
    if a.paper:
        from auv_mission_manager.mission_sim import default_graph_file
        sc = replace(DEFAULT_SCENARIO, graph_file=default_graph_file(), route_time_limit=120.0)
    else:
        sc = small_scenario()
    graph = load_mission_graph(sc)
    counts = {k: 0 for k in INVARIANTS}
    examples: dict[str, str] = {}
    done = ok = coll_missions = coll_steps = 0
    cpu0, wall0 = time.process_time(), time.perf_counter()
    print(f"bench_invariants: {n} missions of scenario {sc.name!r} ({len(graph.node_ids)} WPs, "
          f"{len(graph.edge_ids)} edges, budget {sc.budget:.0f} s), seeds {a.first_seed}..", flush=True)
    for i in range(n):
        if time.perf_counter() - wall0 > a.budget_s and not a.quick:
            print(f"  wall-time limit {a.budget_s:.0f} s reached after {done} missions", flush=True)
            break
        seed = a.first_seed + i
        r = run_offline_mission(sc, graph=graph, seed=seed)
        br = check_invariants(r)
        done += 1
        ok += bool(r.result.success)
        coll_missions += r.collision_steps > 0
        coll_steps += r.collision_steps
        for k, v in br.items():
            if v:
                counts[k] += 1
                examples.setdefault(k, f"seed {seed}: {v[0]}")
        if a.verbose or any(br.values()):
            print(f"  seed {seed:5d}: {'ok  ' if r.result.success else 'FAIL'} {r.result.reason[:60]:<60} "
                  f"collision steps {r.collision_steps:3d} holds {r.holds:3d} "
                  f"breaks {[k for k, v in br.items() if v]}", flush=True)
    cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print()
    print(f"{'figure':<52} {'measured':>12} {'target':>10}")
    print("-" * 78)
    print(f"{'missions run':<52} {done:12d} {'1000':>10}")
    for k in INVARIANTS:
        print(f"{'missions breaking ' + k:<52} {counts[k]:12d} {'0':>10}")
    print(f"{'missions with a ground-truth collision step':<52} {coll_missions:12d} {'0':>10}")
    print(f"{'  total collision steps (1 step = dt of sim time)':<52} {coll_steps:12d} {'':>10}")
    print(f"{'missions at the destination within budget':<52} {ok:12d} {'':>10}")
    print(f"{'CPU per mission [s] (process_time)':<52} {cpu / max(done, 1):12.2f} {'':>10}")
    print(f"{'wall [s] / load average (1 min)':<52} {f'{wall:.0f} / {load:.1f}':>12} {'':>10}")
    for k, e in examples.items():
        print(f"  first {k}: {e[:150]}")
    return 0 if not any(counts.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
