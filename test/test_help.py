"""``--help`` of every program (inssim_ros.process.PROGRAMS), through its installed console script: exit 0, the usage
on stdout, nothing on stderr, nothing written (in its working folder, home, ROS log folder or temp folder); the
nodes do not even import rclpy (so no ROS node, no DDS participant, no ROS log file can exist)."""

from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import console_script

from inssim_ros.process import PREFLIGHT, PROGRAMS

NODES = sorted(PREFLIGHT)
ROS_MODULES = ("rclpy", "rcl_interfaces", "sensor_msgs", "std_msgs")


def run_help(program: str, folder: Path, *arguments: str, profile_imports: bool = False) -> subprocess.CompletedProcess:
    """``program --help`` (or ``arguments``) in an empty folder, with its home, ROS log and temp folders in it."""
    for name in ("work", "home", "log", "tmp"):
        (folder / name).mkdir()
    env = {**os.environ, "HOME": str(folder / "home"), "ROS_LOG_DIR": str(folder / "log"),
           "ROS_HOME": str(folder / "home" / ".ros"), "TMPDIR": str(folder / "tmp")}
    env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)  # the nodes would write theirs into TMPDIR
    if profile_imports:
        env["PYTHONPROFILEIMPORTTIME"] = "1"
    return subprocess.run([str(console_script(program)), *(arguments or ("--help",))], cwd=folder / "work", env=env,
                          capture_output=True, text=True, timeout=120)


def written(folder: Path) -> list[str]:
    """Whatever exists under the folders the program was given."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.name not in ("work", "home", "log", "tmp")
                  or p.parent != folder)


@pytest.fixture(scope="module")
def helps(tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    """Every program's --help, three at a time."""
    root = tmp_path_factory.mktemp("help")

    def one(program: str) -> tuple[subprocess.CompletedProcess, Path]:
        folder = root / program
        folder.mkdir()
        return run_help(program, folder), folder

    with ThreadPoolExecutor(max_workers=3) as pool:
        return dict(zip(PROGRAMS, pool.map(one, PROGRAMS), strict=True))


@pytest.mark.parametrize("program", list(PROGRAMS))
def test_help_prints_the_usage_and_exits_0_writing_nothing(helps, program):
    """Exit 0; stdout begins with ``usage: PROGRAM`` and says more than the usage; stderr empty; the working,
    home, ROS log and temp folders it was given are still empty."""
    result, folder = helps[program]
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"usage: {program}"), result.stdout[:200]
    assert len(result.stdout.splitlines()) > 3
    assert result.stderr == ""
    assert written(folder) == []


@pytest.mark.parametrize("program", NODES)
@pytest.mark.parametrize("arguments", [("--help",), ("-h",), ("--ros-args", "-p", "unknown:=1", "--help"),
                                       ("not", "an", "argument", "-h")], ids=" ".join)
def test_a_nodes_help_lists_its_parameters_without_importing_rclpy(tmp_path, program, arguments):
    """The nodes' help (whatever else is on the command line) lists every parameter, and the process never imports
    rclpy or a message package: no ROS node can have been created (Python's own import log, on stderr here)."""
    from inssim_ros.ros.parameters import INTERFACES

    result = run_help(program, tmp_path, *arguments, profile_imports=True)
    assert result.returncode == 0, result.stderr
    for name in INTERFACES[program].parameters:
        assert f"\n  {name} (" in result.stdout
    imported = {line.rsplit("|", 1)[-1].strip().split(".")[0] for line in result.stderr.splitlines()
                if line.startswith("import time:")}
    assert "inssim_ros" in imported and not imported & set(ROS_MODULES)
    assert written(tmp_path) == []
