"""The installed ``mission_goal`` client against the main job's node graph (six processes, own
ROS_DOMAIN_ID): a rejected goal, a short mission followed to its result, a mission cancelled by
Ctrl-C, and no server at all.
The client runs as a process; what it reports is checked against what crosses the graph."""
from __future__ import annotations

import select
import signal
import subprocess
import time

import pytest
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from nav_msgs.msg import Path

from auv_interfaces.msg import MissionStatus
from auv_mission_manager.bringup import (Bringup, executable_path, node_environment, wait_manager_sees,
                                         wait_sensing)
from auv_mission_manager.core.offline import DEFAULT_SCENARIO, load_mission_graph
from auv_mission_manager.mission_sim import default_graph_file, mission_node_specs
from auv_route_planner.core.planner import fastest_route

pytestmark = pytest.mark.system

LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLIENT = executable_path("auv_mission_manager", "mission_goal")


def _client(env, *args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(CLIENT), *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_mission_goal_without_a_server_says_so_with_exit_2(ros_domain):
    res = _client(node_environment(ros_domain), "--start", "1", "--target", "40", "--budget", "100",
                  "--server-timeout", "2", timeout=30.0)
    assert res.returncode == 2, res.stderr
    assert "no /execute_mission action server" in res.stderr and "Traceback" not in res.stderr
    # ROS arguments as ros2 run passes them: a namespace (another vehicle's graph), or a refusal
    res = _client(node_environment(ros_domain), "--start", "1", "--target", "40", "--budget", "100",
                  "--server-timeout", "1", "--ros-args", "-r", "__ns:=/auv9", timeout=30.0)
    assert res.returncode == 2 and "no /auv9/execute_mission action server" in res.stderr, res.stderr
    res = _client(node_environment(ros_domain), "--start", "1", "--ros-args", "--bogus", "--", "--target", "40",
                  "--budget", "100", timeout=30.0)
    assert res.returncode == 2 and "bad ROS arguments --ros-args --bogus" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr


def test_mission_goal_refuses_bad_arguments_before_ros():
    res = subprocess.run([str(CLIENT), "--start", "-1", "--target", "40", "--budget", "100"],
                         capture_output=True, text=True, timeout=30.0)
    assert res.returncode == 2 and "--start must be a waypoint id" in res.stderr
    res = subprocess.run([str(CLIENT), "--start", "1", "--target", "40", "--budget", "100", "--server-timeout", "0"],
                         capture_output=True, text=True, timeout=30.0)
    assert res.returncode == 2 and "--server-timeout must be > 0 s" in res.stderr


def test_progress_lines_are_throttled_and_none_while_idle(capsys, monkeypatch):
    """``progress_printer`` (mission_goal's and the main job's feedback callback): a line at most
    every period of wall time, none for IDLE feedback (no goal yet), none with period 0."""
    from types import SimpleNamespace

    from auv_mission_manager import mission_goal
    clock = [100.0]
    monkeypatch.setattr(mission_goal.time, "monotonic", lambda: clock[0])

    def fb(state):
        return SimpleNamespace(feedback=SimpleNamespace(status=MissionStatus(state_name=state, current_node_id=1,
                                                                             next_node_id=2, remaining_time=50.0)))
    cb = mission_goal.progress_printer(2.0, 90.0)
    for t, state in ((100.0, "IDLE"), (100.5, "FOLLOWING"), (101.0, "FOLLOWING"), (102.6, "REPLANNING")):
        clock[0] = t
        cb(fb(state))
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2 and "FOLLOWING" in lines[0] and "[  10.5 s]" in lines[0] and "REPLANNING" in lines[1]
    # the status message (what the manager waits for) follows a progress line when it is new
    said = []
    for t, msg in ((110.0, "plan_route timed out; retry 1 of 2"), (112.5, "plan_route timed out; retry 1 of 2"),
                   (115.0, "plan_route timed out; retry 2 of 2")):
        clock[0] = t
        f = fb("REPLANNING")
        f.feedback.status.message = msg
        cb(f)
        said.append(capsys.readouterr().out.splitlines())
    assert [len(s) for s in said] == [2, 1, 2] and said[0][1].strip() == "plan_route timed out; retry 1 of 2"
    assert said[2][1].strip().endswith("retry 2 of 2")
    silent = mission_goal.progress_printer(0.0, 90.0)
    silent(fb("FOLLOWING"))
    assert capsys.readouterr().out == ""


def test_a_progress_line_says_off_a_waypoint_for_a_route_from_where_a_leg_ended_short():
    """After a leg ended short of waypoint 38 the direct route 38-8-40 starts off 38: the line
    says so, not "at 14" (the last waypoint reached, which is not on the route)."""
    from auv_mission_manager import mission_goal
    on = MissionStatus(state_name="FOLLOWING", current_node_id=14, next_node_id=8, route=[14, 38, 8, 40])
    off = MissionStatus(state_name="FOLLOWING", current_node_id=14, next_node_id=8, route=[38, 8, 40])
    assert " at  14 ->   8 " in mission_goal.format_progress(on, 1.0)
    assert " off 38 ->   8 " in mission_goal.format_progress(off, 1.0)


def test_mission_goal_follows_a_mission_to_its_result_reports_a_rejection_and_cancels_on_ctrl_c(probe, ros_domain, log_dir):
    sc = DEFAULT_SCENARIO
    gfile = default_graph_file()
    graph = load_mission_graph(sc, gfile)
    start = graph.positions[graph.node_index(sc.start_id)]
    # a short mission: to the waypoint nearest to the start in time, with half again its time
    best = min((fastest_route(graph, sc.start_id, int(t), speed=sc.speed).time, int(t))
               for t in graph.node_ids if int(t) != sc.start_id)
    budget = round(1.5 * best[0] + 60.0, 1)
    specs = mission_node_specs(sc, gfile, log_dir / "report", 200.0, sc.seed, start)
    statuses = []
    probe.create_subscription(MissionStatus, "/mission/status", statuses.append, LATCHED)
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as b:
        b.wait_ready(probe, services=["/plan_route", "/plan_path"], topics=["/clock", "/odom"],
                     actions=["/execute_mission"], timeout=60.0)
        wait_manager_sees(probe, 20.0, b.check_alive)
        wait_sensing(probe, 30.0, b.check_alive)
        # the commands of this graph, to start it by hand (docs/integration.md 4.2)
        script = (log_dir / "start_nodes.sh").read_text().splitlines()
        started = [ln for ln in script if ln.endswith(" &")]
        assert [ln.split()[0].rsplit("/", 1)[-1] for ln in started] == [s.executable for s in specs]
        assert f"ROS_DOMAIN_ID:-{ros_domain}" in "\n".join(script)
        assert subprocess.run(["bash", "-n", str(log_dir / "start_nodes.sh")]).returncode == 0
        # an unknown waypoint: the manager rejects the goal, the client says so (exit 2)
        res = _client(b.env, "--start", str(sc.start_id), "--target", "99999", "--budget", "1000")
        assert res.returncode == 2, res.stdout + res.stderr
        assert "rejected by mission_manager: unknown target waypoint 99999" in res.stderr
        # the short mission, followed to its result
        res = _client(b.env, "--start", str(sc.start_id), "--target", str(best[1]), "--budget", str(budget),
                      "--progress", "0.2")
        b.check_alive()
        assert res.returncode in (0, 1), res.stdout + res.stderr
        result = [ln for ln in res.stdout.splitlines() if ln.startswith("result: success ")]
        assert len(result) == 1, res.stdout
        assert result[0].startswith("result: success True") == (res.returncode == 0)
        assert any("remaining" in ln and "route calls" in ln for ln in res.stdout.splitlines())
        # the same end on the graph: the manager's last status is a final state
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not (statuses and statuses[-1].state_name in ("DONE", "FAILED")):
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert statuses and statuses[-1].state_name == ("DONE" if res.returncode == 0 else "FAILED")
        # Ctrl-C on a running mission: the client cancels the goal first, then exits 130
        proc = subprocess.Popen([str(CLIENT), "--start", str(best[1]), "--target", str(sc.target_id),
                                 "--budget", str(sc.budget), "--progress", "0.1"], env=b.env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert select.select([proc.stdout], [], [], 30.0)[0], "no progress line within 30 s"
            first = proc.stdout.readline()              # a progress line: the goal is running
            assert "remaining" in first, first + proc.stderr.read()
            proc.send_signal(signal.SIGINT)
            rc = proc.wait(timeout=30.0)
            err = proc.stderr.read()
            assert rc == 130, (rc, proc.stdout.read(), err)
            # it says so: the cancel and its answer (it printed nothing before)
            assert "Ctrl-C: cancelling the goal" in err and "cancel accepted" in err, err
        finally:
            proc.kill()
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and statuses[-1].state_name != "ABORTED":
            rclpy.spin_once(probe, timeout_sec=0.1)
        assert statuses[-1].state_name == "ABORTED"
        # SIGTERM to the manager mid-mission (systemd / docker stop): it tells the vehicle to stop
        # and ends the goal with the reason before it exits 0 (before, the vehicle flew on and
        # the client heard only that the server was gone)
        paths = []
        probe.create_subscription(Path, "/local_path", paths.append, LATCHED)
        proc = subprocess.Popen([str(CLIENT), "--start", str(best[1]), "--target", str(sc.target_id),
                                 "--budget", str(sc.budget), "--progress", "0.1"], env=b.env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and not (statuses[-1].state_name == "FOLLOWING" and paths
                                                       and len(paths[-1].poses) > 1):
                rclpy.spin_once(probe, timeout_sec=0.1)
            assert statuses[-1].state_name == "FOLLOWING" and len(paths[-1].poses) > 1
            n_paths = len(paths)
            assert b.kill("mission_manager", sig=signal.SIGTERM, timeout=20.0) == 0
            out, err = proc.communicate(timeout=30.0)
            assert proc.returncode == 1, (proc.returncode, out, err)
            assert "result: success False: aborted: mission_manager stopped by SIGTERM" in out, out + err
        finally:
            proc.kill()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and (len(paths) == n_paths or len(paths[-1].poses) > 0):
            rclpy.spin_once(probe, timeout_sec=0.1)
        # the hold path, then the mission's end: no path (hold where you are)
        assert len(paths) > n_paths and len(paths[-1].poses) == 0, [len(p.poses) for p in paths[n_paths:]]
        assert statuses[-1].state_name == "ABORTED"
        log = (log_dir / "mission_manager.log").read_text()
        assert "mission_manager stopped by SIGTERM mid-mission in state FOLLOWING" in log and "Traceback" not in log


@pytest.mark.filterwarnings("ignore:failed to send response")     # the client is gone by then, as intended
def test_a_goal_left_unanswered_is_cancelled_by_its_id_in_case_it_is_accepted_late(probe, ros_domain):
    """An execute_mission server that is discovered but answers nothing (a stalled manager; here an
    action server of the test's whose node is not spun until the client has given up): the client
    exits 2 after --server-timeout and sends a cancel for its goal's id, so that the goal, accepted
    once the server runs again, is cancelled rather than flown with nobody following it."""
    from rclpy.action import ActionServer, CancelResponse, GoalResponse

    from auv_interfaces.action import ExecuteMission

    node = rclpy.create_node("stalled_execute_mission_server")
    goals, cancels = [], []

    def accepted(handle):                               # kept, not executed: the goal stays active
        goals.append(bytes(handle.goal_id.uuid))

    def cancel(handle):
        cancels.append(bytes(handle.goal_id.uuid))
        return CancelResponse.ACCEPT

    server = ActionServer(node, ExecuteMission, "execute_mission", execute_callback=lambda h: None,
                          goal_callback=lambda goal: GoalResponse.ACCEPT, handle_accepted_callback=accepted,
                          cancel_callback=cancel)
    try:
        env = node_environment(ros_domain)
        res = _client(env, "--start", "1", "--target", "40", "--budget", "1000", "--server-timeout", "3")
        assert res.returncode == 2, res.stdout + res.stderr
        assert "the goal was not answered within 3 s" in res.stderr and "a cancel is sent for it" in res.stderr
        deadline = time.monotonic() + 10.0                  # the server runs again
        while time.monotonic() < deadline and not cancels:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert len(goals) == 1 and cancels == goals          # the late goal, accepted, then cancelled
    finally:
        server.destroy()
        node.destroy_node()


def test_a_server_restarted_with_the_goal_running_is_said_not_to_know_it(probe, ros_domain):
    """The manager killed and restarted within --server-timeout (here: the test's server replaced
    by a new one): the result request sent to the old server is lost with it, and the client waited
    for ever (an adoption trial). It asks again every RESULT_RECHECK s; the new server answers
    "unknown goal", and the client exits 1 saying so."""
    from rclpy.action import ActionServer, GoalResponse

    from auv_interfaces.action import ExecuteMission

    def serve(name, goals):
        n = rclpy.create_node(name)
        return n, ActionServer(n, ExecuteMission, "execute_mission", execute_callback=lambda h: None,
                               goal_callback=lambda goal: GoalResponse.ACCEPT,
                               handle_accepted_callback=lambda h: goals.append(h))   # never executed
    goals = []
    node, server = serve("first_execute_mission_server", goals)
    proc = subprocess.Popen([str(CLIENT), "--start", "1", "--target", "40", "--budget", "1000", "--server-timeout",
                             "3", "--progress", "0"], env=node_environment(ros_domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not goals:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert goals, "the goal never came"
        t_end = time.monotonic() + 1.0                 # its result request reaches the first server
        while time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.1)
        server.destroy()
        node.destroy_node()
        node, server = serve("second_execute_mission_server", [])
        deadline = time.monotonic() + 40.0
        while time.monotonic() < deadline and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        out, err = proc.communicate(timeout=10.0)
        assert proc.returncode == 1, (proc.returncode, out, err)
        assert "the execute_mission server does not know the goal any more" in err, err
    finally:
        proc.kill()
        server.destroy()
        node.destroy_node()


def test_spin_until_sees_a_signal_and_a_server_gone_without_any_message(probe):
    """``spin_until`` (the waits of mission_goal and route_request) spins in short slices: a signal handler runs while
    nothing arrives (Ctrl-C was not seen while a dead manager sent nothing: the whole wait was one
    blocking spin), and a server missing for ``grace`` s ends the wait."""
    import signal as sig

    from rclpy.task import Future

    from auv_common.waits import spin_until

    class Interrupted(Exception):
        pass

    def handler(*_):
        raise Interrupted

    old = sig.signal(sig.SIGALRM, handler)
    try:
        sig.setitimer(sig.ITIMER_REAL, 0.3)
        t0 = time.monotonic()
        with pytest.raises(Interrupted):
            spin_until(probe, Future(), None)
        assert time.monotonic() - t0 < 1.5
    finally:
        sig.setitimer(sig.ITIMER_REAL, 0.0)
        sig.signal(sig.SIGALRM, old)
    t0 = time.monotonic()
    assert spin_until(probe, Future(), None, alive=lambda: False, grace=0.5) == "gone"
    assert 0.5 <= time.monotonic() - t0 < 2.0
    assert spin_until(probe, Future(), 0.3, alive=lambda: True, grace=0.1) == "timeout"
    done = Future()
    done.set_result(1)
    assert spin_until(probe, done, 0.0) == "done"


def test_mission_goal_says_so_when_the_manager_dies_mid_mission(probe, ros_domain, log_dir):
    """mission_manager SIGKILLed with the goal running: the client used to wait for ever (and
    ignored Ctrl-C, no message arriving); it now ends with exit 1 and says the server went away
    (DDS notices the dead participant within its 20 s lease, then ``--server-timeout``)."""
    sc = DEFAULT_SCENARIO
    gfile = default_graph_file()
    graph = load_mission_graph(sc, gfile)
    specs = mission_node_specs(sc, gfile, log_dir / "report", 200.0, sc.seed,
                               graph.positions[graph.node_index(sc.start_id)])
    with Bringup(specs, domain_id=ros_domain, log_dir=log_dir) as b:
        b.wait_ready(probe, services=["/plan_route", "/plan_path"], topics=["/clock", "/odom"],
                     actions=["/execute_mission"], timeout=60.0)
        wait_manager_sees(probe, 20.0, b.check_alive)
        wait_sensing(probe, 30.0, b.check_alive)
        proc = subprocess.Popen([str(CLIENT), "--start", str(sc.start_id), "--target", str(sc.target_id),
                                 "--budget", str(sc.budget), "--progress", "0.1", "--server-timeout", "5"],
                                env=b.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert select.select([proc.stdout], [], [], 30.0)[0], "no progress line within 30 s"
            assert "remaining" in proc.stdout.readline()
            assert b.kill("mission_manager") == -signal.SIGKILL
            rc = proc.wait(timeout=90.0)
            err = proc.stderr.read()
            assert rc == 1, (rc, err)
            assert "execute_mission server went away with the goal running" in err and "Traceback" not in err
        finally:
            proc.kill()
