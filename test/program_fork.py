"""Run a console script's entry point in a process of its own, forked from a helper that imported the programs'
modules once.

The corpus runs about 300 programs that refuse their input. Started as console scripts, each spends about half
a second of CPU starting the interpreter and importing numpy, yaml and the package before it reads its input.
Forked from a helper that has done that once, the same entry point (``inssim_ros.process:export`` ...) runs in
a new process with its own limits, working folder, environment, argv, stdin (/dev/null), stdout (/dev/null)
and stderr (a file), and exits with the program's own status (atexit handlers run, streams flushed). What this
leaves out (the interpreter start, the console script's wrapper, the order of the first imports) every other
program test runs through the installed script.

A helper is a single-threaded process (``python program_fork.py``) that reads one JSON request per line on
stdin, forks, waits and answers one JSON line (``{"status": N}``, ``null`` if it killed the program after the
wall-time limit). One helper serves one caller thread; several run side by side. (multiprocessing's
forkserver is not used: under concurrent starts it loses exit statuses and reports 255, CPython issue 140867.)
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import importlib
import json
import os
import resource
import signal
import subprocess
import sys
import traceback
from importlib.metadata import entry_points
from pathlib import Path

# The programs' modules that import no ROS package (forking a process that loaded ROS libraries is avoided).
PRELOADED = ("inssim_ros.process", "inssim_ros.cli.common", "inssim_ros.cli.export", "inssim_ros.cli.report",
             "inssim_ros.cli.allan", "inssim_ros.cli.evaluate", "inssim_ros.cli.filter", "inssim_ros.cli.campaign")


@functools.cache
def entry_point(program: str) -> str:
    """``module:function`` of an installed console script of this package."""
    (found,) = [e for e in entry_points(group="console_scripts", name=program) if e.value.startswith("inssim_ros.")]
    return found.value


def _program(request: dict) -> None:
    """In the forked process: run the request's program and leave with its exit status."""
    status = 1
    try:
        for limit, value in request["limits"]:
            resource.setrlimit(limit, (value, value))
        os.chdir(request["cwd"])
        os.environ.clear()
        os.environ.update(request["env"])
        for fd, path, flags in ((0, os.devnull, os.O_RDONLY), (1, os.devnull, os.O_WRONLY),
                                (2, request["stderr_path"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
            opened = os.open(path, flags, 0o644)
            os.dup2(opened, fd)
            os.close(opened)
        module_name, function = request["target"].split(":")
        sys.argv = request["argv"]
        getattr(importlib.import_module(module_name), function)()
        status = 0
    except SystemExit as exc:
        status = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:
        traceback.print_exc()
    finally:
        atexit._run_exitfuncs()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        os._exit(status & 0xFF)


def _serve() -> None:
    """The helper's loop: one request line in, one fork, one answer line out."""
    for name in PRELOADED:
        importlib.import_module(name)
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        request = json.loads(line)
        pid = os.fork()
        if pid == 0:
            _program(request)
        killed: list[bool] = []

        def on_alarm(signum: int, frame: object, pid: int = pid, killed: list[bool] = killed) -> None:
            killed.append(True)
            os.kill(pid, signal.SIGKILL)

        signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, request["timeout_s"])
        _, wait_status = os.waitpid(pid, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)
        print(json.dumps({"status": None if killed else os.waitstatus_to_exitcode(wait_status)}), flush=True)


class ProgramHelper:
    """One helper process (a context manager); :meth:`run` is for one thread at a time."""

    def __init__(self) -> None:
        self._process = subprocess.Popen([sys.executable, str(Path(__file__).resolve())], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, text=True)
        assert json.loads(self._process.stdout.readline()) == {"ready": True}

    def __enter__(self) -> ProgramHelper:
        return self

    def __exit__(self, *exc: object) -> None:
        self._process.stdin.close()
        self._process.wait()

    def run(self, command: list[str], *, cwd: str, env: dict[str, str], stderr_path: str,
            limits: tuple[tuple[int, int], ...], timeout_s: float) -> int | None:
        """The exit status of ``command`` (an installed console script and its arguments, which become
        ``sys.argv`` as the script would have them), or None when it ran over ``timeout_s`` and was killed."""
        request = {"target": entry_point(os.path.basename(command[0])), "argv": command, "cwd": cwd, "env": env,
                   "stderr_path": stderr_path, "limits": limits, "timeout_s": timeout_s}
        self._process.stdin.write(json.dumps(request) + "\n")
        self._process.stdin.flush()
        return json.loads(self._process.stdout.readline())["status"]


if __name__ == "__main__":
    _serve()
