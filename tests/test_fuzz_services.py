"""Hypothesis fuzzing at the node boundaries (row F1..F4 of docs/reliability.md).

* F1 ``plan_route``: random request fields (NaN/inf/huge/negative budgets, unknown and huge ids,
  long id arrays, ragged override arrays, random solver strings, time limits, seeds) through the
  real service of an in-process ``route_planner``: every request gets an answer with a defined
  code and a message when it is not SUCCESS; the node never dies.
* F2 ``plan_path``: random start/goal/departure/expected time/seed through the real service.
* F3 ``sonar/contacts``: random SonarContacts (non-finite values, bad angles, random stamps and
  poses, up to 60 contacts) into the estimator's registered subscription callback: every message is
  processed or dropped and counted (processed + dropped grows by exactly one), never an exception.
* F4 ``obstacles/tracks``: random ObstacleTracks into the path planner's registered callback.
"""
from __future__ import annotations

import math
import os
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_bad_input_support import Harness, write_small_graph  # noqa: E402

from builtin_interfaces.msg import Time  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402

from auv_interfaces.msg import ObstacleTrack, ObstacleTracks, SonarContact, SonarContacts  # noqa: E402
from auv_interfaces.srv import PlanPath, PlanRoute  # noqa: E402

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck))

floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e-300, -1.0, 1e308, -1e308, 3.0, 100.0, 1000.0]))
uint32 = st.one_of(st.sampled_from([0, 1, 2, 3, 4, 5, 12, 23, 35, 15, 25, 34, 45]),
                   st.integers(0, 2 ** 32 - 1))
int64 = st.one_of(st.sampled_from([-1, 0, 1, -2]), st.integers(-2 ** 63, 2 ** 63 - 1))

ROUTE_CODES = {0, 1, 2, 3, 4, 5, 6, 7}
PATH_CODES = {0, 1, 2, 3}


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    from auv_obstacle_sim.obstacle_estimator_node import ObstacleEstimatorNode
    gfile = write_small_graph(tmp_path_factory.mktemp("fz"))
    with Harness() as h:
        h.add_planners(gfile, route={"population": 10, "iterations": 5, "time_limit": 0.5},
                       path={"population": 6, "iterations": 2, "keep": 1, "refine_iterations": 0,
                             "replan_checks": False})
        h.est = h.add(ObstacleEstimatorNode(context=h.ctx))
        yield h


@FUZZ
@given(start=uint32, target=uint32, budget=floats,
       excluded=st.lists(uint32, max_size=300),
       ov_ids=st.lists(uint32, max_size=20), ov_times=st.lists(floats, max_size=20),
       solver=st.one_of(st.sampled_from(["", "bbo", "exact", "auto", " bbo ", "BBO"]), st.text(max_size=20)),
       time_limit=st.one_of(floats.filter(lambda x: not (math.isfinite(x) and x > 2.0)),
                            st.floats(0.0, 1.0)),
       seed=int64)
def test_fuzz_plan_route(ros, start, target, budget, excluded, ov_ids, ov_times, solver, time_limit, seed):
    req = PlanRoute.Request(start_id=start, target_id=target, available_time=budget,
                            excluded_edge_ids=excluded, override_edge_ids=ov_ids,
                            override_edge_times=ov_times, solver=solver, time_limit=time_limit,
                            seed=seed)
    resp = ros.call(ros.route_cli, req, timeout=60.0)
    assert resp.error_code in ROUTE_CODES
    assert resp.error_code != PlanRoute.Response.INTERNAL_ERROR, resp.error_msg
    if resp.error_code == 0:
        assert resp.route.valid and resp.route.route_time <= budget + 1e-6
        assert resp.route.node_ids[0] == start and resp.route.node_ids[-1] == target
    else:
        assert resp.error_msg and not resp.route.valid


coord = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                  st.floats(-2000.0, 2000.0), st.sampled_from([0.0, 10.0, 50.0, 100.0, 1e9, -1e9]))


@FUZZ
@given(s=st.tuples(coord, coord, coord), g=st.tuples(coord, coord, coord),
       dep_sec=st.one_of(st.just(0), st.integers(0, 2 ** 31 - 1)), dep_ns=st.integers(0, 999_999_999),
       expected=floats, edge=uint32, seed=int64)
def test_fuzz_plan_path(ros, s, g, dep_sec, dep_ns, expected, edge, seed):
    req = PlanPath.Request(start=Point(x=s[0], y=s[1], z=s[2]), goal=Point(x=g[0], y=g[1], z=g[2]),
                           departure_time=Time(sec=dep_sec, nanosec=dep_ns), expected_time=expected,
                           edge_id=edge, seed=seed)
    resp = ros.call(ros.path_cli, req, timeout=120.0)
    assert resp.error_code in PATH_CODES
    assert resp.error_code != PlanPath.Response.INTERNAL_ERROR, resp.error_msg
    if resp.error_code in (0, 2):
        assert len(resp.path.poses) >= 2 and math.isfinite(resp.flight_time)
    else:
        assert resp.error_msg and not resp.valid


contact = st.builds(SonarContact, range=floats, bearing=floats, elevation=floats, radius=floats,
                    range_sigma=floats, bearing_sigma=floats, elevation_sigma=floats,
                    radius_sigma=floats, intensity=floats)


@FUZZ
@given(sec=st.integers(0, 2 ** 31 - 1), ns=st.integers(0, 999_999_999), ping_id=uint32,
       pose=st.tuples(floats, floats, floats, floats, floats, floats, floats),
       max_range=floats, hfov=floats, vfov=floats,
       contacts=st.lists(contact, max_size=60), near_now=st.booleans())
def test_fuzz_sonar_contacts(ros, sec, ns, ping_id, pose, max_range, hfov, vfov, contacts, near_now):
    node = ros.est
    cb = [c for t, _, c in __import__("test_bad_input_support").registered_callbacks(node)["subscriptions"]
          if t.endswith("sonar/contacts")][0]
    m = SonarContacts(ping_id=ping_id, max_range=max_range, horizontal_fov=hfov, vertical_fov=vfov,
                      world_frame_id="map", contacts=contacts)
    if near_now:
        now = node.get_clock().now().nanoseconds
        sec, ns = divmod(now, 1_000_000_000)
    m.header.stamp = Time(sec=int(sec), nanosec=int(ns))
    p, q = m.sensor_pose.position, m.sensor_pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = pose
    s = node.manager.stats
    n0 = s.pings_processed + s.pings_dropped
    cb(m)
    assert node.callback_errors == 0
    assert s.pings_processed + s.pings_dropped == n0 + 1


track = st.builds(ObstacleTrack, track_id=uint32, kind=st.integers(0, 255), radius=floats,
                  radius_sigma=floats, process_noise=floats, position_diffusion=floats,
                  age=floats, confirmed=st.booleans(),
                  position=st.builds(Point, x=floats, y=floats, z=floats),
                  covariance=st.lists(floats, min_size=36, max_size=36))


@FUZZ
@given(tracks=st.lists(track, max_size=15), sec=st.integers(0, 2 ** 31 - 1))
def test_fuzz_obstacle_tracks(ros, tracks, sec):
    node = ros.path
    cb = [c for t, _, c in __import__("test_bad_input_support").registered_callbacks(node)["subscriptions"]
          if t.endswith("obstacles/tracks")][0]
    m = ObstacleTracks(tracks=tracks)
    m.header.stamp = Time(sec=sec, nanosec=0)
    v0, d0 = node._tracks_version, node.tracks_dropped
    cb(serialize_message(m))             # taken raw: kept, decoded when the tracks are read
    node._decode_tracks()
    # used (its malformed tracks dropped and counted) or the whole message dropped and counted
    # (1 for a message that could not be read, its tracks for one on another clock)
    used, dropped = node._tracks_version - v0, node.tracks_dropped - d0
    assert (used == 1 and dropped >= 0) or (used == 0 and 1 <= dropped <= max(len(tracks), 1)), (used, dropped)
    assert len(node._field) <= len(tracks)
