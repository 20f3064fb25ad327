"""Load benchmark (issue 7 item 4): the real obstacle_estimator and route_planner under load.

1. Sonar load: this script publishes ``sonar/contacts`` (auv_interfaces/SonarContacts, sensor-data
   QoS as sonar_sim) at ``--rate`` (default 50 Hz) with ``--contacts`` (default 100) contacts a
   ping, for ``--duration`` (default 60 s) of wall time, into the installed obstacle_estimator
   process (wall clock, ``use_sim_time: false``). The contacts are 100 static obstacles seen from
   a slowly moving sensor, with range/bearing noise, so the tracker associates and updates 100
   tracks a ping. Measured: ping -> ``obstacles/tracks`` latency (receipt wall time minus the
   ping stamp, which the estimator carries as the tracks' stamp) p50/p95/p99; pings published vs
   processed (the estimator's ``pings_processed``), its ``pings_dropped`` / ``contacts_dropped``
   counters, pings lost on the way (best effort); estimator RSS at start / end.
2. Route burst: ``--requests`` (default 20) ``plan_route`` requests sent at once (call_async)
   into the installed route_planner on the paper's mission graph (40 WPs, 1320 edges, budget
   10800 s, BBO 150 x 300), while the sonar load runs. Measured: request -> response latency
   p50/p95/p99 (the planner serves one request at a time: the latency includes the queue), the
   planner's own planning_time, error codes; route_planner RSS at start / end.
   Requests still unanswered ``max(30, 6 x requests)`` s after the load are counted as lost
   (measured: with the services' default QoS, depth 10, half of 20 simultaneous requests are
   never answered).
3. No crash: both processes alive at the end (``Bringup.check_alive``).

Baseline/targets (issue 7): no crash, no unbounded memory (RSS end/start), dropped counts
reported. ``--quick``: 15 s of sonar load, 5 route requests (< 60 s). Never fails on timing.
"""
from __future__ import annotations

import _bench_env  # noqa: F401  (first: a clear error outside the built workspace)

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def pct(x, q) -> float:
    return float(np.percentile(np.asarray(x, float), q)) if len(x) else math.nan


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="15 s load, 5 route requests")
    ap.add_argument("--rate", type=float, default=50.0, help="sonar pings per second [Hz]")
    ap.add_argument("--contacts", type=int, default=100, help="contacts per ping")
    ap.add_argument("--duration", type=float, default=60.0, help="wall seconds of sonar load")
    ap.add_argument("--requests", type=int, default=20, help="concurrent plan_route requests")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    if a.quick:
        a.duration, a.requests = 15.0, 5

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    from auv_interfaces.msg import ObstacleTracks, SonarContact, SonarContacts
    from auv_interfaces.srv import PlanRoute
    from auv_mission_manager.bringup import Bringup, DomainClaim, NodeSpec, installed_config, rss_mb
    from auv_mission_manager.mission_sim import default_graph_file

    gfile = default_graph_file()
    tmp = Path(tempfile.mkdtemp(prefix="bench_load_"))
    specs = [NodeSpec("auv_obstacle_sim", "obstacle_estimator", str(installed_config("auv_obstacle_sim", "obstacle_estimator.yaml")),
                      {"use_sim_time": False}),
             NodeSpec("auv_route_planner", "route_planner", str(installed_config("auv_route_planner", "route_planner.yaml")),
                      {"graph_file": gfile, "seed": a.seed, "use_sim_time": False})]
    rng = np.random.default_rng(a.seed)
    n = a.contacts
    # static obstacles ahead of a sensor moving north at 2 m/s
    obs = np.column_stack([rng.uniform(100.0, 350.0, n), rng.uniform(-250.0, 250.0, n), rng.uniform(20.0, 60.0, n)])
    radii = rng.uniform(5.0, 20.0, n)
    print(f"load average at start: {os.getloadavg()}")
    print(f"sonar: {a.rate:g} Hz x {n} contacts for {a.duration:g} s; route burst: {a.requests} requests; logs {tmp}",
          flush=True)
    with DomainClaim() as dom:
        rclpy.init(domain_id=dom.id)
        try:
            with Bringup(specs, domain_id=dom.id, log_dir=tmp) as b:
                node = rclpy.create_node("bench_load")
                b.wait_ready(node, services=["/plan_route"], timeout=60.0)
                pub = node.create_publisher(SonarContacts, "sonar/contacts", qos_profile_sensor_data)
                lat, last_tracks = [], {}

                def on_tracks(m):
                    st = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
                    lat.append(time.time() - st)
                    last_tracks["m"] = m
                node.create_subscription(ObstacleTracks, "obstacles/tracks", on_tracks,
                                         QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
                cli = node.create_client(PlanRoute, "plan_route")
                assert cli.wait_for_service(timeout_sec=30.0)
                t_match = time.monotonic() + 20.0
                while pub.get_subscription_count() == 0 and time.monotonic() < t_match:
                    rclpy.spin_once(node, timeout_sec=0.1)
                ex = SingleThreadedExecutor()
                ex.add_node(node)
                rss0 = {k: rss_mb(b.pid(k)) for k in b.processes}
                sent = {"pings": 0, "late": 0}
                t0 = time.monotonic()
                period = 1.0 / a.rate

                def ping():
                    k = sent["pings"]
                    t = time.monotonic() - t0
                    pos = np.array([2.0 * t, 0.0, 40.0])
                    rel = obs - pos
                    rng_ = np.linalg.norm(rel, axis=1) + rng.normal(0, 1.0, n)
                    brg = np.arctan2(rel[:, 1], rel[:, 0]) + rng.normal(0, 0.005, n)
                    elv = np.arcsin(np.clip(-rel[:, 2] / np.linalg.norm(rel, axis=1), -1, 1))
                    m = SonarContacts()
                    now = time.time()
                    m.header.stamp.sec = int(now)
                    m.header.stamp.nanosec = int((now - int(now)) * 1e9)
                    m.header.frame_id = "base_link"
                    m.ping_id = k + 1
                    m.sensor_pose.position.x, m.sensor_pose.position.y, m.sensor_pose.position.z = map(float, pos)
                    m.sensor_pose.orientation.w = 1.0
                    m.world_frame_id = "map"
                    m.max_range, m.horizontal_fov, m.vertical_fov = 600.0, 2 * math.pi, math.pi
                    m.contacts = [SonarContact(range=float(rng_[i]), bearing=float(brg[i]), elevation=float(elv[i]),
                                               radius=float(radii[i]), range_sigma=1.0, bearing_sigma=0.005,
                                               elevation_sigma=0.005, radius_sigma=1.0, intensity=0.8)
                                  for i in range(n)]
                    pub.publish(m)
                    sent["pings"] += 1

                futures, t_sent, t_done = [], [], {}
                burst_at = t0 + 0.3 * a.duration
                next_ping = t0
                while True:
                    now = time.monotonic()
                    if now - t0 >= a.duration:
                        break
                    if now >= next_ping:
                        if now - next_ping > period:
                            sent["late"] += 1
                        ping()
                        next_ping += period
                        if now - next_ping > 5 * period:          # the publisher fell behind: skip
                            next_ping = now
                    if not futures and now >= burst_at:
                        for i in range(a.requests):
                            req = PlanRoute.Request(start_id=1, target_id=40, available_time=10800.0,
                                                    seed=a.seed + i)
                            f = cli.call_async(req)
                            t_sent.append(time.monotonic())
                            f.add_done_callback(lambda _f, i=i: t_done.setdefault(i, time.monotonic()))
                            futures.append(f)
                    ex.spin_once(timeout_sec=max(0.0, min(next_ping - time.monotonic(), 0.005)))
                t_load = time.monotonic() - t0
                # let the estimator drain and the route burst finish
                t_end = time.monotonic() + max(30.0, 6.0 * a.requests)
                while time.monotonic() < t_end and not (futures and all(f.done() for f in futures)):
                    ex.spin_once(timeout_sec=0.1)
                t_drain = time.monotonic() + 3.0
                while time.monotonic() < t_drain:
                    ex.spin_once(timeout_sec=0.1)
                b.check_alive()
                rss1 = {k: rss_mb(b.pid(k)) for k in b.processes}
                route_lat = [t_done[i] - t_sent[i] for i in range(len(futures)) if i in t_done]
                plans = [f.result() for f in futures if f.done() and f.result() is not None]
                ex.remove_node(node)
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
    m = last_tracks.get("m")
    processed = int(m.pings_processed) if m else 0
    print()
    print(f"{'figure':<46}{'measured':>16}   target / baseline")
    print(f"{'sonar pings published (achieved rate)':<46}{sent['pings']:>9d} ({sent['pings'] / t_load:5.1f} Hz)   {a.rate:g} Hz")
    print(f"{'pings processed by the estimator':<46}{processed:>16d}   = published")
    print(f"{'pings lost in transport (best effort)':<46}{sent['pings'] - processed - (int(m.pings_dropped) if m else 0):>16d}   reported")
    print(f"{'estimator pings_dropped / contacts_dropped':<46}{(int(m.pings_dropped) if m else -1):>8d} / {(int(m.contacts_dropped) if m else -1):<6d}   0 / 0 (valid input)")
    print(f"{'tracks in the last message':<46}{(len(m.tracks) if m else 0):>16d}   {n} obstacles")
    print(f"{'ping -> tracks latency p50 / p95 / p99 [ms]':<46}{1e3 * pct(lat, 50):>5.1f} / {1e3 * pct(lat, 95):5.1f} / {1e3 * pct(lat, 99):5.1f}   (none named)")
    print(f"{'tracks messages received':<46}{len(lat):>16d}")
    print(f"{'plan_route answered / sent':<46}{len(route_lat):>9d} / {len(futures):<5d}   all")
    print(f"{'plan_route latency p50 / p95 / p99 [s]':<46}{pct(route_lat, 50):>5.2f} / {pct(route_lat, 95):5.2f} / {pct(route_lat, 99):5.2f}   (queue: one at a time)")
    pt = [p.planning_time for p in plans]
    print(f"{'plan_route planning_time mean / max [s]':<46}{(np.mean(pt) if pt else math.nan):>8.2f} / {(max(pt) if pt else math.nan):<6.2f}")
    print(f"{'plan_route error codes':<46}{str(sorted({int(p.error_code) for p in plans})):>16}   [0]")
    for k in rss0:
        print(f"{'RSS ' + k + ' start -> end [MB]':<46}{rss0[k]:>7.1f} -> {rss1[k]:<6.1f}   bounded")
    print(f"{'crash':<46}{'none':>16}   none")
    print(f"load average at end: {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
