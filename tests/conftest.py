"""Fixtures of the multi-process system tests: a private DDS domain and an rclpy probe node."""
from __future__ import annotations

import os
import uuid
from pathlib import Path

import pytest
import rclpy

from auv_mission_manager.bringup import DomainClaim


@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID held by this test only (file lock), in 60..101."""
    with DomainClaim(60, 101) as claim:
        yield claim.id


@pytest.fixture
def probe(ros_domain):
    """An rclpy node on the test's domain (default context); destroyed after the test."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(domain_id=ros_domain)
    node = rclpy.create_node(f"probe_{uuid.uuid4().hex[:8]}")
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def log_dir(tmp_path) -> Path:
    d = tmp_path / "logs"
    d.mkdir()
    return d
