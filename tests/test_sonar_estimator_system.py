"""Multi-process system tests of auv_obstacle_sim.

The installed ``sonar_sim`` and ``obstacle_estimator`` executables run as OS processes on a
private ROS_DOMAIN_ID (31..33, this package's range), with sim time. The test side publishes
``/clock`` and ``odom`` (a stationary vehicle in front of a scenario file's obstacles) and checks
that the estimator's confirmed tracks match ``sonar/ground_truth`` within tolerance. A second
test adds ``vehicle_sim`` (which drives /clock itself) and places the obstacles from a ``route``.
Every wait is bounded by a timeout; the processes are always killed in a ``finally``.
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy
from auv_interfaces.msg import ObstacleTracks, Route, SonarContacts
from geometry_msgs.msg import Point
from nav_msgs.msg import Odometry, Path as PathMsg
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.system

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "ros2_ws" / "install" / "auv_obstacle_sim"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
SENSOR = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


def _exe(name: str) -> Path:
    p = INSTALL / "lib" / "auv_obstacle_sim" / name
    if not p.is_file():
        pytest.fail(f"{p} is not installed (run make build)")
    return p


class Procs:
    """Started node processes; all killed (process group) on close."""

    def __init__(self, domain: int, log_dir: Path) -> None:
        self.env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                        PYTHONUNBUFFERED="1")
        self.log_dir = log_dir
        self.procs: dict[str, tuple[subprocess.Popen, Path]] = {}

    def start(self, exe: str, params: dict) -> None:
        cfg = INSTALL / "share" / "auv_obstacle_sim" / "config" / f"{exe}.yaml"
        args = [str(_exe(exe)), "--ros-args", "--params-file", str(cfg)]
        for k, v in params.items():
            args += ["-p", f"{k}:={v}"]
        log = self.log_dir / f"{exe}.log"
        fh = open(log, "w")
        self.procs[exe] = (subprocess.Popen(args, env=self.env, stdout=fh, stderr=subprocess.STDOUT,
                                            start_new_session=True), log)

    def check_alive(self) -> None:
        for name, (p, log) in self.procs.items():
            if p.poll() is not None:
                tail = log.read_text().splitlines()[-20:]
                pytest.fail(f"{name} died with {p.returncode}:\n" + "\n".join(tail))

    def close(self) -> None:
        for p, _ in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        for p, _ in self.procs.values():
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=5.0)


@pytest.fixture
def ros(request, tmp_path):
    """(context, node, executor, Procs) on a private domain; everything torn down afterwards."""
    domain = request.param
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node(f"sys_test_{uuid.uuid4().hex[:6]}", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    procs = Procs(domain, tmp_path)
    try:
        yield ctx, node, ex, procs
    finally:
        procs.close()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _spin_until(ex, procs, predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        procs.check_alive()
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        ex.spin_once(timeout_sec=0.02)


def _match(tracks: ObstacleTracks, truth: ObstacleTracks, tol: float) -> dict[int, int]:
    """Truth id -> id of a confirmed track within ``tol`` metres (nearest)."""
    out = {}
    for tr in truth.tracks:
        p = np.array([tr.position.x, tr.position.y, tr.position.z])
        best, best_d = None, tol
        for et in tracks.tracks:
            if not et.confirmed:
                continue
            d = np.linalg.norm(np.array([et.position.x, et.position.y, et.position.z]) - p)
            if d < best_d:
                best, best_d = et.track_id, d
        if best is not None:
            out[tr.track_id] = best
    return out


@pytest.mark.parametrize("ros", [31], indirect=True)
def test_sonar_and_estimator_processes_track_the_ground_truth(ros, tmp_path):
    ctx, node, ex, procs = ros
    scenario = {"version": 1, "obstacles": [
        {"id": 1, "kind": "static_known", "position": [70.0, -15.0, 50.0], "radius": 4.0},
        {"id": 2, "kind": "static_uncertain", "position": [100.0, 20.0, 52.0], "radius": 6.0,
         "radius_sigma": 0.5},
        {"id": 3, "kind": "moving", "position": [90.0, 0.0, 48.0], "velocity": [0.0, 0.4, 0.0],
         "radius": 3.0, "position_sigma_rate": 0.05},
    ]}
    sc = tmp_path / "scenario.json"
    sc.write_text(json.dumps(scenario))
    procs.start("sonar_sim", {"scenario_file": str(sc), "seed": 3, "ping_rate": 2.0,
                              "clutter_rate": 0.3, "use_sim_time": True})
    procs.start("obstacle_estimator", {"use_sim_time": True})

    clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    odom_pub = node.create_publisher(Odometry, "odom", 10)
    tracks: list[ObstacleTracks] = []
    truth: list[ObstacleTracks] = []
    contacts: list[SonarContacts] = []
    node.create_subscription(ObstacleTracks, "obstacles/tracks", tracks.append, 10)
    node.create_subscription(ObstacleTracks, "sonar/ground_truth", truth.append, 10)
    node.create_subscription(SonarContacts, "sonar/contacts", contacts.append, SENSOR)
    sim = {"t": 0.0}

    def tick():
        sim["t"] += 0.1   # 5x real time at 50 Hz
        sec = int(sim["t"])
        stamp = rclpy.time.Time(seconds=sec, nanoseconds=int((sim["t"] - sec) * 1e9)).to_msg()
        clock_pub.publish(Clock(clock=stamp))
        od = Odometry()
        od.header.stamp = stamp
        od.header.frame_id = "map"
        od.child_frame_id = "base_link"
        od.pose.pose.position = Point(x=0.0, y=0.0, z=50.0)
        od.pose.pose.orientation.w = 1.0   # heading north, level
        odom_pub.publish(od)

    node.create_timer(0.02, tick)   # test node on wall time

    def matched():
        if not tracks or not truth:
            return False
        return len(_match(tracks[-1], truth[-1], 3.0)) == 3

    _spin_until(ex, procs, matched, 90.0, "3 confirmed tracks within 3 m of the ground truth")
    first = _match(tracks[-1], truth[-1], 3.0)
    # keep tracking for a while: same ids, still within tolerance, no false confirmed tracks; 60
    # more pings (30 s of sim time) so that the moving track's velocity has settled (six runs: after
    # 20 the 12 s old track's vy was 0.10-0.43 m/s for 0.4, and failed a CI run; after 60 0.34-0.40)
    n0 = len(tracks)
    _spin_until(ex, procs, lambda: len(tracks) >= n0 + 60, 60.0, "60 more track messages")
    last = _match(tracks[-1], truth[-1], 3.0)
    assert last == first
    confirmed = [t for t in tracks[-1].tracks if t.confirmed]
    assert len(confirmed) <= 4          # at most one clutter-born track at a time
    moving = next(t for t in tracks[-1].tracks if t.track_id == first[3])
    assert abs(moving.velocity.y - 0.4) < 0.25 and moving.radius == pytest.approx(3.0, abs=1.5)
    assert tracks[-1].pings_dropped == 0 and tracks[-1].pings_processed >= 20
    assert contacts and contacts[-1].header.frame_id == "sonar" and contacts[-1].world_frame_id == "map"
    assert all(math.isfinite(c.range) for m in contacts for c in m.contacts)


@pytest.mark.parametrize("ros", [32], indirect=True)
def test_vehicle_sim_drives_clock_and_route_places_obstacles(ros):
    ctx, node, ex, procs = ros
    procs.start("vehicle_sim", {"initial_position": "[0.0, 0.0, 40.0]", "time_scale": 50.0})
    procs.start("sonar_sim", {"seed": 5, "obstacles_per_leg": 4, "scenario_kind": "moving",
                              "use_sim_time": True})
    procs.start("obstacle_estimator", {"use_sim_time": True})
    path_pub = node.create_publisher(PathMsg, "local_path", LATCHED)
    route_pub = node.create_publisher(Route, "route", LATCHED)
    odoms: list[Odometry] = []
    truth: list[ObstacleTracks] = []
    tracks: list[ObstacleTracks] = []
    clocks: list[Clock] = []
    node.create_subscription(Odometry, "odom", odoms.append, 10)
    node.create_subscription(ObstacleTracks, "sonar/ground_truth", truth.append, 10)
    node.create_subscription(ObstacleTracks, "obstacles/tracks", tracks.append, 10)
    node.create_subscription(Clock, "/clock", clocks.append,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    route = Route(route_id=1, node_ids=[1, 2], edge_ids=[7],
                  points=[Point(x=0.0, y=0.0, z=40.0), Point(x=1500.0, y=0.0, z=40.0)],
                  leg_times=[500.0], route_time=500.0, available_time=1000.0, valid=True)
    route_pub.publish(route)
    path = PathMsg()
    path.header.frame_id = "map"
    for x in np.linspace(0.0, 1500.0, 16):
        ps = PoseStamped()
        ps.header.frame_id = "map"
        ps.pose.position = Point(x=float(x), y=0.0, z=40.0)
        ps.pose.orientation.w = 1.0
        path.poses.append(ps)
    path_pub.publish(path)
    _spin_until(ex, procs, lambda: len(clocks) > 5 and len(odoms) > 5, 30.0, "/clock and odom")
    _spin_until(ex, procs, lambda: any(len(m.tracks) == 4 for m in truth), 30.0,
                "4 obstacles placed on the route leg")
    # the vehicle flies the path at 3 m/s of sim time
    _spin_until(ex, procs, lambda: odoms[-1].pose.pose.position.x > 200.0, 60.0, "the vehicle to move")
    o1 = odoms[-1]
    _spin_until(ex, procs, lambda: odoms[-1].header.stamp.sec >= o1.header.stamp.sec + 20, 30.0, "20 s")
    o2 = odoms[-1]
    dt = (o2.header.stamp.sec + o2.header.stamp.nanosec * 1e-9) - (o1.header.stamp.sec + o1.header.stamp.nanosec * 1e-9)
    dx = o2.pose.pose.position.x - o1.pose.pose.position.x
    assert dx / dt == pytest.approx(3.0, rel=0.05)
    assert o2.header.frame_id == "map" and o2.child_frame_id == "base_link"
    assert all(abs(o.pose.pose.position.y) < 1e-6 for o in odoms)
    # the estimator runs on the sim time and publishes tracks with counters
    _spin_until(ex, procs, lambda: bool(tracks) and tracks[-1].pings_processed > 10, 60.0, "tracks")
    assert tracks[-1].pings_dropped == 0
