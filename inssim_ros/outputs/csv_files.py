"""CSV exports of the truth stream (full double precision, shortest round-trip form)."""

from __future__ import annotations

from typing import TextIO

import numpy as np

from inssim_ros.core.attitude import euler_from_quat_array
from inssim_ros.core.mechanization import NavSolution, NavState
from inssim_ros.core.truth import TruthChunk

TRUTH_CSV = "truth.csv"
TRUTH_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg")
IMU_TRUE_CSV = "imu_true.csv"
IMU_COLUMNS = ("t_s", "dtheta_x_rad", "dtheta_y_rad", "dtheta_z_rad", "dvel_x_mps", "dvel_y_mps", "dvel_z_mps")


def write_rows(handle: TextIO, rows: np.ndarray) -> None:
    """Write a 2-D float array as CSV rows; ``%r`` gives the shortest exact decimal form
    (``+ 0.0`` turns negative zeros into plain zeros)."""
    line = ",".join(["%r"] * rows.shape[1]) + "\n"
    handle.write("".join(map(line.__mod__, map(tuple, (rows + 0.0).tolist()))))


def truth_rows(time_s: np.ndarray, nav: NavSolution) -> np.ndarray:
    """Rows in :data:`TRUTH_COLUMNS` order."""
    euler_deg = np.degrees(euler_from_quat_array(nav.quat_nb))
    return np.column_stack([time_s, np.degrees(nav.lat_rad), np.degrees(nav.lon_rad), nav.height_m,
                            nav.velocity_n, euler_deg])


def initial_solution(initial: NavState) -> NavSolution:
    """The initial state as a one-row :class:`NavSolution`."""
    return NavSolution(lat_rad=np.array([initial.lat_rad]), lon_rad=np.array([initial.lon_rad]),
                       height_m=np.array([initial.height_m]), velocity_n=initial.velocity_n[None, :],
                       quat_nb=initial.quat_nb[None, :])


class TruthCsvWriter:
    """``truth.csv`` (one row per epoch from t = 0) and ``imu_true.csv`` (one row per interval)."""

    def __init__(self, truth: TextIO, imu_true: TextIO, initial: NavState) -> None:
        self.truth, self.imu_true = truth, imu_true
        truth.write(",".join(TRUTH_COLUMNS) + "\n")
        imu_true.write(",".join(IMU_COLUMNS) + "\n")
        write_rows(truth, truth_rows(np.zeros(1), initial_solution(initial)))
        self.truth_rows, self.imu_rows = 1, 0

    def add(self, chunk: TruthChunk) -> None:
        """Append one chunk of the stream."""
        write_rows(self.truth, truth_rows(chunk.time_s, chunk.nav))
        write_rows(self.imu_true, np.column_stack([chunk.time_s, chunk.dtheta_b, chunk.dvel_b]))
        self.truth_rows += len(chunk)
        self.imu_rows += len(chunk)
