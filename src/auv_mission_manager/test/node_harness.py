"""In-process harness of the mission_manager node tests: the node and a test peer spun in a
background thread on the executor of the node's main (an OffloadingExecutor: entity-less tasks,
such as the ``execute_mission`` callback, on two pool threads; the test thread only polls
futures)."""
from __future__ import annotations

import contextlib
import threading
import time


@contextlib.contextmanager
def spinning(*nodes):
    """Spin ``nodes`` in a background thread; on exit stop the executor, destroy the nodes and
    shut rclpy down (the caller did ``rclpy.init``)."""
    import rclpy
    from auv_mission_manager.mission_manager_node import executor_for
    ex = executor_for(nodes[0])
    for n in nodes:
        ex.add_node(n)
    threading.Thread(target=ex.spin, daemon=True).start()
    try:
        yield ex
    finally:
        ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()


def wait(fut, timeout: float):
    """The result of ``fut`` (completed by the executor thread) within ``timeout`` seconds."""
    t_end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < t_end:
        time.sleep(0.01)   # the executor thread spins; this only polls the future
    assert fut.done(), "timed out"
    return fut.result()
