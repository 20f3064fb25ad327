"""plan_path: error lines name the options the user typed; scenario files with a duplicated
obstacle id are refused with a message naming the id."""
from __future__ import annotations

import json

import numpy as np
import pytest

from auv_path_planner.cli import main
from auv_path_planner.core.scenario import (Scenario, ScenarioError, load_scenario, make_leg_scenario,
                                            save_scenario)


@pytest.mark.parametrize("argv,text", [
    (["--population", "1"], "plan_path: --population: must be >= 2, got 1"),
    (["--speed", "0"], "plan_path: --speed: must be a finite number > 0, got 0.0"),
    (["--depth-floor", "-5"], "plan_path: --depth-floor: must be a finite number > 0, got -5.0"),
    (["--k-sigma", "-1"], "plan_path: --k-sigma: must be finite and >= 0, got -1.0"),
    (["--start", "0,0,-5"], "plan_path: invalid request: --start: depth -5.000 m outside [0, --depth-floor 100] m"),
])
def test_errors_name_the_option(capsys, argv, text):
    assert main([*argv, "--iterations", "2", "--obstacles", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == text or err.startswith(text), err
    assert "depth_floor" not in err and "k_sigma" not in err


def _scenario_file(tmp_path, mutate):
    specs = make_leg_scenario("static", (0, 0, 10), (3000, 0, 10), 3, np.random.default_rng(1))
    p = tmp_path / "s.json"
    save_scenario(p, Scenario(obstacles=tuple(specs), start=(0, 0, 10), goal=(3000, 0, 10)))
    d = json.loads(p.read_text())
    mutate(d["obstacles"])
    p.write_text(json.dumps(d))
    return p


def test_duplicate_obstacle_id_refused_naming_the_id(tmp_path, capsys):
    def dup(obs):
        obs[2]["id"] = obs[0]["id"] = 7
    p = _scenario_file(tmp_path, dup)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(p)
    assert "obstacles[2].id: duplicate obstacle id 7 (also obstacles[0])" in str(ei.value)
    assert main(["--scenario", str(p), "--iterations", "2"]) == 2
    assert "duplicate obstacle id 7" in capsys.readouterr().err


def test_explicit_id_colliding_with_a_default_index_id_is_refused(tmp_path):
    def dup(obs):
        obs[0].pop("id", None)     # defaults to its index 0
        obs[1]["id"] = 0
        obs[2]["id"] = 5
    with pytest.raises(ScenarioError, match=r"obstacles\[1\]\.id: duplicate obstacle id 0 "
                                            r"\(also obstacles\[0\], whose id defaults to its index\)"):
        load_scenario(_scenario_file(tmp_path, dup))


def test_distinct_ids_still_load(tmp_path):
    def ids(obs):
        for k, o in enumerate(obs):
            o["id"] = 10 + k
    sc = load_scenario(_scenario_file(tmp_path, ids))
    assert [o.obstacle_id for o in sc.obstacles] == [10, 11, 12]


def test_a_bad_goal_from_a_scenario_file_is_named_as_the_files(tmp_path, capsys):
    """The goal came from the file, not from --goal: the error says so (it named --goal)."""
    specs = make_leg_scenario("static", (0, 0, 10), (3000, 0, 10), 3, np.random.default_rng(1))
    p = tmp_path / "deep.json"
    save_scenario(p, Scenario(obstacles=tuple(specs), start=(0, 0, 10), goal=(3000, 0, 300)))
    assert main(["--scenario", str(p), "--iterations", "2"]) == 2
    err = capsys.readouterr().err
    assert "the scenario file's goal: depth 300.000 m outside [0, --depth-floor 100] m" in err and "--goal" not in err
    assert main(["--scenario", str(p), "--iterations", "2", "--goal", "3000,0,400"]) == 2
    assert "--goal: depth 400.000 m" in capsys.readouterr().err


def test_a_leg_beyond_max_leg_length_is_said_in_the_users_terms(capsys):
    assert main(["--obstacles", "0", "--iterations", "2", "--start", "0,0,10", "--goal", "60000,0,10"]) == 2
    err = capsys.readouterr().err
    assert "more than max_leg_length (the planner's limit; a path_planner node parameter) 50000 m" in err
