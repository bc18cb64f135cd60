"""What every command-line program shares: error lines, argument types, the argument parser's quirks."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn, TypeVar

from inssim_ros.core.scenario.gps_time import check_gps_era, parse_start_time_ns
from inssim_ros.core.scenario.limits import LIMITS, Bound
from inssim_ros.process import ExitStatus, Interrupted, check_signal, signal_name, signal_status, working
from inssim_ros.scratch import Scratch, sweep_stale

T = TypeVar("T")

__all__ = ["ArgumentParser", "ExitStatus", "finite_float", "parse_arguments", "positive_float", "prepare_output",
           "report", "seed_argument", "start_time_argument", "write_folder"]


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser, but a bad argument is one line (``prog: error: message``), like every other error."""

    def error(self, message: str) -> NoReturn:
        """One line on stderr, exit status 2."""
        self.exit(ExitStatus.BAD_INPUT, f"{self.prog}: error: {message} (--help shows the usage)\n")


def report(program: str, kind: str, message: str) -> None:
    """One line on stderr: ``program: kind: message``."""
    print(f"{program}: {kind}: {message}", file=sys.stderr)


def seed_argument(text: str) -> int:
    """``--seed``: a whole number >= 0 within :data:`Bound.SEED`'s range (as the scenario's ``seed``)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    limit = LIMITS[Bound.SEED]
    if value > limit.high:
        raise argparse.ArgumentTypeError(f"{value} is over {int(limit.high)} ({limit.reason})")
    return value


def finite_float(text: str) -> float:
    """A finite number (``inf`` and ``nan`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def start_time_argument(text: str) -> int:
    """``--start-time``: seconds since 1970, or an ISO 8601 time (UTC unless it says otherwise), within the GPS
    era (:func:`~inssim_ros.core.scenario.gps_time.check_gps_era`); Unix ns."""
    try:
        return check_gps_era(parse_start_time_ns(text))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _looks_like_a_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_arguments(parser: argparse.ArgumentParser, argv: Sequence[str] | None,
                    numeric_options: Sequence[str]) -> argparse.Namespace:
    """``parser.parse_args``, except that the value of one of ``numeric_options`` may be a negative number in
    any form (``--start-time -1e12``): argparse takes ``-1e12`` for an option and says "expected one argument"."""
    args = list(sys.argv[1:] if argv is None else argv)
    joined: list[str] = []
    index = 0
    while index < len(args):
        token = args[index]
        if (token in numeric_options and index + 1 < len(args) and args[index + 1].startswith("-")
                and _looks_like_a_number(args[index + 1])):
            joined.append(f"{token}={args[index + 1]}")
            index += 2
            continue
        joined.append(token)
        index += 1
    return parser.parse_args(joined)


def prepare_output(program: str, output: Path) -> None:
    """Before writing into ``output``'s folder: remove what runs stopped by SIGKILL left there, and say so."""
    for note in sweep_stale(output.parent if output.parent != Path("") else Path(".")):
        report(program, "note", note)


def write_guarded(program: str, output: Path, write: Callable[[], T], *, folder: bool) -> tuple[int | None, T | None]:
    """Run ``write`` with signals recorded meanwhile (:mod:`inssim_ros.process`): ``(None, what it returned)``;
    or, after one line on stderr, ``(exit status, None)`` when interrupted (``write`` leaves nothing behind then)
    or when writing failed (naming the folder ``output``, or the file that failed)."""
    with working():
        try:
            return None, write()
        except Interrupted as exc:
            report(program, f"interrupted by {signal_name(exc.signum)}",
                   f"nothing was written to {output}" if folder else "nothing was written")
            return signal_status(exc.signum), None
        except OSError as exc:
            target = f"to {output}" if folder else str(exc.filename or output)
            report(program, "error", f"cannot write {target}: {exc.strerror or exc}")
            return ExitStatus.RUNTIME_ERROR, None


def write_folder(program: str, output: Path, write: Callable[[Path], T]) -> tuple[int | None, T | None]:
    """Write the folder ``output`` as a scratch folder (``write(folder)``) renamed into place once complete
    (:func:`write_guarded`)."""
    def written() -> T:
        with Scratch(output, directory=True) as scratch:
            result = write(scratch.path)
            check_signal()
            scratch.commit()
        return result

    return write_guarded(program, output, written, folder=True)
