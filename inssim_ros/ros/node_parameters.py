"""The nodes' parameters on the rclpy side: declared from their table, checked as the command line's are, unknown
overrides refused, and rcl's reading of the command line in one line.

:mod:`inssim_ros.ros.parameters` checks a command line before rclpy is imported; this module applies the same
checks to what a node is actually given (its command line as rcl parsed it, or ``parameter_overrides`` from a
Python process), so that both ways refuse the same values with the same words.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping, Sequence

import rclpy
import rclpy.utilities
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from inssim_ros.process import ExitStatus
from inssim_ros.ros.node_process import prepare_node_process
from inssim_ros.ros.parameters import (
    TYPE_NAMES,
    Command,
    NodeInterface,
    ParameterSpec,
    settle,
    unknown_parameter_message,
    value_problem,
)


class ParameterError(ValueError):
    """A parameter the node cannot run with (``parameter``: its name); ``str()`` is the message."""

    def __init__(self, message: str, *, parameter: str) -> None:
        super().__init__(message)
        self.parameter = parameter


def descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
    """Read-only, described, with its range for numbers (what ``ros2 param describe`` shows)."""
    result = ParameterDescriptor(name=name, description=spec.description, read_only=True)
    if spec.range is not None and isinstance(spec.default, float):
        result.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                          to_value=float(spec.range[1]))]
    elif spec.range is not None:
        result.integer_range = [IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]))]
    return result


def ros_value(parameter: Parameter) -> object:
    """An rclpy Parameter's value as the checks take it (arrays as lists)."""
    value = parameter.value
    return value.tolist() if hasattr(value, "tolist") else list(value) if isinstance(value, tuple) else value


def declare_parameters(node: Node, interface: NodeInterface) -> dict[str, object]:
    """Declare every parameter of the table on ``node``; name -> value. ParameterError for a value rclpy refuses
    or :func:`~inssim_ros.ros.parameters.value_problem` finds wrong (type, finite, range, choices, topic, frame)."""
    values = {}
    for name, spec in interface.parameters.items():
        try:
            value = node.declare_parameter(name, spec.default, descriptor(name, spec)).value
        except (InvalidParameterTypeException, InvalidParameterValueException):
            # The words of the command line's check for the value given (rclpy's own say less).
            given = getattr(node, "_parameter_overrides", {}).get(name)
            problem = None if given is None else value_problem(spec, ros_value(given), node_name=node.get_name(),
                                                               namespace=node.get_namespace())
            raise ParameterError(f"parameter {name}: {problem or f'expected {TYPE_NAMES[type(spec.default)]}'}",
                                 parameter=name) from None
        problem = value_problem(spec, value, node_name=node.get_name(), namespace=node.get_namespace())
        if problem is not None:
            raise ParameterError(f"parameter {name}: {problem}", parameter=name)
        values[name] = value
    return values


def check_overrides(node: Node, interface: NodeInterface, shared_parameters: Mapping[str, str],
                    info: Callable[[str], None]) -> None:
    """Overrides (command line, parameter files, ``parameter_overrides``) that name no parameter of the node: a
    ParameterError, unless they come only from a section for every node (``/**``) of a shared parameter file
    (``shared_parameters``: name -> file), which other nodes' keys share by convention: those are said to ``info``
    in one line."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps them here; it has no public accessor
    unknown = sorted(name for name in overrides if not interface.accepts(name))
    foreign = [name for name in unknown if name in shared_parameters]
    unknown = [name for name in unknown if name not in shared_parameters]
    if unknown:
        raise ParameterError(unknown_parameter_message(interface, unknown[0]), parameter=unknown[0])
    if foreign:
        files = ", ".join(sorted({shared_parameters[name] for name in foreign}))
        info(f"ignoring {', '.join(foreign)} from the /** section of {files}: not parameters of {interface.name}")


def ros_arguments_error(exc: Exception) -> str:
    """rcl's complaint about the command line, in one line."""
    text = " ".join(str(exc).split())
    if isinstance(exc, rclpy_implementation.UnknownROSArgsError):
        return f"--ros-args: unknown ROS arguments {text}"
    text = text.split(", at ")[0].removeprefix("Failed to parse ROS arguments: ")
    return f"--ros-args: {text}"


def rcl_refuses(program: str, argv: Sequence[str]) -> bool:
    """Whether rcl refuses the command line (said in one line on stderr): its own reading, behind
    :func:`~inssim_ros.ros.parameters.check_command`'s (call after the node process is prepared, before
    ``rclpy.init``)."""
    try:
        rclpy.utilities.remove_ros_args(list(argv))
    except (rclpy_implementation.RCLInvalidROSArgsError, rclpy_implementation.UnknownROSArgsError) as exc:
        print(f"{program}: error: {ros_arguments_error(exc)}", file=sys.stderr)
        return True
    return False


def init_rclpy(program: str, argv: Sequence[str]) -> bool:
    """``rclpy.init`` with the command line and no signal handlers of rclpy's (:mod:`inssim_ros.process` has
    them); False, with rcl's complaint in one line, when rcl will not start with these arguments (an enclave or a
    logging configuration it refuses)."""
    try:
        rclpy.init(args=list(argv), signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as exc:
        text = " ".join(str(exc).split()).split(", at ")[0]
        print(f"{program}: error: --ros-args: rcl cannot start with these arguments: {text}", file=sys.stderr)
        return False
    return True


def start_ros(interface: NodeInterface, program: str, argv: Sequence[str]) -> Command | int:
    """A node program's start, up to ``rclpy.init``: the command line read (``--help``, or refused: nothing of ROS
    started, :mod:`inssim_ros.ros.parameters`), the node process prepared (before any rcl call: the first one
    initializes rcutils logging), rcl's own reading behind ours, rclpy initialized. The command, or the exit
    status when the program ends there."""
    command = settle(interface, argv)
    if isinstance(command, int):
        return command
    prepare_node_process()
    if rcl_refuses(program, argv) or not init_rclpy(program, argv):
        return ExitStatus.BAD_INPUT
    return command
