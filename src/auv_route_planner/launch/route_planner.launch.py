"""Start the global route planner (``route_planner``) with its installed parameters.

    ros2 launch auv_route_planner route_planner.launch.py
    ros2 launch auv_route_planner route_planner.launch.py namespace:=auv1 use_sim_time:=true \
        params_file:=/path/to/my_route_planner.yaml

Serves ``plan_route`` and publishes ``route`` (relative names: under ``namespace`` when given).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(
        get_package_share_directory("auv_route_planner"), "config", "route_planner.yaml")
    return LaunchDescription([
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="ROS namespace of the node and its relative topics/services (e.g. auv1); empty = none"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false", choices=["true", "false"],
            description="follow /clock (true in simulation, where vehicle_sim drives it; false on a vehicle)"),
        DeclareLaunchArgument(
            "params_file", default_value=default_params,
            description="parameter YAML of route_planner (default: the installed config/route_planner.yaml)"),
        DeclareLaunchArgument(
            "log_level", default_value="info", choices=["debug", "info", "warn", "error", "fatal"],
            description="minimum severity of the node's log messages"),
        Node(
            package="auv_route_planner",
            executable="route_planner",
            name="route_planner",
            namespace=LaunchConfiguration("namespace"),
            parameters=[
                LaunchConfiguration("params_file"),
                {"use_sim_time": ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)},
            ],
            ros_arguments=["--log-level", LaunchConfiguration("log_level")],
            output="screen",
            emulate_tty=True,
        ),
    ])
