"""ROS-mode leg plots of mission_sim: each panel is titled by its start-end waypoint ids (it read
"None-None") and shows its own leg (it showed the whole field: every obstacle of the mission);
the ROS-mode ground-truth clearance."""
from __future__ import annotations

import math

import numpy as np
import pytest

from auv_mission_manager import report
from auv_mission_manager.mission_sim import legs_from_local_paths
from auv_route_planner.core.graph import WaypointGraph


def _graph() -> WaypointGraph:
    pos = {1: (0, 0, 10), 2: (3000, 0, 10), 3: (3000, 3000, 10), 4: (9000, 9000, 10)}
    ids = sorted(pos)
    e = [(12, 1, 2), (23, 2, 3), (34, 3, 4)]
    return WaypointGraph.build(ids, [pos[i] for i in ids], [x[0] for x in e], [x[1] for x in e],
                               [x[2] for x in e], [1.0] * 3, [0.0] * 3)


def _line(a, b, n=20):
    return [list(p) for p in np.linspace(a, b, n)]


def _paths():
    return [
        (10.0, _line((1, 2, 10), (3000, 0, 10))),             # leg 1-2 from (near) node 1
        (500.0, _line((1500, 40, 10), (3000, 0, 10))),        # mid-leg replan of 1-2
        (1100.0, _line((3003, 1, 10), (3000, 3000, 10))),     # leg 2-3
    ]


OBSTACLES = [
    {"position": [1500.0, 50.0, 10.0], "radius": 20.0},     # on leg 1-2
    {"position": [3050.0, 1500.0, 10.0], "radius": 30.0},   # on leg 2-3
    {"position": [8500.0, 8500.0, 10.0], "radius": 40.0},   # far from both (near node 4)
]


def test_legs_named_by_waypoints_with_replans_grouped():
    legs = legs_from_local_paths(_paths(), _graph(), OBSTACLES)
    assert [(lg["start"], lg["end"], lg["edge_id"]) for lg in legs] == [(1, 2, 12), (2, 3, 23)]
    assert [len(lg["plans"]) for lg in legs] == [2, 1]
    assert legs[0]["t"] == 10.0 and legs[1]["t"] == 1100.0


def test_each_leg_keeps_only_its_obstacles_and_a_margin_box():
    legs = legs_from_local_paths(_paths(), _graph(), OBSTACLES)
    assert legs[0]["obstacles"] == [OBSTACLES[0]]
    assert legs[1]["obstacles"] == [OBSTACLES[1]]
    x0, x1, y0, y1 = legs[0]["bbox"]
    assert np.allclose((x0, x1), (1 - 299.9, 3000 + 299.9))  # margin 10 % of the 2999 m span
    assert y0 < 0 < 40 < y1 and y1 - y0 < 1000


def test_plot_panels_titled_and_zoomed_to_their_leg(tmp_path, monkeypatch):
    plt = report._plt()
    figs = []
    # figures only: matplotlib 3.6 (Ubuntu 24.04's) calls close("all") itself when pyplot picks its backend
    monkeypatch.setattr(plt, "close", lambda fig=None: None if isinstance(fig, str) else figs.append(fig))
    out = tmp_path / "legs.png"
    report.plot_legs(legs_from_local_paths(_paths(), _graph(), OBSTACLES), out)
    assert out.exists() and figs
    axes = [ax for ax in figs[0].axes if ax.get_title()]
    assert [ax.get_title().split(" ")[0] for ax in axes] == ["1-2", "2-3"]
    for ax in axes:
        (_, xb), (_, yb) = ax.get_xlim(), ax.get_ylim()   # x axis = east (y), y axis = north (x)
        assert max(xb, yb) < 5000, (ax.get_title(), ax.get_xlim(), ax.get_ylim())
    plt.close("all")
    assert "the first" not in figs[0]._suptitle.get_text()
    report.plot_legs(legs_from_local_paths(_paths(), _graph(), OBSTACLES), out, max_legs=1)
    assert figs[-1]._suptitle.get_text().endswith("the first 1 of 2 legs")     # says what it left out
    plt.close("all")


def test_ground_truth_clearance_moves_obstacles_to_the_odom_time():
    from auv_mission_manager.mission_sim import ground_truth_clearance
    moving = [(100.0, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 5.0)]       # stamped at t = 100 s
    assert ground_truth_clearance([10.0, 0.0, 0.0], moving, 100.0) == pytest.approx(5.0)
    assert ground_truth_clearance([10.0, 0.0, 0.0], moving, 110.0) == pytest.approx(-5.0)   # run over
    two = moving + [(100.0, [10.0, 3.0, 0.0], [0.0, 0.0, 0.0], 1.0)]
    assert ground_truth_clearance([10.0, 0.0, 0.0], two, 100.0) == pytest.approx(2.0)
    assert ground_truth_clearance([0.0, 0.0, 0.0], [], 0.0) == math.inf


def test_odometry_goes_to_the_leg_flown_then_and_inside_samples_are_marked(tmp_path, monkeypatch):
    track = [(5.0, [0, 0, 10], False),            # before the first path: no leg
             (20.0, [100, 0, 10], False), (600.0, [1500, 45, 10], True),
             (1200.0, [3000, 100, 10], False)]
    legs = legs_from_local_paths(_paths(), _graph(), OBSTACLES, track=track)
    assert legs[0]["track"] == [[100, 0, 10], [1500, 45, 10]] and legs[0]["inside"] == [[1500, 45, 10]]
    assert legs[1]["track"] == [[3000, 100, 10]] and legs[1]["inside"] == []
    plt = report._plt()
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    report.plot_legs(legs, tmp_path / "legs.png")
    ax = [a for a in figs[0].axes if a.get_title().startswith("1-2")][0]
    reds = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert len(reds) == 1 and list(reds[0].get_xdata()) == [45.0] and list(reds[0].get_ydata()) == [1500.0]


def test_the_route_plot_marks_the_goals_whose_leg_ended_short(tmp_path, monkeypatch):
    """The result's ``cut_short`` goals (a blocked goal skipped, a divert during the leg) are
    marked on the flown route: the route line alone would say the vehicle reached them."""
    from auv_mission_manager.core.log import MissionLog
    plt = report._plt()
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    report.plot_route(_graph(), MissionLog(), [1, 2, 3, 4], [3], tmp_path / "route.png")
    assert (tmp_path / "route.png").is_file()
    ax = figs[0].axes[0]
    marked = [c for c in ax.collections if "not reached" in str(c.get_label())]
    assert len(marked) == 1 and np.allclose(marked[0].get_offsets(), [[3000.0, 3000.0]])
    plt.close("all")


def test_a_mission_report_has_its_json_csv_and_four_plots(tmp_path, capsys):
    """``write_mission_report`` writes every file it promises; a plot that fails is only a console
    warning there (the route plot once did, unseen: its arguments were passed in the wrong order)."""
    from auv_mission_manager.core.log import MissionLog
    legs = legs_from_local_paths(_paths(), _graph(), OBSTACLES)
    files = report.write_mission_report(tmp_path, _graph(), MissionLog(), {"final_route": [1, 2, 3], "cut_short": [3]},
                                        legs=legs)
    names = sorted(f.name for f in files)
    assert "warning" not in capsys.readouterr().out
    assert names == sorted(["mission_log.json", "mission_summary.json", "mission_routes.csv", "mission_paths.csv",
                            "mission_route.png", "mission_legs.png", "mission_leg_times.png",
                            "mission_convergence.png"]), names
    # a sample inside an obstacle: its leg and position in a CSV (a MOOS-IvP user could not find
    # where the summary's "43 odom samples inside an obstacle" were)
    legs = legs_from_local_paths(_paths(), _graph(), OBSTACLES, track=[(600.0, [1500.0, 45.0, 10.0], True)])
    files = report.write_mission_report(tmp_path, _graph(), MissionLog(), {"final_route": [1, 2, 3]}, legs=legs)
    inside = tmp_path / "mission_inside_obstacles.csv"
    assert inside in files
    assert inside.read_text().splitlines() == ["edge_id,from,to,x,y,z", f"{legs[0]['edge_id']},1,2,1500.00,45.00,10.00"]
    report.write_mission_report(tmp_path, _graph(), MissionLog(), {"final_route": [1, 2, 3]},
                                legs=legs_from_local_paths(_paths(), _graph(), OBSTACLES))
    assert not inside.exists()          # a later collision-free run in the same folder


def test_the_leg_times_plot_of_a_mission_without_a_leg_is_drawn_without_a_warning(tmp_path, recwarn):
    """A mission that ends before its first leg (a budget too short) still gets its plot, and
    no legend warning on the console (was `warning: plot leg_times.png failed: No artists ...`)."""
    from auv_mission_manager.core.log import MissionLog
    report.plot_leg_times(MissionLog(), tmp_path / "leg_times.png")
    assert (tmp_path / "leg_times.png").is_file()
    assert not [w for w in recwarn if "legend" in str(w.message).lower()]


def test_the_node_graph_runs_the_mission_core_with_the_scenario_configuration():
    """The main job hands mission_manager every mission-core field of the scenario, so both modes
    run the state machine alike (the node's own defaults, 60 s + 4 % reserve, were used before)."""
    from dataclasses import replace

    from auv_mission_manager.core.offline import DEFAULT_SCENARIO, MISSION_PARAMETERS
    from auv_mission_manager.mission_manager_node import _PARAMS
    from auv_mission_manager.mission_sim import mission_node_specs

    sc = replace(DEFAULT_SCENARIO, route_reserve=12.5, route_reserve_fraction=0.03, blocked_holds=4)
    specs = {s.executable: s for s in mission_node_specs(sc, "g.geojson", "/tmp/r", 200.0, 3, (0, 0, 10))}
    params = specs["mission_manager"].params
    declared = {p[0] for p in _PARAMS}
    assert set(MISSION_PARAMETERS) <= declared
    assert {n: params[n] for n in MISSION_PARAMETERS} == sc.mission_parameters()
    assert (params["route_reserve"], params["route_reserve_fraction"], params["blocked_holds"]) == (12.5, 0.03, 4)
    assert sc.mission_config().route_reserve == 12.5


def test_the_node_graph_runs_the_planners_with_the_scenario_settings():
    """route_planner and path_planner get the scenario's BBO and mid-leg replan settings, the
    ones the offline driver plans with."""
    from dataclasses import replace

    from auv_mission_manager.core.offline import DEFAULT_SCENARIO
    from auv_mission_manager.mission_sim import mission_node_specs

    sc = replace(DEFAULT_SCENARIO, route_population=40, route_iterations=70, route_stall_iterations=9,
                 path_population=20, path_iterations=30, midleg_min_interval=7.0, midleg_max_interval=21.0,
                 hold_short_wait=33.0, replan_check_interval=4.0)
    specs = {s.executable: s.params for s in mission_node_specs(sc, "g.geojson", "/tmp/r", 200.0, 3, (0, 0, 10))}
    r, p = specs["route_planner"], specs["path_planner"]
    assert (r["population"], r["iterations"], r["stall_iterations"]) == (40, 70, 9)
    assert (p["population"], p["iterations"], p["replan_min_interval"], p["replan_max_interval"]) == (20, 30, 7.0, 21.0)
    assert p["hold_short_wait"] == 33.0
    assert p["replan_rate"] == 0.25                  # the offline driver's check period, as a rate


@pytest.mark.parametrize("data,text", [
    ({"route_solver": "milp"}, "route_solver must be 'bbo', 'exact' or 'auto', got 'milp'"),
    ({"start_id": 40, "target_id": 40}, "start_id and target_id are the same waypoint (40)"),
    ({"replan_check_interval": 500.0}, "replan_check_interval must be in [0.01, 100] s, got 500.0"),
    ({"speed": 60.0}, "speed must be in [0.01, 50] m/s, got 60.0"),     # was: the nodes started, one died
    # wrong JSON types: refused by name (were a raw traceback, or run as 1.5 -> WP 1, true -> 1 s)
    ({"seed": "x"}, "seed must be an integer, got 'x'"),
    ({"seed": -5}, "seed must be >= 0, got -5"),
    ({"seed": 2.7}, "seed must be an integer, got 2.7"),
    ({"start_id": 1.5}, "start_id must be an integer, got 1.5"),
    ({"budget": True}, "budget must be a number, got True"),
    ({"budget": None}, "budget must be a number, got None"),
    ({"route_population": "big"}, "route_population must be an integer, got 'big'"),
    ({"route_iterations": 0}, "route_iterations must be >= 1, got 0"),
    ({"obstacle_kinds": "static"}, "obstacle_kinds must be a list, got 'static'"),
    ({"obstacles_per_leg": [2, 3.5]}, "obstacles_per_leg must be [min, max] integers, got [2, 3.5]"),
    ({"safety_stops": 1}, "safety_stops must be true or false, got 1"),
    ({"budget": -1.0}, "budget must be finite and > 0, got -1.0"),
    ({"budjet": 100.0}, "unknown field 'budjet'"),
    ([1, 2], "mission scenario must be a JSON object"),
    ("{not json", "cannot read mission scenario"),
])
def test_mission_sim_refuses_a_bad_scenario_with_exit_2(tmp_path, capsys, data, text):
    """Both modes: a scenario the mission core would refuse later (a traceback offline, a rejected
    goal or a silently ignored solver in the node graph) is refused before anything starts."""
    import json
    from auv_mission_manager.mission_sim import main
    f = tmp_path / "bad.json"
    f.write_text(data if isinstance(data, str) else json.dumps(data))
    for mode in (["--offline"], []):
        assert main(["--scenario", str(f), "--report-dir", str(tmp_path / "r"), *mode]) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1


def test_a_scenario_whose_graph_is_missing_or_lacks_its_waypoints_is_named_with_the_file(tmp_path, capsys):
    """The error names the scenario file and its graph file (a new user's trial: "target_id 99 is
    not a waypoint of the graph (12 waypoints)" and "nonexist.geojson: cannot read file" named
    neither the field nor the scenario)."""
    import json
    from auv_mission_manager.mission_sim import default_graph_file, main
    f = tmp_path / "sc.json"
    for data, text in (({"graph_file": "nonexist.geojson"}, f"graph_file of scenario {f}: "),
                       ({"graph_file": default_graph_file(), "target_id": 99},
                        f"scenario {f}: target_id 99 is not a waypoint of its graph {default_graph_file()} "
                        "(40 waypoints)")):
        f.write_text(json.dumps(data))
        assert main(["--scenario", str(f), "--report-dir", str(tmp_path / "r"), "--offline"]) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1, err


def test_mission_sim_refuses_a_graph_with_a_waypoint_below_the_depth_floor(tmp_path, capsys):
    """A waypoint at 250 m in a 100 m field: every leg to it was refused by the path planner and the
    mission ended 'cannot reach destination 6 within the budget' (found by a new user)."""
    import json

    from auv_mission_manager.mission_sim import main
    from auv_route_planner.core.graph import WaypointGraph, write_geojson
    g = WaypointGraph.build([1, 5, 6], [(0, 0, 10), (900, 0, 20), (900, 900, 250)], [15, 56, 16],
                            [1, 5, 1], [5, 6, 6], [1.0, 2.0, 0.0], [10.0, 10.0, 0.0], [True, True, False])
    write_geojson(g, tmp_path / "g.geojson")
    f = tmp_path / "sc.json"
    f.write_text(json.dumps({"graph_file": str(tmp_path / "g.geojson"), "start_id": 1, "target_id": 5,
                             "budget": 3000.0}))
    assert main(["--scenario", str(f), "--report-dir", str(tmp_path / "r"), "--offline"]) == 2
    err = capsys.readouterr().err
    assert "waypoint 6 at depth 250 m is outside the path planner's [0, depth_floor=100] m" in err
    assert not (tmp_path / "r").exists()


def test_print_scenario_gives_a_file_that_loads_back_and_graph_file_is_relative_to_it(tmp_path, capsys,
                                                                                       monkeypatch):
    """``--print-scenario``: every field as JSON, a scenario file to start one's own from; a
    relative ``graph_file`` in a scenario file is found next to the file, not in the working
    directory (a new user's 'harbour.geojson: cannot read file')."""
    import json
    import shutil

    from auv_mission_manager.core.offline import MissionScenario
    from auv_mission_manager.mission_sim import default_graph_file, load_scenario, main, parse_args
    assert main(["--print-scenario", "--seed", "7"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["seed"] == 7 and data["budget"] == 10800.0 and data["graph_file"] == default_graph_file()
    # the generated graph's fields are not printed beside a graph file (they said 40 nodes, 1320
    # edges, seed 1 for a new user's 12-node graph)
    assert not {"graph_nodes", "graph_edges", "graph_seed"} & set(data)
    (tmp_path / "sub").mkdir()
    shutil.copy(data["graph_file"], tmp_path / "sub" / "mine.geojson")
    f = tmp_path / "sub" / "sc.json"
    f.write_text(json.dumps({**data, "graph_file": "mine.geojson"}))
    sc = load_scenario(parse_args(["--scenario", str(f)]))
    assert sc.graph_file == str(tmp_path / "sub" / "mine.geojson")
    assert sc == MissionScenario.from_dict({**data, "graph_file": sc.graph_file})
    # a relative --scenario path: the printed graph_file is absolute, so the printed file loads
    # back from anywhere (it was "sub/mine.geojson", then looked for in sub/sub/)
    monkeypatch.chdir(tmp_path)
    assert main(["--print-scenario", "--scenario", "sub/sc.json"]) == 0
    (tmp_path / "sub" / "full.json").write_text(capsys.readouterr().out)
    monkeypatch.chdir(tmp_path / "sub")
    assert load_scenario(parse_args(["--scenario", "full.json"])) == sc


def test_mission_sim_refuses_a_domain_id_its_bringup_would_refuse(capsys):
    """--domain-id 171 passed the argument check (0..232) and Bringup then raised a traceback."""
    from auv_mission_manager.mission_sim import parse_args
    with pytest.raises(SystemExit) as e:
        parse_args(["--domain-id", "102"])
    assert e.value.code == 2 and "--domain-id must be in 0..101" in capsys.readouterr().err
    assert parse_args(["--domain-id", "101"]).domain_id == 101


def test_the_node_graph_gets_the_scenario_route_solver_time_limit_and_arrival_radius():
    from dataclasses import replace
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO
    from auv_mission_manager.mission_sim import mission_node_specs
    sc = replace(DEFAULT_SCENARIO, route_solver="auto", route_time_limit=7.5, arrival_radius=4.0)
    specs = {s.executable: s.params for s in mission_node_specs(sc, "g.geojson", "r", 200.0, 1, (0, 0, 0))}
    assert specs["route_planner"]["solver"] == "auto" and specs["route_planner"]["time_limit"] == 7.5
    assert specs["mission_manager"]["arrival_radius"] == 4.0


def test_every_node_with_a_speed_parameter_gets_the_scenario_speed():
    """A scenario at 2 m/s: path_planner planned at its default 3 m/s (passing-time stamps a third
    early against moving obstacles) while the vehicle flew 2 m/s (found by a new user)."""
    from dataclasses import replace

    import yaml

    from auv_mission_manager.core.offline import DEFAULT_SCENARIO
    from auv_mission_manager.mission_sim import mission_node_specs
    sc = replace(DEFAULT_SCENARIO, speed=2.0)
    checked = []
    for spec in mission_node_specs(sc, "g.geojson", "r", 200.0, 1, (0, 0, 0)):
        assert spec.params_file is not None, f"{spec.executable}: no installed parameter file (make build)"
        with open(spec.params_file) as fh:
            declared = next(iter(yaml.safe_load(fh).values()))["ros__parameters"]
        for name in ("speed", "vehicle_speed"):
            if name in declared:
                assert spec.params.get(name) == 2.0, (spec.executable, name)
                checked.append(spec.executable)
    assert sorted(checked) == ["mission_manager", "path_planner", "route_planner", "sonar_sim", "vehicle_sim"]


def test_offline_only_scenario_fields_are_named_for_ros_mode():
    from dataclasses import replace
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO
    from auv_mission_manager.mission_sim import offline_only_changes
    assert offline_only_changes(DEFAULT_SCENARIO) == []
    assert offline_only_changes(replace(DEFAULT_SCENARIO, safety_stops=True, dt=0.5)) == ["dt", "safety_stops"]


def test_a_moving_obstacle_is_drawn_where_the_vehicle_met_it():
    """A moving obstacle's circle is where it was when the vehicle came nearest, with its trail
    during the leg (the panels drew every obstacle where it was placed: a moving one's circle
    could be kilometres from where the vehicle met it)."""
    # placed near node 4, far from both legs, then crossing leg 1-2 at (1500, 0) at t = 600 s
    mover = {"radius": 20.0, "trail": [[0.0, 8000.0, 8000.0, 10.0], [300.0, 1500.0, 600.0, 10.0],
                                       [600.0, 1500.0, 0.0, 10.0], [900.0, 1500.0, -600.0, 10.0],
                                       [1200.0, 9000.0, 9000.0, 10.0]]}
    track = [(20.0, [100, 0, 10], False), (600.0, [1500, 5, 10], False), (1000.0, [2990, 0, 10], False)]
    legs = legs_from_local_paths(_paths(), _graph(), [mover], track=track)
    assert len(legs[0]["obstacles"]) == 1 and legs[1]["obstacles"] == []   # in leg 1-2's time and box only
    ob = legs[0]["obstacles"][0]
    assert [s[0] for s in ob["trail"]] == [300.0, 600.0, 900.0]             # the samples of the leg (10-1100 s)
    assert legs[0]["track_t"] == [20.0, 600.0, 1000.0]
    c, trail = report.obstacle_on_leg(ob, np.asarray(legs[0]["track"], float), np.asarray(legs[0]["track_t"]))
    assert np.allclose(c, (1500.0, 0.0)) and trail.shape == (3, 2)
    # without stamped track: the last sample; without a trail: the position
    assert np.allclose(report.obstacle_on_leg(ob, np.zeros((0, 3)), np.zeros(0))[0], (1500.0, -600.0))
    assert np.allclose(report.obstacle_on_leg(OBSTACLES[0], np.zeros((0, 3)), np.zeros(0))[0], (1500.0, 50.0))


def test_the_summary_names_the_hindsight_optimum(capsys):
    """``--hindsight`` put the optimum in mission_summary.json only: the console summary says it."""
    from auv_mission_manager.core.log import MissionLog
    from auv_mission_manager.mission_sim import print_summary
    s = {"success": True, "reason": "at the destination", "final_route": [1, 2], "n_tasks": 3, "priority": 60.0,
         "elapsed_time": 90.0, "budget": 100.0, "remaining_time": 10.0, "route_calls": 1, "path_calls": 1,
         "replans": 0, "cpu_route": 0.1, "cpu_path": 0.1, "wall_time": 1.0}
    print_summary({**s, "hindsight_priority": 80.0, "hindsight_percent": 75.0}, MissionLog(), tables=False)
    assert "60.0 (75.0 % of the hindsight optimum 80.0" in capsys.readouterr().out
    print_summary(s, MissionLog(), tables=False)
    assert "hindsight" not in capsys.readouterr().out
    # ROS mode without any obstacle placed: said so, not "0 of 0 odom samples inside an obstacle"
    print_summary({**s, "collision_samples": 0, "truth_samples": 0}, MissionLog(), tables=False)
    assert "no obstacle on sonar/ground_truth while the mission ran" in capsys.readouterr().out


def test_a_study_whose_node_graph_fails_keeps_the_table_of_the_missions_flown(tmp_path, monkeypatch, capsys):
    """A node that dies in mission 2 of a ROS study ends it with exit 3, and the study table and
    report of mission 1 are still written (they were lost: a new user's trial, session 30)."""
    import auv_mission_manager.mission_sim as ms
    from auv_mission_manager.bringup import NodeDied
    from auv_mission_manager.core.log import MissionLog
    from auv_mission_manager.core.offline import DEFAULT_SCENARIO

    def fake_mission(msc, graph, graph_file, sub, *rest):
        if msc.seed > DEFAULT_SCENARIO.seed:
            raise NodeDied("route_planner", 0, ["[INFO] ..."])
        s = {"success": True, "reason": "at the destination", "seed": msc.seed, "final_route": [1, 40],
             "n_tasks": 3, "priority": 60.0, "elapsed_time": 90.0, "budget": 100.0, "remaining_time": 10.0,
             "route_calls": 1, "path_calls": 1, "replans": 0, "cpu_route": 0.1, "cpu_path": 0.1, "wall_time": 1.0}
        return s, MissionLog(), []
    monkeypatch.setattr(ms, "run_ros_mission", fake_mission)
    monkeypatch.setattr(ms.report, "write_mission_report", lambda *a, **k: None)
    a = ms.parse_args(["--missions", "3", "--report-dir", str(tmp_path), "--quiet"])
    sc = ms.load_scenario(a)
    assert ms.run_ros(a, sc, None) == 3
    cap = capsys.readouterr()
    assert "the node graph failed in mission 2: node 'route_planner' exited cleanly" in cap.err
    assert "the study stopped after 1 of 3 missions" in cap.err
    assert "T_remain[s]" in cap.out       # the study table, of the one mission flown
    assert (tmp_path / "study_summary.json").is_file()


def test_fig14_marks_each_final_routes_cost(tmp_path):
    """Fig. 14's reference (the paper: the planners' costs centre on the final route's total cost,
    Table 2's 1.128): eq. 17 of the mission time against the budget and the tasks done."""
    from auv_mission_manager.core.log import MissionLog
    from auv_mission_manager.report import final_route_cost, write_study_report
    from auv_route_planner.core.graph import load_geojson
    from auv_mission_manager.mission_sim import default_graph_file
    g = load_geojson(default_graph_file())
    e1, e2 = int(g.edge_ids[0]), int(g.edge_ids[5])
    row = {"elapsed_time": 10000.0, "budget": 10800.0, "tasks_done": [e1, e2], "success": True, "cpu_route": 1.0,
           "cpu_path": 2.0}
    p1, p2 = (float(g.priority[g.edge_index(e)]) for e in (e1, e2))
    assert final_route_cost(row, g) == pytest.approx(800.0 / 10800.0 + (1 / p1 + 1 / p2) / 2)
    files = write_study_report(tmp_path, [row, dict(row, elapsed_time=10700.0)], [MissionLog(), MissionLog()], g)
    assert (tmp_path / "fig14_cost_spread.png") in files and (tmp_path / "fig14_cost_spread.png").stat().st_size > 0


def test_an_explicit_domain_id_is_claimed_and_a_held_one_refused_by_name(tmp_path, monkeypatch, capsys):
    """mission_sim --domain-id N ran on N whatever held it (a test's nodes, another run): it now
    claims N as the tests claim theirs, and names it when another process holds it."""
    import auv_mission_manager.mission_sim as ms
    from auv_mission_manager.bringup import DomainClaim
    from auv_mission_manager.core.log import MissionLog
    used = []

    def fake_mission(msc, graph, graph_file, sub, scale, domain_id, quiet):
        used.append(domain_id)
        return {"success": True, "reason": "at the destination", "final_route": [1, 40], "n_tasks": 0,
                "priority": 0.0, "elapsed_time": 1.0, "budget": 2.0, "remaining_time": 1.0, "route_calls": 1,
                "path_calls": 1, "replans": 0, "cpu_route": 0.0, "cpu_path": 0.0, "wall_time": 1.0}, MissionLog(), []
    monkeypatch.setattr(ms, "run_ros_mission", fake_mission)
    monkeypatch.setattr(ms.report, "write_mission_report", lambda *a, **k: None)
    with DomainClaim() as held, DomainClaim() as other:      # other: an id free once released
        a = ms.parse_args(["--domain-id", str(held.id), "--report-dir", str(tmp_path), "--quiet"])
        assert ms.run_ros(a, ms.load_scenario(a), None) == 3
        assert f"ROS_DOMAIN_ID {held.id} is claimed by another process" in capsys.readouterr().err
        free = other.id
    a = ms.parse_args(["--domain-id", str(free), "--report-dir", str(tmp_path), "--quiet"])
    assert ms.run_ros(a, ms.load_scenario(a), None) == 0 and used == [free]


def test_a_second_run_on_the_same_report_folder_is_refused_by_name(tmp_path, capsys):
    """Two `make demo` at once in one clone wrote one report folder over each other: a second
    mission_sim is refused in one line, before it starts anything, while the first holds the
    folder; the lock goes with the first run."""
    import os

    from auv_mission_manager.mission_sim import main, report_dir_lock
    first = report_dir_lock(tmp_path)
    for mode in (["--offline"], []):
        assert main([*mode, "--report-dir", str(tmp_path)]) == 2
        err = capsys.readouterr().err
        assert f"another mission_sim is writing its report to {tmp_path}" in err and err.count("\n") == 1
    os.close(first)
    os.close(report_dir_lock(tmp_path))     # free again once the first run let go


def test_require_collision_free_makes_a_collision_fail_the_exit_code():
    """``--require-collision-free``: a mission at the destination whose ground truth put the vehicle
    inside an obstacle does not count as ok (``make demo`` exited 0 with the vehicle 60 m inside
    one, an adoption trial); without it, success alone counts, as the issue's exit code says."""
    from auv_mission_manager.mission_sim import mission_ok, parse_args
    strict, plain = parse_args(["--require-collision-free"]), parse_args([])
    assert strict.require_collision_free and not plain.require_collision_free
    hit_ros, hit_offline = {"success": True, "collision_samples": 36}, {"success": True, "collision_steps": 2}
    clear = {"success": True, "collision_samples": 0, "truth_samples": 5000}
    assert mission_ok(hit_ros, plain) and mission_ok(hit_offline, plain) and mission_ok(clear, strict)
    assert not mission_ok(hit_ros, strict) and not mission_ok(hit_offline, strict)
    assert not mission_ok({"success": False, "collision_samples": 0}, plain)
