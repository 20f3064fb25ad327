"""describe_startup_error: the one-line refusal text of auv_path_planner.node_main.run_node."""
from __future__ import annotations

from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.parameter import Parameter

from auv_path_planner.core.scenario import ScenarioError
from auv_path_planner.node_main import describe_startup_error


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
    assert describe_startup_error(ScenarioError("")) == "ScenarioError"
