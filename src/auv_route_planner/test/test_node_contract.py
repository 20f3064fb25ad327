"""In-process contract test of the route_planner node's plan_route service (ROS_DOMAIN_ID 11)."""
import json
import math
import os
import time

import pytest

os.environ["ROS_DOMAIN_ID"] = "11"

import rclpy  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from auv_interfaces.msg import Route  # noqa: E402
from auv_interfaces.srv import PlanRoute  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from auv_route_planner.core.graph import write_geojson  # noqa: E402
from auv_route_planner.route_planner_node import RoutePlannerNode  # noqa: E402

import sys  # noqa: E402
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from route_planner_testlib import hand_graph  # noqa: E402

DOMAIN = 11


@pytest.fixture(scope="module")
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    yield context
    rclpy.try_shutdown(context=context)


def _start(ctx, graph_file):
    node = RoutePlannerNode(context=ctx, parameter_overrides=[
        Parameter("graph_file", value=str(graph_file)), Parameter("population", value=30),
        Parameter("iterations", value=30)])
    client_node = Node("route_planner_test_client", context=ctx)
    ex = MultiThreadedExecutor(num_threads=3, context=ctx)
    ex.add_node(node)
    ex.add_node(client_node)
    return node, client_node, ex


def _call(ex, client, req, timeout=20.0):
    fut = client.call_async(req)
    end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    assert fut.done(), "service call timed out"
    return fut.result()


def _req(start=1, target=4, budget=35.0, **kw):
    r = PlanRoute.Request()
    r.start_id, r.target_id, r.available_time = start, target, budget
    r.seed = -1
    for k, v in kw.items():
        setattr(r, k, v)
    return r


def test_service_contract(ctx, tmp_path):
    gfile = tmp_path / "hand.geojson"
    write_geojson(hand_graph(), gfile)
    node, cn, ex = _start(ctx, gfile)
    try:
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        got_routes, got_graph, got_rm = [], [], []
        cn.create_subscription(Route, "route", got_routes.append, qos)
        cn.create_subscription(MarkerArray, "route_planner/graph_markers", got_graph.append, qos)
        cn.create_subscription(MarkerArray, "route_planner/route_markers", got_rm.append, qos)
        cli = cn.create_client(PlanRoute, "plan_route")
        end = time.monotonic() + 10
        while not cli.service_is_ready() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        assert cli.service_is_ready()

        ok = _call(ex, cli, _req())
        assert ok.error_code == PlanRoute.Response.SUCCESS and ok.error_msg == ""
        assert list(ok.route.node_ids) == [1, 2, 3, 4] and ok.route.valid
        assert ok.route.priority == 9 and len(ok.route.tasks) == 3 and ok.route.route_id == 1
        assert len(ok.route.points) == 4 and len(ok.route.leg_times) == 3
        assert ok.route.route_time <= ok.route.available_time == 35.0
        assert ok.route.header.frame_id == "map"
        assert list(ok.fastest_route.node_ids) == [1, 4]
        assert ok.solver_used.startswith("bbo") and math.isnan(ok.optimality_gap)
        # the BBO's convergence (best cost per iteration, elitist: never up), for the report plots
        conv = list(ok.convergence)
        assert len(conv) > 1 and all(b <= a + 1e-12 for a, b in zip(conv, conv[1:])), conv

        ex_ok = _call(ex, cli, _req(solver="exact"))
        assert ex_ok.error_code == 0 and ex_ok.optimality_gap == 0.0 and ex_ok.solver_used == "exact"
        assert ex_ok.route.route_id == 2

        # re-plan from node 2 with the visited edge excluded and a measured override
        rp = _call(ex, cli, _req(start=2, budget=25.0, excluded_edge_ids=[101],
                                 override_edge_ids=[104], override_edge_times=[12.0]))
        assert rp.error_code == 0 and list(rp.route.node_ids) == [2, 3, 4]
        assert rp.route.leg_times[1] == pytest.approx(12.0)

        # optional tasks (hand graph, 25 s): 1-2-3-4 without the task of 105; tasks lists the two done
        op = _call(ex, cli, _req(budget=25.0, solver="exact", optional_tasks=True))
        assert op.error_code == 0 and list(op.route.edge_ids) == [101, 105, 104]
        assert [t.edge_id for t in op.route.tasks] == [101, 104] and op.route.priority == 8
        assert list(op.route.leg_times) == [10.0, 0.0, 10.0] and op.route.route_time == 20.0

        R = PlanRoute.Response
        bad = [
            (_req(start=99), R.UNKNOWN_NODE),
            (_req(target=99), R.UNKNOWN_NODE),
            (_req(start=4, target=4), R.INVALID_REQUEST),
            (_req(budget=0.0), R.INVALID_REQUEST),
            (_req(budget=-3.0), R.INVALID_REQUEST),
            (_req(budget=math.nan), R.INVALID_REQUEST),
            (_req(budget=math.inf), R.INVALID_REQUEST),
            (_req(excluded_edge_ids=[999]), R.UNKNOWN_EDGE),
            (_req(override_edge_ids=[999], override_edge_times=[1.0]), R.UNKNOWN_EDGE),
            (_req(override_edge_ids=[100, 101], override_edge_times=[1.0]), R.INVALID_REQUEST),
            (_req(override_edge_ids=[100], override_edge_times=[-1.0]), R.INVALID_REQUEST),
            (_req(solver="magic"), R.INVALID_REQUEST),
            (_req(time_limit=-1.0), R.INVALID_REQUEST),
            (_req(seed=-5), R.INVALID_REQUEST),
            (_req(start=4, target=1), R.UNREACHABLE),
            (_req(budget=5.0), R.NO_FEASIBLE_ROUTE),
        ]
        for req, code in bad:
            resp = _call(ex, cli, req)
            assert resp.error_code == code, (req, resp.error_code, resp.error_msg)
            assert resp.error_msg and not resp.route.valid and len(resp.route.node_ids) == 0
        nf = _call(ex, cli, _req(budget=5.0))
        assert list(nf.fastest_route.node_ids) == [1, 4] and not nf.fastest_route.valid
        # still serving after all the bad requests
        again = _call(ex, cli, _req())
        assert again.error_code == 0 and again.route.route_id == 5

        end = time.monotonic() + 5
        while (not got_routes or not got_graph or not got_rm) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        assert got_graph and any(m.ns == "graph_nodes" for m in got_graph[-1].markers)
        assert got_routes and got_routes[-1].route_id == 5
        assert got_rm and any(m.ns == "route" for m in got_rm[-1].markers)
        # the markers show the route on `route` whoever published it (the mission manager
        # publishes the routes it adopts; its own calls are queries)
        mission_route = Route(route_id=77, node_ids=[1, 4], valid=True)
        mission_route.points = [ok.route.points[0], ok.route.points[-1]]
        cn.create_publisher(Route, "route", qos).publish(mission_route)
        end = time.monotonic() + 5
        while time.monotonic() < end and len(next((m.points for m in got_rm[-1].markers if m.ns == "route"), [])) != 2:
            ex.spin_once(timeout_sec=0.1)
        line = next(m for m in got_rm[-1].markers if m.ns == "route")
        assert [(p.x, p.y) for p in line.points] == [(q.x, q.y) for q in mission_route.points]
    finally:
        ex.shutdown()
        node.destroy_node()
        cn.destroy_node()


def test_requests_with_seed_minus_one_draw_on_one_stream_seeded_at_start(ctx, tmp_path, monkeypatch):
    """Seed -1: each call draws on the node's one stream (seeded once from parameter ``seed``),
    so a re-plan of a similar problem is a new search, and a restarted node repeats the
    sequence; a seed >= 0 is that seed's search every time."""
    import auv_route_planner.route_planner_node as rpn
    starts = []                                   # the generator's state as each plan starts
    real = rpn.plan_route

    def spy(graph, req, cfg, rng, **kw):
        starts.append(rng.bit_generator.state["state"]["state"])
        return real(graph, req, cfg, rng, **kw)

    monkeypatch.setattr(rpn, "plan_route", spy)
    gfile = tmp_path / "hand.geojson"
    write_geojson(hand_graph(), gfile)
    for requests in ((_req(), _req(), _req(seed=7), _req(seed=7)), (_req(),)):
        node, cn, ex = _start(ctx, gfile)
        try:
            cli = cn.create_client(PlanRoute, "plan_route")
            end = time.monotonic() + 10
            while not cli.service_is_ready() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.1)
            for r in requests:
                assert _call(ex, cli, r).error_code == PlanRoute.Response.SUCCESS
        finally:
            ex.shutdown()
            node.destroy_node()
            cn.destroy_node()
    assert len(starts) == 5
    assert starts[0] != starts[1]          # the second -1 call goes on where the first ended
    assert starts[2] == starts[3]          # seed 7: the same search both times
    assert starts[4] == starts[0]          # restarted with the same seed: the same sequence


def test_bad_graph_file_answers_no_graph(ctx, tmp_path):
    bad = tmp_path / "bad.geojson"
    bad.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": 1}, "geometry": {"type": "Point", "coordinates": [0, 0]}},
        {"type": "Feature", "properties": {"id": 5, "startid": 1, "endid": 42},
         "geometry": {"type": "MultiLineString", "coordinates": [[[0, 0], [1, 1]]]}}]}))
    node, cn, ex = _start(ctx, bad)
    try:
        assert node.graph is None
        cli = cn.create_client(PlanRoute, "plan_route")
        end = time.monotonic() + 10
        while not cli.service_is_ready() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        resp = _call(ex, cli, _req())
        assert resp.error_code == PlanRoute.Response.NO_GRAPH
        assert str(bad) in resp.error_msg and "endid" in resp.error_msg
    finally:
        ex.shutdown()
        node.destroy_node()
        cn.destroy_node()
