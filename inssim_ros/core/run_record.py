"""The run record (``run.yaml``, a bag's ``inssim_ros.run``, a Parquet file's metadata): what a run was, in SI.

Neutral ground between the outputs that write it (export, bag, the live node's recorder) and the analyses that
read it back (report, filter, Allan): it depends on the core alone, so the ROS edge can write it without
importing the file outputs. ``docs/design.md`` (The run record) lists what it holds.
"""

from __future__ import annotations

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.sensors.barometer import barometer_summary
from inssim_ros.core.sensors.fix_states import FixStateChain
from inssim_ros.core.sensors.gnss import GnssModel
from inssim_ros.core.sensors.gnss_heading import heading_summary
from inssim_ros.core.sensors.imu_errors import BiasInstabilityConvention, SensorErrorModel
from inssim_ros.core.sensors.magnetometer import magnetometer_summary
from inssim_ros.core.sensors.odometer import odometer_summary

CONVENTION_KEY = "imu_bias_instability_convention"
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
        "fix_states": None if gnss.fix_chain is None else _chain_summary(gnss.fix_chain),
        "heading": None if gnss.heading is None else heading_summary(gnss.heading),
    }


def _chain_summary(chain: FixStateChain) -> dict:
    """The fix states (SI), the first being the initial one, and the script if there is one."""
    return {"states": [{"state": s.state.value, "position_white_sigma_m": s.position_sigma_m.tolist(),
                        "velocity_white_sigma_mps": s.velocity_sigma_mps.tolist(),
                        "position_gm_sigma_m": s.position_gm.sigma.tolist(),
                        "position_gm_correlation_time_s": s.position_gm.correlation_time_s.tolist(),
                        "velocity_gm_sigma_mps": s.velocity_gm.sigma.tolist(),
                        "velocity_gm_correlation_time_s": s.velocity_gm.correlation_time_s.tolist(),
                        "mean_dwell_s": s.mean_dwell_s, "status": s.codes.status, "gga_quality": s.codes.gga_quality,
                        "next": {state.value: weight for state, weight in s.next_weights}} for s in chain.states],
            "schedule": [{"start_s": start, "state": chain.states[index].state.value}
                         for start, index in chain.schedule]}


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
        "duration_s": stream.truth.last_epoch / stream.imu_rate_hz,  # the last IMU epoch: a reader's row count
        "imu_grade": errors.grade,
        "imu_mounting_rad": errors.mounting_rad.tolist(),
        CONVENTION_KEY: errors.bias_instability_convention.value,
        "gyro": _sensor_summary(errors.gyro),
        "accel": _sensor_summary(errors.accel),
        "gnss_grade": None if gnss is None else gnss.grade,
        "gnss_rate_hz": None if gnss is None else gnss.rate_hz,
        "gnss_lever_arm_b_m": None if gnss is None else gnss.lever_arm_b_m.tolist(),
        "gnss_position_std_m": None if gnss is None else gnss.position_std_m.tolist(),
        "gnss_velocity_std_mps": None if gnss is None else gnss.velocity_std_mps.tolist(),
        "gnss": None if gnss is None else _gnss_summary(gnss),
        "odometer": None if scenario.odometer is None else odometer_summary(scenario.odometer),
        "barometer": None if scenario.barometer is None else barometer_summary(scenario.barometer),
        "magnetometer": None if scenario.magnetometer is None else magnetometer_summary(scenario.magnetometer),
        "turn_on": {key: value.tolist() for key, value in stream.turn_on_states().items()},
        "scenario": {**scenario.document, "seed": stream.seed},  # as written, with the seed the run used
    }


def recorded_convention(run: dict) -> BiasInstabilityConvention:
    """The bias-instability convention a run record names (``plateau`` for a record that predates the choice, the
    only convention then); ValueError naming the key, the value and the accepted ones."""
    name = run.get(CONVENTION_KEY, BiasInstabilityConvention.PLATEAU.value)
    try:
        return BiasInstabilityConvention(name)
    except ValueError:
        raise ValueError(f"{CONVENTION_KEY}: unknown value {name!r} (accepted: "
                         f"{', '.join(c.value for c in BiasInstabilityConvention)})") from None
