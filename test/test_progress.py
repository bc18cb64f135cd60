"""The progress line: only on a terminal, only after 2 s, never with --quiet; the programs show it on a tty."""

from __future__ import annotations

import io
import os
import pty
import subprocess

import pytest
from conftest import MINIMAL_SCENARIO, console_script

from inssim_ros.cli.progress import AFTER_ENV, ProgressLine


class Terminal(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        """Yes."""
        return True


class Clock:
    """A clock the test moves."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        """The time."""
        return self.now


def test_nothing_before_two_seconds_then_count_rate_and_time_left():
    """Within the first 2 s nothing is written; then done / total, the rate and the time left, redrawn in place;
    the end adds a newline."""
    stream, clock = Terminal(), Clock()
    line = ProgressLine("prog", 1000, unit="epochs", stream=stream, clock=clock, after_s=2.0)
    clock.now += 1.9
    line.update(190)
    assert stream.getvalue() == ""
    clock.now += 0.6
    line.update(250)
    assert stream.getvalue() == "\r\x1b[Kprog: 250 / 1,000 epochs (25%), 100 epochs/s, 8 s left"
    line.close(1000)
    assert stream.getvalue().endswith("prog: 1,000 / 1,000 epochs (100%), 400 epochs/s\n")


@pytest.mark.parametrize("quiet, stream", [(True, Terminal()), (False, io.StringIO())])
def test_quiet_or_not_a_terminal_writes_nothing(quiet, stream):
    """--quiet, or stderr not a terminal (a log file, a pipe): nothing at all."""
    clock = Clock()
    line = ProgressLine("prog", 10, unit="rows", quiet=quiet, stream=stream, clock=clock, after_s=0.0)
    clock.now += 5.0
    line.update(5)
    line.close(10)
    assert stream.getvalue() == ""


@pytest.mark.parametrize("quiet", [False, True])
def test_export_shows_the_line_on_a_terminal_unless_quiet(tmp_path, quiet):
    """inssim_export with its stderr on a pseudo-terminal (the delay set to 0 through INSSIM_PROGRESS_AFTER_S) draws
    the line and ends it; with --quiet the terminal gets nothing but its normal output."""
    scenario = tmp_path / "s.yaml"
    scenario.write_text(MINIMAL_SCENARIO)
    controller, terminal = pty.openpty()
    command = [str(console_script("inssim_export")), str(scenario), "-o", str(tmp_path / "out")]
    process = subprocess.Popen(command + (["--quiet"] if quiet else []), stdout=subprocess.PIPE, stderr=terminal,
                               env={**os.environ, AFTER_ENV: "0"})
    os.close(terminal)
    seen = b""
    while True:
        try:
            data = os.read(controller, 4096)
        except OSError:  # the program closed its side
            break
        if not data:
            break
        seen += data
    assert process.wait(timeout=120) == 0
    os.close(controller)
    if quiet:
        assert b"epochs/s" not in seen
    else:
        assert b"inssim_export: " in seen and b"/ 18,000 epochs" in seen and seen.endswith(b"\r\n")
