#!/usr/bin/env bash
# Entrypoint of the AUV images: source ROS and the built workspace, then run one node, the whole
# graph, or any command.
#
#   <node> [ARGS...]          one node with its installed config/<node>.yaml:
#                             ros2 run <pkg> <node> --ros-args --params-file <share>/config/<node>.yaml -- ARGS
#                             (ARGS may hold further --ros-args blocks, e.g. -p use_sim_time:=true)
#   launch <graph> [ARGS...]  ros2 launch auv_mission_manager <graph>.launch.py ARGS
#                             (graph: mission_sim | vehicle | any launch file of auv_mission_manager)
#   <executable> [ARGS...]    another executable of the table below (mission_sim, plan_route, ...)
#   help                      this text; anything else is executed as a command (bash, ros2 topic list)
#
# With ROS from apt (/opt/ros/$ROS_DISTRO, the vehicle image) nodes start through `ros2 run`.
# Without it (the PyPI-wheel image: no ros2 CLI, no launch) the installed executable
# install/<pkg>/lib/<pkg>/<exe> (the file `ros2 run` runs) is executed directly, and the whole
# simulated graph is the `mission_sim` main job.
#
# Environment: AUV_ROOT (default /opt/auv; holds ros2_ws/install), AUV_DRY_RUN=1 prints the
# command instead of running it.
set -eo pipefail

AUV_ROOT="${AUV_ROOT:-/opt/auv}"
ROS_DISTRO="${ROS_DISTRO:-jazzy}"

# Executable -> package. Nodes (first group) get their installed config/<exe>.yaml.
declare -A PACKAGE_OF=(
  [route_planner]=auv_route_planner
  [path_planner]=auv_path_planner
  [sonar_sim]=auv_obstacle_sim
  [vehicle_sim]=auv_obstacle_sim
  [obstacle_estimator]=auv_obstacle_sim
  [mission_manager]=auv_mission_manager
  [mission_sim]=auv_mission_manager
  [mission_goal]=auv_mission_manager
  [plan_route]=auv_route_planner
  [make_graph]=auv_route_planner
  [plan_path]=auv_path_planner
  [simulate_sonar]=auv_obstacle_sim
)
NODES=" route_planner path_planner sonar_sim vehicle_sim obstacle_estimator mission_manager "

usage() { sed -n '2,19p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }

run() {
  if [[ "${AUV_DRY_RUN:-0}" == 1 ]]; then printf '%q ' "$@"; echo; exit 0; fi
  exec "$@"
}

# --- environment: apt ROS (+ the image's venv) or the repository's own env.sh (wheel venv) ---
if [[ -f "/opt/ros/$ROS_DISTRO/setup.bash" ]]; then
  HAVE_ROS2_CLI=1
  # shellcheck disable=SC1090
  source "/opt/ros/$ROS_DISTRO/setup.bash"
  # shellcheck disable=SC1091
  [[ -f "$AUV_ROOT/.venv/bin/activate" ]] && source "$AUV_ROOT/.venv/bin/activate"
  # shellcheck disable=SC1091
  source "$AUV_ROOT/ros2_ws/install/setup.bash"
else
  HAVE_ROS2_CLI=0
  # shellcheck disable=SC1091
  source "$AUV_ROOT/ros2_ws/env.sh"
fi

cmd="${1:-help}"
[[ $# -gt 0 ]] && shift

case "$cmd" in
  help|-h|--help)
    usage
    ;;
  launch)
    graph="${1:-mission_sim}"
    [[ $# -gt 0 ]] && shift
    if [[ "$HAVE_ROS2_CLI" != 1 ]]; then
      echo "entrypoint: no 'ros2 launch' in this image (PyPI wheels); run 'mission_sim' (the whole" \
           "simulated graph as processes) or the nodes one by one" >&2
      exit 2
    fi
    run ros2 launch auv_mission_manager "${graph%.launch.py}.launch.py" "$@"
    ;;
  *)
    pkg="${PACKAGE_OF[$cmd]:-}"
    if [[ -z "$pkg" ]]; then
      run "$cmd" "$@"   # any other command (bash, ros2 topic echo ..., python3 ...)
    fi
    ros_args=()
    if [[ "$NODES" == *" $cmd "* ]]; then
      config="$AUV_ROOT/ros2_ws/install/$pkg/share/$pkg/config/$cmd.yaml"
      [[ -f "$config" ]] && ros_args=(--ros-args --params-file "$config" --)
    fi
    if [[ "$HAVE_ROS2_CLI" == 1 ]]; then
      run ros2 run "$pkg" "$cmd" "${ros_args[@]}" "$@"
    else
      run "$AUV_ROOT/ros2_ws/install/$pkg/lib/$pkg/$cmd" "${ros_args[@]}" "$@"
    fi
    ;;
esac
