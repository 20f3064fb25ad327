"""State machine transitions (pure, scripted answers). Graph: conftest.small_graph, v = 1 m/s."""
import math
from dataclasses import replace

import numpy as np
import pytest

from auv_mission_manager.core import state_machine as sm
from auv_mission_manager.core.state_machine import (
    ERR_NO_COLLISION_FREE_PATH, AnnounceRoute, Cancel, BudgetChanged, Evade, FlyPath, Finish, GoalReceived, LegArrived, MidLegReplan, MissionConfig,
    MissionStateMachine, PathAnswer, PathInfo, PerformTask, RaiseReplanFlag, RequestPath, RequestRoute,
    RouteAnswer, RouteInfo, State, StopVehicle, TaskCompleted, Tick, VehicleStopped)

CFG = MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=1.0, divert_margin=30.0)


def route(graph, nodes, edges):
    k = [graph.edge_index(e) for e in edges]
    legs = tuple(float(graph.length[i] + graph.duration[i]) for i in k)
    return RouteInfo(tuple(nodes), tuple(edges), legs, float(sum(legs)),
                     priority=float(sum(graph.priority[i] for i in k)),
                     n_tasks=int(sum(bool(graph.has_task[i]) for i in k)))


def straight(cmd: RequestPath, flight=None):
    a, b = np.array(cmd.start), np.array(cmd.goal)
    length = float(np.linalg.norm(b - a))
    ft = length if flight is None else float(flight)
    return PathInfo(points=np.stack([a, b]), times=np.array([cmd.departure_time, cmd.departure_time + ft]),
                    flight_time=ft, length=length, cost=ft, cpu_time=0.01)


def one(cmds, kind):
    got = [c for c in cmds if isinstance(c, kind)]
    assert len(got) == 1, cmds
    return got[0]


def fly_leg(m, cmd_path, t_depart, flight):
    """Answer a path request, arrive after ``flight`` s, perform a task if asked.
    Returns (commands after the leg, time at the end of the leg)."""
    cmds = m.handle(PathAnswer(t_depart, cmd_path.request_id, 0, path=straight(cmd_path)))
    one(cmds, FlyPath)
    assert m.state == State.FOLLOWING
    t = t_depart + flight
    cmds = m.handle(LegArrived(t, flight_time=flight))
    task = [c for c in cmds if isinstance(c, PerformTask)]
    if task:
        t = task[0].until
        cmds = m.handle(TaskCompleted(t))
    return cmds, t


def test_nominal_mission_reaches_destination(graph):
    m = MissionStateMachine(graph, CFG)
    cmds = m.handle(GoalReceived(0.0, 1, 5, 400.0))
    req = one(cmds, RequestRoute)
    assert m.state == State.PLANNING_ROUTE
    # the only edge into the start (21) is excluded: a route may not come back to a visited waypoint
    assert (req.start_id, req.target_id, req.available_time, req.excluded_edge_ids) == (1, 5, 400.0, (21,))
    r = route(graph, [1, 2, 3, 5], [12, 23, 35])
    cmds = m.handle(RouteAnswer(0.0, req.request_id, 0, route=r, cpu_time=0.2))
    p = one(cmds, RequestPath)
    assert m.state == State.PLANNING_PATH
    assert (p.edge_id, p.start_id, p.end_id, p.expected_time) == (12, 1, 2, 110.0)
    t = 0.0
    for _ in range(3):
        cmds, t = fly_leg(m, p, t, m.graph.length[m.graph.edge_index(p.edge_id)])
        if m.state == State.DONE:
            break
        p = one(cmds, RequestPath)
    assert m.state == State.DONE
    fin = one(cmds, Finish)
    assert fin.success
    res = m.result()
    assert res.final_route == (1, 2, 3, 5)
    assert res.tasks_done == (12, 35)
    assert res.priority_collected == pytest.approx(8.0)
    assert res.remaining_time == pytest.approx(400.0 - 315.0)
    assert res.replans == 0 and res.route_calls == 1 and res.path_calls == 3
    assert len(m.log.routes) == 1 and len(m.log.paths) == 3
    assert all(not row.replan_flag for row in m.log.paths)
    assert m.log.paths[-1].available_time == pytest.approx(85.0)


def test_a_task_the_route_leaves_out_is_flown_past_and_its_leg_expected_without_it(graph):
    """Optional tasks: the planner's route does the task of 35 but not of 12 (Route.tasks); the
    vehicle flies 12 without stopping, the leg is expected at its 100 s transit (no overrun, no
    replan), and the route requests ask for optional-task routes (``optional_tasks``)."""
    m = MissionStateMachine(graph, replace(CFG, optional_tasks=True))
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    assert req.optional_tasks is True
    r = replace(route(graph, [1, 2, 3, 5], [12, 23, 35]), leg_times=(100.0, 100.0, 105.0),
                route_time=305.0, priority=3.0, n_tasks=1, task_edge_ids=(35,))
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=r)), RequestPath)
    assert p.expected_time == pytest.approx(100.0)
    cmds = m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    one(cmds, FlyPath)
    cmds = m.handle(LegArrived(100.0, flight_time=100.0))
    assert not [c for c in cmds if isinstance(c, (PerformTask, RaiseReplanFlag, RequestRoute))]
    p = one(cmds, RequestPath)
    for _ in range(2):
        cmds, t = fly_leg(m, p, m.now, 100.0)
        if m.state == State.DONE:
            break
        p = one(cmds, RequestPath)
    assert m.state == State.DONE and m.replans == 0
    res = m.result()
    assert res.tasks_done == (35,) and res.priority_collected == pytest.approx(3.0)
    assert res.remaining_time == pytest.approx(400.0 - 305.0)
    # the default is the paper's model: every edge flown has its task done
    m = MissionStateMachine(graph, CFG)
    assert one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute).optional_tasks is False


def start_mission(graph, budget=400.0, cfg=CFG):
    m = MissionStateMachine(graph, cfg)
    req = one(m.handle(GoalReceived(0.0, 1, 5, budget)), RequestRoute)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 2, 3, 5], [12, 23, 35]))),
            RequestPath)
    return m, p


def test_overrun_raises_flag_and_requests_route_from_current_waypoint(graph):
    m, p = start_mission(graph, budget=500.0)
    cmds, t = fly_leg(m, p, 0.0, 150.0)            # actual 150 + 10 task = 160 > 110 expected
    flag = one(cmds, RaiseReplanFlag)
    req = one(cmds, RequestRoute)
    assert cmds.index(flag) < cmds.index(req)
    assert (flag.at_node_id, flag.edge_id) == (2, 12)
    assert flag.flight_time == pytest.approx(160.0) and flag.expected_time == pytest.approx(110.0)
    assert m.state == State.REPLANNING
    assert req.start_id == 2 and req.target_id == 5
    # the detour reserve follows the measured overrun ratio (prior fraction 0): 50 s over 110 s
    frac = 50.0 / (CFG.reserve_prior_time + 110.0)
    assert req.available_time == pytest.approx((500.0 - 160.0) * (1.0 - frac))
    assert req.excluded_edge_ids == (12, 21)          # flown edge + every edge into a visited WP
    ov = dict(zip(req.override_edge_ids, req.override_edge_times))
    assert ov[12] == pytest.approx(160.0)           # measured flight + task duration
    assert ov[21] == pytest.approx(150.0)           # reverse corridor, no task
    assert m.log.paths[0].replan_flag and m.replans == 1
    # the new route is executed from waypoint 2
    cmds = m.handle(RouteAnswer(t, req.request_id, 0, route=route(graph, [2, 5], [25])))
    p2 = one(cmds, RequestPath)
    assert (p2.edge_id, p2.start_id, p2.departure_time) == (25, 2, t)
    cmds, t = fly_leg(m, p2, t, 200.0)
    assert m.state == State.DONE and one(cmds, Finish).success
    assert m.result().final_route == (1, 2, 5)


def test_divert_when_no_room_left(graph):
    m, p = start_mission(graph)
    cmds, t = fly_leg(m, p, 0.0, 180.0)            # actual 190 -> remaining 210 < 200 + 30
    one(cmds, RaiseReplanFlag)
    assert not [c for c in cmds if isinstance(c, RequestRoute)]     # no planner call: go directly
    p2 = one(cmds, RequestPath)
    assert p2.edge_id == 25
    assert m.diverting and m.log.routes[-1].source == "divert"
    assert one(cmds, AnnounceRoute).route.node_ids == (2, 5)     # the direct route is announced too
    cmds, t = fly_leg(m, p2, t, 200.0)
    # the 10 s task of leg 1-2 was skipped (10 + 200 onward + 30 margin > 220 s remaining)
    assert m.state == State.DONE and m.result().remaining_time == pytest.approx(20.0)
    assert m.result().tasks_done == ()


def test_budget_cut_midleg_fails_with_reason_not_overrun(graph):
    m, p = start_mission(graph)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    budget0 = m.log.meta["budget"]
    assert m.handle(BudgetChanged(50.0, budget=250.0)) == []
    # the saved log says so: the budget in force and the change (it kept the goal's budget only)
    assert m.log.meta["budget"] == 250.0 and m.log.meta["budget_changes"] == [[50.0, budget0, 250.0]]
    cmds = m.handle(LegArrived(100.0, flight_time=100.0))
    # remaining 150 s, fastest way 2 -> 5 is 200 s: the task is skipped, stated failure, vehicle stopped
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    assert m.state == State.FAILED
    one(cmds, StopVehicle)
    fin = one(cmds, Finish)
    assert not fin.success and "cannot reach" in fin.reason
    assert not [c for c in cmds if isinstance(c, (FlyPath, RequestPath))]


def test_budget_cut_midleg_direct_return(graph):
    # budget cut to 302 s during leg 1: at waypoint 2 (t = 100 s) 202 s remain; the task (10 s +
    # 200 s home + 30 s margin) is skipped; the rest of the route needs 205 s, the fastest way
    # home 200 s (+30 s margin > 202): go directly, no planner call
    m, p = start_mission(graph)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    m.handle(BudgetChanged(50.0, budget=302.0))
    cmds = m.handle(LegArrived(100.0, flight_time=100.0))
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    one(cmds, RaiseReplanFlag)
    assert not [c for c in cmds if isinstance(c, RequestRoute)]
    p2 = one(cmds, RequestPath)
    assert m.diverting and p2.start_id == 2
    t = 100.0
    while m.state == State.PLANNING_PATH:
        pr = one(cmds, RequestPath)
        cmds, t = fly_leg(m, pr, t, m.graph.length[m.graph.edge_index(pr.edge_id)])
    assert m.state == State.DONE and one(cmds, Finish).success
    assert m.result().remaining_time == pytest.approx(2.0)
    assert m.result().tasks_done == ()             # tasks skipped: no time for them
    # continuing is chosen when the rest still fits
    m2, p = start_mission(graph)
    m2.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    m2.handle(BudgetChanged(50.0, budget=360.0))
    one(m2.handle(LegArrived(100.0, flight_time=100.0)), PerformTask)
    cmds = m2.handle(TaskCompleted(110.0))
    assert one(cmds, RequestPath).edge_id == 23 and not m2.diverting


def test_route_over_remaining_is_never_executed(graph):
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    # the "planner" returns a route that takes 500 s: rejected, direct route instead
    long = route(graph, [1, 2, 3, 5], [12, 23, 35])
    long = RouteInfo(long.node_ids, long.edge_ids, (300.0, 100.0, 100.0), 500.0)
    cmds = m.handle(RouteAnswer(0.0, req.request_id, 0, route=long))
    # first: one retry (the planning reserve may have been too small), never execution
    req2 = one(cmds, RequestRoute)
    assert not [c for c in cmds if isinstance(c, (RequestPath, FlyPath))]
    assert m.log.routes[0].valid is False
    cmds = m.handle(RouteAnswer(0.0, req2.request_id, 0, route=long))
    p = one(cmds, RequestPath)
    assert m.diverting and m.log.routes[0].valid is False and "exceeds" in m.log.routes[0].reason
    assert m.route.route_time <= m.remaining
    assert p.edge_id in (15, 12)


@pytest.mark.parametrize("code", [sm.ERR_TIMEOUT, sm.ERR_NO_FEASIBLE_ROUTE, 7])
def test_route_errors_fall_back_to_direct_route(graph, code):
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    cmds = m.handle(RouteAnswer(1.0, req.request_id, code, message="boom"))
    one(cmds, RequestPath)
    assert m.diverting and m.log.routes[0].error_code == code


def _divert_at_3(graph):
    """Route 1-2-3-5, leg 2-3 overruns (150 s vs 100), the route planner answers "no feasible
    route": the direct way home from 3 is 3-5, an edge with a 5 s task. Returns (m, path
    request of 3-5, t)."""
    m, p = start_mission(graph)
    cmds, t = fly_leg(m, p, 0.0, 100.0)               # 1-2 + 10 s task: t = 110
    cmds, t = fly_leg(m, one(cmds, RequestPath), t, 150.0)
    req = one(cmds, RequestRoute)
    cmds = m.handle(RouteAnswer(t, req.request_id, sm.ERR_NO_FEASIBLE_ROUTE, message="no route fits"))
    p = one(cmds, RequestPath)
    assert m.diverting and p.edge_id == 35 and p.expected_time == pytest.approx(100.0)
    return m, p, t


def test_a_direct_route_home_does_the_tasks_that_still_fit(graph):
    m, p, t = _divert_at_3(graph)
    cmds, t = fly_leg(m, p, t, 100.0)                 # at 5 with 40 s left: the 5 s task fits
    assert m.state == State.DONE and one(cmds, Finish).success
    assert m.result().tasks_done == (12, 35)
    assert m.result().remaining_time == pytest.approx(35.0)
    # the leg's expected time counts the task done on it: no overrun of the direct leg
    assert m.log.paths[-1].actual_time == pytest.approx(105.0) and not m.log.paths[-1].replan_flag
    # ... and skips the ones that do not: 3 s left at the destination
    m, p, t = _divert_at_3(graph)
    m.handle(PathAnswer(t, p.request_id, 0, path=straight(p)))
    cmds = m.handle(LegArrived(t + 137.0, flight_time=137.0))
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    assert one(cmds, Finish).success and m.result().tasks_done == (12,)
    assert m.result().remaining_time == pytest.approx(3.0)


def test_invalid_goals_fail_with_reason(graph):
    m = MissionStateMachine(graph, CFG)
    assert "unknown start" in m.validate_goal(99, 5, 100.0)
    assert "unknown target" in m.validate_goal(1, 99, 100.0)
    assert "budget" in m.validate_goal(1, 5, math.nan)
    assert "budget" in m.validate_goal(1, 5, 0.0)
    assert "same" in m.validate_goal(1, 1, 10.0)
    assert m.validate_goal(1, 5, 10.0) is None
    cmds = m.handle(GoalReceived(0.0, 1, 5, -5.0))
    assert m.state == State.FAILED and not one(cmds, Finish).success
    cmds = m.handle(GoalReceived(0.0, 1, 5, 100.0))    # fastest 300 s > 100 s budget
    assert m.state == State.FAILED and "cannot reach" in one(cmds, Finish).reason


def test_cancel_aborts(graph):
    m, p = start_mission(graph)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    cmds = m.handle(Cancel(20.0))
    assert m.state == State.ABORTED
    one(cmds, StopVehicle)
    assert not one(cmds, Finish).success
    assert m.handle(LegArrived(100.0, 100.0)) == [] and m.dropped == 1


def test_stale_and_unexpected_answers_are_dropped(graph):
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    assert m.handle(RouteAnswer(0.0, req.request_id + 7, 0, route=route(graph, [1, 5], [15]))) == []
    assert m.handle(LegArrived(1.0)) == []
    assert m.handle(TaskCompleted(1.0)) == []
    assert m.handle(Tick(math.nan)) == []
    assert m.dropped == 4 and m.state == State.PLANNING_ROUTE


def test_blocked_edge_after_path_retries_replans_without_it(graph):
    m, p = start_mission(graph, cfg=MissionConfig(speed=1.0, path_retries=1, divert_margin=0.0))
    bad = PathInfo(np.zeros((2, 3)), np.zeros(2), 100.0, 100.0, violation=30.0, valid=False)
    cmds = m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
    p2 = one(cmds, RequestPath)
    assert p2.edge_id == 12 and p2.attempt == 1
    cmds = m.handle(PathAnswer(0.0, p2.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
    one(cmds, RaiseReplanFlag)
    req = one(cmds, RequestRoute)
    assert req.start_id == 1 and 12 in req.excluded_edge_ids
    assert m.state == State.REPLANNING


def test_tick_budget_exhausted_and_leg_timeout(graph):
    m, p = start_mission(graph)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    assert m.handle(Tick(50.0)) == []
    cmds = m.handle(Tick(401.0))
    assert m.state == State.FAILED and "budget exhausted" in one(cmds, Finish).reason
    m, p = start_mission(graph, budget=5000.0,
                         cfg=MissionConfig(speed=1.0, leg_timeout_factor=2.0, leg_timeout_abs=10.0))
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    cmds = m.handle(Tick(231.0))                    # > 2 * 110 + 10
    assert m.state == State.FAILED and "not done" in one(cmds, Finish).reason


def test_an_arrival_at_the_destination_after_the_budget_says_budget_exhausted(graph):
    """The arrival came before any tick past the budget: a stated failure in the words every end
    past the budget uses (a fault test of the node graph met "reached destination 40 0.7 s over
    the budget" where it looked for "budget exhausted")."""
    m = MissionStateMachine(graph, CFG)
    p = one(m.handle(GoalReceived(0.0, 1, 5, 320.0)), RequestPath)     # only the direct 1-5 fits
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    cmds = m.handle(LegArrived(325.0, flight_time=325.0))
    fin = one(cmds, Finish)
    assert m.state == State.FAILED and not fin.success
    assert fin.reason == "budget exhausted: reached destination 5 5.0 s over the budget"
    one(cmds, StopVehicle)


def test_midleg_replan_is_flown_and_logged(graph):
    m, p = start_mission(graph, budget=500.0)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    newp = straight(p, flight=80.0)
    cmds = m.handle(MidLegReplan(40.0, path=newp))
    fly = one(cmds, FlyPath)
    assert fly.midleg and fly.edge_id == 12
    assert m.log.paths[-1].midleg and m.log.paths[-1].planned_flight_time == pytest.approx(120.0)
    cmds = m.handle(LegArrived(125.0, flight_time=125.0))
    cmds = m.handle(TaskCompleted(135.0))
    one(cmds, RaiseReplanFlag)                      # 135 > 110 + 1


def test_detour_that_would_strand_the_vehicle_diverts(graph):
    m, p = start_mission(graph, budget=330.0)
    # planned path 1->2 of 300 s (huge detour): 330 - 310 = 20 s left, fastest onward 200 s
    cmds = m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p, flight=300.0)))
    p2 = one(cmds, RequestPath)
    assert m.diverting and p2.start_id == 1


def test_new_goal_after_terminal_resets(graph):
    m, p = start_mission(graph)
    m.handle(Cancel(1.0))
    one(m.handle(GoalReceived(5.0, 1, 5, 400.0)), RequestRoute)
    assert m.state == State.PLANNING_ROUTE and m.t0 == 5.0 and m.log.routes == []


def test_task_that_would_overrun_is_skipped_and_mission_ends_on_time(graph):
    # route 1-2-5: at waypoint 2 the task (10 s) still fits; at 5 (destination) no task edge.
    # Budget 315: route 1-2-3-5 needs 315 s; a 10 s slower flight of leg 3-5 leaves 0 s for its 5 s task
    m, p = start_mission(graph, budget=315.0, cfg=MissionConfig(speed=1.0, replan_abs_tol=20.0, divert_margin=0.0))
    cmds, t = fly_leg(m, p, 0.0, 100.0)               # 1-2 + task: t = 110
    p = one(cmds, RequestPath)
    cmds, t = fly_leg(m, p, t, 100.0)                 # 2-3: t = 210
    p = one(cmds, RequestPath)
    m.handle(PathAnswer(t, p.request_id, 0, path=straight(p)))
    cmds = m.handle(LegArrived(t + 103.0, flight_time=103.0))   # 313 s used, 2 s left < 5 s task
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    fin = one(cmds, Finish)
    assert fin.success and m.state == State.DONE
    assert m.result().tasks_done == (12,)
    assert m.result().remaining_time == pytest.approx(2.0)


def test_small_violation_is_flown_only_on_the_last_attempt(graph):
    m, p = start_mission(graph, cfg=MissionConfig(speed=1.0, path_retries=1, accept_violation=5.0))
    near = straight(p)
    near = PathInfo(near.points, near.times, near.flight_time, near.length, violation=2.0, valid=False)
    p2 = one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=near)), RequestPath)
    assert p2.attempt == 1                                  # first attempt: retry
    cmds = m.handle(PathAnswer(0.0, p2.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=near))
    assert one(cmds, FlyPath).edge_id == 12 and m.state == State.FOLLOWING
    assert m.log.paths[-1].valid is False                   # logged as not collision free


def test_planning_delays_are_reserved_in_route_requests(graph):
    m, p = start_mission(graph, budget=1000.0)
    # the path answer comes 7 s of mission time after the request (planning on the clock)
    cmds, t = fly_leg(m, p, 7.0, 200.0)                       # leg 1-2 overruns
    req = one(cmds, RequestRoute)
    assert m.path_delay == pytest.approx(7.0)
    # remaining 1000 - 217 = 783; reserve = 3 legs * 7 s path delay (+ 0 route delay)
    # + the measured overrun ratio (100 s over 110 s expected, prior fraction 0) x remaining
    frac = 100.0 / (CFG.reserve_prior_time + 110.0)
    assert req.available_time == pytest.approx(783.0 - 3 * 7.0 - frac * 783.0)


def test_reserve_fraction_shrinks_the_route_budget(graph):
    m = MissionStateMachine(graph, MissionConfig(speed=1.0, route_reserve=10.0, route_reserve_fraction=0.1))
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    assert req.available_time == pytest.approx(400.0 - 10.0 - 40.0)
    with pytest.raises(ValueError, match="route_reserve_fraction"):
        MissionConfig(route_reserve_fraction=0.9)


def test_escape_after_repeated_path_failures_else_stated_failure(graph):
    for viol, escapes in ((40.0, True), (80.0, False)):
        m, p = start_mission(graph, cfg=MissionConfig(speed=1.0, path_retries=0, max_path_failures=2,
                                                      accept_violation=5.0, escape_violation=60.0,
                                                      blocked_holds=0))
        bad = straight(p)
        bad = PathInfo(bad.points, bad.times, bad.flight_time, bad.length, violation=viol, valid=False)
        cmds = m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
        req = one(cmds, RequestRoute)                     # first failed leg: edge blocked, new route
        assert 12 in req.excluded_edge_ids
        p2 = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 5], [15]))), RequestPath)
        cmds = m.handle(PathAnswer(0.0, p2.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
        if escapes:
            assert one(cmds, FlyPath).edge_id == 15 and m.state == State.FOLLOWING
            assert any("escape" in line for line in m.trace)
        else:
            assert m.state == State.FAILED and "no usable path" in one(cmds, Finish).reason


def test_vehicle_stopped_short_requests_a_planned_path_from_its_position(graph):
    m, p = start_mission(graph)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    # not while planning: only a FOLLOWING leg can be recovered
    cmds = m.handle(VehicleStopped(50.0, position=(40.0, 0.0, 10.0)))
    rp = one(cmds, RequestPath)
    assert not [c for c in cmds if isinstance(c, FlyPath)]       # never an unchecked straight line
    assert m.state == State.PLANNING_PATH and m.recoveries == 1
    assert rp.start == (40.0, 0.0, 10.0) and rp.goal == (100.0, 0.0, 10.0) and rp.edge_id == 12
    assert rp.expected_time == pytest.approx(110.0 - 50.0)
    assert m.handle(VehicleStopped(51.0, position=(40.0, 0.0, 10.0))) == []   # dropped while planning
    fly = one(m.handle(PathAnswer(52.0, rp.request_id, 0, path=straight(rp))), FlyPath)
    assert fly.midleg and fly.edge_id == 12 and m.state == State.FOLLOWING
    assert m.log.paths[-1].midleg
    # the leg's flight time still runs from the original departure
    cmds = m.handle(LegArrived(112.0))
    task = one(cmds, PerformTask)
    cmds = m.handle(TaskCompleted(task.until))
    assert m.log.paths[0].flight_time == pytest.approx(112.0)
    assert any("stopped short" in line for line in m.trace)


def test_unusable_recovery_path_keeps_the_vehicle_holding(graph):
    m, p = start_mission(graph, cfg=MissionConfig(speed=1.0, path_retries=0, accept_violation=0.0))
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    rp = one(m.handle(VehicleStopped(50.0, position=(40.0, 0.0, 10.0))), RequestPath)
    bad = PathInfo(np.zeros((2, 3)), np.zeros(2), 60.0, 60.0, violation=30.0, valid=False)
    cmds = m.handle(PathAnswer(51.0, rp.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
    assert cmds == [] and m.state == State.FOLLOWING
    # the driver may report the stop again later
    one(m.handle(VehicleStopped(70.0, position=(40.0, 0.0, 10.0))), RequestPath)


def test_a_recovery_path_error_gets_its_table_2_b_row(graph):
    """An error answer to a path from the stop position (no path in it) is a Table 2 B row as a
    first plan's error is: mid-leg, not valid, the error in its note."""
    m, p = start_mission(graph, cfg=MissionConfig(speed=1.0, path_retries=0))
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    rows = len(m.log.paths)
    for code, why in ((sm.ERR_TIMEOUT, "plan_path timed out"), (1, "invalid request: start below the seabed")):
        rp = one(m.handle(VehicleStopped(50.0, position=(40.0, 0.0, 10.0))), RequestPath)
        assert m.handle(PathAnswer(51.0, rp.request_id, code, why)) == [] and m.state == State.FOLLOWING
        rows += 1
        row = m.log.paths[-1]
        assert len(m.log.paths) == rows and row.midleg and not row.valid and row.edge_id == 12
        assert row.note == f"error {code}: {why}"


def _blocked(cmd: RequestPath, short: float = 30.0) -> PathInfo:
    """A stand-off answer: a collision-free path stopping ``short`` m before a blocked goal."""
    a, b = np.array(cmd.start), np.array(cmd.goal)
    end = b - short * (b - a) / np.linalg.norm(b - a)
    ft = float(np.linalg.norm(end - a))
    return PathInfo(points=np.stack([a, end]), times=np.array([cmd.departure_time, cmd.departure_time + ft]),
                    flight_time=ft, length=ft, goal_blocked=True)


def _last_leg_request(graph, cfg, budget=1000.0):
    """A mission of the route 1-2-3-5 flown to waypoint 3: the last leg's path request."""
    m, p = start_mission(graph, budget=budget, cfg=cfg)
    t = 0.0
    for _ in range(2):
        cmds, t = fly_leg(m, p, t, m.graph.length[m.graph.edge_index(p.edge_id)])
        p = one(cmds, RequestPath)
    assert p.end_id == 5
    return m, p, t


def test_paths_stand_off_a_blocked_goal_the_destination_too(graph):
    """``skip_blocked_goals``: every leg's path request asks to stand off a blocked goal;
    with ``stand_off_destination`` (on by default) the destination's too."""
    m, p = start_mission(graph, budget=1000.0)
    assert p.stand_off
    assert _last_leg_request(graph, CFG)[1].stand_off
    assert not _last_leg_request(graph, replace(CFG, stand_off_destination=False))[1].stand_off
    _, off = start_mission(graph, cfg=replace(CFG, skip_blocked_goals=False))
    assert not off.stand_off


def test_a_blocked_destination_is_stood_off_and_waited_for_then_flown_into_in_time(graph):
    """Regression (offline seed 23): a moving track over the destination at the arrival, every
    path into it cut the keep-out, and the least-violation path was flown in (36 steps inside).
    Now the first plan's stand-off is flown (nothing else ends the mission there); stopped
    farther out, the vehicle flies to the stand-off; there it holds and asks again. A destination
    that clears is reached; for one that does not the vehicle holds until one hold before only
    the straight way in and the margin are left, then asks for a path in without the stand-off
    and flies it (the least-violation path, as with the option off), with that time to spare."""
    cfg = replace(CFG, path_retries=0, blocked_hold_time=20.0, stand_off_destination=True)
    for clears in (True, False):
        m, p, t = _last_leg_request(graph, cfg)
        fly = one(m.handle(PathAnswer(t, p.request_id, 0, "goal covered by obstacle id 3", path=_blocked(p))), FlyPath)
        assert fly.end_id == 5 and not fly.midleg and m.state == State.FOLLOWING and m.blocked_edges == []
        goal, start = np.array(p.goal), np.array(p.start)
        u = (goal - start) / np.linalg.norm(goal - start)
        early = tuple(float(v) for v in goal - 60.0 * u)                   # stopped 60 m short
        rp = one(m.handle(VehicleStopped(t + 20.0, position=early)), RequestPath)
        assert rp.stand_off and rp.start == early
        on = one(m.handle(PathAnswer(t + 21.0, rp.request_id, 0, path=_blocked(rp))), FlyPath)  # 30 s on
        assert on.midleg and m.state == State.FOLLOWING
        stand = tuple(float(v) for v in goal - 30.0 * u)
        t += 55.0
        rp = one(m.handle(VehicleStopped(t, position=stand)), RequestPath)
        holds = []
        while True:
            cmds = m.handle(PathAnswer(t, rp.request_id, 0, path=_blocked(rp)))      # 0 s: it is there
            assert not [c for c in cmds if isinstance(c, (Finish, FlyPath))]
            if not [c for c in cmds if isinstance(c, PerformTask)]:
                rp = one(cmds, RequestPath)                        # no further hold: the way in
                break
            hold = one(cmds, PerformTask)
            holds.append(hold.duration)
            rp = one(m.handle(TaskCompleted(hold.until)), RequestPath)
            assert rp.start == stand
            t = hold.until
            if clears:
                break
        if clears:
            one(m.handle(PathAnswer(t, rp.request_id, 0, path=straight(rp))), FlyPath)
            cmds = m.handle(LegArrived(t + 30.0))
            task = [c for c in cmds if isinstance(c, PerformTask)]
            if task:
                cmds = m.handle(TaskCompleted(task[0].until))
            assert one(cmds, Finish).success and m.state == State.DONE and holds == [20.0]
        else:
            # held 20 s at a time, the last one what was left before the way in (30 s) + the 30 s
            # margin + one more hold (20 s)
            assert holds[:-1] == [20.0] * (len(holds) - 1) and 1.0 <= holds[-1] <= 20.0
            assert 30.0 + 30.0 <= m.remaining < 30.0 + 30.0 + 20.0 + 1.0
            assert m.state == State.PLANNING_PATH and "flying in" in " ".join(m.trace[-2:])
            assert not rp.stand_off and rp.start == stand            # the way in, no stand-off
            s = straight(rp)
            into = PathInfo(s.points, s.times, s.flight_time, s.length, violation=0.5, valid=False, goal_blocked=True)
            fly = one(m.handle(PathAnswer(t, rp.request_id, ERR_NO_COLLISION_FREE_PATH,
                                          "goal inside the keep-out of obstacle id 3", path=into)), FlyPath)
            assert fly.end_id == 5 and fly.midleg
            cmds = m.handle(LegArrived(t + 30.0))
            task = [c for c in cmds if isinstance(c, PerformTask)]
            if task:
                cmds = m.handle(TaskCompleted(task[0].until))
            assert one(cmds, Finish).success and m.state == State.DONE and m.remaining > 0.0


def test_first_plan_into_a_blocked_goal_reroutes(graph):
    """A leg's first path that stands off its blocked goal is not flown (the vehicle is still at
    the waypoint): the edge is blocked and a new route asked, as for no collision-free path."""
    m, p = start_mission(graph, cfg=replace(CFG, path_retries=0))
    cmds = m.handle(PathAnswer(0.0, p.request_id, 0, "goal covered by obstacle id 3", path=_blocked(p)))
    assert not [c for c in cmds if isinstance(c, FlyPath)]
    assert 12 in one(cmds, RequestRoute).excluded_edge_ids and m.blocked_edges == [12]


def test_goal_still_blocked_at_the_stand_off_skips_its_task(graph):
    """Mid-leg the path stood off the goal; the vehicle stopped there and its recovery plan finds
    the goal still blocked: the leg ends where the vehicle is, the edge flown, its task skipped
    (no priority), and the next leg is planned from there. With the option off the vehicle holds
    as for any unusable recovery path."""
    m, p = start_mission(graph, cfg=replace(CFG, path_retries=0, accept_violation=0.0, blocked_goal_wait=0.0))
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    rp = one(m.handle(VehicleStopped(70.0, position=(70.0, 0.0, 10.0))), RequestPath)
    assert rp.stand_off
    cmds = m.handle(PathAnswer(71.0, rp.request_id, 0, "goal covered by obstacle id 3", path=_blocked(rp)))
    nxt = one(cmds, RequestPath)
    assert (nxt.edge_id, nxt.start_id) == (23, 2) and m.state == State.PLANNING_PATH
    assert m.visited_edges == [12] and m.current == 2 and m.goal_skips == 1 and m.result().cut_short == (2,)
    # the status names the last waypoint reached, 1, flying to 3 (it named 2, never reached)
    assert (m.status().current_node_id, m.status().next_node_id) == (1, 3)
    assert m.tasks_done == [] and m.priority == 0.0
    assert m.log.paths[0].flight_time == pytest.approx(71.0) and m.log.paths[0].task_time == 0.0
    assert any("task skipped" in line and "obstacle id 3" in line for line in m.trace)
    m, p = start_mission(graph, cfg=replace(CFG, path_retries=0, accept_violation=0.0, skip_blocked_goals=False))
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    rp = one(m.handle(VehicleStopped(70.0, position=(70.0, 0.0, 10.0))), RequestPath)
    bad = replace(_blocked(rp), valid=False, violation=30.0)
    assert m.handle(PathAnswer(71.0, rp.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad)) == []
    assert m.goal_skips == 0 and m.state == State.FOLLOWING


def test_a_hold_after_a_skipped_goal_is_worded_where_the_leg_ended(graph):
    """The leg 1-2 ended at (70, 0) with goal 2 skipped; the next leg has no usable path: the
    blocked hold is logged short of waypoint 2, where the vehicle is (it said "at waypoint 2")."""
    m, p = start_mission(graph, cfg=replace(CFG, path_retries=0, accept_violation=0.0, blocked_goal_wait=0.0))
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    rp = one(m.handle(VehicleStopped(70.0, position=(70.0, 0.0, 10.0))), RequestPath)
    cmds = m.handle(PathAnswer(71.0, rp.request_id, 0, "goal covered by obstacle id 3", path=_blocked(rp)))
    bad = PathInfo(np.zeros((2, 3)), np.zeros(2), 60.0, 60.0, violation=30.0, valid=False)
    while not [c for c in cmds if isinstance(c, PerformTask)]:
        req = [c for c in cmds if isinstance(c, (RequestPath, RequestRoute))]
        assert req, cmds
        if isinstance(req[0], RequestRoute):        # every edge out of 2 blocked: no route
            cmds = m.handle(RouteAnswer(71.0, req[0].request_id, sm.ERR_NO_FEASIBLE_ROUTE, message="none"))
        else:
            cmds = m.handle(PathAnswer(71.0, req[0].request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
    holds = [line for line in m.trace if "hold 1/" in line]
    assert holds and "at (70.0, 0.0, 10.0) short of waypoint 2" in holds[0], holds


def test_hold_in_front_of_a_blocked_goal_then_ask_again(graph):
    """``blocked_goal_wait``: a goal still blocked at the stop is waited for, ``blocked_hold_time``
    at a time, asking again after each hold; a goal that clears meanwhile gets its task, one that
    stays blocked past the wait is skipped."""
    cfg = replace(CFG, path_retries=0, blocked_hold_time=20.0, blocked_goal_wait=40.0)
    for clears in (True, False):
        m, p = start_mission(graph, budget=1000.0, cfg=cfg)
        one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
        rp = one(m.handle(VehicleStopped(70.0, position=(70.0, 0.0, 10.0))), RequestPath)
        t = 71.0
        for _ in range(2):
            hold = one(m.handle(PathAnswer(t, rp.request_id, 0, path=_blocked(rp))), PerformTask)
            assert hold.duration == 20.0 and m.state == State.FOLLOWING
            rp = one(m.handle(TaskCompleted(hold.until)), RequestPath)
            assert rp.edge_id == 12 and rp.start == (70.0, 0.0, 10.0)       # again from the stop
            t = hold.until + 1.0
        if clears:
            one(m.handle(PathAnswer(t, rp.request_id, 0, path=straight(rp))), FlyPath)
            task = one(m.handle(LegArrived(t + 30.0)), PerformTask)
            m.handle(TaskCompleted(task.until))
            assert m.tasks_done == [12] and m.goal_skips == 0 and m.result().cut_short == ()
        else:
            # the leg took 113 s against 110 s expected: the replan flag, a new route from 2
            nxt = one(m.handle(PathAnswer(t, rp.request_id, 0, path=_blocked(rp))), RequestRoute)
            assert nxt.start_id == 2 and m.goal_skips == 1 and m.tasks_done == [] and m.current == 2
            assert m.log.paths[0].flight_time == pytest.approx(t)        # the holds are in the leg


def test_overrun_ratio_sets_the_detour_reserve(graph):
    cfg = MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=1.0, divert_margin=30.0,
                        route_reserve_fraction=0.04, reserve_prior_time=100.0)
    m, p = start_mission(graph, budget=1000.0, cfg=cfg)
    assert m.overrun_fraction() == pytest.approx(0.04)                 # the prior before any leg
    cmds, t = fly_leg(m, p, 0.0, 150.0)                                  # 160 s vs 110 s expected
    req = one(cmds, RequestRoute)
    frac = (100.0 * 0.04 + 50.0) / (100.0 + 110.0)
    assert m.overrun_fraction() == pytest.approx(frac)
    assert req.available_time == pytest.approx(840.0 * (1.0 - frac))
    # the way home is counted with the transit part only: 150 s flown for 100 s of transit
    assert m.transit_overrun_fraction() == pytest.approx((100.0 * 0.04 + 50.0) / (100.0 + 100.0))
    # on-time legs shrink it below the prior
    m2, p2 = start_mission(graph, budget=1000.0, cfg=cfg)
    fly_leg(m2, p2, 0.0, 100.0)                                          # 110 s as expected
    assert m2.overrun_fraction() == pytest.approx(4.0 / 210.0)


def test_reclaim_asks_the_route_planner_again_and_keeps_a_better_route(graph):
    cfg = MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=1.0, divert_margin=30.0,
                        route_reserve_fraction=0.1, reclaim_slack=20.0)
    for answer, keep in (([2, 5], [25]), True), (([2, 3, 4, 5], [23, 34, 45]), False):
        m, p = start_mission(graph, budget=1000.0, cfg=cfg)
        cmds, t = fly_leg(m, p, 0.0, 60.0)                               # 40 s faster than expected
        assert not [c for c in cmds if isinstance(c, RaiseReplanFlag)]
        req = one(cmds, RequestRoute)
        assert req.start_id == 2 and req.reason.startswith("reclaim") and m.replans == 0
        cmds = m.handle(RouteAnswer(t, req.request_id, 0, route=route(graph, *answer)))
        nxt = one(cmds, RequestPath)
        assert nxt.edge_id == 23
        assert m.route.node_ids == ((1, 2, 3, 5) if keep else (2, 3, 4, 5))
        # only an adopted route is announced (published on `route`, its legs populated)
        announced = [c for c in cmds if isinstance(c, AnnounceRoute)]
        m.handle(PathAnswer(t, nxt.request_id, 0, path=straight(nxt)))
        # the paper's PP flag of leg 1-2: 0, the route planner was called after it (used or not)
        assert m.log.pp_flags()[0] is False
        if keep:
            assert not announced
        else:
            assert len(announced) == 1 and announced[0].route is m.route and announced[0].route_id == 2
            assert cmds.index(announced[0]) < cmds.index(nxt)
    # without reclaim_slack the route is simply continued
    m, p = start_mission(graph, budget=1000.0, cfg=replace(cfg, reclaim_slack=0.0))
    cmds, _ = fly_leg(m, p, 0.0, 60.0)
    assert one(cmds, RequestPath).edge_id == 23


def _bad(p, viol=30.0):
    b = straight(p)
    return PathInfo(b.points, b.times, b.flight_time, b.length, violation=viol, valid=False)


def test_blocked_waypoint_holds_releases_the_edges_and_reroutes(graph):
    """No usable path out of a waypoint for max_path_failures legs: hold (a PerformTask without a
    task), release the edges blocked there, re-route from the waypoint; fail with the reason only
    when the holds are used up."""
    cfg = MissionConfig(speed=1.0, path_retries=0, max_path_failures=2, accept_violation=0.0,
                        escape_violation=0.0, divert_margin=0.0, blocked_holds=1, blocked_hold_time=50.0)
    m, p = start_mission(graph, budget=1000.0, cfg=cfg)
    req = one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p))), RequestRoute)
    assert 12 in req.excluded_edge_ids and m.blocked_edges == [12]
    p2 = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 5], [15]))), RequestPath)
    cmds = m.handle(PathAnswer(0.0, p2.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p2)))
    hold = one(cmds, PerformTask)
    assert hold.duration == pytest.approx(50.0) and hold.until == pytest.approx(50.0)
    assert m.state == State.FOLLOWING and m.blocked_edges == [] and m.waypoint_holds == 1
    assert not [c for c in cmds if isinstance(c, (Finish, FlyPath))]
    m.handle(LegArrived(10.0, flight_time=10.0))          # nothing to arrive at while holding
    assert m.dropped == 1 and m.state == State.FOLLOWING
    cmds = m.handle(TaskCompleted(50.0))
    req, flag = one(cmds, RequestRoute), one(cmds, RaiseReplanFlag)   # the re-route raises the flag too
    assert (flag.at_node_id, flag.remaining_time, m.replans) == (1, pytest.approx(950.0), 2)
    assert "no usable path out" in flag.reason
    assert req.start_id == 1 and 12 not in req.excluded_edge_ids and 15 not in req.excluded_edge_ids
    assert req.available_time <= 950.0 + 1e-9
    row = m.log.paths[-1]                                  # the hold's time is accounted
    assert (row.start, row.end, row.flight_time, row.task_time, row.actual_time) == (1, 1, 0.0, 50.0, 50.0)
    assert row.replan_flag
    p3 = one(m.handle(RouteAnswer(50.0, req.request_id, 0, route=route(graph, [1, 2, 3, 5], [12, 23, 35]))),
             RequestPath)
    assert p3.edge_id == 12 and p3.departure_time == pytest.approx(50.0)
    # blocked again: the one hold allowed is used up -> stated failure
    req = one(m.handle(PathAnswer(50.0, p3.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p3))), RequestRoute)
    p4 = one(m.handle(RouteAnswer(50.0, req.request_id, 0, route=route(graph, [1, 5], [15]))), RequestPath)
    cmds = m.handle(PathAnswer(50.0, p4.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p4)))
    assert m.state == State.FAILED and "no usable path" in one(cmds, Finish).reason


def test_blocked_hold_only_when_the_way_home_still_fits(graph):
    # fastest home 300 s + hold 50 s > 320 s remaining: no hold, the stated failure as before
    cfg = MissionConfig(speed=1.0, path_retries=0, max_path_failures=1, accept_violation=0.0,
                        escape_violation=0.0, divert_margin=0.0, blocked_holds=3, blocked_hold_time=50.0)
    m, p = start_mission(graph, budget=320.0, cfg=cfg)
    cmds = m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p)))
    assert m.state == State.FAILED and not [c for c in cmds if isinstance(c, PerformTask)]
    m, p = start_mission(graph, budget=400.0, cfg=cfg)
    one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p))), PerformTask)


def test_fill_asks_with_the_true_remaining_time_and_needs_more_priority(graph):
    cfg = MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=1.0, divert_margin=30.0,
                        route_reserve_fraction=0.1, fill_slack=50.0)
    rest_priority = 3.0                                     # e23 (no task) + e35 (rho 3)
    for answer, used in ((([2, 5], [25]), False), (([2, 3, 5], [23, 35]), False),
                         (([2, 3, 4, 5], [23, 34, 45]), True)):
        m, p = start_mission(graph, budget=1000.0, cfg=cfg)
        cmds, t = fly_leg(m, p, 0.0, 100.0)                 # on time: 110 s, 890 s left, rest 205 s
        req = one(cmds, RequestRoute)
        assert req.reason.startswith("fill") and req.start_id == 2 and m.replans == 0
        f = m.overrun_fraction()
        assert req.available_time == pytest.approx(890.0 - f * 205.0)   # not f x the whole remaining
        assert req.available_time > 890.0 - m.planning_reserve()
        r = route(graph, *answer)
        assert (r.priority > rest_priority) == used
        nxt = one(m.handle(RouteAnswer(t, req.request_id, 0, route=r)), RequestPath)
        assert nxt.edge_id == 23
        assert m.route.node_ids == (tuple(answer[0]) if used else (1, 2, 3, 5))
        assert m.fills == 1 and m.fills_used == int(used)
    # fill_slack = 0 (the default): the route is simply continued
    m, p = start_mission(graph, budget=1000.0, cfg=replace(cfg, fill_slack=0.0))
    cmds, _ = fly_leg(m, p, 0.0, 100.0)
    assert one(cmds, RequestPath).edge_id == 23


def test_an_arrival_noticed_late_starts_the_task_when_the_vehicle_was_there(graph):
    """The node feeds LegArrived at the odometry stamp (decisions.arrival_time): the flight is
    stamp - departure and the task starts at the stamp, not when the manager got to it; the
    machine's clock still never runs backwards."""
    m, p = start_mission(graph)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    k = graph.edge_index(12)
    flight, d = float(graph.length[k]), float(graph.duration[k])
    assert d > 0                                          # edge 12 has a task
    m.handle(Tick(flight + 7.0))                          # the manager is 7 s behind the vehicle
    task = one(m.handle(LegArrived(flight, flight_time=flight)), PerformTask)
    assert task.until == pytest.approx(flight + d)
    assert m.now == pytest.approx(flight + 7.0)
    m.handle(TaskCompleted(task.until))                   # 10 s task: the 7 s lag is inside it
    row = [r for r in m.log.paths if r.edge_id == 12][-1]
    assert row.flight_time == pytest.approx(flight) and row.task_time == pytest.approx(d)
    assert row.actual_time == pytest.approx(row.expected_time)
    assert not row.replan_flag                            # on time: before, 7 s late -> replan flag
    assert m.remaining == pytest.approx(400.0 - flight - d)


def test_evasion_is_flown_while_following_and_the_task_clock_keeps_running(graph):
    m, p = start_mission(graph)
    retreat = PathInfo(points=np.array([[100.0, 0.0, 10.0], [100.0, 100.0, 10.0]]), times=np.array([0.0, 100.0]),
                       flight_time=100.0, length=100.0)
    assert m.handle(Evade(1.0, path=retreat)) == [] and m.evasions == 0       # planning: dropped
    one(m.handle(PathAnswer(2.0, p.request_id, 0, path=straight(p))), FlyPath)
    task = one(m.handle(LegArrived(102.0, flight_time=100.0)), PerformTask)
    fly = one(m.handle(Evade(104.0, path=retreat, reason="track 7")), FlyPath)
    assert fly.midleg and fly.edge_id == 12 and fly.path is retreat and m.evasions == 1
    assert m.state == State.FOLLOWING and any("evasion 1 on edge 12 during the task: track 7" in t for t in m.trace)
    # the task ends when it was due; the leg is accounted as flown + task, and the next leg goes on
    cmds = m.handle(TaskCompleted(task.until))
    assert one(cmds, RequestPath).edge_id != 12
    assert m.log.paths[0].flight_time == pytest.approx(100.0)
    m.handle(Cancel(200.0))
    assert m.handle(Evade(201.0, path=retreat)) == [] and m.evasions == 1      # terminal: dropped


def retreat_at_destination(graph, budget, cfg=CFG):
    """Fly 1-2-3-5 on time; a 100 m hold-guard retreat during the task at destination 5 (speed
    1 m/s, so 100 s back). Returns (machine, the TaskCompleted answer, its time)."""
    m, p = start_mission(graph, budget=budget, cfg=cfg)
    cmds, t = fly_leg(m, p, 0.0, 100.0)                   # 1-2 (task 10 s)
    cmds, t = fly_leg(m, one(cmds, RequestPath), t, 100.0)  # 2-3
    p = one(cmds, RequestPath)
    one(m.handle(PathAnswer(t, p.request_id, 0, path=straight(p))), FlyPath)
    task = one(m.handle(LegArrived(t + 100.0, flight_time=100.0)), PerformTask)   # 3-5, task 5 s
    retreat = PathInfo(points=np.array([[300.0, 0.0, 10.0], [300.0, 100.0, 10.0]]), times=np.array([0.0, 33.0]),
                       flight_time=33.0, length=100.0)
    one(m.handle(Evade(t + 101.0, path=retreat, reason="track 7")), FlyPath)
    assert m.handle(Tick(t + 102.0)) == []                # a tick during the task: not the return's interval
    return m, m.handle(TaskCompleted(task.until)), task.until


def test_a_retreat_during_the_destination_task_is_flown_back(graph):
    """A hold-guard retreat during the task at the destination moved the vehicle 100 m off it, and
    the mission ended there saying "reached destination": the vehicle now flies back after the
    task (a recovery path from where the retreat ended), and the leg's flight includes it."""
    m, cmds, t = retreat_at_destination(graph, 800.0, replace(CFG, leg_timeout_abs=0.0))
    back = one(cmds, RequestPath)
    assert m.state == State.PLANNING_PATH and m._returning
    assert (back.start, back.goal, back.end_id) == ((300.0, 100.0, 10.0), m._pos(5), 5)
    assert any("flying back (about 100 s)" in x for x in m.trace)
    fly = one(m.handle(PathAnswer(t + 1.0, back.request_id, 0, path=straight(back, flight=250.0))), FlyPath)
    assert fly.midleg and fly.goal == m._pos(5) and m.state == State.FOLLOWING
    # the last leg left WP 3 at 200 s: its timeout (3 x 105 s expected) is past, not for the way back
    assert m.handle(Tick(200.0 + 3 * 105.0 + 1.0)) == [] and m._returning
    fin = one(m.handle(LegArrived(t + 251.0, flight_time=999.0)), Finish)
    assert fin.success and m.state == State.DONE and m.returns == 1
    assert m.remaining == pytest.approx(800.0 - 315.0 - 251.0)
    assert fin.reason == (f"reached destination 5 with {m.remaining:.1f} s remaining (flew back: a hold-guard "
                          f"retreat during the task there ended 100 m from it)")
    assert m.log.paths[-1].midleg                          # the row of the path back (a recovery path)
    last = [r for r in m.log.paths if r.edge_id == 35 and not r.midleg][-1]
    assert last.flight_time == pytest.approx(100.0 + 251.0) and last.task_time == pytest.approx(5.0)
    assert m.measured[35] == pytest.approx(100.0 + 5.0)   # the way back is not the edge's time


def test_a_retreat_during_the_destination_task_is_not_flown_back_without_the_time(graph):
    """The way back (100 s, the measured transit overrun 0) + divert_margin 30 s does not fit the
    85 s left: the mission ends where the retreat left the vehicle, and the result says so."""
    m, cmds, _ = retreat_at_destination(graph, 400.0)
    fin = one(cmds, Finish)
    assert fin.success and m.state == State.DONE and m.returns == 0
    assert fin.reason.endswith("(a hold-guard retreat during the task there ended 100 m from it; "
                               "no time to fly back: 100 s + 30 s margin > remaining 85 s)")
    assert m.result().success and m.result().reason == fin.reason


@pytest.mark.parametrize("answer, why", [
    ("none", "no usable path back (no collision-free path)"),          # after path_retries
    ("long", "the path back (160 s) + 30 s margin > remaining 184 s"),
    ("late", "the return ran out of time with 4.0 s left"),             # RETURN_FLOOR
    ("coarse", "the return ran out of time with 10.0 s left"),          # ticks 10 s apart
])
def test_a_return_to_the_destination_that_cannot_be_flown_ends_where_the_vehicle_is(graph, answer, why):
    """The return never ends in a failed or overrun mission: no usable path back, a path back
    that does not fit the time left with divert_margin, or the time running out on the way (less
    than RETURN_FLOOR, or than two tick intervals: the main job ticks every 10 s of mission time)
    end the mission where the vehicle is, stopped, with the reason."""
    m, cmds, t = retreat_at_destination(graph, 500.0)
    back = one(cmds, RequestPath)
    if answer == "none":
        for _ in range(CFG.path_retries):
            back = one(m.handle(PathAnswer(t, back.request_id, 2, "no collision-free path")), RequestPath)
        cmds = m.handle(PathAnswer(t, back.request_id, 2, "no collision-free path"))
    elif answer == "long":
        cmds = m.handle(PathAnswer(t + 1.0, back.request_id, 0, path=straight(back, flight=160.0)))
    else:
        one(m.handle(PathAnswer(t, back.request_id, 0, path=straight(back))), FlyPath)
        ticks = (494.0, 496.0) if answer == "late" else (480.0, 490.0)
        assert m.handle(Tick(ticks[0])) == []
        cmds = m.handle(Tick(ticks[1]))
    one(cmds, StopVehicle)
    fin = one(cmds, Finish)
    assert fin.success and m.state == State.DONE and m.returns == 0 and not m._returning
    assert fin.reason.endswith(f"ended 100 m from it; {why})")


def test_a_last_leg_path_longer_than_the_remaining_time_is_said_when_it_is_planned(graph):
    """The path of the leg into the destination came back longer than the time left (detours
    around crowded obstacles): the mission failed when the budget ran out on it, with nothing
    said before; the status message now says it when the path is flown."""
    m, p = start_mission(graph)
    cmds, t = fly_leg(m, p, 0.0, 100.0)                   # 1-2 (task 10 s)
    cmds, t = fly_leg(m, one(cmds, RequestPath), t, 100.0)  # 2-3: 190 s left
    p = one(cmds, RequestPath)
    one(m.handle(PathAnswer(t, p.request_id, 0, path=straight(p, flight=250.0))), FlyPath)
    assert m.message == ("flying edge 35 (3-5), planned 250.0 s, expected 105.0 s; it takes longer than the "
                         "remaining 190.0 s: the budget runs out on it unless a replan shortens it")


_CFG_PRIOR = MissionConfig(speed=1.0, replan_rel_tol=0.0, replan_abs_tol=1000.0, divert_margin=0.0,
                           route_reserve_fraction=0.02, reserve_prior_time=3600.0)


def test_a_task_is_skipped_when_the_way_home_scaled_by_the_measured_overrun_does_not_fit(graph):
    """The task-fit check at an arrival counts the way home as the other on-time checks do: its
    nominal time x (1 + the measured transit overrun, here the 2 % prior: 1.9 %). All legs on
    time, the budget cut by 150 s during leg 3-4: at WP 4 with 121 s left, the 20 s task + 100 s
    home nominal would fit, + 1.9 s not."""
    m = MissionStateMachine(graph, _CFG_PRIOR)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 581.0)), RequestRoute)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 2, 3, 4, 5], [12, 23, 34, 45]))),
            RequestPath)
    cmds, t = fly_leg(m, p, 0.0, 100.0)                       # 1-2 on time + 10 s task: t = 110
    p = one(cmds, RequestPath)
    cmds, t = fly_leg(m, p, t, 100.0)                         # 2-3 on time: t = 210
    p = one(cmds, RequestPath)
    assert m.transit_overrun_fraction() == pytest.approx(0.02 * 3600.0 / (3600.0 + 200.0))
    one(m.handle(PathAnswer(t, p.request_id, 0, path=straight(p))), FlyPath)
    m.handle(BudgetChanged(t + 50.0, budget=431.0))
    cmds = m.handle(LegArrived(t + 100.0, flight_time=100.0))   # at WP 4 with 121 s left
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    assert any("task on edge 34 (20.0 s) skipped: remaining 121.0 s" in line for line in m.trace)
    assert 34 not in m.result().tasks_done


def test_a_task_is_skipped_when_the_way_home_at_the_overrun_of_the_leg_just_flown_does_not_fit(graph):
    """The way home leaves from where the leg ended, among the obstacles that leg met: when that
    leg's transit overran by more than the mission's ratio, the task check counts the way home at
    the leg's ratio (offline seed 35 did a 124.5 s task at WP 21 after 9-21 flew 1.6x, then 21-40
    flew 1.4x and the budget ran out). Leg 1-2 flies 150 s instead of 100 (ratio 0.5): at WP 2 with
    250 s left, the 10 s task + 200 s home (x 1.019 at the mission's ratio) + 30 s margin would
    fit; at 1.5 x 200 s it does not. A leg on time leaves the check as it was."""
    m = MissionStateMachine(graph, replace(_CFG_PRIOR, divert_margin=30.0))
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 2, 3, 5], [12, 23, 35]))),
            RequestPath)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    cmds = m.handle(LegArrived(150.0, flight_time=150.0))
    assert not [c for c in cmds if isinstance(c, PerformTask)]
    assert any("task on edge 12 (10.0 s) skipped: remaining 250.0 s, fastest onward 300.0 s" in line
               for line in m.trace)
    m = MissionStateMachine(graph, replace(_CFG_PRIOR, divert_margin=30.0))
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=route(graph, [1, 2, 3, 5], [12, 23, 35]))),
            RequestPath)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    one(m.handle(LegArrived(100.0, flight_time=100.0)), PerformTask)     # 10 + 203.8 + 30 <= 300


def test_the_only_edge_home_in_time_is_waited_for_then_flown_not_blocked():
    """A path that cuts a keep-out on the only edge that gets the vehicle home in time: blocking
    the edge would be a sure failure (offline: "cannot reach destination 40 within the budget:
    fastest 942.8 s > remaining 884.4 s" right after 12-40's path came back with 17.5 m of
    violation). The vehicle holds while the hold still fits, then flies the least-violation path.
    Graph: 1 -> 5 directly 100 m, or 1 -> 2 -> 5 in 400 m; budget 240 s."""
    from auv_route_planner.core.graph import WaypointGraph
    g = WaypointGraph.build([1, 2, 5], [(0, 0, 10), (100, 100, 10), (100, 0, 10)], [15, 12, 25],
                            [1, 1, 2], [5, 2, 5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    m = MissionStateMachine(g, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 240.0)), RequestRoute)
    direct = RouteInfo((1, 5), (15,), (100.0,), 100.0)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=direct)), RequestPath)
    p = one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 20.0))), RequestPath)
    cmds = m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 20.0)))
    hold = one(cmds, PerformTask)                       # 100 + 60 hold + 30 margin <= 240: hold
    assert 15 not in m.blocked_edges and hold.duration == pytest.approx(CFG.blocked_hold_time)
    assert "edge 15 is the only way home in time" in m.trace[-1]
    req = one(m.handle(TaskCompleted(hold.until)), RequestRoute)
    p = one(m.handle(RouteAnswer(60.0, req.request_id, 0, route=direct)), RequestPath)
    p = one(m.handle(PathAnswer(60.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 20.0))), RequestPath)
    cmds = m.handle(PathAnswer(60.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 20.0)))
    fly = one(cmds, FlyPath)                            # 180 s left: no second hold; escape
    assert fly.edge_id == 15 and 15 not in m.blocked_edges and m.state == State.FOLLOWING
    assert any("escape: flying edge 15 with violation 20.0 m" in line for line in m.trace)
    # (an edge with another way home in time is still blocked:
    # test_blocked_edge_after_path_retries_replans_without_it)


def test_the_only_edge_home_is_waited_for_when_the_hold_fits_its_nominal_time():
    """ROS seed 9 (session 24): at WP 37 with 675 s left, the only way home in time (523.6 s) had
    its first leg's goal covered by an obstacle; the hold was refused because the way home scaled
    by the mission's measured overrun did not fit, and the mission failed there at once (a sure
    failure). A hold that fits the nominal way home is the only chance left, so it is taken.
    Same graph as above; the measured transit overrun is 60 %: 160 + 60 + 30 > 240 >= 100 + 60 + 30."""
    from auv_route_planner.core.graph import WaypointGraph
    g = WaypointGraph.build([1, 2, 5], [(0, 0, 10), (100, 100, 10), (100, 0, 10)], [15, 12, 25],
                            [1, 1, 2], [5, 2, 5], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    m = MissionStateMachine(g, CFG)
    m.transit_overrun_fraction = lambda: 0.6            # as measured over the legs so far
    req = one(m.handle(GoalReceived(0.0, 1, 5, 240.0)), RequestRoute)
    direct = RouteInfo((1, 5), (15,), (100.0,), 100.0)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=direct)), RequestPath)
    p = one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 80.0))), RequestPath)
    cmds = m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 80.0)))
    hold = one(cmds, PerformTask)
    assert m.state != State.FAILED and 15 not in m.blocked_edges and "only way home" in m.trace[-1]
    # a hold that would not fit even the nominal way home is not taken: the sure failure is stated
    m = MissionStateMachine(g, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 180.0)), RequestRoute)
    p = one(m.handle(RouteAnswer(0.0, req.request_id, 0, route=direct)), RequestPath)
    p = one(m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 80.0))), RequestPath)
    m.handle(PathAnswer(0.0, p.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=_bad(p, 80.0)))
    assert m.state == State.FAILED and "cannot reach destination 5" in m.reason, m.reason
    assert hold.duration == pytest.approx(CFG.blocked_hold_time)


def _detour(t: float, here, flight: float) -> PathInfo:
    """A replanned path of leg 1-2 from ``here`` to WP 2 taking ``flight`` s (a detour)."""
    pts = np.array([here, (100.0, 0.0, 10.0)], float)
    return PathInfo(points=pts, times=np.array([t, t + flight]), flight_time=flight,
                    length=float(np.linalg.norm(pts[1] - pts[0])))


@pytest.mark.parametrize("how", ["midleg", "recovery"])
def test_a_leg_whose_goal_no_longer_pays_ends_on_the_way_and_the_vehicle_goes_directly_home(graph, how):
    """``midleg_divert``: at t = 60 s of a 400 s mission, leg 1-2's new path (a mid-leg replan, or
    the path from where the vehicle stopped) needs 250 s more to WP 2; the 200 s home from there +
    30 s margin no longer fit the 340 s left, and straight home from the vehicle is far shorter
    than through WP 2: the leg ends there (task skipped, the edge visited but not measured), the
    vehicle stops, and the direct route home starts from where it is."""
    m, p = start_mission(graph, budget=400.0)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    here = (60.0, 80.0, 10.0)
    if how == "midleg":
        cmds = m.handle(MidLegReplan(60.0, path=_detour(60.0, here, 250.0)))
    else:
        rp = one(m.handle(VehicleStopped(60.0, position=here)), RequestPath)
        cmds = m.handle(PathAnswer(60.0, rp.request_id, 0, path=_detour(60.0, here, 250.0)))
    assert isinstance(cmds[0], StopVehicle) and not [c for c in cmds if isinstance(c, FlyPath)]
    nxt = one(cmds, RequestPath)
    assert nxt.start == here and nxt.start_id == 2 and m.diverting and m.midleg_diverts == 1
    assert nxt.expected_time == pytest.approx(math.dist(here, m._pos(nxt.end_id)))
    assert m.visited_edges == [12] and 12 not in m.measured and m.tasks_done == []
    assert m.log.paths[0].flight_time == pytest.approx(60.0) and m.log.routes[-1].source == "divert"
    assert any("on-time termination during leg 1-2" in line for line in m.trace)
    first = nxt.edge_id
    t = 60.0
    while m.state != State.DONE:
        leg = nxt.expected_time
        one(m.handle(PathAnswer(t, nxt.request_id, 0, path=straight(nxt))), FlyPath)
        cmds = m.handle(LegArrived(t + leg, flight_time=leg))
        assert not [c for c in cmds if isinstance(c, PerformTask) and c.edge_id in (12, 23, 25)]
        t += leg
        if m.state != State.DONE:
            nxt = one(cmds, RequestPath)
    assert m.success and m.remaining > 0 and m.visited_nodes[-1] == 5
    assert m.result().final_route[:2] == (1, 2) and m.result().cut_short == (2,)   # listed, not reached
    assert first not in m.measured           # flown from off its waypoint: not a measurement of it


def test_the_direct_leg_from_off_its_waypoint_does_no_task_and_is_recomputed_from_there(graph):
    """A divert during leg 2-3 (at (150, 80)): the direct route's first edge, 3-5, has a task, but
    the vehicle does not fly that edge, so it does no task at WP 5 and the edge is not measured.
    When that first leg has no usable path, the direct route is recomputed from where the
    vehicle is (now 3-4-5, its first leg from (150, 80)), not from WP 3 and not by plan_route."""
    for blocked in (False, True):
        m, p = start_mission(graph, budget=400.0, cfg=replace(CFG, path_retries=0))
        cmds, t = fly_leg(m, p, 0.0, 100.0)                       # 1-2 + its 10 s task: t = 110
        one(m.handle(PathAnswer(t, one(cmds, RequestPath).request_id, 0,
                                path=straight(one(cmds, RequestPath)))), FlyPath)
        here = (150.0, 80.0, 10.0)
        pts = np.array([here, (200.0, 0.0, 10.0)])
        cmds = m.handle(MidLegReplan(150.0, path=PathInfo(pts, np.array([150.0, 450.0]), 300.0, 94.3)))
        nxt = one(cmds, RequestPath)
        assert (nxt.edge_id, nxt.start) == (35, here) and m.midleg_diverts == 1
        if blocked:
            bad = PathInfo(np.zeros((2, 3)), np.zeros(2), 60.0, 60.0, violation=30.0, valid=False)
            cmds = m.handle(PathAnswer(150.0, nxt.request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
            assert not [c for c in cmds if isinstance(c, RequestRoute)]
            nxt = one(cmds, RequestPath)
            assert (nxt.edge_id, nxt.start) == (34, here)
            assert nxt.expected_time == pytest.approx(math.dist(here, (200.0, 100.0, 10.0)))
            continue
        one(m.handle(PathAnswer(150.0, nxt.request_id, 0, path=straight(nxt))), FlyPath)
        cmds = m.handle(LegArrived(150.0 + nxt.expected_time, flight_time=nxt.expected_time))
        assert not [c for c in cmds if isinstance(c, PerformTask)] and m.state == State.DONE
        assert m.tasks_done == [12] and 35 not in m.measured and m.success


def test_a_hold_before_the_direct_leg_from_off_its_waypoint_is_where_the_vehicle_is(graph):
    """After a divert during leg 2-3 at (150, 80), no usable path to the destination either way:
    the vehicle holds where it stopped, the log says so (it said "at waypoint 3", where the
    vehicle never was), and the path is asked again from there after the hold."""
    m, p = start_mission(graph, budget=400.0, cfg=replace(CFG, path_retries=0))
    cmds, t = fly_leg(m, p, 0.0, 100.0)
    one(m.handle(PathAnswer(t, one(cmds, RequestPath).request_id, 0, path=straight(one(cmds, RequestPath)))), FlyPath)
    here = (150.0, 80.0, 10.0)
    pts = np.array([here, (200.0, 0.0, 10.0)])
    cmds = m.handle(MidLegReplan(150.0, path=PathInfo(pts, np.array([150.0, 450.0]), 300.0, 94.3)))
    bad = PathInfo(np.zeros((2, 3)), np.zeros(2), 60.0, 60.0, violation=30.0, valid=False)
    while not [c for c in cmds if isinstance(c, PerformTask)]:
        cmds = m.handle(PathAnswer(150.0, one(cmds, RequestPath).request_id, sm.ERR_NO_COLLISION_FREE_PATH, path=bad))
    hold = one(cmds, PerformTask)
    assert any("hold 1/" in line and "at (150.0, 80.0, 10.0) off waypoint 3" in line for line in m.trace)
    nxt = one(m.handle(TaskCompleted(hold.until)), RequestPath)
    assert nxt.start == here and m.state == State.PLANNING_PATH


@pytest.mark.parametrize("budget, here, flight, cfg", [
    (400.0, (60.0, 80.0, 10.0), 250.0, replace(CFG, midleg_divert=False)),   # the option off
    (560.0, (60.0, 80.0, 10.0), 250.0, CFG),      # the way home from WP 2 (+ margin) still fits
    (335.0, (60.0, 0.0, 10.0), 50.0, CFG),        # it does not, but WP 2 is on the way: nothing to gain
])
def test_a_leg_goes_on_to_its_goal_when_the_way_home_from_it_fits_or_it_lies_on_the_way(graph, budget, here, flight, cfg):
    m, p = start_mission(graph, budget=budget, cfg=cfg)
    one(m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p))), FlyPath)
    fly = one(m.handle(MidLegReplan(60.0, path=_detour(60.0, here, flight))), FlyPath)
    assert fly.midleg and m.state == State.FOLLOWING and m.midleg_diverts == 0 and m.visited_edges == []


def test_the_leg_into_the_destination_is_never_cut_short(graph):
    """On the last leg the goal is the destination: a long detour there is flown (the mission ends
    there or with a stated failure), never turned into a divert."""
    m, p = start_mission(graph, budget=400.0)
    t = 0.0
    for _ in range(2):
        cmds, t = fly_leg(m, p, t, 100.0)
        p = one(cmds, RequestPath)
    assert p.end_id == 5
    one(m.handle(PathAnswer(t, p.request_id, 0, path=straight(p))), FlyPath)
    pts = np.array([(240.0, 60.0, 10.0), (300.0, 0.0, 10.0)])
    fly = one(m.handle(MidLegReplan(t + 20.0, path=PathInfo(pts, np.array([0.0, 175.0]), 175.0, 84.9))), FlyPath)
    assert fly.midleg and m.midleg_diverts == 0 and m.state == State.FOLLOWING


def test_a_route_planner_on_another_graph_is_named_as_the_likely_cause(graph):
    """route_planner and mission_manager on different graph files (a new user left graph_file
    out of one parameter file): the planner's 'excluded edge ... is not in the graph' and a route
    through edges this graph has not say what is probably wrong. The planner's own error (it does not
    know ids of this graph) at the first route call, nothing flown, fails the goal with it (it flew
    a direct route without tasks, said only in Table 2: an adoption trial); mid-mission, and for a
    route through unknown edges, the mission goes on (kept route or home directly)."""
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    fin = one(m.handle(RouteAnswer(0.0, req.request_id, 3, "excluded edge 21 is not in the graph")), Finish)
    assert "(route_planner on another graph_file than mission_manager?)" in m.log.routes[0].reason
    assert m.state == State.FAILED and not fin.success
    assert fin.reason == ("route call 1: route planner error 3: excluded edge 21 is not in the graph (route_planner "
                          "on another graph_file than mission_manager?); nothing flown")
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    alien = RouteInfo((1, 7, 5), (1001, 1002), (10.0, 10.0), 20.0, priority=5.0, n_tasks=1)
    m.handle(RouteAnswer(0.0, req.request_id, 0, route=alien))
    assert "route uses unknown edge 1001 (route_planner on another graph_file" in m.log.routes[0].reason
    assert m.diverting and m.log.routes[-1].source == "divert"     # a malformed answer: home directly
    # mid-mission (a route planner restarted on another graph): the mission goes on as before
    # (here the current route still fits: it is kept; else the vehicle goes home directly)
    m, p = start_mission(graph, budget=1000.0)
    cmds, t = fly_leg(m, p, 0.0, 300.0)                  # leg 1-2 overran: a new route is asked
    req = one(cmds, RequestRoute)
    cmds = m.handle(RouteAnswer(t, req.request_id, 3, "excluded edge 12 is not in the graph"))
    assert one(cmds, RequestPath).start_id == 2 and m.state != State.FAILED
    assert "kept the current route" in m.log.routes[-1].reason and "another graph_file" in m.log.routes[-1].reason


# ----------------------------------------------------------------- a reviewer's findings (session 30)
def test_a_late_answer_to_an_earlier_missions_request_is_stale_in_the_next_mission(graph):
    """Request ids started again at 1 with every goal, so a cancelled mission's late route answer
    was adopted by the next mission."""
    m = MissionStateMachine(graph, CFG)
    old = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    m.handle(Cancel(1.0))
    new = one(m.handle(GoalReceived(2.0, 1, 5, 1000.0)), RequestRoute)
    assert new.request_id != old.request_id
    assert m.handle(RouteAnswer(3.0, old.request_id, 0, route=route(graph, [1, 5], [15]))) == []
    assert m.dropped == 1 and m.route is None and m.state == State.PLANNING_ROUTE
    assert one(m.handle(RouteAnswer(4.0, new.request_id, 0, route=route(graph, [1, 2, 3, 5], [12, 23, 35]))),
               RequestPath)


def test_a_new_goal_starts_on_its_own_clock_even_behind_the_last_missions(graph):
    """A goal stamped before the previous mission's last event (the simulator restarted) took
    that event's time as its start, and its first seconds were not charged to the budget."""
    m, _ = start_mission(graph, budget=400.0)
    m.handle(Tick(350.0))
    m.handle(Cancel(350.0))
    one(m.handle(GoalReceived(10.0, 1, 5, 400.0)), RequestRoute)
    assert m.t0 == 10.0
    m.handle(Tick(200.0))
    assert m.elapsed == pytest.approx(190.0) and m.remaining == pytest.approx(210.0)


def test_an_arrival_without_a_flight_time_is_flown_up_to_its_stamp(graph):
    """LegArrived without flight_time, noticed late: the flight ran to the notice and the task from
    the stamp, so the leg's actual time exceeded the mission time."""
    m, p = start_mission(graph, budget=400.0)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    m.handle(Tick(120.0))
    task = one(m.handle(LegArrived(100.0)), PerformTask)
    m.handle(TaskCompleted(task.until))
    row = m.log.paths[-1]
    # flight to the stamp; the task from there to the machine's clock (120 s: it never runs back)
    assert row.flight_time == pytest.approx(100.0) and row.actual_time == pytest.approx(m.elapsed)


@pytest.mark.parametrize("event", [BudgetChanged(5.0, budget=None), VehicleStopped(5.0, position=None),
                                   VehicleStopped(5.0, position=(1.0, "x", 2.0))])
def test_a_malformed_event_is_dropped_not_an_internal_error(graph, event):
    m, p = start_mission(graph, budget=400.0)
    m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p)))
    assert m.handle(event) == [] and m.dropped == 1 and m.state == State.FOLLOWING


def test_a_goal_with_an_id_that_is_not_a_number_is_rejected_with_the_reason(graph):
    m = MissionStateMachine(graph, CFG)
    fin = one(m.handle(GoalReceived(0.0, None, 5, 400.0)), Finish)
    assert not fin.success and "start waypoint None is not an id" in fin.reason and m.state == State.FAILED


@pytest.mark.parametrize("change, text", [
    (dict(leg_times=(-100.0, 100.0, 105.0), route_time=105.0), "route leg time 1 is -100.0 s"),
    (dict(route_time=999.0), "route time 999.0 s is not the sum of its leg times"),
    (dict(leg_times=(110.0, math.nan, 105.0), route_time=math.nan), "route leg time 2 is nan s")])
def test_a_route_whose_leg_times_cannot_be_flown_on_is_rejected(graph, change, text):
    """The on-time check added the leg times: a negative one let a route over the remaining time
    pass, and a route_time other than their sum showed a used route longer than the time left."""
    m = MissionStateMachine(graph, CFG)
    req = one(m.handle(GoalReceived(0.0, 1, 5, 400.0)), RequestRoute)
    m.handle(RouteAnswer(0.0, req.request_id, 0, route=replace(route(graph, [1, 2, 3, 5], [12, 23, 35]), **change)))
    assert not m.log.routes[0].valid and text in m.log.routes[0].reason


def test_a_path_not_flown_for_lack_of_time_keeps_its_validity_and_says_why(graph):
    """The diverted leg's row was marked not collision free (valid False) for a collision-free path."""
    m, p = start_mission(graph, budget=340.0)
    cmds = m.handle(PathAnswer(0.0, p.request_id, 0, path=straight(p, flight=150.0)))
    row = m.log.paths[0]
    assert m.diverting and row.valid and row.violation == 0.0
    assert row.note.startswith("not flown: leg 1-2 would take 160.0 s"), row.note
    assert cmds


def test_a_destination_no_edge_leads_to_says_so_not_visited_edges():
    """A goal to a waypoint no edge leads to from the start: the failure says there is no way
    along the graph's edges (it blamed the visited/blocked edges, of which there were none)."""
    from auv_route_planner.core.graph import WaypointGraph
    g = WaypointGraph.build([1, 2, 5], [(0, 0, 10), (100, 100, 10), (100, 0, 10)], [21, 52],
                            [2, 5], [1, 2], [0.0, 0.0], [0.0, 0.0])
    m = MissionStateMachine(g, CFG)
    fin = one(m.handle(GoalReceived(0.0, 1, 5, 240.0)), Finish)
    assert not fin.success and fin.reason == "destination 5 unreachable from 1 (no way along the graph's edges)"
