"""Shared harness of the bad-input and fuzz tests (no tests in this module).

An in-process ROS harness: one rclpy Context on a DDS domain claimed with
``bringup.DomainClaim`` (file lock, 60..101, localhost discovery), a MultiThreadedExecutor, the
node under test and a client node; bounded ``spin_once`` loops, never fixed sleeps.
Imported by the ``test_bad_input_*.py`` / ``test_fuzz_*.py`` modules (``sys.path`` insert:
pytest runs with ``--import-mode=importlib``).
"""
from __future__ import annotations

import json
import os
import time
import uuid
from pathlib import Path

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from auv_mission_manager.bringup import DomainClaim  # noqa: E402
from auv_route_planner.core.graph import WaypointGraph, write_geojson  # noqa: E402


#: mission_manager without a vehicle (these harnesses publish odometry only on arrival, if at
#: all): no start check, so an accepted goal does not wait for a first odometry
NO_VEHICLE = Parameter("start_tolerance", value=0.0)


def small_graph() -> WaypointGraph:
    """Nodes 1..5 (NED, depth 10 m), edges (id: src->dst, priority, duration [s]).

    12: 1->2 (5, 10)  23: 2->3 (0, 0)  35: 3->5 (3, 5)  15: 1->5  25: 2->5  34: 3->4 (7, 20)  45: 4->5
    """
    pos = {1: (0, 0, 10), 2: (100, 0, 10), 3: (200, 0, 10), 4: (200, 100, 10), 5: (300, 0, 10)}
    ids = sorted(pos)
    e = [(12, 1, 2, 5.0, 10.0), (23, 2, 3, 0.0, 0.0), (35, 3, 5, 3.0, 5.0), (15, 1, 5, 0.0, 0.0),
         (25, 2, 5, 0.0, 0.0), (34, 3, 4, 7.0, 20.0), (45, 4, 5, 0.0, 0.0)]
    return WaypointGraph.build(ids, [pos[i] for i in ids], [x[0] for x in e], [x[1] for x in e],
                               [x[2] for x in e], [x[3] for x in e], [x[4] for x in e])


def write_small_graph(directory: Path) -> Path:
    """The small graph as a GeoJSON file in ``directory``."""
    p = Path(directory) / "small.geojson"
    write_geojson(small_graph(), p)
    return p


def good_geojson() -> dict:
    """A valid two-node, one-edge GeoJSON document (edited by the loader rows and fuzzing)."""
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"id": 1},
         "geometry": {"type": "Point", "coordinates": [0.0, 0.0, 10.0]}},
        {"type": "Feature", "properties": {"id": 2},
         "geometry": {"type": "Point", "coordinates": [100.0, 0.0, 10.0]}},
        {"type": "Feature", "properties": {"id": 10, "startid": 1, "endid": 2,
                                           "metadata": {"task": {"priority": 1.0, "duration": 5.0}}},
         "geometry": {"type": "MultiLineString", "coordinates": [[[0, 0, 10], [100, 0, 10]]]}}]}


def dump(doc, path: Path) -> Path:
    Path(path).write_text(json.dumps(doc), encoding="utf-8")
    return Path(path)


class Harness:
    """Context + executor + a client node on a claimed domain. Use as a context manager."""

    def __init__(self) -> None:
        self.claim = DomainClaim(60, 101)
        self.ctx = None
        self.ex = None
        self.client = None
        self.nodes: list[Node] = []

    def __enter__(self) -> "Harness":
        self.claim.__enter__()
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.claim.id)
        self.ex = MultiThreadedExecutor(num_threads=4, context=self.ctx)
        self.client = Node(f"bad_input_client_{uuid.uuid4().hex[:6]}", context=self.ctx)
        self.ex.add_node(self.client)
        return self

    def add(self, node: Node) -> Node:
        self.nodes.append(node)
        self.ex.add_node(node)
        return node

    def remove(self, node: Node) -> None:
        self.ex.remove_node(node)
        self.nodes.remove(node)
        node.destroy_node()

    def spin_until(self, pred, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if pred():
                return True
            self.ex.spin_once(timeout_sec=0.05)
        return bool(pred())

    def wait_future(self, fut, timeout: float = 30.0):
        assert self.spin_until(fut.done, timeout), "future not done in time"
        return fut.result()

    def service_client(self, srv_type, name: str):
        cli = self.client.create_client(srv_type, name)
        assert self.spin_until(lambda: cli.service_is_ready(), 15.0), f"service {name} not found"
        return cli

    def call(self, cli, req, timeout: float = 30.0):
        return self.wait_future(cli.call_async(req), timeout)

    def publish_until(self, pub, msg, pred, timeout: float = 10.0) -> bool:
        """Publish ``msg`` on each spin until ``pred()``: for a best-effort subscription (the
        nodes' ``odom``), which drops a sample sent before it has matched the publisher."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            pub.publish(msg)
            self.ex.spin_once(timeout_sec=0.05)
            if pred():
                return True
        return bool(pred())

    def publish_and_wait(self, pub, msg, pred, timeout: float = 10.0) -> bool:
        """Publish (repeatedly until a subscriber matched) and spin until ``pred()``."""
        self.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
        pub.publish(msg)
        return self.spin_until(pred, timeout)

    def add_planners(self, graph_file: Path, route: dict, path: dict) -> None:
        """Add a route_planner on ``graph_file`` and a path_planner with these parameter
        overrides, as ``self.route`` / ``self.path``, with ready clients ``self.route_cli`` /
        ``self.path_cli``."""
        from rclpy.parameter import Parameter

        from auv_interfaces.srv import PlanPath, PlanRoute
        from auv_path_planner.path_planner_node import PathPlannerNode
        from auv_route_planner.route_planner_node import RoutePlannerNode

        def params(d):
            return [Parameter(k, value=v) for k, v in d.items()]
        self.route = self.add(RoutePlannerNode(context=self.ctx, parameter_overrides=params(
            {"graph_file": str(graph_file), **route})))
        self.path = self.add(PathPlannerNode(context=self.ctx, parameter_overrides=params(path)))
        self.route_cli = self.service_client(PlanRoute, "plan_route")
        self.path_cli = self.service_client(PlanPath, "plan_path")

    def __exit__(self, *exc) -> None:
        for n in list(self.nodes):
            try:
                self.ex.remove_node(n)
                n.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        try:
            self.ex.shutdown(timeout_sec=2.0)
            self.client.destroy_node()
        finally:
            rclpy.try_shutdown(context=self.ctx)
            self.claim.__exit__(None, None, None)


def registered_callbacks(node: Node) -> dict:
    """Every callback the executor would call for ``node``: subscriptions, services, timers.

    Returns ``{"subscriptions": [(topic, msg_type, callback)], "services": [(name, srv_type,
    callback)], "timers": [callback]}``.
    """
    subs = [(s.topic_name, s.msg_type, s.callback) for s in node.subscriptions]
    srvs = [(s.srv_name, s.srv_type, s.callback) for s in node.services
            if not s.srv_name.split("/")[-1].startswith(("describe_parameters", "get_parameter",
                                                          "list_parameters", "set_parameters",
                                                          "get_type_description"))]
    timers = [t.callback for t in node.timers]
    return {"subscriptions": subs, "services": srvs, "timers": timers}


def nan_fill(msg, value=float("nan"), depth: int = 0):
    """Set every float field of a message (recursively, incl. fixed arrays) to ``value``."""
    if depth > 6:
        return msg
    for name, typ in msg.get_fields_and_field_types().items():
        cur = getattr(msg, name)
        if typ in ("double", "float"):
            setattr(msg, name, value)
        elif typ.startswith(("double[", "float[")) and "<" not in typ and typ.endswith("]") \
                and typ[typ.index("[") + 1:-1].isdigit():
            setattr(msg, name, np.full(len(cur), value))
        elif hasattr(cur, "get_fields_and_field_types"):
            nan_fill(cur, value, depth + 1)
        elif isinstance(cur, list):
            for x in cur:
                if hasattr(x, "get_fields_and_field_types"):
                    nan_fill(x, value, depth + 1)
    return msg
