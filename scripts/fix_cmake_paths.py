#!/usr/bin/env python3
"""Rewrite the build machine's interpreter paths in the ROS wheels' exported CMake files.

The PyPI ``ros-*`` wheels were built under ``/opt/python/cp3XX-cp3XX``; their exported
``share/**/*.cmake`` files name that interpreter's include and site-packages directories,
which do not exist here. Without this fix, building ``auv_interfaces`` fails with
"includes non-existent path". Idempotent: run it after every ``pip install``.
"""
from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

_BUILD_PREFIX = re.compile(r"/opt/python/cp3\d+-cp3\d+")


def fix(prefix: Path) -> int:
    include = sysconfig.get_paths()["include"]
    purelib = sysconfig.get_paths()["purelib"]
    include_re = re.compile(_BUILD_PREFIX.pattern + r"/include/python3\.\d+")
    purelib_re = re.compile(_BUILD_PREFIX.pattern + r"/lib/python3\.\d+/site-packages")
    changed = 0
    for path in (prefix / "share").rglob("*.cmake"):
        text = path.read_text(errors="surrogateescape")
        if "/opt/python/" not in text:
            continue
        new = purelib_re.sub(purelib, include_re.sub(include, text))
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed += 1
    return changed


if __name__ == "__main__":
    n = fix(Path(sys.prefix))
    print(f"fix_cmake_paths: rewrote {n} CMake file(s) under {sys.prefix}/share")
