"""Read the truth of an ``inssim_export`` folder and a filter's estimate from a text file (numpy only).

Estimate text layouts, told apart by their first line:

- **CSV with a header** (``truth.csv``'s layout, and ``estimate.csv`` of ``inssim_filter``): the columns
  ``t_s, lat_deg, lon_deg, h_m`` are required; ``vn_mps, ve_mps, vd_mps``, ``roll_deg, pitch_deg, yaw_deg``
  and the 1-sigma columns :data:`STD_COLUMNS` are read when present; the columns ``inssim_filter`` adds for
  its estimated sensor errors (:data:`FILTER_STATE_PREFIXES`) are known and not evaluated; any other column
  is reported in a note.
- **KF-GINS ``.nav``** (whitespace separated, no header): ``week sow lat_deg lon_deg h_m vn ve vd roll_deg
  pitch_deg yaw_deg``, GPS time; t = 0 is the run's start (``run.yaml``'s ``gps_week`` and ``gps_start_sow``).
  A week column of zeros is KF-GINS' own output (``writeNavResult`` in its ``kf_gins.cpp`` writes 0 there and
  the IMU file's seconds of week after it): the seconds are then taken in the run's week.
"""

from __future__ import annotations

import warnings
from enum import Enum
from pathlib import Path

import numpy as np

from inssim_ros.analysis.evaluation import Track, Truth, truth_from_rows
from inssim_ros.analysis.report_data import ReportInputError, read_run_description
from inssim_ros.core.nav.attitude import dcm_from_euler_array
from inssim_ros.core.scenario.fields import os_error_text
from inssim_ros.core.scenario.gps_time import SECONDS_PER_WEEK, gps_week_and_start_sow
from inssim_ros.outputs.csv_files import GNSS_COLUMNS, GNSS_CSV, RUN_YAML, TRUTH_COLUMNS, TRUTH_CSV, gnss_table_width

REQUIRED_COLUMNS = TRUTH_COLUMNS[:4]
VELOCITY_COLUMNS = TRUTH_COLUMNS[4:7]
EULER_COLUMNS = TRUTH_COLUMNS[7:10]
STD_COLUMNS = ("std_n_m", "std_e_m", "std_d_m", "std_vn_mps", "std_ve_mps", "std_vd_mps", "std_roll_deg",
               "std_pitch_deg", "std_yaw_deg")
FILTER_STATE_PREFIXES = ("gyro_bias_", "accel_bias_", "gyro_scale_factor_", "accel_scale_factor_", "std_gyro_",
                         "std_accel_")
NAV_COLUMNS = 11


class EstimateLayout(Enum):
    """The text layouts an estimate file may have."""

    CSV = "csv"  # truth.csv / estimate.csv, with a header
    NAV = "nav"  # KF-GINS week sow lat lon h vn ve vd roll pitch yaw


def lever_arm_v(run: dict) -> np.ndarray:
    """The antenna lever arm in the vehicle frame, ``C_b^v l^b`` (zero without a receiver)."""
    lever_b = np.array(run.get("gnss_lever_arm_b_m") or [0.0, 0.0, 0.0], dtype=np.float64)
    mat_vb = dcm_from_euler_array(np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0], dtype=np.float64))
    return mat_vb @ lever_b


def _load(path: Path, *, delimiter: str | None, skiprows: int) -> np.ndarray:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "input contained no data": said by the caller
            return np.loadtxt(path, delimiter=delimiter, skiprows=skiprows, ndmin=2, encoding="utf-8")
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ReportInputError(f"{path}: cannot read it as a table of numbers ({os_error_text(exc)})") from None


def _finite_rows(path: Path, table: np.ndarray, *, header_lines: int, columns: range | list[int]) -> None:
    bad = ~np.all(np.isfinite(table[:, columns]), axis=1)
    if np.any(bad):
        raise ReportInputError(f"{path}: line {int(np.flatnonzero(bad)[0]) + header_lines + 1}: not a finite number")


def load_truth_export(folder: Path) -> Truth:
    """The truth of an ``inssim_export`` folder (csv format): truth.csv, gnss.csv (if any) and run.yaml."""
    for name in (TRUTH_CSV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the csv format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    table = _load(folder / TRUTH_CSV, delimiter=",", skiprows=1)
    if table.shape[0] < 4 or table.shape[1] != len(TRUTH_COLUMNS):
        raise ReportInputError(f"{folder / TRUTH_CSV}: expected at least 4 rows of {len(TRUTH_COLUMNS)} numbers, got "
                               f"{table.shape[0]} row(s) of {table.shape[1] if table.size else 0}")
    _finite_rows(folder / TRUTH_CSV, table, header_lines=1, columns=list(range(table.shape[1])))
    if np.any(np.diff(table[:, 0]) <= 0.0):
        raise ReportInputError(f"{folder / TRUTH_CSV}: t_s: the times do not increase")
    fix_time, fix_state = np.zeros(0), None
    if (folder / GNSS_CSV).is_file():
        gnss = _load(folder / GNSS_CSV, delimiter=",", skiprows=1)
        width = gnss_table_width(folder / GNSS_CSV)
        if gnss.size and gnss.shape[1] != width:
            raise ReportInputError(f"{folder / GNSS_CSV}: expected {width} numbers per row, got {gnss.shape[1]}")
        if gnss.size:
            fix_time = gnss[gnss[:, 13] != -1, 0]
            if width == len(GNSS_COLUMNS):
                fix_state = gnss[gnss[:, 13] != -1, 14].astype(np.int64)
    start_ns = run.get("start_time_unix_ns")
    if isinstance(start_ns, bool) or not isinstance(start_ns, int):
        raise ReportInputError(f"{folder / RUN_YAML}: start_time_unix_ns: expected a whole number of ns")
    week, sow = run.get("gps_week"), run.get("gps_start_sow")
    if not isinstance(week, int) or not isinstance(sow, int | float):
        week, sow = gps_week_and_start_sow(start_ns)
    origin = (float(np.radians(table[0, 1])), float(np.radians(table[0, 2])), float(table[0, 3]))
    rate = run.get("gnss_rate_hz")
    return truth_from_rows(str(folder), table, run=run, lever_arm_v_m=lever_arm_v(run), fix_time_s=fix_time,
                           fix_state=fix_state,
                           gnss_rate_hz=None if rate is None else float(rate), map_origin=origin,
                           start_time_unix_ns=start_ns, gps_week=int(week), gps_start_sow=float(sow))


def estimate_layout(path: Path) -> EstimateLayout:
    """Which layout the file has (by its first line); ReportInputError naming the file if neither."""
    try:
        with path.open(encoding="utf-8") as handle:
            first = handle.readline()
    except (OSError, UnicodeDecodeError) as exc:
        raise ReportInputError(f"{path}: cannot read it ({os_error_text(exc)})") from None
    if first.strip().startswith("t_s"):
        return EstimateLayout.CSV
    fields = first.split()
    if len(fields) == NAV_COLUMNS:
        return EstimateLayout.NAV
    raise ReportInputError(f"{path}: line 1: expected a CSV header starting with t_s (truth.csv's layout) or "
                           f"{NAV_COLUMNS} numbers 'week sow lat lon h vn ve vd roll pitch yaw' (a .nav file)")


def read_estimate_text(path: Path, truth: Truth) -> tuple[Track, list[str]]:
    """The estimate in a text file, and notes on anything in it that is not evaluated."""
    layout = estimate_layout(path)
    if layout is EstimateLayout.NAV:
        return _read_nav(path, truth), []
    return _read_csv(path)


def _read_nav(path: Path, truth: Truth) -> Track:
    table = _load(path, delimiter=None, skiprows=0)
    if table.shape[0] < 1 or table.shape[1] != NAV_COLUMNS:
        raise ReportInputError(f"{path}: expected rows of {NAV_COLUMNS} numbers (week sow lat lon h vn ve vd roll "
                               f"pitch yaw), got {table.shape[1] if table.size else 0}")
    _finite_rows(path, table, header_lines=0, columns=list(range(NAV_COLUMNS)))
    if np.all(table[:, 0] == 0.0):  # KF-GINS writes week 0 (its time is the IMU file's seconds of week)
        time_s = table[:, 1] - truth.gps_start_sow
        time_s = np.where(time_s < -SECONDS_PER_WEEK / 2, time_s + SECONDS_PER_WEEK, time_s)  # past a week's end
    else:
        time_s = (table[:, 0] - truth.gps_week) * SECONDS_PER_WEEK + (table[:, 1] - truth.gps_start_sow)
    if np.any(np.diff(time_s) <= 0.0):
        raise ReportInputError(f"{path}: week, sow: the times do not increase")
    return Track.of(time_s, np.radians(table[:, 2]), np.radians(table[:, 3]), table[:, 4], velocity_n=table[:, 5:8],
                    euler_rad=np.radians(table[:, 8:11]))


def _read_csv(path: Path) -> tuple[Track, list[str]]:
    with path.open(encoding="utf-8") as handle:
        header = [name.strip() for name in handle.readline().strip().split(",")]
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ReportInputError(f"{path}: line 1: the columns {', '.join(missing)} are missing (needed: "
                               f"{', '.join(REQUIRED_COLUMNS)})")
    duplicated = sorted({name for name in header if header.count(name) > 1})
    if duplicated:
        raise ReportInputError(f"{path}: line 1: the column {duplicated[0]} appears more than once")
    table = _load(path, delimiter=",", skiprows=1)
    if table.shape[0] < 1 or table.shape[1] != len(header):
        raise ReportInputError(f"{path}: expected at least one row of {len(header)} numbers (one per header "
                               f"column), got {table.shape[0]} row(s) of {table.shape[1] if table.size else 0}")
    column = {name: index for index, name in enumerate(header)}
    notes = []
    # A row with no position (gnss.csv's epochs without a fix: NaN) is no estimate: left out, and said.
    no_position = np.all(np.isnan(table[:, [column[name] for name in REQUIRED_COLUMNS[1:]]]), axis=1)
    if np.any(no_position):
        notes.append(f"{path}: {int(np.count_nonzero(no_position))} row(s) without a position (NaN) left out")
        table = table[~no_position]
        if not len(table):
            raise ReportInputError(f"{path}: no row has a position")
    _finite_rows(path, table, header_lines=1, columns=[column[name] for name in REQUIRED_COLUMNS])

    def block(names: tuple[str, ...], scale: float = 1.0) -> np.ndarray | None:
        if not all(name in column for name in names):
            return None
        return table[:, [column[name] for name in names]] * scale

    for group in (VELOCITY_COLUMNS, EULER_COLUMNS, STD_COLUMNS[:3], STD_COLUMNS[3:6], STD_COLUMNS[6:]):
        present = [name for name in group if name in column]
        if present and len(present) < len(group):
            raise ReportInputError(f"{path}: line 1: {', '.join(present)} without "
                                   f"{', '.join(n for n in group if n not in column)} (give all three or none)")
    known = set(REQUIRED_COLUMNS + VELOCITY_COLUMNS + EULER_COLUMNS + STD_COLUMNS)
    ignored = [name for name in header if name not in known and not name.startswith(FILTER_STATE_PREFIXES)]
    if ignored:
        notes.append(f"{path}: columns not evaluated: {', '.join(ignored)}")
    track = Track.of(table[:, column["t_s"]], np.radians(table[:, column["lat_deg"]]),
                     np.radians(table[:, column["lon_deg"]]), table[:, column["h_m"]],
                     velocity_n=block(VELOCITY_COLUMNS), euler_rad=block(EULER_COLUMNS, np.pi / 180.0),
                     position_std_n_m=block(STD_COLUMNS[:3]), velocity_std_n_mps=block(STD_COLUMNS[3:6]),
                     euler_std_rad=block(STD_COLUMNS[6:], np.pi / 180.0))
    if np.any(np.diff(track.time_s) <= 0.0):
        raise ReportInputError(f"{path}: t_s: the times do not increase")
    return track, notes
