"""What the report shows, from an ``inssim_export`` folder (numpy only; bags are read by the ROS edge).

Everything is in the local ENU frame at the initial position (exact through ECEF), seconds from t = 0:
the truth of the IMU point, the IMU increments, the GNSS fixes and the true antenna at their epochs
(``r + C_b^n l`` exactly through ECEF, and ``v + C_b^n (w x l)`` with the mean rate of the interval ending
there: the SPEC's ``w_ie x l`` term, below 1e-4 m/s, is left out of the plotted velocity error). Velocities
are NED components turned into E, N, U (as the fixes' are).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inssim_ros.analysis.static import longest, still_stretches_from_truth
from inssim_ros.core.attitude import dcm_from_euler_array, quat_from_dcm_array
from inssim_ros.core.earth import geodetic_to_enu
from inssim_ros.core.fields import os_error_text, read_yaml_file
from inssim_ros.core.gnss import antenna_position
from inssim_ros.core.mechanization import NavSolution
from inssim_ros.core.scenario_error import ScenarioError

C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


class ReportInputError(Exception):
    """An input the report cannot read; the message names the file."""


@dataclass
class ReportData:
    """One run, ENU about the initial position."""

    source: str
    time_s: np.ndarray  # (n,) truth epochs
    position_enu: np.ndarray  # (n, 3)
    velocity_enu: np.ndarray  # (n, 3)
    euler_deg: np.ndarray  # (n, 3) roll, pitch, yaw (NED heading)
    imu_time_s: np.ndarray  # (m,)
    rate_b: np.ndarray  # (m, 3) rad/s, FRD (true increments / dt if known, else measured)
    accel_b: np.ndarray  # (m, 3) m/s^2
    imu_label: str
    measured_rate_b: np.ndarray  # (m, 3) with errors (for the Allan analysis)
    measured_accel_b: np.ndarray
    gnss_time_s: np.ndarray  # (k,)
    gnss_enu: np.ndarray  # (k, 3) NaN without a fix
    gnss_velocity_enu: np.ndarray
    gnss_std_enu: np.ndarray  # (k, 3) position 1-sigma
    gnss_velocity_std_enu: np.ndarray
    gnss_status: np.ndarray
    antenna_enu: np.ndarray  # (k, 3) truth at the fixes
    antenna_velocity_enu: np.ndarray
    run: dict
    joins_s: tuple[float, ...] = ()

    @property
    def position_error_enu(self) -> np.ndarray:
        """Fix minus true antenna position (m)."""
        return self.gnss_enu - self.antenna_enu

    @property
    def velocity_error_enu(self) -> np.ndarray:
        """Fix minus true antenna velocity (m/s)."""
        return self.gnss_velocity_enu - self.antenna_velocity_enu


def _read_table(path: Path, columns: int, *, min_rows: int = 1) -> np.ndarray:
    """A CSV table of ``columns`` numbers per row after its header; ReportInputError naming the file otherwise."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's "input contained no data": said below
            table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, encoding="utf-8")
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ReportInputError(f"{path}: cannot read it as an inssim_export table ({os_error_text(exc)})") from None
    if table.shape[0] < min_rows or (table.size and table.shape[1] != columns):
        raise ReportInputError(f"{path}: expected at least {min_rows} row(s) of {columns} numbers, got "
                               f"{table.shape[0]} row(s) of {table.shape[1] if table.size else 0}")
    return table


def read_run_description(path: Path) -> dict:
    """A ``run.yaml`` (or a bag's copy of it): a mapping with a positive ``imu_rate_hz``; ReportInputError
    naming the file otherwise."""
    try:
        run = read_yaml_file(path, what="run description")
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    return checked_run(run, str(path))


def checked_run(run: object, source: str) -> dict:
    """``run`` if it is a run description the report can use."""
    rate = run.get("imu_rate_hz") if isinstance(run, dict) else None
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate < math.inf:
        raise ReportInputError(f"{source}: not an inssim run description (imu_rate_hz is {rate!r})")
    return run


def gnss_error_statistics(data: ReportData) -> dict[str, list[float]]:
    """Mean, standard deviation and RMS of the position and velocity errors per E/N/U axis (fixes only)."""
    fixed = data.gnss_status != -1
    out = {}
    for name, errors in (("position", data.position_error_enu[fixed]), ("velocity", data.velocity_error_enu[fixed])):
        out[f"{name}_mean"] = errors.mean(axis=0).tolist()
        out[f"{name}_std"] = errors.std(axis=0, ddof=1).tolist() if len(errors) > 1 else [math.nan] * 3
        out[f"{name}_rms"] = np.sqrt(np.mean(errors**2, axis=0)).tolist()
    return out


def load_export(folder: Path) -> ReportData:
    """An ``inssim_export`` folder (csv format)."""
    for name in ("truth.csv", "imu_true.csv", "imu.csv", "run.yaml"):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder ({name} is missing)")
    run = read_run_description(folder / "run.yaml")
    rate_hz = run["imu_rate_hz"]
    truth = _read_table(folder / "truth.csv", 10, min_rows=2)
    imu_true, imu = _read_table(folder / "imu_true.csv", 7, min_rows=1), _read_table(folder / "imu.csv", 7, min_rows=1)
    for name, table in (("truth.csv", truth), ("imu_true.csv", imu_true), ("imu.csv", imu)):
        if not np.all(np.isfinite(table)):
            row = int(np.flatnonzero(~np.all(np.isfinite(table), axis=1))[0])
            raise ReportInputError(f"{folder / name}: line {row + 2}: not a finite number")
    if not (len(imu_true) == len(imu) == len(truth) - 1):
        raise ReportInputError(f"{folder}: the tables do not match: {len(truth)} truth rows, {len(imu_true)} "
                               f"imu_true rows and {len(imu)} imu rows (expected one IMU row per truth row after "
                               "the first)")
    lat, lon, height = np.radians(truth[:, 1]), np.radians(truth[:, 2]), truth[:, 3]
    position = geodetic_to_enu(lat, lon, height, origin_lat_rad=lat[0], origin_lon_rad=lon[0],
                               origin_height_m=height[0])
    data = ReportData(
        source=str(folder), time_s=truth[:, 0], position_enu=position, velocity_enu=truth[:, 4:7] @ C_ENU_NED.T,
        euler_deg=truth[:, 7:10], imu_time_s=imu_true[:, 0], rate_b=imu_true[:, 1:4] * rate_hz,
        accel_b=imu_true[:, 4:7] * rate_hz, imu_label="true IMU", measured_rate_b=imu[:, 1:4] * rate_hz,
        measured_accel_b=imu[:, 4:7] * rate_hz, gnss_time_s=np.zeros(0), gnss_enu=np.zeros((0, 3)),
        gnss_velocity_enu=np.zeros((0, 3)), gnss_std_enu=np.zeros((0, 3)), gnss_velocity_std_enu=np.zeros((0, 3)),
        gnss_status=np.zeros(0), antenna_enu=np.zeros((0, 3)), antenna_velocity_enu=np.zeros((0, 3)), run=run)
    if (folder / "gnss.csv").is_file():
        gnss = _read_table(folder / "gnss.csv", 14, min_rows=0)
        if len(gnss):
            rows = np.rint(gnss[:, 0] * rate_hz)
            if not np.all((rows >= 1) & (rows < len(truth))):
                raise ReportInputError(f"{folder / 'gnss.csv'}: t_s: fixes outside the truth's time (0 .. "
                                       f"{truth[-1, 0]:g} s)")
            _add_export_gnss(data, gnss, truth, lat[0], lon[0], height[0])
    data.joins_s = segment_starts(run)
    return data


def _add_export_gnss(data: ReportData, gnss: np.ndarray, truth: np.ndarray, lat0: float, lon0: float,
                     h0: float) -> None:
    rate_hz = float(data.run["imu_rate_hz"])
    rows = np.rint(gnss[:, 0] * rate_hz).astype(np.int64)  # truth row = epoch (row 0 is t = 0)
    data.gnss_time_s = gnss[:, 0]
    data.gnss_status = gnss[:, 13]
    data.gnss_enu = geodetic_to_enu(np.radians(gnss[:, 1]), np.radians(gnss[:, 2]), gnss[:, 3], origin_lat_rad=lat0,
                                    origin_lon_rad=lon0, origin_height_m=h0)
    data.gnss_velocity_enu = gnss[:, 4:7] @ C_ENU_NED.T  # NaN rows (no fix) stay NaN
    data.gnss_std_enu = gnss[:, 7:10][:, [1, 0, 2]]
    data.gnss_velocity_std_enu = gnss[:, 10:13][:, [1, 0, 2]]
    lever_b = np.array(data.run.get("gnss_lever_arm_b_m") or [0.0, 0.0, 0.0])
    mat_vb = dcm_from_euler_array(np.array(data.run.get("imu_mounting_rad") or [0.0, 0.0, 0.0])).T
    lever_v = mat_vb.T @ lever_b
    mat_nv = dcm_from_euler_array(np.radians(truth[rows, 7:10]))
    nav = NavSolution(lat_rad=np.radians(truth[rows, 1]), lon_rad=np.radians(truth[rows, 2]), height_m=truth[rows, 3],
                      velocity_n=truth[rows, 4:7], quat_nb=quat_from_dcm_array(mat_nv))
    # Exactly through ECEF, as the simulator does (core.gnss), then into the map ENU frame.
    antenna = antenna_position(nav, mat_nv, lever_v)
    data.antenna_enu = geodetic_to_enu(*antenna, origin_lat_rad=lat0, origin_lon_rad=lon0, origin_height_m=h0)
    rate_v = data.rate_b[np.clip(rows - 1, 0, len(data.rate_b) - 1)] @ mat_vb  # w^v = C_b^v w^b
    # v_ant = v + C_b^n (w x l), in the NED axes at the point, shown as ENU components (as gnss.csv's are).
    data.antenna_velocity_enu = (nav.velocity_n + np.einsum("nij,nj->ni", mat_nv, np.cross(rate_v, lever_v))
                                 ) @ C_ENU_NED.T


def segment_starts(run: dict) -> tuple[float, ...]:
    """Segment start times after t = 0, as the run description records them (none for a trajectory file)."""
    starts = run.get("segment_starts_s") or []
    return tuple(float(t) for t in starts[1:])


def static_stretch(data: ReportData, *, min_duration_s: float = 60.0) -> tuple[float, float] | None:
    """The longest stretch with the vehicle at rest (:func:`~inssim_ros.analysis.static.still_stretches_from_truth`),
    if it lasts at least ``min_duration_s``."""
    stretches = still_stretches_from_truth(data.time_s, data.velocity_enu, np.radians(data.euler_deg))
    return longest(stretches, min_duration_s=min_duration_s)
