"""The reference filter's input from an export folder, csv or gins layout (numpy only; bags: the ROS edge's
:mod:`inssim_ros.ros.filter_bag`): the IMU rows, the fixes on their epochs, the initial truth, the IMU model.

Every table is read through :mod:`inssim_ros.core.number_table` with its layout
(:mod:`inssim_ros.analysis.table_layouts`): numbers, finite, in range, in time order, the file's line and column
named. Beyond the layouts, an export must be what its run.yaml describes:

- **whole**: one IMU row per epoch, from the first interval to the run's end (run.yaml ``duration_s`` at
  ``imu_rate_hz``; a record from before ``duration_s``: the truth table's rows); a shorter or longer table is
  refused with the count expected and found;
- **with its GNSS**: a GNSS/INS filter without the run's fixes is refused (gnss.csv or gnss.txt missing, or a run
  without a receiver) unless the user asks for an INS-only estimate (``use_gnss=False``, ``--no-gnss``);
- **fixes** on IMU epochs, each fix row with a finite position and velocity;
- **a scenario given for the noise model** (``--scenario``) describes the run's IMU: its rate and mounting are
  the run's (the noise terms may differ: that is what the option is for).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from inssim_ros.analysis import table_layouts
from inssim_ros.analysis.report_data import ReportInputError, read_run_description
from inssim_ros.analysis.table_layouts import checked, read
from inssim_ros.core.filter.reference_filter import GnssFixes, Measurements
from inssim_ros.core.nav.attitude import quat_from_euler_array
from inssim_ros.core.nav.earth import DEFAULT_GRAVITY, GravityModel, geodetic_to_ecef
from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.core.number_table import NumberTable
from inssim_ros.core.run_record import TRIAD_ARRAY_TERMS, TRIAD_SCALAR_TERMS, recorded_convention
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.gps_time import SECONDS_PER_WEEK
from inssim_ros.core.scenario.limits import LIMITS, Bound
from inssim_ros.core.sensors.imu_errors import (
    GaussMarkov,
    ImuErrorModel,
    SensorErrorModel,
    Vibration,
)
from inssim_ros.outputs.csv_files import (
    GNSS_CSV,
    GNSS_HEADING,
    IMU_CSV,
    ODOMETER,
    RUN_YAML,
    TRUTH_CSV,
)
from inssim_ros.outputs.gins_files import GNSS_TXT, IMU_TXT, TRUTH_NAV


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
        path = folder / f"{stem}.csv"
        if not path.is_file():
            out.append(None)
            continue
        table = read(path, table_layouts.aiding_csv(stem))
        table = table.select(np.isfinite(table.values[:, column]))
        epochs = on_epochs(table.values[:, 0], rate_hz, error=table.error)
        out.append(Measurements(rows=epochs - 1, values=table.values[:, column] * scale))
    return out[0], out[1]


def model_for(run: dict, source: str, scenario: Path | None) -> ImuErrorModel:
    """The IMU error model: the scenario's if given (its IMU rate and mounting must be the run's), else the run's
    (:func:`imu_model_from_run`)."""
    if scenario is None:
        return imu_model_from_run(run, source)
    from inssim_ros.core.scenario.scenario import load_scenario

    try:
        loaded = load_scenario(scenario)
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    rate_hz = float(run["imu_rate_hz"])
    if loaded.imu_rate_hz != rate_hz:
        raise ReportInputError(f"{scenario}: imu.rate_hz is {loaded.imu_rate_hz:g} Hz, but the run is at {rate_hz:g} "
                               f"Hz ({source}: imu_rate_hz): --scenario must describe the run's IMU (a noise model "
                               "for another rate does not fit its increments)")
    try:
        recorded = np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0], dtype=np.float64).reshape(3)
    except (TypeError, ValueError):
        raise ReportInputError(f"{source}: imu_mounting_rad: expected three angles (rad)") from None
    mounting = loaded.imu_errors.mounting_rad
    if not np.allclose(mounting, recorded, rtol=0.0, atol=MOUNTING_TOLERANCE_RAD):
        raise ReportInputError(f"{scenario}: imu.mounting_deg is {_degrees(mounting)}, but the run's IMU is mounted at "
                               f"{_degrees(recorded)} ({source}: imu_mounting_rad): --scenario must describe the "
                               "run's IMU")
    return loaded.imu_errors


MOUNTING_TOLERANCE_RAD = 1e-9  # the run records the mounting its scenario gave, in double precision


def _degrees(angles_rad: np.ndarray) -> str:
    return "[" + ", ".join(f"{math.degrees(v):.6g}" for v in angles_rad) + "] deg"


def _vehicle_state(row: np.ndarray) -> NavState:
    """A truth.csv row (t, lat, lon, h in degrees and m, NED velocity, Euler degrees) as a state."""
    return NavState(lat_rad=math.radians(row[1]), lon_rad=math.radians(row[2]), height_m=float(row[3]),
                    velocity_n=np.array(row[4:7], dtype=np.float64),
                    quat_nb=quat_from_euler_array(np.radians(row[7:10])))


RowError = Callable[[int, str], Exception]  # the error at a data row (0-based), naming its line or message


def expected_imu_rows(run: dict, source: str, truth_rows: Callable[[], int]) -> int:
    """How many IMU rows the run has: run.yaml's ``duration_s`` at ``imu_rate_hz``; a record from before
    ``duration_s`` was recorded: the truth table's rows after t = 0 (``truth_rows``)."""
    duration = run.get("duration_s")
    if duration is None:
        return truth_rows() - 1
    longest = LIMITS[Bound.DURATION]
    if isinstance(duration, bool) or not isinstance(duration, int | float) or not 0.0 <= duration <= longest.high:
        raise ReportInputError(f"{source}: duration_s: expected the run's duration in seconds within [0, "
                               f"{longest.high:g}] (a run lasts at most a year), got {duration!r}")
    return round(duration * float(run["imu_rate_hz"]))


def check_imu(source: str | Path, time_s: np.ndarray, rate_hz: float, error: RowError, *, first_epoch: int = 1,
              expected_rows: int | None = None, what: str = "rows of IMU increments", run_source: str = "run.yaml",
              column: TimeColumn = None) -> None:
    """One row per IMU epoch from ``first_epoch`` on (``error`` names the first that is not), and, when the run
    says how many there are (``expected_rows``), exactly that many. ``column``: how the file writes the times
    (default t_s, seconds from t = 0)."""
    name, shown, offset = column or ("t_s", time_s, 0.0)
    epochs = np.arange(first_epoch, first_epoch + len(time_s))
    off = np.flatnonzero(np.abs(time_s * rate_hz - epochs) > EPOCH_TOLERANCE)
    if off.size:
        row = int(off[0])
        raise ReportInputError(str(error(row, f"{name} = {float(shown[row])!r}: expected "
                                              f"{epochs[row] / rate_hz + offset:.12g} (one row per IMU epoch, "
                                              f"{1 / rate_hz:g} s apart, from {first_epoch / rate_hz + offset:.12g} "
                                              "s)")))
    if expected_rows is not None and len(time_s) != expected_rows:
        how = "cut short" if len(time_s) < expected_rows else "longer than its run"
        raise ReportInputError(f"{source}: {len(time_s)} {what}, expected {expected_rows} (the run: "
                               f"{(first_epoch - 1 + expected_rows) / rate_hz:g} s at {rate_hz:g} Hz, {run_source}): "
                               f"the table is {how}")


EPOCH_TOLERANCE = 1e-6  # of an IMU interval: the text's rounding of a time on the epoch grid
TimeColumn = tuple[str, np.ndarray, float] | None  # a file's time column: its name, its values, their value at t = 0


def on_epochs(time_s: np.ndarray, rate_hz: float, error: RowError, *, first_epoch: int = 1,
              column: TimeColumn = None) -> np.ndarray:
    """The IMU epoch of each time, which must be one at or after ``first_epoch`` (``error`` names the first that
    is not; ``column`` as :func:`check_imu`'s)."""
    name, shown, offset = column or ("t_s", time_s, 0.0)
    epochs = np.rint(time_s * rate_hz).astype(np.int64)
    bad = np.flatnonzero((np.abs(time_s * rate_hz - epochs) > EPOCH_TOLERANCE) | (epochs < first_epoch))
    if bad.size:
        row = int(bad[0])
        raise ReportInputError(str(error(row, f"{name} = {float(shown[row])!r}: expected a time on an IMU epoch "
                                              f"({1 / rate_hz:g} s apart) from {first_epoch / rate_hz + offset:.12g} "
                                              "s on")))
    return epochs


def fixes_on_rows(time_s: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray, height_m: np.ndarray,
                  std_m: np.ndarray, velocity_n: np.ndarray, velocity_std: np.ndarray, *, rate_hz: float,
                  error: RowError, first_epoch: int = 1) -> GnssFixes:
    """Fixes at their IMU epochs (GnssFixes rows: the IMU row of each fix's epoch); ``error`` names a fix off the
    epochs."""
    epochs = on_epochs(time_s, rate_hz, error, first_epoch=first_epoch)
    return fixes_at(epochs - first_epoch, lat_deg, lon_deg, height_m, std_m, velocity_n, velocity_std)


def fixes_at(rows: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray, height_m: np.ndarray, std_m: np.ndarray,
             velocity_n: np.ndarray, velocity_std: np.ndarray) -> GnssFixes:
    """Fixes checked and on their IMU rows, as the filter takes them (ECEF positions)."""
    return GnssFixes(rows=rows, position_e=geodetic_to_ecef(np.radians(lat_deg), np.radians(lon_deg), height_m),
                     position_std_m=std_m, velocity_n=velocity_n, velocity_std_mps=velocity_std)


def no_gnss_refusal(folder: Path, run: dict, missing: str) -> ReportInputError:
    """The refusal of a GNSS/INS filter without the run's fixes."""
    if run.get("gnss_rate_hz") is None:
        return ReportInputError(f"{folder}: the run has no GNSS receiver (run.yaml: gnss_rate_hz: null), and this is "
                                "a GNSS/INS filter: give --no-gnss for an INS-only estimate")
    return ReportInputError(f"{folder}: {missing} is missing (the run has a {float(run['gnss_rate_hz']):g} Hz "
                            "receiver): give --no-gnss for an INS-only estimate, or the export's GNSS file")


def _count_lines(path: Path) -> int:
    """Non-empty lines of a text file (the row count of a record from before ``duration_s``)."""
    try:
        with path.open("rb") as handle:
            return sum(1 for line in handle if line.strip())
    except OSError as exc:
        raise ReportInputError(f"{path}: cannot read it ({exc.strerror})") from None


def _gnss_csv(path: Path, rate_hz: float) -> Callable[[], GnssFixes]:
    """gnss.csv's fixes, checked (every row in the layout, NaN only in no-fix rows, each fix row finite and on an
    epoch); what builds them for the filter (the ECEF conversion loads the kernels: after every check)."""
    fixed = table_layouts.gnss_fix_table(path)
    f = fixed.values
    rows = on_epochs(f[:, 0], rate_hz, fixed.error) - 1
    return lambda: fixes_at(rows, f[:, 1], f[:, 2], f[:, 3], f[:, 7:10], f[:, 4:7], f[:, 10:13])


def export_input(folder: Path, scenario: Path | None, *, use_gnss: bool = True) -> FilterInput:
    """An export folder in the csv format: imu.csv, gnss.csv (unless ``use_gnss`` is False: INS only), truth.csv
    (its first row), run.yaml."""
    for name in (IMU_CSV, TRUTH_CSV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the csv format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    rate_hz = float(run["imu_rate_hz"])
    first = read(folder / TRUTH_CSV, table_layouts.truth_csv(), max_rows=1)
    if first.values[0, 0] != 0.0:
        raise ReportInputError(str(first.error(0, f"t_s = {float(first.values[0, 0])!r}: expected the truth at "
                                                  "t_s = 0 (the filter's start)")))
    imu = read(folder / IMU_CSV, table_layouts.imu_csv(rate_hz))
    expected = expected_imu_rows(run, str(folder / RUN_YAML), lambda: _count_lines(folder / TRUTH_CSV) - 1)
    check_imu(folder / IMU_CSV, imu.values[:, 0], rate_hz, imu.error, expected_rows=expected,
              run_source=str(folder / RUN_YAML))
    path = folder / GNSS_CSV
    notes = []
    if not use_gnss:
        fixes = GnssFixes.none
        notes.append(f"{folder}: --no-gnss: an INS-only estimate ({GNSS_CSV} not read)")
    elif not path.is_file():
        raise no_gnss_refusal(folder, run, GNSS_CSV)
    else:
        fixes = _gnss_csv(path, rate_hz)
    odometer, headings = aiding_measurements(folder, rate_hz)
    model = model_for(run, str(folder / RUN_YAML), scenario)
    return FilterInput(source=str(folder), rate_hz=rate_hz, model=model, run=run,
                       initial_vehicle=_vehicle_state(first.values[0]), start_s=0.0, imu=imu.values, fixes=fixes(),
                       notes=notes, odometer=odometer, headings=headings)


def gins_input(folder: Path, scenario: Path | None, *, use_gnss: bool = True) -> FilterInput:
    """An export folder in the gins text layout: imu.txt, gnss.txt (positions only; unless ``use_gnss`` is False),
    truth.nav (its first row), and run.yaml (the noise model, the rate and the GPS time of t = 0)."""
    for name in (IMU_TXT, TRUTH_NAV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the gins format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    rate_hz = float(run["imu_rate_hz"])
    start_sow = run.get("gps_start_sow")
    if isinstance(start_sow, bool) or not isinstance(start_sow, int | float) or not 0.0 <= start_sow < SECONDS_PER_WEEK:
        raise ReportInputError(f"{folder / RUN_YAML}: gps_start_sow: expected the seconds of week of t = 0")

    def unwrapped(sow: np.ndarray) -> np.ndarray:  # seconds of the week of t = 0, past its end after a rollover
        return sow + np.where(sow - start_sow < -SECONDS_PER_WEEK / 2, SECONDS_PER_WEEK, 0.0)

    def seconds(path: Path, table: NumberTable) -> np.ndarray:  # from t = 0, the rows in time order
        sow = unwrapped(table.values[:, 0])
        checked(path, ("sow",), sow[:, None], table_layouts.time_order(), line_of=table.line_of)
        return sow - start_sow

    first = read(folder / TRUTH_NAV, table_layouts.nav_file(), max_rows=1)
    if unwrapped(first.values[:1, 1])[0] != start_sow:
        raise ReportInputError(str(first.error(0, f"sow = {float(first.values[0, 1])!r}: expected the truth at t = 0 "
                                                  f"(run.yaml gps_start_sow: {start_sow!r}), the filter's start")))
    imu = read(folder / IMU_TXT, table_layouts.gins_imu(rate_hz))
    imu_rows = imu.values.copy()
    imu_rows[:, 0] = seconds(folder / IMU_TXT, imu)
    expected = expected_imu_rows(run, str(folder / RUN_YAML), lambda: _count_lines(folder / TRUTH_NAV))
    check_imu(folder / IMU_TXT, imu_rows[:, 0], rate_hz, imu.error, expected_rows=expected,
              run_source=str(folder / RUN_YAML), column=("sow", imu.values[:, 0], start_sow))
    notes = [f"{folder}: gnss.txt has no velocities: GNSS position updates only"]
    if not use_gnss:
        fixes = GnssFixes.none
        notes = [f"{folder}: --no-gnss: an INS-only estimate ({GNSS_TXT} not read)"]
    elif not (folder / GNSS_TXT).is_file():
        raise no_gnss_refusal(folder, run, GNSS_TXT)
    else:
        gnss = read(folder / GNSS_TXT, table_layouts.gins_gnss())
        g = gnss.values
        rows = on_epochs(seconds(folder / GNSS_TXT, gnss), rate_hz, gnss.error,
                         column=("sow", g[:, 0], start_sow)) - 1
        nan3 = np.full((len(g), 3), np.nan)

        def fixes() -> GnssFixes:
            return fixes_at(rows, g[:, 1], g[:, 2], g[:, 3], g[:, 4:7], nan3, nan3)
    model = model_for(run, str(folder / RUN_YAML), scenario)
    row = np.concatenate([[0.0], first.values[0, 2:]])
    return FilterInput(source=str(folder), rate_hz=rate_hz, model=model, run=run, initial_vehicle=_vehicle_state(row),
                       start_s=0.0, imu=imu_rows, fixes=fixes(), notes=notes)
