"""Start, watch and stop the stack's node processes (the stand-in for ``ros2 launch`` here).

``ros2 launch`` is not available from the PyPI wheels, so the main job and the system tests
start the *installed* executables (``install/<pkg>/lib/<pkg>/<exe>``, exactly what ``ros2 run``
runs) as OS processes with their parameter files, on one ``ROS_DOMAIN_ID``. A node that dies is
reported by name with its exit code and the last lines of its log.

Example::

    specs = [NodeSpec("auv_route_planner", "route_planner", params={"seed": 3})]
    with DomainClaim() as domain, Bringup(specs, domain_id=domain.id, log_dir="logs") as b:
        rclpy.init(domain_id=domain.id)
        node = rclpy.create_node("probe")
        b.wait_ready(node, services=["/plan_route"], timeout=15.0)

This module imports rclpy only inside :meth:`Bringup.wait_ready` and the ``wait_*`` functions (the
caller passes its node).
"""
from __future__ import annotations

import fcntl
import os
import shlex
import signal
import subprocess
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import yaml


class NodeDied(RuntimeError):
    """A node process exited while it was expected to run."""

    def __init__(self, name: str, returncode: int | None, last_lines: Sequence[str]):
        self.name = name
        self.returncode = returncode
        self.last_lines = list(last_lines)
        tail = "\n    ".join(self.last_lines) or "(no output)"
        super().__init__(f"node '{name}' {exit_text(returncode)}; last log lines:\n    {tail}")


def exit_text(returncode: int | None) -> str:
    """How a node process ended, in words: a clean exit (0) while it should run is a SIGINT /
    SIGTERM from outside the bringup (its nodes exit 0 on either); a negative code is the signal
    that killed it."""
    if returncode == 0:
        return ("exited cleanly (exit code 0) while it should have run: stopped by a SIGINT/SIGTERM "
                "from outside this bringup?")
    if returncode is not None and returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"was killed by {name} (exit code {returncode})"
    return f"died (exit code {returncode})"


class NotReady(TimeoutError):
    """The graph did not offer the awaited services/topics/actions in time."""


def rss_mb(pid: int | str = "self") -> float:
    """Resident set size [MB] of a process (VmRSS in /proc/<pid>/status); NaN when it is gone."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def executable_path(package: str, executable: str) -> Path:
    """Where ``ros2 run <package> <executable>`` finds the executable: ``<prefix>/lib/<package>/``."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not path.is_file():
        raise FileNotFoundError(f"executable '{executable}' of package '{package}' not found at {path}")
    return path


def installed_config(package: str, filename: str) -> Path:
    """Path of ``share/<package>/config/<filename>`` in the install tree."""
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory(package)) / "config" / filename
    if not path.is_file():
        raise FileNotFoundError(f"config file '{filename}' of package '{package}' not found at {path}")
    return path


@dataclass(frozen=True)
class NodeSpec:
    """One node process: an installed executable with its parameters.

    ``params_file`` is a YAML path, or a bare file name looked up in ``share/<package>/config``.
    ``params`` override it (written to a generated ``/**: ros__parameters:`` file).
    """

    package: str
    executable: str
    params_file: str | Path | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    name: str | None = None
    namespace: str | None = None
    remaps: Mapping[str, str] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return self.name or self.executable


class NodeProcess:
    """A running node process whose combined stdout/stderr goes to ``<log_dir>/<label>.log``."""

    def __init__(self, spec: NodeSpec, env: Mapping[str, str], log_dir: Path, append: bool = False):
        self.spec = spec
        self.log_path = log_dir / f"{spec.label}.log"
        cmd = [str(executable_path(spec.package, spec.executable)), "--ros-args"]
        if spec.params_file is not None:
            pf = Path(spec.params_file)
            if not pf.is_absolute() and not pf.exists():
                pf = installed_config(spec.package, str(spec.params_file))
            cmd += ["--params-file", str(pf.resolve())]
        if spec.params:
            generated = (log_dir / f"{spec.label}.params.yaml").resolve()
            generated.write_text(yaml.safe_dump({"/**": {"ros__parameters": dict(spec.params)}}))
            cmd += ["--params-file", str(generated)]
        if spec.name:
            cmd += ["-r", f"__node:={spec.name}"]
        if spec.namespace:
            cmd += ["-r", f"__ns:={spec.namespace}"]
        for src, dst in spec.remaps.items():
            cmd += ["-r", f"{src}:={dst}"]
        self.command = cmd
        self._log = open(self.log_path, "ab" if append else "wb")
        if append:
            self._log.write(f"\n===== restart of '{spec.label}' =====\n".encode())
            self._log.flush()
        self.popen = subprocess.Popen(
            cmd, stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=dict(env), start_new_session=True,
        )

    @property
    def name(self) -> str:
        return self.spec.label

    def alive(self) -> bool:
        return self.popen.poll() is None

    def last_lines(self, n: int = 15) -> list[str]:
        try:
            with open(self.log_path, "r", errors="replace") as f:
                return [line.rstrip("\n") for line in deque(f, maxlen=n)]
        except OSError:
            return []

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGINT (clean rclpy shutdown), then SIGTERM, then SIGKILL; returns the exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 2.0), (signal.SIGKILL, 2.0)):
            if self.popen.poll() is not None:
                break
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        self._log.close()
        return self.popen.poll()

    def kill(self, sig: int = signal.SIGKILL, timeout: float = 10.0) -> int | None:
        """Send ``sig`` once (SIGKILL: a crash; SIGTERM / SIGINT: a clean stop) to the node's
        process group and wait up to ``timeout`` s for it to exit; SIGKILL follows when it has not.
        Returns the exit code (negative signal number for a signal death)."""
        if self.popen.poll() is None:
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                pass
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(self.popen.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.popen.wait(5.0)
        self._log.close()
        return self.popen.poll()


def node_environment(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """The environment of every node process: one DDS domain, discovery on this machine only."""
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


class Bringup:
    """Start a set of node processes; stop them all on exit (also on exceptions)."""

    def __init__(self, specs: Iterable[NodeSpec], domain_id: int, log_dir: str | Path | None = None,
                 env: Mapping[str, str] | None = None):
        self.specs = list(specs)
        labels = [s.label for s in self.specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"node labels must be unique, got {labels}")
        if not 0 <= int(domain_id) <= 101:
            raise ValueError(f"domain_id must be in 0..101 (ROS advice on Linux: higher ids reach the ephemeral ports), got {domain_id}")
        self.domain_id = int(domain_id)
        self.log_dir = Path(log_dir) if log_dir else Path(tempfile.mkdtemp(prefix="auv_bringup_"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = node_environment(self.domain_id, env)
        self.processes: dict[str, NodeProcess] = {}
        self.down: set[str] = set()          # labels stopped/killed on purpose (not checked)
        self.restarts: dict[str, int] = {}   # label -> number of restarts

    def __enter__(self) -> "Bringup":
        try:
            for spec in self.specs:
                self.start(spec)
        except BaseException:
            self.stop_all()
            raise
        self.write_start_script()
        return self

    def write_start_script(self) -> Path:
        """``<log_dir>/start_nodes.sh``: the commands of the running nodes, with their parameter
        files (the generated ones are in ``log_dir``), to start the same graph by hand without
        ``launch`` (after ``source ros2_ws/env.sh``; Ctrl-C or a SIGTERM to the script stops them all)."""
        lines = ["#!/usr/bin/env bash",
                 "# The node graph a Bringup started (auv_mission_manager.bringup), to start it again by hand:",
                 "# source ros2_ws/env.sh first; then send a goal with mission_goal. Ctrl-C, or a kill of this",
                 "# script (kill %1 when started with &), stops every node.",
                 f"export ROS_DOMAIN_ID=${{ROS_DOMAIN_ID:-{self.domain_id}}}",
                 "export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-"
                 f"{shlex.quote(self.env['ROS_AUTOMATIC_DISCOVERY_RANGE'])}}}",
                 # once (a bare 'kill 0' signals the script too, which runs the trap again), and
                 # only the nodes (not the caller's process group)
                 "trap 'trap - INT TERM EXIT; kill $(jobs -p) 2>/dev/null; wait' INT TERM EXIT"]
        lines += [shlex.join(p.command) + " &" for p in self.processes.values()]
        lines.append("wait")
        path = self.log_dir / "start_nodes.sh"
        path.write_text("\n".join(lines) + "\n")
        path.chmod(0o755)
        return path

    def __exit__(self, *exc: object) -> None:
        self.stop_all()

    def start(self, spec: NodeSpec) -> NodeProcess:
        """Start (or restart) one node; a restart appends to the node's log file."""
        old = self.processes.get(spec.label)
        if old is not None and old.alive():
            raise RuntimeError(f"node '{spec.label}' is already running")
        proc = NodeProcess(spec, self.env, self.log_dir, append=old is not None)
        self.processes[spec.label] = proc
        self.down.discard(spec.label)
        return proc

    def stop(self, label: str) -> int | None:
        """Stop one node cleanly (SIGINT, then SIGTERM, SIGKILL); it is no longer checked."""
        self.down.add(label)
        return self.processes[label].stop()

    def kill(self, label: str, sig: int = signal.SIGKILL, timeout: float = 10.0) -> int | None:
        """Fault injection: send ``sig`` (default SIGKILL) to one node and wait for its exit
        (see :meth:`NodeProcess.kill`); it is no longer checked by :meth:`check_alive` until
        :meth:`restart`. Returns its exit code."""
        if label not in self.processes:
            raise KeyError(f"no node '{label}' (have {sorted(self.processes)})")
        self.down.add(label)
        return self.processes[label].kill(sig, timeout)

    def restart(self, label: str, params: Mapping[str, Any] | None = None,
                sig: int | None = None) -> NodeProcess:
        """Restart one node: kill it first with ``sig`` when it still runs (None = a clean
        :meth:`stop`), then start it again with its spec, ``params`` merged over the spec's
        parameters (e.g. a slower solver). The log file is appended to."""
        old = self.processes.get(label)
        if old is None:
            raise KeyError(f"no node '{label}' (have {sorted(self.processes)})")
        if old.alive():
            old.stop() if sig is None else old.kill(sig)
        spec = old.spec
        if params:
            spec = NodeSpec(spec.package, spec.executable, spec.params_file, {**dict(spec.params), **dict(params)},
                            spec.name, spec.namespace, spec.remaps)
        self.restarts[label] = self.restarts.get(label, 0) + 1
        return self.start(spec)

    def pid(self, label: str) -> int:
        """OS process id of a node (e.g. for its RSS)."""
        return self.processes[label].popen.pid

    def stop_all(self) -> None:
        for proc in reversed(list(self.processes.values())):
            proc.stop()

    def check_alive(self, labels: Iterable[str] | None = None) -> None:
        """Raise :class:`NodeDied` for the first expected node that is not running (nodes
        stopped or killed on purpose are not expected unless named in ``labels``)."""
        for label in (labels if labels is not None else [k for k in self.processes if k not in self.down]):
            proc = self.processes[label]
            if not proc.alive():
                raise NodeDied(label, proc.popen.returncode, proc.last_lines())

    def wait_ready(self, node: Any, services: Sequence[str] = (), topics: Sequence[str] = (),
                   actions: Sequence[str] = (), timeout: float = 15.0) -> float:
        """Spin ``node`` until every named service, topic and action is in the graph; a topic
        counts once a publisher or subscription of another node than ``node`` has it (the
        caller's own probe publisher puts the name in the graph too).

        Names are fully qualified (``/plan_route``). Returns the seconds waited. Raises
        :class:`NodeDied` if a node exits meanwhile, :class:`NotReady` on timeout.
        """
        import rclpy
        from rclpy.action import get_action_names_and_types

        me = (node.get_name(), node.get_namespace())

        def others(topic: str) -> bool:
            ends = node.get_publishers_info_by_topic(topic) + node.get_subscriptions_info_by_topic(topic)
            return any((e.node_name, e.node_namespace) != me for e in ends)

        t0 = time.monotonic()
        missing: list[str] = []
        while True:
            self.check_alive()
            have_srv = {n for n, _ in node.get_service_names_and_types()}
            have_act = {n for n, _ in get_action_names_and_types(node)}
            missing = ([s for s in services if s not in have_srv] + [t for t in topics if not others(t)]
                       + [a for a in actions if a not in have_act])
            if not missing:
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout:
                raise NotReady(f"after {timeout:.0f} s the graph still lacks {missing}; "
                               f"node logs are in {self.log_dir}")
            rclpy.spin_once(node, timeout_sec=0.1)


def _spin_until(node: Any, done: Any, timeout: float, check: Any, missing: Any) -> float:
    """Spin ``node`` until ``done()``; ``check`` (if any) on every spin; :class:`NotReady` with
    ``missing()`` after ``timeout`` s. Returns the seconds waited."""
    import rclpy

    t0 = time.monotonic()
    while not done():
        if check is not None:
            check()
        if time.monotonic() - t0 > timeout:
            raise NotReady(missing())
        rclpy.spin_once(node, timeout_sec=0.05)
    return time.monotonic() - t0


def wait_sensing(node: Any, timeout: float = 20.0, check: Any = None) -> float:
    """Spin ``node`` until the obstacle sensing works end to end: an ``obstacles/tracks`` message
    of an estimator that has processed sonar pings (``pings_processed`` > 0), and a
    ``path_planner`` diagnostics status (every wall second) saying it receives tracks and has
    dropped none (``tracks_age_s`` below ``TRACKS_STALE``, ``tracks_dropped`` 0). Call it before a
    mission goal: every endpoint in the graph is no proof that each pair has matched (a main-job
    run: obstacle_estimator processed no ping until 2 s of wall after the goal, 200 s of mission
    time at 200x, and the vehicle flew its first leg into obstacles no track showed).
    ``check``: called on every spin (a ``Bringup.check_alive``). Returns the seconds waited;
    raises :class:`NotReady` on timeout, naming the missing part."""
    from diagnostic_msgs.msg import DiagnosticArray

    from auv_interfaces.msg import ObstacleTracks
    from auv_path_planner.path_planner_node import TRACKS_STALE

    seen = {"pings": False, "planner": False}

    def on_tracks(msg: Any) -> None:
        seen["pings"] |= msg.pings_processed > 0

    def on_diag(msg: Any) -> None:
        for st in msg.status:
            if st.name == "path_planner":
                kv = {v.key: v.value for v in st.values}
                try:
                    seen["planner"] |= float(kv.get("tracks_age_s", "nan")) < TRACKS_STALE and \
                        kv.get("tracks_dropped") == "0"
                except ValueError:
                    pass

    def missing() -> str:
        parts = (["obstacles/tracks of processed sonar pings"] if not seen["pings"] else []) + \
                (["path_planner receiving obstacles/tracks (its diagnostics)"] if not seen["planner"] else [])
        return f"after {timeout:.0f} s no {' and no '.join(parts)}"
    subs = [node.create_subscription(ObstacleTracks, "obstacles/tracks", on_tracks, 10),
            node.create_subscription(DiagnosticArray, "diagnostics", on_diag, 10)]
    try:
        return _spin_until(node, lambda: all(seen.values()), timeout, check, missing)
    finally:
        for sub in subs:
            node.destroy_subscription(sub)


def wait_manager_sees(node: Any, timeout: float = 20.0, check: Any = None) -> None:
    """Spin ``node`` until ``mission_manager`` has discovered its readers: call it after creating
    the ``execute_mission`` ActionClient and ``wait_for_server``. A new subscription to the latched
    ``mission/status`` gets the manager's last status only once the manager's participant has
    processed this reader's announcement, which Fast DDS sends after those of the action client's
    readers created before it, in order. Without it, a goal sent at once can be accepted while its
    response is dropped (rmw_fastrtps waits 100 ms for the client's response reader to match: "failed
    to send response (timeout): client will not receive response"; seen once in CI under load), and
    the client waits for an answer that never comes. ``check``: called on every spin (a
    ``Bringup.check_alive``). Raises :class:`NotReady` on timeout."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from auv_interfaces.msg import MissionStatus

    got: list[Any] = []
    sub = node.create_subscription(MissionStatus, "mission/status", got.append,
                                   QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                              durability=DurabilityPolicy.TRANSIENT_LOCAL))
    try:
        _spin_until(node, lambda: bool(got), timeout, check,
                    lambda: f"no mission/status from mission_manager within {timeout:.0f} s")
    finally:
        node.destroy_subscription(sub)


def try_lock(path: Path) -> int | None:
    """An exclusive advisory lock (``flock``) on ``path`` (created): its open descriptor, or None
    when another process holds it. Closing the descriptor (or the process ending) releases it."""
    fd = os.open(path, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


class DomainClaim:
    """Claim a ``ROS_DOMAIN_ID`` no other process on this machine holds (advisory file locks).

    Concurrent test runs each get their own DDS domain. Ids are 0..101, ROS's advice on Linux
    (higher ids reach the ephemeral ports; above 232 Fast DDS fails with "Calculated port number
    is too high").
    """

    def __init__(self, lo: int = 60, hi: int = 101):
        if not 0 <= lo <= hi <= 101:
            raise ValueError(f"domain range must lie in 0..101, got {lo}..{hi}")
        self.lo, self.hi = lo, hi
        self.id: int | None = None
        self._fd: int | None = None

    def __enter__(self) -> "DomainClaim":
        lock_dir = Path(tempfile.gettempdir()) / "auv_ros_domains"
        lock_dir.mkdir(exist_ok=True)
        start = os.getpid() % (self.hi - self.lo + 1)
        for k in range(self.hi - self.lo + 1):
            candidate = self.lo + (start + k) % (self.hi - self.lo + 1)
            fd = try_lock(lock_dir / f"{candidate}.lock")
            if fd is not None:
                self.id, self._fd = candidate, fd
                return self
        if self.lo == self.hi:
            raise RuntimeError(f"ROS_DOMAIN_ID {self.lo} is claimed by another process on this machine (a test "
                               f"or another mission_sim run: {lock_dir / f'{self.lo}.lock'}); choose another id")
        raise RuntimeError(f"every ROS_DOMAIN_ID in {self.lo}..{self.hi} is claimed by another process")

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
