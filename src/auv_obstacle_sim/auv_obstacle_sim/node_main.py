"""The Jazzy ``main()`` shared by this package's three nodes.

A thin wrapper of :func:`auv_common.node_main.run_node` (the one start-up path of the
stack's nodes): a bad parameter (out of range, wrong type, unknown value) or a ``fatal`` start-up
error is logged as one line and the process exits with code 2.
"""
from __future__ import annotations

from typing import Callable

from auv_common.node_main import run_node
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

#: ``sonar/contacts``: best effort, volatile, as sensor data is. Depth 100 (not the usual 5-10):
#: in simulation a 1 Hz sonar runs at 200 pings per wall second at 200x, and with a depth of 10
#: the estimator lost 12 % of the pings (1301 of 11171 in a main-job mission) in the bursts
#: when the 2-core machine was busy.
SENSOR_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)
RELIABLE_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def spin_node(factory: Callable[[], Node], args=None, name: str = "",
              fatal: tuple[type[BaseException], ...] = (), fatal_prefix: str = "") -> None:
    """rclpy.init, spin the node under a SingleThreadedExecutor, shut down cleanly on SIGINT.

    The three nodes put all their callbacks in one mutually exclusive group, so a multi-threaded
    executor ran them one at a time anyway, at more CPU per callback (its thread pool and
    futures list): at 200x, 200 sonar pings and 100 clock ticks per wall second.

    ``name`` is the node/executable name (logger of the refusal line); an exception of a
    ``fatal`` type raised while building the node (a bad scenario file, ...) is logged as
    ``<fatal_prefix>: <message>``; a bad parameter as ``bad parameter: <message>``; both exit 2.
    """
    run_node(factory, args, name=name, num_threads=1, fatal=fatal, fatal_prefix=fatal_prefix)
