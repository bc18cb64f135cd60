"""Signals at any moment of a program's life (inssim_ros.process): SIGINT and SIGTERM at 0.2 s, 1 s, 3 s and
once the program says it is working, for inssim_export, inssim_bag and inssim_node; SIGKILL mid-run, then a
second run that clears what the first left.

Each program is started with SIGINT and SIGTERM blocked, as a parent may do: a signal sent before the program
installs its handlers waits until it does (its first act), so every moment, however early, meets the handlers
and no outcome depends on how fast the machine is. The assertions hold in whichever phase the signal lands:
exit 128 + signal, no traceback, every line of stderr the program's own, and OUT either absent, complete, or
(a bag) closed, readable and marked partial; never a scratch entry left behind.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from conftest import console_script, run_program
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from inssim_ros.ros.bag import PARTIAL_KEY
from inssim_ros.scratch import MARKS

# An hour at 200 Hz: longer to write than any moment below (export about 20 s, bag about 8 s here), well under
# the budget; the node runs it in real time.
LONG_SCENARIO = """\
seed: 3
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: mid, rate_hz: 10, lever_arm_m: [0.5, 0.0, -1.0]}
motion:
  - {repeat: {count: 60, motion: [{turn: {duration_s: 30, angle_deg: 90}}, [1, 30, 0, 0]]}}
"""
SHORT_SCENARIO = LONG_SCENARIO.replace("count: 60", "count: 1")
MOMENTS = ("0.2s", "1s", "3s", "working")
SIGNALS = (signal.SIGINT, signal.SIGTERM)
WORKING_LINE = {"inssim_export": "inssim_export: writing", "inssim_bag": "inssim_bag: writing",
                "inssim_node": "inssim_node: publishing"}
WAIT_S = 120.0


def _blocked_signals() -> None:
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})


@dataclass
class Run:
    """A program run that got a signal."""

    program: str
    signum: int
    moment: str
    returncode: int
    stdout: str
    stderr: str
    output: Path | None
    folder: Path


def start(program: str, folder: Path, env: dict, scenario: Path) -> tuple[subprocess.Popen, Path | None]:
    """The program on ``scenario`` in ``folder``, stdout and stderr piped, SIGINT/SIGTERM blocked until its
    handlers exist."""
    out = folder / "out" if program != "inssim_node" else None
    command = [str(console_script(program)), str(scenario), "-o", str(out)] if out is not None else [
        str(console_script(program)), "--ros-args", "-p", f"scenario:={scenario}"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                               cwd=folder, preexec_fn=_blocked_signals)
    return process, out


def wait_for_line(stream, prefix: str, lines: list[str]) -> None:
    """Read ``stream`` (the process's stdout, or the node's stderr: its logger's lines) until a line starts with
    ``prefix`` (kept in ``lines``), or the process ends."""
    for line in stream:
        lines.append(line)
        if line.startswith(prefix):
            return


def signal_run(program: str, signum: int, moment: str, root: Path, env: dict) -> Run:
    """Start ``program``, signal it at ``moment``, collect what it said."""
    folder = root / f"{program}-{signal.Signals(signum).name}-{moment}"
    folder.mkdir()
    scenario = folder / "long.yaml"
    scenario.write_text(LONG_SCENARIO)
    process, out = start(program, folder, env, scenario)
    lines: list[str] = []
    logs_to_stderr = program == "inssim_node"  # the node says everything through its rclpy logger, on stderr
    if moment == "working":
        wait_for_line(process.stderr if logs_to_stderr else process.stdout, WORKING_LINE[program], lines)
    else:
        time.sleep(float(moment.removesuffix("s")))  # a moment of the program's life, not a wait for it
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=WAIT_S)
    if logs_to_stderr:
        stderr = "".join(lines) + stderr
    else:
        stdout = "".join(lines) + stdout
    return Run(program, signum, moment, process.returncode, stdout, stderr, out, folder)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[tuple[str, int, str], Run]:
    """Every program x signal x moment, three at a time."""
    from ros_support import ros_environment

    root = tmp_path_factory.mktemp("signals")
    jobs = [(program, signum, moment) for program in WORKING_LINE for signum in SIGNALS for moment in MOMENTS]
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {job: pool.submit(signal_run, *job, root, {**os.environ, **ros_environment()}) for job in jobs}
        return {job: future.result() for job, future in futures.items()}


def own_line(program: str, line: str) -> bool:
    """A line the program itself wrote: its ``program: `` lines (the node's logger prints them so too)."""
    return line.startswith(f"{program}: ")


def leftovers(folder: Path) -> list[Path]:
    """Scratch entries (recognizable names) anywhere under ``folder``."""
    return [p for p in folder.rglob("*") if any(mark in p.name for mark in MARKS)]


def read_bag(bag: Path) -> tuple[dict, int]:
    """A bag's custom metadata and how many messages rosbags reads from it."""
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        count = sum(1 for _ in reader.messages())
    return metadata, count


@pytest.mark.parametrize("moment", MOMENTS)
@pytest.mark.parametrize("signum", SIGNALS, ids=lambda s: signal.Signals(s).name)
@pytest.mark.parametrize("program", tuple(WORKING_LINE))
def test_a_signal_at_any_moment_ends_the_program_cleanly(runs, program, signum, moment):
    """Exit 128 + signal; stderr only the program's own lines, one of them saying it was interrupted by that
    signal (or the summary says so); no traceback or "Exception ignored"; OUT absent, or a closed, readable bag
    marked partial whose metadata counts what rosbags reads; no scratch entry left."""
    run = runs[(program, signum, moment)]
    name = signal.Signals(signum).name
    assert run.returncode == 128 + signum, (run.stdout, run.stderr)
    assert "Traceback" not in run.stderr and "Exception ignored" not in run.stderr, run.stderr
    assert all(own_line(program, line) for line in run.stderr.splitlines()), run.stderr
    assert f"interrupted by {name}" in run.stderr + run.stdout
    if moment == "working":  # past start-up: a clean stop, not the start-up exit
        assert "during start-up" not in run.stderr
    if program == "inssim_export":
        assert not run.output.exists()
    elif program == "inssim_bag" and run.output.exists():
        metadata, count = read_bag(run.output)
        assert metadata["custom_data"][PARTIAL_KEY] == "true" and count == metadata["message_count"] > 1
    elif program == "inssim_bag":
        assert "nothing was written" in run.stderr
    assert not leftovers(run.folder)


@pytest.mark.parametrize("program", ["inssim_export", "inssim_bag"])
def test_sigkill_leaves_a_recognizable_scratch_folder_that_the_next_run_removes(tmp_path, program):
    """SIGKILL while writing (no handler can run): OUT absent and one scratch folder ``out.inssim-partial-<pid>``
    beside it. The next run writing into that folder removes it (and says so) and writes a complete OUT."""
    scenario = tmp_path / "long.yaml"
    scenario.write_text(LONG_SCENARIO)
    process, out = start(program, tmp_path, dict(os.environ), scenario)
    wait_for_line(process.stdout, WORKING_LINE[program], [])
    process.kill()
    process.communicate(timeout=WAIT_S)
    (scratch,) = leftovers(tmp_path)
    assert scratch.name == f"out.inssim-partial-{process.pid}" and not out.exists()
    (tmp_path / "short.yaml").write_text(SHORT_SCENARIO)
    again = run_program(program, tmp_path / "short.yaml", "-o", out)
    assert again.returncode == 0, again.stderr
    assert f"note: removed {scratch}" in again.stderr
    assert not leftovers(tmp_path) and out.is_dir()
    if program == "inssim_bag":
        metadata, count = read_bag(out)
        assert PARTIAL_KEY not in (metadata["custom_data"] or {}) and count == metadata["message_count"]
    else:
        assert (out / "run.yaml").is_file() and len((out / "truth.csv").read_text().splitlines()) == 12_002


def test_a_running_writers_scratch_folder_is_left_alone(tmp_path):
    """While one export writes, a second run into the same folder leaves the first's scratch folder (its lock is
    held) and both finish with complete outputs."""
    scenario = tmp_path / "s.yaml"
    scenario.write_text(LONG_SCENARIO.replace("count: 60", "count: 10"))
    process, out = start("inssim_export", tmp_path, dict(os.environ), scenario)
    lines: list[str] = []
    wait_for_line(process.stdout, WORKING_LINE["inssim_export"], lines)
    reader = threading.Thread(target=lambda: lines.extend(process.stdout), daemon=True)
    reader.start()
    (tmp_path / "short.yaml").write_text(SHORT_SCENARIO)
    second = run_program("inssim_export", tmp_path / "short.yaml", "-o", tmp_path / "other")
    assert second.returncode == 0 and "removed" not in second.stderr, second.stderr
    assert process.wait(WAIT_S) == 0, process.stderr.read()
    assert out.is_dir() and (tmp_path / "other").is_dir() and not leftovers(tmp_path)


@pytest.mark.parametrize("program", ["inssim_node", "inssim_filter_node"])
def test_a_nodes_command_line_is_refused_before_rclpy_is_imported(tmp_path, program):
    """inssim_ros.process reads a node's command line first (PREFLIGHT): arguments it does not take and an unknown
    parameter end it with one line and exit 2, rclpy never imported (Python's import log; through the console
    script and through ``python -m inssim_ros.process``, the Python API's entry); a good command line goes on to
    the node's module."""
    import sys

    from inssim_ros.process import PREFLIGHT, PROGRAMS

    assert set(PREFLIGHT) <= set(PROGRAMS) and program in PREFLIGHT
    env = {**os.environ, "PYTHONPROFILEIMPORTTIME": "1"}
    for entry in ([str(console_script(program))], [sys.executable, "-m", "inssim_ros.process", program]):
        for arguments, words in ((["hello", "world"], "unrecognized arguments: hello world"),
                                 (["--ros-args", "-p", "sede:=1"], "parameter sede: unknown to")):
            result = subprocess.run([*entry, *arguments], env=env, cwd=tmp_path, capture_output=True, text=True,
                                    timeout=120)
            own = [line for line in result.stderr.splitlines() if not line.startswith("import time:")]
            imported = {line.rsplit("|", 1)[-1].strip() for line in result.stderr.splitlines()
                        if line.startswith("import time:")}
            assert result.returncode == 2 and len(own) == 1 and own[0].startswith(f"{program}: error: {words}"), own
            assert "inssim_ros.environment" in imported and "rclpy" not in imported  # the log works; no ROS
    missing = tmp_path / "missing.yaml"
    result = subprocess.run([str(console_script(program)), "--ros-args", "-p", f"scenario:={missing}"],
                            env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    own = [line for line in result.stderr.splitlines() if not line.startswith("import time:")]
    assert result.returncode == 2 and len(own) == 1 and str(missing) in own[0], own  # said by the node: after rclpy
    assert "rclpy" in {line.rsplit("|", 1)[-1].strip() for line in result.stderr.splitlines()}
