"""The nodes' command lines and parameters, checked before rclpy is imported (standard library and PyYAML only).

``inssim_node`` and ``inssim_filter_node`` take their settings the ROS 2 way: ``--ros-args`` and, up to ``--`` or
the end, ``-p name:=value``, ``--params-file FILE``, ``-r from:=to`` and rcl's logging flags (:data:`VALUE_FLAGS`,
:data:`SWITCHES`). :func:`check_command` reads such a command line as rcl will, and refuses, each with one line
naming the argument, the parameter or the file (:class:`CommandLineError`):

- anything outside ``--ros-args`` but ``-h``/``--help`` (the nodes define no other argument), and anything inside
  that is not a ROS argument;
- a ``-p`` rule that is not ``[node:]name:=value``, a remap rule rcl would refuse or warn about, a log level that is
  none;
- a parameter file that is not UTF-8 YAML shaped like a ROS 2 parameter file (``NODE: {ros__parameters: {...}}``,
  namespaces as enclosing keys or in the name, ``/**`` and ``*`` as wildcards), or holds what rcl's parser refuses
  (an alias, a key without a value, a list of mixed types): rcl's own ``[ERROR]`` lines never appear;
- a parameter the node does not have (from ``-p`` or from a section naming the node; keys of a section for every
  node, ``/**``, belong to other nodes by convention and are left to the node's info line), and a value of the
  wrong type (typed as rcl types it: ``:=1`` is an integer, ``:=1.0`` a double, ``:=nan`` a double), not finite,
  out of its range, not one of its choices, or an invalid topic name (rcl's rules, ``~`` and substitutions
  expanded for the node's name and namespace) or frame id.

The same value checks (:func:`value_problem`) apply to the values the nodes declare, so that a node created in a
Python process (``parameter_overrides``) refuses what its command line would. The tables (:data:`SIMULATOR`,
:data:`FILTER`) are the nodes' parameters: the nodes declare them, ``--help`` lists them (:func:`help_text`).
"""

from __future__ import annotations

import ast
import difflib
import importlib.util
import math
import re
import sys
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import yaml

ROS_ARGS = "--ros-args"
END_OF_ROS_ARGS = "--"
HELP_FLAGS = ("-h", "--help")
# rcl's ROS arguments (Jazzy): flags taking one value, and switches.
VALUE_FLAGS = {"-p": "param", "--param": "param", "-r": "remap", "--remap": "remap", "--params-file": "params_file",
               "-e": "enclave", "--enclave": "enclave", "--log-level": "log_level",
               "--log-config-file": "log_config_file", "--log-file-name": "log_file_name"}
SWITCHES = ("--enable-rosout-logs", "--disable-rosout-logs", "--enable-stdout-logs", "--disable-stdout-logs",
            "--enable-external-lib-logs", "--disable-external-lib-logs")
LOG_LEVELS = ("debug", "info", "warn", "error", "fatal", "unset")
PARAMETERS_KEY = "ros__parameters"
QOS_OVERRIDE_PREFIX = "qos_overrides."
ASSIGN = ":="
MAX_TOPIC_LENGTH = 255 - 8  # rmw: RMW_TOPIC_MAX_NAME_LENGTH, less the DDS prefix ("rt/" ...)
_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_TOKEN_RE = re.compile(_TOKEN)
# -p [node:]name:=value: rcl's lexer takes a node name token, and a name of tokens joined by '.' or '/'.
_PARAMETER_RULE = re.compile(rf"(?:(?P<node>{_TOKEN}):)?(?P<name>{_TOKEN}(?:[./]+{_TOKEN})*){ASSIGN}(?P<value>.*)",
                             re.DOTALL)
_REMAP_RULE = re.compile(rf"(?:(?P<node>{_TOKEN}):)?(?P<match>[^:]+){ASSIGN}(?P<replacement>.*)", re.DOTALL)
NAMESPACE_REMAP = "__ns"
NODE_REMAPS = ("__node", "__name")


class Kind(Enum):
    """What a string parameter names, beyond being a string."""

    TEXT = "text"
    TOPIC = "topic"  # a ROS topic name (rcl's rules)
    TOPIC_OR_EMPTY = "topic or empty"  # ... or "" (off, or the default)
    FRAME = "frame"  # a tf2 frame id


@dataclass(frozen=True)
class ParameterSpec:
    """A node parameter: default (its type is the parameter's), description, range for numbers (inclusive), what a
    string names, and the values it may take."""

    default: object
    description: str
    range: tuple[float, float] | None = None
    kind: Kind = Kind.TEXT
    choices: tuple[str, ...] = ()


TYPE_NAMES = {bool: "true or false", int: "an integer", float: "a double (with a decimal point)", str: "a string"}
# Parameters rclpy declares on every node.
BUILT_IN_PARAMETERS = {
    "use_sim_time": ParameterSpec(False, "take the time from /clock (rclpy's)"),
    "start_type_description_service": ParameterSpec(True, "offer the type description service (rclpy's)"),
}


@dataclass(frozen=True)
class NodeInterface:
    """What a node program takes: its node name, parameters, the module whose docstring is its ``--help``, and
    whether rclpy's QoS overrides (``qos_overrides./topic.publisher.reliability``) apply to it."""

    name: str
    parameters: Mapping[str, ParameterSpec]
    module: str
    qos_overrides: bool = False

    def spec(self, name: str) -> ParameterSpec | None:
        """The parameter's spec (built-in ones included), or None when the node has no such parameter."""
        return self.parameters.get(name) or BUILT_IN_PARAMETERS.get(name)

    def accepts(self, name: str) -> bool:
        """Whether ``name`` is a parameter of the node (its own, rclpy's, or a QoS override where they apply)."""
        return self.spec(name) is not None or (self.qos_overrides and name.startswith(QOS_OVERRIDE_PREFIX))


# The simulator's parameters (inssim_ros.ros.node declares them). Topic defaults: inssim_ros.ros.messages'
# DEFAULT_TOPICS, IMU_TOPIC_RAW; "/inssim/progress": inssim_ros.ros.progress.PROGRESS_TOPIC (a test checks both).
SIMULATOR_PARAMETERS: dict[str, ParameterSpec] = {
    "scenario": ParameterSpec("", "scenario YAML file (empty: the packaged default scenario)"),
    "seed": ParameterSpec(-1, "random seed (-1: the scenario's seed)", (-1, 2**31 - 1)),
    "realtime_factor": ParameterSpec(1.0, "simulated seconds per wall second (0: as fast as subscribers allow: "
                                     "acknowledged windows, or pace_topic)", (0.0, 1000.0)),
    "publish_clock": ParameterSpec(False, "publish /clock (before the data it covers)"),
    "start_time": ParameterSpec(-1.0, "stamp of t = 0 in seconds since 1970 (negative: the wall clock at start)",
                                (-1.0, 4.0e9)),
    "truth_rate_hz": ParameterSpec(0.0, "ground-truth odometry rate, dividing the IMU rate (0: the IMU rate)",
                                   (0.0, 10000.0)),
    "publish_orientation": ParameterSpec(False, "fill the Imu orientation with the true attitude (topic imu/data)"),
    "wait_for_subscribers": ParameterSpec(0, "start once this many subscriptions exist on the IMU topic", (0, 1000)),
    "loop": ParameterSpec(False, "start the scenario again at its end (stamps keep increasing)"),
    "qos_depth": ParameterSpec(100, "publisher history depth (reliable, keep last; acknowledged windows set their "
                               "own)", (1, 100000)),
    "ack_window": ParameterSpec(5, "realtime_factor 0: epochs published between waits for every subscriber's "
                                "acknowledgement (or ahead of pace_topic). An acknowledgement means the sample is in "
                                "the subscriber's queue, not taken: lossless for a KEEP_ALL subscriber, and for a "
                                "keep-last one that keeps up when this is at most half its depth (ROS's default 10)",
                                (1, 10000)),
    "pace_topic": ParameterSpec("", "realtime_factor 0: follow the consumer's progress, the header stamps it "
                                "publishes on this topic (any stamped message; /inssim/progress with "
                                "inssim_ros.ros.api.report_progress), instead of acknowledgements: lossless for that "
                                "consumer however slow, given queues of ack_window epochs of each topic it takes; "
                                "other subscribers are not waited for", kind=Kind.TOPIC_OR_EMPTY),
    "allow_other_publishers": ParameterSpec(False, "start even if another node already publishes on this node's "
                                            "sensor or truth topics (their samples would mix)"),
    "imu_topic": ParameterSpec("", "IMU topic (empty: imu/data_raw, or imu/data with orientation)",
                               kind=Kind.TOPIC_OR_EMPTY),
    "gnss_fix_topic": ParameterSpec("gnss/fix", "NavSatFix topic", kind=Kind.TOPIC),
    "gnss_velocity_topic": ParameterSpec("gnss/vel", "GNSS velocity topic (only with a fix)", kind=Kind.TOPIC),
    "gnss_velocity_frame": ParameterSpec("enu", "GNSS velocity frame: enu (ENU components, frame id enu_frame) or "
                                         "body (the antenna velocity in base_frame, FLU)", choices=("enu", "body")),
    "gnss_heading_topic": ParameterSpec("gnss/heading", "dual-antenna heading (Imu, orientation only; only with a fix "
                                        "and a gnss.heading block)", kind=Kind.TOPIC),
    "odometer_topic": ParameterSpec("odom/wheel", "wheel odometer Odometry (with an odometer block)", kind=Kind.TOPIC),
    "barometer_topic": ParameterSpec("barometer/pressure", "FluidPressure (with a barometer block)", kind=Kind.TOPIC),
    "magnetometer_topic": ParameterSpec("imu/mag", "MagneticField (with a magnetometer block)", kind=Kind.TOPIC),
    "truth_topic": ParameterSpec("ground_truth/odom", "ground-truth Odometry topic", kind=Kind.TOPIC),
    "publish_tf": ParameterSpec(False, "publish the truth's map -> base_link on /tf (base_link -> imu_link, gnss_link "
                                "are always on /tf_static)"),
    "tf_rate_hz": ParameterSpec(0.0, "rate of /tf, dividing the IMU rate (0: the truth rate)", (0.0, 10000.0)),
    "imu_frame": ParameterSpec("imu_link", "frame id of the Imu messages", kind=Kind.FRAME),
    "gnss_frame": ParameterSpec("gnss_link", "frame id of the GNSS messages", kind=Kind.FRAME),
    "map_frame": ParameterSpec("map", "frame id of the truth pose", kind=Kind.FRAME),
    "base_frame": ParameterSpec("base_link", "child frame id of the truth (the vehicle)", kind=Kind.FRAME),
    "enu_frame": ParameterSpec("enu", "frame id of the ENU GNSS velocity (world-fixed axes, not rotated by filters)",
                               kind=Kind.FRAME),
    "odom_frame": ParameterSpec("odom", "frame id of the wheel odometer's Odometry", kind=Kind.FRAME),
    "wheel_frame": ParameterSpec("wheel_link", "child frame id of the wheel odometer (the contact point)",
                                 kind=Kind.FRAME),
    "heading_frame": ParameterSpec("gnss_heading_link", "frame id of the heading (x along the antenna baseline)",
                                   kind=Kind.FRAME),
}
NHC_STD_MAX_MPS = 100.0  # a constraint looser than this constrains nothing a vehicle does
# The reference filter's parameters (inssim_ros.ros.filter_node declares them).
FILTER_PARAMETERS: dict[str, ParameterSpec] = {
    "scenario": ParameterSpec("", "scenario YAML file the simulator runs (empty: the packaged default scenario)"),
    "imu_topic": ParameterSpec("imu/data_raw", "IMU topic", kind=Kind.TOPIC),
    "gnss_fix_topic": ParameterSpec("gnss/fix", "NavSatFix topic", kind=Kind.TOPIC),
    "gnss_velocity_topic": ParameterSpec("gnss/vel", "GNSS velocity topic", kind=Kind.TOPIC),
    "output_topic": ParameterSpec("filter/odom", "Odometry topic of the estimate", kind=Kind.TOPIC),
    "use_gnss_velocity": ParameterSpec(True, "update with the GNSS velocity too"),
    "use_odometer": ParameterSpec(False, "update with the wheel odometer's speeds (the scenario's odometer block)"),
    "nhc_std_mps": ParameterSpec(0.0, "non-holonomic constraint's 1-sigma, m/s (0: no constraint)",
                                 (0.0, NHC_STD_MAX_MPS)),
    "use_heading": ParameterSpec(False, "update with the dual-antenna headings (the scenario's gnss.heading block)"),
    "odometer_topic": ParameterSpec("odom/wheel", "wheel odometer topic (nav_msgs/Odometry)", kind=Kind.TOPIC),
    "gnss_heading_topic": ParameterSpec("gnss/heading", "dual-antenna heading topic (sensor_msgs/Imu)",
                                        kind=Kind.TOPIC),
    "map_frame": ParameterSpec("map", "frame id of the estimated pose (ENU at the scenario's initial position)",
                               kind=Kind.FRAME),
    "base_frame": ParameterSpec("base_link", "child frame id of the estimate (the vehicle)", kind=Kind.FRAME),
    "qos_depth": ParameterSpec(1000, "subscription queue depth (reliable)", (1, 100000)),
    "progress_topic": ParameterSpec("", "publish the stamp of the last filtered epoch here (std_msgs/Header; empty: "
                                    "off)", kind=Kind.TOPIC_OR_EMPTY),
    "wait_for_subscribers": ParameterSpec(0, "subscribe to the inputs (so that a simulator waiting for it starts) "
                                          "only once this many subscriptions exist on output_topic, so that none "
                                          "misses the first estimates", (0, 1000)),
}
SIMULATOR = NodeInterface("inssim_node", SIMULATOR_PARAMETERS, "inssim_ros.ros.node", qos_overrides=True)
FILTER = NodeInterface("inssim_filter_node", FILTER_PARAMETERS, "inssim_ros.ros.filter_node")
INTERFACES = {interface.name: interface for interface in (SIMULATOR, FILTER)}


class CommandLineError(ValueError):
    """A command line the node cannot run with; ``str()`` is the whole message (without ``program: error:``)."""


# ---------------------------------------------------------------------------------------------------- values
_TRUE_WORDS = frozenset(("Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"))
_FALSE_WORDS = frozenset(("N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"))
_C_INTEGER = re.compile(r"[+-]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_C_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_C_HEX_FLOAT = re.compile(r"[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?")
_C_SPECIAL = re.compile(r"[+-]?(?:inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)", re.IGNORECASE)
_YAML_SPECIAL = {".nan": math.nan, ".NaN": math.nan, ".NAN": math.nan, ".inf": math.inf, ".Inf": math.inf,
                 ".INF": math.inf}
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1
STR_TAG = "tag:yaml.org,2002:str"


def _c_double(text: str) -> float | None:
    """``strtod`` of the whole text, None where it stops early or reports a range error (rcl then keeps a string)."""
    if _C_HEX_FLOAT.fullmatch(text):
        sign = -1.0 if text.startswith("-") else 1.0
        body = text.lstrip("+-")
        value = float.fromhex(body + ("p0" if "p" not in body.lower() else ""))
        return sign * value
    if _C_SPECIAL.fullmatch(text):
        return math.copysign(math.inf, -1.0 if text.startswith("-") else 1.0) if "inf" in text.lower() else math.nan
    if not _C_DECIMAL.fullmatch(text):
        return None
    value = float(text)
    mantissa_nonzero = any(c in "123456789" for c in re.split(r"[eE]", text)[0])
    if math.isinf(value) or (mantissa_nonzero and abs(value) < sys.float_info.min):
        return None  # ERANGE: overflow or underflow
    return value


def ros_scalar(text: str) -> bool | int | float | str:
    """A plain (unquoted) YAML scalar typed as rcl's parameter parser types it: a bool word, then ``strtoll`` base 0
    (``0x10`` and ``010`` are integers), then ``strtod`` (``1e3``, ``nan``, ``inf``) or ``.nan``/``.inf``, else a
    string."""
    if text in _TRUE_WORDS:
        return True
    if text in _FALSE_WORDS:
        return False
    if _C_INTEGER.fullmatch(text):
        sign = -1 if text.startswith("-") else 1
        body = text.lstrip("+-")
        base = 16 if body[:2] in ("0x", "0X") else 8 if body.startswith("0") and len(body) > 1 else 10
        value = sign * int(body[2:] if base == 16 else body, base)
        if INT64_MIN <= value <= INT64_MAX:
            return value
    special = _YAML_SPECIAL.get(text.lstrip("+-"))
    if special is not None:
        return -special if text.startswith("-") else special
    value = _c_double(text)
    return text if value is None else value


class _ParameterLoader(yaml.SafeLoader):
    """Composes YAML nodes, noting each scalar's explicit tag (``!!str 5`` is a string for rcl), and refuses
    aliases (rcl's parser does)."""

    def compose_node(self, parent, index):
        """A node; an alias is refused, a scalar keeps its explicit tag as ``explicit_tag``."""
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise _ShapeError(f"line {mark.line + 1}: an alias (*{self.peek_event().anchor}): ROS 2 parameter files "
                              "take none")
        event = self.peek_event()
        node = super().compose_node(parent, index)
        if isinstance(node, yaml.ScalarNode):
            node.explicit_tag = event.tag
        return node


class _ShapeError(Exception):
    """What is wrong with a YAML value or a parameter file's shape (the message, without the file)."""


def _line(node: yaml.Node) -> str:
    return f"line {node.start_mark.line + 1}"


def _typed(node: yaml.Node) -> object:
    """A YAML node's value as rcl types it: a scalar (:func:`ros_scalar`), or a list of one type (None: no value)."""
    if isinstance(node, yaml.ScalarNode):
        if node.style in ("'", '"') or getattr(node, "explicit_tag", None) in (STR_TAG, "!!str"):
            return node.value
        if node.value == "":
            raise _ShapeError(f"{_line(node)}: no value (an empty string is '')")
        return ros_scalar(node.value)
    if isinstance(node, yaml.SequenceNode):
        items = []
        for item in node.value:
            if not isinstance(item, yaml.ScalarNode):
                raise _ShapeError(f"{_line(item)}: a list may hold only values (true/false, numbers or strings), not "
                                  "lists or mappings")
            items.append(_typed(item))
        if len({type(item) for item in items}) > 1:
            raise _ShapeError(f"{_line(node)}: a list's values must all be of one type (booleans, integers, doubles or "
                              "strings)")
        return items
    raise _ShapeError(f"{_line(node)}: a mapping is not a parameter value")


def describe_value(value: object) -> str:
    """A parameter value as a message shows it, with its ROS type."""
    if value is None:
        return "no value"
    if isinstance(value, bool):
        return f"the boolean {'true' if value else 'false'}"
    if isinstance(value, int):
        return f"the integer {value}"
    if isinstance(value, float):
        return f"the double {value!r}"
    if isinstance(value, str):
        return f"the string {value!r}"
    if isinstance(value, list | tuple):
        return f"the list {list(value)!r}" if value else "an empty list"
    return repr(value)


# ---------------------------------------------------------------------------------------------------- names
def _substitution_problem(name: str) -> str | None:
    """rcl_validate_topic_name's rules before expansion (the characters, braces, tilde), or None."""
    if not name:
        return "topic name must not be empty"
    if name[0].isdigit():
        return "topic name must not start with a number"
    if name.endswith("/"):
        return "topic name must not end with a forward slash"
    in_braces, opened = False, 0
    for index, char in enumerate(name):
        if char == "{":
            if in_braces:
                return "substitution name must not contain characters other than alphanumerics or '_'"
            in_braces, opened = True, index
        elif char == "}":
            if not in_braces:
                return "topic name must not have unmatched (unbalanced) curly braces '{}'"
            in_braces = False
            if name[opened + 1: opened + 2].isdigit():
                return "substitution name must not start with a number"
        elif (char.isascii() and (char.isalnum() or char == "_")) or (char in "/~" and not in_braces):
            continue
        elif in_braces:
            return "substitution name must not contain characters other than alphanumerics or '_'"
        else:
            return "topic name must not contain characters other than alphanumerics, '_', '~', '{', or '}'"
    if in_braces:
        return "topic name must not have unmatched (unbalanced) curly braces '{}'"
    if "~" in name[1:]:
        return "topic name must not have tilde '~' unless it is the first character"
    return None


def _full_name_problem(name: str) -> str | None:
    """rmw_validate_full_topic_name's rules (an expanded name), or None."""
    if not name.startswith("/"):
        return "topic name must be absolute (begin with '/')"
    if len(name) > 1 and name.endswith("/"):
        return "topic name must not end with a forward slash"
    if "//" in name:
        return "topic name must not contain repeated '/'"
    if any(not (c.isascii() and (c.isalnum() or c in "_/")) for c in name):
        return "topic name must not contain characters other than alphanumerics, '_', or '/'"
    if any(token[:1].isdigit() for token in name.split("/")):
        return "topic name must not have a token that starts with a number"
    if len(name) > MAX_TOPIC_LENGTH:
        return f"topic name must not be longer than {MAX_TOPIC_LENGTH} characters (rmw's limit), got {len(name)}"
    return None


def expand_topic_name(name: str, node_name: str, namespace: str) -> str:
    """rcl_expand_topic_name: ``~`` is the node's fully qualified name, ``{node}``, ``{ns}``, ``{namespace}`` are
    replaced, a relative name goes under the namespace. ValueError for an unknown substitution."""
    namespace = namespace if namespace.startswith("/") else "/" + namespace
    node_fqn = namespace.rstrip("/") + "/" + node_name
    if name.startswith("~"):
        name = node_fqn + name[1:]
    values = {"node": node_name, "ns": namespace, "namespace": namespace}

    def substitute(match: re.Match) -> str:
        if match.group(1) not in values:
            raise ValueError(f"unknown substitution {match.group(0)}")
        return values[match.group(1)]

    name = re.sub(r"\{([^}]*)\}", substitute, name)
    return name if name.startswith("/") else namespace.rstrip("/") + "/" + name


def topic_name_problem(name: str, *, node_name: str, namespace: str = "/") -> str | None:
    """Why rcl would refuse ``name`` as a topic of node ``namespace/node_name`` (validation, expansion, the full
    name's rules), or None."""
    problem = _substitution_problem(name)
    if problem is not None:
        return problem
    try:
        expanded = expand_topic_name(name, node_name, namespace)
    except ValueError as exc:
        return str(exc)
    return _full_name_problem(expanded)


def frame_id_problem(frame_id: str) -> str | None:
    """Why ``frame_id`` is no tf2 frame id (empty, whitespace, a leading slash: tf2 refuses or strips those)."""
    if not frame_id or frame_id.startswith("/") or any(c.isspace() for c in frame_id):
        return "is not a frame id (tf2 needs a non-empty name without spaces or a leading '/')"
    return None


def value_problem(spec: ParameterSpec, value: object, *, node_name: str, namespace: str = "/") -> str | None:
    """What is wrong with ``value`` for a parameter of this spec (type, finite, range, choices, topic or frame), or
    None."""
    expected = type(spec.default)
    if type(value) is not expected:
        hint = ""
        if expected is float and type(value) is int:
            hint = f" (write {value}.0)"
        elif expected is str and isinstance(value, bool | int | float):
            hint = " (quote it to make it a string: name:=\"'...'\")"
        return f"expected {TYPE_NAMES[expected]}, not {describe_value(value)}{hint}"
    if expected is float and not math.isfinite(value):
        return f"expected a finite number, not {value!r}"
    if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
        return f"must be within [{spec.range[0]:g}, {spec.range[1]:g}], not {value!r}"
    if spec.choices and value not in spec.choices:
        return f"{value!r} is not one of {', '.join(spec.choices)}"
    if spec.kind in (Kind.TOPIC, Kind.TOPIC_OR_EMPTY) and (value or spec.kind is Kind.TOPIC):
        problem = topic_name_problem(value, node_name=node_name, namespace=namespace)
        if problem is not None:
            return f"{value!r} is not a valid ROS topic name ({problem})"
    if spec.kind is Kind.FRAME:
        problem = frame_id_problem(value)
        if problem is not None:
            return f"{value!r} {problem}"
    return None


def unknown_parameter_message(interface: NodeInterface, name: str, where: str = "") -> str:
    """``parameter NAME: unknown ...``: the one line for a parameter the node does not have."""
    close = difflib.get_close_matches(name, list(interface.parameters), n=1, cutoff=0.7)
    hint = f"; did you mean {close[0]}?" if close else ""
    return (f"parameter {name}: unknown to {interface.name}{where}{hint} (its parameters: "
            f"{', '.join(interface.parameters)}; --help describes them)")


# ---------------------------------------------------------------------------------------------------- files
@dataclass(frozen=True)
class Setting:
    """One value for a parameter on the command line: from ``-p`` (``source`` empty) or a parameter file section
    (``shared``: a section for every node, ``/**``)."""

    name: str
    value: object
    source: str = ""
    shared: bool = False
    line: int = 0

    def where(self) -> str:
        """`` (in FILE, line N)`` for a file's setting, nothing for ``-p``."""
        return f" (in {self.source}, line {self.line})" if self.source else ""


def section_pattern(keys: Sequence[str]) -> str:
    """The fully qualified node name (maybe with wildcards) of the keys enclosing a ``ros__parameters``."""
    pattern = "/".join(key.strip("/") for key in keys if key.strip("/"))
    return "/" + pattern


def section_matches(pattern: str, fully_qualified_name: str) -> bool:
    """Whether a section's node name (``/ns/node``, ``/**``, ``/**/node``, ``/*``) names this node, as rcl matches
    them (``*`` one name token, ``**`` any number of them)."""
    regex = ""
    for token in pattern.strip("/").split("/"):
        regex += "(?:/[^/]+)*" if token == "**" else "/[^/]+" if token == "*" else "/" + re.escape(token)
    return re.fullmatch(regex, fully_qualified_name) is not None


def _is_wildcard(pattern: str) -> bool:
    """A section for every node (``/**``, ``/*``): by convention a shared file's keys there are other nodes' too."""
    return all(token in ("*", "**") for token in pattern.strip("/").split("/"))


def _node_key_problem(key: str) -> str | None:
    tokens = [token for token in key.strip("/").split("/") if token]
    if not tokens or "//" in key:
        return "is not a node name"
    for token in tokens:
        if token not in ("*", "**") and not _TOKEN_RE.fullmatch(token):
            return ("is not a node name or namespace (letters, digits and '_', not starting with a digit; '*' and "
                    "'**' as wildcards)")
    return None


def _walk_sections(node: yaml.Node, keys: list[str]) -> Iterator[tuple[str, yaml.MappingNode]]:
    """``(node name pattern, parameters mapping)`` of each ``ros__parameters`` under ``node``."""
    if not isinstance(node, yaml.MappingNode):
        raise _ShapeError(f"{_line(node)}: expected a node name, a namespace or {PARAMETERS_KEY} here")
    names = [key.value for key, _ in node.value if isinstance(key, yaml.ScalarNode)]
    for key, value in node.value:
        if not isinstance(key, yaml.ScalarNode):
            raise _ShapeError(f"{_line(key)}: a key must be a name")
        if key.value == PARAMETERS_KEY:
            if not keys:
                raise _ShapeError(f"{_line(key)}: {PARAMETERS_KEY} needs a node name above it")
            if len(names) > 1:
                other = next(name for name in names if name != PARAMETERS_KEY)
                raise _ShapeError(f"{_line(key)}: {other!r} beside {PARAMETERS_KEY} (rcl takes nothing else under a "
                                  "node name)")
            if isinstance(value, yaml.ScalarNode) and value.value == "" and value.style is None:
                raise _ShapeError(f"{_line(key)}: {PARAMETERS_KEY} holds nothing (rcl refuses a key without a value; "
                                  f"{PARAMETERS_KEY}: {{}} for no parameters)")
            if not isinstance(value, yaml.MappingNode):
                raise _ShapeError(f"{_line(value)}: {PARAMETERS_KEY} must hold name: value entries")
            yield section_pattern(keys), value
            continue
        problem = _node_key_problem(key.value)
        if problem is not None:
            raise _ShapeError(f"{_line(key)}: {key.value!r} {problem}")
        if isinstance(value, yaml.ScalarNode):
            raise _ShapeError(f"{_line(key)}: {key.value}: {value.value or 'nothing'} where a node name (or namespace) "
                              f"and its {PARAMETERS_KEY} belong")
        yield from _walk_sections(value, [*keys, key.value])


def _walk_parameters(node: yaml.MappingNode, prefix: str) -> Iterator[tuple[str, yaml.Node]]:
    """``(name, value node)`` of a parameters mapping; nested mappings join their names with '.' (as rcl does)."""
    for key, value in node.value:
        if not isinstance(key, yaml.ScalarNode) or key.value == "":
            raise _ShapeError(f"{_line(key)}: a parameter name must be a name")
        name = prefix + key.value
        if isinstance(value, yaml.MappingNode):
            yield from _walk_parameters(value, name + ".")
        else:
            yield name, value


def read_parameter_file(path: str, interface: NodeInterface, fully_qualified_name: str) -> list[Setting]:
    """The settings a parameter file makes for this node (sections naming it; ``shared`` those for every node),
    after checking the whole file is one rcl reads. CommandLineError naming the file (and line) otherwise."""
    from inssim_ros.core.scenario.fields import ScenarioError, parse_yaml_text, read_text_file

    example = (f"expected {interface.name}: {{{PARAMETERS_KEY}: {{name: value, ...}}}}, or /**: for every node")
    try:
        text = read_text_file(path, what="parameter file")
        data = parse_yaml_text(text, source=path)  # the syntax, duplicate keys, nesting, as for every YAML file read
    except ScenarioError as exc:
        raise CommandLineError(str(exc)) from None
    if not isinstance(data, dict) or not data:
        raise CommandLineError(f"{path}: not a ROS 2 parameter file ({example})")
    settings = []
    try:
        root = yaml.compose(text, Loader=_ParameterLoader)
        sections = list(_walk_sections(root, []))
        if not sections:
            raise _ShapeError(f"no {PARAMETERS_KEY} in it")
        for pattern, body in sections:
            ours = section_matches(pattern, fully_qualified_name)
            for name, value_node in _walk_parameters(body, ""):
                value = _typed(value_node)  # every section's: rcl reads the whole file for every node
                if ours:
                    settings.append(Setting(name, value, source=path, shared=_is_wildcard(pattern),
                                            line=value_node.start_mark.line + 1))
    except _ShapeError as exc:
        raise CommandLineError(f"{path}: not a ROS 2 parameter file: {exc} ({example})") from None
    return settings


# ---------------------------------------------------------------------------------------------------- command line
@dataclass
class Command:
    """A node's command line as rcl reads it: help asked for, the settings in the order rcl applies them (as given:
    the last wins), the node's name and namespace after remapping, and the parameter files read."""

    help: bool = False
    settings: list[Setting] = field(default_factory=list)
    node_name: str = ""
    namespace: str = "/"
    parameter_files: list[str] = field(default_factory=list)

    @property
    def fully_qualified_name(self) -> str:
        """``/namespace/node``."""
        return self.namespace.rstrip("/") + "/" + self.node_name

    def shared_parameters(self) -> dict[str, str]:
        """Names set only in sections for every node (``/**``), never in one naming this node: name -> file."""
        own = {s.name for s in self.settings if not s.shared}
        return {s.name: s.source for s in self.settings if s.shared and s.name not in own}

    def set_in(self, name: str | None) -> str:
        """`` (set in FILE)`` for the last parameter file that sets ``name`` for this node, else nothing."""
        sources = [s.source for s in self.settings if s.name == name and s.source]
        return f" (set in {sources[-1]})" if sources else ""


def _usage_hint(program: str) -> str:
    return (f"{program} takes ROS arguments only: {program} --ros-args -p name:=value ... --params-file FILE "
            f"(--help lists the parameters)")


def _unrecognized(program: str, arguments: list[str]) -> CommandLineError:
    yaml_files = [a for a in arguments if a.endswith((".yaml", ".yml")) and not a.startswith("-")]
    hint = (f"; a scenario is the parameter scenario: --ros-args -p scenario:={yaml_files[0]}, a parameter file "
            f"follows --ros-args --params-file") if yaml_files else ""
    return CommandLineError(f"unrecognized arguments: {' '.join(arguments)} ({_usage_hint(program)}{hint})")


def _remap_problem(rule: str) -> str | None:
    """What rcl would refuse (or warn about, and ignore) in ``-r [node:]from:=to``, or None."""
    match = _REMAP_RULE.fullmatch(rule)
    if match is None:
        return "expected [node:]from:=to"
    source, replacement = match.group("match"), match.group("replacement")
    if source == NAMESPACE_REMAP:
        tokens = replacement.strip("/").split("/") if replacement.strip("/") else []
        if not replacement.startswith("/") or "//" in replacement or not all(map(_TOKEN_RE.fullmatch, tokens)):
            return ("a namespace must be absolute (/ or /name/...), of names of letters, digits and '_' not starting "
                    "with a digit")
        return None
    if source in NODE_REMAPS:
        return None if _TOKEN_RE.fullmatch(replacement) else ("a node name is letters, digits and '_', not starting "
                                                              "with a digit")
    for side, name in (("from", source), ("to", replacement)):
        if "*" in name:
            return "rcl implements no wildcards in remap rules"
        if "{" in name or "}" in name:
            return f"{side}: substitutions are not allowed in remap rules"
        problem = _substitution_problem(name) or (None if name.startswith("~") else
                                                  _full_name_problem("/" + name.lstrip("/")))
        if problem is not None:
            return f"{side} {name!r}: {problem}"
    return None


def _log_level_problem(value: str) -> str | None:
    level = value.split(ASSIGN, 1)[1] if ASSIGN in value else value
    return None if level.lower() in LOG_LEVELS else f"expected [logger:=]level, a level one of {', '.join(LOG_LEVELS)}"


@dataclass
class _Rules:
    # In the order given (rcl applies them so: the last wins): (node, name, value text) of -p, or a file's path.
    settings: list[tuple[str | None, str, str] | str] = field(default_factory=list)
    remaps: list[tuple[str | None, str, str]] = field(default_factory=list)
    user: list[str] = field(default_factory=list)
    help: bool = False


def _split(argv: Sequence[str]) -> _Rules:
    """The ROS arguments' rules and the other arguments (:data:`VALUE_FLAGS`, :data:`SWITCHES`), checked for what
    rcl would refuse."""
    rules = _Rules()
    in_ros_args, index = False, 1
    while index < len(argv):
        token = argv[index]
        index += 1
        if token in HELP_FLAGS:
            rules.help = True
        elif token == ROS_ARGS:
            in_ros_args = True
        elif not in_ros_args:
            if token != END_OF_ROS_ARGS:
                rules.user.append(token)
        elif token == END_OF_ROS_ARGS:
            in_ros_args = False
        elif token in SWITCHES:
            continue
        elif token in VALUE_FLAGS:
            if index >= len(argv) or argv[index] in (ROS_ARGS, END_OF_ROS_ARGS):
                raise CommandLineError(f"{ROS_ARGS}: {token} needs a value after it "
                                       f"({_flag_form(VALUE_FLAGS[token])})")
            value = argv[index]
            index += 1
            _add_rule(rules, token, value)
        else:
            raise CommandLineError(f"{ROS_ARGS}: unknown ROS argument {token} (ROS arguments: -p name:=value, "
                                   "--params-file FILE, -r from:=to, --log-level LEVEL, ...; --help lists them)")
    return rules


def _flag_form(kind: str) -> str:
    return {"param": "[node:]name:=value", "remap": "[node:]from:=to", "params_file": "a YAML file",
            "log_level": "[logger:=]level", "enclave": "an enclave name", "log_config_file": "a file",
            "log_file_name": "a file name"}[kind]


def _add_rule(rules: _Rules, flag: str, value: str) -> None:
    kind = VALUE_FLAGS[flag]
    if kind == "param":
        match = _PARAMETER_RULE.fullmatch(value)
        if match is None:
            raise CommandLineError(f"{ROS_ARGS} {flag} {value}: expected {_flag_form(kind)} (the name of letters, "
                                   "digits, '_', '.' and '/', not starting with a digit)")
        rules.settings.append((match.group("node"), match.group("name"), match.group("value")))
    elif kind == "params_file":
        rules.settings.append(value)
    elif kind == "remap":
        problem = _remap_problem(value)
        if problem is not None:
            raise CommandLineError(f"{ROS_ARGS} {flag} {value}: {problem}")
        match = _REMAP_RULE.fullmatch(value)
        rules.remaps.append((match.group("node"), match.group("match"), match.group("replacement")))
    elif kind == "enclave" and not value.startswith("/"):
        raise CommandLineError(f"{ROS_ARGS} {flag} {value}: an enclave name must be absolute (begin with '/')")
    elif kind == "log_level":
        problem = _log_level_problem(value)
        if problem is not None:
            raise CommandLineError(f"{ROS_ARGS} {flag} {value}: {problem}")


def parameter_value(name: str, text: str) -> object:
    """The value of ``-p name:=text``, typed as rcl types it."""
    try:
        node = yaml.compose(text, Loader=_ParameterLoader)
    except yaml.YAMLError as exc:
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        raise CommandLineError(f"{ROS_ARGS} -p {name}:={text}: the value is not YAML ({problem})") from None
    except _ShapeError as exc:
        raise CommandLineError(f"{ROS_ARGS} -p {name}:={text}: {exc}") from None
    if node is None:
        raise CommandLineError(f"{ROS_ARGS} -p {name}:={text}: no value after := (an empty string is "
                               f"{name}:=\"''\")")
    try:
        return _typed(node)
    except _ShapeError as exc:
        raise CommandLineError(f"{ROS_ARGS} -p {name}:={text}: {str(exc).removeprefix('line 1: ')}") from None


def check_command(argv: Sequence[str], interface: NodeInterface) -> Command:
    """The node's command line (``argv[0]`` the program) read and checked (module docstring); CommandLineError
    with the one line otherwise. With ``--help`` anywhere nothing else is read."""
    rules = _split(argv)
    if rules.help:
        return Command(help=True, node_name=interface.name)
    if rules.user:
        raise _unrecognized(interface.name, rules.user)
    node_name, namespace = interface.name, "/"
    for node, source, replacement in rules.remaps:
        if node in (None, interface.name):
            if source == NAMESPACE_REMAP:
                namespace = replacement.rstrip("/") or "/"
            elif source in NODE_REMAPS:
                node_name = replacement
    command = Command(node_name=node_name, namespace=namespace,
                      parameter_files=[rule for rule in rules.settings if isinstance(rule, str)])
    for rule in rules.settings:
        if isinstance(rule, str):
            command.settings += read_parameter_file(rule, interface, command.fully_qualified_name)
            continue
        node, name, text = rule
        value = parameter_value(name, text)
        if node in (None, interface.name, node_name):
            command.settings.append(Setting(name, value))
    for setting in command.settings:
        spec = interface.spec(setting.name)
        if spec is None:
            if not interface.accepts(setting.name) and not setting.shared:
                raise CommandLineError(unknown_parameter_message(interface, setting.name, setting.where()))
            continue
        problem = value_problem(spec, setting.value, node_name=node_name, namespace=namespace)
        if problem is not None:
            raise CommandLineError(f"parameter {setting.name}: {problem}{setting.where()}")
    return command


# ---------------------------------------------------------------------------------------------------- help
def _module_docstring(module: str) -> str:
    """A module's docstring, read from its source without importing it (the nodes' modules import rclpy)."""
    spec = importlib.util.find_spec(module)
    return ast.get_docstring(ast.parse(Path(spec.origin).read_text(encoding="utf-8"))) or ""


def help_text(interface: NodeInterface) -> str:
    """``--help``: usage, the node module's docstring, every parameter with its type, default and range, and how the
    command line is read."""
    lines = [f"usage: {interface.name} [--ros-args [-p name:=value] ... [--params-file FILE] ... [-r from:=to] ... "
             "[--]]", "", _module_docstring(interface.module), "",
             f"parameters (-p name:=value, or in a parameter file under {interface.name}: or /**: "
             f"{{{PARAMETERS_KEY}: {{name: value}}}}):"]
    for name, spec in interface.parameters.items():
        facts = [TYPE_NAMES[type(spec.default)].split(" (")[0], f"default {_ros_literal(spec.default)}"]
        if spec.range is not None:
            facts.append(f"within [{spec.range[0]:g}, {spec.range[1]:g}]")
        if spec.choices:
            facts.append(f"one of {', '.join(spec.choices)}")
        if spec.kind is not Kind.TEXT:
            facts.append(spec.kind.value.replace("topic", "a topic name").replace("frame", "a frame id"))
        lines.append(f"  {name} ({'; '.join(facts)}): {spec.description}")
    if interface.qos_overrides:
        lines.append(f"  {QOS_OVERRIDE_PREFIX}TOPIC.publisher.POLICY: rclpy's QoS overrides of a publisher "
                     "(reliability, durability, history, depth, ...)")
    lines += ["", textwrap.fill(
        "ROS arguments (after --ros-args, up to --): -p/--param [node:]name:=value, --params-file FILE, -r/--remap "
        "from:=to (also __ns:=/NAMESPACE, __node:=NAME), --log-level [logger:=]LEVEL, -e/--enclave NAME, "
        f"--log-config-file FILE, --log-file-name NAME, {', '.join(SWITCHES)}. Values are typed as rcl types them "
        "(1 an integer, 1.0 a double, true a boolean, '1' a string). Anything else on the command line, a parameter "
        "the node does not have, or a value of the wrong type, not finite, out of range or not a valid topic or "
        "frame name is refused with one line and exit status 2, before the node starts. Exit status 0 at the end "
        "of the run, 130/143 after SIGINT/SIGTERM, 1 for a failure while running.", width=115)]
    return "\n".join(lines)


def _ros_literal(value: object) -> str:
    """A default as a parameter file writes it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def settle(interface: NodeInterface, argv: Sequence[str]) -> Command | int:
    """The checked command line, or the exit status once ``--help`` is printed (0) or the error line (2)."""
    try:
        command = check_command(argv, interface)
    except CommandLineError as exc:
        print(f"{interface.name}: error: {exc}", file=sys.stderr)
        return 2
    if command.help:
        print(help_text(interface))
        return 0
    return command


def preflight(program: str, argv: Sequence[str]) -> int | None:
    """For :mod:`inssim_ros.process`, before the node's module (and rclpy) is imported: the exit status when the
    command line ends the program here (help, or refused), else None."""
    result = settle(INTERFACES[program], argv)
    return result if isinstance(result, int) else None
