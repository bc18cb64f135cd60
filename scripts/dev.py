#!/usr/bin/env python3
"""Developer tasks behind the Makefile: setup, run, test, bench, lint.

Needs only Python 3.11 and network access to PyPI; ``make X`` is
``python3 scripts/dev.py X``. The environment lives in ``.venv``; console
scripts install to ``.venv/lib/inssim_ros`` (the layout ``ros2 run`` expects,
from ``setup.cfg``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
PYTHON = VENV / "bin" / "python"
EXECUTABLES = VENV / "lib" / "inssim_ros"
REQUIREMENTS = ROOT / "requirements" / "dev.txt"
INTERFACE_BUILD_REQUIREMENTS = ROOT / "requirements" / "tf2-msgs-build.txt"
TF2_MSGS_SOURCE = ROOT / "interfaces" / "tf2_msgs"
STAMP = VENV / ".setup-complete"
SETUP_INPUTS = (REQUIREMENTS, INTERFACE_BUILD_REQUIREMENTS, ROOT / "setup.py", ROOT / "setup.cfg", ROOT / "package.xml",
                *sorted(TF2_MSGS_SOURCE.rglob("*.*")))
DEFAULT_SCENARIO = ROOT / "config" / "scenarios" / "vehicle.yaml"


def _call(*command: str | Path) -> None:
    subprocess.run([str(c) for c in command], cwd=ROOT, check=True)


def _exec(*command: str | Path) -> None:
    os.chdir(ROOT)
    args = [str(c) for c in command]
    os.execv(args[0], args)


def setup() -> None:
    """Create or update .venv when the requirements or package metadata changed."""
    if STAMP.exists() and all(STAMP.stat().st_mtime >= p.stat().st_mtime for p in SETUP_INPUTS):
        return
    print("setting up .venv (pinned ROS 2 Jazzy wheels, the project editable, test tools) ...", flush=True)
    if not PYTHON.exists():
        venv.create(VENV, with_pip=True)
    # pip would compile the bytecode of every file it installs, one after another (a quarter of its time here);
    # the modules are compiled instead when first imported, and cached (see main: bytecode is written).
    _call(PYTHON, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-compile", "-r",
          REQUIREMENTS)
    _call(PYTHON, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "--no-deps",
          "--no-build-isolation", "-e", ".")
    # The numba cache, compiled once (not by every first process of the tests), beside the tf2_msgs build.
    warm = subprocess.Popen([str(PYTHON), str(ROOT / "scripts" / "warm_kernels.py")], cwd=ROOT)
    build_tf2_msgs()
    if warm.wait() != 0:
        raise subprocess.CalledProcessError(warm.returncode, warm.args)
    STAMP.touch()


def build_tf2_msgs() -> None:
    """``tf2_msgs`` (TFMessage) into .venv, from its definition with the rosidl wheels, when it is not importable.

    There is no tf2_msgs wheel; an apt-installed Jazzy has it. About 10 s on 2 cores (cmake, a C compiler).
    """
    if subprocess.run([str(PYTHON), "-c", "import tf2_msgs.msg"], capture_output=True).returncode == 0:
        return
    print("building tf2_msgs (TFMessage) into .venv from its definition ...", flush=True)
    installed = subprocess.run([str(PYTHON), "-m", "pip", "list", "--format=freeze", "--disable-pip-version-check"],
                               capture_output=True, text=True, check=True).stdout
    with tempfile.TemporaryDirectory(prefix="inssim-tf2-msgs-") as scratch:
        # Keep the installed Jazzy wheels as they are (but those the build file pins itself).
        pinned = {line.split("==")[0].lower() for line in INTERFACE_BUILD_REQUIREMENTS.read_text().splitlines()
                  if "==" in line and not line.startswith("#")}
        constraints = Path(scratch) / "constraints.txt"
        constraints.write_text("".join(f"{line}\n" for line in installed.splitlines()
                                       if line.startswith("ros-") and line.split("==")[0].lower() not in pinned))
        # cmake and a build tool from PyPI when the machine has none (a C compiler it must have: no wheel has one).
        has_make = shutil.which("make") is not None
        build_tools = ([] if shutil.which("cmake") else ["cmake>=3.22,<4"]) + ([] if has_make else ["ninja"])
        generator = [] if has_make else ["-G", "Ninja"]
        if not (shutil.which("cc") or shutil.which("gcc") or os.environ.get("CC")):
            sys.exit("building tf2_msgs needs a C compiler (cc, gcc or $CC) and none was found; install one "
                     "(Debian/Ubuntu: apt install gcc) or use a ROS 2 Jazzy install, which has tf2_msgs")
        _call(PYTHON, "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-c", constraints,
              "-r", INTERFACE_BUILD_REQUIREMENTS, *build_tools)
        includes = subprocess.run([str(PYTHON), "-c", "import sysconfig, numpy; print(sysconfig.get_paths()"
                                   "['include'] + ';' + numpy.get_include())"],
                                  capture_output=True, text=True, check=True).stdout.strip()
        env = {**os.environ, "AMENT_PREFIX_PATH": str(VENV), "CMAKE_PREFIX_PATH": str(VENV),
               "PATH": f"{VENV / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}
        build = Path(scratch) / "build"
        log = Path(scratch) / "build.log"
        cmake = shutil.which("cmake", path=env["PATH"]) or "cmake"
        steps = ([cmake, *generator, "-S", str(TF2_MSGS_SOURCE), "-B", str(build), f"-DCMAKE_INSTALL_PREFIX={VENV}",
                  f"-DPython3_EXECUTABLE={PYTHON}", f"-DINSSIM_PYTHON_INCLUDE_DIRS={includes}", "-DBUILD_TESTING=OFF"],
                 [cmake, "--build", str(build), "-j", str(os.cpu_count() or 2)],
                 [cmake, "--install", str(build)])
        with log.open("w") as output:
            for step in steps:
                if subprocess.run(step, env=env, stdout=output, stderr=subprocess.STDOUT).returncode != 0:
                    sys.exit(f"building tf2_msgs failed at: {' '.join(step)}\n{log.read_text()[-4000:]}")


def run() -> None:
    """The main job: the live node on the default scenario, in real time."""
    setup()
    print(f"starting inssim_node on {DEFAULT_SCENARIO.relative_to(ROOT)} (ROS_DOMAIN_ID="
          f"{os.environ.get('ROS_DOMAIN_ID', '0')}); Ctrl-C stops it.\n"
          f"see the data from another shell:  {(VENV / 'bin' / 'python').relative_to(ROOT)} scripts/listen.py\n"
          f"write the same run to files:     {(EXECUTABLES / 'inssim_export').relative_to(ROOT)} "
          f"{DEFAULT_SCENARIO.relative_to(ROOT)} -o out/default", flush=True)
    _exec(EXECUTABLES / "inssim_node", "--ros-args", "-p", f"scenario:={DEFAULT_SCENARIO}")


# Two test workers (pytest-xdist), a test file's tests on one worker (their module fixtures run once): most tests
# wait on child processes and DDS, so two workers halve the wall time on 2 cores. ``-n 0`` runs in one process.
PARALLEL_ARGS = ("-n", "2", "--dist", "loadfile")


def test(pytest_args: list[str]) -> None:
    """The whole test suite."""
    setup()
    parallel = () if any(arg == "-n" or arg.startswith(("-n", "--numprocesses")) for arg in pytest_args) \
        else PARALLEL_ARGS
    _exec(PYTHON, "-m", "pytest", *parallel, *pytest_args)


def bench() -> None:
    """Benchmarks (figures printed, nothing asserted): the core and the files, then the live feed over DDS."""
    setup()
    _call(PYTHON, ROOT / "scripts" / "benchmark.py")
    _exec(PYTHON, ROOT / "scripts" / "benchmark_live.py")


def lint() -> None:
    """ruff over the whole tree."""
    setup()
    _exec(VENV / "bin" / "ruff", "check", ROOT)


TASKS = {"setup": setup, "run": run, "bench": bench, "lint": lint}


def main() -> None:
    """Dispatch ``dev.py TASK [pytest args]``."""
    if len(sys.argv) < 2 or sys.argv[1] not in {*TASKS, "test"}:
        sys.exit(f"usage: {sys.argv[0]} {{{','.join([*TASKS, 'test'])}}} [pytest args]")
    # The programs of .venv and the package write their bytecode caches (__pycache__, git-ignored) even where the
    # environment says not to: without them every process of the test suite compiles every module it imports
    # again (0.05-0.1 s each, hundreds of processes), and .venv's packages are compiled only where imported.
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    if sys.argv[1] == "test":
        test(sys.argv[2:])
    else:
        TASKS[sys.argv[1]]()


if __name__ == "__main__":
    main()
