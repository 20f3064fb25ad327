"""The whole simulated graph: planners, estimator, mission manager, simulated sonar and vehicle.

    ros2 launch auv_mission_manager mission_sim.launch.py initial_position:="[1789.348, 6399.132, 46.727]"
    ros2 launch auv_mission_manager mission_sim.launch.py namespace:=auv1 clock_topic:=/auv1/clock
    ros2 action send_goal /execute_mission auv_interfaces/action/ExecuteMission \
        "{start_id: 1, target_id: 40, budget: 10800.0}"

``vehicle_sim`` runs on wall time and publishes the simulation clock (``time_scale`` simulated
seconds per wall second, config/vehicle_sim.yaml); every other node runs with use_sim_time true.
All topics, services and the action are relative, so ``namespace`` moves the whole graph (two
simulated vehicles on one DDS domain: a namespace and a clock topic each, as /clock is global).
The same graph without ``ros2 launch`` (PyPI wheels): the ``mission_sim`` executable (make demo).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

try:  # Iron and newer
    from launch_ros.actions import PushROSNamespace
except ImportError:  # Humble
    from launch_ros.actions import PushRosNamespace as PushROSNamespace


def generate_launch_description() -> LaunchDescription:
    clock_remap = [("/clock", LaunchConfiguration("clock_topic"))]
    log_args = ["--log-level", LaunchConfiguration("log_level")]
    common = dict(remappings=clock_remap, ros_arguments=log_args, output="screen", emulate_tty=True)
    arguments = [
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="ROS namespace of every node, topic, service and the action (e.g. auv1); "
                        "empty = none"),
        DeclareLaunchArgument(
            "clock_topic", default_value="/clock",
            description="the simulation clock topic (absolute), published by vehicle_sim; give each "
                        "simulated vehicle its own (e.g. /auv1/clock) when several share one DDS domain"),
        DeclareLaunchArgument(
            "initial_position", default_value="[0.0, 0.0, 0.0]",
            description="vehicle_sim start position [m], map NED, a YAML list of three floats: the start "
                        "waypoint of the mission you will send (the mission_sim executable sets it itself); "
                        "waypoint 1 of the installed mission graph is [1789.348, 6399.132, 46.727]"),
        DeclareLaunchArgument(
            "log_level", default_value="info", choices=["debug", "info", "warn", "error", "fatal"],
            description="minimum severity of the nodes' log messages"),
        DeclareLaunchArgument(
            "route_planner_params_file",
            default_value=os.path.join(get_package_share_directory("auv_route_planner"),
                                       "config", "route_planner.yaml"),
            description="parameter YAML of route_planner (default: its installed config/route_planner.yaml)"),
        DeclareLaunchArgument(
            "path_planner_params_file",
            default_value=os.path.join(get_package_share_directory("auv_path_planner"),
                                       "config", "path_planner.yaml"),
            description="parameter YAML of path_planner (default: its installed config/path_planner.yaml)"),
        DeclareLaunchArgument(
            "sonar_sim_params_file",
            default_value=os.path.join(get_package_share_directory("auv_obstacle_sim"),
                                       "config", "sonar_sim.yaml"),
            description="parameter YAML of sonar_sim (default: its installed config/sonar_sim.yaml)"),
        DeclareLaunchArgument(
            "vehicle_sim_params_file",
            default_value=os.path.join(get_package_share_directory("auv_obstacle_sim"),
                                       "config", "vehicle_sim.yaml"),
            description="parameter YAML of vehicle_sim (default: its installed config/vehicle_sim.yaml)"),
        DeclareLaunchArgument(
            "obstacle_estimator_params_file",
            default_value=os.path.join(get_package_share_directory("auv_obstacle_sim"),
                                       "config", "obstacle_estimator.yaml"),
            description="parameter YAML of obstacle_estimator (default: its installed "
                        "config/obstacle_estimator.yaml)"),
        DeclareLaunchArgument(
            "mission_manager_params_file",
            default_value=os.path.join(get_package_share_directory("auv_mission_manager"),
                                       "config", "mission_manager.yaml"),
            description="parameter YAML of mission_manager (default: its installed "
                        "config/mission_manager.yaml)"),
    ]
    nodes = [
        PushROSNamespace(LaunchConfiguration("namespace")),
        # The clock source: wall time.
        Node(package="auv_obstacle_sim", executable="vehicle_sim", name="vehicle_sim",
             parameters=[LaunchConfiguration("vehicle_sim_params_file"),
                         {"use_sim_time": False, "initial_position": LaunchConfiguration("initial_position")}],
             **common),
        Node(package="auv_obstacle_sim", executable="sonar_sim", name="sonar_sim",
             parameters=[LaunchConfiguration("sonar_sim_params_file"), {"use_sim_time": True}],
             **common),
        Node(package="auv_obstacle_sim", executable="obstacle_estimator", name="obstacle_estimator",
             parameters=[LaunchConfiguration("obstacle_estimator_params_file"), {"use_sim_time": True}],
             **common),
        Node(package="auv_route_planner", executable="route_planner", name="route_planner",
             parameters=[LaunchConfiguration("route_planner_params_file"), {"use_sim_time": True}],
             **common),
        Node(package="auv_path_planner", executable="path_planner", name="path_planner",
             parameters=[LaunchConfiguration("path_planner_params_file"), {"use_sim_time": True}],
             **common),
        Node(package="auv_mission_manager", executable="mission_manager", name="mission_manager",
             parameters=[LaunchConfiguration("mission_manager_params_file"), {"use_sim_time": True}],
             **common),
    ]
    return LaunchDescription(arguments + [GroupAction(nodes)])
