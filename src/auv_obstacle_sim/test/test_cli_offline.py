"""simulate_sonar CLI and the offline loop/evaluation."""
import json

import numpy as np

from auv_obstacle_sim.cli import main
from auv_obstacle_sim.core.estimator import KIND_MOVING, TrackManager, TrackManagerConfig
from auv_obstacle_sim.core.simulate import evaluate, run_offline
from auv_obstacle_sim.core.sonar import SonarModel
from auv_obstacle_sim.core.vehicle import VehicleFollower
from auv_obstacle_sim.core.world import World


def _run(seed):
    start, goal = np.array([0.0, 0.0, 50.0]), np.array([900.0, 0.0, 50.0])
    w = World.from_seed("moving", seed, start, goal, 5)
    v = VehicleFollower(start)
    v.set_path([start, goal])
    tm = TrackManager(TrackManagerConfig(default_kind=KIND_MOVING))
    return evaluate(run_offline(w, SonarModel(ping_rate=2.0), tm, v, 300.0, np.random.default_rng(seed)))


def test_offline_run_is_deterministic_and_filters_the_contacts():
    a, b = _run(2), _run(2)
    a.pop("cpu_per_ping_mean"), b.pop("cpu_per_ping_mean")
    assert a == b
    assert a["pings"] == 600 and a["track_samples"] > 50
    assert a["track_rmse"] < a["raw_rmse"]


def test_cli_json_plot_and_errors(tmp_path, capsys):
    png = tmp_path / "p.png"
    assert main(["--scenario", "current", "--seed", "1", "--obstacles", "4", "--duration", "120",
                 "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["obstacles"] == 4 and out["metrics"]["pings"] == 240 and png.stat().st_size > 1000
    assert {"raw_rmse", "track_rmse", "nees_in_band", "continuity"} <= set(out["metrics"])
    assert main(["--scenario", str(tmp_path / "missing.json")]) == 2
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"version": 1, "obstacles": [{"kind": "moving", "position": [1, 2]}]}))
    assert main(["--scenario", str(bad)]) == 2
    assert "obstacles[0]" in capsys.readouterr().err
