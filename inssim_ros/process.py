"""What every program shares as a process: entry points, exit statuses, and signals.

The console scripts enter through this module (standard library only), so that SIGINT, SIGTERM
and SIGHUP are handled from the program's first line, before numpy, numba or rclpy are imported
(:func:`run`). A signal then has two meanings, by the program's phase:

- **starting** (reading input, loading kernels: nothing written yet): the process ends at once
  with one line (``program: interrupted by SIGINT during start-up; nothing was written or published``) and
  exit status 128 + the signal number (130 for SIGINT, 143 for SIGTERM, 129 for SIGHUP);
- **working** (inside :func:`working`): the signal is recorded and the program stops at its next
  clean point (it polls :func:`received_signal`): a bag is closed and marked partial, an export's
  scratch folder is removed, the node finishes the current epoch; a one-line summary, the same
  exit status. A second signal while stopping ends the process at once (its scratch folder, with a
  recognizable name, is then removed by the next run writing to that folder: :mod:`inssim_ros.scratch`).

A handler that only sets a flag or exits never raises inside library code, so no "Exception ignored"
noise from half-finished imports or compiler objects.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
from collections.abc import Iterator
from enum import IntEnum
from typing import NoReturn

HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
DEBUG_VARIABLE = "INSSIM_DEBUG"  # set to 1 for a traceback on an internal error


class ExitStatus(IntEnum):
    """Process exit statuses of the programs (after a signal: 128 + its number, :func:`signal_status`)."""

    OK = 0
    RUNTIME_ERROR = 1  # the input was fine, something failed while running (e.g. disk full)
    BAD_INPUT = 2  # bad arguments or a bad scenario: nothing was done
    INTERRUPTED = 130  # SIGINT
    TERMINATED = 143  # SIGTERM


# Program name -> "module:function" of its main(); the modules are imported only after the handlers exist.
PROGRAMS = {
    "inssim_export": "inssim_ros.cli.export:main",
    "inssim_bag": "inssim_ros.cli.bag:main",
    "inssim_report": "inssim_ros.cli.report:main",
    "inssim_allan": "inssim_ros.cli.allan:main",
    "inssim_node": "inssim_ros.ros.node:main",
    "inssim_evaluate": "inssim_ros.cli.evaluate:main",
    "inssim_filter": "inssim_ros.cli.filter:main",
    "inssim_validate": "inssim_ros.cli.validate:main",
    "inssim_filter_node": "inssim_ros.ros.filter_node:main",
    "inssim_campaign": "inssim_ros.cli.campaign:main",
}

# Programs whose command line is read before their module is imported ("module:function", called with the program
# and its argv; it returns the exit status when the program ends there: --help printed, or the arguments refused):
# the nodes' modules import rclpy, which takes a second to load, and a node must not start for either.
PREFLIGHT = {
    "inssim_node": "inssim_ros.ros.parameters:preflight",
    "inssim_filter_node": "inssim_ros.ros.parameters:preflight",
}


# What a second signal, which ends the process at once, leaves undone: the file writers' scratch folder, the nodes'
# unfinished work.
SCRATCH_LEFT_BEHIND = "a scratch folder left behind is removed by the next run writing there"
HARD_STOP_CONSEQUENCES = {
    "inssim_node": "the epoch being published may be incomplete, and no summary follows",
    "inssim_filter_node": "the epochs it held are not filtered or published, and no summary follows",
}


class Interrupted(BaseException):
    """Raised by a program's own loop when it sees a recorded signal, to unwind to its cleanup."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal_name(signum))
        self.signum = signum


def signal_name(signum: int) -> str:
    """``SIGINT``, ``SIGTERM``, ..."""
    return signal.Signals(signum).name


def signal_status(signum: int) -> int:
    """The exit status after a signal: 128 + its number (the shell's convention)."""
    return 128 + int(signum)


class _State:
    """The process's signal state (one per process; the handlers run in the main thread)."""

    program = "inssim"
    working_depth = 0
    received: int | None = None


def _say(line: str) -> None:
    """Write one line to stderr from a signal handler (no buffered stream: it may be mid-write)."""
    with contextlib.suppress(OSError, ValueError, RuntimeError):
        sys.stdout.flush()
    with contextlib.suppress(OSError):
        os.write(2, (line + "\n").encode("utf-8", "replace"))


def _handle(signum: int, frame: object) -> None:
    if _State.working_depth == 0:
        _say(f"{_State.program}: interrupted by {signal_name(signum)} during start-up; nothing was written or "
             "published")
        os._exit(signal_status(signum))
    if _State.received is not None:
        consequence = HARD_STOP_CONSEQUENCES.get(_State.program, SCRATCH_LEFT_BEHIND)
        _say(f"{_State.program}: {signal_name(signum)} again while stopping; stopped at once ({consequence})")
        os._exit(signal_status(signum))
    _State.received = signum


def install_handlers(program: str) -> None:
    """Handle SIGINT, SIGTERM and SIGHUP as described in the module docstring, and accept them (a parent may
    have started us with them blocked, so that none arrives before this point)."""
    _State.program = program
    for signum in HANDLED_SIGNALS:
        signal.signal(signum, _handle)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, HANDLED_SIGNALS)


@contextlib.contextmanager
def working() -> Iterator[None]:
    """While inside, a signal is recorded (:func:`received_signal`) instead of ending the process."""
    _State.working_depth += 1
    try:
        yield
    finally:
        _State.working_depth -= 1


def received_signal() -> int | None:
    """The signal received while working, if any."""
    return _State.received


def check_signal() -> None:
    """Raise :class:`Interrupted` if a signal was received while working."""
    if _State.received is not None:
        raise Interrupted(_State.received)


def run(program: str, argv: list[str] | None = None) -> NoReturn:
    """Install the handlers, read the command line first where :data:`PREFLIGHT` says so, import the program and
    run its ``main``; exit with its status.

    Whatever escapes ``main`` is an internal error: one line, exit 1 (``INSSIM_DEBUG=1`` shows the traceback).
    """
    from inssim_ros import environment  # standard library only; may restart the process (its docstring)

    environment.prepare(program)
    install_handlers(program)
    module_name, function_name = PROGRAMS[program].split(":")
    try:
        status = None
        if program in PREFLIGHT:
            check_module, check_function = PREFLIGHT[program].split(":")
            status = getattr(importlib.import_module(check_module), check_function)(
                program, sys.argv if argv is None else argv)
        if status is None:
            main = getattr(importlib.import_module(module_name), function_name)
            status = main() if argv is None else main(argv)
    except SystemExit:
        raise
    except Interrupted as exc:
        status = signal_status(exc.signum)
    except BrokenPipeError:  # stdout closed by the reader (| head): nothing more to say
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        status = ExitStatus.RUNTIME_ERROR
    except MemoryError:
        print(f"{program}: error: out of memory", file=sys.stderr)
        status = ExitStatus.RUNTIME_ERROR
    except Exception as exc:
        if os.environ.get(DEBUG_VARIABLE):
            raise
        print(f"{program}: internal error: {type(exc).__name__}: {exc} (please report it; {DEBUG_VARIABLE}=1 "
              "shows the traceback)", file=sys.stderr)
        status = ExitStatus.RUNTIME_ERROR
    sys.exit(int(status))


def export() -> NoReturn:
    """Console script ``inssim_export``."""
    run("inssim_export")


def bag() -> NoReturn:
    """Console script ``inssim_bag``."""
    run("inssim_bag")


def report() -> NoReturn:
    """Console script ``inssim_report``."""
    run("inssim_report")


def allan() -> NoReturn:
    """Console script ``inssim_allan``."""
    run("inssim_allan")


def evaluate() -> NoReturn:
    """Console script ``inssim_evaluate``."""
    run("inssim_evaluate")


def filter_() -> NoReturn:
    """Console script ``inssim_filter``."""
    run("inssim_filter")


def validate() -> NoReturn:
    """Console script ``inssim_validate``."""
    run("inssim_validate")


def campaign() -> NoReturn:
    """Console script ``inssim_campaign``."""
    run("inssim_campaign")


def filter_node() -> NoReturn:
    """Console script ``inssim_filter_node`` (also ``ros2 run inssim_ros inssim_filter_node``)."""
    run("inssim_filter_node")


def node() -> NoReturn:
    """Console script ``inssim_node`` (also ``ros2 run inssim_ros inssim_node``)."""
    run("inssim_node")


if __name__ == "__main__":  # python -m inssim_ros.process PROGRAM [args]: what the Python API starts
    if len(sys.argv) < 2 or sys.argv[1] not in PROGRAMS:
        sys.exit(f"usage: python -m inssim_ros.process {{{','.join(PROGRAMS)}}} [arguments]")
    # Through the imported module, not this __main__ copy: the programs share its signal state.
    from inssim_ros import process as _process

    _program = sys.argv.pop(1)
    sys.argv[0] = _program
    _process.run(_program)
