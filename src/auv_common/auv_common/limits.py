"""Limits shared by the stack's nodes and the main job (no rclpy: the cores may import it)."""

#: Vehicle speed range [m/s] every node (``speed``, ``vehicle_speed``) and the main job's scenario
#: accept, so that one site parameter file holds for all of them (until session 31: 0.01-50 in
#: route_planner and mission_manager, 0.1-20 in path_planner and the main job, 0.01-20 in the
#: simulators).
SPEED_RANGE = (0.01, 50.0)
