"""Bringup.wait_ready: a topic is there once another node has it, not the caller's own probe."""
from __future__ import annotations

import pytest
import rclpy
from std_msgs.msg import Empty

from auv_mission_manager.bringup import Bringup, DomainClaim, NotReady


def test_wait_ready_does_not_count_the_callers_own_topic_endpoints(tmp_path):
    with DomainClaim() as dom:
        rclpy.init(domain_id=dom.id)        # wait_ready spins on the default context, as its callers do
        try:
            probe = rclpy.create_node("probe_wait_ready")
            other = rclpy.create_node("node_under_test")
            b = Bringup([], domain_id=dom.id, log_dir=tmp_path)
            probe.create_publisher(Empty, "/sonar/contacts", 10)     # the caller's own publisher
            with pytest.raises(NotReady, match="/sonar/contacts"):
                b.wait_ready(probe, topics=["/sonar/contacts"], timeout=1.0)
            other.create_subscription(Empty, "/sonar/contacts", lambda _: None, 10)
            assert b.wait_ready(probe, topics=["/sonar/contacts"], timeout=10.0) < 10.0
        finally:
            rclpy.try_shutdown()
