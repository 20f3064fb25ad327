"""CLI plan_path: JSON fields, plot, scenario files, errors."""
import json

import pytest

from auv_path_planner.cli import main


def test_cli_json_and_plot(tmp_path, capsys):
    png = tmp_path / "leg.png"
    scen = tmp_path / "leg.json"
    rc = main(["--scenario", "moving", "--obstacles", "6", "--seed", "2", "--start", "0,0,30",
               "--goal", "3000,500,50", "--iterations", "20", "--json", "--plot", str(png),
               "--save-scenario", str(scen)])
    out = json.loads(capsys.readouterr().out)
    assert rc in (0, 3) and (rc == 0) == out["valid"]
    for key in ("path", "length", "flight_time", "violation", "valid", "planning_time",
                "min_clearance", "history", "obstacles"):
        assert key in out
    assert out["path"][0] == {"x": 0.0, "y": 0.0, "z": 30.0, "t": 0.0}
    assert out["path"][-1]["x"] == pytest.approx(3000.0)
    assert out["flight_time"] == pytest.approx(out["length"] / 3.0)
    assert len(out["history"]["best_cost"]) == 21
    assert png.stat().st_size > 10_000
    # the saved scenario replans to the same answer
    rc2 = main(["--scenario", str(scen), "--seed", "2", "--iterations", "20", "--json",
                "--no-history"])
    out2 = json.loads(capsys.readouterr().out)
    assert rc2 == rc and out2["path"] == out["path"]


def test_cli_errors(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"obstacles": [{"kind": "static_known", "position": [0, 0],
                                              "radius": 5}]}))
    assert main(["--scenario", str(bad), "--start", "0,0,0", "--goal", "100,0,0"]) == 2
    assert "obstacles[0].position" in capsys.readouterr().err
    assert main(["--scenario", "static", "--start", "5,5,5", "--goal", "5,5,5"]) == 2
    assert "invalid request" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--scenario", "static", "--start", "1,2"])
    # a mistyped kind reads as a missing file: the error lists the kinds too
    assert main(["--scenario", "movign"]) == 2
    assert "--scenario takes static | moving | current or a scenario FILE.json" in capsys.readouterr().err
    # an output file in a missing folder: refused before planning (it used to plan, then exit 0)
    assert main(["--scenario", "static", "--plot", str(tmp_path / "no" / "x.png")]) == 2
    assert "--plot" in capsys.readouterr().err and not (tmp_path / "no").exists()
