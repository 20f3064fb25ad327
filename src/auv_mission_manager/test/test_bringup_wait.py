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


def test_a_node_death_says_how_it_ended_and_a_held_domain_id_is_named():
    """A node that exits 0 while it should run was stopped by a signal from outside (its nodes exit
    0 on SIGINT/SIGTERM): "died (exit code 0)" read like a crash. An explicit domain id that another
    run holds is refused by name (mission_sim --domain-id claims it as the tests claim theirs)."""
    import pytest

    from auv_mission_manager.bringup import NodeDied
    assert "exited cleanly (exit code 0)" in str(NodeDied("route_planner", 0, ["x"]))
    assert "was killed by SIGKILL (exit code -9)" in str(NodeDied("route_planner", -9, []))
    assert "died (exit code 1)" in str(NodeDied("route_planner", 1, []))
    with DomainClaim() as held:
        with pytest.raises(RuntimeError, match=f"ROS_DOMAIN_ID {held.id} is claimed by another process"):
            with DomainClaim(held.id, held.id):
                pass
