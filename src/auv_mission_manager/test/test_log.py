"""Table 2 log: JSON and CSV round trips, printing."""
import math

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
