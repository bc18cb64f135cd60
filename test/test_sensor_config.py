"""The imu and gnss blocks: datasheet units to SI, presets, overrides, and errors that name the key."""

from __future__ import annotations

import math

import numpy as np
import pytest

from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.sensor_config import IMU_PRESETS, ImuGrade, parse_gnss, parse_imu
from inssim_ros.core.sensors.gnss import GNSS_GRADES, FixStatus, GnssGrade
from inssim_ros.core.sensors.imu_errors import GM_ADEV_PEAK_RATIO, VibrationMode

DEG = math.pi / 180.0
G = 9.80665


def imu(**keys):
    """The error model of an imu block at 100 Hz."""
    return parse_imu("test.yaml", {"rate_hz": 100, **keys})[1]


@pytest.mark.parametrize("key, value, field, si", [
    ("arw_deg_rt_h", 0.15, "white_noise_density", 0.15 * DEG / 60.0),  # deg/sqrt(h) -> rad/sqrt(s)
    ("noise_density_deg_s_rt_hz", 0.01, "white_noise_density", 0.01 * DEG),
    ("bias_deg_h", 3.6, "bias", 3.6 * DEG / 3600.0),
    ("bias_deg_s", 0.1, "bias", 0.1 * DEG),
    ("bias_random_walk_deg_h_rt_h", 6.0, "bias_random_walk", 6.0 * DEG / 3600.0 / 60.0),
    ("bias_turn_on_sigma_rad_s", 1e-5, "bias_turn_on_sigma", 1e-5),
    ("scale_factor_ppm", 250.0, "scale_factor", 250e-6),
    ("scale_factor_percent", 0.1, "scale_factor", 1e-3),
])
def test_gyro_units_convert_to_si(key, value, field, si):
    """Each datasheet unit of a gyro term gives the SI value, on all three axes."""
    assert np.allclose(getattr(imu(gyro={key: value}).gyro, field), si, rtol=1e-15, atol=0)


@pytest.mark.parametrize("key, value, field, si", [
    ("bias_mg", 2.0, "bias", 2e-3 * G),
    ("bias_ug", 50.0, "bias", 50e-6 * G),
    ("bias_mgal", 25.0, "bias", 25e-5),
    ("vrw_mps_rt_h", 0.07, "white_noise_density", 0.07 / 60.0),
    ("noise_density_ug_rt_hz", 100.0, "white_noise_density", 100e-6 * G),
    ("bias_random_walk_ug_rt_h", 60.0, "bias_random_walk", 60e-6 * G / 60.0),
])
def test_accel_units_convert_to_si(key, value, field, si):
    """Each datasheet unit of an accelerometer term gives the SI value."""
    assert np.allclose(getattr(imu(accel={key: value}).accel, field), si, rtol=1e-15, atol=0)


def test_bias_instability_maps_to_a_gauss_markov_sigma():
    """bias_instability B with its correlation time: sigma = B / 0.6174 (the GM Allan peak), per axis."""
    model = imu(gyro={"bias_instability_deg_h": [0.5, 1.0, 2.0], "bias_correlation_time_s": 300})
    assert np.allclose(model.gyro.bias_gm.sigma, np.array([0.5, 1.0, 2.0]) * DEG / 3600 / GM_ADEV_PEAK_RATIO,
                       rtol=1e-15)
    assert np.all(model.gyro.bias_gm.correlation_time_s == 300.0)


def test_presets_fill_the_table_values_and_explicit_keys_override_by_quantity():
    """stim300: the thesis' 0.15 deg/sqrt(h) and 0.5 deg/h; an explicit ARW in another unit replaces the
    preset's, the rest of the preset stays; Kalibr keys override too."""
    preset = imu(grade="stim300")
    assert np.allclose(preset.gyro.white_noise_density, 0.15 * DEG / 60)
    assert np.allclose(preset.gyro.bias_gm.sigma * GM_ADEV_PEAK_RATIO, 0.5 * DEG / 3600)
    assert np.allclose(preset.accel.white_noise_density, 0.07 / 60)
    assert np.allclose(preset.accel.bias_gm.sigma * GM_ADEV_PEAK_RATIO, 50e-5)
    override = imu(grade="stim300", gyro={"arw_rad_rt_s": 1e-4})
    assert np.allclose(override.gyro.white_noise_density, 1e-4)
    assert np.array_equal(override.gyro.bias_gm.sigma, preset.gyro.bias_gm.sigma)
    kalibr = imu(grade="stim300", gyroscope_noise_density=2e-4, accelerometer_random_walk=3e-4)
    assert np.allclose(kalibr.gyro.white_noise_density, 2e-4) and np.allclose(kalibr.accel.bias_random_walk, 3e-4)
    assert imu().grade == "ideal" and not imu().gyro.bias_gm.enabled


@pytest.mark.parametrize("grade, gyro_bi, arw, accel_bi, vrw", [
    (ImuGrade.POS830, 0.005, 0.0022, 25.0, 0.00075),
    (ImuGrade.STIM300, 0.5, 0.15, 50.0, 0.07),
    (ImuGrade.ADIS16488, 8.0, 0.26, 129.0, 0.029),
])
def test_presets_are_thesis_table_4_10(grade, gyro_bi, arw, accel_bi, vrw):
    """The four figures of each IMU in thesis table 4-10, as written in the issue."""
    preset = IMU_PRESETS[grade]
    assert preset["gyro"]["bias_instability_deg_h"] == gyro_bi and preset["gyro"]["arw_deg_rt_h"] == arw
    assert preset["accel"]["bias_instability_mgal"] == accel_bi and preset["accel"]["vrw_mps_rt_h"] == vrw


@pytest.mark.parametrize("block, field, message", [
    ({"gyro": {"arw_deg_s": 0.1}}, "imu.gyro.arw_deg_s",
     "unit 'deg_s' not accepted for arw (accepted: arw_deg_rt_h, arw_rad_rt_s)"),
    ({"accel": {"bias_instability_deg_h": 1}}, "imu.accel.bias_instability_deg_h",
     "accepted: bias_instability_mps2, bias_instability_mg, bias_instability_ug, bias_instability_mgal"),
    ({"gyro": {"drift_deg_h": 1}}, "imu.gyro.drift_deg_h", "unknown key (accepted: bias_<deg_h|deg_s|rad_s>"),
    ({"gyro": {"vrw_mps_rt_h": 1}}, "imu.gyro.vrw_mps_rt_h", "unknown key"),
    ({"gyro": {"arw_deg_rt_h": 0.1, "noise_density_rad_s_rt_hz": 1e-4}}, "imu.gyro.noise_density_rad_s_rt_hz",
     "imu.gyro.arw_deg_rt_h already sets this term"),
    ({"gyro": {"arw_deg_rt_h": 0.1}, "gyroscope_noise_density": 1e-4}, "imu.gyroscope_noise_density",
     "already sets this term"),
    ({"gyro": {"bias_instability_deg_h": 0.5}}, "imu.gyro.bias_instability_deg_h",
     "needs its partner imu.gyro.bias_correlation_time_<unit>"),
    ({"gyro": {"arw_deg_rt_h": -1}}, "imu.gyro.arw_deg_rt_h", "must be >= 0"),
    ({"gyro": {"bias_deg_h": [1, 2]}}, "imu.gyro.bias_deg_h", "list of 3"),
    ({"gyro": {"cross_coupling_ppm": [[1, 0, 0], [0, 0, 0], [0, 0, 0]]}}, "imu.gyro.cross_coupling_ppm",
     "diagonal must be 0"),
    ({"gyro": {"g_sensitivity_deg_h_g": [1, 2, 3]}}, "imu.gyro.g_sensitivity_deg_h_g", "3x3 matrix"),
    ({"grade": "navchip"}, "imu.grade", "accepted: ideal, pos830, stim300, adis16488"),
    ({"vibration_mode": "both"}, "imu.vibration_mode", "accepted: sensor, kinematic"),
    ({"gyro": {"vibration": [{"axis": "w", "amplitude_dps": 1, "frequency_hz": 5}]}},
     "imu.gyro.vibration[0].axis", "accepted: x, y, z"),
    ({"gyro": {"vibration": [{"axis": "x", "amplitude_mps2": 1, "frequency_hz": 5}]}},
     "imu.gyro.vibration[0].amplitude", "amplitude_dps, amplitude_rad_s"),
    ({"rate": 100}, "imu.rate", "unknown key"),
])
def test_bad_imu_blocks_name_the_key_and_the_alternatives(block, field, message):
    """Every mistake names the key and what would have been accepted."""
    with pytest.raises(ScenarioError) as error:
        parse_imu("test.yaml", {"rate_hz": 100, **block})
    assert error.value.field == field and message in error.value.message, error.value


def test_vibration_block_and_mode():
    """Vibration entries in SI (rad/s, m/s^2, rad) and the mode."""
    model = imu(vibration_mode="kinematic",
                gyro={"vibration": [{"axis": "y", "amplitude_dps": 2.0, "frequency_hz": 10.0, "phase_deg": 90}]},
                accel={"vibration": [{"axis": "z", "amplitude_g": 0.1, "frequency_hz": 30.0}]})
    assert model.vibration_mode is VibrationMode.KINEMATIC
    (gyro,) = model.gyro.vibration
    assert (gyro.axis, gyro.amplitude, gyro.frequency_hz, gyro.phase_rad) == (1, 2.0 * DEG, 10.0, 0.5 * math.pi)
    assert model.accel.vibration[0].amplitude == pytest.approx(0.1 * G, rel=1e-15)


def test_gnss_grades_and_overrides():
    """Grades give the thesis sigmas and their fix status; explicit noise and GM keys replace them."""
    for grade, figures in GNSS_GRADES.items():
        model = parse_gnss("test.yaml", {"grade": grade.value})
        assert np.all(model.position_sigma_m == figures.position_sigma_m)
        assert np.all(model.velocity_sigma_mps == figures.velocity_sigma_mps) and model.status is figures.status
    assert [GNSS_GRADES[g].position_sigma_m for g in GnssGrade] == [0.03, 0.3, 3.0]
    assert [GNSS_GRADES[g].velocity_sigma_mps for g in GnssGrade] == [0.05, 0.5, 5.0]
    model = parse_gnss("test.yaml", {"position_noise_m": [1, 2, 3], "fix_status": "fix",
                                     "position_gm": {"sigma_m": [2, 0, 0], "correlation_time_s": 60}})
    assert model.status is FixStatus.FIX
    assert np.allclose(model.position_std_m, [math.sqrt(5), 2, 3])
