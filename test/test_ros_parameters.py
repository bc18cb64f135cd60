"""The nodes' command lines as inssim_ros.ros.parameters reads them, before rclpy is imported, against rcl reading
the same: ``-p`` values typed alike, parameter files accepted (with the same values) or refused alike, topic names
valid (and expanded) alike, argument rules refused alike; where the check refuses what rcl would take, rcl's reading
is a mistake it would run with (listed, and asserted to be one). The tables agree with what the nodes use."""

from __future__ import annotations

import math

import pytest
import yaml
from conftest import REPO

from inssim_ros.ros import parameters as params
from inssim_ros.ros.parameters import FILTER, SIMULATOR, CommandLineError, check_command, help_text

# -p values that rcl takes: each typed as rcl types it (bool words, strtoll base 0, strtod, .nan/.inf, else text).
VALUE_TEXTS = ["nan", ".nan", "NaN", ".NAN", ".Nan", "inf", "-inf", ".inf", "-.inf", "+.inf", ".iNf", "infinity",
               "nan(1)", "1e3", "1E3", "1.5e-3", ".5", "5.", "1.e5", "+.5", "1e", "e3", "1e999", "1e-999", "0x1p3",
               "0x1.8", "0x10", "-0x10", "0X1F", "+010", "010", "08", "00", "-0", "+5", " 5", "1_000", "0b11", "0o7",
               "99999999999999999999", "-9223372036854775808", "9223372036854775808", "0xFFFFFFFFFFFFFFFF", "0x",
               "yes", "Y", "y", "n", "on", "off", "OFF", "true", "True", "TRUE", "tRue", "''", '"3"', "'nan'", "~",
               "null", "abc", "a b", "1:2", "1,2", "!!str 5", "[1, 2]", "[true, no]", "[a, '1']", "[1.5, 2.0]"]
REFUSED_BY_BOTH = ["", "'a'b", "[1, 2.0]", "[a, 1]", "{a: 1}", "|"]
# rcl sets no value for these (a parameter declared over them keeps None): the check refuses them.
NO_VALUE_FOR_RCL = ["#x", "[]"]

PARAMETER_FILES = {
    "typed": "n:\n  ros__parameters:\n    a: 1\n    b: nan\n    c: \"yes\"\n    d: Y\n    e: !!str 5\n    f: 1e3\n"
             "    g: [1, 2]\n    h: 0x1p3\n    i: 010\n    j: .NaN\n    k: 1_000\n    l: ~\n    m: null\n",
    "nested": "n:\n  ros__parameters:\n    q:\n      r:\n        s: 1\n",
    "block_scalar": "n:\n  ros__parameters:\n    a: |\n      text\n",
    "namespaced": "/ns:\n  n:\n    ros__parameters:\n      a: 1\n",
    "namespaced_in_the_name": "/ns/n:\n  ros__parameters:\n    a: 1\n",
    "every_node": "/**:\n  ros__parameters:\n    a: 1\n",
    "any_node_at_the_top": "/*:\n  ros__parameters:\n    a: 1\n",
    "this_node_anywhere": "/**/n:\n  ros__parameters:\n    a: 1\n",
    "two_nodes": "n:\n  ros__parameters:\n    a: 1\nm:\n  ros__parameters:\n    b: 1\n",
    "flow": "{n: {ros__parameters: {a: 1}}}\n",
    "empty_section": "n:\n  ros__parameters: {}\n",
    "lists": "n:\n  ros__parameters:\n    a: [true, yes, Y]\n    b: [x, \"1\"]\n",
    "dotted_name": "n:\n  ros__parameters:\n    q.r: 1\n",
    "alias": "n:\n  ros__parameters:\n    a: &A 1\n    b: *A\n",
    "bad_node_name": "n n:\n  ros__parameters:\n    a: 1\n",
    "node_name_digit": "5:\n  ros__parameters:\n    a: 1\n",
    "value_beside": "n:\n  ros__parameters:\n    a: 1\n  other: 3\n",
    "mapping_beside": "n:\n  ros__parameters:\n    a: 1\n  other:\n    x: 3\n",
    "no_section": "n:\n  a: 1\n",
    "null_value": "n:\n  ros__parameters:\n    a:\n",
    "null_section": "n:\n  ros__parameters:\n",
    "scalar_section": "n:\n  ros__parameters: 3\n",
    "mixed_list": "n:\n  ros__parameters:\n    a: [1, x]\n",
    "sequence_key": "n:\n  ros__parameters:\n    ? [a]\n    : 1\n",
}
# What rcl takes but the check refuses, as the mistakes they are.
MISTAKES_RCL_TAKES = {
    "empty": "# nothing\n",  # no parameters at all
    "duplicate": "n:\n  ros__parameters:\n    a: 1\n    a: 2\n",  # rcl keeps the last silently
    "two_documents": "n:\n  ros__parameters:\n    a: 1\n---\nn:\n  ros__parameters:\n    b: 2\n",
    "list_of_mappings": "n:\n  ros__parameters:\n    a: [{x: 1}]\n",  # rcl makes it a.x: [1]
    "nested_list": "n:\n  ros__parameters:\n    a: [[1]]\n",  # rcl flattens it to [1]
}
TOPIC_NAMES = ["imu", "/imu", "imu/data_raw", "~/x", "~", "~x", "{node}/x", "{ns}/x", "{namespace}/x", "/{ns}",
               "{bogus}", "a{b}", "{1}", "{a/b}", "{}", "a}", "{a", "a/~", "9fix", "a/9b", "a//b", "a/", "", "a b",
               "a.b", "a-b", "\u00e4", "_a", "a__b", "a/b_", "a" * 240, "a" * 300, "/" + "a" * 246, "/" + "a" * 247]
# Argument rules (after --ros-args); the check refuses exactly those rcl refuses.
RULES = [["-p", "a:=1"], ["-p", "seed=3"], ["-p", ":=3"], ["-p", "x:y:=3"], ["-p", "a b:=3"], ["-p", "9a:=1"],
         ["-p", "a-b:=1"], ["-p", "a/b:=1"], ["-p", "a.b:=1"], ["-p", "_a:=1"], ["-p", "a:b:c:=1"], ["-p", "~a:=1"],
         ["-p", "/**:a:=1"], ["-p", "qos_overrides./imu/data_raw.publisher.reliability:=best_effort"], ["-p"],
         ["-r", "a:=b"], ["-r", "/a:=~/b"], ["-r", "n:a:=b"], ["-r", "a:=9b"], ["-r", "a:={node}"], ["-r", "a"],
         ["-r", "a:=b c"], ["-r", "*:=x"], ["-r", "**:=x"], ["-r", "a/*:=b"], ["-r", "a:=b/"], ["-r", "a:=b//c"],
         ["-r", "a b:=c"], ["-r", "\u00e4:=c"], ["-r", "__ns:=/x"], ["-r", "__ns:=x"], ["-r", "__ns:=/"],
         ["-r", "__ns:=/a/"], ["-r", "__ns:=/9a"], ["-r", "n:__ns:=/a"], ["-r", "__node:=x"], ["-r", "__name:=x"],
         ["-r", "__node:=9x"], ["-r", "__node:=a.b"], ["--log-level", "debug"], ["--log-level", "WaRn"],
         ["--log-level", "x.y:=warn"], ["--log-level", "bogus"], ["--params-file"], ["--log-file-name", "a"],
         ["--enable-external-lib-logs"], ["--disable-rosout-logs"], ["--bogus"], ["hello"]]
TEST_NODE = params.NodeInterface("n", {}, "inssim_ros.ros.parameters")


def ros_value(parameter) -> object:
    """An rclpy Parameter's value as Python has it (None: not set)."""
    value = parameter.value
    return list(value) if isinstance(value, list | tuple) or hasattr(value, "tolist") else value


def same(a: object, b: object) -> bool:
    """Equal, of one type (bool is not int), NaN equal to NaN, lists item by item."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    if type(a) is not type(b):
        return False
    return (math.isnan(a) and math.isnan(b)) if isinstance(a, float) and math.isnan(a) else a == b


@pytest.fixture(scope="module")
def rcl_reads():
    """A function: a command line read by rcl (a context of its own) -> the overrides of the node /ns/n and of /n,
    or the exception rcl raised."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    def read(arguments: list[str]) -> tuple[dict, dict] | Exception:
        context = Context()
        try:
            rclpy.init(args=["x", "--ros-args", *arguments], context=context)
        except Exception as exc:  # rcl's refusal, whatever its class
            return exc
        try:
            found = []
            for namespace in ("/", "/ns"):
                node = Node("n", namespace=namespace, context=context)
                found.append({name: ros_value(p) for name, p in node._parameter_overrides.items()})
                node.destroy_node()
            return found[0], found[1]
        finally:
            rclpy.shutdown(context=context)

    return read


def test_command_line_values_are_typed_as_rcl_types_them(rcl_reads):
    """Every -p value of VALUE_TEXTS has rcl's type and value (1 an integer, 1.0 and nan doubles, yes a boolean,
    '1e999' a string: strtod's range error); those rcl refuses the check refuses; those rcl takes as no value at all
    (a comment, []) the check refuses too."""
    overrides, _ = rcl_reads([arg for i, text in enumerate(VALUE_TEXTS) for arg in ("-p", f"p{i}:={text}")])
    for i, text in enumerate(VALUE_TEXTS):
        assert same(params.parameter_value(f"p{i}", text), overrides[f"p{i}"]), (text, overrides[f"p{i}"])
    for text in REFUSED_BY_BOTH:
        assert isinstance(rcl_reads(["-p", f"p:={text}"]), Exception), text
        with pytest.raises(CommandLineError):
            params.parameter_value("p", text)
    for text in NO_VALUE_FOR_RCL:
        assert rcl_reads(["-p", f"p:={text}"])[0]["p"] is None, text
        if text != "[]":  # [] is an empty list here, which no parameter of the nodes takes
            with pytest.raises(CommandLineError, match="no value"):
                params.parameter_value("p", text)
    assert params.value_problem(SIMULATOR.parameters["seed"], params.parameter_value("seed", "[]"),
                                node_name="n") == "expected an integer, not an empty list"


@pytest.mark.parametrize("name", sorted(PARAMETER_FILES))
def test_parameter_files_are_read_as_rcl_reads_them(rcl_reads, tmp_path, name):
    """A parameter file rcl takes gives node n (at / and in /ns) exactly rcl's values; one rcl refuses (an alias, a
    key without a value, a mixed list, a value beside ros__parameters, a bad node name) is refused, naming it."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(PARAMETER_FILES[name])
    rcl = rcl_reads(["--params-file", str(path)])
    for index, fully_qualified_name in enumerate(("/n", "/ns/n")):
        try:
            mine = {s.name: s.value for s in params.read_parameter_file(str(path), TEST_NODE, fully_qualified_name)}
        except CommandLineError as exc:
            assert isinstance(rcl, Exception), (str(exc), rcl)
            assert str(exc).startswith(f"{path}: "), str(exc)
            continue
        assert not isinstance(rcl, Exception), (mine, rcl)
        assert mine.keys() == rcl[index].keys() and all(same(mine[k], rcl[index][k]) for k in mine), (mine, rcl)


@pytest.mark.parametrize("name", sorted(MISTAKES_RCL_TAKES))
def test_parameter_files_rcl_would_misread_are_refused(rcl_reads, tmp_path, name):
    """Files rcl takes but reads as nothing, or other than written (a key twice, two documents, a list of mappings
    or of lists): refused with one message naming the file."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(MISTAKES_RCL_TAKES[name])
    assert not isinstance(rcl_reads(["--params-file", str(path)]), Exception)
    with pytest.raises(CommandLineError, match=f"^{path}: "):
        params.read_parameter_file(str(path), TEST_NODE, "/n")


def test_topic_names_are_valid_and_expanded_as_rcl_has_them():
    """For each of TOPIC_NAMES, the node /ns/n can publish on it exactly when topic_name_problem finds nothing, on
    the name expand_topic_name gives."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from std_msgs.msg import Header

    context = Context()
    rclpy.init(args=["x"], context=context)
    try:
        node = Node("n", namespace="/ns", context=context)
        for name in TOPIC_NAMES:
            problem = params.topic_name_problem(name, node_name="n", namespace="/ns")
            try:
                publisher = node.create_publisher(Header, name, 1)
            except Exception:  # rclpy's refusal (InvalidTopicNameException, or ValueError for a substitution)
                assert problem is not None, name
                continue
            assert problem is None, (name, problem)
            assert publisher.topic_name == params.expand_topic_name(name, "n", "/ns"), name
            node.destroy_publisher(publisher)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("rule", RULES, ids=" ".join)
def test_argument_rules_are_refused_as_rcl_refuses_them(rule):
    """Each rule after --ros-args is refused (one line) exactly when rcl refuses it (remove_ros_args); a -p rule
    for a parameter the node does not have is another refusal, after its syntax."""
    import rclpy.utilities

    try:
        rclpy.utilities.remove_ros_args(["x", "--ros-args", *rule])
        rcl_refuses = False
    except Exception:  # RCLInvalidROSArgsError, UnknownROSArgsError
        rcl_refuses = True
    try:
        check_command(["x", "--ros-args", *rule], TEST_NODE)
        refused = False
    except CommandLineError as exc:
        refused = "unknown to n" not in str(exc)
        assert "\n" not in str(exc)
    assert refused == rcl_refuses, rule


def test_the_tables_agree_with_the_nodes_topics_frames_and_config():
    """The simulator's topic defaults are inssim_ros.ros.messages' (the IMU one empty: imu/data_raw), its velocity
    frames VelocityFrame's, the progress topic of pace_topic's description inssim_ros.ros.progress's;
    config/inssim_node.yaml, the documented file, is accepted and lists every parameter at its default."""
    from inssim_ros.ros.messages import DEFAULT_TOPICS, IMU_TOPIC_RAW, VelocityFrame
    from inssim_ros.ros.node import TOPIC_PARAMETERS
    from inssim_ros.ros.progress import PROGRESS_TOPIC

    for topic, default in DEFAULT_TOPICS.items():
        assert SIMULATOR.parameters[TOPIC_PARAMETERS[topic]].default == default
    assert FILTER.parameters["imu_topic"].default == IMU_TOPIC_RAW
    assert FILTER.parameters["gnss_fix_topic"].default == DEFAULT_TOPICS[next(iter(DEFAULT_TOPICS))]
    assert SIMULATOR.parameters["gnss_velocity_frame"].choices == tuple(f.value for f in VelocityFrame)
    assert PROGRESS_TOPIC in SIMULATOR.parameters["pace_topic"].description
    config = REPO / "config" / "inssim_node.yaml"
    command = check_command(["inssim_node", "--ros-args", "--params-file", str(config)], SIMULATOR)
    assert {s.name: s.value for s in command.settings} == {n: s.default for n, s in SIMULATOR.parameters.items()}


def test_help_lists_every_parameter_and_how_the_command_line_is_read():
    """--help: the usage line, the node module's docstring, each parameter with its type, default and range."""
    for interface in (SIMULATOR, FILTER):
        text = help_text(interface)
        assert text.startswith(f"usage: {interface.name} [--ros-args")
        assert f"``{interface.name}``:" in text
        for name in interface.parameters:
            assert f"\n  {name} (" in text
        assert "refused with one line and exit status 2" in " ".join(text.split())
    assert "  nhc_std_mps (a double; default 0.0; within [0, 100]): " in help_text(FILTER)


def test_a_section_for_every_node_keeps_other_nodes_keys_but_not_wrong_values(tmp_path):
    """Unknown keys under /** are other nodes' (left to the node's info line); a known one of the wrong type there
    is refused; the same unknown key under the node's own name is refused, naming the file and line."""
    shared = tmp_path / "shared.yaml"
    shared.write_text("/**:\n  ros__parameters:\n    frequency: 30.0\n    use_sim_time: true\n")
    command = check_command(["inssim_node", "--ros-args", "--params-file", str(shared)], SIMULATOR)
    assert command.shared_parameters() == {"frequency": str(shared), "use_sim_time": str(shared)}
    shared.write_text("/**:\n  ros__parameters:\n    frequency: 30.0\n    use_sim_time: 1\n")
    with pytest.raises(CommandLineError, match=f"parameter use_sim_time: expected true or false, not the integer 1 "
                                               f"\\(in {shared}, line 4\\)"):
        check_command(["inssim_node", "--ros-args", "--params-file", str(shared)], SIMULATOR)
    own = tmp_path / "own.yaml"
    own.write_text(yaml.safe_dump({"inssim_node": {"ros__parameters": {"frequency": 30.0}}}))
    with pytest.raises(CommandLineError, match=f"parameter frequency: unknown to inssim_node \\(in {own}, line 3\\)"):
        check_command(["inssim_node", "--ros-args", "--params-file", str(own)], SIMULATOR)


def test_remapped_names_are_the_ones_checked_and_matched(tmp_path):
    """-r __ns and __node change which sections name the node and how ~ expands (a long name under a long
    namespace is too long); -p for another node is not this node's."""
    section = tmp_path / "sim2.yaml"
    section.write_text("/sim2/simulator:\n  ros__parameters:\n    sede: 1\n")
    argv = ["inssim_node", "--ros-args", "--params-file", str(section)]
    assert check_command(argv, SIMULATOR).settings == []  # another node's section
    with pytest.raises(CommandLineError, match="parameter sede: unknown"):
        check_command([*argv, "-r", "__ns:=/sim2", "-r", "__node:=simulator"], SIMULATOR)
    name = "t" * 200
    assert check_command(["inssim_node", "--ros-args", "-p", f"truth_topic:={name}"], SIMULATOR)
    with pytest.raises(CommandLineError, match="longer than 247 characters"):
        check_command(["inssim_node", "--ros-args", "-r", f"__ns:=/{'n' * 50}", "-p", f"truth_topic:={name}"],
                      SIMULATOR)
    assert check_command(["inssim_node", "--ros-args", "-p", "other_node:sede:=1"], SIMULATOR).settings == []


def test_help_wins_and_reads_nothing(tmp_path):
    """--help or -h anywhere (even after bad arguments or inside --ros-args) is help; no file is read."""
    for argv in (["--help"], ["-h"], ["hello", "--help"], ["--ros-args", "-p", "sed:=1", "--help"],
                 ["--ros-args", "--params-file", str(tmp_path / "missing.yaml"), "-h"]):
        assert check_command(["inssim_filter_node", *argv], FILTER).help, argv


def test_the_nodes_modules_have_the_tables():
    """node.PARAMETERS and filter_node.PARAMETERS are the tables of inssim_ros.ros.parameters (one place)."""
    from inssim_ros.ros import filter_node, node

    assert dict(SIMULATOR.parameters) == node.PARAMETERS and dict(FILTER.parameters) == filter_node.PARAMETERS
