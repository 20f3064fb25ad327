"""Offline mission: the SAME :class:`MissionStateMachine` driven synchronously in one process.

The driver executes the machine's commands against the real cores, stepping simulated time:

* ``RequestRoute``  -> ``auv_route_planner.core.planner.plan_route`` (BBO / exact / auto).
* ``AnnounceRoute`` -> obstacles placed on the legs of the route adopted (eq. 13), as sonar_sim
  places them on the manager's ``route`` in the node graph.
* ``RequestPath``   -> ``auv_path_planner.core.planner.plan_path`` with an ``ObstacleField`` made
  of the estimator's confirmed tracks (``TrackManager.tracks(...).to_field()``) plus the
  STATIC_KNOWN obstacles (the chart: the "offline map" of the paper's first obstacle kind) of
  every leg world, which ``sonar_sim`` publishes on ``obstacles/known`` in the node graph.
* ``FlyPath``       -> ``VehicleFollower`` steps of ``dt`` seconds; every step the ground truth of
  every leg ``World`` (all obstacles placed so far, wherever they have moved) is pinged by the
  ``SonarModel`` (truth ids keyed by (edge, id)) and the pings feed the
  ``TrackManager``; the true clearance / collisions are measured against the same worlds. Every
  ``replan_check_interval`` the rest of the active path is checked against the predicted
  keep-outs of the tracks; when it is cut, the rest of the leg is replanned from the vehicle's
  position (what the ``path_planner`` node does) and handed to the machine as ``MidLegReplan``.
  Arrival = within ``arrival_radius`` of the leg goal (or end of the path) -> ``LegArrived``.
* ``PerformTask``   -> the clock advances by the task duration (vehicle holding) -> ``TaskCompleted``.

Obstacles are placed per leg with ``World.add_leg`` (eq. 13, the one scenario generator) for
every leg of a route as soon as the mission adopts it (``AnnounceRoute``; a direct route home
too, an answer it does not use never: as ``sonar_sim`` does with the manager's ``route``),
with ``t0`` = the leg's planned departure (now + cumulative ``leg_times``), so moving ones cross
the leg in its operating window. Each leg corridor has its own ``World`` (its own random
streams); every step evaluates all of them, as ``sonar_sim``'s one world is. (Until 2026-12-14
only the worlds of corridors within ``sonar_max_range + 250`` m of the vehicle were: a moving
obstacle that had wandered from its own leg was neither sensed nor hit; seeds 1-10 flew their
legs 1.10x their first plans on average then, 1.13x now.)

Planning is instantaneous in mission time here (the ROS graph pays planning on the clock).
Determinism: every random stream is spawned from ``numpy.random.default_rng(seed)``; the
machine's ``trace`` (every decision, with mission times) is identical for the same seed.
"""
from __future__ import annotations

import json
import math
import numbers
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from auv_common.limits import SPEED_RANGE

from . import decisions as dec
from . import state_machine as smod
from .log import MissionLog
from .state_machine import (
    AnnounceRoute, Evade, Finish, FlyPath, GoalReceived, LegArrived, MidLegReplan, MissionConfig, MissionResultInfo,
    MissionStateMachine, PathAnswer, PathInfo, PerformTask, RaiseReplanFlag, RequestPath,
    RequestRoute, RouteAnswer, RouteInfo, StopVehicle, TaskCompleted, Tick, VehicleStopped)

__all__ = ["MissionScenario", "MISSION_PARAMETERS", "OfflineMissionResult", "run_offline_mission", "route_info_from_result",
           "path_info_from_result", "load_mission_graph", "hindsight_optimum", "hindsight_fields", "DEFAULT_SCENARIO"]


#: The scenario fields that configure the mission core (``MissionConfig`` fields and
#: ``mission_manager`` node parameters of the same names).
MISSION_PARAMETERS = ("speed", "replan_rel_tol", "replan_abs_tol", "divert_margin", "route_reserve",
                      "route_reserve_fraction", "reserve_prior_time", "reclaim_slack", "fill_slack",
                      "blocked_hold_time", "blocked_holds", "accept_violation", "escape_violation",
                      "optional_tasks", "skip_blocked_goals", "blocked_goal_wait", "stand_off_destination",
                      "midleg_divert")


@dataclass(frozen=True)
class MissionScenario:
    """A mission scenario (the main job's ``--scenario`` JSON file has these keys).

    Attributes:
        name: label.
        graph_file: GeoJSON mission graph; "" = the route planner's installed mission graph, or
            (when not installed) a generated paper graph (``graph_nodes``/``graph_edges``/``graph_seed``).
        graph_nodes, graph_edges, graph_seed: generated graph (paper 6C: 40 nodes, 1320 edges).
        start_id, target_id: mission start / destination waypoints (paper: 1 and 40).
        budget: mission available time T_Available [s] (paper 10800).
        speed: vehicle speed [m/s] (paper 3).
        seed: mission seed (obstacles, sonar, planners).
        obstacle_kinds: leg scenario kinds drawn per leg ("static", "moving", "current").
        obstacle_leg_probability: probability that a leg corridor gets obstacles [0, 1].
        obstacles_per_leg: (min, max) obstacles on a leg that gets obstacles.
            (These three are ``World.add_random_leg``'s draw, which ``sonar_sim`` makes in the
            node graph too: the main job passes them, the sonar range and field of view,
            ``max_track_sigma`` and the mid-leg horizon / interval to the nodes.)
        dt: simulation step [s]; replan_check_interval: mid-leg path check period [s] (the node
            graph's path_planner ``replan_rate`` is its inverse).
        midleg_horizon: only a cut of the active path within this many seconds ahead triggers a
            mid-leg replan [s]; midleg_min_interval: minimum time between mid-leg replans [s];
            midleg_max_interval: the interval doubles after each mid-leg replan of the leg that is
            not adopted, up to this [s] (``auv_path_planner.core.planner.replan_interval``, the
            node's ``replan_max_interval``).
        max_track_sigma: confirmed tracks whose largest position sigma now exceeds this are
            left out of the planner's field [m] (path_planner ``max_track_sigma``).
        arrival_radius: leg done within this distance of the leg goal [m].
        sonar_max_range: sonar range [m] (150 m, sonar_sim's default; a forward-looking
            obstacle-avoidance sonar); sonar_fov_deg: horizontal field of view [deg].
        route_solver: route planner solver ("bbo", "exact", "auto"); route_time_limit [s] (10: the
            route_planner node's default ``time_limit``; the main job passes both to the node).
        route_population, route_iterations: BBO settings (paper 150, 300);
            route_stall_iterations: the route BBO stops after this many iterations without
            improvement, 0 = never (route_planner ``stall_iterations``; measured with 100 on
            seeds 1-40: route CPU -32 %, 37/40 missions at the destination against 39/40).
        path_population, path_iterations: path BBO settings (paper 50, 100).
        hold_short_wait: path planner ``hold_short_wait`` [s]: a path to a goal inside a
            predicted keep-out at the arrival stops short of it when the goal is predicted clear
            within this; the stop recovery then asks again from there. 0 = off (the
            least-violation path into the keep-out is flown, as before session 15).
        replan_rel_tol, replan_abs_tol, divert_margin, route_reserve, route_reserve_fraction,
        reserve_prior_time, reclaim_slack, fill_slack, blocked_hold_time, blocked_holds,
        accept_violation, escape_violation, optional_tasks, skip_blocked_goals, blocked_goal_wait,
        stand_off_destination, midleg_divert: MissionConfig
            fields (route_reserve_fraction is the prior of the measured overrun ratio, see
            ``MissionStateMachine.overrun_fraction``). ``accept_violation`` = 0 flies only paths
            the planner reports collision free (a path with a known keep-out violation was the
            cause of the ground-truth collisions measured); the default stays the node's 15 m
            until the hold below no longer ends missions by leg timeout.
        midleg_hold_lead: mid-leg, when the active path is cut by a predicted keep-out and no
            collision-free replan is found, the vehicle keeps flying while the first cut is more
            than this far ahead [s] and otherwise stops where it is (its clear position) and asks
            for a path from there every stop period (the recovery of a vehicle stopped short).
        hold_guard, evade_horizon, evade_margin: the hold guard (default on; the path planner
            node's ``hold_guard`` parameters): a vehicle holding still (at a waypoint for a task,
            or stopped short) whose position is predicted within ``evade_margin`` [m] of a
            keep-out in the next ``evade_horizon`` [s] flies a checked straight retreat
            (``auv_path_planner.core.retreat``; see ``_OfflineDriver._evade_if_threatened``).
        safety_stops: True = the mid-leg hold above (use with accept_violation = 0); False
            (default) = mid-leg, an invalid replan with less violation than the active path is
            flown, the active path is kept otherwise. Measured (README): safety stops remove the
            rest of the true collisions but holds end missions by leg timeout or overrun.
    """

    name: str = "paper-6C"
    graph_file: str = ""
    graph_nodes: int = 40
    graph_edges: int = 1320
    graph_seed: int = 1
    start_id: int = 1
    target_id: int = 40
    budget: float = 10800.0
    speed: float = 3.0
    seed: int = 1
    obstacle_kinds: tuple = ("static", "moving", "current")
    obstacle_leg_probability: float = 0.5
    obstacles_per_leg: tuple = (2, 6)
    dt: float = 1.0
    replan_check_interval: float = 5.0
    midleg_horizon: float = 180.0
    midleg_min_interval: float = 15.0
    midleg_max_interval: float = 60.0
    max_track_sigma: float = 20.0
    arrival_radius: float = 5.0
    sonar_max_range: float = 150.0
    sonar_fov_deg: float = 130.0
    route_solver: str = "bbo"
    route_time_limit: float = 10.0
    route_population: int = 150
    route_iterations: int = 300
    route_stall_iterations: int = 0
    path_population: int = 50
    path_iterations: int = 100
    hold_short_wait: float = 120.0
    replan_rel_tol: float = 0.01
    replan_abs_tol: float = 5.0
    divert_margin: float = 30.0
    route_reserve: float = 0.0
    route_reserve_fraction: float = 0.02
    reserve_prior_time: float = 3600.0
    reclaim_slack: float = 60.0
    fill_slack: float = 0.0
    blocked_hold_time: float = 60.0
    blocked_holds: int = 10
    accept_violation: float = 15.0
    escape_violation: float = 60.0
    optional_tasks: bool = False
    skip_blocked_goals: bool = True
    blocked_goal_wait: float = 300.0
    stand_off_destination: bool = True
    midleg_divert: bool = True
    midleg_hold_lead: float = 60.0
    evade_horizon: float = 60.0
    evade_margin: float = 10.0
    hold_guard: bool = True
    safety_stops: bool = False

    def __post_init__(self) -> None:
        self._check_types()
        object.__setattr__(self, "obstacle_kinds", tuple(self.obstacle_kinds))
        object.__setattr__(self, "obstacles_per_leg", tuple(int(v) for v in self.obstacles_per_leg))
        for name in ("seed", "graph_seed", "route_stall_iterations"):
            if getattr(self, name) < 0:
                raise ValueError(f"MissionScenario.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("graph_nodes", "graph_edges", "route_population", "route_iterations",
                     "path_population", "path_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"MissionScenario.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("budget", "speed", "dt", "replan_check_interval", "arrival_radius",
                     "sonar_max_range", "route_time_limit"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"MissionScenario.{name} must be finite and > 0, got {v}")
        lo, hi = SPEED_RANGE            # the nodes' range: the main job passes it to every node
        if not lo <= self.speed <= hi:
            raise ValueError(f"MissionScenario.speed must be in [{lo:g}, {hi:g}] m/s, got {self.speed}")
        if not 0.01 <= self.replan_check_interval <= 100.0:
            # path_planner's replan_rate (its inverse) is in [0.01, 100] Hz
            raise ValueError("MissionScenario.replan_check_interval must be in [0.01, 100] s, got "
                             f"{self.replan_check_interval}")
        for name in ("midleg_hold_lead", "midleg_min_interval", "midleg_max_interval", "hold_short_wait"):
            if not (math.isfinite(float(getattr(self, name))) and getattr(self, name) >= 0):
                raise ValueError(f"MissionScenario.{name} must be finite and >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.obstacle_leg_probability <= 1.0:
            raise ValueError("MissionScenario.obstacle_leg_probability must be in [0, 1]")
        lo, hi = self.obstacles_per_leg
        if not 0 <= lo <= hi:
            raise ValueError("MissionScenario.obstacles_per_leg must be (min, max) with 0 <= min <= max")
        for k in self.obstacle_kinds:
            if k not in ("static", "moving", "current"):
                raise ValueError(f"MissionScenario.obstacle_kinds: unknown kind {k!r}")
        if self.route_solver not in ("bbo", "exact", "auto"):
            raise ValueError(f"MissionScenario.route_solver must be 'bbo', 'exact' or 'auto', got {self.route_solver!r}")
        if int(self.start_id) == int(self.target_id):
            raise ValueError(f"MissionScenario.start_id and target_id are the same waypoint ({self.start_id})")
        self.mission_config()

    def _check_types(self) -> None:
        """Every field of the type of its default (a scenario file's ``"seed": "x"``, ``"budget":
        true`` or ``"obstacle_kinds": "static"`` is refused by name, not run or crashed on)."""
        def is_bool(v) -> bool:
            return isinstance(v, (bool, np.bool_))

        def is_int(v) -> bool:
            return isinstance(v, numbers.Integral) and not is_bool(v)

        for f in fields(self):
            v, d = getattr(self, f.name), f.default
            if isinstance(d, bool):
                ok, want = is_bool(v), "true or false"
            elif isinstance(d, int):
                ok, want = is_int(v), "an integer"
            elif isinstance(d, float):
                ok, want = isinstance(v, numbers.Real) and not is_bool(v), "a number"
            elif isinstance(d, str):
                ok, want = isinstance(v, str), "a string"
            else:                                   # the two tuples
                ok, want = isinstance(v, (list, tuple)), "a list"
            if not ok:
                raise ValueError(f"MissionScenario.{f.name} must be {want}, got {v!r}")
        if not all(isinstance(k, str) for k in self.obstacle_kinds):
            raise ValueError(f"MissionScenario.obstacle_kinds must be a list of kind names, got {self.obstacle_kinds!r}")
        if len(self.obstacles_per_leg) != 2 or not all(is_int(v) for v in self.obstacles_per_leg):
            raise ValueError(f"MissionScenario.obstacles_per_leg must be [min, max] integers, got {self.obstacles_per_leg!r}")

    def mission_config(self) -> MissionConfig:
        """The ``MissionConfig`` of this scenario: its :data:`MISSION_PARAMETERS` fields."""
        return MissionConfig(**self.mission_parameters())

    def mission_parameters(self) -> dict[str, float | int]:
        """{name: value} of the :data:`MISSION_PARAMETERS` fields (the main job passes them to
        the ``mission_manager`` node, which has parameters of the same names, so the node
        graph and the offline mode run the state machine with one configuration)."""
        kinds = {f.name: type(f.default) for f in fields(MissionConfig)}
        return {n: kinds[n](getattr(self, n)) for n in MISSION_PARAMETERS}

    def to_dict(self) -> dict:
        d = asdict(self)
        d["obstacle_kinds"] = list(self.obstacle_kinds)
        d["obstacles_per_leg"] = list(self.obstacles_per_leg)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "MissionScenario":
        names = {f.name for f in fields(cls)}
        bad = set(d) - names
        if bad:
            raise ValueError(f"mission scenario: unknown field {sorted(bad)[0]!r}")
        return cls(**d)

    @classmethod
    def from_file(cls, path: str | Path) -> "MissionScenario":
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"{path}: cannot read mission scenario: {exc}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: mission scenario must be a JSON object")
        gf = data.get("graph_file")
        if isinstance(gf, str) and gf and not Path(gf).is_absolute():
            # relative to the scenario file, made absolute: it goes to the nodes and start_nodes.sh
            data = {**data, "graph_file": str(Path(path).absolute().parent / gf)}
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: {exc}") from None


DEFAULT_SCENARIO = MissionScenario()


def load_mission_graph(scenario: MissionScenario, default_file: str | Path | None = None):
    """The scenario's WaypointGraph: its ``graph_file``, else ``default_file``, else generated."""
    from auv_route_planner.core.graph import load_geojson
    f = scenario.graph_file or (str(default_file) if default_file else "")
    if f:
        return load_geojson(f)
    from auv_route_planner.core.generate import make_paper_graph
    return make_paper_graph(scenario.graph_nodes, np.random.default_rng(scenario.graph_seed),
                            n_edges=scenario.graph_edges, name="generated-mission-graph")


# ---------------------------------------------------------------------------- conversions
def route_info_from_result(res) -> RouteInfo | None:
    """RouteInfo from an ``auv_route_planner.core.planner.RouteResult`` (None without a route)."""
    if not res.node_ids:
        return None
    return RouteInfo(node_ids=tuple(int(n) for n in res.node_ids), edge_ids=tuple(int(e) for e in res.edge_ids),
                     leg_times=tuple(float(t) for t in res.leg_times), route_time=float(res.route_time),
                     priority=float(res.priority), n_tasks=int(res.tasks), valid=bool(res.valid),
                     available_time=float(res.available_time), cpu_time=float(res.planning_time),
                     solver=str(res.solver), gap=float(res.gap), task_edge_ids=tuple(res.task_edge_ids))


def path_info_from_result(res) -> PathInfo:
    """PathInfo from an ``auv_path_planner.core.planner.PathResult``."""
    return PathInfo(points=np.asarray(res.points, float), times=np.asarray(res.times, float),
                    flight_time=float(res.flight_time), length=float(res.length),
                    violation=float(res.violation), valid=bool(res.valid), cost=float(res.cost),
                    cpu_time=float(res.planning_time), min_clearance=float(res.min_clearance),
                    history=res.history, goal_blocked=bool(res.goal_blocked))


# ---------------------------------------------------------------------------- result
@dataclass
class OfflineMissionResult:
    """Everything one offline mission produced.

    ``result``: the machine's result; ``log``: Table 2; ``trace``: the machine's decisions;
    ``route_requests``: every RequestRoute issued; ``replan_flags``: every RaiseReplanFlag;
    ``legs``: per flown leg a dict (edge, nodes, planned paths, flown track and its stamps, the
    positions inside a true obstacle, the obstacles within ``TRAIL_RANGE`` with their trails,
    min true clearance [m], collision steps); ``route_histories``/``path_histories``: planner
    convergence; ``measured``: edge id -> actual time [s]; ``cpu_route``/``cpu_path``: planning
    CPU [s]; ``wall_time`` [s]; ``min_clearance``: smallest true clearance over the mission [m];
    ``holds``: the driver's mid-leg stops; ``counters``: the machine's (``MissionStateMachine.counters``).
    """

    scenario: MissionScenario
    result: MissionResultInfo
    log: MissionLog
    trace: list[str]
    route_requests: list[RequestRoute]
    replan_flags: list[RaiseReplanFlag]
    legs: list[dict]
    route_histories: list[list[float]]
    path_histories: list[dict]
    routes: list[RouteInfo]
    measured: dict[int, float]
    cpu_route: float
    cpu_path: float
    wall_time: float
    min_clearance: float
    collision_steps: int
    visited_edges: list[int] = field(default_factory=list)
    blocked_edges: list[int] = field(default_factory=list)
    holds: int = 0
    counters: dict[str, int] = field(default_factory=dict)

    def summary(self) -> dict:
        r = self.result
        return {
            **r.summary(), "cpu_route": self.cpu_route, "cpu_path": self.cpu_path, "wall_time": self.wall_time,
            "min_true_clearance": self.min_clearance if math.isfinite(self.min_clearance) else None,
            "collision_steps": self.collision_steps, "holds": self.holds, **self.counters,
            "collision_legs": [[k, int(lg["edge_id"])] for k, lg in enumerate(self.legs)
                               if int(lg.get("collision_steps", 0)) > 0],
            "seed": self.scenario.seed,
            "budget": self.scenario.budget,
            **self.log.end_game(r.elapsed_time + r.remaining_time, r.remaining_time),
            "between_legs": self.log.between_legs(r.elapsed_time),
        }


# ---------------------------------------------------------------------------- driver
#: [s] of mission time between two samples of an obstacle's trail on the leg plots (both modes)
TRAIL_PERIOD = 20.0


class _OfflineDriver:
    STOP_TIME = 10.0      # [s] between stop reports of a vehicle held short of the leg goal
    TRAIL_RANGE = 1000.0  # [m] obstacles this close to the vehicle are drawn on its leg's panel
    def __init__(self, graph, scenario: MissionScenario, rng: np.random.Generator) -> None:
        from auv_obstacle_sim.core.estimator import TrackManager
        from auv_obstacle_sim.core.sonar import SonarModel
        from auv_obstacle_sim.core.vehicle import VehicleConfig, VehicleFollower
        from auv_path_planner.core.planner import PathPlannerConfig
        from auv_route_planner.core.planner import PlannerConfig

        self.graph = graph
        self.sc = scenario
        seeds = rng.integers(0, 2 ** 63 - 1, size=6)
        self.rng_route = np.random.default_rng(seeds[0])
        self.rng_path = np.random.default_rng(seeds[1])
        self.rng_world = np.random.default_rng(seeds[2])
        self.rng_sonar = np.random.default_rng(seeds[3])
        self.rng_place = np.random.default_rng(seeds[4])
        self.route_cfg = PlannerConfig(solver=scenario.route_solver, population=scenario.route_population,
                                       iterations=scenario.route_iterations, speed=scenario.speed,
                                       stall_iterations=scenario.route_stall_iterations,
                                       time_limit=scenario.route_time_limit)
        self.path_cfg = PathPlannerConfig(speed=scenario.speed, population=scenario.path_population,
                                          iterations=scenario.path_iterations,
                                          hold_short_wait=scenario.hold_short_wait)
        self.sonar = SonarModel(max_range=scenario.sonar_max_range,
                                horizontal_fov=math.radians(scenario.sonar_fov_deg))
        self.tracker = TrackManager()
        start = graph.positions[graph.node_index(scenario.start_id)]
        self.vehicle = VehicleFollower(start, config=VehicleConfig(speed=scenario.speed))
        self.t = 0.0
        self.worlds: dict[int, Any] = {}
        self.known: dict[int, Any] = {}          # edge -> ObstacleField of STATIC_KNOWN obstacles
        self.chart = None                        # all of them in edge order (None: none yet)
        self.sm = MissionStateMachine(graph, scenario.mission_config())
        self.ping_id = 0
        self.route_requests: list[RequestRoute] = []
        self.flags: list[RaiseReplanFlag] = []
        self.legs: list[dict] = []
        self.route_hist: list[list[float]] = []
        self.path_hist: list[dict] = []
        self.routes: list[RouteInfo] = []
        self.cpu_route = 0.0
        self.cpu_path = 0.0
        self.finished = False
        self._last_midleg = -math.inf
        self._midleg_failures = 0      # the leg's consecutive mid-leg replans not adopted
        self._stand_off = False        # the active leg's plans stand off a blocked goal
        self._flying = False           # inside the flight loop of a leg
        self._leg_goal: np.ndarray | None = None     # the goal of the last leg flown
        self.holds = 0                 # mid-leg stops in front of a predicted keep-out

    # ---------------------------------------------------------------- world
    ID_STRIDE = 1_000_000    # evaluation/estimator key of an obstacle: edge * ID_STRIDE + its id in the leg world

    def _world_for(self, edge_id: int, a, b, depart_time: float | None = None):
        """The ground-truth ``World`` of leg ``edge_id`` (corridor ``a`` -> ``b`` [m]), created on
        first use with obstacles whose ``t0`` is ``depart_time`` [s] (default: now)."""
        from auv_obstacle_sim.core.world import World
        from auv_path_planner.core.obstacles import ObstacleField, ObstacleKind
        if edge_id not in self.worlds:
            w = World((), rng=np.random.default_rng(self.rng_world.integers(0, 2 ** 63 - 1)))
            # the same draw as sonar_sim's in the node graph (World.add_random_leg)
            w.add_random_leg(a, b, self.rng_place, self.sc.obstacle_kinds, self.sc.obstacles_per_leg,
                             self.sc.obstacle_leg_probability,
                             depart_time=self.t if depart_time is None else float(depart_time),
                             speed=self.sc.speed)
            self.worlds[edge_id] = w
            known = ObstacleField.from_specs([s for s in w.specs if s.kind == ObstacleKind.STATIC_KNOWN])
            if len(known):      # the chart changes only here, not on every plan and check
                self.known[edge_id] = known
                self.chart = ObstacleField.concatenate([k for _, k in sorted(self.known.items())])
        return self.worlds[edge_id]

    def _truth(self):
        """Ground truth of every leg world at ``self.t``, concatenated (one world, as sonar_sim
        has it: a moving obstacle is met wherever it has gone, not only near its own leg); ids
        keyed by (edge, id) as ``edge * ID_STRIDE + id`` (ids repeat across leg worlds)."""
        from auv_obstacle_sim.core.world import Truth
        parts = [(e, w.truth_at(self.t)) for e, w in sorted(self.worlds.items()) if len(w)]
        if not parts:
            return None
        if len(parts) == 1:
            e, tr = parts[0]
            return replace(tr, ids=np.asarray(tr.ids, np.int64) + e * self.ID_STRIDE)
        return Truth(t=self.t, positions=np.concatenate([p.positions for _, p in parts]),
                     velocities=np.concatenate([p.velocities for _, p in parts]),
                     radii=np.concatenate([p.radii for _, p in parts]),
                     kinds=np.concatenate([p.kinds for _, p in parts]),
                     ids=np.concatenate([np.asarray(p.ids, np.int64) + e * self.ID_STRIDE for e, p in parts]))

    def _field(self):
        """Planner field: confirmed tracks + the chart (the STATIC_KNOWN obstacles of every leg
        world, which sonar_sim publishes on ``obstacles/known`` in the node graph)."""
        from auv_path_planner.core.obstacles import ObstacleField
        tr = self.tracker.tracks(confirmed_only=True, t=self.t)
        f = tr.to_field() if tr.n else ObstacleField.empty()
        if len(f):
            # tracks whose position is no longer known (coasted, sigma above the limit) are
            # dropped: their growing keep-outs would block the whole neighbourhood
            sig = np.sqrt(np.maximum(np.linalg.eigvalsh(np.asarray(tr.covariance)[:, :3, :3])[:, -1], 0.0))
            keep = sig <= self.sc.max_track_sigma
            f = f.subset(keep) if not keep.all() else f
        return f if self.chart is None else ObstacleField.concatenate([f, self.chart])

    # ---------------------------------------------------------------- commands
    def run(self, start_id: int, target_id: int, budget: float) -> None:
        pending = list(self.sm.handle(GoalReceived(self.t, start_id, target_id, budget)))
        while not self.finished:
            if not pending and self.sm.state == smod.State.FOLLOWING and self._leg_goal is not None:
                # nothing to do but fly on: a recovery after a hold in front of the goal left the
                # vehicle holding (the flight loop asks again after each stop time, as the node does)
                pending = self._follow(self._leg_goal)
            if not pending:
                break
            cmd = pending.pop(0)
            pending.extend(self._execute(cmd))

    def _execute(self, cmd) -> list:
        if isinstance(cmd, RequestRoute):
            return self._route(cmd)
        if isinstance(cmd, RequestPath):
            return self._path(cmd)
        if isinstance(cmd, AnnounceRoute):
            return self._announce(cmd)
        if isinstance(cmd, FlyPath):
            return self._fly(cmd)
        if isinstance(cmd, PerformTask):
            return self._task(cmd)
        if isinstance(cmd, RaiseReplanFlag):
            self.flags.append(cmd)
            return []
        if isinstance(cmd, StopVehicle):
            self.vehicle.set_path([self.vehicle.position])
            return []
        if isinstance(cmd, Finish):
            self.finished = True
            return []
        return []

    def _route(self, cmd: RequestRoute) -> list:
        from auv_route_planner.core.planner import RouteRequest, plan_route
        self.route_requests.append(cmd)
        req = RouteRequest(start=cmd.start_id, target=cmd.target_id, available_time=cmd.available_time,
                           speed=self.sc.speed, excluded_edge_ids=tuple(cmd.excluded_edge_ids),
                           edge_time_overrides=dict(zip(cmd.override_edge_ids, cmd.override_edge_times)),
                           optional_tasks=cmd.optional_tasks)
        res = plan_route(self.graph, req, self.route_cfg, self.rng_route)
        self.cpu_route += float(res.planning_time)
        self.route_hist.append(list(getattr(res, "history", []) or []))
        info = route_info_from_result(res)
        if info is not None and int(res.status) == 0:
            self.routes.append(info)
        return self.sm.handle(RouteAnswer(self.t, cmd.request_id, int(res.status), res.message,
                                          route=info if int(res.status) == 0 else None,
                                          cpu_time=float(res.planning_time)))

    def _announce(self, cmd: AnnounceRoute) -> list:
        """Every leg of the route the mission now flies gets its obstacles (as sonar_sim does
        with the manager's ``route`` in the ROS graph), each with t0 = its planned departure, so
        the next leg's obstacles are there to be seen."""
        info, t_dep = cmd.route, self.t
        for k, e in enumerate(info.edge_ids):
            if e not in self.worlds:
                a = self.graph.positions[self.graph.node_index(info.node_ids[k])]
                b = self.graph.positions[self.graph.node_index(info.node_ids[k + 1])]
                self._world_for(e, a, b, depart_time=t_dep)
            t_dep += float(info.leg_times[k]) if k < len(info.leg_times) else 0.0
        return []

    def _plan(self, start, goal):
        from auv_path_planner.core.planner import plan_path
        res = plan_path(start, goal, self.t, self._field(), self.path_cfg, self.rng_path, self._stand_off)
        self.cpu_path += float(res.planning_time)
        self.path_hist.append({k: np.asarray(v).tolist() for k, v in (res.history or {}).items()})
        return res

    def _path(self, cmd: RequestPath) -> list:
        self._world_for(cmd.edge_id, cmd.start, cmd.goal)
        start = np.asarray(dec.path_start(cmd.start, self.vehicle.position, self.sc.arrival_radius))
        self._last_midleg, self._midleg_failures = -math.inf, 0      # a new active leg (as the node)
        self._stand_off = cmd.stand_off                               # its mid-leg replans too
        try:
            res = self._plan(start, cmd.goal)
        except ValueError as exc:
            return self.sm.handle(PathAnswer(self.t, cmd.request_id, 1, str(exc)))
        code = 0 if res.valid else smod.ERR_NO_COLLISION_FREE_PATH
        return self.sm.handle(PathAnswer(self.t, cmd.request_id, code, res.reason,
                                         path=path_info_from_result(res)))

    def _set_path(self, cmd: FlyPath) -> None:
        """A new path for the active leg (a mid-leg replan, a recovery path, a retreat)."""
        self.vehicle.set_path(cmd.path.points)
        self._leg["plans"].append(np.asarray(cmd.path.points).tolist())

    def _fly(self, cmd: FlyPath) -> list:
        """Fly until the leg goal is reached (or the machine stops the flight)."""
        if cmd.midleg:
            self._set_path(cmd)
            if self._flying:
                return []                  # the flight loop that got the replan keeps going
            return self._follow(self._leg_goal)    # on again after a hold in front of the goal
        self.vehicle.set_path(cmd.path.points)
        self._leg_goal = np.asarray(cmd.goal, float)
        self._leg = leg = {"edge_id": cmd.edge_id, "start": cmd.start_id, "end": cmd.end_id,
                           "t_depart": self.t, "plans": [np.asarray(cmd.path.points).tolist()],
                           "track": [self.vehicle.position.tolist()], "track_t": [self.t], "inside": [],
                           "obstacles": [],
                           "min_clearance": math.inf, "collision_steps": 0, "midleg_replans": 0}
        self._trail_of, self._next_trail = {}, self.t
        self.legs.append(leg)
        return self._follow(self._leg_goal)

    def _follow(self, goal: np.ndarray) -> list:
        """The flight loop of the active leg (``self._leg``) to ``goal``."""
        self._flying = True
        try:
            return self._follow_loop(goal)
        finally:
            self._flying = False

    def _follow_loop(self, goal: np.ndarray) -> list:
        leg, t_dep = self._leg, float(self._leg["t_depart"])
        dt = self.sc.dt
        speed = self.sc.speed
        next_check = self.t + self.sc.replan_check_interval
        stop_at = -math.inf
        n_obs = sum(len(w) for w in self.worlds.values())
        reach = self.sonar.max_range + 250.0
        while True:
            st = self.vehicle.state()
            left = max(st.path_length - st.distance_along, 0.0)
            h = min(dt, left / speed) if left > 0 else dt
            st = self.vehicle.step(h)
            self.t += h
            pos = st.pose.position
            if n_obs:
                self._sense(st.pose, leg, reach)
            if len(leg["track"]) < 2000 and (int(self.t) % 20 == 0):
                leg["track"].append(pos.tolist())
                leg["track_t"].append(self.t)
            dist_goal = float(np.linalg.norm(pos - goal))
            if st.done and dist_goal > self.sc.arrival_radius and self.t - stop_at >= self.STOP_TIME:
                # stopped short of the leg goal: the machine asks for a path from here (as the node)
                stop_at = self.t
                out = self.sm.handle(VehicleStopped(self.t, position=tuple(float(v) for v in pos)))
                rest = []
                while out:
                    c = out.pop(0)
                    if isinstance(c, (RequestPath, AnnounceRoute)):     # a direct route home: its
                        out.extend(self._execute(c))                     # legs populated first
                    elif isinstance(c, FlyPath) and c.midleg:
                        self._fly(c)
                    else:
                        rest.append(c)
                if rest:
                    return rest
                continue
            if dist_goal <= self.sc.arrival_radius:
                leg["track"].append(pos.tolist())
                leg["track_t"].append(self.t)
                return self.sm.handle(LegArrived(self.t, flight_time=self.t - t_dep))
            out = self.sm.handle(Tick(self.t))
            if out:
                return out
            if self.t >= next_check and n_obs:
                next_check = self.t + self.sc.replan_check_interval
                if self.vehicle.done:
                    # held short of the goal: move off when a predicted keep-out comes at it
                    self._evade_if_threatened(pos)
                    continue
                out = self._check_midleg(pos, goal)
                if out is not None:
                    leg["midleg_replans"] += 1
                    rest = [c for c in out if not (isinstance(c, FlyPath) and c.midleg)]
                    for c in out:
                        if isinstance(c, FlyPath) and c.midleg:
                            self._fly(c)
                    if rest:
                        return rest

    def _sense(self, pose, leg: dict, reach: float) -> None:
        """One step's ground truth near the vehicle: true clearance / collision count of ``leg``
        (and its ``inside`` positions), the trails of the obstacles within ``TRAIL_RANGE`` for
        the leg plots (every ``TRAIL_PERIOD`` s) and a sonar ping into the tracker."""
        pos = np.asarray(pose.position, float)
        truth = self._truth()
        if truth is None or not truth.n:
            return
        d = np.linalg.norm(truth.positions - pos, axis=1)
        clear = float(np.min(d - truth.radii))
        leg["min_clearance"] = min(leg["min_clearance"], clear)
        if clear < 0:
            leg["collision_steps"] += 1
            if len(leg["inside"]) < 2000:
                leg["inside"].append(pos.tolist())
        if self.t >= self._next_trail:
            self._next_trail = self.t + TRAIL_PERIOD
            for k in np.nonzero(d - truth.radii < self.TRAIL_RANGE)[0]:
                ob = self._trail_of.get(int(truth.ids[k]))
                if ob is None:
                    ob = self._trail_of[int(truth.ids[k])] = {"position": truth.positions[k].tolist(),
                                                              "radius": float(truth.radii[k]), "trail": []}
                    leg["obstacles"].append(ob)
                ob["trail"].append([self.t, *truth.positions[k].tolist()])
        if float(np.min(d)) < reach or len(self.tracker):
            self.ping_id += 1
            ping = self.sonar.ping(self.t, pose, truth, self.rng_sonar, self.ping_id)
            self.tracker.process(ping, now=self.t)

    def _evade_if_threatened(self, pos: np.ndarray) -> bool:
        """The hold guard (``auv_path_planner.core.retreat``, as the path planner node runs it):
        a vehicle holding still (at a waypoint for a task, or stopped short of the leg goal) whose
        position is predicted within ``evade_margin`` of a keep-out in the next ``evade_horizon``
        s gets a checked straight retreat, through the state machine (``Evade``). Returns True
        when a retreat was flown."""
        from auv_path_planner.core.retreat import plan_retreat, retreat_path
        if not self.sc.hold_guard:
            return False
        r = plan_retreat(pos, self.t, self._field(), self.sc.speed, horizon=self.sc.evade_horizon,
                         margin=self.sc.evade_margin)
        if r is None:
            return False
        pts, times = retreat_path(pos, r.target, self.t, self.sc.speed)
        path = PathInfo(points=pts, times=times, flight_time=float(times[-1] - times[0]),
                        length=float(np.linalg.norm(r.target - pos)), min_clearance=r.clearance)
        why = (f"track {r.obstacle_id} predicted {r.stay_clearance:.1f} m from the held position "
               f"within {self.sc.evade_horizon:.0f} s; retreat clears {r.clearance:.1f} m{r.body_note()}")
        out = self.sm.handle(Evade(self.t, path=path, reason=why))
        for c in out:
            if isinstance(c, FlyPath):
                self._set_path(c)
        return bool(out)

    def _task(self, cmd: PerformTask) -> list:
        """The vehicle holds at the waypoint for the task: the clock advances in ``dt`` steps,
        the obstacles nearby keep moving, are sensed and their true clearance is scored (a
        collision while holding counts for the leg just flown)."""
        until = max(self.t, float(cmd.until))
        leg = self._leg if self.legs else None
        reach = self.sonar.max_range + 250.0
        n_obs = sum(len(w) for w in self.worlds.values())
        next_check = self.t
        while self.t < until - 1e-9:
            if n_obs and leg is not None and self.t >= next_check:
                next_check = self.t + self.sc.replan_check_interval
                if self.vehicle.done and self._evade_if_threatened(self.vehicle.position):
                    leg["task_evasions"] = leg.get("task_evasions", 0) + 1
            h = min(self.sc.dt, until - self.t)
            st = self.vehicle.step(h)
            self.t += h
            if n_obs and leg is not None:
                self._sense(st.pose, leg, reach)
        self.t = until
        return self.sm.handle(TaskCompleted(self.t))

    def _check_midleg(self, pos: np.ndarray, goal: np.ndarray):
        """Replan the rest of the leg when the tracks' keep-outs cut the active path."""
        from auv_path_planner.core.planner import adopt_replan, replan_interval, rest_of_path
        field = self._field()
        if not len(field) or float(np.linalg.norm(goal - pos)) < 4 * self.sc.arrival_radius:
            return None
        # the follower's active polyline, from the vehicle on (the node's check does the same)
        samples, ahead_s = rest_of_path(self.vehicle.path_points, pos, 10.0)
        if ahead_s[-1] < 1.0:
            return None
        times = self.t + ahead_s / self.sc.speed
        clear = field.clearance(samples, times)
        ahead = times <= self.t + self.sc.midleg_horizon
        cut = np.nonzero(ahead & (np.min(clear, axis=1) < 0.0))[0]
        if not cut.size:
            return None
        t_cut = float(times[cut[0]]) - self.t        # [s] until the active path enters a keep-out
        res = None
        if self.t - self._last_midleg >= replan_interval(self.sc.midleg_min_interval, self.sc.midleg_max_interval,
                                                         self._midleg_failures):
            self._last_midleg = self.t
            try:
                res = self._plan(pos, goal)
            except ValueError:
                res = None
        # fly the new path when it is collision free or else, without safety stops, less in
        # conflict than the active one (the node's rule, adopt_replan)
        if res is not None and (res.valid or not self.sc.safety_stops
                                and adopt_replan(res, samples, self.t, field, self.path_cfg)[0]):
            self._midleg_failures = 0
            return self.sm.handle(MidLegReplan(self.t, path=path_info_from_result(res)))
        if res is not None:
            self._midleg_failures += 1
        if not self.sc.safety_stops:
            return None
        # no collision-free replan: never fly into a predicted keep-out (the cause of the
        # ground-truth collisions measured before): keep going while the cut is far ahead,
        # else stop here; the stop recovery asks for a path from the stop position every
        # STOP_TIME until one is collision free (a moving obstacle passes, a track settles)
        if t_cut <= self.sc.midleg_hold_lead:
            self.holds += 1
            self.vehicle.set_path([self.vehicle.position])
        return None


def run_offline_mission(scenario: MissionScenario = DEFAULT_SCENARIO, graph=None,
                        seed: int | None = None) -> OfflineMissionResult:
    """Run one mission of ``scenario`` (seed override optional) offline and return everything.

    Same scenario and seed -> same mission, decision for decision (``trace``)."""
    if seed is not None:
        scenario = replace(scenario, seed=int(seed))
    if graph is None:
        graph = load_mission_graph(scenario)
    wall0 = time.perf_counter()
    drv = _OfflineDriver(graph, scenario, np.random.default_rng(scenario.seed))
    drv.sm.log.meta.update(mode="offline", scenario=scenario.name, seed=scenario.seed)
    drv.run(scenario.start_id, scenario.target_id, scenario.budget)
    sm = drv.sm
    return OfflineMissionResult(
        scenario=scenario, result=sm.result(), log=sm.log, trace=list(sm.trace),
        route_requests=drv.route_requests, replan_flags=drv.flags, legs=drv.legs,
        route_histories=drv.route_hist, path_histories=drv.path_hist, routes=drv.routes,
        measured=dict(sm.measured), cpu_route=drv.cpu_route, cpu_path=drv.cpu_path,
        wall_time=time.perf_counter() - wall0,
        min_clearance=min((float(lg["min_clearance"]) for lg in drv.legs), default=math.inf),
        collision_steps=int(sum(int(lg["collision_steps"]) for lg in drv.legs)), visited_edges=list(sm.visited_edges),
        blocked_edges=list(sm.blocked_edges), holds=drv.holds, counters=sm.counters())


def hindsight_optimum(graph, scenario: MissionScenario, measured: dict[int, float],
                      time_limit: float = 10.0, rng_seed: int = 0) -> dict:
    """The hindsight optimum: the best route from start to target on the edge times actually
    flown (``measured`` overrides, nominal eq. 4 elsewhere) within the budget, with tasks
    optional when the scenario's mission asks for optional-task routes, by the route
    planner's exact mode (MILP, time-limited; its proven bound is reported) and, as a lower
    bound when the MILP stops on an incumbent, the BBO on the same times. Returns
    ``{"priority": best known, "bound": proven upper bound or NaN, "exact": ..., "bbo": ...,
    "remaining": the budget the best known route leaves, "edges" / "unflown_edges": its edges and
    those of them the mission did not fly}``: among routes of equal priority the
    MILP takes the one that uses the budget most fully (eq. 6 tie-break, to its gap and time
    limit). Edges the mission did not fly are at their nominal time, so it is optimistic."""
    from auv_route_planner.core.planner import PlannerConfig, RouteRequest, plan_route
    req = RouteRequest(scenario.start_id, scenario.target_id, scenario.budget, speed=scenario.speed,
                       edge_time_overrides=dict(measured), optional_tasks=bool(scenario.optional_tasks))
    ex = plan_route(graph, req, PlannerConfig(solver="exact", time_limit=time_limit, speed=scenario.speed),
                    np.random.default_rng(rng_seed))
    bb = plan_route(graph, req, PlannerConfig(solver="bbo", speed=scenario.speed), np.random.default_rng(rng_seed))
    pe = float(ex.priority) if int(ex.status) == 0 else 0.0
    pb = float(bb.priority) if int(bb.status) == 0 else 0.0
    best = ex if pe >= pb else bb
    return {"priority": max(pe, pb), "bound": float(ex.upper_bound), "exact": pe, "bbo": pb,
            "exact_gap": float(ex.gap), "exact_solver": ex.solver,
            "remaining": float(scenario.budget - best.route_time) if max(pe, pb) > 0 else math.nan,
            "edges": len(best.edge_ids), "unflown_edges": sum(1 for e in best.edge_ids if int(e) not in measured)}


def hindsight_fields(h: dict, priority: float) -> dict:
    """A mission summary's ``hindsight_*`` fields from :func:`hindsight_optimum`'s answer ``h``
    and the priority the mission collected (``hindsight_percent``: its share of the optimum)."""
    return {"hindsight_priority": h["priority"], "hindsight_bound": h["bound"], "hindsight_exact": h["exact"],
            "hindsight_bbo": h["bbo"], "hindsight_remaining": h["remaining"], "hindsight_edges": h["edges"],
            "hindsight_unflown_edges": h["unflown_edges"],
            "hindsight_percent": 100.0 * float(priority) / h["priority"] if h["priority"] else None}
