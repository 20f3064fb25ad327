"""The path planner predicts each track with the estimator's own noise model
(ObstacleTrack.process_noise / position_diffusion); its parameters are only the fallback."""
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")
from auv_interfaces.msg import ObstacleTrack, ObstacleTracks  # noqa: E402
from geometry_msgs.msg import Point, Vector3  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from auv_path_planner.conversions import sec_to_time, track_noise, tracks_to_field  # noqa: E402
from auv_path_planner.core.obstacles import ObstacleField  # noqa: E402

COV = np.diag([4.0, 4.0, 1.0, 0.01, 0.01, 0.001])


def _track(i, kind=ObstacleTrack.KIND_MOVING, q=0.0, d=0.0, pos=(100.0, 0.0, 50.0)):
    t = ObstacleTrack(track_id=i, kind=kind, radius=40.0, radius_sigma=2.0, confirmed=True,
                      process_noise=q, position_diffusion=d)
    t.position = Point(x=pos[0], y=pos[1], z=pos[2])
    t.velocity = Vector3(x=0.5, y=-0.2, z=0.0)
    t.covariance = list(COV.reshape(-1))
    return t


def _msg(tracks, t=50.0):
    m = ObstacleTracks()
    m.header.stamp = sec_to_time(t)
    m.tracks = tracks
    return m


def test_message_roundtrip_uses_the_tracks_noise():
    msg = _msg([_track(1, q=2e-4, d=0.3), _track(2, kind=ObstacleTrack.KIND_STATIC_UNCERTAIN,
                                                 q=1e-6, d=0.01)])
    back = deserialize_message(serialize_message(msg), ObstacleTracks)
    assert back.tracks[0].process_noise == 2e-4 and back.tracks[0].position_diffusion == 0.3
    f, t_ref, dropped = tracks_to_field(back, process_noise=7.0, process_noise_static=7.0,
                                        diffusion=70.0, sigma_horizon=math.inf)  # uncapped growth
    assert dropped == 0 and t_ref == pytest.approx(50.0)
    ref = ObstacleField.from_tracks(
        50.0, [[100.0, 0.0, 50.0]] * 2, [[0.5, -0.2, 0.0]] * 2, np.array([COV, COV]),
        [40.0, 40.0], [2.0, 2.0], process_noise=[2e-4, 1e-6], diffusion=[0.3, 0.01])
    np.testing.assert_allclose(f.var_coeffs, ref.var_coeffs, rtol=1e-12)
    times = np.array([50.0, 150.0, 1050.0])
    np.testing.assert_allclose(f.predict(times)[1], ref.predict(times)[1], rtol=1e-12)


def test_parameters_are_only_the_fallback():
    # kind, (q, d) in the message, expected (q, d) with fallbacks q=1e-3, q_static=1e-6, d=0.5
    cases = [
        (ObstacleTrack.KIND_MOVING, (0.0, 0.0), (1e-3, 0.5)),            # not filled -> fallback
        (ObstacleTrack.KIND_MOVING, (math.nan, math.nan), (1e-3, 0.5)),  # unknown -> fallback
        (ObstacleTrack.KIND_MOVING, (math.nan, 0.2), (1e-3, 0.2)),       # one field unknown
        (ObstacleTrack.KIND_MOVING, (2e-5, 0.0), (2e-5, 0.0)),           # given: 0 diffusion kept
        (ObstacleTrack.KIND_DRIFTING, (1e-5, 0.09), (1e-5, 0.09)),
        (ObstacleTrack.KIND_STATIC_KNOWN, (0.0, 0.0), (1e-6, 0.0)),      # static fallback
        (ObstacleTrack.KIND_UNKNOWN, (0.0, math.nan), (1e-3, 0.5)),
    ]
    for kind, (q, d), want in cases:
        static = kind in (ObstacleTrack.KIND_STATIC_KNOWN, ObstacleTrack.KIND_STATIC_UNCERTAIN)
        assert track_noise(q, d, static, 1e-3, 1e-6, 0.5) == pytest.approx(want), (kind, q, d)
    msg = _msg([_track(i + 1, k, q, d) for i, (k, (q, d), _) in enumerate(cases)])
    f, _, dropped = tracks_to_field(msg, process_noise=1e-3, process_noise_static=1e-6,
                                    diffusion=0.5)
    assert dropped == 0
    lmax_pv = 0.0  # COV has no position-velocity correlation
    np.testing.assert_allclose(f.var_coeffs[:, 3], [w[0] / 3.0 for *_, w in cases])
    np.testing.assert_allclose(f.var_coeffs[:, 1], [lmax_pv + w[1] for *_, w in cases])


@pytest.mark.parametrize("q,d", [(-1e-4, 0.09), (1e-4, -0.1), (math.inf, 0.09), (1e-4, math.inf)])
def test_malformed_noise_fields_are_dropped(q, d):
    f, _, dropped = tracks_to_field(_msg([_track(1, q=q, d=d), _track(2, q=1e-4, d=0.09)]))
    assert dropped == 1 and list(f.ids) == [2]


def test_larger_diffusion_gives_a_larger_future_keepout():
    """Two tracks identical but for the estimator's position diffusion: same keep-out now, the
    one that diffuses more has the larger keep-out later (sigma^2 grows by d dt)."""
    msg = _msg([_track(1, q=1e-5, d=0.01), _track(2, q=1e-5, d=1.0)], t=50.0)
    f, _, _ = tracks_to_field(msg, diffusion=0.09, sigma_horizon=math.inf)   # uncapped growth
    _, ko = f.predict(np.array([50.0, 60.0, 350.0]))
    assert ko[0, 0] == pytest.approx(ko[0, 1])
    assert ko[1, 1] > ko[1, 0] and ko[2, 1] > ko[2, 0]
    assert ko[2, 1] - ko[2, 0] > ko[1, 1] - ko[1, 0]
    # magnitude: k_sigma 3 * (sqrt(var + 1.0*300) - sqrt(var + 0.01*300)) at dt = 300 s
    var = 4.0 + 0.01 * 300 ** 2 + 1e-5 * 300 ** 3 / 3
    want = 3.0 * (math.sqrt(var + 300.0) - math.sqrt(var + 3.0))
    assert ko[2, 1] - ko[2, 0] == pytest.approx(want, rel=1e-9)
