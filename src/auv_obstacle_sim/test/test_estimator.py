"""Kalman track manager: convergence, gating, crossing targets, coasting, bad input."""
import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from auv_obstacle_sim.core.estimator import (KIND_MOVING, TrackManager, TrackManagerConfig,
                                             cv_process_noise)
from auv_obstacle_sim.core.sonar import Ping, Pose, SonarModel, world_to_polar

ALL_ROUND = SonarModel(horizontal_fov=2 * math.pi, vertical_fov=math.pi, clutter_rate=0.0,
                       p_detect_near=1.0, p_detect_far=1.0)
POSE = Pose([0.0, 0.0, 50.0])


def _truth(pos, rad=3.0):
    pos = np.atleast_2d(np.asarray(pos, float))
    return SimpleNamespace(positions=pos, radii=np.full(len(pos), rad), ids=np.arange(len(pos)))


def _manual_ping(t, points, pose=POSE, sigma=(0.3, 0.005, 0.005), ping_id=0, **over):
    pts = np.atleast_2d(np.asarray(points, float)).reshape(-1, 3)
    r, b, e = world_to_polar(pose, pts)
    n = len(pts)
    kw = dict(stamp=t, ping_id=ping_id, sensor_pose=pose, max_range=150.0,
              horizontal_fov=2 * math.pi, vertical_fov=math.pi, range=r, bearing=b, elevation=e,
              radius=np.full(n, 3.0), range_sigma=np.full(n, sigma[0]),
              bearing_sigma=np.full(n, sigma[1]), elevation_sigma=np.full(n, sigma[2]),
              radius_sigma=np.full(n, 0.5), intensity=np.ones(n))
    kw.update(over)
    return Ping(**kw)


def _established(n_pings=20, target=(60.0, 10.0, 50.0), **cfg):
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING, **cfg))
    for k in range(n_pings):
        tm.process(_manual_ping(float(k + 1), [target], ping_id=k))
    return tm


def test_filter_converges_on_constant_velocity_target():
    rng = np.random.default_rng(0)
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING, noise_by_kind=((KIND_MOVING, 1e-5, 0.0),)))
    p0, v = np.array([60.0, -30.0, 50.0]), np.array([0.3, 0.5, 0.0])
    for k in range(150):
        t = float(k)
        tm.process(ALL_ROUND.ping(t, POSE, _truth(p0 + v * t), rng, k))
    tr = tm.tracks(confirmed_only=True)
    assert tr.n == 1
    assert np.linalg.norm(tr.position[0] - (p0 + v * 149.0)) < 1.0
    assert np.linalg.norm(tr.velocity[0] - v) < 0.05
    assert tm.stats.tracks_created == 1


def test_gating_rejects_an_outlier():
    tm = _established()
    before = tm.tracks()
    res = tm.process(_manual_ping(21.0, [[90.0, 10.0, 50.0]], ping_id=21))  # 30 m off the track
    after = tm.tracks()
    old = after.ids == before.ids[0]
    assert res.associated == 0 and res.created == 1
    assert np.allclose(after.position[old][0], before.position[0], atol=0.05)   # not pulled
    assert after.misses[old][0] == 1
    # the track goes on with its own contacts and keeps its id
    for k in range(22, 30):
        tm.process(_manual_ping(float(k), [[60.0, 10.0, 50.0]], ping_id=k))
    conf = tm.tracks(confirmed_only=True)
    assert conf.ids.tolist() == [before.ids[0]]


def test_two_crossing_targets_keep_their_ids():
    rng = np.random.default_rng(4)
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING, noise_by_kind=((KIND_MOVING, 1e-5, 0.0),)))
    a0, va = np.array([40.0, -40.0, 50.0]), np.array([0.0, 1.0, 0.0])
    b0, vb = np.array([0.0, 0.0, 52.0]), np.array([1.0, 0.0, 0.0])   # both pass (40, 0) at t = 40
    ids_before = ids_after = None
    for k in range(81):
        t = float(k)
        ping = ALL_ROUND.ping(t, POSE, _truth([a0 + va * t, b0 + vb * t]), rng, k)
        tm.process(ping)
        tr = tm.tracks(confirmed_only=True)
        if k in (30, 80):
            assert tr.n == 2
            near_a = int(np.argmin(np.linalg.norm(tr.position - (a0 + va * t), axis=1)))
            pair = (int(tr.ids[near_a]), int(tr.ids[1 - near_a]))
            if k == 30:
                ids_before = pair
            else:
                ids_after = pair
    assert ids_before == ids_after


def test_silent_sonar_coasts_with_growing_covariance_then_drops():
    tm = _established()
    tid = int(tm.tracks(confirmed_only=True).ids[0])
    traces = [np.trace(tm.tracks().covariance[0][:3, :3])]
    k = 21
    while len(tm) and k < 100:
        tm.process(_manual_ping(float(k), np.zeros((0, 3)), ping_id=k))
        tr = tm.tracks()
        if tr.n:
            assert tr.ids[0] == tid
            traces.append(np.trace(tr.covariance[0][:3, :3]))
        k += 1
    assert len(tm) == 0
    assert len(traces) == tm.config.delete_misses   # coasted delete_misses - 1 pings, then dropped
    assert np.all(np.diff(traces) > 0)
    assert tm.stats.pings_empty == k - 21 and tm.stats.tracks_deleted == 1


def _check_track_intact(tm, target=(60.0, 10.0, 50.0)):
    tr = tm.tracks(confirmed_only=True)
    assert tr.n == 1
    assert np.all(np.isfinite(tr.position)) and np.all(np.isfinite(tr.covariance))
    assert np.linalg.norm(tr.position[0] - np.asarray(target)) < 1.0
    assert np.all(np.linalg.eigvalsh(tr.covariance[0]) > 0)


@pytest.mark.parametrize("field,value,counter", [
    ("range", np.nan, "contacts_nonfinite"),
    ("bearing", np.inf, "contacts_nonfinite"),
    ("range_sigma", np.nan, "contacts_nonfinite"),
    ("range", -5.0, "contacts_bad_range"),
    ("range", 0.0, "contacts_bad_range"),
    ("bearing", 4.0, "contacts_bad_angle"),
    ("elevation", 2.0, "contacts_bad_angle"),
    ("radius", -1.0, "contacts_bad_value"),
    ("bearing_sigma", 0.0, "contacts_bad_value"),
    ("range", 9999.0, "contacts_bad_range"),       # beyond the ping's own max_range (150 m)
])
def test_bad_contacts_are_dropped_and_counted(field, value, counter):
    tm = _established()
    good = _manual_ping(21.0, [[60.0, 10.0, 50.0], [60.0, 10.0, 50.0]], ping_id=21)
    arr = np.asarray(getattr(good, field)).copy()
    arr[1] = value
    res = tm.process(dataclasses.replace(good, **{field: arr}))
    assert res.accepted and res.contacts_used == 1
    assert getattr(tm.stats, counter) == 1 and tm.stats.contacts_dropped == 1
    _check_track_intact(tm)


def test_lagging_local_clock_keeps_a_steady_ping_stream():
    """A local (sim) clock behind the sonar's by more than future_tolerance drops nothing while
    the stamps advance steadily from the last accepted one; a jump far ahead is still dropped."""
    tm = _established()                      # pings at stamps 1..20
    tol = tm.config.future_tolerance
    for k in range(5):                       # local clock stuck 3 tolerances behind
        assert tm.process(_manual_ping(21.0 + k, [[60.0, 10.0, 50.0]]), now=21.0 - 3 * tol).accepted
    res = tm.process(_manual_ping(25.0 + 2 * tol, [[60.0, 10.0, 50.0]]), now=21.0 - 3 * tol)
    assert not res.accepted and tm.stats.pings_future == 1 and tm.stats.pings_dropped == 1


def test_a_ping_stamped_on_another_clock_is_stale():
    """Sim stamps (seconds since the start) into an estimator on the system clock: dropped as
    stale with a reason naming the clocks, not tracked (the planners would predict the track
    decades ahead of its stamp); the same ping within max_ping_age is used."""
    tm = TrackManager(TrackManagerConfig(max_ping_age=600.0))
    res = tm.process(_manual_ping(10.0, [[60.0, 10.0, 50.0]]), now=1.7e9)
    assert not res.accepted and res.reason == "stale" and "different clocks" in res.detail
    assert tm.stats.pings_stale == 1 and tm.stats.pings_dropped == 1 and len(tm) == 0
    assert tm.process(_manual_ping(1.7e9 - 599.0, [[60.0, 10.0, 50.0]]), now=1.7e9).accepted


def test_check_clock_resets_after_a_jump_back_or_a_bad_stamp_before_the_clock():
    """A clock that went back (a restarted simulation) would drop every later ping as out of
    order; so would one bad stamp accepted before a sim clock started. Both reset the tracks and
    the last stamp, and the pings of the new clock are tracked again."""
    tm = _established()                                  # stamps 1..20, no receiver clock
    assert tm.check_clock(20.5) == "" and len(tm) == 1
    assert tm.check_clock(21.0) == ""
    note = tm.check_clock(3.0)                           # back by 18 s
    assert "jumped back from 21.000 s to 3.000 s: 1 track(s)" in note and len(tm) == 0
    assert tm.stats.clock_resets == 1
    assert tm.process(_manual_ping(3.5, [[60.0, 10.0, 50.0]], ping_id=0), now=3.5).accepted
    tm = TrackManager(TrackManagerConfig())
    assert tm.process(_manual_ping(4e8, [[60.0, 10.0, 50.0]]), now=None).accepted   # before any clock
    assert not tm.process(_manual_ping(5.0, [[60.0, 10.0, 50.0]]), now=None).accepted  # out of order
    note = tm.check_clock(5.0)
    assert "before the clock started were stamped" in note and tm.stats.clock_resets == 1
    assert tm.process(_manual_ping(6.0, [[60.0, 10.0, 50.0]], ping_id=2), now=6.0).accepted
    assert tm.check_clock(6.5) == ""                     # a good reference: nothing to reset


@pytest.mark.parametrize("case,counter", [
    ("out_of_order", "pings_out_of_order"), ("future", "pings_future"),
    ("oversized", "pings_oversized"), ("nan_stamp", "pings_malformed"),
    ("nan_pose", "pings_malformed"), ("ragged", "pings_malformed"),
    ("absurd_pose", "pings_malformed"), ("wrong_frame", "pings_wrong_frame"), ("no_frame", "pings_wrong_frame"),
])
def test_bad_pings_are_dropped_and_counted(case, counter):
    tm = _established(world_frame="map")
    before = tm.tracks()
    target = [[60.0, 10.0, 50.0]]
    now = None
    if case == "out_of_order":
        ping = _manual_ping(5.0, target)
    elif case == "future":
        ping, now = _manual_ping(1000.0, target), 21.0
    elif case == "oversized":
        ping = _manual_ping(21.0, np.tile(target, (tm.config.max_contacts_per_ping + 1, 1)))
    elif case == "nan_stamp":
        ping = _manual_ping(np.nan, target)
    elif case == "nan_pose":
        ping = _manual_ping(21.0, target)
        ping = dataclasses.replace(ping, sensor_pose=Pose([np.nan, 0, 0]))
    elif case == "absurd_pose":                      # finite, but no mission area is that large
        ping = _manual_ping(21.0, target)
        ping = dataclasses.replace(ping, sensor_pose=Pose([1e300, 1e300, 1e300]))
    elif case in ("wrong_frame", "no_frame"):        # a pose in another frame (no TF here), or none named
        ping = dataclasses.replace(_manual_ping(21.0, target), world_frame="utm" if case == "wrong_frame" else "")
    else:
        ping = _manual_ping(21.0, target)
        ping = dataclasses.replace(ping, bearing=np.zeros(3))
    res = tm.process(ping, now=now)
    assert not res.accepted and res.reason == counter.removeprefix("pings_") and res.detail
    assert getattr(tm.stats, counter) == 1 and tm.stats.pings_dropped == 1
    after = tm.tracks()
    assert np.array_equal(after.position, before.position)
    assert np.array_equal(after.covariance, before.covariance)
    _check_track_intact(tm)


def test_duplicate_burst_and_duplicate_contacts_are_dropped_and_counted():
    tm = _established()
    ping = _manual_ping(21.0, [[60.0, 10.0, 50.0]] * 3, ping_id=21)   # 3 identical contacts
    res = tm.process(ping)
    assert res.accepted and res.contacts_used == 1 and tm.stats.contacts_duplicate == 2
    state = tm.tracks()
    for _ in range(50):                                                # a burst of re-sends
        assert not tm.process(ping).accepted
    assert tm.stats.pings_duplicate == 50
    assert np.array_equal(tm.tracks().covariance, state.covariance)
    _check_track_intact(tm)


def test_empty_ping_is_processed_not_dropped():
    tm = TrackManager()
    res = tm.process(_manual_ping(1.0, np.zeros((0, 3))))
    assert res.accepted and tm.stats.pings_empty == 1 and tm.stats.pings_dropped == 0
    assert tm.tracks().n == 0


def test_garbage_objects_never_raise():
    tm = _established()
    ping = _manual_ping(21.0, [[60.0, 10.0, 50.0]])
    for bad in (dataclasses.replace(ping, range="abc"), dataclasses.replace(ping, max_range=np.nan),
                dataclasses.replace(ping, stamp=None)):
        assert not tm.process(bad).accepted
    assert tm.stats.pings_malformed == 3
    framed = _established(world_frame="map")
    assert not framed.process(dataclasses.replace(ping, world_frame=np.array(["map", "map"]))).accepted
    assert framed.stats.pings_wrong_frame == 1
    _check_track_intact(tm)


def test_tracks_feed_the_planner_prediction():
    from auv_path_planner.core.obstacles import ObstacleField
    tm = _established()
    tr = tm.tracks(confirmed_only=True)
    field = ObstacleField.from_tracks(**tr.from_tracks_kwargs())
    centres, keepout = field.predict(np.array([tr.t_ref, tr.t_ref + 100.0]))
    assert centres.shape == (2, 1, 3) and keepout[1, 0] > keepout[0, 0] >= tr.radius[0]
    assert np.allclose(centres[0, 0], tr.position[0])


def test_tracks_predicted_to_a_later_time_grow_covariance():
    tm = _established()
    now, later = tm.tracks(), tm.tracks(t=tm.last_stamp + 10.0)
    assert later.t_ref == pytest.approx(now.t_ref + 10.0)
    assert np.trace(later.covariance[0]) > np.trace(now.covariance[0])
    assert np.allclose(later.position[0], now.position[0] + 10.0 * now.velocity[0])


def test_process_noise_model():
    q = cv_process_noise(2.0, 0.1, 0.5)
    assert q[0, 0] == pytest.approx(0.1 * 8 / 3 + 1.0) and q[0, 3] == pytest.approx(0.2)
    assert q[3, 3] == pytest.approx(0.2)


@pytest.mark.parametrize("field,value", [("gate_probability", 1.5), ("confirm_m", 0),
                                         ("process_noise", -1.0), ("default_kind", 9),
                                         ("noise_by_kind", ((7, 1.0, 0.0),))])
def test_config_errors_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        TrackManagerConfig(**{field: value})


def test_confirmation_needs_m_of_n():
    tm = TrackManager(TrackManagerConfig(confirm_m=3, confirm_n=5))
    for k in range(2):
        tm.process(_manual_ping(float(k + 1), [[60.0, 10.0, 50.0]], ping_id=k))
    assert tm.tracks(confirmed_only=True).n == 0 and tm.tracks().n == 1
    tm.process(_manual_ping(3.0, [[60.0, 10.0, 50.0]], ping_id=3))
    assert tm.tracks(confirmed_only=True).n == 1


def test_static_track_stays_consistent_while_coasting():
    """A static obstacle does not move, so its default process noise is 0 and the 6-dof NEES of
    a coasting track keeps its value (with q_a = 1e-8 the mean fell from 6.0 to 3.1 after 120 s:
    too conservative, the static-benchmark NEES-band miss)."""
    from scipy.stats import chi2
    from auv_obstacle_sim.core.estimator import KIND_STATIC_KNOWN, KIND_STATIC_UNCERTAIN

    p0 = np.array([60.0, 10.0, 50.0])
    truth = _truth(p0)
    for kind in (KIND_STATIC_KNOWN, KIND_STATIC_UNCERTAIN):
        nees_last, nees_coast = [], []
        for run in range(40):
            rng = np.random.default_rng(run)
            tm = TrackManager(TrackManagerConfig(default_kind=kind))
            for k in range(30):  # the vehicle passes by at 3 m/s, then the track coasts
                tm.process(ALL_ROUND.ping(float(k), Pose([3.0 * k, 0.0, 50.0]), truth, rng, k))
            for t, acc in ((tm.last_stamp, nees_last), (tm.last_stamp + 120.0, nees_coast)):
                tr = tm.tracks(confirmed_only=True, t=t)
                assert tr.n == 1
                e = np.concatenate([tr.position[0] - p0, tr.velocity[0]])
                acc.append(float(e @ np.linalg.solve(tr.covariance[0], e)))
        nees_last, nees_coast = np.array(nees_last), np.array(nees_coast)
        assert 4.5 < nees_last.mean() < 7.5
        assert nees_coast.mean() > 0.9 * nees_last.mean()
        in_band = (nees_coast >= chi2.ppf(0.025, 6)) & (nees_coast <= chi2.ppf(0.975, 6))
        assert in_band.mean() >= 0.85


def test_to_field_caps_the_sigma_growth_for_planning():
    """TrackArrays.to_field (the planner's field in the offline mission) uses the 60 s
    receding-horizon cap; from_tracks_kwargs (evaluation/NEES) stays uncapped."""
    import math as _m

    from auv_path_planner.core.obstacles import DEFAULT_TRACK_SIGMA_HORIZON, ObstacleField
    from auv_obstacle_sim.core.estimator import TrackArrays
    P = np.diag([4.0, 4.0, 4.0, 2.25, 2.25, 2.25])[None]
    z = np.zeros(1)
    tr = TrackArrays(0.0, np.array([1]), np.array([[0.0, 0.0, 30.0]]), np.zeros((1, 3)), P,
                     np.array([50.0]), z + 1.0, z + 1e-5, z + 0.09, np.zeros(1, np.int64), z, np.ones(1, np.int64),
                     np.zeros(1, np.int64), np.ones(1, bool))
    f = tr.to_field()
    assert f.sigma_horizon[0] == DEFAULT_TRACK_SIGMA_HORIZON == 60.0
    assert np.isclose(f.sigma(500.0)[0], f.sigma(60.0)[0])
    raw = ObstacleField.from_tracks(**tr.from_tracks_kwargs())
    assert raw.sigma(500.0)[0] > 5 * f.sigma(500.0)[0]
    assert _m.isinf(tr.to_field(sigma_horizon=_m.inf).sigma_horizon[0])


def test_expire_ages_tracks_without_pings_and_counts_missed_ping_ids():
    tm = _established()                      # pings 1..20 (ids 0..19), one confirmed track
    assert len(tm) == 1 and tm.stats.pings_missed == 0
    cfg = tm.config
    assert tm.expire(20.0 + 0.5 * cfg.max_coast_time) == 0 and len(tm) == 1   # coasting, kept
    grown = tm.tracks(t=20.0 + 0.5 * cfg.max_coast_time).covariance[0, 0, 0]
    assert grown > tm.tracks().covariance[0, 0, 0]                             # keep-out grows
    assert tm.expire(21.0 + cfg.max_coast_time) == 1 and len(tm) == 0
    assert tm.stats.tracks_deleted == 1
    assert tm.expire(float("nan")) == 0
    # ping ids: 19 was the last; 23 means 3 lost; a lower id (sonar restart) counts nothing
    tm.process(_manual_ping(200.0, [[60.0, 10.0, 50.0]], ping_id=23))
    assert tm.stats.pings_missed == 3 and tm.stats.pings_dropped == 0
    tm.process(_manual_ping(201.0, [[60.0, 10.0, 50.0]], ping_id=0))
    assert tm.stats.pings_missed == 3


def test_a_singular_pair_does_not_ungate_the_whole_ping(monkeypatch):
    """One track-contact covariance that cannot be solved keeps that pair out of the gate; the
    other pairs of the ping associate as usual (it put every contact out of every gate, and each
    started a new track beside its own)."""
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING))
    a, b = (60.0, 10.0, 50.0), (-40.0, 70.0, 50.0)
    for k in range(20):
        tm.process(_manual_ping(float(k + 1), [a, b], ping_id=k))
    ids = tm.tracks(confirmed_only=True).ids.tolist()
    assert len(ids) == 2
    solve, det = np.linalg.solve, np.linalg.det
    calls = []

    def flaky(m, v):                        # the batched solve of every pair meets a singular one
        calls.append(m.shape)
        if len(calls) == 1:
            raise np.linalg.LinAlgError("Singular matrix")
        return solve(m, v)

    def singular_first(m):                  # ... the pair (track 0, contact 0)
        d = det(m)
        if np.ndim(d) == 2:
            d[0, 0] = 0.0
        return d

    monkeypatch.setattr(np.linalg, "det", singular_first)
    monkeypatch.setattr(np.linalg, "solve", flaky)
    res = tm.process(_manual_ping(21.0, [a, b], ping_id=20))
    monkeypatch.undo()
    assert res.associated == 1 and res.created == 1     # pair (0, 0) out of the gate, (1, 1) in
    assert sorted(set(res.assignment.values()) & set(ids)) == [ids[1]]
