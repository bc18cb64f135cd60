"""The layouts of the tables the filter and the evaluation read (numpy only): one :class:`TableLayout` per file
kind, for :mod:`inssim_ros.core.number_table`, with the range of every column and where it comes from; and
:func:`read` / :func:`checked`, the shared reader's refusals as the programs' error (``ReportInputError``).

Ranges (docs/evaluation.md says the same for users):

- latitude within [-90, 90] deg; longitude within [-180, 360] deg (east longitude in either convention);
- height within the plausibility limit :data:`Bound.HEIGHT` (:mod:`inssim_ros.core.scenario.limits`);
- each velocity component at most :data:`Bound.SPEED` in magnitude;
- roll within [-180, 180] deg, pitch within [-90, 90] deg, yaw (and a heading) within [-180, 360] deg;
- every 1-sigma (``std_*``) finite, >= 0 and at most the quantity's whole range (:data:`STD_HIGH`);
- IMU increments at most the angular-rate and acceleration limits times the IMU interval.

NaN is "no value" only where a column says so (:attr:`Column.may_be_absent`): gnss.csv's position and velocity
in its no-fix rows (status -1), an estimate's position in a row without one (all three NaN; such rows are left out
and counted), a heading without a fix, and, from a bag, the values a message type does not carry.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from inssim_ros.analysis.errors import ReportInputError
from inssim_ros.core.number_table import (
    Column,
    Header,
    NumberTable,
    TableError,
    TableLayout,
    check_columns,
    read_table,
)
from inssim_ros.core.scenario.limits import LIMITS, Bound
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.outputs.csv_files import (
    AIDING_COLUMNS,
    BAROMETER,
    GNSS_COLUMNS,
    GNSS_HEADING,
    IMU_COLUMNS,
    MAGNETOMETER,
    ODOMETER,
    TRUTH_COLUMNS,
    gnss_table_width,
)

LAT_DEG = (-90.0, 90.0)
LON_DEG = (-180.0, 360.0)  # east longitude, -180..180 or 0..360
ROLL_DEG = (-180.0, 180.0)
PITCH_DEG = (-90.0, 90.0)
YAW_DEG = (-180.0, 360.0)  # -180..180 or 0..360, as filters write it
SPEED_MPS = LIMITS[Bound.SPEED].high
HEIGHT_M = (LIMITS[Bound.HEIGHT].low, LIMITS[Bound.HEIGHT].high)
GGA_QUALITY = (0.0, 8.0)  # NMEA GGA quality codes
SECONDS_OF_WEEK = (0.0, 604800.0)
# Seconds from t = 0: a run lasts at most Bound.DURATION (an estimate's or a bag's stamps may precede the run's start)
RUN_TIME_S = (0.0, LIMITS[Bound.DURATION].high)
ANY_TIME_S = (-LIMITS[Bound.DURATION].high, LIMITS[Bound.DURATION].high)
GPS_WEEK = (0.0, 100_000.0)  # week 0 is KF-GINS' own output (evaluation_files); 100000 weeks: 1900 years
STD_COLUMNS = ("std_n_m", "std_e_m", "std_d_m", "std_vn_mps", "std_ve_mps", "std_vd_mps", "std_roll_deg",
               "std_pitch_deg", "std_yaw_deg")


def position_columns(*, may_be_absent: bool = False, names: tuple[str, str, str] = ("lat_deg", "lon_deg", "h_m")
                     ) -> tuple[Column, ...]:
    """Latitude, longitude (deg) and height (m)."""
    return (Column(names[0], *LAT_DEG, may_be_absent=may_be_absent),
            Column(names[1], *LON_DEG, may_be_absent=may_be_absent),
            Column(names[2], *HEIGHT_M, may_be_absent=may_be_absent))


def velocity_columns(names: tuple[str, ...] = TRUTH_COLUMNS[4:7], *, may_be_absent: bool = False
                     ) -> tuple[Column, ...]:
    """Velocity components (m/s), each at most the speed limit in magnitude."""
    return tuple(Column(name, -SPEED_MPS, SPEED_MPS, may_be_absent=may_be_absent) for name in names)


def euler_columns(names: tuple[str, ...] = TRUTH_COLUMNS[7:10], *, may_be_absent: bool = False) -> tuple[Column, ...]:
    """Roll, pitch, yaw (deg)."""
    return tuple(Column(name, *span, may_be_absent=may_be_absent)
                 for name, span in zip(names, (ROLL_DEG, PITCH_DEG, YAW_DEG), strict=True))


# The largest 1-sigma of each unit: the whole range of the quantity (a position: the extent of anything near the
# Earth, 20,000 km; a velocity: the speed limit; an angle: a whole turn).
STD_HIGH = {"_m": 2e7, "_mps": SPEED_MPS, "_deg": 360.0}


def std_columns(names: tuple[str, ...] = STD_COLUMNS, *, may_be_absent: bool = False) -> tuple[Column, ...]:
    """1-sigma columns: finite, >= 0 and at most the quantity's whole range (:data:`STD_HIGH`, by the name's
    unit)."""
    return tuple(Column(name, 0.0, next(high for unit, high in STD_HIGH.items() if name.endswith(unit)),
                        may_be_absent=may_be_absent) for name in names)


def imu_columns(rate_hz: float, names: tuple[str, ...] = IMU_COLUMNS) -> tuple[Column, ...]:
    """The time (> 0: the first row is the first interval's end) and the six increments, each at most the
    angular-rate or acceleration limit times the interval."""
    dtheta = LIMITS[Bound.ANGULAR_RATE].high / rate_hz
    dvel = LIMITS[Bound.ACCELERATION].high / rate_hz
    return (Column(names[0], *RUN_TIME_S), *(Column(name, -dtheta, dtheta) for name in names[1:4]),
            *(Column(name, -dvel, dvel) for name in names[4:7]))


IMU_MESSAGE_COLUMNS = ("t_s", *(f"angular_velocity.{axis}" for axis in "xyz"),
                       *(f"linear_acceleration.{axis}" for axis in "xyz"))


def imu_messages() -> TableLayout:
    """sensor_msgs/Imu messages of a bag: the stamp (s from t = 0) and the rates (rad/s) and specific forces
    (m/s^2), each within the angular-rate and acceleration limits."""
    rate, acceleration = LIMITS[Bound.ANGULAR_RATE].high, LIMITS[Bound.ACCELERATION].high
    return TableLayout(columns=(Column("t_s", *ANY_TIME_S),
                                *(Column(name, -rate, rate) for name in IMU_MESSAGE_COLUMNS[1:4]),
                                *(Column(name, -acceleration, acceleration) for name in IMU_MESSAGE_COLUMNS[4:7])),
                       what="IMU messages")


def truth_csv(*, min_rows: int = 1) -> TableLayout:
    """An export's truth.csv."""
    return TableLayout(columns=(Column("t_s", *RUN_TIME_S), *position_columns(), *velocity_columns(), *euler_columns()),
                       min_rows=min_rows, what="truth table")


def imu_csv(rate_hz: float) -> TableLayout:
    """An export's imu.csv at ``rate_hz``."""
    return TableLayout(columns=imu_columns(rate_hz), what="IMU table")


def gnss_csv(width: int = len(GNSS_COLUMNS)) -> TableLayout:
    """An export's gnss.csv (``width``: this version's 15 columns, or the 14 of an export before fix states): the
    position and velocity may be NaN (a no-fix row); :func:`gnss_fix_rows` is what a fix row must hold."""
    columns = (Column("t_s", *RUN_TIME_S), *position_columns(may_be_absent=True), *velocity_columns(may_be_absent=True),
               *std_columns(GNSS_COLUMNS[7:13]), Column("status", float(FixStatus.NO_FIX), float(FixStatus.GBAS_FIX)),
               Column("fix_state", *GGA_QUALITY))
    return TableLayout(columns=columns[:width], min_rows=0, what="GNSS table")


def gnss_fix_rows() -> TableLayout:
    """What gnss.csv's rows with a fix (status != -1) must hold: a finite position and velocity (no time check:
    the whole table's is done)."""
    return TableLayout(columns=(*position_columns(), *velocity_columns()), time_column=None, min_rows=0,
                       what="GNSS table")


# An aiding sensor's file, the columns after t_s: their ranges, and whether NaN means "no value" in them (a heading
# and its baseline pitch without a fix).
NON_NEGATIVE = (0.0, math.inf)
ANY = (-math.inf, math.inf)
SPEED_SPAN = (-SPEED_MPS, SPEED_MPS)
AIDING_SPANS = {
    ODOMETER: ((SPEED_SPAN, NON_NEGATIVE, SPEED_SPAN), None),  # speed_mps, std_mps, true_speed_mps
    GNSS_HEADING: ((YAW_DEG, PITCH_DEG, NON_NEGATIVE, NON_NEGATIVE), (True, True, False, False)),
    BAROMETER: ((NON_NEGATIVE, HEIGHT_M, NON_NEGATIVE, NON_NEGATIVE), None),  # pressure, height, std, true pressure
    MAGNETOMETER: ((ANY, ANY, ANY, NON_NEGATIVE, NON_NEGATIVE, NON_NEGATIVE, ANY, ANY, ANY), None),
}


def aiding_csv(stem: str) -> TableLayout:
    """An aiding sensor's file (:data:`~inssim_ros.outputs.csv_files.AIDING_COLUMNS`, :data:`AIDING_SPANS`)."""
    spans, absent = AIDING_SPANS[stem]
    names = AIDING_COLUMNS[stem]
    columns = (Column(names[0], *RUN_TIME_S), *(Column(name, *span, may_be_absent=bool(absent and absent[i]))
                                        for i, (name, span) in enumerate(zip(names[1:], spans, strict=True))))
    return TableLayout(columns=columns, min_rows=0, what=f"{stem} table")


GINS_IMU_COLUMNS = ("sow", *IMU_COLUMNS[1:])
GINS_GNSS_COLUMNS = ("sow", "lat_deg", "lon_deg", "h_m", "std_n_m", "std_e_m", "std_d_m")
NAV_COLUMNS = ("week", "sow", *TRUTH_COLUMNS[1:])


def gins_imu(rate_hz: float) -> TableLayout:
    """imu.txt (the gins text layout): GPS seconds of week and the increments; the order of the times is checked
    after the week rollover is undone (:func:`time_order`)."""
    return TableLayout(columns=(Column("sow", *SECONDS_OF_WEEK), *imu_columns(rate_hz, GINS_IMU_COLUMNS)[1:]),
                       delimiter=None, header=Header.NONE, time_column=None, what="IMU file")


def gins_gnss() -> TableLayout:
    """gnss.txt: seconds of week, position (deg, m) and its 1-sigma (m); fixes only, so nothing may be NaN."""
    return TableLayout(columns=(Column("sow", *SECONDS_OF_WEEK), *position_columns(), *std_columns(STD_COLUMNS[:3])),
                       delimiter=None, header=Header.NONE, time_column=None, min_rows=0, what="GNSS file")


def nav_file(*, min_rows: int = 1) -> TableLayout:
    """A KF-GINS ``.nav`` (truth.nav): week, seconds of week, position, NED velocity, Euler angles."""
    return TableLayout(columns=(Column("week", *GPS_WEEK), Column("sow", *SECONDS_OF_WEEK), *position_columns(),
                                *velocity_columns(), *euler_columns()),
                       delimiter=None, header=Header.NONE, time_column=None, min_rows=min_rows, what=".nav file")


def time_order(name: str = "sow") -> TableLayout:
    """Only the order of a time column (seconds of week with the rollover undone): strictly increasing."""
    return TableLayout(columns=(Column(name),), time_column=name, min_rows=0)


def estimate_csv() -> TableLayout:
    """An estimate in truth.csv's layout (inssim_filter's estimate.csv among them): a header naming the columns,
    t_s, lat_deg, lon_deg, h_m required, the rows in time order; a row without a position (all three NaN, e.g.
    gnss.csv's no-fix rows) may have NaN anywhere here: the reader leaves it out and checks the others with
    :func:`estimate_rows`."""
    return TableLayout(columns=(Column("t_s", *ANY_TIME_S), *position_columns(may_be_absent=True),
                                *velocity_columns(may_be_absent=True), *euler_columns(may_be_absent=True),
                                *std_columns(may_be_absent=True)),
                       header=Header.NAMED, required=TRUTH_COLUMNS[:4], what="estimate")


def estimate_rows(*, may_be_absent: bool = False) -> TableLayout:
    """What every evaluated estimate epoch holds (from a text file; from a bag ``may_be_absent``: what its message
    type does not carry, or a covariance not given, is NaN)."""
    return TableLayout(columns=(Column("t_s", *ANY_TIME_S), *position_columns(),
                                *velocity_columns(may_be_absent=may_be_absent),
                                *euler_columns(may_be_absent=may_be_absent),
                                *std_columns(may_be_absent=may_be_absent)),
                       header=Header.NAMED, required=TRUTH_COLUMNS[:4], what="estimate")


def read(path: str | Path, layout: TableLayout, *, max_rows: int | None = None) -> NumberTable:
    """A table through the shared reader, its refusal as the programs' error (the message is complete)."""
    try:
        return read_table(path, layout, max_rows=max_rows)
    except TableError as exc:
        raise ReportInputError(str(exc)) from None


def checked(source: str | Path, names: Sequence[str], values: np.ndarray, layout: TableLayout, *,
            line_of: Callable[[int], int] | None = None, row_word: str = "line") -> None:
    """:func:`~inssim_ros.core.number_table.check_columns`, its refusal as the programs' error."""
    try:
        check_columns(str(source), tuple(names), values, layout, line_of=line_of, row_word=row_word)
    except TableError as exc:
        raise ReportInputError(str(exc)) from None


def gnss_fix_table(path: Path) -> NumberTable:
    """gnss.csv's rows with a fix (status != -1), every row of the file checked with :func:`gnss_csv` (an integer
    status among sensor_msgs/NavSatStatus's) and each fix row with :func:`gnss_fix_rows`; line numbers the file's."""
    table = read(path, gnss_csv(gnss_table_width(path)))
    status = table.column("status")
    bad = np.flatnonzero(status != np.rint(status))
    if bad.size:
        row = int(bad[0])
        raise ReportInputError(str(table.error(row, f"status = {float(status[row])!r}: expected -1, 0, 1 or 2 "
                                                    "(sensor_msgs/NavSatStatus)")))
    fixed = table.select(status != FixStatus.NO_FIX)
    checked(path, fixed.names, fixed.values, gnss_fix_rows(), line_of=fixed.line_of)
    return fixed
