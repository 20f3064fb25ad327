"""The Jazzy ``main()`` shared by this package's three nodes.

A thin wrapper of :func:`auv_path_planner.node_main.run_node` (the one start-up path of the
stack's nodes): a bad parameter (out of range, wrong type, unknown value) or a ``fatal`` start-up
error is logged as one line and the process exits with code 2.
"""
from __future__ import annotations

from typing import Callable

from auv_path_planner.node_main import run_node
from rclpy.node import Node


def spin_node(factory: Callable[[], Node], args=None, name: str = "",
              fatal: tuple[type[BaseException], ...] = (), fatal_prefix: str = "") -> None:
    """rclpy.init, spin the node under a MultiThreadedExecutor, shut down cleanly on SIGINT.

    ``name`` is the node/executable name (logger of the refusal line); an exception of a
    ``fatal`` type raised while building the node (a bad scenario file, ...) is logged as
    ``<fatal_prefix>: <message>``; a bad parameter as ``bad parameter: <message>``; both exit 2.
    """
    run_node(factory, args, name=name, fatal=fatal, fatal_prefix=fatal_prefix)
