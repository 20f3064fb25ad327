"""Two installed executables as OS processes on a private ROS_DOMAIN_ID: a service call and a
custom message cross process boundaries (the workspace-foundation contract).

The test calls `plan_route` on the `route_planner` process; the planner publishes the answer as
an `auv_interfaces/Route` on `route` (transient local), which the `sonar_sim` process consumes
to place obstacles on the route's legs, and `sonar_sim` publishes them as
`auv_interfaces/ObstacleTracks` on `sonar/ground_truth`.
"""
from __future__ import annotations

import math
import signal
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from auv_interfaces.msg import ObstacleTracks, Route
from auv_interfaces.srv import PlanRoute
from auv_mission_manager.bringup import Bringup, NodeSpec


def _spin_until(node, predicate, timeout: float, bringup: Bringup) -> None:
    deadline = node.get_clock().now().nanoseconds + int(timeout * 1e9)
    while not predicate():
        bringup.check_alive()
        assert node.get_clock().now().nanoseconds < deadline, "timed out"
        rclpy.spin_once(node, timeout_sec=0.1)


def test_service_and_custom_messages_between_processes(probe, ros_domain, log_dir):
    specs = [
        NodeSpec("auv_route_planner", "route_planner", params={"iterations": 60}),
        NodeSpec("auv_obstacle_sim", "sonar_sim", params={"obstacles_per_leg": 2, "seed": 4}),
    ]
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    routes: list[Route] = []
    truths: list[ObstacleTracks] = []
    probe.create_subscription(Route, "/route", routes.append, latched)
    probe.create_subscription(ObstacleTracks, "/sonar/ground_truth",
                              lambda m: truths.append(m) if m.tracks else None, 10)
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as bringup:
        bringup.wait_ready(probe, services=["/plan_route"], topics=["/sonar/ground_truth"], timeout=20.0)
        client = probe.create_client(PlanRoute, "/plan_route")
        assert client.wait_for_service(timeout_sec=10.0)
        req = PlanRoute.Request(start_id=1, target_id=40, available_time=10800.0, seed=1)
        # a request sent in the first moments after discovery can be lost under heavy load (the
        # response path not matched yet): like the mission manager, retry after a timeout
        for attempt in range(3):
            future = client.call_async(req)
            try:
                _spin_until(probe, future.done, 20.0, bringup)
                break
            except AssertionError:
                client.remove_pending_request(future)
                if attempt == 2:
                    raise
        resp = future.result()
        assert resp.error_code == PlanRoute.Response.SUCCESS, resp.error_msg
        assert resp.route.valid and resp.route.node_ids[0] == 1 and resp.route.node_ids[-1] == 40
        assert resp.route.route_time <= 10800.0

        _spin_until(probe, lambda: bool(routes) and bool(truths), 20.0, bringup)
        assert list(routes[-1].node_ids) == list(resp.route.node_ids)
        truth = truths[-1]
        assert len(truth.tracks) >= 2
        assert all(math.isfinite(t.position.x) and t.radius > 0 for t in truth.tracks)


def test_route_request_asks_a_running_route_planner_and_prints_its_answer(probe, ros_domain, log_dir):
    """``route_request``, the plan_route client of a graph started by hand (no ros2 CLI here):
    a route (exit 0), the node's refusal of an unknown node (exit 2, its message), a budget no
    route fits (exit 1), no server (exit 2, says so), and a node without a graph (exit 2)."""
    import json
    import subprocess

    from auv_mission_manager.bringup import executable_path
    specs = [NodeSpec("auv_route_planner", "route_planner", params={"iterations": 60})]
    exe = str(executable_path("auv_route_planner", "route_request"))
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as bringup:
        bringup.wait_ready(probe, services=["/plan_route"], timeout=20.0)

        def run(*args):
            return subprocess.run([exe, *args], capture_output=True, text=True, timeout=90, env=bringup.env)
        ok = run("--start", "1", "--target", "40", "--budget", "10800", "--seed", "1", "--json")
        assert ok.returncode == 0, ok.stdout + ok.stderr
        r = json.loads(ok.stdout)
        assert r["status"] == "SUCCESS" and r["route"][0] == 1 and r["route"][-1] == 40
        assert r["route_time"] <= 10800.0 and r["priority"] > 0 and r["valid"]
        # the keys of plan_route --json (the planner in-process on the same graph file)
        from auv_route_planner.core.graph import load_geojson
        from auv_route_planner.core.planner import plan_route, RouteRequest
        from auv_route_planner.route_planner_node import default_graph_file
        local = plan_route(load_geojson(default_graph_file()), RouteRequest(1, 40, 10800.0)).to_dict()
        assert set(r) == set(local) and set(r["fastest"]) == set(local["fastest"])
        assert r["tasks"] == len(r["task_edges"]) and r["fastest"]["route"] == local["fastest"]["route"]
        assert r["iterations"] == 60 and r["cost"] is None    # the message does not carry the cost
        # a query is not published on "route" (sonar_sim placed obstacles on every answer's legs,
        # and the vehicle's listeners took it for the route flown); --publish asks for that
        routes = []
        probe.create_subscription(Route, "/route", routes.append, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert routes == [], "a query was published on route"
        pub = run("--start", "1", "--target", "40", "--budget", "10800", "--seed", "1", "--json", "--publish")
        assert pub.returncode == 0, pub.stdout + pub.stderr
        end = time.monotonic() + 10.0
        while not routes and time.monotonic() < end:
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert routes and list(routes[-1].node_ids) == json.loads(pub.stdout)["route"]
        bad = run("--start", "1", "--target", "999", "--budget", "10800")
        assert bad.returncode == 2 and bad.stdout.startswith("UNKNOWN_NODE: "), bad.stdout + bad.stderr
        short = run("--start", "1", "--target", "40", "--budget", "10")
        assert short.returncode == 1 and short.stdout.startswith("NO_FEASIBLE_ROUTE: "), short.stdout + short.stderr
        # ROS arguments as ros2 run passes them: the planner of another namespace (none there)
        other = run("--start", "1", "--target", "40", "--budget", "100", "--server-timeout", "1",
                    "--ros-args", "-r", "__ns:=/auv9")
        assert other.returncode == 2 and "no /auv9/plan_route service within 1 s" in other.stderr, other.stderr
        bringup.check_alive()
    # the node stopped: no server (or, while DDS still lists the stopped participant, no answer;
    # a fresh-clone CI run met that once and outlived the old 60 s default --timeout)
    gone = subprocess.run([exe, "--start", "1", "--target", "40", "--budget", "100", "--server-timeout", "1",
                           "--timeout", "10"], capture_output=True, text=True, timeout=60, env=bringup.env)
    assert gone.returncode == 2, gone.stdout + gone.stderr
    assert ("no /plan_route service within 1 s" in gone.stderr
            or "no answer from /plan_route within 10 s" in gone.stderr), gone.stderr
    # a node whose graph file did not load answers NO_GRAPH: a setup error, exit 2 like bad input
    bad_graph = log_dir / "broken.geojson"
    bad_graph.write_text('{"type": "FeatureCollection", "features": [')
    specs = [NodeSpec("auv_route_planner", "route_planner", params={"graph_file": str(bad_graph)})]
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir / "broken") as bringup:
        bringup.wait_ready(probe, services=["/plan_route"], timeout=20.0)
        nog = subprocess.run([exe, "--start", "1", "--target", "40", "--budget", "100"],
                             capture_output=True, text=True, timeout=90, env=bringup.env)
        assert nog.returncode == 2 and nog.stdout.startswith("NO_GRAPH: "), nog.stdout + nog.stderr
        assert "bad JSON" in nog.stdout, nog.stdout


def test_a_running_node_refuses_a_parameter_change_it_would_not_apply(probe, ros_domain, log_dir):
    """The nodes read their parameters at start-up: a set_parameters call (``ros2 param set``) on
    a running node is refused with the reason (it was accepted and had no effect); use_sim_time,
    which rclpy's time source follows, is still taken."""
    from rcl_interfaces.msg import Parameter as ParamMsg, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters
    specs = [NodeSpec("auv_route_planner", "route_planner", params={"iterations": 60})]
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as bringup:
        bringup.wait_ready(probe, services=["/route_planner/set_parameters"], timeout=20.0)
        setp = probe.create_client(SetParameters, "/route_planner/set_parameters")
        getp = probe.create_client(GetParameters, "/route_planner/get_parameters")
        assert setp.wait_for_service(timeout_sec=10.0) and getp.wait_for_service(timeout_sec=10.0)

        def call(client, req):
            # the first calls after discovery can lose their answer under load: ask again
            for attempt in range(3):
                f = client.call_async(req)
                try:
                    _spin_until(probe, f.done, 15.0, bringup)
                    return f.result()
                except AssertionError:
                    client.remove_pending_request(f)
                    if attempt == 2:
                        raise
        pop = ParamMsg(name="population", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=40))
        sim = ParamMsg(name="use_sim_time", value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=False))
        res = call(setp, SetParameters.Request(parameters=[pop, sim])).results
        assert not res[0].successful and "population: read when the node starts" in res[0].reason, res[0]
        assert res[1].successful, res[1]
        got = call(getp, GetParameters.Request(names=["population"])).values
        assert got[0].integer_value != 40                       # unchanged
        bringup.check_alive()


def test_sigint_during_a_plan_stops_path_planner_cleanly(probe, ros_domain, log_dir):
    """SIGINT while ``plan_path`` computes (a plan of about 3 s here, 10-20 s on a loaded
    machine): the search ends at its next iteration on its pool thread before the node is
    destroyed, and the process exits 0 without an error line, well within ``EXIT_LIMIT`` (it
    used to log "internal error: InvalidHandle ... destruction was requested" and an unretrieved
    exception; then it finished the plan first, and a loaded CI machine met the exit limit)."""
    from auv_common.node_main import EXIT_LIMIT
    from geometry_msgs.msg import Point
    from std_msgs.msg import Bool

    from auv_interfaces.srv import PlanPath

    spec = NodeSpec("auv_path_planner", "path_planner",
                    params={"population": 1000, "iterations": 1000})
    busy: list[bool] = []
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.create_subscription(Bool, "/path_planner/busy", lambda m: busy.append(m.data), latched)
    with Bringup([spec], domain_id=ros_domain, log_dir=log_dir) as bringup:
        bringup.wait_ready(probe, services=["/plan_path"], timeout=20.0)
        client = probe.create_client(PlanPath, "/plan_path")
        assert client.wait_for_service(timeout_sec=10.0)
        req = PlanPath.Request(start=Point(x=0.0, y=0.0, z=10.0), goal=Point(x=6000.0, y=4000.0, z=30.0))
        client.call_async(req)
        _spin_until(probe, lambda: bool(busy) and busy[-1], 20.0, bringup)
        t0 = time.monotonic()
        code = bringup.kill("path_planner", sig=signal.SIGINT, timeout=60.0)
        took = time.monotonic() - t0
        rclpy.spin_once(probe, timeout_sec=0.1)
        text = (log_dir / "path_planner.log").read_text(errors="replace")
    assert busy[-1], "the plan (about 3 s) ended before the SIGINT: nothing was tested"
    assert code == 0, text[-2000:]
    assert took < EXIT_LIMIT / 2, f"path_planner took {took:.1f} s to stop on SIGINT"
    assert "[ERROR]" not in text and "never retrieved" not in text and "Traceback" not in text, text[-2000:]


def _sigterm_during_a_route_request(probe, ros_domain, log_dir, params: dict, request: list[str],
                                    kill_timeout: float):
    """route_planner (``params``) answering ``route_request <request> --timeout 200`` in a process:
    SIGTERM once the request is received; returns (exit code, seconds from the signal to the
    exit, the client's (returncode, stdout, stderr), route_planner's log)."""
    import subprocess

    from auv_mission_manager.bringup import executable_path
    spec = NodeSpec("auv_route_planner", "route_planner", params=params)
    with Bringup([spec], domain_id=ros_domain, log_dir=log_dir) as bringup:
        bringup.wait_ready(probe, services=["/plan_route"], timeout=20.0)
        # --server-timeout 60: on a loaded machine the client's own discovery of the service can
        # take longer than its 10 s default (then it exits 2, and the wait below ends with its output)
        client = subprocess.Popen([str(executable_path("auv_route_planner", "route_request")), *request,
                                   "--server-timeout", "60", "--timeout", "200"], stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=bringup.env)
        try:
            # the request seen by the planner's line for it. A fresh client's first request can
            # be lost right after discovery (a CI run on a loaded machine saw none in 90 s);
            # route_request sends it again after max(--time-limit, 10 s) + 5 s = 125 s here
            log = log_dir / "route_planner.log"

            def seen() -> bool:
                return "plan_route request" in log.read_text(errors="replace")
            _spin_until(probe, lambda: seen() or client.poll() is not None, 180.0, bringup)
            if not seen():
                out, err = client.communicate(timeout=10.0)
                raise AssertionError(f"route_request exited {client.returncode} before its request "
                                     f"was received: {out}{err}")
            t0 = time.monotonic()
            code = bringup.kill("route_planner", sig=signal.SIGTERM, timeout=kill_timeout)
            took = time.monotonic() - t0
            out, err = client.communicate(timeout=120.0)     # it sees the server gone (DDS lease)
        finally:
            if client.poll() is None:
                client.kill()
                client.wait()
        text = (log_dir / "route_planner.log").read_text(errors="replace")
    return code, took, (client.returncode, out, err), text


def test_sigterm_during_a_long_route_search_ends_it_and_a_client_is_not_left_waiting(probe, ros_domain, log_dir):
    """SIGTERM while ``plan_route`` searches with a 120 s time limit: the search ends at its next
    iteration and the process exits within seconds (it used to run to the time limit, deaf to the
    signal: up to 3600 s); ``route_request`` then has the route found so far (solver
    ``...(stopped)``) or says the server went away, instead of waiting for its ``--timeout``."""
    code, took, (rc, out, err), text = _sigterm_during_a_route_request(
        probe, ros_domain, log_dir, {"iterations": 100000},
        ["--start", "1", "--target", "40", "--budget", "10800", "--solver", "bbo", "--time-limit", "120"], 60.0)
    assert code == 0, text[-2000:]
    assert took < 15.0, f"route_planner took {took:.1f} s to stop on SIGTERM"
    assert (rc == 0 and "(stopped)" in out) or (rc == 2 and "went away before it answered" in err), (rc, out, err)


def test_sigterm_during_an_exact_solve_ends_the_process_after_the_exit_limit(probe, ros_domain, log_dir, tmp_path):
    """SIGTERM while ``plan_route`` runs an exact (HiGHS) solve with a 120 s limit on a 100-node
    graph (HiGHS is 6 % from its bound after 30 s there: it does not finish within the limit):
    HiGHS cannot be told to stop, so the process ends ``EXIT_LIMIT`` s after the shutdown with one
    error line, exit 128 + SIGTERM (it used to run to the solver's time limit, up to 3600 s)."""
    import numpy as np

    from auv_common.node_main import EXIT_LIMIT
    from auv_route_planner.core.generate import make_paper_graph
    from auv_route_planner.core.graph import write_geojson
    graph = tmp_path / "g100.geojson"
    write_geojson(make_paper_graph(100, np.random.default_rng(3)), graph)
    code, took, _, text = _sigterm_during_a_route_request(
        probe, ros_domain, log_dir, {"graph_file": str(graph)},
        ["--start", "1", "--target", "100", "--budget", "20000", "--solver", "exact", "--time-limit", "120"], 90.0)
    assert code == 128 + signal.SIGTERM, text[-2000:]
    assert EXIT_LIMIT <= took < EXIT_LIMIT + 15.0, f"route_planner took {took:.1f} s to stop on SIGTERM"
    assert "after SIGTERM: exiting without finishing the work in progress" in text, text[-2000:]
