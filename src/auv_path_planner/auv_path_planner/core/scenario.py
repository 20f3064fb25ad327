"""The ONE scenario generator (paper section 4, eq. 13) and scenario JSON files.

Placement (our reading of eq. 13, "a normal distribution bounded to the positions of the start
and target waypoints"): in the leg frame (along-track unit vector u from start to goal in the
horizontal plane, cross-track c = u rotated +90 deg about z), an obstacle's
  along-track fraction   s ~ TruncNormal(mean 0.5, sd ``along_sd``) on [0, 1],
  cross-track offset     e ~ TruncNormal(0, sd ``cross_sd`` * L) on +-``cross_max`` * L,
  depth                  z ~ TruncNormal(mean of the waypoint depths, sd ``depth_sd``) on
                         [min depth, max depth] of the two waypoints (widened by ``depth_sd``,
                         clipped to [0, depth_floor]),
so the obstacles lie near the straight line between the waypoints, which is what the paper's
figures show. Moving/drifting obstacles are placed so that the sampled point is where they are
when the vehicle, flying the straight line at ``speed``, passes along-track fraction s
(t_pass = t0 + s L / speed); their position at t0 is back-propagated with their mean velocity.
This makes them cross the vehicle's way in the operating window (otherwise a 0.5 m/s obstacle
would be far away by the time the vehicle arrives).

Radii: the paper's radius ~ N(0, 100) is unusable as written (negative radii; a 5 km leg with 8
control points cannot thread a wall of 300 m obstacles). We use
radius ~ |N(``radius_mean``, ``radius_sd``)| clipped to [``radius_min``, ``radius_max``]
(defaults 80 +- 30 m, clipped to [25, 200] m).

Uncertainty defaults (documented, realistic): quasi-static radius sigma = U(0.05, 0.15) * radius;
self-motivated speed U(0.2, 1.0) m/s in a uniformly random horizontal direction; random-walk
q = ``position_sigma_rate`` 0.3 m/sqrt(s) (sigma ~ 12 m after 1700 s); current |Vc| ~ U(0, 0.3)
m/s (paper section 6A), random horizontal direction, one current per scenario; drift-velocity
error c = ``current_spread`` 0.1 of |Vc|.

Kinds: 'static' = STATIC_KNOWN / STATIC_UNCERTAIN mix (``uncertain_fraction``), 'moving' = MOVING,
'current' = MOVING / DRIFTING mix (``drifting_fraction``) with one current.

Start and goal are kept out of every keep-out (planner prior with ``k_sigma``, plus
``endpoint_margin``) near departure and arrival by rejection sampling (``max_tries``). An obstacle
that cannot be placed clear of both endpoints within ``max_tries`` (typically a large obstacle on a
short leg: on a 320 m leg the cross-track offset is at most 48 m, so a 150 m obstacle always covers
the line near a waypoint) is left out when ``drop_unplaceable`` (default): accepting it would put a
waypoint inside, or a few metres from, an obstacle the vehicle cannot avoid at departure (in the
offline mission study this was every ground-truth collision). The leg then gets fewer than
``n_obstacles`` obstacles; ids stay ``first_id + i`` of the draw (gaps possible).
Times are absolute mission seconds.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .obstacles import DEFAULT_K_SIGMA, RADIUS_BOUND_SIGMAS, ObstacleKind, ObstacleSpec

__all__ = ["ScenarioConfig", "Scenario", "ScenarioError", "make_leg_scenario", "load_scenario",
           "save_scenario", "scenario_from_dict", "scenario_to_dict", "SCENARIO_KINDS",
           "leg_frame"]

SCENARIO_KINDS = ("static", "moving", "current")
SCENARIO_VERSION = 1


class ScenarioError(ValueError):
    """Invalid scenario content or file; the message names the offending field."""


@dataclass(frozen=True)
class ScenarioConfig:
    """Parameters of the scenario generator (units in the names' docs; validated)."""

    radius_mean: float = 80.0          # m
    radius_sd: float = 30.0            # m
    radius_min: float = 25.0           # m
    radius_max: float = 200.0          # m
    uncertain_fraction: float = 0.5    # share of STATIC_UNCERTAIN in 'static'
    radius_sigma_frac: tuple[float, float] = (0.05, 0.15)  # radius sigma / radius, uniform
    speed_range: tuple[float, float] = (0.2, 1.0)          # self-motivated speed [m/s]
    position_sigma_rate: float = 0.3   # random walk q [m/sqrt(s)] (eq. 11)
    current_max: float = 0.3           # |Vc| ~ U(0, current_max) [m/s] (paper 6A)
    current_spread: float = 0.1        # drift-velocity error / |Vc| [-] (eq. 12)
    drifting_fraction: float = 0.5     # share of DRIFTING in 'current'
    along_sd: float = 0.3              # sd of the along-track fraction [-]
    cross_sd: float = 0.05             # sd of the cross-track offset / leg length [-]
    cross_max: float = 0.15            # truncation of the cross-track offset / leg length [-]
    depth_sd: float = 10.0             # m
    depth_floor: float = 100.0         # m
    k_sigma: float = DEFAULT_K_SIGMA   # planner prior for the start/goal clearance check
    endpoint_margin: float = 20.0      # m of free water kept around start and goal
    max_tries: int = 50
    drop_unplaceable: bool = True      # leave out an obstacle that cannot clear the endpoints

    def __post_init__(self) -> None:
        for name in ("radius_mean", "radius_sd", "radius_min", "radius_max", "position_sigma_rate",
                     "current_max", "current_spread", "along_sd", "cross_sd", "cross_max",
                     "depth_sd", "depth_floor", "k_sigma", "endpoint_margin"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name}: must be a finite number >= 0, got {v!r}")
        if self.radius_min <= 0 or self.radius_max < self.radius_min:
            raise ValueError("radius_min: need 0 < radius_min <= radius_max")
        for name in ("uncertain_fraction", "drifting_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name}: must be in [0, 1], got {v!r}")
        for name in ("radius_sigma_frac", "speed_range"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi and math.isfinite(hi)):
                raise ValueError(f"{name}: need 0 <= low <= high, got {(lo, hi)!r}")
        if self.along_sd <= 0 or self.depth_floor <= 0:
            raise ValueError("along_sd: along_sd and depth_floor must be > 0")
        if int(self.max_tries) < 1:
            raise ValueError("max_tries: must be >= 1")


@dataclass(frozen=True)
class Scenario:
    """A leg scenario: optional start/goal [m], departure time [s], obstacles, current [m/s]."""

    obstacles: tuple[ObstacleSpec, ...]
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float, float] | None = None
    departure_time: float = 0.0
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    kind: str = ""
    meta: dict = field(default_factory=dict)


def leg_frame(start: Sequence[float], goal: Sequence[float]) -> tuple[np.ndarray, np.ndarray, float]:
    """Horizontal along-track unit u, cross-track unit c (u rotated +90 deg), horizontal length."""
    a = np.asarray(start, dtype=float)
    b = np.asarray(goal, dtype=float)
    d = b[:2] - a[:2]
    lh = float(np.hypot(d[0], d[1]))
    u = np.array([1.0, 0.0, 0.0]) if lh < 1e-9 else np.array([d[0] / lh, d[1] / lh, 0.0])
    c = np.array([-u[1], u[0], 0.0])
    return u, c, lh


def load_sampler() -> None:
    """Import the sampler of :func:`make_leg_scenario` (scipy.stats, 0.8-1.5 s) now. It is
    imported on first use, so that nodes which never place obstacles start without it; a node
    that places them while a clock runs calls this at start-up (sonar_sim's first route placement
    imported it: its callbacks stalled a wall second, 75-200 s of mission time at 200x without a
    sonar ping)."""
    from scipy.stats import truncnorm  # noqa: F401


def _truncnorm(rng: np.random.Generator, mean: float, sd: float, lo: float, hi: float) -> float:
    if hi - lo < 1e-12 or sd <= 0:
        return float(min(max(mean, lo), hi))
    a, b = (lo - mean) / sd, (hi - mean) / sd
    from scipy.stats import truncnorm   # here: scipy.stats takes 1 s to import (load_sampler)
    return float(truncnorm.rvs(a, b, loc=mean, scale=sd, random_state=rng))


def make_leg_scenario(kind: str, start: Sequence[float], goal: Sequence[float], n_obstacles: int,
                      rng: np.random.Generator, config: ScenarioConfig | None = None, *,
                      t0: float = 0.0, speed: float = 3.0, first_id: int = 0) -> list[ObstacleSpec]:
    """Random obstacles for one leg start -> goal (paper section 4 / 6A; see module docstring).

    Args:
        kind: 'static' | 'moving' | 'current'.
        start, goal: waypoints [m] (NED).
        n_obstacles: number of obstacles drawn (>= 0); with ``config.drop_unplaceable`` those
            that cannot clear the start/goal within ``max_tries`` are left out.
        rng: random generator (the only source of randomness).
        config: generator parameters (defaults documented in ScenarioConfig).
        t0: absolute departure time [s]; every ObstacleSpec.t0 equals it.
        speed: vehicle speed [m/s] used for the passing times of the placement.
        first_id: obstacle ids are first_id, first_id + 1, ...
    Returns:
        list of ObstacleSpec (at most ``n_obstacles``).
    """
    cfg = config or ScenarioConfig()
    if kind not in SCENARIO_KINDS:
        raise ValueError(f"kind: expected one of {SCENARIO_KINDS}, got {kind!r}")
    if int(n_obstacles) < 0:
        raise ValueError(f"n_obstacles: must be >= 0, got {n_obstacles!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed: must be > 0, got {speed!r}")
    a = np.asarray(start, dtype=float).reshape(3)
    b = np.asarray(goal, dtype=float).reshape(3)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("start: start and goal must be finite")
    u, c, lh = leg_frame(a, b)
    length = float(np.linalg.norm(b - a))
    t_flight = length / speed
    zlo = max(0.0, min(a[2], b[2]) - cfg.depth_sd)
    zhi = min(cfg.depth_floor, max(a[2], b[2]) + cfg.depth_sd)
    zhi = max(zhi, zlo)
    current = np.zeros(3)
    if kind == "current":
        mag = rng.uniform(0.0, cfg.current_max)
        ang = rng.uniform(0.0, 2 * math.pi)
        current = np.array([mag * math.cos(ang), mag * math.sin(ang), 0.0])
    specs: list[ObstacleSpec] = []
    for i in range(int(n_obstacles)):
        if kind == "static":
            k = (ObstacleKind.STATIC_UNCERTAIN if rng.uniform() < cfg.uncertain_fraction
                 else ObstacleKind.STATIC_KNOWN)
        elif kind == "moving":
            k = ObstacleKind.MOVING
        else:
            k = (ObstacleKind.DRIFTING if rng.uniform() < cfg.drifting_fraction
                 else ObstacleKind.MOVING)
        radius = float(np.clip(abs(rng.normal(cfg.radius_mean, cfg.radius_sd)),
                               cfg.radius_min, cfg.radius_max))
        rsig = 0.0
        if k == ObstacleKind.STATIC_UNCERTAIN:
            rsig = radius * rng.uniform(*cfg.radius_sigma_frac)
        vel = np.zeros(3)
        q = 0.0
        cur = np.zeros(3)
        spread = 0.0
        if k in (ObstacleKind.MOVING, ObstacleKind.DRIFTING):
            sp = rng.uniform(*cfg.speed_range)
            ang = rng.uniform(0.0, 2 * math.pi)
            vel = np.array([sp * math.cos(ang), sp * math.sin(ang), 0.0])
            q = cfg.position_sigma_rate
        if k == ObstacleKind.DRIFTING:
            cur = current
            spread = cfg.current_spread
        spec = None
        placed = False
        for _ in range(int(cfg.max_tries)):
            s = _truncnorm(rng, 0.5, cfg.along_sd, 0.0, 1.0)
            e = _truncnorm(rng, 0.0, cfg.cross_sd * max(lh, 1.0), -cfg.cross_max * max(lh, 1.0),
                           cfg.cross_max * max(lh, 1.0))
            z = _truncnorm(rng, 0.5 * (a[2] + b[2]), cfg.depth_sd, zlo, zhi)
            p_pass = a + s * (b - a) + e * c
            p_pass[2] = z
            t_pass = t0 + s * t_flight
            p0 = p_pass - (vel + cur) * (t_pass - t0)
            spec = ObstacleSpec(kind=k, position=p0, velocity=vel, radius=radius, radius_sigma=rsig,
                                position_sigma_rate=q, current=cur, current_spread=spread, t0=t0,
                                obstacle_id=first_id + i)
            if _endpoints_clear(spec, a, b, t0, t_flight, cfg):
                placed = True
                break
        if placed or not cfg.drop_unplaceable:
            specs.append(spec)  # type: ignore[arg-type]
    return specs


def _endpoints_clear(spec: ObstacleSpec, a: np.ndarray, b: np.ndarray, t0: float, t_flight: float,
                     cfg: ScenarioConfig) -> bool:
    """Start free near departure and goal free around arrival (planner prior keep-out)."""
    ko_fixed = spec.radius + RADIUS_BOUND_SIGMAS * spec.radius_sigma + cfg.endpoint_margin
    ts = t0 + np.linspace(0.0, 0.15, 4) * t_flight
    tg = t0 + np.linspace(0.85, 1.6, 8) * t_flight
    for pt, tt in ((a, ts), (b, tg)):
        ctr = spec.mean_position(tt)
        ko = ko_fixed + cfg.k_sigma * spec.position_sigma(tt)
        if np.any(np.linalg.norm(ctr - pt, axis=-1) <= ko):
            return False
    return True


# ---------------------------------------------------------------------- JSON files
_SPEC_FIELDS = {"id", "kind", "position", "velocity", "radius", "radius_sigma",
                "position_sigma_rate", "current", "current_spread", "t0"}


def scenario_to_dict(scenario: Scenario) -> dict:
    """JSON-ready dict of a scenario (format version 1)."""
    out: dict[str, Any] = {"version": SCENARIO_VERSION, "kind": scenario.kind,
                           "departure_time": scenario.departure_time,
                           "current": list(scenario.current),
                           "obstacles": [o.to_dict() for o in scenario.obstacles]}
    if scenario.start is not None:
        out["start"] = list(scenario.start)
    if scenario.goal is not None:
        out["goal"] = list(scenario.goal)
    if scenario.meta:
        out["meta"] = scenario.meta
    return out


def _point(d: dict, name: str, where: str = "") -> tuple[float, float, float] | None:
    if name not in d or d[name] is None:
        return None
    v = d[name]
    name = where + name
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise ScenarioError(f"{name}: expected a list of 3 numbers, got {v!r}")
    try:
        arr = [float(x) for x in v]
    except (TypeError, ValueError):
        raise ScenarioError(f"{name}: expected a list of 3 numbers, got {v!r}") from None
    if not all(math.isfinite(x) for x in arr) or any(isinstance(x, bool) for x in v):
        raise ScenarioError(f"{name}: must be 3 finite numbers, got {v!r}")
    return (arr[0], arr[1], arr[2])


def scenario_from_dict(data: Any) -> Scenario:
    """Validate and build a Scenario from a parsed JSON object; ScenarioError names the field."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario: the top level must be a JSON object")
    ver = data.get("version", SCENARIO_VERSION)
    if ver != SCENARIO_VERSION:
        raise ScenarioError(f"version: unsupported scenario version {ver!r} (expected 1)")
    if "obstacles" not in data:
        raise ScenarioError("obstacles: missing (a list of obstacle objects)")
    obs = data["obstacles"]
    if not isinstance(obs, list):
        raise ScenarioError("obstacles: expected a list")
    start = _point(data, "start")
    goal = _point(data, "goal")
    current = _point(data, "current") or (0.0, 0.0, 0.0)
    dep = data.get("departure_time", 0.0)
    if isinstance(dep, bool) or not isinstance(dep, (int, float)) or not math.isfinite(dep):
        raise ScenarioError(f"departure_time: expected a finite number [s], got {dep!r}")
    specs = []
    seen: dict[int, int] = {}   # obstacle id -> index of the first obstacle with it
    for i, o in enumerate(obs):
        where = f"obstacles[{i}]"
        if not isinstance(o, dict):
            raise ScenarioError(f"{where}: expected an object")
        unknown = set(o) - _SPEC_FIELDS
        if unknown:
            raise ScenarioError(f"{where}.{sorted(unknown)[0]}: unknown field")
        for req in ("kind", "position", "radius"):
            if req not in o:
                raise ScenarioError(f"{where}.{req}: missing")
        kw: dict[str, Any] = {}
        for name in ("position", "velocity", "current"):
            if name in o:
                kw[name] = _point(o, name, where + ".")
        for name in ("radius", "radius_sigma", "position_sigma_rate", "current_spread", "t0"):
            if name in o:
                v = o[name]
                if isinstance(v, bool) or not isinstance(v, (int, float)):
                    raise ScenarioError(f"{where}.{name}: expected a number, got {v!r}")
                kw[name] = float(v)
        kw.setdefault("t0", float(dep))
        try:
            spec = ObstacleSpec(kind=o["kind"], obstacle_id=o.get("id", i), **kw)
        except ValueError as exc:
            raise ScenarioError(f"{where}.{exc}") from None
        if spec.obstacle_id in seen:   # ids are the ground-truth identities: unique per scenario
            first = seen[spec.obstacle_id]
            dflt = "" if "id" in obs[first] else ", whose id defaults to its index"
            raise ScenarioError(f"{where}.id: duplicate obstacle id {spec.obstacle_id} "
                                f"(also obstacles[{first}]{dflt})")
        seen[spec.obstacle_id] = i
        specs.append(spec)
    kind = data.get("kind", "")
    if not isinstance(kind, str):
        raise ScenarioError(f"kind: expected a string, got {kind!r}")
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise ScenarioError("meta: expected an object")
    return Scenario(obstacles=tuple(specs), start=start, goal=goal, departure_time=float(dep),
                    current=current, kind=kind, meta=meta)


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario JSON file; raises ScenarioError naming the file and the field."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read scenario file: {exc.strerror or exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"{p}: invalid JSON at line {exc.lineno} column {exc.colno}: "
                            f"{exc.msg}") from None
    try:
        return scenario_from_dict(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc}") from None


def save_scenario(path: str | Path, scenario: Scenario) -> None:
    """Write a scenario JSON file (format version 1)."""
    Path(path).write_text(json.dumps(scenario_to_dict(scenario), indent=2) + "\n")
