# The simulated graph, one container per node, from the vehicle image (docker/Dockerfile).
#
#   docker compose -f docker/compose.yaml up --build        # run from the repository root
#   docker compose -f docker/compose.yaml run --rm tools ros2 action send_goal /execute_mission \
#       auv_interfaces/action/ExecuteMission "{start_id: 1, target_id: 40, budget: 10800.0}"
#
# Host network, IPC and PID namespaces (as the Fast DDS and ROS 2 Docker guides advise): every
# container shares the host's loopback and /dev/shm, so Fast DDS discovers its peers on localhost
# (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: nothing leaves the machine) and its shared-memory
# transport works between containers. ROS_DOMAIN_ID (0-101) separates this
# graph from any other on the host: ROS_DOMAIN_ID=7 docker compose ... up
# vehicle_sim runs on wall time and publishes /clock; every other node follows it (use_sim_time).
x-node: &node
  image: auv-bbo:vehicle
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  ipc: host
  pid: host
  environment:
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    RCUTILS_COLORIZED_OUTPUT: "0"

services:
  vehicle_sim:
    <<: *node
    # starts at waypoint 1 of the installed mission graph (the goal example above starts there)
    command: ["vehicle_sim", "--ros-args", "-p", "use_sim_time:=false",
              "-p", "initial_position:=[1789.348, 6399.132, 46.727]"]
  sonar_sim:
    <<: *node
    command: ["sonar_sim", "--ros-args", "-p", "use_sim_time:=true"]
  obstacle_estimator:
    <<: *node
    command: ["obstacle_estimator", "--ros-args", "-p", "use_sim_time:=true"]
  route_planner:
    <<: *node
    command: ["route_planner", "--ros-args", "-p", "use_sim_time:=true"]
  path_planner:
    <<: *node
    command: ["path_planner", "--ros-args", "-p", "use_sim_time:=true"]
  mission_manager:
    <<: *node
    command: ["mission_manager", "--ros-args", "-p", "use_sim_time:=true"]
  # A shell on the same domain for ros2 topic/action commands; not started by `up`.
  tools:
    <<: *node
    profiles: ["tools"]
    command: ["bash"]
