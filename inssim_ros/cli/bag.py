"""``inssim_bag``: write a scenario's simulated sensor data as a rosbag2 (what the live node publishes).

    inssim_bag SCENARIO.yaml -o OUT [--storage mcap|sqlite3] [--compression zstd|lz4] [--seed N] [--start-time T]
        [--duration-s S] [--force] [--allow-large] [--quiet]

``--start-time``: stamp of t = 0, seconds since 1970 or ISO 8601 UTC (default 2025-01-01T00:00:00Z, so the
same scenario and seed give the same bag). The bag is written in a scratch folder beside OUT and appears at
OUT only when closed; its storage file has a fixed name (``inssim_0.mcap`` / ``inssim_0.db3``), so the bytes
do not depend on OUT's name. An existing OUT is refused without ``--force`` (and with it, unless it is a bag).
SIGINT or SIGTERM finishes the current block of epochs (one chunk of the stream), closes the bag (readable,
marked partial) and says how far it got (exit 130 / 143); before the first epoch is written, nothing is left
at all. ``--compression`` compresses the MCAP chunks (as rosbag2's storage presets do; readers decompress
them transparently). On a terminal, a run longer than 2 s shows a progress line on stderr.
"""

from __future__ import annotations

import sys
from pathlib import Path

from inssim_ros.cli.budget import OutputKind, add_allow_large_argument, estimate, refusal
from inssim_ros.cli.common import (
    ArgumentParser,
    ExitStatus,
    parse_arguments,
    positive_float,
    prepare_output,
    report,
    seed_argument,
    start_time_argument,
)
from inssim_ros.cli.export import open_stream, print_notes, warm_up
from inssim_ros.cli.progress import ProgressLine, add_quiet_argument
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.gps_time import DEFAULT_START_TIME, parse_start_time_ns
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.process import received_signal, signal_name, signal_status, working
from inssim_ros.ros.bag import BAG_METADATA, BAG_NAME, BagStorage, ChunkCompression, write_bag
from inssim_ros.scratch import OutputExistsError, Scratch, check_target

PROGRAM = "inssim_bag"
NUMERIC_OPTIONS = ("--seed", "--start-time", "--duration-s")


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="Write the simulated IMU, GNSS and truth of a "
                                     "scenario as a rosbag2 (the live node's topics and messages).")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="bag directory to create")
    parser.add_argument("--storage", choices=[s.value for s in BagStorage], default=BagStorage.MCAP.value)
    parser.add_argument("--compression", choices=[c.value for c in ChunkCompression if c is not ChunkCompression.NONE],
                        help="compress the MCAP chunks (default: none)")
    parser.add_argument("--seed", type=seed_argument, metavar="N", help="override the scenario's seed")
    parser.add_argument("--start-time", type=start_time_argument, default=parse_start_time_ns(DEFAULT_START_TIME),
                        metavar="T", help=f"stamp of t = 0 (default {DEFAULT_START_TIME})")
    parser.add_argument("--duration-s", type=positive_float, metavar="S", help="stop after S seconds of the scenario")
    parser.add_argument("--force", action="store_true", help="replace OUT if it is a bag")
    add_allow_large_argument(parser, output="the bag")
    add_quiet_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parse_arguments(build_parser(), argv, NUMERIC_OPTIONS)
    compression = ChunkCompression(args.compression or ChunkCompression.NONE.value)
    try:
        if compression is not ChunkCompression.NONE and BagStorage(args.storage) is not BagStorage.MCAP:
            raise ScenarioError("--compression", "", f"{args.compression} compresses MCAP chunks; the sqlite3 storage "
                                "is written uncompressed (use --storage mcap)")
        check_target(args.output, force=args.force, kind="rosbag2 bag", marker=BAG_METADATA)
        scenario = load_scenario(args.scenario)
        cost = estimate(scenario, {OutputKind.BAG}, duration_s=args.duration_s)
        if cost.epochs < 1:
            raise ScenarioError(str(args.scenario), "", f"--duration-s {args.duration_s:g} is shorter than one IMU "
                                f"interval ({1 / scenario.imu_rate_hz:g} s)")
        problem = refusal(cost, args.output, allow_large=args.allow_large)
        if problem is not None:
            raise ScenarioError(str(args.scenario), "", problem)
        stream = open_stream(scenario, seed=args.seed)
        last_epoch = cost.epochs
    except (ScenarioError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    print_notes(PROGRAM, stream)
    warm_up(stream)
    prepare_output(PROGRAM, args.output)
    with working(), ProgressLine(PROGRAM, last_epoch, unit="epochs", quiet=args.quiet) as progress:
        try:
            with Scratch(args.output, directory=True) as scratch:
                print(f"{PROGRAM}: writing {args.output} ({args.storage}, seed {stream.seed}, {last_epoch} epochs)",
                      flush=True)
                result = write_bag(stream, scratch.path / BAG_NAME, storage=BagStorage(args.storage),
                                   start_ns=args.start_time, duration_s=args.duration_s,
                                   stop=lambda: received_signal() is not None, progress=progress.update,
                                   compression=compression)
                signum = received_signal()
                if signum is not None and result.imu_count == 0:
                    report(PROGRAM, f"interrupted by {signal_name(signum)}", f"before the first epoch; nothing was "
                           f"written to {args.output}")
                    return signal_status(signum)
                scratch.commit(scratch.path / BAG_NAME)
        except OSError as exc:
            progress.close()
            report(PROGRAM, "error", f"cannot write {args.output}: {exc.strerror or exc}")
            return ExitStatus.RUNTIME_ERROR
        progress.close()
    total = sum(result.counts.values())
    topics = ", ".join(f"{name} {count}" for name, count in result.counts.items())
    if result.partial:
        signum = received_signal()
        report(PROGRAM, f"interrupted by {signal_name(signum)}", f"stopped at t = {result.last_time_s:.3f} s; "
               f"{args.output} is a partial bag (closed and readable): {total} messages ({topics})")
        return signal_status(signum)
    print(f"wrote {args.output} ({args.storage}, seed {stream.seed}): {total} messages, t = 0 .. "
          f"{result.last_time_s:.3f} s ({topics})")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
