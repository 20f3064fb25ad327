"""Deployment security (issue 7 item 6; rows D1..D4 of docs/reliability.md).

* D1 ``ros2_ws/env.sh`` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` when unset, keeps a
  caller's value.
* D2 ``bringup.node_environment`` (every node process of the system tests and ``make demo``)
  gives LOCALHOST discovery and the claimed domain.
* D3 measured on the wire: an rclpy participant with LOCALHOST sends no SPDP multicast; the same
  participant with SUBNET does (control: proves the listener hears multicast here).
* D4 the SROS2 policy of docs/integration.md grants each vehicle node exactly the names it creates.
"""
from __future__ import annotations

import os
import re
import socket
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness, write_small_graph  # noqa: E402

from auv_mission_manager.bringup import DomainClaim, node_environment  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _env_sh(pre: str) -> str:
    cmd = f"{pre}; source {ROOT}/ros2_ws/env.sh >/dev/null; printf %s \"$ROS_AUTOMATIC_DISCOVERY_RANGE\""
    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    return subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, env=env,
                          timeout=60).stdout


def test_env_sh_defaults_to_localhost_and_keeps_a_choice():
    assert _env_sh("unset ROS_AUTOMATIC_DISCOVERY_RANGE") == "LOCALHOST"
    assert _env_sh("export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET") == "SUBNET"


def test_bringup_node_environment_is_confined():
    env = node_environment(77, base={"PATH": "/bin"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == "77"
    assert node_environment(5, base={"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})[
        "ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"


_PARTICIPANT = r"""
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init(domain_id=int(sys.argv[1]))
n = rclpy.create_node("discovery_probe")
n.create_publisher(String, "discovery_probe", 10)
end = time.monotonic() + 3.0
while time.monotonic() < end:
    rclpy.spin_once(n, timeout_sec=0.1)
n.destroy_node()
rclpy.shutdown()
"""


def _multicast_packets(domain: int, discovery_range: str) -> int:
    """SPDP packets a participant with ``discovery_range`` sends to 239.255.0.1:7400+250*domain."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        s.bind(("", 7400 + 250 * domain))
        try:
            s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                         struct.pack("4s4s", socket.inet_aton("239.255.0.1"), socket.inet_aton("0.0.0.0")))
        except OSError as exc:
            pytest.skip(f"no multicast on this host ({exc}); the wire check cannot run")
        s.settimeout(0.2)
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE=discovery_range)
        p = subprocess.Popen([sys.executable, "-c", _PARTICIPANT, str(domain)], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        n = 0
        try:
            while p.poll() is None:
                try:
                    data, _ = s.recvfrom(65535)
                    n += data[:4] == b"RTPS"
                except socket.timeout:
                    pass
        finally:
            p.wait(timeout=30)
        return n
    finally:
        s.close()


def test_localhost_discovery_sends_no_multicast():
    with DomainClaim(60, 101) as claim:
        confined = _multicast_packets(claim.id, "LOCALHOST")
        control = _multicast_packets(claim.id, "SUBNET")
    assert control > 0, "control failed: a SUBNET participant was not heard (probe broken)"
    assert confined == 0


# ---------------------------------------------------------------------------- SROS2 policy
def _policy() -> ET.Element:
    text = (ROOT / "docs" / "integration.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- sros2-policy-begin -->\s*```xml\s*(.*?)```\s*<!-- sros2-policy-end -->", text, re.S)
    assert m, "policy block missing from docs/integration.md"
    return ET.fromstring(m.group(1).strip().encode())


def _grants(root, node_name):
    prof = root.find(f".//profile[@node='{node_name}']")
    assert prof is not None, node_name
    g = {"publish": set(), "subscribe": set(), "reply": set(), "request": set(), "execute": set(),
         "call": set()}
    for tag, child in (("topics", "topic"), ("services", "service"), ("actions", "action")):
        for el in prof.findall(tag):
            for mode in g:
                if el.get(mode) == "ALLOW":
                    g[mode] |= {c.text.strip() for c in el.findall(child)}
    return g


def _created(node):
    skip = {"parameter_events", "rosout"}
    rel = lambda n: n.lstrip("/")  # noqa: E731
    pubs = {rel(p.topic_name) for p in node.publishers} - skip
    subs = {rel(s.topic_name) for s in node.subscriptions} - skip
    srvs = {rel(s.srv_name) for s in node.services
            if not re.search(r"(parameter|type_description)", s.srv_name) and "/_action/" not in s.srv_name}
    clis = {rel(c.srv_name) for c in node.clients if "/_action/" not in c.srv_name}
    acts = {rel(s.srv_name).split("/_action/")[0] for s in node.services if "/_action/" in s.srv_name}
    return pubs, subs, srvs, clis, acts


def test_sros2_policy_matches_the_nodes(tmp_path):
    from rclpy.parameter import Parameter
    from auv_mission_manager.mission_manager_node import MissionManagerNode
    from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
    from auv_path_planner.path_planner_node import PathPlannerNode
    from auv_route_planner.route_planner_node import RoutePlannerNode
    root = _policy()
    g = write_small_graph(tmp_path)
    with Harness() as h:
        for cls in (RoutePlannerNode, PathPlannerNode, ObstacleEstimatorNode, MissionManagerNode):
            kw = {"parameter_overrides": [Parameter("graph_file", value=str(g))]} \
                if cls in (RoutePlannerNode, MissionManagerNode) else {}
            node = cls(context=h.ctx, **kw)
            try:
                pubs, subs, srvs, clis, acts = _created(node)
                # action servers are not in node.services: read them back from the ROS graph
                if node.get_name() == "mission_manager":
                    def graph_actions():
                        names = h.client.get_service_names_and_types_by_node(node.get_name(), "/")
                        return {n.lstrip("/").split("/_action/")[0] for n, _ in names if "/_action/" in n}
                    assert h.spin_until(lambda: graph_actions(), 15.0)
                    acts = graph_actions()
                gr = _grants(root, node.get_name())
                assert gr["publish"] == pubs, node.get_name()
                assert gr["subscribe"] == subs, node.get_name()
                assert gr["reply"] == srvs, node.get_name()
                assert gr["request"] == clis, node.get_name()
                assert gr["execute"] == acts, node.get_name()
            finally:
                node.destroy_node()
    drv, gui = _grants(root, "sonar_driver"), _grants(root, "guidance")
    assert "sonar/contacts" in drv["publish"] and "odom" in gui["publish"]
    assert {"local_path", "mission/status"} <= gui["subscribe"]
    assert "execute_mission" in _grants(root, "operator")["call"]
