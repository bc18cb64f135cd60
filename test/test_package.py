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
CONSOLE_SCRIPTS = ("inssim_export", "inssim_allan", "inssim_node", "inssim_bag", "inssim_report")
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
    for path in (p for package in PURE_PACKAGES for p in package.glob("*.py")):
        offending = {m for m in imported_modules(path) if m.startswith(ROS_MODULE_PREFIXES)}
        assert not offending, f"{path.name} imports {offending}"


def test_importing_the_core_loads_no_ros_module():
    """In a fresh interpreter, importing every core and analysis module (and running a scenario with sensor
    errors) loads no ROS module."""
    modules = sorted(f"inssim_ros.{package.name}.{p.stem}" for package in PURE_PACKAGES for p in package.glob("*.py")
                     if p.stem != "__init__")
    code = ("import importlib, sys\n"
            f"for name in {modules!r}: importlib.import_module(name)\n"
            "from inssim_ros.core.scenario import parse_scenario_text\n"
            "from inssim_ros.core.sensors import SampleStream\n"
            "list(SampleStream(parse_scenario_text(open(sys.argv[1]).read())).chunks())\n"
            f"loaded = [m for m in sys.modules if m.startswith({ROS_MODULE_PREFIXES!r})]\n"
            "print(loaded)\n")
    result = subprocess.run([sys.executable, "-c", code, str(REPO / "config" / "scenarios" / "vehicle.yaml")],
                            capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"


def test_package_xml_is_format_3_with_the_real_dependency_keys():
    """package.xml (format 3, ament_python) names rclpy, the message packages, numpy, yaml, numba, rosbags."""
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "inssim_ros"
    assert root.find("export/build_type").text == "ament_python"
    exec_depends = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs", "python3-numpy", "python3-yaml",
            "python3-numba", "python3-rosbags-pip", "python3-matplotlib"} <= exec_depends
    assert {"python3-pytest", "python3-scipy", "pymap3d-pip"} <= {e.text for e in root.findall("test_depend")}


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
