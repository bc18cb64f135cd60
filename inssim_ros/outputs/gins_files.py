"""The incremental text layout open-source GNSS/INS filters read (``inssim_export --format gins``).

- ``imu.txt``: ``sow dtheta_x dtheta_y dtheta_z dvel_x dvel_y dvel_z`` (rad, m/s; measured increments over
  the interval ending at ``sow``, IMU frame FRD);
- ``gnss.txt``: ``sow lat_deg lon_deg h_m std_n std_e std_d`` (antenna; epochs without a fix are left out,
  the format has no status);
- ``truth.nav``: ``week sow lat_deg lon_deg h_m vn ve vd roll_deg pitch_deg yaw_deg`` (IMU point, from t = 0).

GPS week and seconds of week come from the run's start time (:mod:`inssim_ros.core.scenario.gps_time`); values use
the shortest exact decimal form, space separated.
"""

from __future__ import annotations

import numpy as np

from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.core.sample_stream import SampleChunk
from inssim_ros.core.scenario.gps_time import SECONDS_PER_WEEK
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.outputs.csv_files import Table, initial_solution, truth_columns

IMU_TXT = "imu.txt"
GNSS_TXT = "gnss.txt"
TRUTH_NAV = "truth.nav"
IMU_TXT_COLUMNS = ("sow", "dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z")  # not written: no header
GNSS_TXT_COLUMNS = ("sow", "lat_deg", "lon_deg", "h_m", "std_n", "std_e", "std_d")
TRUTH_NAV_COLUMNS = ("week", "sow", "lat_deg", "lon_deg", "h_m", "vn", "ve", "vd", "roll_deg", "pitch_deg", "yaw_deg")


class GinsTextWriter:
    """The three text files of a run that starts at GPS ``week``, ``start_sow`` (space-separated text tables
    without a header, from :meth:`OutputFiles.text_table`)."""

    def __init__(self, imu: Table, gnss: Table | None, truth: Table, initial: NavState, *, week: int,
                 start_sow: float) -> None:
        self.imu, self.gnss, self.truth = imu, gnss, truth
        self.week, self.start_sow = week, start_sow
        self._write_truth(np.zeros(1), initial_solution(initial))

    def _week_sow(self, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        total = self.start_sow + time_s
        weeks = np.floor(total / SECONDS_PER_WEEK)
        return self.week + weeks.astype(np.int64), total - weeks * SECONDS_PER_WEEK

    def _write_truth(self, time_s: np.ndarray, nav) -> None:
        weeks, sow = self._week_sow(time_s)
        self.truth.add(weeks, sow, *truth_columns(time_s, nav)[1:])

    def add(self, chunk: SampleChunk) -> None:
        """Append one chunk."""
        time_s = chunk.truth.time_s
        _, sow = self._week_sow(time_s)
        self.imu.add(sow, chunk.gyro.measured, chunk.accel.measured)
        self._write_truth(time_s, chunk.truth.nav)
        gnss = chunk.gnss
        if self.gnss is not None and gnss is not None and len(gnss):
            fix = gnss.status != FixStatus.NO_FIX
            _, gnss_sow = self._week_sow(gnss.time_s[fix])
            self.gnss.add(gnss_sow, np.degrees(gnss.lat_rad[fix]), np.degrees(gnss.lon_rad[fix]), gnss.height_m[fix],
                          gnss.position_std_m[fix])
