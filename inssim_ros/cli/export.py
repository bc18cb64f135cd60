"""``inssim_export``: write a scenario's truth and sensor outputs as CSV files.

    inssim_export SCENARIO.yaml -o DIR [--seed N] [--imu-rate-hz N] [--format csv|gins ...] [--start-time T]

The scenario gives motion segments or a trajectory file; either way the same files come out
(:mod:`inssim_ros.outputs.csv_files`): ``truth.csv``, ``imu_true.csv``, ``imu.csv``, ``errors.csv``,
``gnss.csv`` (when the scenario has a receiver) and ``run.yaml`` (seed, grades, resolved error terms);
with ``--format gins`` the text layout of :mod:`inssim_ros.outputs.gins_files`.
Prints a summary. Exit status 2 for bad input, with one line naming the file and the field.
"""

from __future__ import annotations

import argparse
import sys
from enum import Enum
from pathlib import Path

import yaml

from inssim_ros.cli.common import ExitStatus, report, seed_argument, start_time_argument
from inssim_ros.core.gnss import GnssTimingError
from inssim_ros.core.gps_time import DEFAULT_START_TIME, gps_week_and_start_sow, parse_start_time_ns
from inssim_ros.core.scenario import ScenarioError, load_scenario
from inssim_ros.core.sensors import SampleStream
from inssim_ros.core.summary import TrajectorySummary
from inssim_ros.outputs.csv_files import (
    ERRORS_CSV,
    GNSS_CSV,
    IMU_CSV,
    IMU_TRUE_CSV,
    RUN_YAML,
    TRUTH_CSV,
    SensorCsvWriter,
    TruthCsvWriter,
    run_description,
)
from inssim_ros.outputs.files import AtomicOutputFiles
from inssim_ros.outputs.gins_files import GNSS_TXT, IMU_TXT, TRUTH_NAV, GinsTextWriter

PROGRAM = "inssim_export"


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    parser = argparse.ArgumentParser(prog=PROGRAM, description="Write the truth and the simulated IMU and GNSS "
                                     "outputs of a scenario as CSV files.")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--seed", type=seed_argument, metavar="N", help="override the scenario's seed")
    parser.add_argument("--imu-rate-hz", type=float, metavar="N", help="override the scenario's IMU rate")
    parser.add_argument("--format", choices=[f.value for f in ExportFormat], action="append",
                        help="csv (default) and/or gins (imu.txt, gnss.txt, truth.nav); repeat for both")
    parser.add_argument("--start-time", type=start_time_argument, default=parse_start_time_ns(DEFAULT_START_TIME),
                        metavar="T", help=f"UTC of t = 0 for the GPS week/seconds of the gins files, seconds since "
                        f"1970 or ISO 8601 (default {DEFAULT_START_TIME})")
    return parser


class ExportFormat(Enum):
    """What ``--format`` writes."""

    CSV = "csv"
    GINS = "gins"


def open_stream(scenario_path: Path, *, imu_rate_hz: float | None = None, seed: int | None = None) -> SampleStream:
    """Load and validate; raises ScenarioError with the file and field named."""
    scenario = load_scenario(scenario_path)
    try:
        return SampleStream(scenario, seed=seed, imu_rate_hz=imu_rate_hz)
    except GnssTimingError as exc:
        raise ScenarioError(str(scenario_path), exc.field, str(exc)) from None
    except ValueError as exc:
        field = "imu.rate_hz" if imu_rate_hz is None else "--imu-rate-hz"
        raise ScenarioError(str(scenario_path), field, str(exc)) from None


def print_notes(stream: SampleStream) -> None:
    """Tell the user about anything in the input they may not have intended."""
    for note in stream.truth.notes():
        report(PROGRAM, "note", note)


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        stream = open_stream(args.scenario, imu_rate_hz=args.imu_rate_hz, seed=args.seed)
    except ScenarioError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    print_notes(stream)
    summary = TrajectorySummary(stream.truth.initial)
    formats = {ExportFormat(f) for f in args.format or [ExportFormat.CSV.value]}
    try:
        week, start_sow = gps_week_and_start_sow(args.start_time)
    except ValueError as exc:
        report(PROGRAM, "error", f"--start-time: {exc}")
        return ExitStatus.BAD_INPUT
    try:
        with AtomicOutputFiles(args.output) as files:
            writers = []
            if ExportFormat.CSV in formats:
                truth = TruthCsvWriter(files.open_text(TRUTH_CSV), files.open_text(IMU_TRUE_CSV),
                                       stream.truth.initial)
                sensors = SensorCsvWriter(files.open_text(IMU_CSV), files.open_text(ERRORS_CSV),
                                          None if stream.gnss_model is None else files.open_text(GNSS_CSV))
                writers += [lambda chunk: truth.add(chunk.truth, chunk.dtheta_true_b, chunk.dvel_true_b),
                            sensors.add]
            if ExportFormat.GINS in formats:
                gins = GinsTextWriter(files.open_text(IMU_TXT),
                                      None if stream.gnss_model is None else files.open_text(GNSS_TXT),
                                      files.open_text(TRUTH_NAV), stream.truth.initial, week=week,
                                      start_sow=start_sow)
                writers.append(gins.add)
            yaml.safe_dump({**run_description(stream), "start_time_unix_ns": args.start_time, "gps_week": week,
                            "gps_start_sow": start_sow}, files.open_text(RUN_YAML), sort_keys=False)
            for chunk in stream.chunks():
                for write in writers:
                    write(chunk)
                summary.add(chunk.truth)
    except OSError as exc:
        report(PROGRAM, "error", f"cannot write to {args.output}: {exc.strerror or exc}")
        return ExitStatus.RUNTIME_ERROR
    except KeyboardInterrupt:
        report(PROGRAM, "error", f"interrupted; nothing was written to {args.output}")
        return ExitStatus.INTERRUPTED
    scenario = stream.scenario
    print(f"scenario: {scenario.source} ({scenario.name}), seed {stream.seed}")
    print(f"duration: {summary.duration_s:.3f} s, {stream.truth.epoch_count} epochs at {stream.imu_rate_hz:g} Hz")
    print(f"distance: {summary.distance_m:.3f} m")
    print(f"max speed: {summary.max_speed_mps:.3f} m/s")
    gnss = stream.gnss_model
    receiver = "none" if gnss is None else f"{gnss.grade}, {gnss.rate_hz:g} Hz"
    print(f"imu: {stream.imu_errors.grade}; gnss: {receiver}")
    print(f"wrote: {args.output} ({', '.join(path.name for path in files.paths)}; {stream.truth.epoch_count} truth "
          f"rows, {stream.truth.last_epoch} IMU rows)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
