# Source me (bash): activates the workspace venv and the built colcon workspace so that every
# installed executable and message type works. Safe under `set -u`.
#   source ros2_ws/env.sh
_auv_ws_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
_auv_root="$(dirname "$_auv_ws_dir")"
if [[ ! -f "$_auv_root/.venv/bin/activate" || ! -f "$_auv_ws_dir/install/setup.bash" ]]; then
  echo "ros2_ws/env.sh: the workspace is not built yet; run 'make build' in $_auv_root first" >&2
  unset _auv_ws_dir _auv_root
  return 1 2>/dev/null || exit 1
fi
case $- in *u*) _auv_had_u=1; set +u ;; *) _auv_had_u=0 ;; esac
# shellcheck disable=SC1091
source "$_auv_root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
source "$_auv_ws_dir/install/setup.bash"
# No `ros2` CLI from the wheels: put every package's lib/<pkg>/ (what `ros2 run` searches) on PATH,
# so `plan_route ...` or `route_planner --ros-args ...` runs by name.
for _auv_lib in "$_auv_ws_dir"/install/*/lib/*/; do
  [[ -d $_auv_lib ]] && PATH="${_auv_lib%/}:$PATH"
done
export PATH
unset _auv_lib
# Simulation and tests: keep DDS discovery on this machine unless the caller chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
[[ $_auv_had_u == 1 ]] && set -u
unset _auv_ws_dir _auv_root _auv_had_u
