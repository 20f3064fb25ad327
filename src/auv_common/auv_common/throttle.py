"""One warning of each kind per period: bad input is said without flooding the log, and one kind
never hides another (rclpy's ``throttle_duration_sec`` throttles per call site, whatever it says)."""
from __future__ import annotations

import math
import time
from typing import Callable

__all__ = ["KindThrottle"]


class KindThrottle:
    """``throttle(kind, text)`` logs ``text`` through ``log`` (a logger's ``warning``) unless a
    line of that ``kind`` was logged less than ``period`` wall seconds ago; the next line of the
    kind says how many were held back meanwhile."""

    def __init__(self, log: Callable[[str], object], period: float = 5.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.log, self.period, self.clock = log, float(period), clock
        self._last: dict[str, tuple[float, int]] = {}     # kind -> (time said, held back since)

    def __call__(self, kind: str, text: str) -> bool:
        """Returns whether the line was logged."""
        now = self.clock()
        said, held = self._last.get(kind, (-math.inf, 0))
        if now - said < self.period:
            self._last[kind] = (said, held + 1)
            return False
        self._last[kind] = (now, 0)
        self.log(text + (f" (and {held} more like it since the last such warning)" if held else ""))
        return True
