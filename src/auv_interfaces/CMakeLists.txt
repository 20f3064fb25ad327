cmake_minimum_required(VERSION 3.8)
project(auv_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Task.msg"
  "msg/Route.msg"
  "msg/SonarContact.msg"
  "msg/SonarContacts.msg"
  "msg/ObstacleTrack.msg"
  "msg/ObstacleTracks.msg"
  "msg/ReplanFlag.msg"
  "msg/PathReport.msg"
  "msg/MissionStatus.msg"
  "srv/PlanRoute.srv"
  "srv/PlanPath.srv"
  "action/ExecuteMission.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs nav_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
