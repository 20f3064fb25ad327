"""Start the mission manager (``mission_manager``) with its installed parameters.

    ros2 launch auv_mission_manager mission_manager.launch.py
    ros2 launch auv_mission_manager mission_manager.launch.py namespace:=auv1 use_sim_time:=true \
        params_file:=/path/to/my_mission_manager.yaml

Serves the ``execute_mission`` action, calls ``plan_route``/``plan_path``, publishes ``local_path`` and
``mission/status`` (relative names: under ``namespace`` when given). The planners must run too:
see mission_sim.launch.py (simulation) and vehicle.launch.py (real vehicle).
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
        get_package_share_directory("auv_mission_manager"), "config", "mission_manager.yaml")
    return LaunchDescription([
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="ROS namespace of the node and its relative topics/services (e.g. auv1); empty = none"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false", choices=["true", "false"],
            description="follow /clock (true in simulation, where vehicle_sim drives it; false on a vehicle)"),
        DeclareLaunchArgument(
            "params_file", default_value=default_params,
            description="parameter YAML of mission_manager (default: the installed config/mission_manager.yaml)"),
        DeclareLaunchArgument(
            "log_level", default_value="info", choices=["debug", "info", "warn", "error", "fatal"],
            description="minimum severity of the node's log messages"),
        Node(
            package="auv_mission_manager",
            executable="mission_manager",
            name="mission_manager",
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
