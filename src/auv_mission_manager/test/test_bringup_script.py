"""bringup.Bringup.write_start_script: the graph's commands as a script that starts them by hand
and stops them all, once, on SIGTERM (a bare ``trap 'kill 0'`` re-entered itself thousands of
times and signalled the caller's process group too)."""
from __future__ import annotations

import os
import signal
import subprocess
import time
from types import SimpleNamespace

from auv_mission_manager.bringup import Bringup


def _pids(pattern: str) -> list[int]:
    out = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True).stdout
    return [int(p) for p in out.split()]


def _wait(cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.05)
    return cond()


#: a node stand-in: counts the SIGTERMs it gets and exits 0.5 s after the first, writing the count
CHILD = """
import signal, sys, time
n = 0
def on_term(*_):
    global n
    n += 1
signal.signal(signal.SIGTERM, on_term)
while n == 0:
    time.sleep(0.02)
time.sleep(0.5)
open(sys.argv[1], "w").write(str(n))
"""


def test_the_start_script_starts_every_command_and_one_sigterm_stops_them_all_once(tmp_path):
    import sys
    b = Bringup([], domain_id=7, log_dir=tmp_path)
    b.processes = {n: SimpleNamespace(command=[sys.executable, "-c", CHILD, str(tmp_path / f"terms_{n}")])
                   for n in ("a", "b")}
    script = b.write_start_script()
    text = script.read_text()
    assert "ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-7}" in text and os.access(script, os.X_OK)
    env = {k: v for k, v in os.environ.items() if k != "ROS_DOMAIN_ID"}
    p = subprocess.Popen([str(script)], env=env, start_new_session=True)
    try:
        marker = str(tmp_path / "terms_")
        assert _wait(lambda: len(_pids(marker)) == 2, 10.0), "the commands did not start"
        time.sleep(0.3)                      # the children's handlers are installed
        os.kill(p.pid, signal.SIGTERM)
        p.wait(timeout=10.0)
        assert _wait(lambda: not _pids(marker), 5.0), "a command outlived the script"
        # each node is told once (the old trap sent each of them thousands of SIGTERMs)
        assert [(tmp_path / f"terms_{n}").read_text() for n in ("a", "b")] == ["1", "1"]
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        for pid in _pids(str(tmp_path / "terms_")):
            os.kill(pid, signal.SIGKILL)
