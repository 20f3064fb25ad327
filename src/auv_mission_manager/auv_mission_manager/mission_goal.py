"""``mission_goal``: send one ``execute_mission`` goal to a running ``mission_manager`` and follow it.

The command-line client for a node graph started by hand (``ros2 run`` or the installed
executables; this install has no ``ros2 action send_goal``): prints a progress line from the
action feedback at most every ``--progress`` wall seconds and the result, and exits 0 when the
mission reached the destination within the budget, 1 when it ended otherwise (the result's
reason is printed), the server went away with the goal running (none for ``--server-timeout``
s: the manager stopped) or no longer knows it (a manager restarted meanwhile: the result is asked
again after ``RESULT_RECHECK`` s and then at doubling intervals, and a new server answers
"unknown goal"), 2 when no server answered or the goal was rejected (unknown waypoint,
start = target, a budget not finite and > 0, a mission already running: the reason, which the
action protocol does not carry, comes from the manager's ``mission/status`` message), 130 on Ctrl-C
(the goal is cancelled first). For a goal left unanswered for ``--server-timeout`` s (the manager
alive but stalled) a cancel of its id is sent before the client exits 2, so that a manager that
accepts it late does not fly a mission nobody follows. Same ``ROS_DOMAIN_ID`` as the graph; ROS
arguments as ``ros2 run`` passes them (``--ros-args -r __ns:=/auv1 [--]``) reach the manager of
a graph started in that namespace.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
import uuid

from auv_common.waits import split_ros_args, spin_until

#: exit codes
EXIT_SUCCESS, EXIT_FAILED, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 2, 130
#: wall seconds before the result is asked again while a goal runs, doubling up to the max (see main)
RESULT_RECHECK, RESULT_RECHECK_MAX = 10.0, 300.0


def format_progress(st, wall: float) -> str:
    """One progress line of a MissionStatus (``wall``: seconds since the client started). A route
    that does not pass the last waypoint reached starts where a leg ended short of its goal (a
    direct route from there): the line says ``off <its first waypoint>``, not the last reached."""
    route = [int(n) for n in st.route]
    here = (f"at {st.current_node_id:>3}" if not route or st.current_node_id in route
            else f"off {route[0]:>2}")
    leg = here + (f" -> {st.next_node_id:>3}" if st.next_node_id != st.current_node_id
                  else "       ")      # next == current: not flying
    return (f"  [{wall:6.1f} s] {st.state_name:<14} {leg}  remaining {st.remaining_time:8.1f} s  route calls "
            f"{st.route_calls}  path calls {st.path_calls}  replans {st.replans}  tasks {st.tasks_done}")


def progress_printer(period: float, wall0: float):
    """An ``execute_mission`` feedback callback printing :func:`format_progress` at most every
    ``period`` wall seconds (0: never), not while the manager is IDLE (no goal yet), followed by
    the status ``message`` (the manager's last decision or what it waits for: a planner retry, a
    hold, a budget change) when it is not the one printed last."""
    last, said = [-1e9], [""]

    def on_feedback(fb) -> None:
        st, now = fb.feedback.status, time.monotonic()
        if period > 0 and now - last[0] >= period and st.state_name != "IDLE":
            last[0] = now
            line = format_progress(st, now - wall0)
            if st.message and st.message != said[0]:
                said[0] = st.message
                line += f"\n      {st.message}"
            print(line, flush=True)
    return on_feedback


#: Ctrl-C seen (set by main's SIGINT handler). The handler only sets it: a KeyboardInterrupt
#: raised by the default handler inside an rclpy call came out of pybind11 as "Unable to convert
#: call argument '0' to Python object", a traceback and exit 1 instead of the cancel and 130.
INTERRUPTED = threading.Event()


def check_interrupt() -> None:
    """Raise KeyboardInterrupt, from Python code, when Ctrl-C was pressed."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        prog="mission_goal", description=__doc__.split("\n\n")[0],
        usage="%(prog)s --start ID --target ID --budget S [options] [--ros-args ... [--]]",
        epilog="ROS arguments after --ros-args reach the node as `ros2 run` passes them, e.g. "
               "--ros-args -r __ns:=/auv1 for a graph started in that namespace. Exit codes: 0 at the "
               "destination within the budget; 1 the mission ended otherwise, or its server went away "
               "or no longer knows the goal; 2 no server, the goal rejected or unanswered; 130 Ctrl-C.")
    ap.add_argument("--start", type=int, required=True, help="start waypoint id")
    ap.add_argument("--target", type=int, required=True, help="destination waypoint id")
    ap.add_argument("--budget", type=float, required=True, help="mission time budget [s of mission (ROS) time]")
    ap.add_argument("--server-timeout", type=float, default=10.0,
                    help="wall seconds to wait for the execute_mission server, and that a running goal's "
                         "server may be missing before the client gives up (default 10)")
    ap.add_argument("--timeout", type=float, default=0.0,
                    help="wall seconds to wait for the result, then cancel the goal (default 0: no limit)")
    ap.add_argument("--progress", type=float, default=2.0,
                    help="wall seconds between progress lines (default 2; 0: none)")
    a = ap.parse_args(argv)
    for name in ("start", "target"):
        if not 0 <= getattr(a, name) < 2 ** 32:
            ap.error(f"--{name} must be a waypoint id in 0..{2 ** 32 - 1}")
    if not a.server_timeout > 0:
        ap.error("--server-timeout must be > 0 s")
    if not a.timeout >= 0:
        ap.error("--timeout must be >= 0 s (0: no limit)")
    return a


def main(argv=None) -> int:
    own, ros_args = split_ros_args(argv)
    a = parse_args(own)
    import rclpy
    from rclpy.action import ActionClient
    from action_msgs.msg import GoalStatus
    from rclpy.action.client import ClientGoalHandle
    from rclpy.task import Future
    from unique_identifier_msgs.msg import UUID
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from auv_interfaces.action import ExecuteMission
    from auv_interfaces.msg import MissionStatus

    from .core.log import route_text

    try:      # Ctrl-C: cancel, then stop
        rclpy.init(args=["mission_goal", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's refusal of the ROS arguments, in one line
        print(f"mission_goal: bad ROS arguments {' '.join(ros_args)}: {' '.join(str(exc).split())[:300]}",
              file=sys.stderr)
        return EXIT_REFUSED
    signal.signal(signal.SIGINT, lambda *_: INTERRUPTED.set())
    node = rclpy.create_node("mission_goal")
    client = ActionClient(node, ExecuteMission, "execute_mission")
    goal_id = UUID(uuid=list(uuid.uuid4().bytes))   # known before the answer: a cancel needs only the id
    rejections: list[str] = []      # the manager says why on mission/status (volatile: no old ones)
    status_sub = node.create_subscription(
        MissionStatus, "mission/status",
        lambda m: rejections.append(m.message) if m.message.startswith("goal rejected") else None,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    wall0 = time.monotonic()
    gh = send = None            # gh: the goal to cancel when the client stops early
    answered = False            # the answer to the goal request was taken (gh set or the goal settled)
    try:
        until = time.monotonic() + a.server_timeout     # (wait_for_server, seeing Ctrl-C: no goal sent)
        while not client.server_is_ready() and time.monotonic() < until:
            check_interrupt()
            time.sleep(0.1)
        if not client.server_is_ready():
            name = node.resolve_topic_name("execute_mission")     # (namespace and remaps applied)
            print(f"mission_goal: no {name} action server within {a.server_timeout:.0f} s "
                  "(is mission_manager running on this ROS_DOMAIN_ID?)", file=sys.stderr)
            return EXIT_REFUSED
        # the rejection's reason comes on mission/status, volatile: a status publisher not matched
        # yet when the manager says it loses it (CI on a loaded machine: "its log says why")
        until = time.monotonic() + min(a.server_timeout, 5.0)
        while status_sub.get_publisher_count() == 0 and time.monotonic() < until:
            check_interrupt()
            time.sleep(0.05)
        goal = ExecuteMission.Goal(start_id=a.start, target_id=a.target, budget=a.budget)
        send = client.send_goal_async(goal, feedback_callback=progress_printer(a.progress, wall0), goal_uuid=goal_id)
        if spin_until(node, send, a.server_timeout, check=check_interrupt) != "done":
            answered, gh = True, ClientGoalHandle(client, goal_id, None)
            print(f"mission_goal: the goal was not answered within {a.server_timeout:.0f} s (mission_manager "
                  "stalled?); a cancel is sent for it, in case it is accepted late", file=sys.stderr)
            return EXIT_REFUSED
        answered, gh = True, send.result()
        if not gh.accepted:
            until = time.monotonic() + 2.0
            while not rejections and time.monotonic() < until:
                check_interrupt()
                rclpy.spin_once(node, timeout_sec=0.1)
            why = rejections[-1].removeprefix("goal rejected: ") if rejections else "its log says why"
            print(f"mission_goal: goal {a.start} -> {a.target}, budget {a.budget} s rejected by mission_manager: "
                  f"{why}", file=sys.stderr)
            gh = None
            return EXIT_REFUSED
        # the result, asked again after RESULT_RECHECK s, then at doubling intervals (at most
        # RESULT_RECHECK_MAX): a request sent to a server that then died is lost, and a server
        # restarted meanwhile answers a new one "unknown goal"; a live server answers them all
        # at the goal's end
        res_f = Future()
        nxt = [time.monotonic(), RESULT_RECHECK]          # when to ask next, the interval after it

        def ask() -> None:
            if res_f.done() or time.monotonic() < nxt[0] or not client.server_is_ready():
                return
            nxt[0], nxt[1] = time.monotonic() + nxt[1], min(2.0 * nxt[1], RESULT_RECHECK_MAX)
            gh.get_result_async().add_done_callback(
                lambda f: None if res_f.done() or f.result() is None else res_f.set_result(f.result()))

        ask()
        node.create_timer(1.0, ask)
        how = spin_until(node, res_f, a.timeout if a.timeout > 0 else None, client.server_is_ready,
                         grace=a.server_timeout, check=check_interrupt)
        if how == "done" and res_f.result().status == GoalStatus.STATUS_UNKNOWN:
            gh = None                             # that server has no such goal to cancel
            print("mission_goal: the execute_mission server does not know the goal any more (mission_manager "
                  "restarted with it running?); the mission's end is not known", file=sys.stderr)
            return EXIT_FAILED
        if how == "gone":
            gh = None                             # nobody to cancel it with
            print(f"mission_goal: the execute_mission server went away with the goal running (no server for "
                  f"{a.server_timeout:.0f} s: mission_manager stopped?); the mission's end is not known",
                  file=sys.stderr)
            return EXIT_FAILED
        if how == "timeout":
            print(f"mission_goal: no result after {a.timeout:.0f} s: cancelling the goal", file=sys.stderr)
            return EXIT_FAILED
        r = res_f.result().result
        gh = None
        print(f"result: success {r.success}: {r.reason}")
        print(f"  route {route_text(r.final_route, r.cut_short)}, tasks {len(r.tasks_done)}, priority "
              f"{r.priority_collected:.1f}, remaining {r.remaining_time:.1f} s, replans {r.replans}")
        return EXIT_SUCCESS if r.success else EXIT_FAILED
    except KeyboardInterrupt:
        if send is not None and not answered:     # Ctrl-C while the goal was being sent: cancel it too
            spin_until(node, send, 2.0)
            r = send.result() if send.done() else None
            gh = ClientGoalHandle(client, goal_id, None) if r is None else (r if r.accepted else None)
        print("mission_goal: Ctrl-C: " + ("cancelling the goal" if gh is not None else "no goal running"),
              file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        try:
            if gh is not None and rclpy.ok():     # interrupted, timed out or unanswered with the goal running
                cancel = gh.cancel_goal_async()
                spin_until(node, cancel, 2.0)
                ans = cancel.result() if cancel.done() else None
                refused = {1: "rejected", 2: "unknown goal id", 3: "the goal had already ended"}
                print("mission_goal: " + (
                    "the cancel was not answered within 2 s" if ans is None else
                    "cancel accepted: mission_manager aborts the mission and stops the vehicle (its "
                    "mission/status and report say where)" if len(ans.goals_canceling) else
                    f"cancel refused: {refused.get(ans.return_code, f'code {ans.return_code}')}"), file=sys.stderr)
            node.destroy_node()
        except Exception as exc:  # noqa: BLE001 - the exit code says how the goal ended, not the cleanup
            print(f"mission_goal: while stopping: {type(exc).__name__}: {exc}", file=sys.stderr)
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
