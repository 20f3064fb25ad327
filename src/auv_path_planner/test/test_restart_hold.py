"""A restarted obstacle estimator's first messages do not clear the planner's tracks."""
import numpy as np

from auv_path_planner.core.obstacles import ObstacleField, ObstacleKind, ObstacleSpec
from auv_path_planner.core.restart_hold import RestartHold


def _field(x):
    return ObstacleField.from_specs([ObstacleSpec(kind=ObstacleKind.STATIC_KNOWN, position=(x, 0.0, 50.0), radius=10.0)])


def test_the_old_tracks_are_kept_until_the_new_estimator_warmed_up():
    h, old = RestartHold(warmup_pings=5), _field(100.0)
    assert h.update(500, ObstacleField.empty()) == "" and h.update(501, old) == ""
    note = h.update(0, old)                  # the new estimator's first (empty) heartbeat
    assert "restarted (pings_processed 501 -> 0): keeping its last 1 track(s)" in note
    assert h.holding and np.allclose(h.held.centres, old.centres) and h.restarts == 1
    assert h.update(3, ObstacleField.empty()) == "" and h.holding     # still warming up
    assert "processed 5 pings" in h.update(5, _field(101.0)) and not h.holding


def test_nothing_is_held_without_a_restart_or_without_tracks():
    h = RestartHold(warmup_pings=5)
    for n in (1, 2, 3, 3, 4):                # a count that does not go down: no restart
        assert h.update(n, _field(100.0)) == "" and not h.holding
    assert h.update(900, _field(100.0)) == "" and h.update(0, ObstacleField.empty()) == ""  # nothing to keep
    assert not h.holding and h.restarts == 1
    assert h.update(700, _field(100.0)) == "" and h.update(650, _field(100.0)) == ""   # not a fresh one
    assert not h.holding
