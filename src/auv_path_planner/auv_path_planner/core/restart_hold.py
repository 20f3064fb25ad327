"""Keeping the tracks of an obstacle estimator that restarted until the new one has seen enough.

A restarted estimator knows nothing: its first messages (an empty heartbeat, tracks not yet
confirmed) would replace the planner's tracks with an empty field, and a plan made then flies
through the obstacles the old one was tracking (while the estimator was down, the planner had
planned on its last tracks). The restart shows in ``ObstacleTracks.pings_processed`` going
down; the last tracks of the old estimator are then kept beside the new ones, predicted by their
own model (their keep-out grows with time), until the new estimator has processed
``warmup_pings`` pings (its confirmation window). Pure: no rclpy.
"""
from __future__ import annotations

from .obstacles import ObstacleField

__all__ = ["RestartHold"]


class RestartHold:
    """``update(pings_processed, current)`` for every tracks message, before ``current`` (the
    field of the previous message) is replaced; ``held`` is the field kept (empty when none)."""

    def __init__(self, warmup_pings: int = 5) -> None:
        if int(warmup_pings) < 0:
            raise ValueError(f"warmup_pings must be >= 0, got {warmup_pings}")
        self.warmup_pings = int(warmup_pings)
        self.held = ObstacleField.empty()
        self.restarts = 0
        self._last: int | None = None

    @property
    def holding(self) -> bool:
        return bool(len(self.held))

    def update(self, pings_processed: int, current: ObstacleField) -> str:
        """Returns a log line when the hold starts or ends, else "". A restart is a count that went
        down to below ``warmup_pings`` (a fresh estimator); a second restart during the warm-up
        keeps the tracks first kept."""
        n, last = int(pings_processed), self._last
        self._last = n
        if last is not None and n < last and n < self.warmup_pings:
            self.restarts += 1
            if not self.holding:
                self.held = current
            if self.holding:
                return (f"obstacle_estimator restarted (pings_processed {last} -> {n}): keeping its last "
                        f"{len(self.held)} track(s) until the new one has processed {self.warmup_pings} pings")
        elif self.holding and n >= self.warmup_pings:
            self.held = ObstacleField.empty()
            return f"the restarted obstacle_estimator has processed {n} pings: its tracks replace the ones kept"
        return ""
