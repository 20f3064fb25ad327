"""``builtin_interfaces/Time`` <-> seconds, the one conversion every node's messages use."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time

__all__ = ["time_to_sec", "sec_to_time"]


def time_to_sec(t: Time) -> float:
    """builtin_interfaces/Time -> seconds."""
    return float(t.sec) + 1e-9 * float(t.nanosec)


def sec_to_time(s: float) -> Time:
    """Seconds -> builtin_interfaces/Time; a negative time becomes 0 (a stamp has no sign), the
    nanoseconds are rounded and carried into the seconds."""
    s = max(float(s), 0.0)
    sec = int(math.floor(s))
    nsec = int(round((s - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=sec, nanosec=nsec)
