"""The command-line clients' one wait for an answer (``mission_goal``, ``route_request``)."""
from __future__ import annotations

import time
from typing import Callable


def spin_until(node, future, timeout: float | None, alive: Callable[[], bool] | None = None,
               grace: float = 10.0, check: Callable[[], None] | None = None) -> str:
    """Spin ``node`` until ``future`` is done: ``"done"``, ``"timeout"`` after ``timeout`` wall
    seconds (None: no limit), or ``"gone"`` when ``alive()`` has been false for ``grace`` s (the
    server went away). Spins in slices of 0.2 s, so that a signal handler's exception, or
    ``check()`` (called between the slices; it raises to stop the wait, e.g. on Ctrl-C), is seen
    even when no message arrives."""
    import rclpy
    t0 = time.monotonic()
    lost = None
    while not (future.done() or future.cancelled()):
        if check is not None:
            check()
        now = time.monotonic()
        if timeout is not None and now - t0 >= timeout:
            return "timeout"
        if alive is not None:
            if alive():
                lost = None
            elif lost is None:
                lost = now
            elif now - lost >= grace:
                return "gone"
        rclpy.spin_once(node, timeout_sec=0.2 if timeout is None else max(0.0, min(0.2, t0 + timeout - now)))
    return "done"
