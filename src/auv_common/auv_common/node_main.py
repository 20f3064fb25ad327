"""The Jazzy ``main()`` of every node of the stack (route_planner, path_planner, mission_manager;
sonar_sim, vehicle_sim and obstacle_estimator through ``auv_obstacle_sim.node_main.spin_node``).

A start-up error the user caused - a parameter out of its range, of the wrong type, an unknown
string value (``ValueError`` raised by a node's config), or a ``fatal`` exception type the node
names (e.g. a bad scenario file), or ROS arguments rcl cannot parse (a ``--params-file`` that is
missing or not YAML, an unknown ``--ros-args`` flag) - is logged as ONE line naming it and the
process exits with code 2, instead of a Python traceback. rows N11-N13 of docs/reliability.md.
"""
from __future__ import annotations

import contextlib
import os
import re
import select
import signal
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Iterable

import rclpy
from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import (ConditionReachedException, Executor, ExternalShutdownException,
                             MultiThreadedExecutor, ShutdownException, SingleThreadedExecutor,
                             TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

#: Exit code of a node refused at start-up (bad parameter / bad input file).
EXIT_BAD_PARAMETER = 2

#: Every ``odom`` subscription of the stack's nodes (mission_manager, path_planner, sonar_sim):
#: best effort, volatile, keep last 10 (mission_sim's ground-truth observer stays reliable: it
#: counts every sample of its own vehicle_sim). A best-effort subscription matches a reliable publisher (the
#: simulator's, robot_localization's) and a best-effort one (``SensorDataQoS``, as many
#: navigation and DVL drivers publish); a reliable one never matches the latter, and the stack
#: then never saw the vehicle. A lost sample costs nothing: the next one comes 10-100 ms later.
ODOM_SUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)

_VALUE_RE = re.compile(r"^Invalid parameter value \((?P<value>.*)\) for parameter\. "
                       r"Reason: (?:Parameter )?(?P<reason>.*): (?P<name>[^:]+)$", re.S)
_RCL_AT_RE = re.compile(r",? at /\S+:\d+")     # rcl's source locations in its error text
_TYPE_RE = re.compile(r"^Trying to set parameter '(?P<name>[^']*)' to '(?P<value>.*)' of type "
                      r"'(?P<got>\w+)', expecting type '(?:Type\.)?(?P<want>\w+)'", re.S)


def describe_startup_error(exc: BaseException) -> str:
    """One line for a start-up error, in the user's terms (the parameter name, its value).

    ``Invalid parameter value (-3) for parameter. Reason: Parameter population out of range.
    Min: 2, Max: 5000, value: -3: population`` becomes ``population out of range. Min: 2,
    Max: 5000, value: -3``; a type error becomes ``speed: 'abc' is a STRING, expecting type
    'DOUBLE'``. Any other exception: its text, on one line.
    """
    text = " ".join(str(exc).split())
    if isinstance(exc, InvalidParameterValueException):
        m = _VALUE_RE.match(text)
        if m:
            reason = m.group("reason")
            name = m.group("name")
            return reason if name in reason else f"{name}: {reason}"
    if isinstance(exc, InvalidParameterTypeException):
        m = _TYPE_RE.match(text)
        if m:
            hint = ""
            if m.group("got") == "INTEGER" and m.group("want") == "DOUBLE":
                hint = f" (write a double: {m.group('value')}.0)"
            return (f"{m.group('name')}: '{m.group('value')}' is a {m.group('got')}, "
                    f"expecting type '{m.group('want')}'{hint}")
    if isinstance(exc, _rclpy.RCLError):
        text = _RCL_AT_RE.sub("", text).removeprefix("failed to initialize rcl: ")
    if isinstance(exc, _rclpy.UnknownROSArgsError):
        text = f"unknown ROS arguments {text}"
    return text or type(exc).__name__


#: Parameters a running node takes at runtime (rclpy's time source follows ``use_sim_time``).
RUNTIME_PARAMETERS = ("use_sim_time",)


def refuse_parameter_changes(node: Node, allowed: Iterable[str] = RUNTIME_PARAMETERS) -> None:
    """The stack's nodes read their parameters once, when they start: a later change (``ros2
    param set``, the ``set_parameters`` service) of any other parameter is refused with the
    reason, instead of being accepted and having no effect. Call after the constructor."""
    from rcl_interfaces.msg import SetParametersResult
    keep = set(allowed)

    def check(params) -> SetParametersResult:
        fixed = [p.name for p in params if p.name not in keep]
        if not fixed:
            return SetParametersResult(successful=True)
        return SetParametersResult(successful=False, reason=(
            f"{', '.join(fixed)}: read when the node starts; restart it with the new value "
            f"(--ros-args -p name:=value or --params-file)"))
    node.add_on_set_parameters_callback(check)


def warn_unknown_overrides(node: Node) -> list[str]:
    """Log one warning naming the parameter overrides (``-p name:=value``, a parameter file) that
    the node does not declare: rclpy ignores them silently, so a mistyped name would otherwise
    leave its default in force. Returns the names."""
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - set(getattr(node, "_parameters", {})))
    if unknown:
        node.get_logger().warning(f"unknown parameter(s) ignored: {', '.join(unknown)} (not declared by "
                                  f"{node.get_name()}; check the spelling)")
    return unknown


def _section_applies(key: str, fqn: str) -> bool:
    """Whether a parameter file section ``key`` (``/**/route_planner``, ``route_planner``,
    ``/auv1/*``: rcl's wildcards, ``*`` one name, ``**`` any namespaces) names the node ``fqn``."""
    key = key if key.startswith("/") else "/" + key
    parts = []
    for tok in key.strip("/").split("/"):
        parts.append("(/[^/]+)*" if tok == "**" else "/" + ("[^/]+" if tok == "*" else re.escape(tok)))
    return re.fullmatch("".join(parts), fqn) is not None


def _node_sections(doc, prefix: str = ""):
    """The node keys of a parameter file: nested maps join their keys (``auv1: {route_planner:
    {ros__parameters: ...}}`` is ``auv1/route_planner``, as rcl reads it)."""
    if not isinstance(doc, dict):
        return
    for k, v in doc.items():
        key = f"{prefix}/{k}" if prefix else str(k)
        if isinstance(v, dict) and "ros__parameters" in v:
            yield key
        else:
            yield from _node_sections(v, key)


def warn_unmatched_param_files(node: Node, args=None) -> list[str]:
    """Log one warning for each ``--params-file`` of the command line with no section for this
    node (a mistyped node name in the file, ``route_planer:``, or a plain ``route_planner:`` key
    for a node started in a namespace): rcl applies nothing from such a file, silently. Returns
    the files named."""
    import yaml
    argv = list(sys.argv if args is None else args)
    files, in_ros = [], False
    for i, a in enumerate(argv):        # rcl reads --params-file only between --ros-args and --
        if a in ("--ros-args", "--"):
            in_ros = a == "--ros-args"
        elif in_ros and a == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    fqn = node.get_fully_qualified_name()
    unmatched = []
    for f in files:
        try:
            with open(f) as fh:
                doc = yaml.safe_load(fh)
        except (OSError, yaml.YAMLError):
            continue            # rcl itself refused an unreadable file already
        keys = list(_node_sections(doc))
        if keys and not any(_section_applies(k, fqn) for k in keys):
            unmatched.append(f)
            node.get_logger().warning(f"parameter file {f}: no section applies to node {fqn} (its sections: "
                                      f"{', '.join(keys)}); nothing in it was used (use /**/{node.get_name()}: "
                                      f"for any namespace)")
    return unmatched


class OffloadingExecutor(SingleThreadedExecutor):
    """A SingleThreadedExecutor that hands the callbacks of some callback groups (and, optionally,
    the tasks that belong to no entity: an action's execute callback, a future's done callbacks)
    to a small thread pool. The spin thread keeps taking subscriptions and timers while a long
    callback (a plan, a mission) runs, without the MultiThreadedExecutor of rclpy 7.1, whose spin
    thread loops without waiting while a submitted callback has not started yet
    (ros2/rclpy#1452; with 200 odometry, clock and tracks messages per wall second on two cores
    that was most of a core).

    A handler is submitted once; while it waits for a worker, the spin thread waits on its start
    (a ``threading.Event``, at most ``START_WAIT`` s) instead of spinning. A coroutine handler that
    suspended is submitted again when it is yielded again (rclpy resumes a task by calling it).
    An offloaded callback still running at shutdown (SIGINT during a plan) runs to its end; what
    then fails on the destroyed node (the service response) is dropped, not reported as an
    exception never retrieved.

    Args:
        groups: the callback groups whose callbacks run on the pool (mutually exclusive groups:
            one of their callbacks at a time).
        tasks: also run the tasks without an entity (``Executor.create_task``) on the pool.
        workers: pool threads; a callback that blocks for long holds one of them.
    """

    START_WAIT = 0.05

    def __init__(self, groups: Iterable[CallbackGroup] = (), *, tasks: bool = False,
                 workers: int = 1, context=None) -> None:
        super().__init__(context=context)
        self._offloaded = tuple(groups)
        self._offload_tasks = bool(tasks)
        self._pool = ThreadPoolExecutor(max_workers=int(workers), thread_name_prefix="offloaded")
        self._submitted: dict[int, tuple] = {}   # id(handler) -> (handler, started, pool future)

    def _offload(self, entity) -> bool:
        if entity is None:
            return self._offload_tasks
        group = getattr(entity, "callback_group", None)
        return any(group is g for g in self._offloaded)

    def _run(self, handler, started: threading.Event) -> None:
        started.set()
        handler()
        if self._is_shutdown:
            handler.exception()   # fetched: after shutdown nobody is left to tell

    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False) -> None:
        try:
            handler, entity, _ = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ShutdownException, TimeoutException, ConditionReachedException):
            return
        if not self._offload(entity):
            handler()
            if handler.exception() is not None:
                raise handler.exception()
            handler.result()
        else:
            record = self._submitted.get(id(handler))
            if record is None or record[2].done():      # new, or a coroutine that suspended
                started = threading.Event()
                self._submitted[id(handler)] = (handler, started,
                                                self._pool.submit(self._run, handler, started))
            else:                                       # yielded again before a worker took it
                record[1].wait(self.START_WAIT)
        for key, (h, _, fut) in list(self._submitted.items()):
            if h.done() and fut.done():
                del self._submitted[key]
                fut.result()
                h.result()                              # raise any exception of the callback

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        done = super().shutdown(timeout_sec)
        self._pool.shutdown(wait=False, cancel_futures=True)
        return done


#: How long [s, wall] an exception out of the spin may precede the context's shutdown and
#: still count as that shutdown (:func:`run_node`).
SHUTDOWN_GRACE = 2.0


def shut_down_within(context, timeout: float) -> bool:
    """True when ``context`` is shut down now or within ``timeout`` s (wall; checked every 20 ms)."""
    end = time.monotonic() + timeout
    while context.ok():
        left = end - time.monotonic()
        if left <= 0:
            return False
        time.sleep(min(0.02, left))
    return True


#: Largest ROS_DOMAIN_ID DDS can map to ports (ROS advises 0..101 on Linux: 102..232 can meet
#: the operating system's ephemeral ports).
MAX_DOMAIN_ID = 232


def domain_id_problem(value: str | None) -> str | None:
    """Why ``ROS_DOMAIN_ID`` (its text, None = unset) cannot start a node, or None. Fast DDS
    refuses an id above 232 only when the node is created, with its own words (exit 1)."""
    if value is None or not value.strip():
        return None
    try:
        d = int(value)
    except ValueError:
        return f"ROS_DOMAIN_ID={value!r} is not an integer (0..{MAX_DOMAIN_ID}; ROS advises 0..101 on Linux)"
    if not 0 <= d <= MAX_DOMAIN_ID:
        return f"ROS_DOMAIN_ID={d} is out of range 0..{MAX_DOMAIN_ID} (DDS port numbers; ROS advises 0..101 on Linux)"
    return None


#: How long [s, wall] a node's ``on_signal`` hook may run before the node goes down anyway
#: (a second SIGINT/SIGTERM ends the wait at once).
SIGNAL_HOOK_LIMIT = 5.0

#: How long [s, wall] after a signal's shutdown a node may still be busy before the process ends
#: anyway (a callback inside C code that cannot be told to stop: an exact HiGHS solve runs to its
#: own time limit, up to 3600 s); a second signal ends the wait at once.
EXIT_LIMIT = 10.0


class _SignalStop:
    """SIGINT/SIGTERM for every node run on the main thread (rclpy's own handlers are not
    installed: they shut the context down at once, so a signal between the node's construction and
    its executor's made the executor's constructor raise, a traceback and exit 1: 13 of 30
    SIGTERMs to route_planner right after its start-up warning; and once in about 60 stops in
    the tests the signal was lost and the node spun on).
    Installed before ``rclpy.init``: the signals then never have their default action (SIGTERM
    killed a node still being constructed) nor raise KeyboardInterrupt. CPython writes each
    signal's number to a wakeup pipe from its C-level handler; the Python handlers do nothing
    (they would run only when the main thread leaves its wait, which an executor without timers
    never does, and they could interrupt it anywhere). A watcher thread reads the pipe: at the
    first signal it waits until the node spins (:meth:`attach`), runs ``hook(node, signal
    name)`` if there is one, for at most ``SIGNAL_HOOK_LIMIT`` s or until a second signal, then
    shuts rclpy down, which wakes the executor. A second signal before the node spins ends the
    process at once (exit 128 + the signal's number, as a shell reports its default action). A
    node still busy ``EXIT_LIMIT`` s after the shutdown, also in the interpreter's exit (or at
    one more signal then), is ended with one error line naming the signal, exit 128 + its number:
    the work in progress (its answer) is lost."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, name: str) -> None:
        self.name = name
        self._done = threading.Event()
        self._signal_at: float | None = None     # time.monotonic() of the first signal
        self._r, w = os.pipe()
        os.set_blocking(w, False)
        self._old = {sig: signal.signal(sig, lambda *_: None) for sig in self.SIGNALS}
        self._old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._ready = threading.Event()
        self.node: Node | None = None
        self.hook: Callable[[Node, str], None] | None = None
        threading.Thread(target=self._watch, name="signal-stop", daemon=True).start()

    def attach(self, node: Node, hook: Callable[[Node, str], None] | None) -> None:
        """The node is about to spin: a signal (also one that came before) runs ``hook`` now."""
        self.node, self.hook = node, hook
        self._ready.set()

    def restore(self) -> None:
        """The node has gone down (``run_node`` returns): the old handlers back. Without a signal
        the watcher ends; after one its exit deadline stays, through the interpreter's exit too
        (which joins an executor's pool threads: a callback still running holds the process)."""
        if self._signal_at is None:
            self._done.set()
        signal.set_wakeup_fd(self._old_fd)
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _watch(self) -> None:
        try:
            sig = signal.Signals(os.read(self._r, 1)[0])
        except (OSError, ValueError, IndexError):
            return
        self._signal_at = time.monotonic()
        while not self._ready.wait(0.05):
            if select.select([self._r], [], [], 0)[0]:      # a second signal while still starting
                os._exit(128 + sig)   # as a shell reports the signal's default action (only the
                                      # main thread may restore it)
        if self.hook is not None:
            self._run_hook(sig.name)
        rclpy.try_shutdown()
        end = time.monotonic() + EXIT_LIMIT
        while not self._done.wait(0.05):
            if time.monotonic() >= end or select.select([self._r], [], [], 0)[0]:
                rclpy.logging.get_logger(self.name).error(
                    f"still busy {time.monotonic() - self._signal_at:.1f} s after {sig.name}: exiting "
                    f"without finishing the work in progress (a request being answered gets no answer)")
                for stream in (sys.stdout, sys.stderr):
                    with contextlib.suppress(Exception):
                        stream.flush()
                os._exit(128 + sig)   # ended by the signal, not shut down cleanly

    def _run_hook(self, signame: str) -> None:
        """``hook(node, signame)`` on its own thread, waited for at most ``SIGNAL_HOOK_LIMIT`` s or
        until a second signal."""
        done = threading.Event()

        def run() -> None:
            try:
                self.hook(self.node, signame)
            except Exception as exc:  # noqa: BLE001 - the node goes down in any case
                self.node.get_logger().error(f"on {signame}: {type(exc).__name__}: {exc}")
            finally:
                done.set()
        threading.Thread(target=run, name="signal-hook", daemon=True).start()
        end = time.monotonic() + SIGNAL_HOOK_LIMIT
        while not done.is_set() and time.monotonic() < end:
            if select.select([self._r], [], [], min(0.05, max(end - time.monotonic(), 0.0)))[0]:
                os.read(self._r, 1)     # a second signal: down now (a third one ends the process)
                break


def node_usage(name: str, package: str) -> str:
    """The text of ``<node> --help``: how to pass ROS arguments, and the node's installed
    parameter file (every parameter with its default, unit and meaning), which is printed."""
    text = (f"usage: {name} [--ros-args [-p NAME:=VALUE ...] [--params-file FILE] [-r __ns:=/NS] "
            f"[--log-level LEVEL]]\n\n"
            f"ROS 2 node {name} of {package} (`ros2 run {package} {name}` on a ROS install). Its "
            f"parameters are read once, at start-up;\na bad value is refused with exit 2. ")
    try:
        from ament_index_python.packages import get_package_share_directory
        path = os.path.join(get_package_share_directory(package), "config", f"{name}.yaml")
        with open(path, encoding="utf-8") as f:
            return text + f"Its installed parameter file, {path}:\n\n{f.read()}"
    except Exception as exc:  # noqa: BLE001 - no package index, not installed, no file: say so
        return text + f"(its installed parameter file is not found: {type(exc).__name__}: {exc})\n"


def _command_line_problem(argv: list[str], name: str, package: str) -> bool:
    """``argv`` without the program name. ``--help`` / ``-h`` before ``--ros-args``: print the
    usage, True (the node does not start). Any other argument there is ignored by rcl: say so
    in one warning."""
    from rclpy.utilities import remove_ros_args
    try:
        extra = remove_ros_args(argv)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError):
        return False        # rclpy.init says what is wrong with the ROS arguments
    if "--help" in extra or "-h" in extra:
        print(node_usage(name, package), end="")
        return True
    if extra:
        rclpy.logging.get_logger(name).warning(
            f"ignored argument(s) {extra}: ROS arguments go after --ros-args "
            f"(e.g. {name} --ros-args -p name:=value); {name} --help lists the parameters")
    return False


def run_node(factory: Callable[[], Node], args=None, *, name: str, num_threads: int | None = None,
             executor: Callable[[Node], Executor] | None = None,
             fatal: tuple[type[BaseException], ...] = (), fatal_prefix: str = "",
             on_signal: Callable[[Node, str], None] | None = None) -> int:
    """rclpy.init, build the node, spin it under an executor, shut down cleanly.

    Args:
        factory: builds the node (its constructor declares and validates the parameters).
        args: command-line arguments for ``rclpy.init`` (``--ros-args -p name:=value``).
        name: the executable/node name, used as the logger name of the refusal line.
        num_threads: executor threads: 1 is a SingleThreadedExecutor (for a node whose callbacks
            share one mutually exclusive group: the same order, less CPU per callback), else a
            MultiThreadedExecutor (None: rclpy's default thread count).
        executor: builds the executor for the node instead (``num_threads`` is then unused),
            e.g. ``lambda node: OffloadingExecutor([node.plan_group])``.
        fatal: further exception types that refuse the start-up (printed with ``fatal_prefix``).
        fatal_prefix: text before the message of a ``fatal`` exception (default ``bad input``).
        on_signal: ``hook(node, "SIGINT" | "SIGTERM")`` run on the first SIGINT/SIGTERM while the
            node still spins (it can publish: stop the vehicle, answer a goal), at most
            ``SIGNAL_HOOK_LIMIT`` s or until a second signal; then rclpy shuts down. None: rclpy
            shuts down at the signal once the node spins. A signal during start-up takes effect then
            (a second one ends the process at once, exit 128 + its number). Off the main
            thread: rclpy's own signal handlers (the context goes down at the signal).

    Returns:
        0 after a clean shutdown, or after printing the usage for ``--help`` / ``-h`` (before
        ``--ros-args``; another argument there gets a warning that rcl ignores it); exits the process with code 2 (``SystemExit``) when the node
        was refused at start-up: ``[FATAL] [...] [<name>]: bad parameter: <one line>``, or
        ``cannot start: <one line>`` when rcl refuses to initialise (ROS arguments it cannot
        parse: a missing ``--params-file``, ...; a bad ``ROS_DOMAIN_ID``), ``bad arguments:
        unknown ROS arguments [...]`` for a ``--ros-args`` flag it does not know.
    """
    if _command_line_problem(sys.argv[1:] if args is None else list(args), name,
                             getattr(factory, "__module__", "").split(".")[0]):
        return 0
    bad_domain = domain_id_problem(os.environ.get("ROS_DOMAIN_ID"))
    if bad_domain:
        rclpy.logging.get_logger(name).fatal(f"cannot start: {bad_domain}")
        raise SystemExit(EXIT_BAD_PARAMETER)
    stopper = _SignalStop(name) if threading.current_thread() is threading.main_thread() else None
    try:
        if stopper is None:
            rclpy.init(args=args)
        else:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as exc:
        what = "bad arguments" if isinstance(exc, _rclpy.UnknownROSArgsError) else "cannot start"
        rclpy.logging.get_logger(name).fatal(f"{what}: {describe_startup_error(exc)}")
        if stopper is not None:
            stopper.restore()
        raise SystemExit(EXIT_BAD_PARAMETER) from None
    node = None
    refusal = None
    try:
        try:
            node = factory()
        except fatal as exc:
            refusal = f"{fatal_prefix or 'bad input'}: {describe_startup_error(exc)}"
        except (ParameterException, ValueError) as exc:
            refusal = f"bad parameter: {describe_startup_error(exc)}"
        if refusal is None:
            warn_unmatched_param_files(node, args)
            warn_unknown_overrides(node)
            refuse_parameter_changes(node)
            if executor is not None:
                spinner = executor(node)
            elif num_threads == 1:
                spinner = SingleThreadedExecutor()
            else:
                spinner = MultiThreadedExecutor(num_threads=num_threads)
            spinner.add_node(node)
            if stopper is not None:
                stopper.attach(node, on_signal)
            try:
                spinner.spin()
            except Exception:
                # SIGINT/SIGTERM shut the context down while a message was being taken: rclpy then
                # raises from the subscription handle ("Unable to convert call argument '0' to
                # Python object"), seemingly at times before its signal thread has marked the
                # context shut down (6 tracebacks at the end of the node logs of 173 ROS missions);
                # that is the shutdown, not a failure
                if not shut_down_within(node.context, SHUTDOWN_GRACE):
                    raise
            finally:
                spinner.shutdown()
        else:
            rclpy.logging.get_logger(name).fatal(refusal)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if stopper is not None:
            stopper.restore()
    if refusal is not None:
        raise SystemExit(EXIT_BAD_PARAMETER)
    return 0
