"""IMU error models: every term recovered from simulated data, tolerances from the estimator's uncertainty.

Allan tests compare overlapping-AVAR estimates with the configured model; the bounds are the chi-squared
quantiles for the estimate's equivalent degrees of freedom (NIST SP 1065 table 5, cross-checked against
allantools in test_allan.py) at p = 1e-4 two-sided per comparison, so a correct model fails a given
comparison once in 10,000 seeds; the seeds are fixed, so the result is reproducible.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import allan_bounds, scenario
from scipy.integrate import quad
from scipy.optimize import minimize_scalar
from scipy.stats import chi2

from inssim_ros.analysis.allan import NoiseType, equivalent_dof, gauss_markov_from_two_taus, overlapping_allan_variance
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.sensor_config import parse_imu
from inssim_ros.core.sensors.imu_errors import (
    GM_ADEV_PEAK_RATIO,
    GM_ADEV_PEAK_TAU_RATIO,
    Sensor,
    SensorErrorGenerator,
    gauss_markov_allan_variance,
)

DEG = math.pi / 180.0
DEG_H = DEG / 3600.0


def static_errors(sensor_keys: dict, *, sensor: Sensor = Sensor.GYRO, seconds: float, rate_hz: float,
                  seed: int = 1, grade: str | None = None) -> np.ndarray:
    """Measured increments ``(n, 3)`` of a triad at rest with zero true input (errors only)."""
    block = {"rate_hz": rate_hz, sensor.value: sensor_keys}
    if grade is not None:
        block["grade"] = grade
    _, model = parse_imu("test", block)
    generator = SensorErrorGenerator(model.sensor(sensor), sensor, seed=seed, rate_hz=rate_hz)
    n = round(seconds * rate_hz)
    zeros = np.zeros((n, 3))
    return generator.apply(np.arange(1, n + 1), zeros, zeros).measured


def avar_at(increments: np.ndarray, rate_hz: float, factors: list[int]):
    """Overlapping AVAR of all three axes at the given averaging factors."""
    return overlapping_allan_variance(increments, 1.0 / rate_hz, np.array(factors))


def test_gauss_markov_allan_formula_and_its_peak():
    """The GM Allan-variance formula equals the double integral of its autocovariance; the peak constants
    (0.6174 sigma at 1.8926 T) are the maximum of that formula."""
    sigma, time_s = 2.0, 7.0
    for tau in (0.01, 0.5, 7.0, 40.0, 500.0):
        # AVAR = var(mean over tau) - cov(two adjacent means), each a single integral of the autocovariance R.
        def cov(s):
            return sigma**2 * math.exp(-abs(s) / time_s)
        var_mean = 2.0 / tau**2 * quad(lambda s, tau=tau: (tau - s) * cov(s), 0.0, tau, epsabs=0, epsrel=1e-12)[0]
        cov_means = quad(lambda s, tau=tau: (tau - abs(s - tau)) * cov(s), 0.0, 2 * tau, epsabs=0,
                         epsrel=1e-12)[0] / tau**2
        expected = var_mean - cov_means
        assert gauss_markov_allan_variance(np.array([tau]), sigma, time_s)[0] == pytest.approx(expected, rel=1e-9)
    peak = minimize_scalar(lambda x: -gauss_markov_allan_variance(np.array([x]), 1.0, 1.0)[0], bounds=(0.5, 5.0),
                           method="bounded", options={"xatol": 1e-12})
    assert peak.x == pytest.approx(GM_ADEV_PEAK_TAU_RATIO, rel=1e-6)
    assert math.sqrt(-peak.fun) == pytest.approx(GM_ADEV_PEAK_RATIO, rel=1e-12)


def test_angle_random_walk_recovered():
    """ARW 0.15 deg/sqrt(h): AVAR = N^2 / tau at tau0 .. 64 tau0 within the chi-squared bounds; the estimate
    N = sqrt(tau0 AVAR(tau0)) within the same bound (+-1.2% at 200k samples)."""
    rate, arw = 100.0, 0.15 * DEG / 60.0
    data = static_errors({"arw_deg_rt_h": 0.15}, seconds=2000.0, rate_hz=rate)
    result = avar_at(data, rate, [1, 4, 16, 64])
    for row, m in enumerate(result.factors):
        low, high = allan_bounds(arw**2 / result.tau_s[row], equivalent_dof(result.phase_count, int(m),
                                                                             NoiseType.WHITE_RATE))
        assert np.all((low <= result.avar[row]) & (result.avar[row] <= high)), (m, result.avar[row], low, high)


def test_velocity_random_walk_recovered_from_kalibr_density():
    """accelerometer_noise_density (m/s^2/sqrt(Hz)) is the VRW: AVAR = N^2 / tau within the bounds."""
    rate, density = 200.0, 2.0e-3
    _, model = parse_imu("test", {"rate_hz": rate, "accelerometer_noise_density": density})
    generator = SensorErrorGenerator(model.accel, Sensor.ACCEL, seed=5, rate_hz=rate)
    zeros = np.zeros((200_000, 3))
    data = generator.apply(np.arange(1, 200_001), zeros, zeros).measured
    result = avar_at(data, rate, [1, 8, 64])
    for row, m in enumerate(result.factors):
        low, high = allan_bounds(density**2 / result.tau_s[row], equivalent_dof(result.phase_count, int(m),
                                                                                 NoiseType.WHITE_RATE))
        assert np.all((low <= result.avar[row]) & (result.avar[row] <= high))


def test_rate_random_walk_recovered():
    """Bias random walk K = 10 deg/h/sqrt(h): AVAR = K^2 tau / 3 at 10 .. 1000 s within the bounds
    for random-walk rate noise."""
    rate, walk = 10.0, 10.0 * DEG_H / 60.0
    data = static_errors({"bias_random_walk_deg_h_rt_h": 10.0}, seconds=20_000.0, rate_hz=rate, seed=2)
    result = avar_at(data, rate, [100, 1000, 10_000])
    for row, m in enumerate(result.factors):
        low, high = allan_bounds(walk**2 * result.tau_s[row] / 3.0,
                                 equivalent_dof(result.phase_count, int(m), NoiseType.RANDOM_WALK_RATE))
        assert np.all((low <= result.avar[row]) & (result.avar[row] <= high)), (m, result.avar[row], low, high)


def test_gauss_markov_sigma_and_time_recovered():
    """GM bias sigma 1 deg/h, T 50 s: (sigma, T) from the AVAR at T/4 and 4T (two-point solution); the true
    values lie inside the solutions for the chi-squared bounds of both points (random-walk dof, the
    fewest of any type: conservative), per axis."""
    rate, sigma, time_s = 10.0, 1.0 * DEG_H, 50.0
    data = static_errors({"bias_gm_sigma_deg_h": 1.0, "bias_correlation_time_s": time_s}, seconds=40_000.0,
                         rate_hz=rate, seed=3)
    short_m, long_m = 125, 2000
    result = avar_at(data, rate, [short_m, long_m])
    bounds = []
    for row, m in enumerate(result.factors):
        model = gauss_markov_allan_variance(result.tau_s[row:row + 1], sigma, time_s)[0]
        bounds.append(allan_bounds(1.0, equivalent_dof(result.phase_count, int(m), NoiseType.RANDOM_WALK_RATE),
                                   p_value=0.5e-4))
        assert model > 0
    (short_lo, short_hi), (long_lo, long_hi) = bounds
    for axis in range(3):
        avar_short, avar_long = result.avar[0, axis], result.avar[1, axis]
        estimate = gauss_markov_from_two_taus(result.tau_s[0], avar_short, result.tau_s[1], avar_long)
        # The estimate/true ratio of each AVAR is within [lo, hi]: the extreme corners bound (sigma, T).
        corners = [gauss_markov_from_two_taus(result.tau_s[0], avar_short / a, result.tau_s[1], avar_long / b)
                   for a in (short_lo, short_hi) for b in (long_lo, long_hi)]
        sigmas, times = zip(*corners, strict=True)
        assert min(times) <= time_s <= max(times), (axis, estimate, min(times), max(times))
        assert min(sigmas) <= sigma <= max(sigmas), (axis, estimate, min(sigmas), max(sigmas))
        assert estimate[1] == pytest.approx(time_s, rel=0.5) and estimate[0] == pytest.approx(sigma, rel=0.3)


def test_bias_instability_is_the_gauss_markov_plateau():
    """bias_instability_deg_h = 2 with T = 20 s and nothing else: the ADEV peak (tau = 1.8926 T) equals 2 deg/h
    within the bounds (data 1000 T long)."""
    rate, figure, time_s = 10.0, 2.0 * DEG_H, 20.0
    data = static_errors({"bias_instability_deg_h": 2.0, "bias_correlation_time_s": time_s}, seconds=20_000.0,
                         rate_hz=rate, seed=4)
    m = round(GM_ADEV_PEAK_TAU_RATIO * time_s * rate)
    result = avar_at(data, rate, [m])
    model = gauss_markov_allan_variance(result.tau_s, figure / GM_ADEV_PEAK_RATIO, time_s)[0]
    assert model == pytest.approx(figure**2, rel=1e-6)  # m rounds the peak tau by 0.1%: a 1e-7 change at a maximum
    low, high = allan_bounds(model, equivalent_dof(result.phase_count, m, NoiseType.RANDOM_WALK_RATE))
    assert np.all((low <= result.avar[0]) & (result.avar[0] <= high)), (result.avar[0], low, high)


def test_stim300_preset_allan_curve():
    """The STIM300 preset (ARW 0.15 deg/sqrt(h), bias instability 0.5 deg/h, T 1600 s; accel VRW 0.07
    m/s/sqrt(h), 50 mGal, T 1000 s) at rest for 1e6 s at 1 Hz: the AVAR at 4 s (white-dominated) and at the
    plateau (1.8926 T) equals the configured model within the bounds; the plateau is within 5.4% of the
    datasheet figure (white noise at most a third of it there, by the preset's choice of T)."""
    rate = 1.0
    for sensor, white, figure, time_s in ((Sensor.GYRO, 0.15 * DEG / 60.0, 0.5 * DEG_H, 1600.0),
                                          (Sensor.ACCEL, 0.07 / 60.0, 50e-5, 1000.0)):
        data = static_errors({}, sensor=sensor, seconds=1e6, rate_hz=rate, seed=6, grade="stim300")
        plateau_m = round(GM_ADEV_PEAK_TAU_RATIO * time_s)
        result = avar_at(data, rate, [4, plateau_m])
        for row, m in enumerate(result.factors):
            tau = result.tau_s[row]
            model = white**2 / tau + gauss_markov_allan_variance(np.array([tau]), figure / GM_ADEV_PEAK_RATIO,
                                                                 time_s)[0]
            kind = NoiseType.WHITE_RATE if m == 4 else NoiseType.RANDOM_WALK_RATE
            low, high = allan_bounds(model, equivalent_dof(result.phase_count, int(m), kind))
            assert np.all((low <= result.avar[row]) & (result.avar[row] <= high)), (sensor, m, result.avar[row])
            if m == plateau_m:
                assert figure <= math.sqrt(model) <= 1.054 * figure


def test_turn_on_bias_distribution_over_seeds():
    """bias_turn_on_sigma 3.3 deg/h: over 2000 seeds x 3 axes the sample variance is within the chi-squared
    bounds (p = 1e-4) of sigma^2 and the mean within 4 standard errors of 0; seeds differ."""
    sigma = 3.3 * DEG_H
    _, model = parse_imu("test", {"rate_hz": 100, "gyro": {"bias_turn_on_sigma_deg_h": 3.3}})
    draws = np.array([SensorErrorGenerator(model.gyro, Sensor.GYRO, seed=seed, rate_hz=100.0).turn_on_bias
                      for seed in range(2000)]).ravel()
    dof = draws.size
    assert chi2.ppf(0.5e-4, dof) <= np.sum(draws**2) / sigma**2 <= chi2.ppf(1 - 0.5e-4, dof)
    assert abs(draws.mean()) <= 4.0 * sigma / math.sqrt(dof)
    assert np.unique(draws).size == draws.size


ROTATING_MOTION = [
    {"combined": {"duration_s": 20, "parts": [{"roll_change": {"angle_deg": 30}}, {"turn": {"angle_deg": 90}},
                                              {"speed_change": {"delta_speed_mps": 8}}]}},
    {"combined": {"duration_s": 20, "parts": [{"pitch_change": {"angle_deg": 15}}, {"turn": {"angle_deg": -60}},
                                              {"sine_roll_rate": {"amplitude_dps": 10, "period_s": 5}}]}},
    {"combined": {"duration_s": 20, "parts": [{"pitch_change": {"angle_deg": -15}}, {"roll_to": {"angle_deg": 0}},
                                              {"speed_change": {"delta_speed_mps": -5}}]}},
]


def test_scale_factor_cross_coupling_and_g_sensitivity_recovered_exactly():
    """Noise-free gyro and accelerometer with scale factors, cross-coupling and g-sensitivity on a tumbling,
    accelerating vehicle: least squares of (measured - true) on the true increments gives the configured
    matrices to 1e-9 of their size (rounding of 12,000 samples through a condition number below 1e3)."""
    scale = [100.0, -200.0, 300.0]
    coupling = [[0.0, 50.0, -30.0], [20.0, 0.0, 10.0], [-40.0, 60.0, 0.0]]
    g_sens = [[1.0, 2.0, 3.0], [-4.0, 5.0, -6.0], [7.0, -8.0, 9.0]]
    imu = {"gyro": {"scale_factor_ppm": scale, "cross_coupling_ppm": coupling, "g_sensitivity_deg_h_g": g_sens},
           "accel": {"scale_factor_ppm": [-50.0, 70.0, 90.0], "cross_coupling_urad": coupling}}
    stream = SampleStream(scenario(ROTATING_MOTION, rate_hz=200.0, speed_mps=5.0, imu=imu))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    regressors = np.column_stack([chunk.dtheta_true_b, chunk.dvel_true_b])
    assert np.linalg.cond(regressors / np.linalg.norm(regressors, axis=0)) < 1e3
    gyro_fit, *_ = np.linalg.lstsq(regressors, chunk.gyro.measured - chunk.dtheta_true_b, rcond=None)
    expected_m = np.diag(scale) * 1e-6 + np.array(coupling) * 1e-6
    expected_g = np.array(g_sens) * DEG_H / 9.80665
    assert np.max(np.abs(gyro_fit[:3].T - expected_m)) <= 1e-9 * np.max(np.abs(expected_m))
    assert np.max(np.abs(gyro_fit[3:].T - expected_g)) <= 1e-9 * np.max(np.abs(expected_m))
    accel_fit, *_ = np.linalg.lstsq(chunk.dvel_true_b, chunk.accel.measured - chunk.dvel_true_b, rcond=None)
    expected_a = np.diag([-50e-6, 70e-6, 90e-6]) + np.array(coupling) * 1e-6
    assert np.max(np.abs(accel_fit.T - expected_a)) <= 1e-9 * np.max(np.abs(expected_a))


def test_ideal_imu_outputs_the_truth_bit_for_bit():
    """The ideal preset (and no keys at all) changes nothing: measured increments are the true ones."""
    stream = SampleStream(scenario(ROTATING_MOTION, speed_mps=5.0, imu={"grade": "ideal"}))
    for chunk in stream.chunks(chunk_size=1000):
        assert np.array_equal(chunk.gyro.measured, chunk.dtheta_true_b)
        assert np.array_equal(chunk.accel.measured, chunk.dvel_true_b)


def test_same_seed_same_output_any_chunk_size_and_terms_independent():
    """STIM300 + every random term: chunk sizes 1, 777 and all-at-once give identical bits; another seed
    changes every noise source; switching the white noise off leaves the bias realization unchanged."""
    imu = {"grade": "stim300", "gyro": {"bias_random_walk_deg_h_rt_h": 1.0, "scale_factor_gm_sigma_ppm": 50.0,
                                        "scale_factor_correlation_time_s": 30.0}}
    motion = [[1, 20, 0, 0], {"turn": {"duration_s": 10, "angle_deg": 90}}]

    def run(chunk_size, seed=None, **overrides):
        config = {**imu, **overrides}
        stream = SampleStream(scenario(motion, rate_hz=100.0, speed_mps=3.0, imu=config), seed=seed)
        chunks = list(stream.chunks(chunk_size=chunk_size))
        return {name: np.concatenate([getattr(getattr(c, triad), name) for c in chunks])
                for triad in ("gyro",) for name in ("measured", "bias", "scale_factor")}

    reference = run(3001)
    for size in (1, 777):
        other = run(size)
        assert all(np.array_equal(reference[k], other[k]) for k in reference)
    reseeded = run(3001, seed=99)
    assert not np.any(reseeded["measured"] == reference["measured"])
    assert not np.any(reseeded["bias"] == reference["bias"])
    quiet = run(3001, gyro={**imu["gyro"], "arw_deg_rt_h": 0.0})
    assert np.array_equal(quiet["bias"], reference["bias"])
    assert np.array_equal(quiet["scale_factor"], reference["scale_factor"])


def test_quantization_carries_the_remainder_and_saturation_clips():
    """Quantized increments are whole counts, and their running sum stays within half a count of the running
    sum of the unquantized ones (the remainder is carried); a 20 deg/s turn on a 10 deg/s gyro reads 10 deg/s."""
    quantum = 1e-6
    motion = [{"yaw_rate": {"duration_s": 10, "rate_dps": 20}}]
    base = {"gyro": {"arw_deg_rt_h": 0.5}}
    (plain,) = SampleStream(scenario(motion, speed_mps=5.0, imu=base)).chunks(chunk_size=2000)
    quantized_imu = {"gyro": {"arw_deg_rt_h": 0.5, "quantization_urad": 1.0}}
    (quantized,) = SampleStream(scenario(motion, speed_mps=5.0, imu=quantized_imu)).chunks(chunk_size=2000)
    counts = quantized.gyro.measured / quantum
    assert np.max(np.abs(counts - np.rint(counts))) < 1e-6
    drift = np.cumsum(quantized.gyro.measured, axis=0) - np.cumsum(plain.gyro.measured, axis=0)
    assert np.max(np.abs(drift)) <= 0.5 * quantum * (1 + 1e-6)
    limited_imu = {"gyro": {"range_dps": 10.0}}
    (limited,) = SampleStream(scenario(motion, speed_mps=5.0, imu=limited_imu)).chunks(chunk_size=2000)
    dt = 1.0 / 200.0
    assert np.allclose(limited.gyro.measured[:, 2], 10.0 * DEG * dt, rtol=1e-15, atol=0)
    assert np.array_equal(limited.gyro.measured[:, :2], limited.dtheta_true_b[:, :2])


def test_sensor_vibration_is_the_exact_interval_integral():
    """Sensor-mode vibration 1 deg/s at 7 Hz on gyro z and 0.2 m/s^2 at 13 Hz on accel y: measured - true is
    the integral of the sinusoid over each interval (scipy.quad), the truth does not move."""
    imu = {"gyro": {"vibration": [{"axis": "z", "amplitude_dps": 1.0, "frequency_hz": 7.0, "phase_deg": 30.0}]},
           "accel": {"vibration": [{"axis": "y", "amplitude_mps2": 0.2, "frequency_hz": 13.0}]}}
    plain_stream = SampleStream(scenario([[1, 2, 0, 0]], imu={}))
    stream = SampleStream(scenario([[1, 2, 0, 0]], imu=imu))
    (chunk,) = stream.chunks(chunk_size=400)
    (plain,) = plain_stream.chunks(chunk_size=400)
    assert np.array_equal(chunk.truth.nav.quat_nb, plain.truth.nav.quat_nb)
    for k in (0, 17, 399):
        t0, t1 = k / 200.0, (k + 1) / 200.0
        gyro = quad(lambda t: DEG * math.sin(2 * math.pi * 7.0 * t + math.radians(30.0)), t0, t1, epsabs=0,
                    epsrel=1e-13)[0]
        accel = quad(lambda t: 0.2 * math.sin(2 * math.pi * 13.0 * t), t0, t1, epsabs=0, epsrel=1e-13)[0]
        assert chunk.gyro.measured[k, 2] - chunk.dtheta_true_b[k, 2] == pytest.approx(gyro, rel=1e-9, abs=1e-19)
        assert chunk.accel.measured[k, 1] - chunk.dvel_true_b[k, 1] == pytest.approx(accel, rel=1e-9, abs=1e-19)


def test_kinematic_vibration_and_sway_move_the_truth():
    """Kinematic mode: 2 deg/s at 1 Hz on gyro x rolls the truth by 2/(2 pi) deg; 0.5 m/s^2 at 0.5 Hz on
    accel z heaves it by 0.5/pi^2 m; sway pitch 3 deg at 8 s. The measured x rate and the truth agree:
    the true increments of x are the roll oscillation's integral to the Earth-rate and coupling terms
    (|w_ie| dt + rate * pitch_amplitude * dt, below 3e-6 rad)."""
    imu = {"vibration_mode": "kinematic",
           "gyro": {"vibration": [{"axis": "x", "amplitude_dps": 2.0, "frequency_hz": 1.0}]},
           "accel": {"vibration": [{"axis": "z", "amplitude_mps2": 0.5, "frequency_hz": 0.5}]}}
    sway = {"pitch": {"amplitude_deg": 3.0, "period_s": 8.0}}
    stream = SampleStream(scenario([[1, 16, 0, 0]], imu=imu, sway=sway))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    from inssim_ros.core.nav.attitude import euler_from_quat_array

    euler = np.degrees(euler_from_quat_array(chunk.truth.nav.quat_nb))
    assert np.max(np.abs(euler[:, 0])) == pytest.approx(2.0 / (2 * math.pi), rel=1e-3)
    assert np.max(np.abs(euler[:, 1])) == pytest.approx(3.0, rel=1e-3)
    height = chunk.truth.nav.height_m - 20.0
    assert (np.max(height) - np.min(height)) / 2 == pytest.approx(0.5 / math.pi**2, rel=1e-3)
    t1 = chunk.truth.time_s
    t0 = t1 - 1.0 / 200.0
    omega = 2 * math.pi
    roll_rate_integral = 2.0 * DEG / omega * (np.cos(omega * t0) - np.cos(omega * t1))
    assert np.max(np.abs(chunk.dtheta_true_b[:, 0] - roll_rate_integral)) < 3e-6
    assert np.array_equal(chunk.gyro.measured, chunk.dtheta_true_b)  # nothing added at the sensor


def test_mounting_rotates_the_increments():
    """mounting_deg [0, 0, 90]: the IMU x axis points right (vehicle y); true increments in b are C_v^b times
    those in v, and a forward acceleration appears on -y of the IMU."""
    imu = {"mounting_deg": [0.0, 0.0, 90.0]}
    motion = [{"speed_change": {"duration_s": 10, "delta_speed_mps": 5}}]
    (mounted,) = SampleStream(scenario(motion, imu=imu)).chunks(chunk_size=2000)
    assert np.allclose(mounted.dvel_true_b[:, 0], mounted.truth.dvel_v[:, 1], rtol=0, atol=1e-15)
    assert np.allclose(mounted.dvel_true_b[:, 1], -mounted.truth.dvel_v[:, 0], rtol=0, atol=1e-15)
    assert np.max(-mounted.dvel_true_b[:, 1]) > 0.5 * 5.0 / 10.0 / 200.0
