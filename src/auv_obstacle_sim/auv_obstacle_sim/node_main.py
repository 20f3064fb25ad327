"""The Jazzy ``main()`` shared by this package's three nodes."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node


def spin_node(factory: Callable[[], Node], args=None, name: str = "",
              fatal: tuple[type[BaseException], ...] = ()) -> None:
    """rclpy.init, spin the node under a MultiThreadedExecutor, shut down cleanly on SIGINT.

    An exception of a ``fatal`` type raised while building the node (a bad scenario file, ...)
    is printed as one line and the process exits with code 2.
    """
    rclpy.init(args=args)
    node = None
    rc = 0
    try:
        node = factory()
        executor = MultiThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except fatal as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        rc = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if rc:
        sys.exit(rc)
