"""describe_startup_error: the one-line refusal text of auv_common.node_main.run_node."""
from __future__ import annotations

from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from auv_common.node_main import describe_startup_error


class _BadFile(Exception):
    """A node's own ``fatal`` start-up error type (a bad scenario file, ...)."""


def test_value_exception_is_reduced_to_the_reason_naming_the_parameter():
    exc = InvalidParameterValueException(
        "population", -3, "Parameter population out of range. Min: 2, Max: 1000, value: -3")
    assert describe_startup_error(exc) == "population out of range. Min: 2, Max: 1000, value: -3"


def test_value_exception_whose_reason_omits_the_name_gets_it_prefixed():
    exc = InvalidParameterValueException("speed", 0.0, "must be positive")
    assert describe_startup_error(exc) == "speed: must be positive"


def test_type_exception_names_parameter_value_and_types():
    exc = InvalidParameterTypeException(Parameter("speed", value="abc"), Parameter.Type.DOUBLE)
    text = describe_startup_error(exc)
    assert text.startswith("speed: 'abc' is a STRING, expecting type '")
    assert "DOUBLE" in text and "\n" not in text


def test_other_errors_keep_their_text_on_one_line():
    assert describe_startup_error(ValueError("keep: must be\n in [0, population)")) == \
        "keep: must be in [0, population)"
    assert describe_startup_error(_BadFile("")) == "_BadFile"


class _SpinFails:
    """An executor whose spin raises as rclpy's does when a take races the shutdown;
    ``shutdown_after`` [s]: the default context is shut down that long after (None: never)."""

    def __init__(self, shutdown_after):
        self.shutdown_after = shutdown_after

    def add_node(self, node):
        pass

    def spin(self):
        import threading

        import rclpy
        if self.shutdown_after is not None:
            threading.Timer(self.shutdown_after, rclpy.try_shutdown).start()
        raise RuntimeError("Unable to convert call argument '0' to Python object")

    def shutdown(self, timeout_sec=None):
        return True


def _run(shutdown_after):
    import rclpy
    from auv_common.node_main import run_node
    return run_node(lambda: rclpy.create_node("node_main_test"), [], name="node_main_test",
                    executor=lambda node: _SpinFails(shutdown_after))


def test_a_spin_error_that_the_shutdown_follows_is_the_shutdown():
    """SIGINT/SIGTERM: the take can fail before rclpy's signal thread marks the context shut
    down; run_node then ends cleanly (0) instead of printing a traceback."""
    assert _run(0.1) == 0


def test_a_spin_error_without_a_shutdown_is_raised(monkeypatch):
    import pytest

    import auv_common.node_main as nm
    monkeypatch.setattr(nm, "SHUTDOWN_GRACE", 0.2)
    with pytest.raises(RuntimeError, match="Unable to convert"):
        _run(None)


def test_rcl_argument_errors_lose_the_rcl_source_locations():
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    exc = _rclpy.RCLError("failed to initialize rcl: Couldn't parse params file: '--params-file /x.yaml'. "
                          "Error: Error opening YAML file, at /project/src/parser.c:271, at /project/src/rcl/arguments.c:415")
    assert describe_startup_error(exc) == \
        "Couldn't parse params file: '--params-file /x.yaml'. Error: Error opening YAML file"
    assert describe_startup_error(_rclpy.UnknownROSArgsError("['--bogus']")) == "unknown ROS arguments ['--bogus']"
