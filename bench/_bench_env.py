"""Imported first by every benchmark script: outside the built workspace they would stop on a
ModuleNotFoundError deep inside; this says what to do instead (exit code 2)."""
import importlib.util
import sys

_PACKAGES = ("numpy", "rclpy", "auv_common", "auv_route_planner", "auv_path_planner", "auv_obstacle_sim", "auv_mission_manager")
_missing = [p for p in _PACKAGES if importlib.util.find_spec(p) is None]
if _missing:
    sys.stderr.write(f"{sys.argv[0]}: {', '.join(_missing)} not importable: run the benchmarks with "
                     "'make bench' (BENCH_ARGS=...), or 'make build' and then "
                     "'source ros2_ws/env.sh' before 'python bench/...'\n")
    raise SystemExit(2)
