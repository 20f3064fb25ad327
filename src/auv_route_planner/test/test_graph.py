"""GeoJSON loader / writer and graph model."""
import json
import math

import numpy as np
import pytest

from auv_route_planner.core.generate import make_paper_graph
from auv_route_planner.core.graph import GraphError, load_geojson, write_geojson


def _doc():
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": 1}, "geometry": {"type": "Point", "coordinates": [0, 0, 10]}},
        {"type": "Feature", "properties": {"id": 2}, "geometry": {"type": "Point", "coordinates": [300, 400]}},
        {"type": "Feature", "properties": {"id": 7, "startid": 1, "endid": 2,
                                           "metadata": {"task": {"priority": 3, "duration": 20}}},
         "geometry": {"type": "MultiLineString", "coordinates": [[[0, 0], [300, 400]]]}},
        {"type": "Feature", "properties": {"id": 8, "startid": 2, "endid": 1},
         "geometry": {"type": "MultiLineString", "coordinates": [[[300, 400], [0, 0]]]}},
    ]}


def _write(tmp_path, doc, name="g.geojson"):
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


def test_load_ok(tmp_path):
    g = load_geojson(_write(tmp_path, _doc()))
    assert g.n_nodes == 2 and g.n_edges == 2
    assert g.positions[1].tolist() == [300.0, 400.0, 0.0]          # z optional
    k = g.edge_index(7)
    assert g.priority[k] == 3 and g.duration[k] == 20 and g.has_task[k]
    assert not g.has_task[g.edge_index(8)]
    assert g.length[k] == pytest.approx(math.sqrt(300 ** 2 + 400 ** 2 + 10 ** 2))
    t = g.edge_times(2.0)
    assert t[k] == pytest.approx(g.length[k] / 2.0 + 20.0)
    t2 = g.edge_times(2.0, {8: 5.0})
    assert t2[g.edge_index(8)] == 5.0 and t2[k] == t[k]


def test_roundtrip(tmp_path):
    g = make_paper_graph(12, np.random.default_rng(3), edge_density=0.4, task_density=0.5)
    p = tmp_path / "r.geojson"
    write_geojson(g, p)
    h = load_geojson(p)
    assert h.node_ids.tolist() == g.node_ids.tolist()
    assert h.edge_ids.tolist() == g.edge_ids.tolist()
    assert h.edge_src.tolist() == g.edge_src.tolist() and h.edge_dst.tolist() == g.edge_dst.tolist()
    np.testing.assert_allclose(h.positions, g.positions, atol=1e-3)
    np.testing.assert_allclose(h.priority, g.priority)
    np.testing.assert_allclose(h.duration, g.duration)
    assert h.has_task.tolist() == g.has_task.tolist()


def test_generator_seeded_and_sized():
    a = make_paper_graph(20, np.random.default_rng(5), n_edges=202)
    b = make_paper_graph(20, np.random.default_rng(5), n_edges=202)
    assert a.n_edges == 202 and np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.edge_src, b.edge_src) and np.array_equal(a.priority, b.priority)
    pairs = set(zip(a.edge_src.tolist(), a.edge_dst.tolist()))
    assert len(pairs) == 202 and all(s != d for s, d in pairs)
    assert (a.positions[:, :2] >= 0).all() and (a.positions[:, :2] <= 10000).all()
    assert (a.positions[:, 2] >= 0).all() and (a.positions[:, 2] <= 100).all()
    with pytest.raises(ValueError, match="n_edges"):
        make_paper_graph(3, np.random.default_rng(0), n_edges=7)


def _mut(fn):
    d = _doc()
    fn(d["features"])
    return d


BAD = {
    "missing_id": (_mut(lambda f: f[0]["properties"].pop("id")), "properties.id"),
    "duplicate_node": (_mut(lambda f: f[1]["properties"].update(id=1)), "duplicate node id"),
    "duplicate_edge": (_mut(lambda f: f[3]["properties"].update(id=7)), "duplicate edge id"),
    "unknown_start": (_mut(lambda f: f[2]["properties"].update(startid=99)), "properties.startid"),
    "unknown_end": (_mut(lambda f: f[2]["properties"].update(endid=99)), "properties.endid"),
    "missing_startid": (_mut(lambda f: f[2]["properties"].pop("startid")), "properties.startid"),
    "negative_duration": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].update(duration=-1)),
                          "properties.metadata.task.duration"),
    "negative_priority": (_mut(lambda f: f[2]["properties"]["metadata"]["task"].update(priority=-2)),
                          "properties.metadata.task.priority"),
    "string_coordinate": (_mut(lambda f: f[0]["geometry"].update(coordinates=["a", 0])), "geometry.coordinates"),
    "short_coordinate": (_mut(lambda f: f[0]["geometry"].update(coordinates=[1])), "geometry.coordinates"),
    "self_loop": (_mut(lambda f: f[2]["properties"].update(endid=1)), "self-loop"),
    "bad_geometry": (_mut(lambda f: f[0]["geometry"].update(type="Polygon")), "geometry.type"),
    "non_integer_id": (_mut(lambda f: f[0]["properties"].update(id="one")), "properties.id"),
    "no_features": ({"type": "FeatureCollection"}, "features"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_loader_errors(tmp_path, case):
    doc, needle = BAD[case]
    p = _write(tmp_path, doc, f"{case}.geojson")
    with pytest.raises(GraphError) as ei:
        load_geojson(p)
    msg = str(ei.value)
    assert str(p) in msg                # names the file
    assert needle in msg                # names the field (or the problem)


def test_error_names_feature_id(tmp_path):
    doc, _ = BAD["negative_duration"]
    with pytest.raises(GraphError) as ei:
        load_geojson(_write(tmp_path, doc))
    assert ei.value.feature_id == 7 and "id 7" in str(ei.value)
    assert ei.value.field == "properties.metadata.task.duration"


@pytest.mark.parametrize("coords,needle", [("[0, 0, -20]", "depth z = -20 m is above the surface"),
                                            ("[1e308, 0, 10]", "coordinate beyond 1e+07 m")])
def test_a_waypoint_above_the_surface_or_far_out_is_refused(tmp_path, coords, needle):
    """A waypoint at z < 0 loaded and was routed through, then every path to it was refused; one
    at 1e308 m loaded with an overflow warning, and every route was 'unreachable'."""
    p = _write(tmp_path, json.dumps(_doc()).replace("[0, 0, 10]", coords))
    with pytest.raises(GraphError, match="coordinates") as ei:
        load_geojson(p)
    assert needle in str(ei.value) and str(p) in str(ei.value)


def test_nan_coordinate(tmp_path):
    text = json.dumps(_doc()).replace("[0, 0, 10]", "[NaN, 0, 10]")
    p = _write(tmp_path, text)
    with pytest.raises(GraphError, match="NaN"):
        load_geojson(p)


def test_bad_json_and_missing_file(tmp_path):
    p = _write(tmp_path, '{"type": "FeatureCollection", "features": [')
    with pytest.raises(GraphError, match="bad JSON"):
        load_geojson(p)
    with pytest.raises(GraphError, match="cannot read"):
        load_geojson(tmp_path / "nope.geojson")
    with pytest.raises(GraphError, match="top level"):
        load_geojson(_write(tmp_path, "[1, 2]", "list.geojson"))
