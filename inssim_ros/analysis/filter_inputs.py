"""The reference filter's input from an export folder, csv or gins layout (numpy only; bags: the ROS edge's
:mod:`inssim_ros.ros.filter_bag`): the IMU rows, the fixes on their epochs, the initial truth, the IMU model."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from inssim_ros.analysis.report_data import ReportInputError, read_run_description
from inssim_ros.core.filter.reference_filter import GnssFixes, Measurements
from inssim_ros.core.nav.attitude import quat_from_euler_array
from inssim_ros.core.nav.earth import DEFAULT_GRAVITY, GravityModel, geodetic_to_ecef
from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.core.run_record import TRIAD_ARRAY_TERMS, TRIAD_SCALAR_TERMS, recorded_convention
from inssim_ros.core.scenario.fields import ScenarioError, os_error_text
from inssim_ros.core.scenario.gps_time import SECONDS_PER_WEEK
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.core.sensors.imu_errors import (
    GaussMarkov,
    ImuErrorModel,
    SensorErrorModel,
    Vibration,
)
from inssim_ros.outputs.csv_files import (
    AIDING_COLUMNS,
    GNSS_CSV,
    GNSS_HEADING,
    IMU_CSV,
    ODOMETER,
    RUN_YAML,
    TRUTH_COLUMNS,
    TRUTH_CSV,
    gnss_table_width,
)
from inssim_ros.outputs.gins_files import GNSS_TXT, IMU_TXT, TRUTH_NAV


def _table(path: Path, columns: int, *, skiprows: int = 1, max_rows: int | None = None,
           delimiter: str | None = ",") -> np.ndarray:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "input contained no data": said by the callers
            table = np.loadtxt(path, delimiter=delimiter, skiprows=skiprows, ndmin=2, encoding="utf-8",
                               max_rows=max_rows)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ReportInputError(f"{path}: cannot read it as an inssim_export table ({os_error_text(exc)})") from None
    if table.size and table.shape[1] != columns:
        raise ReportInputError(f"{path}: expected {columns} numbers per row, got {table.shape[1]}")
    return table.reshape(-1, columns)


def _triad_from_run(base: SensorErrorModel, recorded: dict) -> SensorErrorModel:
    """``base`` with every term ``recorded`` (a run.yaml triad block) holds put in its place; a term a run from an
    earlier version did not record keeps the preset's value."""
    arrays: dict[str, np.ndarray] = {}
    for key, attribute in TRIAD_ARRAY_TERMS.items():
        if key in recorded:
            arrays[attribute] = np.array(recorded[key], dtype=np.float64)
    gauss_markov = {}
    for name in ("bias_gm", "scale_factor_gm"):
        current = getattr(base, name)
        gauss_markov[name] = GaussMarkov(arrays.pop(f"{name}.sigma", current.sigma),
                                         arrays.pop(f"{name}.correlation_time_s", current.correlation_time_s))
    scalars = {attribute: float(recorded[key]) for key, attribute in TRIAD_SCALAR_TERMS.items() if key in recorded}
    vibration = base.vibration if "vibration" not in recorded else tuple(
        Vibration(axis=int(v["axis"]), amplitude=float(v["amplitude_si"]), frequency_hz=float(v["frequency_hz"]),
                  phase_rad=float(v["phase_rad"])) for v in recorded["vibration"])
    return replace(base, **arrays, **gauss_markov, **scalars, vibration=vibration)


def imu_model_from_run(run: dict, source: str) -> ImuErrorModel:
    """The run's IMU error model from ``run.yaml`` alone: every term it records (all of them, since the run
    record is complete), on the grade's preset for anything an older record lacks."""
    from inssim_ros.core.scenario.sensor_config import parse_imu

    try:
        _, model = parse_imu(source, {"rate_hz": run["imu_rate_hz"], "grade": run.get("imu_grade") or "ideal"})
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    triads = {}
    for name in ("gyro", "accel"):
        recorded = run.get(name)
        try:
            triads[name] = getattr(model, name) if not isinstance(recorded, dict) else _triad_from_run(
                getattr(model, name), recorded)
        except (KeyError, TypeError, ValueError) as exc:
            raise ReportInputError(f"{source}: {name}: not an inssim run description ({exc})") from None
    try:
        convention = recorded_convention(run)
    except ValueError as exc:
        raise ReportInputError(f"{source}: {exc}") from None
    return replace(model, gyro=triads["gyro"], accel=triads["accel"], bias_instability_convention=convention,
                   mounting_rad=np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0], dtype=np.float64))


def gravity_from_run(run: dict, source: str) -> GravityModel:
    """The run's normal gravity as ``run.yaml`` records it under ``earth`` (a run from before gravity models were
    selectable has none: SPEC section 2's series, the only model then)."""
    recorded = run.get("earth")
    if recorded is None:
        return DEFAULT_GRAVITY
    try:
        return GravityModel.from_description(recorded)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ReportInputError(f"{source}: earth: not an inssim gravity model ({exc})") from None


@dataclass
class FilterInput:
    """What the filter runs on, from any input: the IMU rows ``(n, 7)`` (t_s, increments in the IMU frame), the
    fixes (their ``rows`` index the IMU rows after which each applies), the initial vehicle state at
    ``start_s``, the IMU error model and the run description (lever arm, GNSS rate)."""

    source: str
    rate_hz: float
    model: ImuErrorModel
    run: dict
    initial_vehicle: NavState
    start_s: float
    imu: np.ndarray
    fixes: GnssFixes
    notes: list[str] = field(default_factory=list)
    odometer: Measurements | None = None  # odometer.csv's speeds on IMU rows (an export that has one)
    headings: Measurements | None = None  # gnss_heading.csv's headings with a fix, on IMU rows


def aiding_measurements(folder: Path, rate_hz: float) -> tuple[Measurements | None, Measurements | None]:
    """odometer.csv's speeds and gnss_heading.csv's headings (rad, those with a fix), each on the IMU rows of its
    epochs (None: the export has no such file)."""
    out = []
    for stem, column, scale in ((ODOMETER, 1, 1.0), (GNSS_HEADING, 1, math.pi / 180.0)):
        path, width = folder / f"{stem}.csv", len(AIDING_COLUMNS[stem])
        if not path.is_file():
            out.append(None)
            continue
        table = _table(path, width)
        table = table[np.isfinite(table[:, column])]
        epochs = np.rint(table[:, 0] * rate_hz).astype(np.int64)
        if np.any(np.abs(table[:, 0] * rate_hz - epochs) > 1e-6) or np.any(epochs < 1):
            raise ReportInputError(f"{path}: t_s: the samples must fall on IMU epochs after the start")
        out.append(Measurements(rows=epochs - 1, values=table[:, column] * scale))
    return out[0], out[1]


def model_for(run: dict, source: str, scenario: Path | None) -> ImuErrorModel:
    """The IMU error model: the scenario's if given, else the run's (:func:`imu_model_from_run`)."""
    if scenario is None:
        return imu_model_from_run(run, source)
    from inssim_ros.core.scenario.scenario import load_scenario

    try:
        return load_scenario(scenario).imu_errors
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None


def _vehicle_state(row: np.ndarray) -> NavState:
    """A truth.csv row (t, lat, lon, h in degrees and m, NED velocity, Euler degrees) as a state."""
    return NavState(lat_rad=math.radians(row[1]), lon_rad=math.radians(row[2]), height_m=float(row[3]),
                    velocity_n=np.array(row[4:7], dtype=np.float64),
                    quat_nb=quat_from_euler_array(np.radians(row[7:10])))


def _check_imu(path: Path, imu: np.ndarray, rate_hz: float, *, first_epoch: int = 1) -> None:
    if len(imu) == 0 or not np.all(np.isfinite(imu)):
        raise ReportInputError(f"{path}: expected rows of 7 finite numbers")
    epochs = np.rint(imu[:, 0] * rate_hz)
    if not np.array_equal(epochs, np.arange(first_epoch, first_epoch + len(imu))):
        raise ReportInputError(f"{path}: the times: expected one row per IMU epoch ({1 / rate_hz:g} s apart) from "
                               f"{first_epoch / rate_hz:g} s on")


def fixes_on_rows(path: Path, time_s: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray, height_m: np.ndarray,
                  std_m: np.ndarray, velocity_n: np.ndarray, velocity_std: np.ndarray, *, rate_hz: float,
                  first_epoch: int = 1) -> GnssFixes:
    """Fixes at their IMU epochs (GnssFixes rows: the IMU row of each fix's epoch)."""
    epochs = np.rint(time_s * rate_hz).astype(np.int64)
    if np.any(np.abs(time_s * rate_hz - epochs) > 1e-6) or np.any(epochs < first_epoch):
        raise ReportInputError(f"{path}: the times: fixes must fall on IMU epochs after the start")
    return GnssFixes(rows=epochs - first_epoch, position_e=geodetic_to_ecef(np.radians(lat_deg), np.radians(lon_deg),
                                                                            height_m),
                     position_std_m=std_m, velocity_n=velocity_n, velocity_std_mps=velocity_std)


def export_input(folder: Path, scenario: Path | None) -> FilterInput:
    """An export folder in the csv format: imu.csv, gnss.csv, truth.csv (its first row), run.yaml."""
    for name in (IMU_CSV, TRUTH_CSV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the csv format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    rate_hz = float(run["imu_rate_hz"])
    first = _table(folder / TRUTH_CSV, len(TRUTH_COLUMNS), max_rows=1)
    if len(first) != 1 or first[0, 0] != 0.0 or not np.all(np.isfinite(first)):
        raise ReportInputError(f"{folder / TRUTH_CSV}: line 2: expected the finite truth at t_s = 0")
    imu = _table(folder / IMU_CSV, 7)
    _check_imu(folder / IMU_CSV, imu, rate_hz)
    path = folder / GNSS_CSV
    gnss = _table(path, gnss_table_width(path))[:, :14] if path.is_file() else np.zeros((0, 14))
    fixed = gnss[gnss[:, 13] != FixStatus.NO_FIX]
    fixes = fixes_on_rows(folder / GNSS_CSV, fixed[:, 0], fixed[:, 1], fixed[:, 2], fixed[:, 3], fixed[:, 7:10],
                          fixed[:, 4:7], fixed[:, 10:13], rate_hz=rate_hz)
    odometer, headings = aiding_measurements(folder, rate_hz)
    return FilterInput(source=str(folder), rate_hz=rate_hz, model=model_for(run, str(folder / RUN_YAML), scenario),
                       run=run, initial_vehicle=_vehicle_state(first[0]), start_s=0.0, imu=imu, fixes=fixes,
                       odometer=odometer, headings=headings)


def gins_input(folder: Path, scenario: Path | None) -> FilterInput:
    """An export folder in the gins text layout: imu.txt, gnss.txt (positions only), truth.nav (its first row),
    and run.yaml (the noise model, the rate and the GPS time of t = 0)."""
    for name in (IMU_TXT, TRUTH_NAV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the gins format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    rate_hz = float(run["imu_rate_hz"])
    start_sow = run.get("gps_start_sow")
    if not isinstance(start_sow, int | float):
        raise ReportInputError(f"{folder / RUN_YAML}: gps_start_sow: expected the seconds of week of t = 0")

    def seconds(sow: np.ndarray) -> np.ndarray:  # from t = 0, across a week rollover
        since = sow - start_sow
        return np.where(since < -SECONDS_PER_WEEK / 2, since + SECONDS_PER_WEEK, since)

    first = _table(folder / TRUTH_NAV, 11, skiprows=0, max_rows=1, delimiter=None)
    if len(first) != 1 or not np.all(np.isfinite(first)):
        raise ReportInputError(f"{folder / TRUTH_NAV}: line 1: expected the finite truth at t = 0")
    imu = _table(folder / IMU_TXT, 7, skiprows=0, delimiter=None)
    imu[:, 0] = seconds(imu[:, 0])
    _check_imu(folder / IMU_TXT, imu, rate_hz)
    gnss = _table(folder / GNSS_TXT, 7, skiprows=0, delimiter=None) if (folder / GNSS_TXT).is_file() \
        else np.zeros((0, 7))
    nan3 = np.full((len(gnss), 3), np.nan)
    fixes = fixes_on_rows(folder / GNSS_TXT, seconds(gnss[:, 0]), gnss[:, 1], gnss[:, 2], gnss[:, 3], gnss[:, 4:7],
                          nan3, nan3, rate_hz=rate_hz)
    row = np.concatenate([[0.0], first[0, 2:]])
    return FilterInput(source=str(folder), rate_hz=rate_hz, model=model_for(run, str(folder / RUN_YAML), scenario),
                       run=run, initial_vehicle=_vehicle_state(row), start_s=0.0, imu=imu, fixes=fixes,
                       notes=[f"{folder}: gnss.txt has no velocities: GNSS position updates only"])
