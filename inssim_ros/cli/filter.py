"""``inssim_filter``: the reference GNSS/INS filter on a run's files.

    inssim_filter INPUT -o OUT [--scenario FILE] [--no-velocity] [--force]

INPUT is an ``inssim_export`` folder (csv format: imu.csv, gnss.csv, truth.csv, run.yaml). The filter
(:mod:`inssim_ros.core.reference_filter`) starts from the truth at t = 0 (as simulation benches do) with small
initial sigmas, and takes its noise settings from the run: the grade's preset for what ``run.yaml`` does not
record (turn-on sigmas), the resolved terms ``run.yaml`` does record; ``--scenario`` gives the whole error model
from the scenario file instead. OUT gets ``estimate.csv`` (truth.csv's columns, their 1-sigma, the estimated
sensor errors and their 1-sigma) and ``filter.yaml`` (the settings it ran with).
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from inssim_ros.analysis.evaluation_files import STD_COLUMNS
from inssim_ros.analysis.filter_run import initial_imu_state, initial_output, settings_for, vehicle_euler
from inssim_ros.analysis.report_data import ReportInputError, read_run_description
from inssim_ros.cli.common import ArgumentParser, ExitStatus, report
from inssim_ros.core.attitude import quat_from_euler_array
from inssim_ros.core.earth import geodetic_to_ecef
from inssim_ros.core.fields import os_error_text
from inssim_ros.core.gnss import FixStatus
from inssim_ros.core.imu_errors import GaussMarkov, ImuErrorModel
from inssim_ros.core.mechanization import NavState
from inssim_ros.core.reference_filter import (
    FilterOutput,
    FilterSettings,
    GnssFixes,
    ReferenceFilter,
    SensorNoise,
)
from inssim_ros.core.scenario_error import ScenarioError
from inssim_ros.outputs.csv_files import (
    ERRORS_COLUMNS,
    GNSS_CSV,
    IMU_CSV,
    RUN_YAML,
    TRUTH_COLUMNS,
    TRUTH_CSV,
    write_rows,
)
from inssim_ros.process import Interrupted, check_signal, signal_name, signal_status, working
from inssim_ros.scratch import OutputExistsError, Scratch, check_target, sweep_stale

PROGRAM = "inssim_filter"
ESTIMATE_CSV = "estimate.csv"
FILTER_YAML = "filter.yaml"
SENSOR_COLUMNS = ERRORS_COLUMNS[1:]
ESTIMATE_COLUMNS = (*TRUTH_COLUMNS, *STD_COLUMNS, *SENSOR_COLUMNS, *(f"std_{name}" for name in SENSOR_COLUMNS))
CHUNK_ROWS = 65536


def _table(path: Path, columns: int, *, skiprows: int = 1, max_rows: int | None = None) -> np.ndarray:
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=skiprows, ndmin=2, encoding="utf-8", max_rows=max_rows)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ReportInputError(f"{path}: cannot read it as an inssim_export table ({os_error_text(exc)})") from None
    if table.size and table.shape[1] != columns:
        raise ReportInputError(f"{path}: expected {columns} numbers per row, got {table.shape[1]}")
    return table.reshape(-1, columns)


def imu_model_from_run(run: dict, source: str) -> ImuErrorModel:
    """The run's IMU error model: the grade's preset, with the terms ``run.yaml`` records put in its place."""
    from inssim_ros.core.sensor_config import parse_imu

    try:
        _, model = parse_imu(source, {"rate_hz": run["imu_rate_hz"], "grade": run.get("imu_grade") or "ideal"})
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    triads = {}
    for name in ("gyro", "accel"):
        recorded = run.get(name)
        base = getattr(model, name)
        if not isinstance(recorded, dict):
            triads[name] = base
            continue
        try:
            triads[name] = replace(
                base, white_noise_density=np.array(recorded["white_noise_density_si"], dtype=np.float64),
                bias_random_walk=np.array(recorded["bias_random_walk_si"], dtype=np.float64),
                bias_gm=GaussMarkov(np.array(recorded["bias_gm_sigma_si"], dtype=np.float64),
                                    np.array(recorded["bias_gm_correlation_time_s"], dtype=np.float64)),
                scale_factor_gm=GaussMarkov(np.array(recorded["scale_factor_gm_sigma"], dtype=np.float64),
                                            np.array(recorded["scale_factor_gm_correlation_time_s"],
                                                     dtype=np.float64)))
        except (KeyError, TypeError, ValueError) as exc:
            raise ReportInputError(f"{source}: {name}: not an inssim run description ({exc})") from None
    return replace(model, gyro=triads["gyro"], accel=triads["accel"],
                   mounting_rad=np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0], dtype=np.float64))


def describe_settings(settings: FilterSettings, mounting_rad: np.ndarray) -> dict:
    """``filter.yaml``: the settings, SI."""
    def triad(noise: SensorNoise) -> dict:
        return {key: [float(v) for v in getattr(noise, key)] for key in noise.__dataclass_fields__}

    return {"initial_state": "the truth at the first epoch (no initial error drawn)",
            "initial_position_std_m": settings.initial_position_std_m.tolist(),
            "initial_velocity_std_mps": settings.initial_velocity_std_mps.tolist(),
            "initial_attitude_std_rad": settings.initial_attitude_std_rad.tolist(),
            "gyro": triad(settings.gyro), "accel": triad(settings.accel),
            "lever_arm_b_m": settings.lever_arm_b_m.tolist(), "imu_mounting_rad": mounting_rad.tolist(),
            "use_gnss_velocity": settings.use_velocity}


class ExportRun:
    """An export folder's inputs for the filter."""

    def __init__(self, folder: Path, scenario: Path | None) -> None:
        for name in (IMU_CSV, TRUTH_CSV, RUN_YAML):
            if not (folder / name).is_file():
                raise ReportInputError(f"{folder}: not an inssim_export folder with the csv format ({name} is "
                                       "missing)")
        self.run = read_run_description(folder / RUN_YAML)
        self.rate_hz = float(self.run["imu_rate_hz"])
        if scenario is None:
            self.model = imu_model_from_run(self.run, str(folder / RUN_YAML))
        else:
            from inssim_ros.core.scenario import load_scenario

            try:
                self.model = load_scenario(scenario).imu_errors
            except ScenarioError as exc:
                raise ReportInputError(str(exc)) from None
        first = _table(folder / TRUTH_CSV, len(TRUTH_COLUMNS), max_rows=1)
        if len(first) != 1 or first[0, 0] != 0.0 or not np.all(np.isfinite(first)):
            raise ReportInputError(f"{folder / TRUTH_CSV}: line 2: expected the finite truth at t_s = 0")
        self.initial_row = first[0]
        self.imu = _table(folder / IMU_CSV, 7)
        if len(self.imu) == 0 or not np.all(np.isfinite(self.imu)):
            raise ReportInputError(f"{folder / IMU_CSV}: expected rows of 7 finite numbers")
        epochs = np.rint(self.imu[:, 0] * self.rate_hz)
        if not np.array_equal(epochs, np.arange(1, len(self.imu) + 1)):
            raise ReportInputError(f"{folder / IMU_CSV}: t_s: expected one row per IMU epoch from 1/rate on")
        self.gnss = _table(folder / GNSS_CSV, 14) if (folder / GNSS_CSV).is_file() else np.zeros((0, 14))
        self.folder = folder

    def initial_state(self) -> NavState:
        """The truth at t = 0, with the attitude of the IMU frame."""
        row = self.initial_row
        vehicle = NavState(lat_rad=math.radians(row[1]), lon_rad=math.radians(row[2]), height_m=float(row[3]),
                           velocity_n=row[4:7].copy(),
                           quat_nb=quat_from_euler_array(np.radians(row[7:10])))
        return initial_imu_state(vehicle, self.model.mounting_rad)

    def fixes(self) -> GnssFixes:
        """The fixes with a position, as the filter takes them (after the IMU row of their epoch)."""
        fixed = self.gnss[self.gnss[:, 13] != FixStatus.NO_FIX]
        epochs = np.rint(fixed[:, 0] * self.rate_hz).astype(np.int64)
        if np.any(np.abs(fixed[:, 0] * self.rate_hz - epochs) > 1e-6) or np.any(epochs < 1):
            raise ReportInputError(f"{self.folder / GNSS_CSV}: t_s: fixes must fall on IMU epochs")
        position_e = geodetic_to_ecef(np.radians(fixed[:, 1]), np.radians(fixed[:, 2]), fixed[:, 3])
        return GnssFixes(rows=epochs - 1, position_e=position_e, position_std_m=fixed[:, 7:10],
                                 velocity_n=fixed[:, 4:7], velocity_std_mps=fixed[:, 10:13])


def estimate_rows(time_s: np.ndarray, output: FilterOutput, mounting_rad: np.ndarray) -> np.ndarray:
    """Rows in :data:`ESTIMATE_COLUMNS` order; the attitude is the vehicle's."""
    euler, euler_std = vehicle_euler(output, mounting_rad)
    return np.column_stack([time_s, np.degrees(output.nav.lat_rad), np.degrees(output.nav.lon_rad),
                            output.nav.height_m, output.nav.velocity_n, np.degrees(euler), output.std[:, 0:6],
                            np.degrees(euler_std), output.sensor_errors, output.std[:, 9:21]])


def run_filter(run: ExportRun, settings: FilterSettings, write) -> int:
    """Filter the whole run, handing each block of rows to ``write``; returns the number of fixes used."""
    mounting = run.model.mounting_rad
    initial = run.initial_state()
    engine = ReferenceFilter(initial, settings, imu_interval_s=1.0 / run.rate_hz)
    write(estimate_rows(np.zeros(1), initial_output(engine, initial), mounting))
    fixes = run.fixes()
    for start in range(0, len(run.imu), CHUNK_ROWS):
        check_signal()
        block = run.imu[start:start + CHUNK_ROWS]
        inside = (fixes.rows >= start) & (fixes.rows < start + len(block))
        chunk_fixes = GnssFixes(rows=fixes.rows[inside] - start, position_e=fixes.position_e[inside],
                                position_std_m=fixes.position_std_m[inside], velocity_n=fixes.velocity_n[inside],
                                velocity_std_mps=fixes.velocity_std_mps[inside])
        write(estimate_rows(block[:, 0], engine.run(block[:, 1:4], block[:, 4:7], chunk_fixes), mounting))
    return int(np.count_nonzero(fixes.rows < len(run.imu)))


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="The reference GNSS/INS filter (21-state error-state EKF) on "
                            "an inssim_export folder: estimate.csv for inssim_evaluate.")
    parser.add_argument("input", type=Path, help="inssim_export folder (csv format)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="folder to write")
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help="take the IMU error model from this scenario (default: the run's grade and run.yaml)")
    parser.add_argument("--no-velocity", action="store_true", help="use the GNSS positions only")
    parser.add_argument("--force", action="store_true", help="replace an existing OUT written by this program")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        check_target(args.output, force=args.force, kind="inssim_filter folder", marker=ESTIMATE_CSV)
        if not args.input.is_dir():
            raise ReportInputError(f"{args.input}: no such directory (expected an inssim_export folder)")
        run = ExportRun(args.input, args.scenario)
    except (ReportInputError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    settings = settings_for(run.model, run.run.get("gnss_lever_arm_b_m"), use_velocity=not args.no_velocity)
    print(f"{PROGRAM}: initial state: the truth at t = 0 s (no initial error drawn); initial 1-sigma: position "
          f"{settings.initial_position_std_m[0]:g} m, velocity {settings.initial_velocity_std_mps[0]:g} m/s, attitude "
          f"{math.degrees(settings.initial_attitude_std_rad[0]):g} deg; IMU model: {run.model.grade}", flush=True)
    for note in sweep_stale(args.output.parent if str(args.output.parent) else Path(".")):
        report(PROGRAM, "note", note)
    with working():
        try:
            with Scratch(args.output, directory=True) as scratch:
                with (scratch.path / ESTIMATE_CSV).open("w", encoding="utf-8", newline="\n") as handle:
                    handle.write(",".join(ESTIMATE_COLUMNS) + "\n")
                    used = run_filter(run, settings, lambda rows: write_rows(handle, rows))
                (scratch.path / FILTER_YAML).write_text(
                    yaml.safe_dump(describe_settings(settings, run.model.mounting_rad), sort_keys=False),
                    encoding="utf-8")
                check_signal()
                scratch.commit()
        except Interrupted as exc:
            report(PROGRAM, f"interrupted by {signal_name(exc.signum)}", f"nothing was written to {args.output}")
            return signal_status(exc.signum)
        except OSError as exc:
            report(PROGRAM, "error", f"cannot write to {args.output}: {exc.strerror or exc}")
            return ExitStatus.RUNTIME_ERROR
    print(f"wrote {args.output} ({ESTIMATE_CSV}, {FILTER_YAML}; {len(run.imu) + 1} epochs, {used} GNSS fixes used)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
