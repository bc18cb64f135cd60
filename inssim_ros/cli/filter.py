"""``inssim_filter``: the reference GNSS/INS filter on a run's files.

    inssim_filter INPUT -o OUT [--scenario FILE] [--no-velocity] [--no-gnss] [--initial-std P,V,A]
                  [--initial-error-seed N] [--odometer] [--nhc [STD_MPS]] [--heading] [--force]

INPUT is an ``inssim_export`` folder (csv format: imu.csv, gnss.csv, truth.csv, run.yaml; or the gins text
layout: imu.txt, gnss.txt, truth.nav, run.yaml) or an ``inssim_bag`` bag. The filter
(:mod:`inssim_ros.core.filter.reference_filter`) starts, as simulation benches do, from the truth at the first epoch
(t = 0 for an export; a bag's first ground-truth message) with small initial sigmas (``--initial-std``), plus
an initial error drawn with them if ``--initial-error-seed`` is given. Its noise settings and its normal
gravity come from ``run.yaml`` alone (every resolved term with its 1-sigma; the grade's preset only for what a
record from an earlier version lacks); ``--scenario`` gives the IMU error model from the scenario file instead
(its IMU rate and mounting must be the run's: a scenario of another rate or mounting is refused naming both).
OUT gets ``estimate.csv`` (truth.csv's columns, their 1-sigma, the estimated sensor errors and their 1-sigma)
and ``filter.yaml`` (the settings it ran with).

Vehicle aiding (an export folder in the csv format, or a bag): ``--odometer`` fuses odometer.csv's speeds (a
bag's ``odom/wheel``; contact point and 1-sigma from the run record), ``--nhc`` the non-holonomic constraint
(lateral and vertical velocity zero, 1-sigma 0.1 m/s unless given; at the odometer's epochs, or at 10 Hz without
one), ``--heading`` gnss_heading.csv's headings (a bag's ``gnss/heading``; baseline and 1-sigma from the run
record). An option whose data the input lacks is refused, not ignored.

What is refused (docs/evaluation.md, "What the filter refuses"): every table is read with its layout (numbers,
finite, in range, rows in time order, no repeated stamp; the file, line and column named); an export must be
whole (one IMU row per epoch for the duration its run.yaml records: a table cut short is refused with the rows
expected and found); this is a GNSS/INS filter, so an input without the run's fixes (no gnss.csv, gnss.txt or
fix messages, or a run without a receiver) is refused unless ``--no-gnss`` asks for an INS-only estimate (then
the fixes are not read, and a note says so).
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from inssim_ros.analysis.evaluation_files import STD_COLUMNS
from inssim_ros.analysis.filter_inputs import FilterInput, export_input, gins_input, gravity_from_run
from inssim_ros.analysis.filter_run import (
    DEFAULT_NHC_STD_MPS,
    AidingChoice,
    aiding_settings,
    constraint_measurements,
    initial_imu_state,
    initial_output,
    perturbed_state,
    settings_for,
    vehicle_euler,
)
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.cli.common import ArgumentParser, ExitStatus, prepare_output, report, seed_argument, write_folder
from inssim_ros.core.filter.reference_filter import (
    FilterOutput,
    FilterSettings,
    GnssFixes,
    Measurements,
    ReferenceFilter,
    SensorNoise,
)
from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.outputs.csv_files import (
    ERRORS_COLUMNS,
    IMU_CSV,
    TRUTH_COLUMNS,
    write_rows,
)
from inssim_ros.outputs.gins_files import IMU_TXT
from inssim_ros.process import check_signal
from inssim_ros.scratch import OutputExistsError, check_target

PROGRAM = "inssim_filter"
ESTIMATE_CSV = "estimate.csv"
FILTER_YAML = "filter.yaml"
SENSOR_COLUMNS = ERRORS_COLUMNS[1:]
ESTIMATE_COLUMNS = (*TRUTH_COLUMNS, *STD_COLUMNS, *SENSOR_COLUMNS, *(f"std_{name}" for name in SENSOR_COLUMNS))
CHUNK_ROWS = 65536


def describe_settings(settings: FilterSettings, mounting_rad: np.ndarray, start: str) -> dict:
    """``filter.yaml``: the settings, SI, and how the filter started."""
    def triad(noise: SensorNoise) -> dict:
        return {key: [float(v) for v in getattr(noise, key)] for key in noise.__dataclass_fields__}

    return {"initial_state": start,
            "initial_position_std_m": settings.initial_position_std_m.tolist(),
            "initial_velocity_std_mps": settings.initial_velocity_std_mps.tolist(),
            "initial_attitude_std_rad": settings.initial_attitude_std_rad.tolist(),
            "gyro": triad(settings.gyro), "accel": triad(settings.accel),
            "lever_arm_b_m": settings.lever_arm_b_m.tolist(), "imu_mounting_rad": mounting_rad.tolist(),
            "use_gnss_velocity": settings.use_velocity, "earth": settings.gravity.describe(),
            "odometer": None if settings.vehicle is None or not settings.vehicle.use_odometer else {
                "lever_arm_b_m": settings.vehicle.lever_arm_b_m.tolist(),
                "speed_std_mps": settings.vehicle.speed_std_mps},
            "nhc_std_mps": None if settings.vehicle is None or settings.vehicle.nhc_std_mps == 0.0 else
            settings.vehicle.nhc_std_mps,
            "heading": None if settings.heading is None else {
                "baseline_b_m": settings.heading.baseline_b_m.tolist(),
                "heading_std_rad": settings.heading.heading_std_rad}}


def load_input(path: Path, scenario: Path | None, *, use_gnss: bool = True) -> FilterInput:
    """An export folder (csv, else gins layout) or an inssim_bag bag (``use_gnss`` False: its fixes not read)."""
    if not path.exists():
        raise ReportInputError(f"{path}: no such file or directory (expected an inssim_export folder or an "
                               "inssim_bag bag)")
    if (path / "metadata.yaml").is_file():
        from inssim_ros.ros.filter_bag import bag_input

        return bag_input(path, scenario, use_gnss=use_gnss)
    if (path / IMU_CSV).is_file() or not (path / IMU_TXT).is_file():
        return export_input(path, scenario, use_gnss=use_gnss)
    return gins_input(path, scenario, use_gnss=use_gnss)


def estimate_rows(time_s: np.ndarray, output: FilterOutput, mounting_rad: np.ndarray) -> np.ndarray:
    """Rows in :data:`ESTIMATE_COLUMNS` order; the attitude is the vehicle's."""
    euler, euler_std = vehicle_euler(output, mounting_rad)
    return np.column_stack([time_s, np.degrees(output.nav.lat_rad), np.degrees(output.nav.lon_rad),
                            output.nav.height_m, output.nav.velocity_n, np.degrees(euler), output.std[:, 0:6],
                            np.degrees(euler_std), output.sensor_errors, output.std[:, 9:21]])


def run_filter(data: FilterInput, settings: FilterSettings, write, *, initial: NavState | None = None) -> int:
    """Filter the whole input, handing each block of rows to ``write``; returns the number of fixes used.
    ``initial``: the filter's initial state (IMU frame) if not the input's truth."""
    mounting = data.model.mounting_rad
    initial = initial or initial_imu_state(data.initial_vehicle, mounting)
    engine = ReferenceFilter(initial, settings, imu_interval_s=1.0 / data.rate_hz)
    write(estimate_rows(np.full(1, data.start_s), initial_output(engine, initial), mounting))
    fixes = data.fixes
    vehicle = _vehicle_rows(data, settings)
    headings = data.headings if settings.heading is not None else None
    for start in range(0, len(data.imu), CHUNK_ROWS):
        check_signal()
        block = data.imu[start:start + CHUNK_ROWS]
        inside = (fixes.rows >= start) & (fixes.rows < start + len(block))
        chunk_fixes = GnssFixes(rows=fixes.rows[inside] - start, position_e=fixes.position_e[inside],
                                position_std_m=fixes.position_std_m[inside], velocity_n=fixes.velocity_n[inside],
                                velocity_std_mps=fixes.velocity_std_mps[inside])
        output = engine.run(block[:, 1:4], block[:, 4:7], chunk_fixes, vehicle=_in_block(vehicle, start, len(block)),
                            headings=_in_block(headings, start, len(block)))
        write(estimate_rows(block[:, 0], output, mounting))
    return int(np.count_nonzero(fixes.rows < len(data.imu)))


def _vehicle_rows(data: FilterInput, settings: FilterSettings) -> Measurements | None:
    """Where the odometer / NHC updates go: the odometer's samples, or the constraint alone at NHC_RATE_HZ."""
    aiding = settings.vehicle
    if aiding is None:
        return None
    if aiding.use_odometer:
        return data.odometer
    return constraint_measurements(np.arange(1, len(data.imu) + 1), data.rate_hz)


def _in_block(measurements: Measurements | None, start: int, count: int) -> Measurements | None:
    """The measurements after rows ``start .. start + count - 1``, their rows counted from ``start``."""
    if measurements is None:
        return None
    inside = (measurements.rows >= start) & (measurements.rows < start + count)
    return Measurements(measurements.rows[inside] - start, measurements.values[inside])


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="The reference GNSS/INS filter (21-state error-state EKF) on "
                            "an inssim_export folder: estimate.csv for inssim_evaluate.",
                            epilog="Refused, one line naming the file, line and column (docs/evaluation.md): numbers "
                            "that are not finite, out of range, out of time order or repeated; an export cut short of "
                            "the duration its run.yaml records; an input without the run's GNSS (no gnss.csv, "
                            "gnss.txt or fix messages, or a run without a receiver) unless --no-gnss; a --scenario of "
                            "another IMU rate or mounting than the run's.")
    parser.add_argument("input", type=Path, help="inssim_export folder (csv or gins format) or inssim_bag bag")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="folder to write")
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help="take the IMU error model from this scenario (default: the run's grade and run.yaml)")
    parser.add_argument("--no-velocity", action="store_true", help="use the GNSS positions only")
    parser.add_argument("--no-gnss", action="store_true",
                        help="an INS-only estimate: do not read the fixes (without it, an input without the run's "
                        "GNSS file or messages is refused)")
    parser.add_argument("--initial-std", type=initial_std_argument, metavar="P,V,A",
                        help="initial 1-sigma: position m, velocity m/s, attitude deg (default 0.001,0.0001,0.0001)")
    parser.add_argument("--initial-error-seed", type=seed_argument, metavar="N",
                        help="start from the truth plus an error drawn with the initial sigmas (default: no error)")
    parser.add_argument("--odometer", action="store_true", help="fuse odometer.csv's wheel speeds")
    parser.add_argument("--nhc", nargs="?", const=DEFAULT_NHC_STD_MPS, type=positive_argument, metavar="STD_MPS",
                        help=f"apply the non-holonomic constraint (1-sigma, default {DEFAULT_NHC_STD_MPS:g} m/s)")
    parser.add_argument("--heading", action="store_true", help="fuse gnss_heading.csv's dual-antenna headings")
    parser.add_argument("--force", action="store_true", help="replace an existing OUT written by this program")
    return parser


def positive_argument(text: str) -> float:
    """A number > 0."""
    import argparse

    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def aiding_for(data: FilterInput, args) -> tuple[AidingChoice, tuple | None, tuple | None]:
    """The aiding the options ask for and the run's odometer and heading models (contact point, 1-sigma;
    baseline, 1-sigma); ReportInputError if the input lacks what an option needs."""
    choice = AidingChoice(odometer=args.odometer, nhc=args.nhc is not None, heading=args.heading,
                          nhc_std_mps=args.nhc or DEFAULT_NHC_STD_MPS)
    odometer = heading = None
    if args.odometer:
        recorded = data.run.get("odometer")
        if data.odometer is None or not isinstance(recorded, dict):
            raise ReportInputError(f"{data.source}: --odometer needs an inssim_export folder (csv) with "
                                   "odometer.csv, or a bag with odom/wheel, from a scenario with an odometer block")
        odometer = (np.asarray(recorded["lever_arm_v_m"], dtype=np.float64), float(recorded["speed_std_mps"]))
    if args.heading:
        recorded = (data.run.get("gnss") or {}).get("heading")
        if data.headings is None or not isinstance(recorded, dict):
            raise ReportInputError(f"{data.source}: --heading needs an inssim_export folder (csv) with "
                                   "gnss_heading.csv, or a bag with gnss/heading, from a scenario with gnss.heading")
        heading = (np.asarray(recorded["baseline_v_m"], dtype=np.float64), float(recorded["heading_std_rad"]))
    return choice, odometer, heading


def initial_std_argument(text: str) -> tuple[float, float, float]:
    """``--initial-std P,V,A``: position (m), velocity (m/s), attitude (deg) 1-sigma, each > 0."""
    import argparse

    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) and v > 0.0 for v in values):
        raise argparse.ArgumentTypeError(f"expected three numbers > 0, position_m,velocity_mps,attitude_deg; got "
                                         f"{text!r}")
    return values


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        check_target(args.output, force=args.force, kind="inssim_filter folder", marker=ESTIMATE_CSV)
        data = load_input(args.input, args.scenario, use_gnss=not args.no_gnss)
    except (ReportInputError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    for note in data.notes:
        report(PROGRAM, "note", note)
    try:
        gravity = gravity_from_run(data.run, data.source)
    except ReportInputError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    settings = settings_for(data.model, data.run.get("gnss_lever_arm_b_m"), use_velocity=not args.no_velocity,
                            gravity=gravity)
    try:
        choice, odometer, heading = aiding_for(data, args)
    except (ReportInputError, KeyError, TypeError, ValueError) as exc:
        report(PROGRAM, "error", str(exc) if isinstance(exc, ReportInputError) else
               f"{data.source}: run.yaml: the odometer or heading record is incomplete ({exc})")
        return ExitStatus.BAD_INPUT
    settings = aiding_settings(settings, choice, mounting_rad=data.model.mounting_rad, odometer=odometer,
                               heading=heading)
    if args.initial_std is not None:
        position, velocity, attitude = args.initial_std
        settings = replace(settings, initial_position_std_m=np.full(3, position),
                           initial_velocity_std_mps=np.full(3, velocity),
                           initial_attitude_std_rad=np.full(3, math.radians(attitude)))
    initial = initial_imu_state(data.initial_vehicle, data.model.mounting_rad)
    if args.initial_error_seed is None:
        start = "no initial error drawn"
    else:
        initial = perturbed_state(initial, settings, np.random.default_rng(args.initial_error_seed))
        start = f"plus an initial error drawn with those sigmas, seed {args.initial_error_seed}"
    description = (f"the truth at t = {data.start_s:g} s ({start}); initial 1-sigma: position "
                   f"{settings.initial_position_std_m[0]:g} m, velocity {settings.initial_velocity_std_mps[0]:g} m/s, "
                   f"attitude {math.degrees(settings.initial_attitude_std_rad[0]):g} deg")
    print(f"{PROGRAM}: initial state: {description}; IMU model: {data.model.grade}", flush=True)
    prepare_output(PROGRAM, args.output)

    def write(folder: Path) -> int:
        with (folder / ESTIMATE_CSV).open("w", encoding="utf-8", newline="\n") as handle:
            handle.write(",".join(ESTIMATE_COLUMNS) + "\n")
            used = run_filter(data, settings, lambda rows: write_rows(handle, rows), initial=initial)
        (folder / FILTER_YAML).write_text(
            yaml.safe_dump(describe_settings(settings, data.model.mounting_rad, description), sort_keys=False),
            encoding="utf-8")
        return used

    status, used = write_folder(PROGRAM, args.output, write)
    if status is not None:
        return status
    print(f"wrote {args.output} ({ESTIMATE_CSV}, {FILTER_YAML}; {len(data.imu) + 1} epochs, {used} GNSS fixes used)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
