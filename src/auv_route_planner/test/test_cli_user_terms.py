"""plan_route / make_graph error lines speak in the options the user typed (no core identifiers
like ``available_time``, ``n_nodes``, ``priority_range``), and ``--solver exact --objective paper``
is refused (the exact solver only maximises the collected priority)."""
from __future__ import annotations

import json
import re

import pytest

from auv_route_planner.cli import make_graph_main, plan_route_main

CORE_NAMES = re.compile(r"\b(available_time|n_nodes|n_edges|edge_density|task_density|priority_range|"
                        r"duration_range|field_size|keep_rate|max_mutation|time_limit)\b")


@pytest.fixture
def graph_file(tmp_path, capsys):
    g = tmp_path / "g.geojson"
    assert make_graph_main(["--nodes", "6", "--seed", "1", "--out", str(g)]) == 0
    capsys.readouterr()
    return g


def _plan_err(capsys, graph_file, *extra):
    argv = ["--graph", str(graph_file), "--start", "1", "--target", "2", "--budget", "10000"]
    for opt, val in zip(extra[::2], extra[1::2]):
        if opt in argv:
            argv[argv.index(opt) + 1] = val
        else:
            argv += [opt, val]
    rc = plan_route_main(argv)
    cap = capsys.readouterr()
    return rc, cap.err.strip(), cap.out


@pytest.mark.parametrize("extra,text", [
    (("--budget", "-1"), "--budget must be a finite number of seconds > 0, got -1"),
    (("--budget", "nan"), "--budget must be a finite number of seconds > 0, got nan"),
    (("--speed", "-2"), "--speed must be a finite number of m/s > 0, got -2"),
    (("--keep-rate", "1.5"), "--keep-rate must be in [0.0, 1.0), got 1.5"),
    (("--mutation", "2"), "--mutation must be in [0.0, 1.0], got 2.0"),
    (("--time-limit", "-1"), "--time-limit must be finite and > 0"),
    (("--target", "1"), "--start and --target are the same node (1)"),
    (("--target", "99"), "--target 99: no such node in"),
    (("--exclude-edges", "999"), "--exclude-edges: no edge 999 in"),
    (("--override-edges", "999:3"), "--override-edges: no edge 999 in"),
    (("--solver", "exact", "--objective", "paper"),
     "--solver exact --objective paper: the exact solver maximises the collected priority only"),
])
def test_plan_route_errors_name_the_option(capsys, graph_file, extra, text):
    rc, err, out = _plan_err(capsys, graph_file, *extra)
    assert rc == 2 and out == ""
    assert err.startswith("plan_route: error: ") and err.count("\n") == 0, err
    assert text in err, err
    assert not CORE_NAMES.search(err), err


def test_unknown_node_message_says_how_many_nodes(capsys, graph_file):
    rc, err, _ = _plan_err(capsys, graph_file, "--start", "42")
    assert rc == 2 and "--start 42: no such node" in err and "(the graph has 6 nodes)" in err, err


def test_exact_with_priority_objective_and_bbo_with_paper_objective_still_plan(capsys, graph_file):
    for extra in (("--solver", "exact", "--objective", "priority"), ("--solver", "bbo", "--objective", "paper",
                                                                     "--iterations", "20")):
        argv = ["--graph", str(graph_file), "--start", "1", "--target", "2", "--budget", "10000",
                *extra, "--json"]
        rc = plan_route_main(argv)
        cap = capsys.readouterr()
        out, err = cap.out, cap.err
        assert rc == 0, err
        assert json.loads(out)["valid"] is True


@pytest.mark.parametrize("extra,text", [
    (("--nodes", "1"), "--nodes must be an integer >= 2, got 1"),
    (("--edges", "99"), "--edges must be an integer in [0, 20] (5 nodes have 20 ordered pairs), got 99"),
    (("--edge-density", "2"), "--edge-density must be in [0, 1], got 2.0"),
    (("--task-density", "-1"), "--task-density must be in [0, 1], got -1.0"),
    (("--priority-min", "5", "--priority-max", "1"),
     "--priority-min/--priority-max must satisfy 0 <= min <= max, got (5.0, 1.0)"),
    (("--duration-min", "-1"), "--duration-min/--duration-max must satisfy 0 <= min <= max [s]"),
    (("--field-xy", "-1"), "--field-xy/--field-z (x, y, depth extents) must be finite values >= 0 [m]"),
])
def test_make_graph_errors_name_the_option(tmp_path, capsys, extra, text):
    argv = ["--nodes", "5", "--seed", "1", "--out", str(tmp_path / "x.geojson")]
    for opt, val in zip(extra[::2], extra[1::2]):
        if opt in argv:
            argv[argv.index(opt) + 1] = val
        else:
            argv += [opt, val]
    assert make_graph_main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("make_graph: error: ") and text in err, err
    assert not CORE_NAMES.search(err), err
