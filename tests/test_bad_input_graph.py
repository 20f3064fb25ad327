"""Bad-input rows G1..G23 of docs/reliability.md: the waypoint graph file.

Each failure kind goes through three real interfaces: the loader (``GraphError`` text naming the
file and the field), the ``route_planner`` node started on the file (every ``plan_route`` answer is
``NO_GRAPH`` with the loader's message, and the node keeps answering), the ``plan_route`` CLI (exit
code 2, one ``plan_route: error:`` line naming the file) and the ``mission_manager`` node (goals
rejected, ``graph_error`` holds the loader's message).
"""
from __future__ import annotations

import copy
import json
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness, dump, good_geojson  # noqa: E402

from rclpy.parameter import Parameter  # noqa: E402

from auv_interfaces.srv import PlanRoute  # noqa: E402
from auv_route_planner.cli import plan_route_main  # noqa: E402
from auv_route_planner.core.graph import GraphError, load_geojson  # noqa: E402


def _mut(fn):
    d = copy.deepcopy(good_geojson())
    fn(d["features"])
    return d


#: row id -> (document, or raw text, or None = missing file; text the error must contain)
CASES = {
    "G1_missing_file": (None, "cannot read file"),
    "G2_bad_json": ('{"type": "FeatureCollection", "features": [', "bad JSON at line 1"),
    "G3_nan_literal": (json.dumps(good_geojson()).replace("[0.0, 0.0, 10.0]", "[NaN, 0.0, 10.0]"),
                       "invalid JSON number NaN"),
    "G4_not_utf8": (b"\xff\xfe{", "not UTF-8"),
    "G5_top_level_not_object": ("[1, 2]", "top level must be a JSON object"),
    "G6_no_features": ({"type": "FeatureCollection"}, "field 'features'"),
    "G7_missing_id": (_mut(lambda f: f[0]["properties"].pop("id")), "field 'properties.id': missing id"),
    "G8_non_integer_id": (_mut(lambda f: f[0]["properties"].update(id="one")), "expected an integer id"),
    "G9_negative_id": (_mut(lambda f: f[0]["properties"].update(id=-4)), "id must be in [0, 2^32-1]"),
    "G10_duplicate_node_id": (_mut(lambda f: f[1]["properties"].update(id=1)), "duplicate node id"),
    "G11_duplicate_edge_id": (_mut(lambda f: f.append(copy.deepcopy(f[2]))), "duplicate edge id"),
    "G12_edge_to_unknown_node": (_mut(lambda f: f[2]["properties"].update(endid=99)),
                                 "edge ends at unknown node 99"),
    "G13_missing_startid": (_mut(lambda f: f[2]["properties"].pop("startid")), "missing startid"),
    "G14_self_loop": (_mut(lambda f: f[2]["properties"].update(endid=1)), "self-loop"),
    "G15_negative_duration": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].update(duration=-1)),
                              "negative duration"),
    "G16_negative_priority": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].update(priority=-2)),
                              "negative priority"),
    "G17_bad_coordinate": (_mut(lambda f: f[0]["geometry"].update(coordinates=["a", 0])),
                           "field 'geometry.coordinates': expected a number"),
    "G18_wrong_geometry": (_mut(lambda f: f[0]["geometry"].update(type="Polygon")),
                           "unsupported geometry type 'Polygon'"),
    "G19_short_coordinate": (_mut(lambda f: f[1]["geometry"].update(coordinates=[1.0])),
                             "expected [x, y] or [x, y, z]"),
    "G20_task_not_object": (_mut(lambda f: f[2]["properties"]["metadata"].update(task=3)),
                            "task must be an object"),
    "G21_no_nodes": ({"type": "FeatureCollection", "features": []}, "graph has no nodes"),
    "G22_task_without_duration": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].pop("duration")),
                                  "field 'properties.metadata.task.duration': task without 'duration'"),
    "G22b_task_without_priority": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].pop("priority")),
                                   "field 'properties.metadata.task.priority': task without 'priority'"),
    "G23_task_field_misspelt": (_mut(lambda f: f[2]["properties"]["metadata"].update(task={"prio": 5, "time": 300})),
                                "field 'properties.metadata.task.prio': unknown task field 'prio'"),
}


def _write(tmp_path, case):
    doc, _ = CASES[case]
    p = tmp_path / f"{case}.geojson"
    if doc is None:
        return p
    if isinstance(doc, bytes):
        p.write_bytes(doc)
    elif isinstance(doc, str):
        p.write_text(doc, encoding="utf-8")
    else:
        dump(doc, p)
    return p


@pytest.mark.parametrize("case", sorted(CASES))
def test_loader_error_names_file_and_field(tmp_path, case):
    p = _write(tmp_path, case)
    with pytest.raises(GraphError) as ei:
        load_geojson(p)
    msg = str(ei.value)
    assert msg.startswith(str(p)), msg
    assert CASES[case][1] in msg, msg


@pytest.mark.parametrize("case", sorted(CASES))
def test_plan_route_cli_exit_code(tmp_path, case, capsys):
    p = _write(tmp_path, case)
    rc = plan_route_main(["--graph", str(p), "--start", "1", "--target", "2", "--budget", "100"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("plan_route: error:") and str(p) in err and CASES[case][1] in err, err


@pytest.fixture(scope="module")
def ros():
    with Harness() as h:
        yield h


@pytest.mark.parametrize("case", ["G1_missing_file", "G2_bad_json", "G10_duplicate_node_id",
                                  "G12_edge_to_unknown_node", "G15_negative_duration",
                                  "G3_nan_literal", "G18_wrong_geometry", "G7_missing_id"])
def test_route_planner_node_answers_no_graph(ros, tmp_path, case):
    from auv_route_planner.route_planner_node import RoutePlannerNode
    p = _write(tmp_path, case)
    node = ros.add(RoutePlannerNode(context=ros.ctx, parameter_overrides=[
        Parameter("graph_file", value=str(p))]))
    try:
        assert node.graph is None
        cli = ros.service_client(PlanRoute, "plan_route")
        for _ in range(2):           # keeps answering
            req = PlanRoute.Request(start_id=1, target_id=2, available_time=100.0, seed=-1)
            resp = ros.call(cli, req)
            assert resp.error_code == PlanRoute.Response.NO_GRAPH
            assert str(p) in resp.error_msg and CASES[case][1] in resp.error_msg, resp.error_msg
            assert not resp.route.valid
        ros.client.destroy_client(cli)
    finally:
        ros.remove(node)


@pytest.mark.parametrize("case", ["G2_bad_json", "G12_edge_to_unknown_node"])
def test_mission_manager_rejects_goals_without_a_graph(ros, tmp_path, case):
    from rclpy.action import ActionClient

    from auv_interfaces.action import ExecuteMission
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    p = _write(tmp_path, case)
    node = ros.add(MissionManagerNode(context=ros.ctx, parameter_overrides=[
        Parameter("graph_file", value=str(p))]))
    try:
        assert node.sm is None and str(p) in node.graph_error and CASES[case][1] in node.graph_error
        ac = ActionClient(ros.client, ExecuteMission, "execute_mission")
        assert ros.spin_until(ac.server_is_ready, 15.0)
        for _ in range(2):
            gh = ros.wait_future(ac.send_goal_async(ExecuteMission.Goal(start_id=1, target_id=2,
                                                                         budget=100.0)))
            assert not gh.accepted
        ac.destroy()
    finally:
        ros.remove(node)
