"""A progress line on stderr for runs that take a while: done / total, rate and time left.

    inssim_export: 312,000 / 720,000 epochs (43%), 512,000 epochs/s, 1 s left

Shown only when stderr is a terminal, the program was not given ``--quiet``, and the run has lasted
:data:`SHOW_AFTER_S` (``INSSIM_PROGRESS_AFTER_S`` overrides it); rewritten in place at most every
:data:`REFRESH_S`, and finished with a newline, so a short run prints nothing and a log file stays clean.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from typing import TextIO

SHOW_AFTER_S = 2.0
REFRESH_S = 0.2
AFTER_ENV = "INSSIM_PROGRESS_AFTER_S"


def add_quiet_argument(parser: argparse.ArgumentParser) -> None:
    """The programs' ``--quiet``: no progress line."""
    parser.add_argument("--quiet", action="store_true",
                        help=f"no progress line (it is shown only on a terminal, after {SHOW_AFTER_S:g} s)")


def show_after_s() -> float:
    """:data:`SHOW_AFTER_S`, or the environment's ``INSSIM_PROGRESS_AFTER_S`` if it is a number >= 0."""
    try:
        value = float(os.environ.get(AFTER_ENV, SHOW_AFTER_S))
    except ValueError:
        return SHOW_AFTER_S
    return value if value >= 0.0 else SHOW_AFTER_S


def duration_text(seconds: float, *, digits: str = ".3g", second_digits: str = ".2g") -> str:
    """``1.2 h``, ``4.1 min`` or ``8.5 s`` (format specs for hours and minutes, and for seconds)."""
    if seconds >= 3600:
        return f"{seconds / 3600:{digits}} h"
    if seconds >= 60:
        return f"{seconds / 60:{digits}} min"
    return f"{seconds:{second_digits}} s"


class ProgressLine:
    """``update(done)`` as work proceeds, ``close()`` at the end (or use it as a context manager).

    ``unit`` names what is counted (epochs, messages); ``clock`` and ``stream`` are for tests."""

    def __init__(self, program: str, total: int, *, unit: str, quiet: bool = False, stream: TextIO | None = None,
                 clock: Callable[[], float] = time.monotonic, after_s: float | None = None) -> None:
        self.program, self.total, self.unit = program, total, unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = not quiet and self.stream.isatty()
        self.clock = clock
        self.after_s = show_after_s() if after_s is None else after_s
        self.started = clock()
        self.shown = False
        self._next = self.started + self.after_s

    def __enter__(self) -> ProgressLine:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def line(self, done: int, elapsed_s: float) -> str:
        """The text for ``done`` of :attr:`total` after ``elapsed_s``."""
        rate = done / elapsed_s if elapsed_s > 0 else 0.0
        text = f"{self.program}: {done:,} / {self.total:,} {self.unit}"
        if self.total > 0:
            text += f" ({100 * done / self.total:.0f}%)"
        text += f", {rate:,.0f} {self.unit}/s"
        if rate > 0 and self.total > done:
            text += f", {duration_text((self.total - done) / rate, digits='.1f', second_digits='.0f')} left"
        return text

    def update(self, done: int) -> None:
        """Redraw the line if it is time to."""
        if not self.enabled:
            return
        now = self.clock()
        if now < self._next:
            return
        self._next = now + REFRESH_S
        self.stream.write("\r\x1b[K" + self.line(done, now - self.started))
        self.stream.flush()
        self.shown = True

    def close(self, done: int | None = None) -> None:
        """End the line (with the final count, if given) if it was shown."""
        if self.shown:
            if done is not None:
                self.stream.write("\r\x1b[K" + self.line(done, self.clock() - self.started))
            self.stream.write("\n")
            self.stream.flush()
            self.shown = False
