"""Pure decision functions (no rclpy)."""
import math

import numpy as np
import pytest

from auv_mission_manager.core import decisions as d


def test_should_replan_overrun_only():
    assert not d.should_replan(100.0, 100.0, 0.0)
    assert not d.should_replan(104.9, 100.0, 5.0)
    assert d.should_replan(105.1, 100.0, 5.0)
    assert not d.should_replan(90.0, 100.0, 0.0)          # underrun never replans
    assert d.should_replan(math.nan, 100.0, 5.0)          # unmeasured leg -> replan
    assert d.should_replan(100.0, math.inf, 5.0)
    assert d.should_replan(100.5, 100.0, -3.0)


def test_replan_tolerance():
    assert d.replan_tolerance(1000.0, 0.01, 5.0) == pytest.approx(10.0)
    assert d.replan_tolerance(100.0, 0.01, 5.0) == pytest.approx(5.0)
    assert d.replan_tolerance(-1.0, 0.01, 5.0) == pytest.approx(5.0)


def test_must_divert():
    assert not d.must_divert(1000.0, 800.0, 100.0)
    assert not d.must_divert(1000.0, 900.0, 100.0)        # exactly fits
    assert d.must_divert(1000.0, 900.1, 100.0)
    assert d.must_divert(1000.0, math.inf, 0.0)           # unreachable
    assert d.must_divert(math.nan, 10.0, 0.0)
    assert d.must_divert(1000.0, math.nan, 0.0)


def test_remaining_and_leg_time():
    assert d.update_remaining(10800.0, 5.0, 1005.0) == pytest.approx(9800.0)
    assert d.leg_actual_time(1532.7, 120.0) == pytest.approx(1652.7)


def test_edges_to_exclude_sorted_unique():
    assert d.edges_to_exclude([5, 3, 5], [9, 3]) == (3, 5, 9)
    assert d.edges_to_exclude([]) == ()


def test_route_fits_and_rest():
    assert d.route_fits(100.0, 100.0)
    assert not d.route_fits(100.1, 100.0)
    assert not d.route_fits(90.0, 100.0, margin=20.0)
    assert not d.route_fits(math.nan, 100.0)
    assert d.rest_of_route_time([10.0, 20.0, 30.0], 1) == pytest.approx(50.0)
    assert d.rest_of_route_time([10.0], 1) == 0.0


def test_fastest_route(graph):
    t, nodes, edges = d.fastest_route_nodes(graph, 1, 5, 1.0, excluded_edges=[15])
    assert t == pytest.approx(300.0) and nodes[0] == 1 and nodes[-1] == 5
    t, nodes, edges = d.fastest_route_nodes(graph, 1, 5, 1.0, excluded_edges=[15, 25])
    assert (t, nodes, edges) == (pytest.approx(300.0), [1, 2, 3, 5], [12, 23, 35])
    # with task durations (eq. 4) the direct edge wins
    t, nodes, _ = d.fastest_route_nodes(graph, 1, 5, 1.0, transit_only=False)
    assert nodes == [1, 5] and t == pytest.approx(300.0)
    # an override slows 2->5 down: 1-2-3-5 beats 1-2-5 without the direct edge
    t, nodes, _ = d.fastest_route_nodes(graph, 1, 5, 1.0, excluded_edges=[15], overrides={25: 500.0})
    assert nodes == [1, 2, 3, 5]
    assert d.fastest_route_nodes(graph, 5, 1, 1.0)[0] == math.inf
    assert d.fastest_route_nodes(graph, 1, 99, 1.0)[0] == math.inf
    assert d.fastest_route_nodes(graph, 3, 3, 1.0) == (0.0, [3], [])


def test_validate_route(graph):
    assert d.validate_route(graph, [1, 2, 5], [12, 25], 1, 5) is None
    assert "excluded" in d.validate_route(graph, [1, 2, 5], [12, 25], 1, 5, excluded_edges=[12])
    assert d.validate_route(graph, [2, 5], [25], 1, 5) is not None
    assert d.validate_route(graph, [1, 2, 5], [12], 1, 5) is not None
    assert d.validate_route(graph, [1, 2, 5], [12, 99], 1, 5) is not None
    assert d.validate_route(graph, [1, 2, 5], [12, 35], 1, 5) is not None   # wrong edge ends
    assert d.validate_route(graph, [1, 2, 1, 5], [12, 21, 15], 1, 5) is not None  # repeated node


def test_route_cost():
    assert d.route_cost(10000.0, 10000.0, []) == 0.0
    assert d.route_cost(9000.0, 10000.0, [2.0, 4.0]) == pytest.approx(0.1 + 0.375)
    assert math.isnan(d.route_cost(1.0, 0.0, []))


def test_simple_route_exclusions_block_every_edge_into_a_visited_waypoint(graph):
    # flown 1 -> 2 (e12); visited {1, 2}: edges into 1 (e21) and into 2 (e12) are excluded, the
    # blocked e35 too; edges leaving the current waypoint 2 (e23, e25) stay usable
    ex = d.simple_route_exclusions(graph, [1, 2], [12], [35])
    assert ex == (12, 21, 35)
    assert 23 not in ex and 25 not in ex
    # the reverse of every flown edge enters a visited waypoint, so it is always excluded
    ex = d.simple_route_exclusions(graph, [1, 2, 3], [12, 23], [])
    assert set(ex) == {12, 21, 23}
    assert d.simple_route_exclusions(graph, [], [], []) == ()
    # a route that respects the exclusions cannot revisit: 2 -> 1 -> 5 is rejected, 2 -> 5 is fine
    assert d.validate_route(graph, [2, 1, 5], [21, 15], 2, 5, d.simple_route_exclusions(graph, [1, 2], [12])) is not None
    assert d.validate_route(graph, [2, 5], [25], 2, 5, d.simple_route_exclusions(graph, [1, 2], [12])) is None


def test_arrival_time_is_the_odometry_stamp_within_the_leg_else_now():
    from auv_mission_manager.core.decisions import arrival_time
    assert arrival_time(105.0, 100.0, 112.0) == 105.0     # noticed 7 s late: the stamp counts
    assert arrival_time(100.0, 100.0, 112.0) == 100.0
    assert arrival_time(0.0, 100.0, 112.0) == 112.0       # no stamp (0) / before the departure
    assert arrival_time(115.0, 100.0, 112.0) == 112.0     # in the future
    assert arrival_time(float("nan"), 100.0, 112.0) == 112.0


def test_a_replan_belongs_to_the_leg_it_ends_on():
    start, goal = (0.0, 0.0, 50.0), (3000.0, 0.0, 50.0)
    assert d.replan_is_for_leg((3010.0, 5.0, 50.0), start, goal, 20.0)          # at the goal
    assert d.replan_is_for_leg((2800.0, -60.0, 50.0), start, goal, 20.0)        # held short of it
    assert not d.replan_is_for_leg((30.0, 0.0, 50.0), start, goal, 20.0)        # the previous leg's
    assert not d.replan_is_for_leg((2800.0, 0.0, 50.0), None, goal, 20.0)       # start unknown: near only


def test_path_start_is_the_vehicle_once_it_moved_off_the_waypoint():
    wp = (100.0, 0.0, 10.0)
    assert d.path_start(wp, None, 5.0) == wp                              # no odometry yet
    assert d.path_start(wp, (103.0, 0.0, 10.0), 5.0) == wp                # at the waypoint
    assert d.path_start(wp, (100.0, 250.0, 10.0), 5.0) == (100.0, 250.0, 10.0)   # after a retreat
    assert d.path_start(wp, (float("nan"), 0.0, 10.0), 5.0) == wp         # garbage odometry


def test_a_goal_is_refused_when_the_vehicle_is_far_from_its_start_waypoint(graph):
    wp1 = graph.positions[graph.node_index(1)]
    assert d.start_refusal(wp1 + [30.0, 40.0, 0.0], graph, 1, 100.0) is None          # 50 m: at the waypoint
    at5 = graph.positions[graph.node_index(5)]
    why = d.start_refusal(at5 + [3.0, 4.0, 0.0], graph, 1, 100.0)
    far = float(np.linalg.norm(at5 + [3.0, 4.0, 0.0] - wp1))
    assert f"{far:.0f} m from start waypoint 1" in why and "start_tolerance 100 m" in why
    assert why.endswith("the waypoint nearest to it is 5 (5 m)"), why
    assert d.start_refusal(at5, graph, 1, 0.0) is None                                  # 0: no check
    assert d.start_refusal(None, graph, 1, 100.0) is None                               # no odometry yet
    assert d.start_offset(wp1 + [30.0, 40.0, 0.0], graph, 1) == pytest.approx(50.0)     # the warning's figure
    assert d.start_offset(None, graph, 1) is None and d.start_offset([math.nan, 0.0, 0.0], graph, 1) is None
    assert d.start_refusal((math.nan, 0.0, 10.0), graph, 1, 100.0) is None


def test_the_speed_a_route_was_priced_at_and_a_path_stamped_at():
    """eq. 4 read backwards: leg time - the task's duration = length / v, the median over the legs
    (a leg whose time is not a transit, like an override shorter than the task, does not count);
    a path's stamps: the median over its moving segments (a hold does not move)."""
    from auv_route_planner.core.graph import WaypointGraph

    from auv_mission_manager.core.decisions import path_speed, route_speed, speed_disagreement
    from auv_mission_manager.core.state_machine import RouteInfo
    g = WaypointGraph.build([1, 2, 3], [(0, 0, 0), (300, 0, 0), (300, 400, 0)], [12, 23], [1, 2], [2, 3],
                            [1.0, 2.0], [50.0, 0.0], [True, True])
    r = RouteInfo(node_ids=(1, 2, 3), edge_ids=(12, 23), leg_times=(300 / 2.0 + 50.0, 400 / 2.0), route_time=400.0)
    assert route_speed(g, r) == pytest.approx(2.0)
    assert math.isnan(route_speed(g, RouteInfo((1, 2), (12,), (30.0,), 30.0)))      # 30 s < the 50 s task
    assert math.isnan(route_speed(g, RouteInfo((1, 9), (99,), (30.0,), 30.0)))      # not this graph's edge
    # a measured time the request gave (an override) is not eq. 4's
    r3 = RouteInfo(node_ids=(1, 2, 3), edge_ids=(12, 23), leg_times=(300 / 2.0 + 50.0, 400 / 9.0), route_time=400.0)
    assert route_speed(g, r3, overridden=[23]) == pytest.approx(2.0)
    # optional tasks: a leg that does not do its task is transit only
    r2 = RouteInfo((1, 2), (12,), (300 / 3.0,), 100.0, task_edge_ids=())
    assert route_speed(g, r2) == pytest.approx(3.0)
    pts = [(0, 0, 0), (30, 0, 0), (30, 0, 0), (30, 40, 0)]
    assert path_speed(pts, [10.0, 20.0, 80.0, 100.0]) == pytest.approx(2.5)   # 3, (hold), 2 m/s
    assert math.isnan(path_speed([(0, 0, 0)], [0.0])) and math.isnan(path_speed(pts[:3][1:], [1.0, 2.0]))
    assert speed_disagreement("plan_route", 3.05, 3.0) is None
    assert speed_disagreement("plan_route", math.nan, 3.0) is None
    text = speed_disagreement("plan_path", 2.0, 3.0)
    assert text.startswith("plan_path answers at 2.00 m/s but mission_manager's speed is 3.00 m/s") and "same speed" in text
