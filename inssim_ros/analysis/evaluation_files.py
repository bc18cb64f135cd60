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

Every table (the truth's and the estimate's) is read through :mod:`inssim_ros.core.number_table` with its layout
(:mod:`inssim_ros.analysis.table_layouts`): numbers, finite (NaN only for a row's whole position: such a row is
left out and counted), in range, rows in time order, each time once; the file, line and column named
(docs/evaluation.md, "What inssim_evaluate refuses").
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from inssim_ros.analysis import table_layouts
from inssim_ros.analysis.evaluation import Track, Truth, truth_from_rows
from inssim_ros.analysis.report_data import ReportInputError, read_run_description
from inssim_ros.analysis.table_layouts import STD_COLUMNS, checked, read
from inssim_ros.core.nav.attitude import dcm_from_euler_array
from inssim_ros.core.number_table import NUL
from inssim_ros.core.scenario.fields import os_error_text
from inssim_ros.core.scenario.gps_time import SECONDS_PER_WEEK, gps_week_and_start_sow
from inssim_ros.outputs.csv_files import GNSS_COLUMNS, GNSS_CSV, RUN_YAML, TRUTH_COLUMNS, TRUTH_CSV

REQUIRED_COLUMNS = TRUTH_COLUMNS[:4]
VELOCITY_COLUMNS = TRUTH_COLUMNS[4:7]
EULER_COLUMNS = TRUTH_COLUMNS[7:10]
FILTER_STATE_PREFIXES = ("gyro_bias_", "accel_bias_", "gyro_scale_factor_", "accel_scale_factor_", "std_gyro_",
                         "std_accel_")
NAV_COLUMNS = 11
FIRST_LINE_BYTES = 1 << 16  # what is read to tell the layouts apart


class EstimateLayout(Enum):
    """The text layouts an estimate file may have."""

    CSV = "csv"  # truth.csv / estimate.csv, with a header
    NAV = "nav"  # KF-GINS week sow lat lon h vn ve vd roll pitch yaw


def lever_arm_v(run: dict) -> np.ndarray:
    """The antenna lever arm in the vehicle frame, ``C_b^v l^b`` (zero without a receiver)."""
    lever_b = np.array(run.get("gnss_lever_arm_b_m") or [0.0, 0.0, 0.0], dtype=np.float64)
    mat_vb = dcm_from_euler_array(np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0], dtype=np.float64))
    return mat_vb @ lever_b


@dataclass
class TruthExport:
    """An export's truth as read and checked (truth.csv's rows, gnss.csv's fixes, run.yaml's dating), before the
    :class:`Truth` is built from it (which compiles or loads the attitude kernels: a refused estimate never waits
    for them)."""

    folder: Path
    run: dict
    table: np.ndarray
    fix_time_s: np.ndarray
    fix_state: np.ndarray | None
    start_time_unix_ns: int
    gps_week: int
    gps_start_sow: float

    def truth(self) -> Truth:
        """The truth of the run."""
        table, run = self.table, self.run
        origin = (float(np.radians(table[0, 1])), float(np.radians(table[0, 2])), float(table[0, 3]))
        rate = run.get("gnss_rate_hz")
        return truth_from_rows(str(self.folder), table, run=run, lever_arm_v_m=lever_arm_v(run),
                               fix_time_s=self.fix_time_s, fix_state=self.fix_state,
                               gnss_rate_hz=None if rate is None else float(rate), map_origin=origin,
                               start_time_unix_ns=self.start_time_unix_ns, gps_week=self.gps_week,
                               gps_start_sow=self.gps_start_sow)


def read_truth_export(folder: Path) -> TruthExport:
    """An ``inssim_export`` folder's (csv format) truth.csv, gnss.csv (if any) and run.yaml, checked."""
    for name in (TRUTH_CSV, RUN_YAML):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder with the csv format ({name} is missing)")
    run = read_run_description(folder / RUN_YAML)
    table = read(folder / TRUTH_CSV, table_layouts.truth_csv(min_rows=4)).values
    fix_time, fix_state = np.zeros(0), None
    if (folder / GNSS_CSV).is_file():
        fixed = table_layouts.gnss_fix_table(folder / GNSS_CSV)
        fix_time = fixed.column("t_s").copy()
        if len(fixed.names) == len(GNSS_COLUMNS):
            fix_state = fixed.column("fix_state").astype(np.int64)
    start_ns = run.get("start_time_unix_ns")
    if isinstance(start_ns, bool) or not isinstance(start_ns, int):
        raise ReportInputError(f"{folder / RUN_YAML}: start_time_unix_ns: expected a whole number of ns")
    week, sow = run.get("gps_week"), run.get("gps_start_sow")
    if not isinstance(week, int) or not isinstance(sow, int | float):
        week, sow = gps_week_and_start_sow(start_ns)
    return TruthExport(folder=folder, run=run, table=table, fix_time_s=fix_time, fix_state=fix_state,
                       start_time_unix_ns=start_ns, gps_week=int(week), gps_start_sow=float(sow))


def load_truth_export(folder: Path) -> Truth:
    """The truth of an ``inssim_export`` folder (csv format): truth.csv, gnss.csv (if any) and run.yaml."""
    return read_truth_export(folder).truth()


def estimate_layout(path: Path) -> EstimateLayout:
    """Which layout the file has (by its first line, read bounded); ReportInputError naming the file if neither."""
    try:
        with path.open("rb") as handle:
            first = handle.readline(FIRST_LINE_BYTES)
    except OSError as exc:
        raise ReportInputError(f"{path}: cannot read it ({os_error_text(exc)})") from None
    if NUL in first:
        raise ReportInputError(f"{path}: cannot read it: not a text file (a NUL byte at byte {first.index(NUL)}); "
                               "expected an estimate in text")
    try:
        text = first.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ReportInputError(f"{path}: cannot read it: not a text file (UTF-8): {exc.reason} at byte "
                               f"{exc.start}") from None
    if text.strip().startswith("t_s"):
        return EstimateLayout.CSV
    if len(text.split()) == NAV_COLUMNS:
        return EstimateLayout.NAV
    raise ReportInputError(f"{path}: line 1: expected a CSV header starting with t_s (truth.csv's layout) or "
                           f"{NAV_COLUMNS} numbers 'week sow lat lon h vn ve vd roll pitch yaw' (a .nav file)")


def read_estimate_text(path: Path, truth: Truth | TruthExport) -> tuple[Track, list[str]]:
    """The estimate in a text file, and notes on anything in it that is not evaluated (``truth``: what dates a
    .nav file's GPS time, its ``gps_week`` and ``gps_start_sow``)."""
    layout = estimate_layout(path)
    if layout is EstimateLayout.NAV:
        return _read_nav(path, truth), []
    return _read_csv(path)


def _read_nav(path: Path, truth: Truth | TruthExport) -> Track:
    nav = read(path, table_layouts.nav_file())
    table = nav.values
    if np.all(table[:, 0] == 0.0):  # KF-GINS writes week 0 (its time is the IMU file's seconds of week)
        sow = table[:, 1] + np.where(table[:, 1] - truth.gps_start_sow < -SECONDS_PER_WEEK / 2, SECONDS_PER_WEEK, 0.0)
    else:  # seconds of the truth's week (past its end after a rollover)
        sow = (table[:, 0] - truth.gps_week) * SECONDS_PER_WEEK + table[:, 1]
    step = np.diff(sow)
    if np.any(~(step > 0.0)):
        row = int(np.flatnonzero(~(step > 0.0))[0]) + 1
        how = "repeats" if step[row - 1] == 0.0 else "comes before"
        this, previous = (f"{table[i, 0]:g}, {float(table[i, 1])!r}" for i in (row, row - 1))
        raise ReportInputError(str(nav.error(row, f"week, sow = {this} {how} the previous row's {previous}: expected "
                                                  "the rows in time order, each time once")))
    return Track.of(sow - truth.gps_start_sow, np.radians(table[:, 2]), np.radians(table[:, 3]), table[:, 4],
                    velocity_n=table[:, 5:8], euler_rad=np.radians(table[:, 8:11]))


def _read_csv(path: Path) -> tuple[Track, list[str]]:
    """truth.csv's layout: the columns by their header; rows without a position (all three NaN) left out and
    counted; every other row checked in full (:func:`~inssim_ros.analysis.table_layouts.estimate_rows`)."""
    whole = read(path, table_layouts.estimate_csv())
    header = list(whole.names)
    column = {name: index for index, name in enumerate(header)}
    notes = []
    for group in (VELOCITY_COLUMNS, EULER_COLUMNS, STD_COLUMNS[:3], STD_COLUMNS[3:6], STD_COLUMNS[6:]):
        present = [name for name in group if name in column]
        if present and len(present) < len(group):
            raise ReportInputError(f"{path}: line 1: {', '.join(present)} without "
                                   f"{', '.join(n for n in group if n not in column)} (give all three or none)")
    # A row with no position (gnss.csv's epochs without a fix: NaN) is no estimate: left out, and said.
    no_position = np.all(np.isnan(whole.columns(REQUIRED_COLUMNS[1:])), axis=1)
    if np.any(no_position):
        notes.append(f"{path}: {int(np.count_nonzero(no_position))} row(s) without a position (NaN) left out")
        if np.all(no_position):
            raise ReportInputError(f"{path}: no row has a position")
    kept = whole.select(~no_position)
    table = kept.values
    checked(path, kept.names, table, table_layouts.estimate_rows(), line_of=kept.line_of)

    def block(names: tuple[str, ...], scale: float = 1.0) -> np.ndarray | None:
        if not all(name in column for name in names):
            return None
        return table[:, [column[name] for name in names]] * scale

    known = set(REQUIRED_COLUMNS + VELOCITY_COLUMNS + EULER_COLUMNS + STD_COLUMNS)
    ignored = [name for name in header if name not in known and not name.startswith(FILTER_STATE_PREFIXES)]
    if ignored:
        notes.append(f"{path}: columns not evaluated: {', '.join(ignored)}")
    track = Track.of(table[:, column["t_s"]], np.radians(table[:, column["lat_deg"]]),
                     np.radians(table[:, column["lon_deg"]]), table[:, column["h_m"]],
                     velocity_n=block(VELOCITY_COLUMNS), euler_rad=block(EULER_COLUMNS, np.pi / 180.0),
                     position_std_n_m=block(STD_COLUMNS[:3]), velocity_std_n_mps=block(STD_COLUMNS[3:6]),
                     euler_std_rad=block(STD_COLUMNS[6:], np.pi / 180.0))
    return track, notes
