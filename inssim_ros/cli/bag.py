"""``inssim_bag``: write a scenario's simulated sensor data as a rosbag2 (what the live node publishes).

    inssim_bag SCENARIO.yaml -o OUT [--storage mcap|sqlite3] [--seed N] [--start-time T] [--duration-s S] [--force]

``--start-time``: stamp of t = 0, seconds since 1970 or ISO 8601 UTC (default 2025-01-01T00:00:00Z, so the
same scenario and seed give the same bag). The bag appears at OUT only when closed; an existing OUT is
refused without ``--force``. Ctrl-C finishes the current epoch, closes the bag (readable, marked partial)
and says how far it got; exit status 130.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from inssim_ros.cli.common import ExitStatus, report, seed_argument, start_time_argument
from inssim_ros.cli.export import open_stream, print_notes
from inssim_ros.core.gps_time import DEFAULT_START_TIME, parse_start_time_ns
from inssim_ros.core.scenario import ScenarioError
from inssim_ros.ros.bag import BagStorage, write_bag

PROGRAM = "inssim_bag"


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = argparse.ArgumentParser(prog=PROGRAM, description="Write the simulated IMU, GNSS and truth of a "
                                     "scenario as a rosbag2 (the live node's topics and messages).")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="bag directory to create")
    parser.add_argument("--storage", choices=[s.value for s in BagStorage], default=BagStorage.MCAP.value)
    parser.add_argument("--seed", type=seed_argument, metavar="N", help="override the scenario's seed")
    parser.add_argument("--start-time", type=start_time_argument, default=parse_start_time_ns(DEFAULT_START_TIME),
                        metavar="T", help=f"stamp of t = 0 (default {DEFAULT_START_TIME})")
    parser.add_argument("--duration-s", type=float, metavar="S", help="stop after S seconds of the scenario")
    parser.add_argument("--force", action="store_true", help="replace OUT if it exists")
    return parser


def _progress_bar(fraction: float) -> None:
    filled = int(40 * min(fraction, 1.0))
    print(f"\r{PROGRAM}: [{'#' * filled}{' ' * (40 - filled)}] {100 * fraction:3.0f}%", end="", file=sys.stderr,
          flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.duration_s is not None and not args.duration_s > 0:
        report(PROGRAM, "error", f"--duration-s: must be > 0, got {args.duration_s}")
        return ExitStatus.BAD_INPUT
    try:
        stream = open_stream(args.scenario, seed=args.seed)
    except ScenarioError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    if args.output.exists() and not args.force:
        report(PROGRAM, "error", f"{args.output} exists (use --force to replace it)")
        return ExitStatus.BAD_INPUT
    print_notes(stream)
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    terminal = sys.stderr.isatty()
    try:
        result = write_bag(stream, args.output, storage=BagStorage(args.storage), start_ns=args.start_time,
                           duration_s=args.duration_s, force=args.force, stop=stop,
                           progress=_progress_bar if terminal else None)
    except OSError as exc:
        report(PROGRAM, "error", f"cannot write {args.output}: {exc.strerror or exc}")
        return ExitStatus.RUNTIME_ERROR
    finally:
        signal.signal(signal.SIGINT, previous)
        if terminal:
            print(file=sys.stderr)
    total = sum(result.counts.values())
    topics = ", ".join(f"{name} {count}" for name, count in result.counts.items())
    if result.partial:
        report(PROGRAM, "interrupted", f"stopped at t = {result.last_time_s:.3f} s; {args.output} is a partial bag "
               f"(closed and readable): {total} messages ({topics})")
        return ExitStatus.INTERRUPTED
    print(f"wrote {args.output} ({args.storage}, seed {stream.seed}): {total} messages, t = 0 .. "
          f"{result.last_time_s:.3f} s ({topics})")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
