"""Table 2 log: JSON and CSV round trips, printing."""
import dataclasses
import json
import math
import os
import time

import pytest

from auv_mission_manager.core.log import MissionLog, PathCallRow, RouteCallRow


def sample_log():
    log = MissionLog(meta={"seed": 3, "budget": 10800.0})
    log.routes.append(RouteCallRow(1, 1, 1, 40, 8, 38.0, 0.43, 23.1, 10800.0, 10460.0, True,
                                   [1, 24, 7, 25, 40], reason="initial", solver="bbo"))
    log.routes.append(RouteCallRow(2, 0, 25, 40, 0, 0.0, math.nan, 0.0, 5862.8, math.nan, False, [],
                                   reason="overrun; rejected", error_code=-1))
    log.paths.append(PathCallRow(1, 1, 124, 1, 24, 0.0, 1532.7, 0.041, 1532.7, 1532.7, 120.0, 1652.7,
                                 1666.7, 9267.3))
    log.paths.append(PathCallRow(1, 3, 725, 7, 25, 3.1e-5, 1702.1, 0.05, 1702.1, replan_flag=True,
                                 midleg=True, valid=False))
    return log


def _eq(a: MissionLog, b: MissionLog):
    def same(x, y):
        if isinstance(x, float) and isinstance(y, float):
            return (math.isnan(x) and math.isnan(y)) or x == y
        return x == y
    assert len(a.routes) == len(b.routes) and len(a.paths) == len(b.paths)
    for ra, rb in list(zip(a.routes, b.routes)) + list(zip(a.paths, b.paths)):
        for k, v in vars(ra).items():
            assert same(v, getattr(rb, k)), (k, v, getattr(rb, k))


def test_json_round_trip(tmp_path):
    log = sample_log()
    p = tmp_path / "log.json"
    log.to_json(p)
    back = MissionLog.from_json(p)
    _eq(log, back)
    assert back.meta["seed"] == 3
    _eq(log, MissionLog.from_json(log.to_json()))


def test_csv_round_trip(tmp_path):
    log = sample_log()
    r, p = log.save_csv(tmp_path / "mission")
    assert r.name == "mission_routes.csv" and p.name == "mission_paths.csv"
    assert "1-24-7-25-40" in r.read_text()
    _eq(log, MissionLog.load_csv(tmp_path / "mission"))


def test_tables_print_every_row():
    text = sample_log().format_tables()
    assert "Table 2 A" in text and "Table 2 B" in text
    assert "1-24-7-25-40" in text and "7-25" in text
    assert len(text.splitlines()) == 3 + 2 + 1 + 3 + 2
    # no NaN printed (a time not measured is "-"); the heading is not widened by the long reason
    assert "nan" not in text
    head, dashes = text.splitlines()[1:3]
    assert head.endswith("Sequence / reason") and len(dashes) == len(head)
    assert len(head) < len(text.splitlines()[4])          # the rejected call's reason is longer
    # Table A names each call's route id (Table B and the route plot count routes, not calls)
    a_rows = text.splitlines()[3:5]
    assert a_rows[0].split()[:2] == ["1", "1"] and a_rows[1].split()[:2] == ["2", "-"]
    assert "Route" in head.split() and "Used" in head.split()


def test_end_game_splits_the_remaining_time_at_the_last_accepted_route():
    log = sample_log()
    log.routes.append(RouteCallRow(3, 2, 25, 40, 2, 10.0, 0.1, 0.2, 900.0, 700.0, True, [25, 21, 40],
                                   mission_time=9800.0))
    log.routes.append(RouteCallRow(4, 0, 21, 40, 0, 0.0, math.nan, 0.0, 300.0, math.nan, False, []))
    # call 3 (the last accepted one): 1000 s left, 900 s asked for, a 700 s route; 150 s left at the end
    eg = log.end_game(10800.0, 150.0)
    assert eg["end_call"] == 3
    assert math.isclose(eg["end_reserve"], 100.0) and math.isclose(eg["end_unused"], 200.0)
    assert math.isclose(eg["end_overrun"], 150.0)
    none = MissionLog().end_game(10800.0, 150.0)
    assert none["end_call"] == 0 and math.isnan(none["end_unused"])


def test_between_legs_is_the_mission_time_outside_the_legs_actual_times():
    log = sample_log()          # one finished leg (actual 1652.7 s) and a mid-leg row (no actual)
    assert math.isclose(log.between_legs(1700.0), 1700.0 - 1652.7)
    assert MissionLog().between_legs(12.5) == 12.5


def test_study_table_has_the_end_game_columns_and_a_mean_row():
    from auv_mission_manager.report import study_table
    row = dict(success=True, seed=1, elapsed_time=10600.0, remaining_time=200.0, end_unused=150.0,
               end_reserve=80.0, n_tasks=19, priority=160.0, hindsight_priority=175.0,
               hindsight_percent=100.0 * 160.0 / 175.0, hindsight_remaining=40.0, route_calls=12, path_calls=70, replans=10, cpu_route=3.0, cpu_path=8.0, wall_time=30.0)
    rows = [row, dict(row, seed=2, success=False, remaining_time=-2.0, end_unused=math.nan)]
    lines = study_table(rows).splitlines()
    assert lines[0].split()[5:8] == ["unused[s]", "reserve[s]", "overrun[s]"]
    mean = lines[3].split()
    assert mean[:2] == ["mean", "1/2"] and mean[3] == "99.0" and mean[4] == "150.0"
    # what the columns are: a legend under the table; the share of the hindsight optimum in %
    assert lines[4].startswith("ok: at the destination") and "collisions:" in lines[4]
    assert lines[1].split()[11] == "91.4"                          # 160 / 175
    assert lines[0].split()[12] == "hind_left[s]" and lines[1].split()[12] == "40.0"


def test_route_text_names_the_goals_not_reached():
    from auv_mission_manager.core.log import route_text
    assert route_text([1, 29, 40]) == "1-29-40"
    assert route_text((1, 9, 21, 40), (9,)) == "1-9-21-40 (waypoint 9 not reached: its leg ended short of it)"
    assert route_text((1, 9, 21, 40), (9, 21)) == "1-9-21-40 (waypoints 9, 21 not reached: their legs ended short of them)"


def test_pp_flag_is_derived_as_in_the_papers_table_2b(tmp_path):
    # the paper's Table 2 B: route 1 flies 1-24, 24-7 (PP flag 1) and 7-25 overruns (replan 1,
    # PP 0); route 2 ... 27-33 overruns; route 3's 33-40 ends the mission (PP 0)
    log = MissionLog()
    legs = [(1, 1, 24, False), (1, 24, 7, False), (1, 7, 25, True), (2, 25, 36, False),
            (2, 27, 33, True), (3, 33, 40, False)]
    for k, (rid, a, b, replan) in enumerate(legs):
        log.paths.append(PathCallRow(rid, k + 1, k, a, b, 0.0, 1.0, 0.1, 1.0, replan_flag=replan))
        if k == 1:      # a mid-leg replan during 24-7 carries no flag of its own
            log.paths.append(PathCallRow(rid, k + 1, k, a, b, 0.0, 1.0, 0.1, 1.0, midleg=True))
    assert log.pp_flags() == [True, True, None, False, True, False, False]
    # a route call between two legs of one route (a reclaim whose answer was not used): 0
    reclaimed = MissionLog(paths=[dataclasses.replace(p) for p in log.paths])
    for p in reclaimed.paths[1:]:
        p.route_calls = 1
    assert reclaimed.pp_flags()[0] is False and reclaimed.pp_flags()[1] is True
    assert [r["pp_flag"] for r in log.to_dict()["paths"]] == [True, True, None, False, True, False, False]
    table_b = log.format_tables().split("Table 2 B")[1].splitlines()
    col, rows = table_b[1].split().index("PP_flag"), table_b[3:]
    assert [r.split()[col] for r in rows] == ["1", "1", "-", "0", "1", "0", "0"]
    _, paths_csv = log.save_csv(tmp_path / "m")
    assert paths_csv.read_text().splitlines()[0].endswith(",pp_flag")
    _eq(log, MissionLog.load_csv(tmp_path / "m"))          # the derived column is not loaded back
    _eq(log, MissionLog.from_json(log.to_json()))
    log.meta["in_progress"] = True                         # the last leg is still being flown
    assert log.pp_flags()[-1] is None


def test_track_rows_follow_a_period_grid_and_are_appended_once_each(tmp_path):
    """One row per period from odometry that comes every period, a little early or late (with
    'at least period since the last row' odometry every 2.0 s of mission time at 200x gave a row
    only every second message); each save appends only the new rows, under one header."""
    import csv

    from auv_mission_manager.core.log import TRACK_FIELDS, TrackLog
    track = TrackLog(2.0)
    stamps = [10.0 + 2.0 * k + (-0.01 if k % 2 else 0.01) for k in range(10)]
    for t in stamps:
        if track.due(t):
            track.add(t, t - 10.0, (1.0, 2.0, 3.0), (0.5, 0.0, 0.0), "FOLLOWING", 1, 2, 100.0 - t)
    assert len(track.rows) == 10
    path = tmp_path / "m_track.csv"
    track.append_csv(path)
    assert track.rows == [] and track.written == 10
    assert not track.due(stamps[-1] + 0.9) and track.due(stamps[-1] + 2.0)
    track.add(stamps[-1] + 2.0, 20.0, (4.0, 5.0, 6.0), (0.0, 0.0, 0.0), "DONE", 2, 2, 80.0)
    track.append_csv(path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == list(TRACK_FIELDS) and len(rows) == 12
    assert rows[-1][2:5] == ["4.000", "5.000", "6.000"] and rows[-1][8:11] == ["DONE", "2", "2"]
    assert not TrackLog(0.0).due(1e9)


def test_a_failed_track_append_leaves_the_file_as_it_was_and_the_retry_writes_each_row_once(tmp_path, monkeypatch):
    """A sync that fails (a full disk) after the rows reached the file: the file is cut back and
    the rows kept; the next append writes them once (before, they were in the file twice)."""
    import csv
    import os

    from auv_mission_manager.core.log import TrackLog
    track = TrackLog(2.0)
    path = tmp_path / "m_track.csv"
    track.add(10.0, 0.0, (1.0, 2.0, 3.0), (0.5, 0.0, 0.0), "FOLLOWING", 1, 2, 100.0)
    track.append_csv(path)
    track.add(12.0, 2.0, (2.0, 2.0, 3.0), (0.5, 0.0, 0.0), "FOLLOWING", 1, 2, 98.0)
    size = path.stat().st_size

    def full_disk(fd):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "fsync", full_disk)
    with pytest.raises(OSError, match="No space"):
        track.append_csv(path, sync=True)
    assert path.stat().st_size == size and len(track.rows) == 1 and track.written == 1
    monkeypatch.undo()
    track.append_csv(path, sync=True)
    with open(path, newline="") as f:
        stamps = [r[0] for r in list(csv.reader(f))[1:]]
    assert stamps == ["10.000", "12.000"] and track.rows == [] and track.written == 2


ME = {"host": "vehicle", "pid": 4321, "boot_id": "boot-a", "pid_ns": 7, "start": "100"}


def _report(path, in_progress=True, reason="", **writer):
    log = MissionLog()
    w = {**ME, "pid": 123, "start": "50", **writer}
    log.meta.update(mode="ros", success=False, reason=reason, in_progress=in_progress, writer=w)
    log.paths.append(PathCallRow(route_id=1, call_no=1, edge_id=12, start=1, end=2, violation=0.0, cost=1.0,
                                 cpu_time=0.1, planned_flight_time=30.0))
    log.to_json(path)
    return path


def test_a_log_left_in_progress_by_a_dead_manager_is_marked_interrupted(tmp_path):
    """A manager killed mid-mission (SIGKILL) left its log saying in_progress for ever: the next
    manager marks the recent logs whose writer is dead interrupted (JSON and CSV), and leaves
    the others alone (a live writer sharing the directory, another host or container, finished,
    unreadable, no writer named)."""
    from auv_mission_manager.core.log import close_interrupted
    me = {**ME, "pid": os.getpid(), "start": None}       # the pid check without /proc: os.kill
    dead = _report(tmp_path / "mission_009.json", pid=2 ** 22 + 12345)            # no such process
    live = _report(tmp_path / "mission_010.json", pid=os.getpid())
    _report(tmp_path / "mission_011.json", pid=2 ** 22 + 12345, host="another-host")
    _report(tmp_path / "mission_012.json", pid=2 ** 22 + 12345, pid_ns=8)         # another container
    _report(tmp_path / "mission_013.json", in_progress=False, pid=2 ** 22 + 12345)
    rebooted = _report(tmp_path / "mission_014.json", pid=os.getpid(), boot_id="boot-b")
    (tmp_path / "mission_015.json").write_text('{"meta": []}')
    (tmp_path / "mission_016.json").write_text("{not json")
    (tmp_path / "mission_\u00b2.json").write_text("{}")          # not a log name ('2' superscript)
    old = MissionLog()
    old.meta.update(in_progress=True, pid=1)                      # before session 36: no writer
    old.to_json(tmp_path / "mission_017.json")
    assert sorted(close_interrupted(tmp_path, me)) == [dead, rebooted]
    for p in (dead, rebooted):
        meta = json.loads(p.read_text())["meta"]
        assert meta["in_progress"] is False and meta["interrupted"] is True
        assert meta["reason"].startswith("interrupted: the mission manager (pid ")
        assert MissionLog.load_csv(p.with_suffix("")).paths[0].edge_id == 12      # the CSV too
        assert MissionLog.from_json(p).pp_flags() == [None]       # its last leg's end unknown
    assert json.loads(live.read_text())["meta"]["in_progress"] is True
    assert close_interrupted(tmp_path, me) == []                   # once
    assert close_interrupted(tmp_path / "empty", me) == []
    # only the most recently written logs are read
    for k in range(20, 40):
        _report(tmp_path / f"mission_{k:03d}.json", in_progress=False)
    stale = _report(tmp_path / "mission_005.json", pid=2 ** 22 + 12345)
    os.utime(stale, (time.time() - 3600, time.time() - 3600))
    assert close_interrupted(tmp_path, me) == []


def test_a_writer_is_told_from_a_process_that_reuses_its_pid():
    """On Linux the writer's start time tells a live writer from another process with its pid;
    a zombie or a missing process is dead."""
    import subprocess
    import sys

    from auv_mission_manager.core.log import process_identity, writer_state
    me = process_identity()
    if me["start"] is None:
        pytest.skip("no /proc: the pid alone is checked (the test above)")
    assert writer_state(me, me) == "alive"
    assert writer_state({**me, "start": str(int(me["start"]) + 1)}, me) == "dead"        # pid reused
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    child = {**me, "pid": p.pid, "start": None}
    t_end = time.monotonic() + 10.0
    while os.path.exists(f"/proc/{p.pid}") and open(f"/proc/{p.pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z" \
            and time.monotonic() < t_end:
        time.sleep(0.01)
    assert writer_state(child, me) == "dead"            # a zombie (exited, not reaped)
    p.wait()
    assert writer_state(child, me) == "dead"            # gone
    assert writer_state(None, me) == writer_state({**me, "host": "x"}, me) == "unknown"
