"""Every auv_interfaces type imports and survives a serialise/deserialise round trip."""
from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from rclpy.serialization import deserialize_message, serialize_message

SHARE = Path(get_package_share_directory("auv_interfaces"))
MSGS = sorted(p.stem for p in (SHARE / "msg").glob("*.msg"))
SRVS = sorted(p.stem for p in (SHARE / "srv").glob("*.srv"))
ACTIONS = sorted(p.stem for p in (SHARE / "action").glob("*.action"))


def _fill(msg, depth: int = 0, seed: int = 1):
    """Set every field of ``msg`` to a non-default value (recursively), deterministically."""
    for i, (name, typ) in enumerate(msg.get_fields_and_field_types().items()):
        k = seed + i + 1
        cur = getattr(msg, name)
        if typ in ("double", "float"):
            setattr(msg, name, 0.5 * k)
        elif typ.startswith(("int", "uint")) or typ in ("octet", "byte"):
            setattr(msg, name, k % 7 + 1)
        elif typ == "boolean":
            setattr(msg, name, True)
        elif typ == "string":
            setattr(msg, name, f"value_{k}")
        elif typ.startswith("double[") or typ.startswith("float["):  # fixed-size array
            setattr(msg, name, np.arange(len(cur), dtype=float) + k)
        elif typ.startswith("sequence<"):
            inner = typ[len("sequence<"):-1]
            if inner in ("double", "float"):
                setattr(msg, name, [0.25 * k, 1.5 * k])
            elif inner.startswith(("int", "uint")):
                setattr(msg, name, [k, k + 1, k + 2])
            elif inner == "string":
                setattr(msg, name, ["a", "b"])
            elif "/" in inner and depth < 4:
                pkg, _, typename = inner.partition("/")
                cls = getattr(importlib.import_module(f"{pkg}.msg"), typename.split("/")[-1])
                setattr(msg, name, [_fill(cls(), depth + 1, k), _fill(cls(), depth + 1, k + 3)])
        elif "/" in typ and depth < 4:
            _fill(cur, depth + 1, k)
    return msg


def _roundtrip(cls):
    original = _fill(cls())
    data = serialize_message(original)
    back = deserialize_message(data, cls)
    assert back == original, f"{cls.__name__} changed in a serialise/deserialise round trip"
    assert back != cls(), f"{cls.__name__}: the filled message equals the default one (filler broken)"


def test_all_interface_files_are_listed():
    assert {"Route", "Task", "SonarContacts", "ObstacleTracks", "MissionStatus", "ReplanFlag",
            "PathReport"} <= set(MSGS)
    assert {"PlanRoute", "PlanPath"} <= set(SRVS)
    assert ACTIONS == ["ExecuteMission"]


@pytest.mark.parametrize("name", MSGS)
def test_message_roundtrip(name):
    _roundtrip(getattr(importlib.import_module("auv_interfaces.msg"), name))


@pytest.mark.parametrize("name", SRVS)
def test_service_roundtrip(name):
    srv = getattr(importlib.import_module("auv_interfaces.srv"), name)
    _roundtrip(srv.Request)
    _roundtrip(srv.Response)


@pytest.mark.parametrize("name", ACTIONS)
def test_action_roundtrip(name):
    action = getattr(importlib.import_module("auv_interfaces.action"), name)
    for part in (action.Goal, action.Result, action.Feedback):
        _roundtrip(part)


def test_responses_carry_error_codes():
    from auv_interfaces.srv import PlanPath, PlanRoute

    for srv in (PlanRoute, PlanPath):
        fields = srv.Response.get_fields_and_field_types()
        assert fields["error_code"] == "uint8" and fields["error_msg"] == "string"
        assert srv.Response.SUCCESS == 0
