"""Pure Python/numpy core of auv_route_planner: no rclpy, no message types.

Public API: :mod:`.graph` (WaypointGraph, load_geojson, write_geojson, GraphError),
:mod:`.generate` (make_paper_graph), :mod:`.planner` (RouteRequest, RouteResult, RouteStatus,
PlannerConfig, plan_route, fastest_route); solvers in :mod:`.bbo` and :mod:`.exact`.
"""
from .generate import make_paper_graph
from .graph import GraphError, WaypointGraph, load_geojson, write_geojson
from .planner import (FastestRoute, PlannerConfig, RouteRequest, RouteResult, RouteStatus,
                      fastest_route, plan_route)

__all__ = ["GraphError", "WaypointGraph", "load_geojson", "write_geojson", "make_paper_graph",
           "FastestRoute", "PlannerConfig", "RouteRequest", "RouteResult", "RouteStatus",
           "fastest_route", "plan_route"]
