"""``inssim_export``: write a scenario's truth and sensor outputs as CSV files.

    inssim_export SCENARIO.yaml -o DIR [--seed N] [--imu-rate-hz N] [--format csv|parquet|gins ...]
        [--start-time T] [--force] [--allow-large] [--quiet]

The scenario gives motion segments or a trajectory file; either way the same files come out
(:mod:`inssim_ros.outputs.csv_files`): ``truth.csv``, ``imu_true.csv``, ``imu.csv``, ``errors.csv``,
``gnss.csv`` (when the scenario has a receiver), the aiding sensors' ``gnss_heading.csv``, ``odometer.csv``,
``barometer.csv``, ``magnetometer.csv`` (when configured) and ``run.yaml`` (seed, grades, resolved error terms);
with ``--format parquet`` the same tables as ``.parquet`` files (run.yaml's text in each file's metadata
under ``inssim_ros.run``), with ``--format gins`` the text layout of :mod:`inssim_ros.outputs.gins_files`.
On a terminal, a run longer than 2 s shows a progress line on stderr (:mod:`inssim_ros.cli.progress`).
DIR is written as a scratch folder beside it and renamed into place when complete, so it is either
absent or complete; an existing non-empty DIR needs ``--force`` (and must be an export: it holds
``run.yaml``). Prints a summary. Exit status 2 for bad input, with one line naming the file and the field;
SIGINT/SIGTERM remove the scratch folder (exit 130/143).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from enum import Enum
from pathlib import Path

import yaml

from inssim_ros.cli.budget import OutputKind, add_allow_large_argument, estimate, refusal
from inssim_ros.cli.common import (
    ArgumentParser,
    ExitStatus,
    finite_float,
    parse_arguments,
    prepare_output,
    report,
    seed_argument,
    start_time_argument,
    write_folder,
)
from inssim_ros.cli.progress import ProgressLine, add_quiet_argument
from inssim_ros.core.run_record import run_description
from inssim_ros.core.sample_stream import SampleChunk, SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.gps_time import DEFAULT_START_TIME, gps_week_and_start_sow, parse_start_time_ns
from inssim_ros.core.scenario.limits import Bound, violation
from inssim_ros.core.scenario.scenario import Scenario, load_scenario
from inssim_ros.core.sensors.sampling import SensorTimingError
from inssim_ros.core.summary import TrajectorySummary
from inssim_ros.outputs.csv_files import (
    ERRORS,
    ERRORS_COLUMNS,
    GNSS,
    GNSS_COLUMNS,
    GNSS_INTEGER_COLUMNS,
    IMU,
    IMU_COLUMNS,
    IMU_TRUE,
    RUN_YAML,
    TRUTH,
    TRUTH_COLUMNS,
    AidingTables,
    SensorTables,
    TruthTables,
)
from inssim_ros.outputs.files import OutputFiles, TableFormat
from inssim_ros.outputs.gins_files import (
    GNSS_TXT,
    GNSS_TXT_COLUMNS,
    IMU_TXT,
    IMU_TXT_COLUMNS,
    TRUTH_NAV,
    TRUTH_NAV_COLUMNS,
    GinsTextWriter,
)
from inssim_ros.outputs.tables import TextTable, default_text_backend, parquet_missing, text_backend_note
from inssim_ros.process import check_signal
from inssim_ros.scratch import OutputExistsError, check_target

PROGRAM = "inssim_export"
NUMERIC_OPTIONS = ("--seed", "--imu-rate-hz", "--start-time")


class ExportFormat(Enum):
    """What ``--format`` writes."""

    CSV = "csv"
    PARQUET = "parquet"
    GINS = "gins"


OUTPUT_KINDS = {ExportFormat.CSV: OutputKind.CSV, ExportFormat.PARQUET: OutputKind.PARQUET,
                ExportFormat.GINS: OutputKind.GINS}
TABLE_FORMATS = {ExportFormat.CSV: TableFormat.CSV, ExportFormat.PARQUET: TableFormat.PARQUET}
RUN_METADATA_KEY = "inssim_ros.run"  # a Parquet file's key-value metadata: run.yaml's text


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="Write the truth and the simulated IMU and GNSS "
                                     "outputs of a scenario as CSV files.")
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument("--seed", type=seed_argument, metavar="N", help="override the scenario's seed")
    parser.add_argument("--imu-rate-hz", type=finite_float, metavar="N", help="override the scenario's IMU rate")
    parser.add_argument("--format", choices=[f.value for f in ExportFormat], action="append",
                        help="csv (default), parquet (the same tables, one .parquet file each) and/or gins "
                        "(imu.txt, gnss.txt, truth.nav); repeat for several")
    parser.add_argument("--start-time", type=start_time_argument, default=parse_start_time_ns(DEFAULT_START_TIME),
                        metavar="T", help=f"UTC of t = 0 for the GPS week/seconds of the gins files, seconds since "
                        f"1970 or ISO 8601 (default {DEFAULT_START_TIME})")
    parser.add_argument("--force", action="store_true", help="replace DIR if it is an earlier export")
    add_allow_large_argument(parser, output="the output")
    add_quiet_argument(parser)
    return parser


def open_stream(scenario: Scenario, *, imu_rate_hz: float | None = None, seed: int | None = None) -> SampleStream:
    """The sample stream of a loaded scenario; raises ScenarioError with the file and field named."""
    try:
        return SampleStream(scenario, seed=seed, imu_rate_hz=imu_rate_hz)
    except SensorTimingError as exc:
        raise ScenarioError(scenario.source, exc.field, str(exc)) from None
    except ValueError as exc:
        field = "imu.rate_hz" if imu_rate_hz is None else "--imu-rate-hz"
        raise ScenarioError(scenario.source, field, str(exc)) from None


def check_imu_rate(scenario: Scenario, imu_rate_hz: float) -> None:
    """``--imu-rate-hz``: positive, plausible, and on the GNSS epochs (before the stream is built)."""
    if not imu_rate_hz > 0.0:
        raise ScenarioError(scenario.source, "--imu-rate-hz", f"the IMU rate must be a positive number of Hz, got "
                            f"{imu_rate_hz:g}")
    problem = violation(Bound.IMU_RATE, imu_rate_hz)
    if problem is not None:
        raise ScenarioError(scenario.source, "--imu-rate-hz", f"the IMU rate {problem}")


def print_notes(program: str, stream: SampleStream) -> None:
    """Tell the user about anything in the input they may not have intended."""
    for note in stream.notes():
        report(program, "note", note)


def warm_up(stream: SampleStream) -> None:
    """Load the compiled kernels (one epoch of the stream) before anything is written, so that a signal during
    the load still means "nothing written" (:mod:`inssim_ros.process`)."""
    next(stream.chunks(chunk_size=1))


def write_export(stream: SampleStream, folder: Path, formats: set[ExportFormat], *, start_time_ns: int,
                 week: int, start_sow: float, summary: TrajectorySummary,
                 observer: Callable[[SampleChunk], None] | None = None,
                 progress: Callable[[int], None] | None = None) -> list[str]:
    """Every file of the export into ``folder``, chunk by chunk (a received signal stops it between chunks:
    :class:`~inssim_ros.process.Interrupted`); returns the file names. ``observer`` sees every chunk too;
    ``progress`` is told the epochs done after each."""
    description = {**run_description(stream), "start_time_unix_ns": start_time_ns, "gps_week": week,
                   "gps_start_sow": start_sow}
    run_yaml = yaml.safe_dump(description, sort_keys=False)
    with OutputFiles(folder) as files:
        writers = []
        for export_format in sorted(formats & TABLE_FORMATS.keys(), key=list(ExportFormat).index):
            table_format = TABLE_FORMATS[export_format]

            def table(stem: str, columns: tuple[str, ...], integer_columns: tuple[str, ...] = (),
                      table_format: TableFormat = table_format):
                return files.table(stem, columns, table_format, integer_columns=integer_columns,
                                   metadata={RUN_METADATA_KEY: run_yaml})

            truth = TruthTables(table(TRUTH, TRUTH_COLUMNS), table(IMU_TRUE, IMU_COLUMNS), stream.truth.initial)
            imu, errors = table(IMU, IMU_COLUMNS), table(ERRORS, ERRORS_COLUMNS)
            gnss = None if stream.gnss_model is None else table(GNSS, GNSS_COLUMNS, GNSS_INTEGER_COLUMNS)
            sensors = SensorTables(imu, errors, gnss)
            aiding = AidingTables(stream, table)
            writers += [truth.add_chunk, sensors.add, aiding.add]
        if ExportFormat.GINS in formats:
            def text(name: str, columns: tuple[str, ...]) -> TextTable:
                return files.text_table(name, columns, separator=" ", header=False)

            gins = GinsTextWriter(text(IMU_TXT, IMU_TXT_COLUMNS),
                                  None if stream.gnss_model is None else text(GNSS_TXT, GNSS_TXT_COLUMNS),
                                  text(TRUTH_NAV, TRUTH_NAV_COLUMNS), stream.truth.initial, week=week,
                                  start_sow=start_sow)
            writers.append(gins.add)
        if observer is not None:
            writers.append(observer)
        files.open_text(RUN_YAML).write(run_yaml)
        for chunk in stream.chunks():
            check_signal()
            for write in writers:
                write(chunk)
            summary.add(chunk.truth)
            if progress is not None:
                progress(int(chunk.truth.epoch[-1]))
        return files.names


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parse_arguments(build_parser(), argv, NUMERIC_OPTIONS)
    formats = {ExportFormat(f) for f in args.format or [ExportFormat.CSV.value]}
    week, start_sow = gps_week_and_start_sow(args.start_time)  # in the GPS era: start_time_argument checked it
    try:
        check_target(args.output, force=args.force, kind="inssim_export folder", marker=RUN_YAML)
        scenario = load_scenario(args.scenario)
        if args.imu_rate_hz is not None:
            check_imu_rate(scenario, args.imu_rate_hz)
        problem = refusal(estimate(scenario, {OUTPUT_KINDS[f] for f in formats}, imu_rate_hz=args.imu_rate_hz),
                          args.output, allow_large=args.allow_large)
        if problem is not None:
            raise ScenarioError(str(args.scenario), "", problem)
        if ExportFormat.PARQUET in formats and parquet_missing() is not None:
            raise ScenarioError(str(args.scenario), "", parquet_missing())
        stream = open_stream(scenario, imu_rate_hz=args.imu_rate_hz, seed=args.seed)
    except (ScenarioError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    print_notes(PROGRAM, stream)
    if formats & {ExportFormat.CSV, ExportFormat.GINS}:
        note = text_backend_note(default_text_backend())
        if note is not None:
            report(PROGRAM, "note", note)
    summary = TrajectorySummary(stream.truth.initial)
    warm_up(stream)
    prepare_output(PROGRAM, args.output)

    def write(folder: Path) -> list[str]:
        print(f"{PROGRAM}: writing {args.output} ({stream.truth.last_epoch} epochs)", flush=True)
        with ProgressLine(PROGRAM, stream.truth.last_epoch, unit="epochs", quiet=args.quiet) as progress:
            return write_export(stream, folder, formats, start_time_ns=args.start_time, week=week,
                                start_sow=start_sow, summary=summary, progress=progress.update)

    status, names = write_folder(PROGRAM, args.output, write)
    if status is not None:
        return status
    scenario = stream.scenario
    print(f"scenario: {scenario.source} ({scenario.name}), seed {stream.seed}")
    print(f"duration: {summary.duration_s:.3f} s, {stream.truth.epoch_count} epochs at {stream.imu_rate_hz:g} Hz")
    print(f"distance: {summary.distance_m:.3f} m")
    print(f"max speed: {summary.max_speed_mps:.3f} m/s")
    gnss = stream.gnss_model
    receiver = "none" if gnss is None else f"{gnss.grade}, {gnss.rate_hz:g} Hz"
    print(f"imu: {stream.imu_errors.grade}; gnss: {receiver}")
    print(f"wrote: {args.output} ({', '.join(names)}; {stream.truth.epoch_count} truth rows, "
          f"{stream.truth.last_epoch} IMU rows)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
