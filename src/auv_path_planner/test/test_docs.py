"""README and config/path_planner.yaml list every node parameter with its default."""
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
from auv_path_planner.path_planner_node import PARAMS  # noqa: E402

PKG = Path(__file__).resolve().parents[1]


def test_every_parameter_documented():
    readme = (PKG / "README.md").read_text()
    yaml_text = (PKG / "config" / "path_planner.yaml").read_text()
    for name, default, typ, desc, rng in PARAMS:
        assert f"| `{name}` |" in readme, name
        line = next((ln for ln in yaml_text.splitlines() if ln.strip().startswith(f"{name}:")), None)
        assert line is not None, name
        val = line.split(":", 1)[1].split("#")[0].strip().strip('"')
        if typ == "bool":
            assert val == str(default).lower(), name
        elif typ == "str":
            assert val == default, name
        else:
            assert float(val) == pytest.approx(float(default)), name
        assert "[" in desc and "]" in desc, f"{name}: unit missing in the description"
