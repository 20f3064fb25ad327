"""Limits shared by the stack's nodes and the main job (no rclpy: the cores may import it)."""

import math

#: Vehicle speed range [m/s] every node (``speed``, ``vehicle_speed``) and the main job's scenario
#: accept, so that one site parameter file holds for all of them (until session 31: 0.01-50 in
#: route_planner and mission_manager, 0.1-20 in path_planner and the main job, 0.01-20 in the
#: simulators).
SPEED_RANGE = (0.01, 50.0)

#: [m] the largest coordinate the stack takes: a waypoint (route_planner's graph loader), a
#: plan_path start or goal and a sonar pose (path_planner, obstacle_estimator), an odometry position
#: (mission_manager, path_planner, sonar_sim: :func:`position_ok`). No mission area is that
#: large, and beyond it the distances computed from such values overflow.
MAX_COORDINATE = 1e7


def position_ok(p) -> bool:
    """A position (3 numbers) is finite and within :data:`MAX_COORDINATE` on every axis."""
    return all(math.isfinite(float(c)) and abs(float(c)) <= MAX_COORDINATE for c in p)
