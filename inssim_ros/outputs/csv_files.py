"""The export's tables of the sample stream (CSV or Parquet; doubles exact, text in shortest round-trip form)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TextIO

import numpy as np

from inssim_ros.core.nav.attitude import euler_from_quat_array
from inssim_ros.core.nav.mechanization import NavSolution, NavState
from inssim_ros.core.sample_stream import SampleChunk, SampleStream
from inssim_ros.core.sensors.gnss import GnssChunk
from inssim_ros.core.truth.motion import TruthChunk
from inssim_ros.outputs.tables import default_text_backend, format_text

TRUTH_CSV = "truth.csv"
TRUTH_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg")
IMU_TRUE_CSV = "imu_true.csv"
IMU_COLUMNS = ("t_s", "dtheta_x_rad", "dtheta_y_rad", "dtheta_z_rad", "dvel_x_mps", "dvel_y_mps", "dvel_z_mps")


def write_rows(handle: TextIO, rows: np.ndarray) -> None:
    """Write a 2-D float array as CSV rows, each value the shortest decimal that reads back to the same double
    (:mod:`inssim_ros.outputs.tables`; negative zeros as plain zeros)."""
    if len(rows):
        handle.write(format_text([rows[:, j] for j in range(rows.shape[1])], backend=default_text_backend())
                     .decode("ascii"))


def truth_columns(time_s: np.ndarray, nav: NavSolution) -> list[np.ndarray]:
    """Columns (1-D, or 2-D for three of them) in :data:`TRUTH_COLUMNS` order."""
    euler_deg = np.degrees(euler_from_quat_array(nav.quat_nb))
    return [time_s, np.degrees(nav.lat_rad), np.degrees(nav.lon_rad), nav.height_m, nav.velocity_n, euler_deg]


def truth_rows(time_s: np.ndarray, nav: NavSolution) -> np.ndarray:
    """Rows in :data:`TRUTH_COLUMNS` order."""
    return np.column_stack(truth_columns(time_s, nav))


def initial_solution(initial: NavState) -> NavSolution:
    """The initial state as a one-row :class:`NavSolution`."""
    return NavSolution(lat_rad=np.array([initial.lat_rad]), lon_rad=np.array([initial.lon_rad]),
                       height_m=np.array([initial.height_m]), velocity_n=initial.velocity_n[None, :],
                       quat_nb=initial.quat_nb[None, :])


class Table(Protocol):
    """Where rows go (:class:`~inssim_ros.outputs.tables.TextTable` or ``ParquetTable``)."""

    rows: int

    def add(self, *columns: np.ndarray) -> None:
        """Append rows given as columns."""


TRUTH = "truth"  # the tables' names without their suffix (.csv or .parquet)
IMU_TRUE = "imu_true"
IMU = "imu"
GNSS = "gnss"
ERRORS = "errors"
IMU_CSV = "imu.csv"
GNSS_CSV = "gnss.csv"
GNSS_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "std_n_m", "std_e_m", "std_d_m",
                "std_vn_mps", "std_ve_mps", "std_vd_mps", "status", "fix_state")
GNSS_INTEGER_COLUMNS = ("status", "fix_state")  # NavSatStatus status; fix_state: GGA quality (core.sensors.fix_states)
GNSS_COLUMNS_BEFORE_FIX_STATES = GNSS_COLUMNS[:-1]  # gnss.csv as exports before the fix states wrote it
ERRORS_CSV = "errors.csv"
ODOMETER = "odometer"  # AIDING_TABLES' names (the files: .csv or .parquet)
GNSS_HEADING = "gnss_heading"
BAROMETER = "barometer"
MAGNETOMETER = "magnetometer"
ERRORS_COLUMNS = ("t_s", *(f"gyro_bias_{axis}_rad_s" for axis in "xyz"), *(f"accel_bias_{axis}_mps2" for axis in "xyz"),
                  *(f"gyro_scale_factor_{axis}" for axis in "xyz"), *(f"accel_scale_factor_{axis}" for axis in "xyz"))
RUN_YAML = "run.yaml"


def gnss_table_width(path: Path) -> int:
    """How many columns ``path`` (a gnss.csv) has: its header's, when it is this version's or the one before fix
    states; else this version's (the reader then says what it found)."""
    try:
        with path.open(encoding="utf-8", errors="replace") as handle:
            header = tuple(handle.readline(1 << 16).strip().split(","))
    except OSError:  # the reader opens it next and names the problem
        return len(GNSS_COLUMNS)
    return len(header) if header in (GNSS_COLUMNS, GNSS_COLUMNS_BEFORE_FIX_STATES) else len(GNSS_COLUMNS)


class TruthTables:
    """``truth`` (one row per epoch from t = 0; IMU point, vehicle attitude) and ``imu_true`` (one row per
    interval, increments in the IMU frame b)."""

    def __init__(self, truth: Table, imu_true: Table, initial: NavState) -> None:
        self.truth, self.imu_true = truth, imu_true
        truth.add(*truth_columns(np.zeros(1), initial_solution(initial)))

    def add(self, truth: TruthChunk, dtheta_true_b: np.ndarray, dvel_true_b: np.ndarray) -> None:
        """Append one chunk: the truth and the true increments in the IMU frame b."""
        self.truth.add(*truth_columns(truth.time_s, truth.nav))
        self.imu_true.add(truth.time_s, dtheta_true_b, dvel_true_b)

    def add_chunk(self, chunk: SampleChunk) -> None:
        """Append the truth of one chunk of the sample stream."""
        self.add(chunk.truth, chunk.dtheta_true_b, chunk.dvel_true_b)


def gnss_columns(gnss: GnssChunk) -> list[np.ndarray]:
    """Columns in :data:`GNSS_COLUMNS` order (the status and fix state as integers)."""
    return [gnss.time_s, np.degrees(gnss.lat_rad), np.degrees(gnss.lon_rad), gnss.height_m, gnss.velocity_n,
            gnss.position_std_m, gnss.velocity_std_mps, gnss.status.astype(np.int64), gnss.fix_state.astype(np.int64)]


@dataclass(frozen=True)
class AidingTable:
    """One aiding sensor's table: its name, columns, and the columns of a chunk (None: not in this chunk)."""

    stem: str
    columns: tuple[str, ...]
    rows: Callable[[SampleStream, SampleChunk], list[np.ndarray] | None]
    configured: Callable[[SampleStream], bool]


def _heading_rows(stream: SampleStream, chunk: SampleChunk) -> list[np.ndarray] | None:
    gnss = chunk.gnss
    if gnss is None or gnss.heading is None:
        return None
    model = stream.gnss_model.heading
    count = len(gnss)
    return [gnss.time_s, np.degrees(gnss.heading.heading_rad), np.degrees(gnss.heading.pitch_rad),
            np.full(count, math.degrees(model.heading_std_rad)), np.full(count, math.degrees(model.pitch_std_rad))]


def _odometer_rows(stream: SampleStream, chunk: SampleChunk) -> list[np.ndarray] | None:
    odometer = chunk.odometer
    if odometer is None:
        return None
    std = math.sqrt(stream.scenario.odometer.speed_variance())
    return [odometer.time_s, odometer.speed_mps, np.full(len(odometer), std), odometer.true_speed_mps]


def _barometer_rows(stream: SampleStream, chunk: SampleChunk) -> list[np.ndarray] | None:
    baro = chunk.barometer
    if baro is None:
        return None
    return [baro.time_s, baro.pressure_pa, baro.height_m, np.full(len(baro), stream.scenario.barometer.pressure_std_pa),
            baro.true_pressure_pa]


def _magnetometer_rows(stream: SampleStream, chunk: SampleChunk) -> list[np.ndarray] | None:
    mag = chunk.magnetometer
    if mag is None:
        return None
    return [mag.time_s, mag.field_b, np.tile(stream.scenario.magnetometer.noise_t, (len(mag), 1)), mag.true_field_b]


# The aiding sensors' tables (beside gnss.csv): measured values, their reported 1-sigma, then the truth behind them
# (true_*: for the report and the evaluation, not for a filter). Heading: clockwise from north, like yaw.
AIDING_TABLES = (
    AidingTable(GNSS_HEADING, ("t_s", "heading_deg", "pitch_deg", "std_heading_deg", "std_pitch_deg"),
                _heading_rows, lambda stream: stream.gnss_model is not None and stream.gnss_model.heading is not None),
    AidingTable(ODOMETER, ("t_s", "speed_mps", "std_mps", "true_speed_mps"), _odometer_rows,
                lambda stream: stream.scenario.odometer is not None),
    AidingTable(BAROMETER, ("t_s", "pressure_pa", "height_m", "std_pa", "true_pressure_pa"), _barometer_rows,
                lambda stream: stream.scenario.barometer is not None),
    AidingTable(MAGNETOMETER, ("t_s", *(f"mag_{axis}_t" for axis in "xyz"), *(f"std_{axis}_t" for axis in "xyz"),
                                 *(f"true_mag_{axis}_t" for axis in "xyz")), _magnetometer_rows,
                lambda stream: stream.scenario.magnetometer is not None),
)


AIDING_COLUMNS = {entry.stem: entry.columns for entry in AIDING_TABLES}  # what the readers expect of each file


class AidingTables:
    """The tables of the aiding sensors a stream has (:data:`AIDING_TABLES`)."""

    def __init__(self, stream: SampleStream, open_table: Callable[[str, tuple[str, ...]], Table]) -> None:
        self.stream = stream
        self.tables = [(entry, open_table(entry.stem, entry.columns)) for entry in AIDING_TABLES
                       if entry.configured(stream)]

    def add(self, chunk: SampleChunk) -> None:
        """Append one chunk of the stream."""
        for entry, table in self.tables:
            columns = entry.rows(self.stream, chunk)
            if columns is not None and len(columns[0]):
                table.add(*columns)


class SensorTables:
    """``imu`` (measured increments, :data:`IMU_COLUMNS`), ``errors`` (realized error states) and, with a
    receiver, ``gnss`` (antenna point)."""

    def __init__(self, imu: Table, errors: Table, gnss: Table | None) -> None:
        self.imu, self.errors, self.gnss = imu, errors, gnss

    def add(self, chunk: SampleChunk) -> None:
        """Append one chunk of the stream."""
        time_s = chunk.truth.time_s
        self.imu.add(time_s, chunk.gyro.measured, chunk.accel.measured)
        self.errors.add(time_s, chunk.gyro.bias, chunk.accel.bias, chunk.gyro.scale_factor, chunk.accel.scale_factor)
        if self.gnss is not None and chunk.gnss is not None and len(chunk.gnss):
            self.gnss.add(*gnss_columns(chunk.gnss))
