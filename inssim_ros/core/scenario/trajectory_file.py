"""Trajectory files (SPEC section 5): read, validate, and describe them in SI units.

Two layouts, :class:`TrajectoryFormat`:

- ``csv``: a header naming ``t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg``
  (any order; other columns are not read and may hold text): the layout of ``truth.csv`` from ``inssim_export``.
- ``gins``: 11 whitespace-separated columns ``week sow lat lon h vn ve vd roll pitch yaw`` (degrees,
  m, m/s), as GNSS/INS post-processing tools write them; lines starting with ``#`` or ``%`` are comments.

The numbers are read by the one reader of users' tables (:mod:`inssim_ros.core.number_table`, :data:`LAYOUTS`):
a regular file of at most :data:`Bound.TRAJECTORY_FILE`'s size, UTF-8, each line of the header's width (csv) or
11 values (gins), every read value a finite number, latitude and pitch strictly within +-90 deg, longitude and
roll within +-360 deg, the seconds of week within a week, at least :data:`MIN_ROWS` rows. Time must increase
strictly (``t_s``, or the week and seconds of week combined); it is kept relative to the first row
(``first_time_s`` keeps the file's own value, and for ``gins`` the GPS week and seconds of week). Then the units
(:func:`check_units`) and the plausibility limits row by row and between rows. Every problem raises
:class:`ScenarioError` naming the file and the line or column, in the shared reader's words.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import stat
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from inssim_ros.core.nav.attitude import euler_from_quat_array, quat_from_euler_array
from inssim_ros.core.nav.earth import radii_of_curvature
from inssim_ros.core.number_table import Column, Header, NumberTable, TableError, TableLayout, check_columns, read_table
from inssim_ros.core.scenario.fields import ScenarioError, os_error_text
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation

SECONDS_PER_WEEK = 604800.0
MIN_ROWS = 4  # the velocity spline's not-a-knot ends need four knots
CSV_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg")
GINS_COLUMNS = ("week", "sow", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg",
                "yaw_deg")
GINS_COMMENT_PREFIXES = ("#", "%")

# Unit checks (see check_units): speeds and overlap below these say nothing about the units.
_MIN_TRAVEL_FOR_UNIT_CHECK_M = 100.0
_MIN_SPEED_FOR_HEADING_CHECK_MPS = 2.0
_DEGREES_PER_RADIAN = 180.0 / math.pi


class TrajectoryFormat(Enum):
    """Layouts a trajectory file can have."""

    CSV = "csv"
    GINS = "gins"


@dataclass(frozen=True)
class TrajectoryData:
    """A trajectory, SI units, one row per input epoch; time relative to the first row."""

    source: str
    time_s: np.ndarray  # (N,)
    lat_rad: np.ndarray  # (N,)
    lon_rad: np.ndarray  # (N,)
    height_m: np.ndarray  # (N,)
    velocity_n: np.ndarray  # (N, 3) NED
    quat_nb: np.ndarray  # (N, 4) q_b^n, signs made continuous
    first_time_s: float  # the file's own time of the first row (t_s, or week * 604800 + sow)
    content_sha256: str = ""  # of the file's bytes

    def __len__(self) -> int:
        return self.time_s.shape[0]

    @property
    def duration_s(self) -> float:
        """Time from the first to the last row."""
        return float(self.time_s[-1])


def read_trajectory(path: str | Path, trajectory_format: TrajectoryFormat) -> TrajectoryData:
    """Read and validate a trajectory file (its numbers through :func:`~inssim_ros.core.number_table.read_table`:
    :data:`LAYOUTS`)."""
    source = str(path)
    try:
        status = Path(path).stat()
    except OSError as exc:
        raise ScenarioError(source, "", f"cannot read the file: {os_error_text(exc)}") from None
    if not stat.S_ISREG(status.st_mode):
        raise ScenarioError(source, "", "expected a regular file (a pipe or a device cannot be read a second time "
                            "for the digest the run records)")
    problem = violation(Bound.TRAJECTORY_FILE, status.st_size)
    if problem is not None:
        raise ScenarioError(source, "", f"its size, {problem}")
    try:
        table = read_table(path, LAYOUTS[trajectory_format])
    except TableError as exc:
        raise ScenarioError(source, exc.where, exc.message) from None
    columns = {name: table.column(name) for name in (GINS_COLUMNS if trajectory_format is TrajectoryFormat.GINS
                                                     else CSV_COLUMNS)}
    time, first_time_s = _time(columns)
    data = _validated(source, time, first_time_s, columns, table)
    return dataclasses.replace(data, content_sha256=file_sha256(path))


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes (read in blocks)."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _angle_columns() -> tuple[Column, ...]:
    """Position, velocity and attitude columns (degrees, m, m/s): latitude and pitch within +-90 deg (the open
    interval is checked after), longitude, roll and yaw within +-360 deg, the rest finite (the height, speed and
    rates against the plausibility limits after)."""
    return (Column("lat_deg", -90.0, 90.0), Column("lon_deg", -360.0, 360.0), Column("h_m"), Column("vn_mps"),
            Column("ve_mps"), Column("vd_mps"), Column("roll_deg", -360.0, 360.0), Column("pitch_deg", -90.0, 90.0),
            Column("yaw_deg", -360.0, 360.0))


# The layout of each format: csv by its header (any order, other columns not read), gins by position (comments
# skipped); the time order of gins (weeks and seconds of week) is checked once the two are combined.
LAYOUTS = {
    TrajectoryFormat.CSV: TableLayout(columns=(Column("t_s"), *_angle_columns()), header=Header.NAMED,
                                      required=CSV_COLUMNS, read_others=False, min_rows=MIN_ROWS,
                                      what="trajectory file"),
    TrajectoryFormat.GINS: TableLayout(columns=(Column("week", 0.0), Column("sow", 0.0, SECONDS_PER_WEEK),
                                                *_angle_columns()),
                                       delimiter=None, header=Header.NONE, comments=GINS_COMMENT_PREFIXES,
                                       time_column=None, min_rows=MIN_ROWS, what="trajectory file"),
}
_GINS_TIME = TableLayout(columns=(Column("week * 604800 + sow"),), time_column="week * 604800 + sow", min_rows=0)


def _time(columns: dict[str, np.ndarray]) -> tuple[np.ndarray, float]:
    """Time since the first row, and the file's own time of the first row. Weeks are combined only
    after subtracting the first row: week * 604800 + sow is ~1.4e9 s, where doubles resolve 2.4e-7 s."""
    if "t_s" in columns:
        return columns["t_s"] - columns["t_s"][0], float(columns["t_s"][0])
    week, sow = columns["week"], columns["sow"]
    relative = (week - week[0]) * SECONDS_PER_WEEK + (sow - sow[0])
    return relative, float(week[0]) * SECONDS_PER_WEEK + float(sow[0])


def _validated(source: str, time: np.ndarray, first_time_s: float, columns: dict[str, np.ndarray],
               table: NumberTable) -> TrajectoryData:
    """Checks beyond the layout's (``table`` maps rows to file lines for the messages)."""
    if "week" in columns:
        try:
            check_columns(source, (_GINS_TIME.columns[0].name,), time[:, None], _GINS_TIME, line_of=table.line_of)
        except TableError as exc:
            raise ScenarioError(source, exc.where, exc.message) from None
    for name, why in (("lat_deg", "the NED frame is singular at the poles"),
                      ("pitch_deg", "ZYX Euler angles are singular at +-90 deg")):
        bad = np.flatnonzero(np.abs(columns[name]) >= 90.0)
        if bad.size:
            raise ScenarioError(source, f"line {table.line_of(int(bad[0]))}",
                                f"{name} = {float(columns[name][bad[0]])!r}: expected a number strictly within "
                                f"(-90, 90) ({why})")
    velocity_n = np.column_stack([columns["vn_mps"], columns["ve_mps"], columns["vd_mps"]])
    euler = np.radians(np.column_stack([columns["roll_deg"], columns["pitch_deg"], columns["yaw_deg"]]))
    data = TrajectoryData(
        source=source,
        time_s=time,
        lat_rad=np.radians(columns["lat_deg"]),
        lon_rad=np.radians(columns["lon_deg"]),
        height_m=columns["h_m"].copy(),
        velocity_n=velocity_n,
        quat_nb=continuous_signs(quat_from_euler_array(euler)),
        first_time_s=first_time_s,
    )
    check_units(data)
    _check_plausible(data, table)
    return data


def _check_plausible(data: TrajectoryData, table: NumberTable) -> None:
    """Speed and height of every row, and the acceleration and angular rate between rows, within :data:`LIMITS`
    (the first row out of bounds is named)."""
    dt = np.diff(data.time_s)
    # The rotation angle between consecutive attitudes: 2 acos |q_a . q_b| (coarse near 0; a plausibility check).
    attitude_change = 2.0 * np.arccos(np.minimum(np.abs(np.einsum("ij,ij->i", data.quat_nb[:-1], data.quat_nb[1:])),
                                                 1.0))
    per_row = ((Bound.SPEED, "speed", np.linalg.norm(data.velocity_n, axis=1), 0),
               (Bound.HEIGHT, "h_m", data.height_m, 0),
               (Bound.ACCELERATION, "the acceleration from the previous row",
                np.linalg.norm(np.diff(data.velocity_n, axis=0), axis=1) / dt, 1),
               (Bound.ANGULAR_RATE, "the angular rate from the previous row", attitude_change / dt, 1))
    for bound, what, values, offset in per_row:
        limit = LIMITS[bound]
        bad = np.flatnonzero(~((values >= limit.low) & (values <= limit.high)))
        if bad.size:
            row = int(bad[0])
            raise ScenarioError(data.source, f"line {table.line_of(row + offset)}",
                                f"{what}: {limit.check(float(values[row]))}")


def continuous_signs(quat: np.ndarray) -> np.ndarray:
    """Flip quaternion signs so that consecutive rows are on the same hemisphere (same rotations)."""
    flips = np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0.0
    sign = np.concatenate([[1.0], np.where(np.cumsum(flips) % 2 == 1, -1.0, 1.0)])
    return quat * sign[:, None]


def check_units(data: TrajectoryData) -> None:
    """Refuse angles that are evidently radians in ``_deg`` columns.

    Two checks, each applied only when the data can show it: the positions must move as far as the
    velocities say (lat/lon in radians move them 57.3 times less), and for a vehicle moving forward the
    yaw must be near the heading of the horizontal velocity (yaw in radians is not, its degree reading is).
    """
    step_n, step_e, step_d = position_steps_ned(data)
    travel_from_positions = float(np.sum(np.sqrt(step_n**2 + step_e**2 + step_d**2)))
    mean_velocity = 0.5 * (data.velocity_n[1:] + data.velocity_n[:-1])
    travel_from_velocity = float(np.sum(np.linalg.norm(mean_velocity, axis=1) * np.diff(data.time_s)))
    if travel_from_velocity > _MIN_TRAVEL_FOR_UNIT_CHECK_M:
        ratio = travel_from_positions / travel_from_velocity
        if 0.5 / _DEGREES_PER_RADIAN < ratio < 2.0 / _DEGREES_PER_RADIAN:
            raise ScenarioError(data.source, "lat_deg, lon_deg",
                                f"look like radians: the positions move {1 / ratio:.1f} times less than the "
                                f"velocities say ({travel_from_positions:.4g} m against {travel_from_velocity:.4g} m)")
    horizontal_speed = np.hypot(data.velocity_n[:, 0], data.velocity_n[:, 1])
    moving = horizontal_speed > _MIN_SPEED_FOR_HEADING_CHECK_MPS
    if moving.sum() >= 10:
        heading = np.arctan2(data.velocity_n[moving, 1], data.velocity_n[moving, 0])
        yaw = euler_from_quat_array(data.quat_nb[moving])[:, 2]
        as_read = np.median(np.abs(_wrap(yaw - heading)))
        # A yaw column in radians was read as degrees: the true yaw is the value read times 57.3.
        as_radians = np.median(np.abs(_wrap(yaw * _DEGREES_PER_RADIAN - heading)))
        if as_read > math.radians(20.0) and as_radians < math.radians(5.0):
            raise ScenarioError(data.source, "yaw_deg",
                                "looks like radians: read as degrees it is "
                                f"{math.degrees(as_read):.1f} deg off the direction of travel, read as radians "
                                f"{math.degrees(as_radians):.2f} deg")


def position_steps_ned(data: TrajectoryData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """North, east, down steps (m) between consecutive rows, on the ellipsoid at the mid-latitude."""
    lat_mid = 0.5 * (data.lat_rad[1:] + data.lat_rad[:-1])
    h_mid = 0.5 * (data.height_m[1:] + data.height_m[:-1])
    meridian, prime_vertical = radii_of_curvature(np.sin(lat_mid))
    dlon = _wrap(np.diff(data.lon_rad))
    return (np.diff(data.lat_rad) * (meridian + h_mid), dlon * (prime_vertical + h_mid) * np.cos(lat_mid),
            -np.diff(data.height_m))


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi
