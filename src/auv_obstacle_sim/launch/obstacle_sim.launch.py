"""Start the obstacle estimator and (by default) the simulated vehicle and sonar.

    ros2 launch auv_obstacle_sim obstacle_sim.launch.py
    ros2 launch auv_obstacle_sim obstacle_sim.launch.py simulators:=false     # estimator only
    ros2 launch auv_obstacle_sim obstacle_sim.launch.py namespace:=auv1 clock_topic:=/auv1/clock

``vehicle_sim`` follows ``local_path``, publishes ``odom`` and drives the simulation clock, so it
runs on wall time (use_sim_time false); ``sonar_sim`` publishes ``sonar/contacts`` from the
ground-truth world; ``obstacle_estimator`` turns contacts into ``obstacles/tracks``. The others
follow the clock when ``use_sim_time`` is true (the default here, as this file is for simulation).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory("auv_obstacle_sim")
    namespace = LaunchConfiguration("namespace")
    use_sim_time = ParameterValue(LaunchConfiguration("use_sim_time"), value_type=bool)
    log_args = ["--log-level", LaunchConfiguration("log_level")]
    clock_remap = [("/clock", LaunchConfiguration("clock_topic"))]
    simulators = IfCondition(LaunchConfiguration("simulators"))
    return LaunchDescription([
        DeclareLaunchArgument(
            "namespace", default_value="",
            description="ROS namespace of the nodes and their relative topics (e.g. auv1); empty = none"),
        DeclareLaunchArgument(
            "use_sim_time", default_value="true", choices=["true", "false"],
            description="sonar_sim and obstacle_estimator follow the clock topic (vehicle_sim never does: "
                        "it publishes the clock)"),
        DeclareLaunchArgument(
            "simulators", default_value="true", choices=["true", "false"],
            description="also start vehicle_sim and sonar_sim; false = obstacle_estimator only "
                        "(a real sonar driver publishes sonar/contacts)"),
        DeclareLaunchArgument(
            "clock_topic", default_value="/clock",
            description="the simulation clock topic (absolute); give each simulated vehicle its own "
                        "(e.g. /auv1/clock) when several share one DDS domain"),
        DeclareLaunchArgument(
            "vehicle_sim_params_file", default_value=os.path.join(share, "config", "vehicle_sim.yaml"),
            description="parameter YAML of vehicle_sim (default: the installed config/vehicle_sim.yaml)"),
        DeclareLaunchArgument(
            "sonar_sim_params_file", default_value=os.path.join(share, "config", "sonar_sim.yaml"),
            description="parameter YAML of sonar_sim (default: the installed config/sonar_sim.yaml)"),
        DeclareLaunchArgument(
            "obstacle_estimator_params_file",
            default_value=os.path.join(share, "config", "obstacle_estimator.yaml"),
            description="parameter YAML of obstacle_estimator (default: the installed "
                        "config/obstacle_estimator.yaml)"),
        DeclareLaunchArgument(
            "log_level", default_value="info", choices=["debug", "info", "warn", "error", "fatal"],
            description="minimum severity of the nodes' log messages"),
        Node(
            package="auv_obstacle_sim",
            executable="vehicle_sim",
            name="vehicle_sim",
            namespace=namespace,
            condition=simulators,
            parameters=[LaunchConfiguration("vehicle_sim_params_file"), {"use_sim_time": False}],
            remappings=clock_remap,
            ros_arguments=log_args,
            output="screen",
            emulate_tty=True,
        ),
        Node(
            package="auv_obstacle_sim",
            executable="sonar_sim",
            name="sonar_sim",
            namespace=namespace,
            condition=simulators,
            parameters=[LaunchConfiguration("sonar_sim_params_file"), {"use_sim_time": use_sim_time}],
            remappings=clock_remap,
            ros_arguments=log_args,
            output="screen",
            emulate_tty=True,
        ),
        Node(
            package="auv_obstacle_sim",
            executable="obstacle_estimator",
            name="obstacle_estimator",
            namespace=namespace,
            parameters=[LaunchConfiguration("obstacle_estimator_params_file"),
                        {"use_sim_time": use_sim_time}],
            remappings=clock_remap,
            ros_arguments=log_args,
            output="screen",
            emulate_tty=True,
        ),
    ])
