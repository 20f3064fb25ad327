"""Node ``route_planner``: the ``plan_route`` service (paper section 3 / 5), route and graph markers.

Loads the waypoint graph named by ``graph_file`` (default: the installed mission graph
``share/auv_route_planner/config/mission_graph.geojson``). A bad file does not stop the node: it
starts, logs the loader's message and answers every request with ``NO_GRAPH`` and that message.

Serves ``plan_route`` (auv_interfaces/srv/PlanRoute) in its own mutually exclusive callback group
under a SingleThreadedExecutor: a plan (0.1-1 s) holds back ``/clock`` and the parameter services,
which nothing here needs meanwhile, and the node spends far less CPU per ``/clock`` message than
under rclpy's MultiThreadedExecutor (the clock ticks 100 times per wall second). Publishes, after every
successful plan that is not a ``query_only`` one, ``route`` (auv_interfaces/Route; reliable,
transient local, depth 1); ``route_planner/route_markers`` of every route on ``route``, whoever
published it (the mission manager publishes each route it adopts: its own calls are queries);
``route_planner/graph_markers`` once at start (both MarkerArray, reliable, transient local, depth 1). Every bad request gets its error code and message; the
callback never raises.
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.service_introspection import ServiceIntrospectionState
from std_msgs.msg import Header

from auv_common.limits import SPEED_RANGE
from auv_common.node_main import run_node
from auv_interfaces.msg import Route
from auv_interfaces.srv import PlanRoute
from visualization_msgs.msg import MarkerArray

from .conversions import MAX_TIME_LIMIT, fill_response, graph_markers, request_from_msg, route_markers
from .core.exact import EXACT_OBJECTIVE_REFUSAL, EXACT_OBJECTIVES
from .core.graph import GraphError, WaypointGraph, load_geojson
from .core.planner import PlannerConfig, RouteResult, RouteStatus, plan_route

#: requests queue while a plan runs: the default depth (10) loses the 11th concurrent request
SERVICE_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

_F, _I, _S = "float", "int", "str"

#: name, default, type, description (with unit), range
PARAMS = [
    ("graph_file", "", _S, "GeoJSON waypoint graph; '' = installed config/mission_graph.geojson [-]", None),
    ("solver", "bbo", _S, "default solver: 'bbo', 'exact' or 'auto' [-]", None),
    ("objective", "priority", _S, "'priority' (max priority, eq. 6 tie-break) or 'paper' (eq. 17) [-]", None),
    ("method", "improved", _S, "BBO variant: 'improved', 'strong' (improved + stronger local search) or 'paper' [-]", None),
    ("population", 150, _I, "BBO habitats nPop [-]", (2, 5000)),
    ("iterations", 300, _I, "BBO iterations Iter_max [-]", (1, 100000)),
    ("stall_iterations", 0, _I, "stop the BBO after this many iterations without improvement; 0 = "
     "always run all iterations [-]", (0, 100000)),
    ("keep_rate", 0.6, _F, "BBO habitat keep rate (elitism) [-]", (0.0, 0.99)),
    ("emigration", 0.2, _F, "BBO maximum emigration rate E (lambda = 1 - mu) [-]", (0.01, 1.0)),
    ("mutation", 0.8, _F, "BBO maximum mutation rate m_max (eq. 3) [-]", (0.0, 1.0)),
    ("mutation_model", "rank", _S, "BBO mutation rate per rank k of P habitats: 'rank' (m_max k / (P - 1)) or "
     "'species' (eq. 3: m_max (1 - P_S / P_max), P_S the steady state of eqs. 1-2) [-]", None),
    ("seed", 0, _I, "seed of the node's random stream, which every plan with request seed -1 draws on "
     "(seeded once at start: the same requests in the same order get the same routes) [-]", (0, 2 ** 31 - 1)),
    ("speed", 3.0, _F, "vehicle speed V_AUV for eq. 4 edge times [m/s]", SPEED_RANGE),
    ("time_limit", 10.0, _F, "solver wall-time limit when a request's is 0 [s]", (0.01, MAX_TIME_LIMIT)),
    ("auto_time_limit", 1.0, _F, "exact-solver limit tried first by solver 'auto' [s]", (0.01, MAX_TIME_LIMIT)),
    ("frame_id", "map", _S, "frame of the route points and markers (graph frame) [-]", None),
    ("service_introspection", "off", _S, "plan_route service introspection on plan_route/_service_event: "
     "'off', 'metadata' or 'contents' (requests and responses, for tests and audits) [-]", None),
]

_EVENTS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
_INTROSPECTION = {"off": ServiceIntrospectionState.OFF, "metadata": ServiceIntrospectionState.METADATA,
                  "contents": ServiceIntrospectionState.CONTENTS}

_LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)


@dataclass(frozen=True)
class NodeConfig:
    """Node parameters, read once (see PARAMS)."""

    graph_file: str
    planner: PlannerConfig
    seed: int
    frame_id: str


def default_graph_file() -> str:
    """The installed mission graph (ament index share directory), or '' when not installed."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return str(Path(get_package_share_directory("auv_route_planner")) / "config" / "mission_graph.geojson")
    except Exception:  # noqa: BLE001 - package not installed (e.g. run from source)
        return ""


class RoutePlannerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("route_planner", **kwargs)
        for name, default, typ, desc, rng in PARAMS:
            d = ParameterDescriptor(description=desc)
            if rng is not None and typ == _F:
                d.floating_point_range = [FloatingPointRange(from_value=float(rng[0]), to_value=float(rng[1]))]
            elif rng is not None and typ == _I:
                d.integer_range = [IntegerRange(from_value=int(rng[0]), to_value=int(rng[1]), step=1)]
            self.declare_parameter(name, default, d)
        g = {n: self.get_parameter(n).value for n, *_ in PARAMS}
        self.cfg = NodeConfig(
            graph_file=str(g["graph_file"]) or default_graph_file(),
            planner=PlannerConfig(solver=g["solver"], objective=g["objective"], method=g["method"],
                                  population=int(g["population"]), iterations=int(g["iterations"]),
                                  stall_iterations=int(g["stall_iterations"]),
                                  keep_rate=float(g["keep_rate"]), emigration=float(g["emigration"]),
                                  max_mutation=float(g["mutation"]), mutation_model=str(g["mutation_model"]),
                                  time_limit=float(g["time_limit"]),
                                  auto_time_limit=float(g["auto_time_limit"]), speed=float(g["speed"])),
            seed=int(g["seed"]), frame_id=str(g["frame_id"]) or "map")
        if self.cfg.planner.solver == "exact" and self.cfg.planner.objective not in EXACT_OBJECTIVES:
            raise ValueError(f"parameters solver 'exact' and objective '{self.cfg.planner.objective}': "
                             f"{EXACT_OBJECTIVE_REFUSAL}")
        # one stream for the plans with request seed -1: a fresh draw each route call (re-plans
        # of a similar problem would otherwise repeat one search); callbacks run one at a time
        self._rng = np.random.default_rng(self.cfg.seed)
        self.graph: WaypointGraph | None = None
        self.graph_error = ""
        self._load_graph()
        self._lock = threading.Lock()
        self.route_id = 0
        self.requests = 0
        self.failures = 0
        self._cb_plan = MutuallyExclusiveCallbackGroup()
        self.pub_route = self.create_publisher(Route, "route", _LATCHED)
        self.pub_graph_markers = self.create_publisher(MarkerArray, "route_planner/graph_markers", _LATCHED)
        self.pub_route_markers = self.create_publisher(MarkerArray, "route_planner/route_markers", _LATCHED)
        self.srv = self.create_service(PlanRoute, "plan_route", self._on_plan, qos_profile=SERVICE_QOS,
                                       callback_group=self._cb_plan)
        self.create_subscription(Route, "route", self._on_route, _LATCHED)
        introspection = str(g["service_introspection"])
        if introspection not in _INTROSPECTION:
            raise ValueError(f"parameter service_introspection must be one of {sorted(_INTROSPECTION)}, "
                             f"got '{introspection}'")
        if introspection != "off":
            # transient local: an audit or test that subscribes late still gets the last 100 events
            self.srv.configure_introspection(self.get_clock(), _EVENTS, _INTROSPECTION[introspection])
        if self.graph is not None:
            self.pub_graph_markers.publish(graph_markers(self.graph, self._header()))
        self.get_logger().info(
            f"route_planner ready: graph {'OK' if self.graph is not None else 'MISSING'} "
            f"({self.cfg.graph_file or '<none>'}), solver {self.cfg.planner.solver}, "
            f"objective {self.cfg.planner.objective}, method {self.cfg.planner.method}")

    # ------------------------------------------------------------------ helpers
    def _load_graph(self) -> None:
        if not self.cfg.graph_file:
            self.graph_error = "no graph_file given and no installed mission graph found"
        else:
            try:
                self.graph = load_geojson(self.cfg.graph_file)
            except GraphError as exc:
                self.graph_error = f"graph not loaded: {exc}"
        if self.graph is None:
            self.get_logger().error(self.graph_error)
        else:
            self.get_logger().info(f"graph {self.cfg.graph_file}: {self.graph.n_nodes} nodes, "
                                   f"{self.graph.n_edges} edges, {int(self.graph.has_task.sum())} tasks")

    def _header(self) -> Header:
        return Header(stamp=self.get_clock().now().to_msg(), frame_id=self.cfg.frame_id)

    # ------------------------------------------------------------------ service
    def _on_route(self, msg: Route) -> None:
        """The markers of the route now on ``route`` (this node's answer or the mission's)."""
        try:
            self.pub_route_markers.publish(route_markers(msg, msg.header))
        except Exception as exc:  # noqa: BLE001 - a malformed route is logged, the node goes on
            self.get_logger().warn(f"a route on 'route' got no markers: {type(exc).__name__}: {exc}",
                                   throttle_duration_sec=5.0)

    def _on_plan(self, request, response):
        """plan_route callback: never raises; every failure is an error code + message."""
        self.requests += 1
        header = self._header()
        try:
            # said before a search that can take up to its time limit (the answer's line follows)
            self.get_logger().info(
                f"plan_route request {request.start_id}->{request.target_id} budget "
                f"{_safe_float(request.available_time):.1f} s, {len(request.excluded_edge_ids)} edge(s) excluded, "
                f"solver {(request.solver or self.cfg.planner.solver)[:16]!r}: planning")
            return self._plan(request, response, header)
        except Exception as exc:  # noqa: BLE001 - the callback must never raise
            self.failures += 1
            self.get_logger().error(f"plan_route internal error: {type(exc).__name__}: {exc}")
            response.error_code = int(RouteStatus.INTERNAL_ERROR)
            response.error_msg = f"internal error: {type(exc).__name__}: {exc}"
            response.route = Route(header=header)
            response.fastest_route = Route(header=header)
            response.upper_bound = math.nan
            response.optimality_gap = math.nan
            return response

    def _plan(self, request, response, header: Header):
        pc = self.cfg.planner
        req, solver, time_limit, seed, bad = request_from_msg(request, pc.speed)
        if self.graph is None:
            res = RouteResult(status=RouteStatus.NO_GRAPH, message=self.graph_error,
                              available_time=_safe_float(request.available_time))
        elif bad is not None:
            res = RouteResult(status=bad[0], message=bad[1], available_time=_safe_float(request.available_time))
        elif (solver or pc.solver) == "exact" and pc.objective not in EXACT_OBJECTIVES:
            res = RouteResult(status=RouteStatus.INVALID_REQUEST,
                              message=f"solver 'exact' with the node's objective '{pc.objective}': "
                                      f"{EXACT_OBJECTIVE_REFUSAL}",
                              available_time=_safe_float(request.available_time))
        else:
            cfg = pc
            if solver is not None or time_limit is not None:
                from dataclasses import replace
                cfg = replace(pc, solver=solver or pc.solver, time_limit=time_limit or pc.time_limit)
            rng = self._rng if seed is None else np.random.default_rng(seed)
            # a SIGINT/SIGTERM during a search ends it (the answer cannot be sent any more)
            res = plan_route(self.graph, req, cfg, rng, stop=lambda: not self.context.ok())
        if res.ok:
            with self._lock:
                self.route_id += 1
                rid = self.route_id
        else:
            rid = 0
            self.failures += 1
        fill_response(response, res, self.graph, rid, header)
        if res.ok:
            if not request.query_only:
                self.pub_route.publish(response.route)
            self.get_logger().info(
                f"plan_route {req.start}->{req.target} budget {req.available_time:.1f} s: "
                f"route #{rid} {'-'.join(map(str, res.node_ids))}, priority {res.priority:g}, "
                f"{res.tasks} tasks, {res.route_time:.1f} s, {res.solver}, {res.planning_time:.3f} s"
                + (" (query_only: not published)" if request.query_only else ""))
        else:
            self.get_logger().warn(f"plan_route {request.start_id}->{request.target_id}: "
                                   f"{res.status.name}: {res.message}")
        return response


def _safe_float(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def main(args=None) -> None:
    """Jazzy main (:func:`auv_common.node_main.run_node`, a SingleThreadedExecutor): a bad
    parameter exits 2."""
    run_node(RoutePlannerNode, args, name="route_planner", num_threads=1)


if __name__ == "__main__":
    main()
