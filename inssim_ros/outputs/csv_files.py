"""The export's tables of the sample stream (CSV or Parquet; doubles exact, text in shortest round-trip form)."""

from __future__ import annotations

from typing import Protocol, TextIO

import numpy as np

from inssim_ros.core.attitude import euler_from_quat_array
from inssim_ros.core.gnss import GnssChunk, GnssModel
from inssim_ros.core.imu_errors import SensorErrorModel
from inssim_ros.core.mechanization import NavSolution, NavState
from inssim_ros.core.sensors import SampleChunk, SampleStream
from inssim_ros.core.truth import TruthChunk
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
                "std_vn_mps", "std_ve_mps", "std_vd_mps", "status")
GNSS_INTEGER_COLUMNS = ("status",)
ERRORS_CSV = "errors.csv"
ERRORS_COLUMNS = ("t_s", *(f"gyro_bias_{axis}_rad_s" for axis in "xyz"), *(f"accel_bias_{axis}_mps2" for axis in "xyz"),
                  *(f"gyro_scale_factor_{axis}" for axis in "xyz"), *(f"accel_scale_factor_{axis}" for axis in "xyz"))
RUN_YAML = "run.yaml"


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
    """Columns in :data:`GNSS_COLUMNS` order (the status as integers)."""
    return [gnss.time_s, np.degrees(gnss.lat_rad), np.degrees(gnss.lon_rad), gnss.height_m, gnss.velocity_n,
            gnss.position_std_m, gnss.velocity_std_mps, gnss.status.astype(np.int64)]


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


# run.yaml's key for each array term of a triad -> the SensorErrorModel attribute (a dotted path into its
# Gauss-Markov terms), SI; read back by inssim_ros.analysis.filter_inputs.imu_model_from_run.
TRIAD_ARRAY_TERMS: dict[str, str] = {
    "bias_si": "bias",
    "bias_turn_on_sigma_si": "bias_turn_on_sigma",
    "scale_factor": "scale_factor",
    "scale_factor_turn_on_sigma": "scale_factor_turn_on_sigma",
    "cross_coupling": "cross_coupling",
    "g_sensitivity_si": "g_sensitivity",
    "white_noise_density_si": "white_noise_density",
    "bias_random_walk_si": "bias_random_walk",
    "bias_instability_si": "bias_instability",  # as configured (0: the Gauss-Markov sigma was given instead)
    "bias_gm_sigma_si": "bias_gm.sigma",
    "bias_gm_correlation_time_s": "bias_gm.correlation_time_s",
    "scale_factor_gm_sigma": "scale_factor_gm.sigma",
    "scale_factor_gm_correlation_time_s": "scale_factor_gm.correlation_time_s",
}
TRIAD_SCALAR_TERMS: dict[str, str] = {"quantization_si": "quantization", "range_si": "range"}


def _term(model: SensorErrorModel, attribute: str):
    value = model
    for name in attribute.split("."):
        value = getattr(value, name)
    return value


def _sensor_summary(model: SensorErrorModel) -> dict:
    """Every configured term of one triad, SI (the turn-on draws themselves are under ``turn_on``)."""
    summary = {key: _term(model, attribute).tolist() for key, attribute in TRIAD_ARRAY_TERMS.items()}
    summary.update({key: float(_term(model, attribute)) for key, attribute in TRIAD_SCALAR_TERMS.items()})
    summary["vibration"] = [{"axis": v.axis, "amplitude_si": v.amplitude, "frequency_hz": v.frequency_hz,
                             "phase_rad": v.phase_rad} for v in model.vibration]
    return summary


def _gnss_summary(gnss: GnssModel) -> dict:
    """Every configured term of the receiver, SI: white and Gauss-Markov parts, latency, outages."""
    pattern = gnss.outage_pattern
    return {
        "position_white_sigma_m": gnss.position_sigma_m.tolist(),
        "velocity_white_sigma_mps": gnss.velocity_sigma_mps.tolist(),
        "position_gm_sigma_m": gnss.position_gm.sigma.tolist(),
        "position_gm_correlation_time_s": gnss.position_gm.correlation_time_s.tolist(),
        "velocity_gm_sigma_mps": gnss.velocity_gm.sigma.tolist(),
        "velocity_gm_correlation_time_s": gnss.velocity_gm.correlation_time_s.tolist(),
        "latency_s": float(gnss.latency_s),
        "outages_s": [[float(start), float(end)] for start, end in gnss.outages_s],
        "outage_pattern": None if pattern is None else {"period_s": pattern.period_s, "duration_s": pattern.duration_s,
                                                        "first_start_s": pattern.first_start_s},
        "outage_output": gnss.outage_output.value,
        "fix_status": int(gnss.status),
    }


def run_description(stream: SampleStream) -> dict:
    """What ``run.yaml`` records: the seed, the grades and the resolved error terms (SI) of the run.

    It depends only on the scenario's content (its SHA-256, and the trajectory file's), the seed and the
    program's options, never on the paths the files were given by, so equal runs write equal bytes.
    The segment start times and the scenario itself (as written, with the seed the run used, under ``scenario``;
    a trajectory file by its SHA-256) are recorded, so a report or a filter never needs the scenario file again
    and the embedded scenario, run again, reproduces the run.
    """
    errors = stream.imu_errors
    gnss = stream.gnss_model
    scenario = stream.scenario
    return {
        "name": scenario.name,
        "scenario_sha256": scenario.content_sha256,
        "trajectory_sha256": None if scenario.trajectory is None else scenario.trajectory.content_sha256,
        "segment_starts_s": [] if scenario.profile is None else [float(t) for t in scenario.profile.segment_starts_s],
        "seed": stream.seed,
        "earth": scenario.gravity.describe(),
        "truth_method": scenario.truth_method.value,
        "imu_rate_hz": stream.imu_rate_hz,
        "imu_grade": errors.grade,
        "imu_mounting_rad": errors.mounting_rad.tolist(),
        "imu_bias_instability_convention": errors.bias_instability_convention.value,
        "gyro": _sensor_summary(errors.gyro),
        "accel": _sensor_summary(errors.accel),
        "gnss_grade": None if gnss is None else gnss.grade,
        "gnss_rate_hz": None if gnss is None else gnss.rate_hz,
        "gnss_lever_arm_b_m": None if gnss is None else gnss.lever_arm_b_m.tolist(),
        "gnss_position_std_m": None if gnss is None else gnss.position_std_m.tolist(),
        "gnss_velocity_std_mps": None if gnss is None else gnss.velocity_std_mps.tolist(),
        "gnss": None if gnss is None else _gnss_summary(gnss),
        "turn_on": {key: value.tolist() for key, value in stream.turn_on_states().items()},
        "scenario": {**scenario.document, "seed": stream.seed},  # as written, with the seed the run used
    }
