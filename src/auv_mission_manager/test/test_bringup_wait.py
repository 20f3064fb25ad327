"""Bringup.wait_ready: a topic is there once another node has it, not the caller's own probe;
wait_sensing: tracks of processed pings and a path planner receiving them."""
from __future__ import annotations

import pytest
import rclpy
from std_msgs.msg import Empty

from auv_mission_manager.bringup import Bringup, DomainClaim, NotReady, wait_sensing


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


def test_wait_sensing_needs_tracks_of_processed_pings_and_a_planner_receiving_them():
    """Heartbeat tracks of an estimator that got no ping yet (pings_processed 0) are not enough,
    nor are tracks alone without path_planner's diagnostics saying it receives them (recently, none
    dropped); the timeout names what is missing."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from auv_interfaces.msg import ObstacleTracks
    with DomainClaim() as dom:
        rclpy.init(domain_id=dom.id)
        try:
            probe = rclpy.create_node("probe_wait_sensing")
            peer = rclpy.create_node("estimator_and_planner")
            tracks = peer.create_publisher(ObstacleTracks, "obstacles/tracks", 10)
            diag = peer.create_publisher(DiagnosticArray, "diagnostics", 10)
            state = {"pings": 0, "age": "nan", "dropped": "0"}

            def publish() -> None:
                tracks.publish(ObstacleTracks(pings_processed=state["pings"]))
                diag.publish(DiagnosticArray(status=[DiagnosticStatus(
                    name="path_planner", values=[KeyValue(key="tracks_age_s", value=state["age"]),
                                                 KeyValue(key="tracks_dropped", value=state["dropped"])])]))
            peer.create_timer(0.05, publish)
            calls = []
            with pytest.raises(NotReady, match="^after 1 s no obstacles/tracks of processed sonar pings and "
                                               "no path_planner receiving obstacles/tracks"):
                wait_sensing(probe, 1.0, check=lambda: (calls.append(1), rclpy.spin_once(peer, timeout_sec=0)))
            assert calls
            state["pings"] = 3
            for age, dropped in (("nan", "0"), ("6.0", "0"), ("0.4", "2")):   # none, stale, some dropped
                state["age"], state["dropped"] = age, dropped
                with pytest.raises(NotReady, match=r"^after 1 s no path_planner receiving obstacles/tracks \(its "
                                                   r"diagnostics\)$"):
                    wait_sensing(probe, 1.0, check=lambda: rclpy.spin_once(peer, timeout_sec=0))
            state["age"], state["dropped"] = "0.4", "0"
            assert wait_sensing(probe, 10.0, check=lambda: rclpy.spin_once(peer, timeout_sec=0)) < 10.0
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
