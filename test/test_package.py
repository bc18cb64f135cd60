"""The package as ROS 2 tooling sees it: layering, package.xml, console scripts, a colcon build."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from conftest import REPO, console_script

CORE = REPO / "inssim_ros" / "core"
PURE_PACKAGES = (CORE, REPO / "inssim_ros" / "analysis")  # numpy only: no ROS
ROS_MODULE_PREFIXES = ("rclpy", "rosidl", "rosbag", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs",
                       "builtin_interfaces", "rosgraph_msgs", "inssim_ros.ros")
CONSOLE_SCRIPTS = ("inssim_export", "inssim_allan", "inssim_node", "inssim_bag", "inssim_report", "inssim_campaign")
BUILD_LEFTOVERS = (".venv", ".git", "out", "build", "install", "log", "__pycache__", "*.nbi", "*.nbc",
                   ".pytest_cache", ".ruff_cache")


def imported_modules(path: Path) -> set[str]:
    """Every module an import statement in ``path`` names."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_core_source_imports_nothing_from_ros():
    """No module of inssim_ros.core or .analysis names rclpy, message packages or the ROS edge in an import."""
    for path in (p for package in PURE_PACKAGES for p in package.rglob("*.py")):
        offending = {m for m in imported_modules(path) if m.startswith(ROS_MODULE_PREFIXES)}
        assert not offending, f"{path.name} imports {offending}"


# Which of the package's own modules each layer may import (imports inside functions count too). A layer is a
# folder below inssim_ros/; its own modules are always allowed, and a layer's rule does not cover its subfolders.
# Inside core, from the bottom up: nav (Earth, attitude, mechanization), sensors (error models) and filter, then
# scenario (the input, which parses sensor blocks into models), truth (streams of a parsed scenario); the modules
# in core/ itself (the sample stream combining truth and sensors, the run record, summaries) sit on top, but for the
# one reader of users' tables (core/number_table.py, on scenario's fields and limits alone), which the trajectory
# files of scenario read through.
_JIT = "inssim_ros.core._jit"
LAYER_RULES = {
    "core": ("inssim_ros.core",),
    "core/nav": (_JIT,),
    "core/sensors": (_JIT, "inssim_ros.core.nav."),
    "core/filter": (_JIT, "inssim_ros.core.nav."),
    "core/scenario": (_JIT, "inssim_ros.core.nav.", "inssim_ros.core.sensors.", "inssim_ros.core.number_table"),
    "core/truth": (_JIT, "inssim_ros.core.nav.", "inssim_ros.core.scenario."),
    "ros": ("inssim_ros.core", "inssim_ros.ros", "inssim_ros.analysis", "inssim_ros.paths", "inssim_ros.process",
            "inssim_ros.environment"),
}


@pytest.mark.parametrize("layer", sorted(LAYER_RULES))
def test_each_layer_imports_only_the_layers_below_it(layer):
    """core imports nothing of the package outside core, and inside core no package imports one above it; the
    ROS edge never imports the programs (cli) or the file outputs (outputs): what both need (the run record, exit
    statuses) lives below them."""
    folder = REPO / "inssim_ros" / layer
    allowed = (*LAYER_RULES[layer], "inssim_ros." + layer.replace("/", ".") + ".")
    modules = list(folder.glob("*.py"))
    assert modules, folder
    for path in modules:
        own = {m for m in imported_modules(path) if m == "inssim_ros" or m.startswith("inssim_ros.")}
        offending = {m for m in own if not m.startswith(allowed)}
        assert not offending, f"{layer}/{path.name} imports {sorted(offending)}"


def test_every_core_subpackage_has_a_layer_rule():
    """A new folder under core/ gets its place in the layering (a rule above) before it gets code."""
    assert {f"core/{p.name}" for p in CORE.iterdir() if (p / "__init__.py").exists()} <= set(LAYER_RULES)


def test_importing_the_core_loads_no_ros_module():
    """In a fresh interpreter, importing every core and analysis module (and running a scenario with sensor
    errors) loads no ROS module."""
    modules = sorted(".".join(p.relative_to(REPO).with_suffix("").parts) for package in PURE_PACKAGES
                     for p in package.rglob("*.py")
                     if p.stem != "__init__")
    code = ("import importlib, sys\n"
            f"for name in {modules!r}: importlib.import_module(name)\n"
            "from inssim_ros.core.scenario.scenario import parse_scenario_text\n"
            "from inssim_ros.core.sample_stream import SampleStream\n"
            "list(SampleStream(parse_scenario_text(open(sys.argv[1]).read())).chunks())\n"
            f"loaded = [m for m in sys.modules if m.startswith({ROS_MODULE_PREFIXES!r})]\n"
            "print(loaded)\n")
    result = subprocess.run([sys.executable, "-c", code, str(REPO / "config" / "scenarios" / "vehicle.yaml")],
                            capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


# The rosdep keys this package may name, each a key of ROS 2 Jazzy that resolves on Ubuntu 24.04 (noble):
# - ROS packages released into Jazzy (ros2/rosdistro jazzy/distribution.yaml): rclpy (repository rclpy),
#   rcl_interfaces and rosgraph_msgs (rcl_interfaces), builtin_interfaces, std_msgs, sensor_msgs, nav_msgs,
#   geometry_msgs, diagnostic_msgs (common_interfaces), tf2_msgs (geometry2);
# - system keys of rosdep/python.yaml with an Ubuntu rule for every release: python3-numpy, python3-yaml,
#   python3-matplotlib, python3-scipy, python3-pytest, python3-numba (ros/rosdistro#32274, its Ubuntu rule made
#   release-independent by #36477) and the pip key python3-rosbags-pip (ros/rosdistro#37795).
# Keys without a noble rule (pymap3d-pip, python3-allantools-pip) are not named: those test tools come from pip
# (requirements/dev.txt).
JAZZY_ROSDEP_KEYS = frozenset({
    "rclpy", "rcl_interfaces", "rosgraph_msgs", "builtin_interfaces", "std_msgs", "sensor_msgs", "nav_msgs",
    "geometry_msgs", "diagnostic_msgs", "tf2_msgs", "python3-numpy", "python3-yaml", "python3-matplotlib",
    "python3-scipy", "python3-pytest", "python3-numba", "python3-rosbags-pip",
})
# What each imported top-level module is, as a rosdep key (ROS packages are their own key) and as a pip name.
# lz4 and the zstd module (backports.zstd before Python 3.14, the standard library's compression.zstd after) are
# rosbags' own dependencies (its install_requires), so its key and pip name cover them (MCAP chunk compression).
MODULE_KEYS = {"numpy": ("python3-numpy", "numpy"), "yaml": ("python3-yaml", "pyyaml"),
               "numba": ("python3-numba", "numba"), "rosbags": ("python3-rosbags-pip", "rosbags"),
               "matplotlib": ("python3-matplotlib", "matplotlib"), "lz4": ("python3-rosbags-pip", "rosbags"),
               "backports": ("python3-rosbags-pip", "rosbags"), "compression": ("python3-rosbags-pip", "rosbags")}
# Optional modules: imported only inside functions of the named subpackages, so the package imports and works
# without them. None has a rosdep key with a noble rule (none in rosdep/python.yaml), so package.xml cannot name
# them; setup.py does (install_requires or the named extra). dask/distributed: inssim_campaign's engine (extra
# "campaign", docs/campaigns.md), and psutil, a dependency of distributed, with which a stopped campaign kills its
# workers' process trees; polars: text files at library speed (without it, the same text from Python's
# formatter, with a note) and the report's reading of export tables (without it, numpy's); pyarrow: Parquet
# exports and campaign results (without it, --format parquet is refused); ppigrf: the magnetometer's IGRF
# coefficients (extra "magnetometer"; without it, a magnetometer block is refused with the pip command).
OPTIONAL_MODULES = {"dask": (("campaign",), "dask[distributed]"), "distributed": (("campaign",), "dask[distributed]"),
                    "psutil": (("campaign",), "dask[distributed]"),
                    "pyarrow": (("campaign", "outputs"), "pyarrow"), "polars": (("outputs", "analysis"), "polars"),
                    "ppigrf": (("sensors",), "ppigrf")}
ROS_PACKAGES = frozenset({"rclpy", "rcl_interfaces", "rosgraph_msgs", "builtin_interfaces", "std_msgs",
                          "sensor_msgs", "nav_msgs", "geometry_msgs", "diagnostic_msgs", "tf2_msgs"})


def package_imports(*, optional: bool = False) -> set[str]:
    """Top-level modules the package imports, beyond the standard library and itself (with ``optional``, only
    the optional extras; without, everything else)."""
    modules = {name.split(".")[0] for path in (REPO / "inssim_ros").rglob("*.py") for name in imported_modules(path)}
    modules = {m for m in modules if m not in sys.stdlib_module_names and m != "inssim_ros"}
    return {m for m in modules if (m in OPTIONAL_MODULES) == optional}


def test_optional_modules_are_imported_inside_functions_of_their_subpackages_only():
    """dask, distributed, pyarrow and polars are imported only inside functions (importing the package, or reading
    a campaign file, works without them), only by the subpackages named above, and setup.py names each."""
    for path in (REPO / "inssim_ros").rglob("*.py"):
        tree = ast.parse(path.read_text())
        top_level = {alias.name.split(".")[0] for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)
                     for alias in (node.names if isinstance(node, ast.Import) else [ast.alias(node.module or "")])}
        assert not top_level & set(OPTIONAL_MODULES), f"{path}: imports an optional module at module level"
        for module in {m.split(".")[0] for m in imported_modules(path)} & set(OPTIONAL_MODULES):
            assert path.parent.name in OPTIONAL_MODULES[module][0], f"{path}: imports {module}"
    tree = ast.parse((REPO / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    named = {*ast.literal_eval(next(k.value for k in call.keywords if k.arg == "install_requires")),
             *(name for names in ast.literal_eval(next(k.value for k in call.keywords if k.arg == "extras_require"))
               .values() for name in names)}
    for module in package_imports(optional=True):
        assert OPTIONAL_MODULES[module][1] in named, module


def test_package_xml_names_only_jazzy_keys_and_every_import():
    """package.xml (format 3, ament_python): every dependency is a rosdep key of Jazzy on noble (the justified
    list above), and every module the package imports is declared as an exec_depend."""
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "inssim_ros"
    assert root.find("export/build_type").text == "ament_python"
    keys = {e.text for tag in ("depend", "exec_depend", "build_depend", "test_depend") for e in root.findall(tag)}
    assert keys <= JAZZY_ROSDEP_KEYS, keys - JAZZY_ROSDEP_KEYS
    exec_depends = {e.text for e in root.findall("exec_depend")}
    for module in package_imports():
        assert module in ROS_PACKAGES or module in MODULE_KEYS, f"{module}: no rosdep key known for it"
        assert (module if module in ROS_PACKAGES else MODULE_KEYS[module][0]) in exec_depends, module


def test_setup_py_requires_every_python_dependency():
    """install_requires names every non-ROS module the package imports (what a pip install needs)."""
    tree = ast.parse((REPO / "setup.py").read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", "") == "setup")
    requires = next(k.value for k in call.keywords if k.arg == "install_requires")
    names = {ast.literal_eval(e).split(">")[0].split("=")[0] for e in requires.elts}
    assert {MODULE_KEYS[m][1] for m in package_imports() if m not in ROS_PACKAGES} <= names


def test_console_scripts_install_where_ros2_run_looks():
    """setup.cfg puts the console scripts in <prefix>/lib/inssim_ros, and each one starts."""
    for name in CONSOLE_SCRIPTS:
        result = subprocess.run([str(console_script(name)), "--help"], capture_output=True, text=True)
        assert result.returncode == 0 and f"usage: {name}" in result.stdout


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """``colcon build`` of the package in a scratch workspace; returns the install/inssim_ros prefix."""
    workspace = tmp_path_factory.mktemp("ws")
    shutil.copytree(REPO, workspace / "src" / "inssim_ros", ignore=shutil.ignore_patterns(*BUILD_LEFTOVERS))
    colcon = Path(sys.prefix) / "bin" / "colcon"
    env = {**os.environ, "PATH": f"{Path(sys.prefix) / 'bin'}{os.pathsep}{os.environ['PATH']}"}
    result = subprocess.run([str(colcon), "build"], cwd=workspace, env=env,
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return workspace / "install" / "inssim_ros"


def test_colcon_build_installs_executables_config_and_index(colcon_install):
    """The install has lib/inssim_ros/<exe>, share/inssim_ros/{package.xml, config}, and the ament index marker."""
    for name in CONSOLE_SCRIPTS:
        assert (colcon_install / "lib" / "inssim_ros" / name).is_file()
    share = colcon_install / "share" / "inssim_ros"
    assert (share / "package.xml").is_file()
    assert (share / "config" / "scenarios" / "vehicle.yaml").is_file()
    assert (colcon_install / "share" / "ament_index" / "resource_index" / "packages" / "inssim_ros").is_file()


def test_the_colcon_installed_program_finds_its_installed_config(colcon_install, tmp_path):
    """Run from the install (not the source tree), inssim_export locates share/inssim_ros/config and runs it."""
    site = next((colcon_install / "lib").glob("python3*/site-packages"))
    env = {**os.environ, "PYTHONPATH": str(site)}
    probe = subprocess.run([sys.executable, "-c", "import inssim_ros.paths as p; print(p.default_scenario())"],
                           env=env, capture_output=True, text=True, check=True, cwd=tmp_path)
    installed_default = Path(probe.stdout.strip())
    assert installed_default == colcon_install / "share" / "inssim_ros" / "config" / "scenarios" / "vehicle.yaml"
    static = colcon_install / "share" / "inssim_ros" / "config" / "scenarios" / "static.yaml"
    result = subprocess.run([str(colcon_install / "lib" / "inssim_ros" / "inssim_export"), str(static), "-o",
                             str(tmp_path / "out")], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "truth.csv").is_file()
