"""The onboard graph of a real vehicle: route and path planners, obstacle estimator, mission manager.

    ros2 launch auv_mission_manager vehicle.launch.py
    ros2 launch auv_mission_manager vehicle.launch.py namespace:=auv1 \
        route_planner_params_file:=/etc/auv/route_planner.yaml

No simulators: the vehicle's drivers publish ``odom`` (nav_msgs/Odometry, frame map NED, child
base_link) and ``sonar/contacts`` (auv_interfaces/SonarContacts), and its guidance follows
``local_path`` (docs/integration.md). Every node runs on the system clock (use_sim_time false)
unless an external simulator publishes /clock (hardware-in-the-loop: use_sim_time:=true).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, GroupAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

try:  # Iron and newer
    from launch_ros.actions import PushROSNamespace
except ImportError:  # Humble
    from launch_ros.actions import PushRosNamespace as PushROSNamespace


def generate_launch_description() -> LaunchDescription:
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    log_args = ["--log-level", LaunchConfiguration("log_level")]
    common = dict(ros_arguments=log_args, output="screen", emulate_tty=True)
    arguments = [
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="ROS namespace of every node, topic, service and the action (e.g. auv1); "
                        "empty = none"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="false", choices=["true", "false"],
            description="false on a vehicle (system clock); true only when an external simulator "
                        "publishes /clock (hardware in the loop)"),
        DeclareLaunchArgument(
            "log_level", default_value="info", choices=["debug", "info", "warn", "error", "fatal"],
            description="minimum severity of the nodes' log messages"),
        DeclareLaunchArgument(
            "route_planner_params_file",
            default_value=os.path.join(get_package_share_directory("auv_route_planner"),
                                       "config", "route_planner.yaml"),
            description="parameter YAML of route_planner, e.g. with the vehicle's waypoint graph "
                        "(default: its installed config/route_planner.yaml)"),
        DeclareLaunchArgument(
            "path_planner_params_file",
            default_value=os.path.join(get_package_share_directory("auv_path_planner"),
                                       "config", "path_planner.yaml"),
            description="parameter YAML of path_planner (default: its installed config/path_planner.yaml)"),
        DeclareLaunchArgument(
            "obstacle_estimator_params_file",
            default_value=os.path.join(get_package_share_directory("auv_obstacle_sim"),
                                       "config", "obstacle_estimator.yaml"),
            description="parameter YAML of obstacle_estimator, tuned to the vehicle's sonar "
                        "(default: its installed config/obstacle_estimator.yaml)"),
        DeclareLaunchArgument(
            "mission_manager_params_file",
            default_value=os.path.join(get_package_share_directory("auv_mission_manager"),
                                       "config", "mission_manager.yaml"),
            description="parameter YAML of mission_manager (default: its installed "
                        "config/mission_manager.yaml)"),
    ]
    nodes = [
        PushROSNamespace(LaunchConfiguration("namespace")),
        Node(package="auv_obstacle_sim", executable="obstacle_estimator", name="obstacle_estimator",
             parameters=[LaunchConfiguration("obstacle_estimator_params_file"),
                         {"use_sim_time": use_sim_time}],
             **common),
        Node(package="auv_route_planner", executable="route_planner", name="route_planner",
             parameters=[LaunchConfiguration("route_planner_params_file"), {"use_sim_time": use_sim_time}],
             **common),
        Node(package="auv_path_planner", executable="path_planner", name="path_planner",
             parameters=[LaunchConfiguration("path_planner_params_file"), {"use_sim_time": use_sim_time}],
             **common),
        Node(package="auv_mission_manager", executable="mission_manager", name="mission_manager",
             parameters=[LaunchConfiguration("mission_manager_params_file"),
                         {"use_sim_time": use_sim_time}],
             **common),
    ]
    return LaunchDescription(arguments + [GroupAction(nodes)])
