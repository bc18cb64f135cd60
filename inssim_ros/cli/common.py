"""What every command-line program shares: error reporting and exit statuses."""

from __future__ import annotations

import sys
from enum import IntEnum


class ExitStatus(IntEnum):
    """Process exit statuses of the programs."""

    OK = 0
    RUNTIME_ERROR = 1  # the input was fine, something failed while running (e.g. disk full)
    BAD_INPUT = 2  # bad arguments or a bad scenario: nothing was done
    INTERRUPTED = 130


def report(program: str, kind: str, message: str) -> None:
    """One line on stderr: ``program: kind: message``."""
    print(f"{program}: {kind}: {message}", file=sys.stderr)
