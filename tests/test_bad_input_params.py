"""Bad-input rows N1..N12 of docs/reliability.md: node parameters (out of range, wrong type,
unknown string value, missing file).

In-process: the node constructor with ``parameter_overrides`` either raises (rejected at
start-up, the message naming the parameter) or logs and falls back (the fallback is asserted).
Subprocess: the installed executables exit non-zero with the message on stderr.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness  # noqa: E402

from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

INSTALL = Path(__file__).resolve().parents[1] / "ros2_ws" / "install"


def _cls(name):
    if name == "route_planner":
        from auv_route_planner.route_planner_node import RoutePlannerNode as C
    elif name == "path_planner":
        from auv_path_planner.path_planner_node import PathPlannerNode as C
    elif name == "obstacle_estimator":
        from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode as C
    elif name == "sonar_sim":
        from auv_obstacle_sim.sonar_sim_node import SonarSimNode as C
    elif name == "vehicle_sim":
        from auv_obstacle_sim.vehicle_sim_node import VehicleSimNode as C
    else:
        from auv_mission_manager.mission_manager_node import MissionManagerNode as C
    return C


@pytest.fixture(scope="module")
def ros():
    with Harness() as h:
        yield h


#: row -> (node, parameter, value, exception, text)
REJECTED = {
    "N1a_route_planner_out_of_range": ("route_planner", "population", 1, InvalidParameterValueException,
                                       "population out of range"),
    "N1b_path_planner_out_of_range": ("path_planner", "speed", 0.0, InvalidParameterValueException,
                                      "speed out of range"),
    "N1c_estimator_out_of_range": ("obstacle_estimator", "gate_probability", 2.0,
                                   InvalidParameterValueException, "gate_probability out of range"),
    "N1d_sonar_sim_out_of_range": ("sonar_sim", "obstacles_per_leg", -1, InvalidParameterValueException,
                                   "obstacles_per_leg out of range"),
    "N1e_vehicle_sim_out_of_range": ("vehicle_sim", "speed", 100.0, InvalidParameterValueException,
                                     "speed out of range"),
    "N1f_mission_manager_out_of_range": ("mission_manager", "leg_timeout_factor", 1.0,
                                         InvalidParameterValueException, "leg_timeout_factor out of range"),
    "N1g_nan_float": ("mission_manager", "speed", float("nan"), InvalidParameterValueException,
                      "speed out of range"),
    "N2a_wrong_type": ("route_planner", "population", "many", InvalidParameterTypeException,
                       "expecting type 'INTEGER'"),
    "N2b_wrong_type": ("path_planner", "replan_checks", 3, InvalidParameterTypeException,
                       "expecting type 'BOOL'"),
    "N3a_route_planner_solver": ("route_planner", "solver", "magic", ValueError, "solver must be one of"),
    "N3b_route_planner_introspection": ("route_planner", "service_introspection", "all", ValueError,
                                        "service_introspection must be one of"),
    "N4a_path_planner_method": ("path_planner", "method", "magic", ValueError, "method: expected one of"),
    "N4b_path_planner_keep": ("path_planner", "keep", 60, ValueError, "keep: must be in [0, population)"),
    "N5_sonar_sim_missing_scenario": ("sonar_sim", "scenario_file", "/nonexistent/scenario.json",
                                      Exception, "cannot read scenario file"),
    "N6_mission_manager_route_solver": ("mission_manager", "route_solver", "magic", ValueError,
                                        "route_solver must be"),
}


@pytest.mark.parametrize("row", sorted(REJECTED))
def test_bad_parameter_rejected_at_startup(ros, row):
    node, name, value, exc, text = REJECTED[row]
    with pytest.raises(exc) as ei:
        _cls(node)(context=ros.ctx, parameter_overrides=[Parameter(name, value=value)])
    assert text in str(ei.value), str(ei.value)


#: row -> (node, parameter, value, check of the fallback)
FALLBACK = {
    "N7_estimator_default_kind": ("obstacle_estimator", "default_kind", "rock",
                                  lambda n: n.manager.config.default_kind == 0),
    "N8_estimator_inconsistent_config": ("obstacle_estimator", "confirm_m", 9,
                                         lambda n: n.manager.config.confirm_m == 3),
    "N9_sonar_sim_scenario_kind": ("sonar_sim", "scenario_kind", "lava", lambda n: n.kind == "moving"),
    "N10_vehicle_sim_initial_position": ("vehicle_sim", "initial_position", [1.0, 2.0],
                                         lambda n: n.params.initial_position == (0.0, 0.0, 0.0)),
}


@pytest.mark.parametrize("row", sorted(FALLBACK))
def test_bad_parameter_logged_and_replaced(ros, row):
    node, name, value, check = FALLBACK[row]
    n = _cls(node)(context=ros.ctx, parameter_overrides=[Parameter(name, value=value)])
    try:
        assert check(n)
    finally:
        n.destroy_node()


def _run(pkg, exe, domain, *ros_args, timeout=60.0):
    exe_path = INSTALL / pkg / "lib" / pkg / exe
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               RCUTILS_COLORIZED_OUTPUT="0")
    return subprocess.run([str(exe_path), "--ros-args", *ros_args], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.parametrize("row,pkg,exe,args,rc,text", [
    ("N11a_out_of_range_exit", "auv_route_planner", "route_planner", ["-p", "population:=1"], None,
     "population out of range"),
    ("N11b_bad_solver_exit", "auv_route_planner", "route_planner", ["-p", "solver:=magic"], 2,
     "bad parameter: solver must be one of"),
    ("N12_missing_scenario_exit", "auv_obstacle_sim", "sonar_sim",
     ["-p", "scenario_file:=/nonexistent/s.json"], 2, "cannot read scenario file"),
])
def test_executable_refuses_bad_parameter(row, pkg, exe, args, rc, text):
    from auv_mission_manager.bringup import DomainClaim
    with DomainClaim(60, 101) as claim:
        p = _run(pkg, exe, claim.id, *args)
    out = p.stdout + p.stderr
    assert p.returncode != 0 and (rc is None or p.returncode == rc), (p.returncode, out[-2000:])
    assert text in out, out[-2000:]
