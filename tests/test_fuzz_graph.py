"""Hypothesis fuzzing of the GeoJSON graph loader (row F5 of docs/reliability.md).

Malformed variants of a valid graph file (a value anywhere replaced by random JSON, keys deleted,
features duplicated, the text truncated or spliced with random bytes, arbitrary JSON documents):
``load_geojson`` either returns a graph or raises ``GraphError`` whose message starts with the file
name - never another exception.
"""
from __future__ import annotations

import copy
import json
import os
import sys
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import good_geojson  # noqa: E402

from auv_route_planner.core.graph import GraphError, WaypointGraph, load_geojson  # noqa: E402

FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))

json_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-2 ** 70, 2 ** 70),
              st.floats(allow_nan=False, allow_infinity=False), st.text(max_size=8)),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.text(max_size=8), children, max_size=4)),
    max_leaves=12)

_DIR = Path(tempfile.mkdtemp(prefix="fuzz_graph_"))


def _paths(node, prefix=()):
    """Every (path tuple) into a JSON document."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _set(doc, path, value, delete=False):
    if not path:
        return value
    cur = doc
    for k in path[:-1]:
        cur = cur[k]
    if delete:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return doc


def _check(text_or_bytes, name: str):
    p = _DIR / name
    if isinstance(text_or_bytes, bytes):
        p.write_bytes(text_or_bytes)
    else:
        p.write_text(text_or_bytes, encoding="utf-8", errors="surrogatepass")
    try:
        g = load_geojson(p)
    except GraphError as exc:
        assert str(exc).startswith(str(p)), str(exc)
        return None
    assert isinstance(g, WaypointGraph) and g.n_nodes >= 1
    return g


@FUZZ
@given(data=st.data(), n_mut=st.integers(1, 4))
def test_fuzz_mutated_geojson(data, n_mut):
    doc = copy.deepcopy(good_geojson())
    for _ in range(n_mut):
        paths = list(_paths(doc))
        path = data.draw(st.sampled_from(paths))
        op = data.draw(st.sampled_from(["replace", "delete", "duplicate"]))
        if op == "delete" and path:
            doc = _set(doc, path, None, delete=True)
        elif op == "duplicate" and isinstance(doc, dict) and isinstance(doc.get("features"), list) \
                and doc["features"]:
            doc["features"].append(copy.deepcopy(data.draw(st.sampled_from(doc["features"]))))
        else:
            doc = _set(doc, path, data.draw(json_values))
    _check(json.dumps(doc), "mutated.geojson")


@FUZZ
@given(cut=st.integers(0, 400), junk=st.binary(max_size=30), at=st.integers(0, 400))
def test_fuzz_corrupted_text(cut, junk, at):
    raw = json.dumps(good_geojson()).encode()
    b = raw[:cut] if cut < len(raw) else raw
    b = b[:at] + junk + b[at:]
    _check(b, "corrupt.geojson")


@FUZZ
@given(doc=json_values)
def test_fuzz_arbitrary_json(doc):
    _check(json.dumps(doc), "arbitrary.geojson")


@FUZZ
@given(coords=st.lists(st.one_of(st.floats(), st.integers(-2 ** 70, 2 ** 70), st.text(max_size=3),
                                 st.none()), max_size=5),
       ident=st.one_of(st.integers(-2 ** 70, 2 ** 70), st.floats(), st.text(max_size=3)))
def test_fuzz_feature_fields(coords, ident):
    doc = good_geojson()
    doc["features"][0]["geometry"]["coordinates"] = coords
    doc["features"][1]["properties"]["id"] = ident
    # NaN/Infinity as JSON constants must be rejected too (allow_nan writes them)
    _check(json.dumps(doc, allow_nan=True), "fields.geojson")
