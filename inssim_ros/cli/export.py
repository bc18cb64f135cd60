"""``inssim_export``: write the truth of a scenario as CSV files.

    inssim_export SCENARIO.yaml -o DIR [--imu-rate-hz N]

The scenario gives motion segments or a trajectory file; either way the same files come out.
Writes ``truth.csv`` and ``imu_true.csv`` (see :mod:`inssim_ros.outputs.csv_files`)
and prints a summary. Exit status 2 for bad input, with one line naming the
file and the field.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from inssim_ros.cli.common import ExitStatus, report
from inssim_ros.core.scenario import ScenarioError, load_scenario
from inssim_ros.core.sources import open_truth_stream
from inssim_ros.core.summary import TrajectorySummary
from inssim_ros.core.truth import EpochStream
from inssim_ros.outputs.csv_files import IMU_TRUE_CSV, TRUTH_CSV, TruthCsvWriter
from inssim_ros.outputs.files import AtomicOutputFiles

PROGRAM = "inssim_export"


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = argparse.ArgumentParser(prog=PROGRAM, description="Write the truth (trajectory and true IMU) of a "
                                     "scenario as CSV files.")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--imu-rate-hz", type=float, metavar="N", help="override the scenario's IMU rate")
    return parser


def open_stream(scenario_path: Path, imu_rate_hz: float | None) -> EpochStream:
    """Load and validate; raises ScenarioError with the file and field named."""
    scenario = load_scenario(scenario_path)
    try:
        return open_truth_stream(scenario, imu_rate_hz=imu_rate_hz)
    except ValueError as exc:
        raise ScenarioError(str(scenario_path), "imu.rate_hz" if imu_rate_hz is None else "--imu-rate-hz",
                            str(exc)) from None


def print_notes(stream: EpochStream) -> None:
    """Tell the user about anything in the input they may not have intended."""
    for note in stream.notes():
        report(PROGRAM, "note", note)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        stream = open_stream(args.scenario, args.imu_rate_hz)
    except ScenarioError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    print_notes(stream)
    summary = TrajectorySummary(stream.initial)
    try:
        with AtomicOutputFiles(args.output) as files:
            writer = TruthCsvWriter(files.open_text(TRUTH_CSV), files.open_text(IMU_TRUE_CSV), stream.initial)
            for chunk in stream.chunks():
                writer.add(chunk)
                summary.add(chunk)
    except OSError as exc:
        report(PROGRAM, "error", f"cannot write to {args.output}: {exc.strerror or exc}")
        return ExitStatus.RUNTIME_ERROR
    except KeyboardInterrupt:
        report(PROGRAM, "error", f"interrupted; nothing was written to {args.output}")
        return ExitStatus.INTERRUPTED
    print(f"scenario: {stream.scenario.source} ({stream.scenario.name})")
    print(f"duration: {summary.duration_s:.3f} s, {stream.epoch_count} epochs at {stream.imu_rate_hz:g} Hz")
    print(f"distance: {summary.distance_m:.3f} m")
    print(f"max speed: {summary.max_speed_mps:.3f} m/s")
    print(f"wrote: {files.paths[0]} ({writer.truth_rows} rows), {files.paths[1]} ({writer.imu_rows} rows)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
