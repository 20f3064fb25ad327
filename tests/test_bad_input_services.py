"""Bad-input rows R1..R15 (PlanRoute) and P1..P9 (PlanPath) of docs/reliability.md.

Each row is one bad request sent through the real service of an in-process node; the test asserts
the error code and the message text, then that the node still answers a good request.
"""
from __future__ import annotations

import math
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness, write_small_graph  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402

from auv_interfaces.srv import PlanPath, PlanRoute  # noqa: E402

R = PlanRoute.Response
P = PlanPath.Response


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    gfile = write_small_graph(tmp_path_factory.mktemp("graph"))
    with Harness() as h:
        h.add_planners(gfile, route={"population": 20, "iterations": 20, "speed": 1.0},
                       path={"population": 10, "iterations": 5, "keep": 2, "refine_iterations": 1,
                             "replan_checks": False})
        yield h


def route_req(**kw) -> PlanRoute.Request:
    r = PlanRoute.Request(start_id=1, target_id=5, available_time=1000.0, seed=-1)
    for k, v in kw.items():
        setattr(r, k, v)
    return r


#: row -> (request fields, expected code, text in error_msg)
ROUTE_ROWS = {
    "R1_start_unknown": (dict(start_id=99), R.UNKNOWN_NODE, "start node 99 is not in the graph"),
    "R2_target_unknown": (dict(target_id=2 ** 32 - 1), R.UNKNOWN_NODE, "target node 4294967295"),
    "R3_start_eq_target": (dict(start_id=5, target_id=5), R.INVALID_REQUEST, "start == target"),
    "R4a_budget_nan": (dict(available_time=math.nan), R.INVALID_REQUEST, "available_time must be finite and > 0"),
    "R4b_budget_inf": (dict(available_time=math.inf), R.INVALID_REQUEST, "available_time must be finite and > 0"),
    "R4c_budget_zero": (dict(available_time=0.0), R.INVALID_REQUEST, "available_time must be finite and > 0"),
    "R4d_budget_negative": (dict(available_time=-5.0), R.INVALID_REQUEST, "available_time must be finite and > 0"),
    "R5_excluded_unknown": (dict(excluded_edge_ids=[12, 999]), R.UNKNOWN_EDGE, "excluded edge 999"),
    "R6_override_unknown": (dict(override_edge_ids=[999], override_edge_times=[1.0]), R.UNKNOWN_EDGE,
                            "override edge 999"),
    "R7_override_length_mismatch": (dict(override_edge_ids=[12, 23], override_edge_times=[1.0]),
                                    R.INVALID_REQUEST, "differ in length"),
    "R8_override_duplicate": (dict(override_edge_ids=[12, 12], override_edge_times=[1.0, 2.0]),
                              R.INVALID_REQUEST, "duplicate id(s) in override_edge_ids: [12]"),
    "R9a_override_negative": (dict(override_edge_ids=[12], override_edge_times=[-1.0]), R.INVALID_REQUEST,
                              "override time of edge 12 must be finite and >= 0"),
    "R9b_override_nan": (dict(override_edge_ids=[12], override_edge_times=[math.nan]), R.INVALID_REQUEST,
                         "override time of edge 12 must be finite and >= 0"),
    "R10_solver_unknown": (dict(solver="magic"), R.INVALID_REQUEST, "solver must be one of"),
    "R11a_time_limit_negative": (dict(time_limit=-1.0), R.INVALID_REQUEST, "time_limit must be in [0, 3600] s"),
    "R11b_time_limit_nan": (dict(time_limit=math.nan), R.INVALID_REQUEST, "time_limit must be in [0, 3600] s"),
    "R11c_time_limit_huge": (dict(time_limit=1e300), R.INVALID_REQUEST, "time_limit must be in [0, 3600] s"),
    "R12_seed_below_minus_one": (dict(seed=-7), R.INVALID_REQUEST, "seed must be >= 0 or -1"),
    "R13_unreachable": (dict(excluded_edge_ids=[12, 15]), R.UNREACHABLE,
                        "target 5 is unreachable from 1 with the excluded edges"),
    "R14_budget_too_small": (dict(available_time=10.0), R.NO_FEASIBLE_ROUTE,
                             "no route fits the budget: the fastest route takes 300.0 s > 10.0 s"),
}


@pytest.mark.parametrize("row", sorted(ROUTE_ROWS))
def test_plan_route_bad_field(ros, row):
    fields, code, text = ROUTE_ROWS[row]
    resp = ros.call(ros.route_cli, route_req(**fields))
    assert resp.error_code == code, (resp.error_code, resp.error_msg)
    assert text in resp.error_msg and resp.error_msg, resp.error_msg
    assert not resp.route.valid and resp.route.route_id == 0
    if row == "R14_budget_too_small":          # the fastest route is still reported
        assert list(resp.fastest_route.node_ids) == [1, 5] and not resp.fastest_route.valid
    ok = ros.call(ros.route_cli, route_req())  # keeps serving
    assert ok.error_code == R.SUCCESS and ok.route.valid, ok.error_msg


def test_plan_route_internal_error_is_reported(ros, monkeypatch):
    """R15: an exception inside planning -> INTERNAL_ERROR + message, node keeps serving."""
    import auv_route_planner.route_planner_node as rpn

    def boom(*a, **k):
        raise RuntimeError("injected failure")
    monkeypatch.setattr(rpn, "plan_route", boom)
    resp = ros.call(ros.route_cli, route_req())
    assert resp.error_code == R.INTERNAL_ERROR and "injected failure" in resp.error_msg
    monkeypatch.undo()
    assert ros.call(ros.route_cli, route_req()).error_code == R.SUCCESS


def _pt(x, y, z):
    return Point(x=float(x), y=float(y), z=float(z))


def path_req(**kw) -> PlanPath.Request:
    r = PlanPath.Request(start=_pt(0, 0, 10), goal=_pt(300, 0, 10), seed=1)
    for k, v in kw.items():
        setattr(r, k, v)
    return r


PATH_ROWS = {
    "P1a_start_nan": (dict(start=_pt(math.nan, 0, 10)), "start: NaN or infinite coordinate"),
    "P1b_start_inf": (dict(start=_pt(0, 0, math.inf)), "start: NaN or infinite coordinate"),
    "P2_goal_nan": (dict(goal=_pt(0, math.nan, 10)), "goal: NaN or infinite coordinate"),
    "P3_start_eq_goal": (dict(goal=_pt(0, 0, 10)), "goal: start and goal coincide"),
    "P4_departure_in_past": (dict(departure_time=Time(sec=1, nanosec=0)), "departure_time:"),
    "P5a_expected_nan": (dict(expected_time=math.nan), "expected_time: must be finite and >= 0"),
    "P5b_expected_negative": (dict(expected_time=-3.0), "expected_time: must be finite and >= 0"),
    "P6a_start_above_surface": (dict(start=_pt(0, 0, -5)), "start: depth -5.000 m outside [0, depth_floor"),
    "P6b_goal_below_floor": (dict(goal=_pt(300, 0, 5000)), "goal: depth 5000.000 m outside [0, depth_floor"),
    "P10_coordinate_beyond_1e7": (dict(goal=_pt(3e7, 0, 10)), "start/goal: coordinate beyond 1e+07 m"),
    "P10b_leg_beyond_max_leg_length": (dict(goal=_pt(9.9e6, 0, 10)),
                                       "goal: 9900000.0 m from the start, more than max_leg_length=50000 m"),
    "P11_stamps_beyond_time_range": (dict(departure_time=Time(sec=2 ** 31 - 20, nanosec=0)),
                                     "beyond the builtin_interfaces/Time range"),
}


@pytest.mark.parametrize("row", sorted(PATH_ROWS))
def test_plan_path_bad_field(ros, row):
    fields, text = PATH_ROWS[row]
    before = ros.path.plans
    resp = ros.call(ros.path_cli, path_req(**fields))
    assert resp.error_code == P.INVALID_REQUEST, (resp.error_code, resp.error_msg)
    assert text in resp.error_msg, resp.error_msg
    assert not resp.valid and len(resp.path.poses) == 0 and ros.path.plans == before
    ok = ros.call(ros.path_cli, path_req())     # keeps serving
    assert ok.error_code == P.SUCCESS and ok.valid and len(ok.path.poses) >= 2, ok.error_msg


def test_plan_path_zero_departure_means_now_and_negative_seed_means_parameter(ros):
    """P7/P8: departure_time 0 = the node's now; seed -1 = the node's random stream, a seed below
    -1 refused as plan_route refuses it (an adoption trial found the two services disagreeing)."""
    a = ros.call(ros.path_cli, path_req(seed=-1))
    b = ros.call(ros.path_cli, path_req(seed=-12345))
    assert a.error_code == P.SUCCESS and b.error_code == P.INVALID_REQUEST
    assert b.error_msg == "seed must be >= 0 or -1 (node parameter), got -12345"
    now = ros.path.get_clock().now().nanoseconds * 1e-9
    t0 = a.path.poses[0].header.stamp.sec + 1e-9 * a.path.poses[0].header.stamp.nanosec
    assert abs(now - t0) < 60.0


def test_plan_path_internal_error_is_reported(ros, monkeypatch):
    """P9: an exception inside planning -> INTERNAL_ERROR + message, node keeps serving."""
    import auv_path_planner.path_planner_node as ppn

    def boom(*a, **k):
        raise RuntimeError("injected failure")
    monkeypatch.setattr(ppn, "plan_path", boom)
    resp = ros.call(ros.path_cli, path_req())
    assert resp.error_code == P.INTERNAL_ERROR and "injected failure" in resp.error_msg
    monkeypatch.undo()
    assert ros.call(ros.path_cli, path_req()).error_code == P.SUCCESS
