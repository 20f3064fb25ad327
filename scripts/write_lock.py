#!/usr/bin/env python3
"""Print the pinned list of every real distribution in the running venv (for requirements.lock).

The ROS wheels also carry egg-info metadata for their Python packages (``rclpy``,
``std_msgs``, ...); those are not separate PyPI distributions and are left out.
"""
import importlib.metadata as md
from pathlib import Path

rows = set()
for dist in md.distributions():
    if Path(str(dist._path)).suffix != ".dist-info":  # egg-info inside a ros-* wheel
        continue
    name = dist.metadata["Name"]
    if name.lower() != "pip":
        rows.add(f"{name}=={dist.version}")
print("# Every Python package of the workspace venv, pinned. Regenerate with `make lock`.")
print("# The ROS 2 Jazzy wheels (ros-*) come from PyPI, see docs/ros_wheels.md.")
for row in sorted(rows, key=str.lower):
    print(row)
