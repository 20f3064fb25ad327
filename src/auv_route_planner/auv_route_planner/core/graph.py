"""Waypoint graph model and its GeoJSON (Nav2 Route Server layout) loader / writer.

The graph of the paper's section 3: waypoints ``WP^i = (x_i, y_i, z_i)`` [m] in the world frame
(``map``, NED: x north, y east, z down = depth) connected by *directed* edges ``q_ij``. An edge may
carry a task with priority ``rho`` [dimensionless, >= 0] and completion time ``delta`` [s, >= 0].
Edge time, eq. 4: ``t_ij = d_ij / v + delta_ij``.

GeoJSON layout (the Nav2 Route Server's)::

    {"type": "FeatureCollection",
     "features": [
       {"type": "Feature", "properties": {"id": 1},
        "geometry": {"type": "Point", "coordinates": [x, y, z]}},            # a node; z optional (0)
       {"type": "Feature",
        "properties": {"id": 1001, "startid": 1, "endid": 2,
                       "metadata": {"task": {"priority": 5.0, "duration": 120.0}}},
        "geometry": {"type": "MultiLineString", "coordinates": [[[x1, y1, z1], [x2, y2, z2]]]}}
     ]}

Node ids and edge ids are non-negative integers (unique among nodes, unique among edges). An edge
without ``metadata.task`` carries no task (priority 0, duration 0); a task has exactly the keys
``priority`` and ``duration``. The edge geometry is informative
only: the edge length is always the straight-line distance between its end nodes (eq. 4).
Multigraphs (several edges between the same ordered node pair) are allowed.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
from auv_common.limits import MAX_COORDINATE

__all__ = ["GraphError", "WaypointGraph", "load_geojson", "write_geojson", "graph_to_geojson",
           "graph_from_geojson", "pass_through_graph"]

_UINT32_MAX = 2 ** 32 - 1


class GraphError(ValueError):
    """A malformed graph. The message names the file, the feature (index and id) and the field.

    Attributes: ``path`` (file or ``"<dict>"``), ``feature_id`` (the feature's id or ``None``),
    ``field`` (the offending field, e.g. ``"properties.startid"``, or ``None``).
    """

    def __init__(self, path: str, message: str, feature_id: Any = None, field: str | None = None,
                 feature_index: int | None = None) -> None:
        self.path = path
        self.feature_id = feature_id
        self.field = field
        self.feature_index = feature_index
        where = [path]
        if feature_index is not None:
            where.append(f"feature #{feature_index}")
        if feature_id is not None:
            where.append(f"id {feature_id}")
        if field is not None:
            where.append(f"field '{field}'")
        super().__init__(": ".join([", ".join(where), message]))


@dataclass(frozen=True, eq=False)
class WaypointGraph:
    """A directed 3-D waypoint graph whose edges may carry tasks (paper section 3, eq. 4).

    Arrays are indexed by *node index* ``0..N-1`` and *edge index* ``0..M-1``; the public ids
    (the GeoJSON ids) are ``node_ids[i]`` and ``edge_ids[k]``. Construct with :meth:`build`,
    which validates everything and raises :class:`GraphError`.

    Attributes:
        node_ids: (N,) int64, unique node ids.
        positions: (N, 3) float64, node positions [m], NED (z = depth).
        edge_ids: (M,) int64, unique edge ids.
        edge_src, edge_dst: (M,) int64 node *indices* of each directed edge (src != dst).
        priority: (M,) float64 task priority rho [dimensionless, >= 0] (0 = no task).
        duration: (M,) float64 task completion time delta [s, >= 0] (0 = no task).
        has_task: (M,) bool, the edge carries a task (``metadata.task`` present).
        length: (M,) float64 straight-line edge length d_ij [m] (eq. 4).
        frame_id: frame of the positions (default ``"map"``).
        name: free text (GeoJSON ``name``).
    """

    node_ids: np.ndarray
    positions: np.ndarray
    edge_ids: np.ndarray
    edge_src: np.ndarray
    edge_dst: np.ndarray
    priority: np.ndarray
    duration: np.ndarray
    has_task: np.ndarray
    length: np.ndarray
    frame_id: str = "map"
    name: str = ""
    _node_index: dict = field(default_factory=dict, repr=False)
    _edge_index: dict = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, node_ids, positions, edge_ids, edge_src_ids, edge_dst_ids, priority=None,
              duration=None, has_task=None, frame_id: str = "map", name: str = "",
              source: str = "<arrays>") -> "WaypointGraph":
        """Validate and build a graph. Edge ends are given as node *ids*.

        Raises :class:`GraphError` (naming ``source``) on duplicate ids, unknown nodes, self
        loops, non-finite coordinates, negative / non-finite priority or duration.
        """
        node_ids = np.asarray(node_ids, dtype=np.int64).reshape(-1)
        positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
        edge_ids = np.asarray(edge_ids, dtype=np.int64).reshape(-1)
        m = edge_ids.size
        src_ids = np.asarray(edge_src_ids, dtype=np.int64).reshape(-1)
        dst_ids = np.asarray(edge_dst_ids, dtype=np.int64).reshape(-1)
        prio = np.zeros(m) if priority is None else np.asarray(priority, dtype=np.float64).reshape(-1)
        dur = np.zeros(m) if duration is None else np.asarray(duration, dtype=np.float64).reshape(-1)
        task = (prio > 0) | (dur > 0) if has_task is None else np.asarray(has_task, dtype=bool).reshape(-1)
        if positions.shape[0] != node_ids.size:
            raise GraphError(source, f"{positions.shape[0]} positions for {node_ids.size} nodes",
                             field="positions")
        for arr, nm in ((src_ids, "startid"), (dst_ids, "endid"), (prio, "priority"),
                        (dur, "duration"), (task, "has_task")):
            if arr.size != m:
                raise GraphError(source, f"{arr.size} values for {m} edges", field=nm)
        node_index: dict[int, int] = {}
        for i, nid in enumerate(node_ids.tolist()):
            if nid < 0 or nid > _UINT32_MAX:
                raise GraphError(source, "node id must be in [0, 2^32-1]", nid, "id")
            if nid in node_index:
                raise GraphError(source, "duplicate node id", nid, "id")
            node_index[nid] = i
            if not np.all(np.isfinite(positions[i])):
                raise GraphError(source, "non-finite coordinate", nid, "coordinates")
            if float(np.max(np.abs(positions[i]))) > MAX_COORDINATE:   # its edge lengths would overflow
                raise GraphError(source, f"coordinate beyond {MAX_COORDINATE:g} m", nid, "coordinates")
            if positions[i][2] < 0:
                raise GraphError(source, f"depth z = {positions[i][2]:g} m is above the surface (z is the "
                                         f"depth, NED, >= 0)", nid, "coordinates")
        edge_index: dict[int, int] = {}
        src = np.empty(m, dtype=np.int64)
        dst = np.empty(m, dtype=np.int64)
        for k, eid in enumerate(edge_ids.tolist()):
            if eid < 0 or eid > _UINT32_MAX:
                raise GraphError(source, "edge id must be in [0, 2^32-1]", eid, "id")
            if eid in edge_index:
                raise GraphError(source, "duplicate edge id", eid, "id")
            edge_index[eid] = k
            s, d = int(src_ids[k]), int(dst_ids[k])
            if s not in node_index:
                raise GraphError(source, f"edge starts at unknown node {s}", eid, "startid")
            if d not in node_index:
                raise GraphError(source, f"edge ends at unknown node {d}", eid, "endid")
            if s == d:
                raise GraphError(source, "self-loop edge (startid == endid)", eid, "endid")
            src[k], dst[k] = node_index[s], node_index[d]
            if not (math.isfinite(prio[k]) and prio[k] >= 0):
                raise GraphError(source, f"task priority must be finite and >= 0, got {prio[k]}",
                                 eid, "metadata.task.priority")
            if not (math.isfinite(dur[k]) and dur[k] >= 0):
                raise GraphError(source, f"task duration must be finite and >= 0, got {dur[k]}",
                                 eid, "metadata.task.duration")
        length = np.linalg.norm(positions[dst] - positions[src], axis=1) if m else np.zeros(0)
        for a in (node_ids, positions, edge_ids, src, dst, prio, dur, task, length):
            a.setflags(write=False)
        return cls(node_ids, positions, edge_ids, src, dst, prio, dur, task, length,
                   frame_id, name, node_index, edge_index)

    # ------------------------------------------------------------------ queries
    @property
    def n_nodes(self) -> int:
        """Number of nodes N."""
        return int(self.node_ids.size)

    @property
    def n_edges(self) -> int:
        """Number of directed edges M."""
        return int(self.edge_ids.size)

    def has_node(self, node_id: int) -> bool:
        """True when ``node_id`` is a node id of the graph."""
        return int(node_id) in self._node_index

    def has_edge(self, edge_id: int) -> bool:
        """True when ``edge_id`` is an edge id of the graph."""
        return int(edge_id) in self._edge_index

    def node_index(self, node_id: int) -> int:
        """Index of a node id (KeyError when unknown)."""
        return self._node_index[int(node_id)]

    def edge_index(self, edge_id: int) -> int:
        """Index of an edge id (KeyError when unknown)."""
        return self._edge_index[int(edge_id)]

    def edge_times(self, speed: float, overrides: Mapping[int, float] | None = None) -> np.ndarray:
        """Edge times t_ij = d_ij / v + delta_ij [s] (eq. 4), shape (M,).

        Args:
            speed: vehicle speed v [m/s], finite and > 0.
            overrides: {edge_id: seconds} measured edge times replacing eq. 4 for those edges
                (e.g. the path planner's flight time + task duration). Unknown ids raise KeyError,
                non-finite or negative times raise ValueError.
        """
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be finite and > 0 m/s, got {speed}")
        t = self.length / float(speed) + self.duration
        if overrides:
            t = t.copy()
            for eid, sec in overrides.items():
                sec = float(sec)
                if not (math.isfinite(sec) and sec >= 0):
                    raise ValueError(f"override time of edge {eid} must be finite and >= 0 s, got {sec}")
                t[self._edge_index[int(eid)]] = sec
        return t

    def out_edges(self, node_id: int) -> np.ndarray:
        """Edge indices leaving a node id."""
        return np.flatnonzero(self.edge_src == self.node_index(node_id))

    def edges_between(self, src_id: int, dst_id: int) -> np.ndarray:
        """Edge indices from node id ``src_id`` to node id ``dst_id`` (several in a multigraph)."""
        s, d = self.node_index(src_id), self.node_index(dst_id)
        return np.flatnonzero((self.edge_src == s) & (self.edge_dst == d))


def pass_through_graph(graph: WaypointGraph) -> tuple[WaypointGraph, np.ndarray]:
    """The graph with, for every task edge, a parallel *pass-through* edge: the same corridor
    flown without doing its task (priority 0, duration 0). Planning on it makes every task
    optional (``RouteRequest.optional_tasks``).

    Returns ``(augmented, origin)``: edges ``0..M-1`` of ``augmented`` are the graph's own, edges
    ``M..`` the pass-throughs; ``origin[k]`` is the index in ``graph`` of augmented edge ``k``. A
    pass-through's id is ``2^32 + origin id``, outside the uint32 id range of real edges, so it
    never leaves the planner. Computed once per graph (cached on it).
    """
    cached = getattr(graph, "_pass_through", None)
    if cached is not None:
        return cached
    task = np.flatnonzero(graph.has_task)
    origin = np.concatenate([np.arange(graph.n_edges, dtype=np.int64), task])
    zeros = np.zeros(task.size)
    edge_ids = np.concatenate([graph.edge_ids, graph.edge_ids[task] + (_UINT32_MAX + 1)])
    arrays = (edge_ids, graph.edge_src[origin], graph.edge_dst[origin],
              np.concatenate([graph.priority, zeros]), np.concatenate([graph.duration, zeros]),
              np.concatenate([graph.has_task, zeros.astype(bool)]), graph.length[origin])
    for a in arrays + (origin,):
        a.setflags(write=False)
    aug = WaypointGraph(graph.node_ids, graph.positions, *arrays, graph.frame_id, graph.name,
                        graph._node_index, {int(e): k for k, e in enumerate(edge_ids.tolist())})
    object.__setattr__(graph, "_pass_through", (aug, origin))
    return aug, origin


# ---------------------------------------------------------------------- GeoJSON
def _num(v: Any, path: str, fid: Any, fld: str, idx: int) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise GraphError(path, f"expected a number, got {v!r}", fid, fld, idx)
    f = float(v)
    if not math.isfinite(f):
        raise GraphError(path, f"non-finite number {v!r}", fid, fld, idx)
    return f


def _int_id(v: Any, path: str, fid: Any, fld: str, idx: int) -> int:
    if isinstance(v, bool):
        raise GraphError(path, f"expected an integer id, got {v!r}", fid, fld, idx)
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if not isinstance(v, int):
        raise GraphError(path, f"expected an integer id, got {v!r}", fid, fld, idx)
    if v < 0 or v > _UINT32_MAX:
        raise GraphError(path, f"id must be in [0, 2^32-1], got {v}", fid, fld, idx)
    return v


def _point(c: Any, path: str, fid: Any, fld: str, idx: int) -> list[float]:
    if not isinstance(c, (list, tuple)) or len(c) not in (2, 3):
        raise GraphError(path, f"expected [x, y] or [x, y, z], got {c!r}", fid, fld, idx)
    xyz = [_num(v, path, fid, fld, idx) for v in c]
    return xyz if len(xyz) == 3 else xyz + [0.0]


def graph_from_geojson(doc: Any, path: str = "<dict>") -> WaypointGraph:
    """Build a graph from a parsed GeoJSON document (see the module docstring).

    Raises :class:`GraphError` naming ``path``, the feature and the field.
    """
    if not isinstance(doc, dict):
        raise GraphError(path, "top level must be a JSON object (FeatureCollection)")
    feats = doc.get("features")
    if not isinstance(feats, list):
        raise GraphError(path, "missing or non-list 'features'", field="features")
    node_ids: list[int] = []
    pos: list[list[float]] = []
    seen_nodes: set[int] = set()
    edges: list[tuple[int, int, int, float, float, bool, int]] = []
    seen_edges: set[int] = set()
    frame = "map"
    for i, f in enumerate(feats):
        if not isinstance(f, dict):
            raise GraphError(path, "feature is not an object", None, None, i)
        props = f.get("properties")
        geom = f.get("geometry")
        if not isinstance(props, dict):
            raise GraphError(path, "missing 'properties' object", None, "properties", i)
        if "id" not in props:
            raise GraphError(path, "missing id", None, "properties.id", i)
        fid = _int_id(props["id"], path, props.get("id"), "properties.id", i)
        if not isinstance(geom, dict) or "type" not in geom:
            raise GraphError(path, "missing 'geometry' object", fid, "geometry", i)
        gtype = geom.get("type")
        coords = geom.get("coordinates")
        if gtype == "Point":
            if fid in seen_nodes:
                raise GraphError(path, "duplicate node id", fid, "properties.id", i)
            seen_nodes.add(fid)
            node_ids.append(fid)
            pos.append(_point(coords, path, fid, "geometry.coordinates", i))
            fr = props.get("frame")
            if isinstance(fr, str) and fr:
                frame = fr
        elif gtype in ("MultiLineString", "LineString"):
            if fid in seen_edges:
                raise GraphError(path, "duplicate edge id", fid, "properties.id", i)
            seen_edges.add(fid)
            for key in ("startid", "endid"):
                if key not in props:
                    raise GraphError(path, f"missing {key}", fid, f"properties.{key}", i)
            s = _int_id(props["startid"], path, fid, "properties.startid", i)
            d = _int_id(props["endid"], path, fid, "properties.endid", i)
            md = props.get("metadata", {})
            if md is None:
                md = {}
            if not isinstance(md, dict):
                raise GraphError(path, "metadata must be an object", fid, "properties.metadata", i)
            task = md.get("task")
            prio = dur = 0.0
            has = False
            if task is not None:
                if not isinstance(task, dict):
                    raise GraphError(path, "task must be an object", fid, "properties.metadata.task", i)
                has = True
                # both keys, nothing else: {"prio": 5} was a task of priority 0 and duration 0
                extra = sorted(set(task) - {"priority", "duration"})
                if extra:
                    raise GraphError(path, f"unknown task field {extra[0]!r} (a task has 'priority' and "
                                     "'duration')", fid, f"properties.metadata.task.{extra[0]}", i)
                for key in ("priority", "duration"):
                    if key not in task:
                        raise GraphError(path, f"task without {key!r}", fid, f"properties.metadata.task.{key}", i)
                prio = _num(task["priority"], path, fid, "properties.metadata.task.priority", i)
                dur = _num(task["duration"], path, fid, "properties.metadata.task.duration", i)
                if prio < 0:
                    raise GraphError(path, f"negative priority {prio}", fid,
                                     "properties.metadata.task.priority", i)
                if dur < 0:
                    raise GraphError(path, f"negative duration {dur}", fid,
                                     "properties.metadata.task.duration", i)
            edges.append((fid, s, d, prio, dur, has, i))
        else:
            raise GraphError(path, f"unsupported geometry type {gtype!r} (Point or MultiLineString)",
                             fid, "geometry.type", i)
    for fid, s, d, _, _, _, i in edges:
        if s not in seen_nodes:
            raise GraphError(path, f"edge starts at unknown node {s}", fid, "properties.startid", i)
        if d not in seen_nodes:
            raise GraphError(path, f"edge ends at unknown node {d}", fid, "properties.endid", i)
        if s == d:
            raise GraphError(path, "self-loop edge (startid == endid)", fid, "properties.endid", i)
    if not node_ids:
        raise GraphError(path, "graph has no nodes (Point features)", field="features")
    name = doc.get("name", "")
    return WaypointGraph.build(
        node_ids, np.array(pos, dtype=np.float64).reshape(-1, 3),
        [e[0] for e in edges], [e[1] for e in edges], [e[2] for e in edges],
        [e[3] for e in edges], [e[4] for e in edges], [e[5] for e in edges],
        frame_id=frame, name=name if isinstance(name, str) else "", source=path)


def load_geojson(path: str | Path) -> WaypointGraph:
    """Load a graph from a GeoJSON file (Nav2 Route Server layout, module docstring).

    Raises :class:`GraphError` (a ``ValueError``) naming the file, the feature id and the field for
    a missing / unreadable file, bad JSON, missing id, duplicate id, edge to an unknown node,
    negative duration or priority, a task without ``priority`` or ``duration`` or with another key,
    NaN / non-numeric coordinate, unsupported geometry.
    """
    p = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise GraphError(p, f"cannot read file: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise GraphError(p, f"not UTF-8 text: {exc}") from exc

    def _no_const(c: str) -> float:
        raise GraphError(p, f"invalid JSON number {c} (NaN/Infinity are not JSON)")

    try:
        doc = json.loads(text, parse_constant=_no_const)
    except json.JSONDecodeError as exc:
        raise GraphError(p, f"bad JSON at line {exc.lineno} column {exc.colno}: {exc.msg}") from exc
    return graph_from_geojson(doc, p)


def graph_to_geojson(graph: WaypointGraph) -> dict:
    """The GeoJSON document of a graph (3-D coordinates; tasks in ``metadata.task``)."""
    feats: list[dict] = []
    for i, nid in enumerate(graph.node_ids.tolist()):
        feats.append({"type": "Feature",
                      "properties": {"id": nid, "frame": graph.frame_id},
                      "geometry": {"type": "Point",
                                   "coordinates": [round(float(v), 3) for v in graph.positions[i]]}})
    for k, eid in enumerate(graph.edge_ids.tolist()):
        s, d = int(graph.edge_src[k]), int(graph.edge_dst[k])
        props: dict[str, Any] = {"id": eid, "startid": int(graph.node_ids[s]),
                                 "endid": int(graph.node_ids[d])}
        if graph.has_task[k]:
            props["metadata"] = {"task": {"priority": float(graph.priority[k]),
                                          "duration": float(graph.duration[k])}}
        feats.append({"type": "Feature", "properties": props,
                      "geometry": {"type": "MultiLineString", "coordinates": [[
                          [round(float(v), 3) for v in graph.positions[s]],
                          [round(float(v), 3) for v in graph.positions[d]]]]}})
    return {"type": "FeatureCollection", "name": graph.name,
            "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::3857"}},
            "features": feats}


def write_geojson(graph: WaypointGraph, path: str | Path) -> None:
    """Write a graph as GeoJSON (one feature per line; coordinates rounded to 1 mm).

    Note: positions are rounded to 1 mm, so a reloaded graph's edge lengths may differ from the
    original's by < 2 mm.
    """
    doc = graph_to_geojson(graph)
    head = {k: v for k, v in doc.items() if k != "features"}
    lines = [json.dumps(f, separators=(",", ":")) for f in doc["features"]]
    text = json.dumps(head)[:-1] + ', "features": [\n' + ",\n".join(lines) + "\n]}\n"
    Path(path).write_text(text, encoding="utf-8")
