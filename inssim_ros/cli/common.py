"""What every command-line program shares: error reporting and exit statuses."""

from __future__ import annotations

import argparse
import sys
from enum import IntEnum

from inssim_ros.core.gps_time import parse_start_time_ns


class ExitStatus(IntEnum):
    """Process exit statuses of the programs."""

    OK = 0
    RUNTIME_ERROR = 1  # the input was fine, something failed while running (e.g. disk full)
    BAD_INPUT = 2  # bad arguments or a bad scenario: nothing was done
    INTERRUPTED = 130


def report(program: str, kind: str, message: str) -> None:
    """One line on stderr: ``program: kind: message``."""
    print(f"{program}: {kind}: {message}", file=sys.stderr)


def seed_argument(text: str) -> int:
    """``--seed``: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def start_time_argument(text: str) -> int:
    """``--start-time``: seconds since 1970, or an ISO 8601 time (UTC unless it says otherwise); Unix ns."""
    try:
        return parse_start_time_ns(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
