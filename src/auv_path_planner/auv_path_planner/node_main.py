"""The Jazzy ``main()`` shared by the nodes of this package and of the packages that depend on it
(``auv_obstacle_sim``, ``auv_mission_manager``).

A start-up error the user caused - a parameter out of its range, of the wrong type, an unknown
string value (``ValueError`` raised by a node's config), or a ``fatal`` exception type the node
names (e.g. a bad scenario file) - is logged as ONE line naming the parameter and the process
exits with code 2, instead of a Python traceback. rows N11-N13 of docs/reliability.md.
"""
from __future__ import annotations

import re
from typing import Callable

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

#: Exit code of a node refused at start-up (bad parameter / bad input file).
EXIT_BAD_PARAMETER = 2

_VALUE_RE = re.compile(r"^Invalid parameter value \((?P<value>.*)\) for parameter\. "
                       r"Reason: (?:Parameter )?(?P<reason>.*): (?P<name>[^:]+)$", re.S)
_TYPE_RE = re.compile(r"^Trying to set parameter '(?P<name>[^']*)' to '(?P<value>.*)' of type "
                      r"'(?P<got>\w+)', expecting type '(?:Type\.)?(?P<want>\w+)'", re.S)


def describe_startup_error(exc: BaseException) -> str:
    """One line for a start-up error, in the user's terms (the parameter name, its value).

    ``Invalid parameter value (-3) for parameter. Reason: Parameter population out of range.
    Min: 2, Max: 5000, value: -3: population`` becomes ``population out of range. Min: 2,
    Max: 5000, value: -3``; a type error becomes ``speed: 'abc' is a STRING, expecting type
    'DOUBLE'``. Any other exception: its text, on one line.
    """
    text = " ".join(str(exc).split())
    if isinstance(exc, InvalidParameterValueException):
        m = _VALUE_RE.match(text)
        if m:
            reason = m.group("reason")
            name = m.group("name")
            return reason if name in reason else f"{name}: {reason}"
    if isinstance(exc, InvalidParameterTypeException):
        m = _TYPE_RE.match(text)
        if m:
            return (f"{m.group('name')}: '{m.group('value')}' is a {m.group('got')}, "
                    f"expecting type '{m.group('want')}'")
    return text or type(exc).__name__


def run_node(factory: Callable[[], Node], args=None, *, name: str, num_threads: int | None = None,
             fatal: tuple[type[BaseException], ...] = (), fatal_prefix: str = "") -> int:
    """rclpy.init, build the node, spin it under an executor, shut down cleanly.

    Args:
        factory: builds the node (its constructor declares and validates the parameters).
        args: command-line arguments for ``rclpy.init`` (``--ros-args -p name:=value``).
        name: the executable/node name, used as the logger name of the refusal line.
        num_threads: executor threads: 1 is a SingleThreadedExecutor (for a node whose callbacks
            share one mutually exclusive group: the same order, less CPU per callback), else a
            MultiThreadedExecutor (None: rclpy's default thread count).
        fatal: further exception types that refuse the start-up (printed with ``fatal_prefix``).
        fatal_prefix: text before the message of a ``fatal`` exception (default ``bad input``).

    Returns:
        0 after a clean shutdown; exits the process with code 2 (``SystemExit``) when the node
        was refused at start-up: ``[FATAL] [...] [<name>]: bad parameter: <one line>``.
    """
    rclpy.init(args=args)
    node = None
    refusal = None
    try:
        try:
            node = factory()
        except fatal as exc:
            refusal = f"{fatal_prefix or 'bad input'}: {describe_startup_error(exc)}"
        except (ParameterException, ValueError) as exc:
            refusal = f"bad parameter: {describe_startup_error(exc)}"
        if refusal is None:
            executor = (SingleThreadedExecutor() if num_threads == 1
                        else MultiThreadedExecutor(num_threads=num_threads))
            executor.add_node(node)
            executor.spin()
        else:
            rclpy.logging.get_logger(name).fatal(refusal)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if refusal is not None:
        raise SystemExit(EXIT_BAD_PARAMETER)
    return 0
