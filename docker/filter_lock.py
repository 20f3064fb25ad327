#!/usr/bin/env python3
"""Write the pip requirements of an apt ROS 2 install from the repository's requirements.lock.

The lock pins every package of the PyPI-wheel workspace venv, including the ROS 2 Jazzy wheels
(``ros-*``) and colcon. On a machine with ROS from apt (``ros:jazzy-ros-base``, arm64 boards)
those come from apt and must not be installed again from PyPI: a second rclpy/rosidl/colcon on
the interpreter path conflicts with the apt one. This script keeps every other pin of the SAME
lock unchanged (numpy, scipy, filterpy, matplotlib, PyYAML, pytest, ...), so the vehicle image runs
the versions the tests ran with.

Dropped:
  * ``ros-*``          the PyPI ROS 2 wheels and their bootstrapper (apt: ros-jazzy-*)
  * ``colcon-*``       colcon and its extensions (apt: python3-colcon-common-extensions)
  * APT_BUILD_TOOLS    build tooling that is in the lock only because of the wheel-built ROS /
                       colcon and that apt ROS provides in the versions it was built with.
  * ``--apt-numeric``  numpy, scipy, matplotlib (with its own dependencies) and PyYAML, for
                       apt's python3-numpy / -scipy / -matplotlib / -yaml: apt's ROS message
                       types are C extensions built against apt's numpy 1.26, which a numpy 2
                       in the venv would break ("A module that was compiled using NumPy 1.x
                       cannot be run in NumPy 2"). The stack's code runs on Ubuntu 24.04's numpy
                       1.26.4 / scipy 1.11.4 / matplotlib 3.6.3 (session 31: its unit tests, and
                       an offline mission decision for decision the same as on the lock's).
  * ``--exclude NAME`` anything else.

Usage::

    python3 docker/filter_lock.py requirements.lock                 # to stdout
    python3 docker/filter_lock.py requirements.lock -o vehicle.txt
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

#: Prefixes of distribution names that apt ROS provides (normalised names, PEP 503).
DROPPED_PREFIXES = ("ros-", "colcon-")
#: Distributions in the lock only as dependencies of the ROS wheels / colcon; apt ROS brings
#: its own (python3-catkin-pkg, python3-empy, python3-lark, python3-setuptools, ...).
APT_BUILD_TOOLS = frozenset({
    "catkin-pkg",    # package.xml parser of colcon-ros / ament (python3-catkin-pkg)
    "empy",          # rosidl code-generation templates (python3-empy)
    "lark-parser",   # rosidl IDL parser (python3-lark)
    "setuptools",    # the ament_python build backend (python3-setuptools)
    "distlib",       # colcon-core dependency
    "notify2",       # colcon-notification dependency
    "argcomplete",   # colcon-argcomplete / ros2cli dependency (python3-argcomplete)
    "docutils",      # catkin-pkg dependency
})

#: What ``--apt-numeric`` leaves to apt (normalised names): the numeric stack, matplotlib's own
#: dependencies (apt's python3-matplotlib brings them), PyYAML (python3-yaml).
APT_NUMERIC = frozenset({"numpy", "scipy", "matplotlib", "contourpy", "cycler", "fonttools", "kiwisolver",
                         "pillow", "pyparsing", "python-dateutil", "pyyaml"})

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^\s;#]+)\s*(;[^#]*)?(#.*)?$")


def normalise(name: str) -> str:
    """PEP 503 normalised distribution name (``PyYAML`` -> ``pyyaml``, ``a_b`` -> ``a-b``)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def is_dropped(name: str, extra_excludes: frozenset[str] = frozenset()) -> bool:
    """True if the distribution must not be pip-installed next to an apt ROS 2 install."""
    n = normalise(name)
    return n.startswith(DROPPED_PREFIXES) or n in APT_BUILD_TOOLS or n in extra_excludes


def filter_lock(text: str, extra_excludes: frozenset[str] = frozenset()) -> list[str]:
    """The ``name==version`` lines of a lock file that an apt ROS 2 install still needs.

    Raises ``ValueError`` for a requirement line that is not an exact ``==`` pin (the lock must
    pin everything, so an unpinned line means it is not the repository's lock).
    """
    kept: list[str] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = _PIN.match(line)
        if m is None:
            raise ValueError(f"line {lineno}: not an exact pin 'name==version': {raw!r}")
        if not is_dropped(m.group(1), extra_excludes):
            kept.append(line)
    return kept


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("lock", type=Path, help="the repository's requirements.lock")
    parser.add_argument("-o", "--output", type=Path, help="write here instead of stdout")
    parser.add_argument("--exclude", action="append", default=[], metavar="NAME",
                        help="also drop this distribution (repeatable)")
    parser.add_argument("--apt-numeric", action="store_true",
                        help="also drop numpy, scipy, matplotlib (and its dependencies) and PyYAML: "
                             "apt's python3-* packages, whose numpy apt's ROS message types are built against")
    args = parser.parse_args(argv)
    excludes = frozenset(normalise(n) for n in args.exclude) | (APT_NUMERIC if args.apt_numeric else frozenset())
    try:
        kept = filter_lock(args.lock.read_text(), excludes)
    except (OSError, ValueError) as exc:
        print(f"filter_lock: {args.lock}: {exc}", file=sys.stderr)
        return 1
    out = (f"# Generated by docker/filter_lock.py from {args.lock.name}: the lock without the PyPI\n"
           "# ROS 2 wheels and colcon (apt ROS provides them). Do not edit.\n" + "\n".join(kept) + "\n")
    if args.output:
        args.output.write_text(out)
    else:
        sys.stdout.write(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
