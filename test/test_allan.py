"""The Allan analysis itself: against allantools, scipy and exact model curves."""

from __future__ import annotations

import allantools
import numpy as np
import pytest
from scipy.stats import chi2

from inssim_ros.analysis.allan import (
    NoiseTerms,
    NoiseType,
    averaging_factors,
    chi2_quantile,
    confidence_interval,
    equivalent_dof,
    fit_power_law_terms,
    gauss_markov_from_two_taus,
    noise_free_channels,
    overlapping_allan_variance,
)


def test_overlapping_adev_equals_allantools():
    """Same increments: our overlapping ADEV equals allantools.oadev on the rate data to 1e-9 relative
    (the two sum the phase in different orders), for white noise plus a random walk, at every tau."""
    rng = np.random.default_rng(11)
    rate_hz = 50.0
    rate = rng.standard_normal(20_000) * 0.01 + np.cumsum(rng.standard_normal(20_000)) * 1e-4 + 0.3
    increments = rate / rate_hz
    factors = averaging_factors(rate.size)
    ours = overlapping_allan_variance(increments, 1.0 / rate_hz, factors)
    taus, adev, _, _ = allantools.oadev(rate, rate=rate_hz, data_type="freq", taus=factors / rate_hz)
    assert np.allclose(taus, ours.tau_s, rtol=1e-12)
    assert np.allclose(adev, ours.adev[:, 0], rtol=1e-9, atol=0)


@pytest.mark.parametrize("noise, alpha", [(NoiseType.WHITE_PHASE, 2), (NoiseType.WHITE_RATE, 0),
                                          (NoiseType.FLICKER_RATE, -1), (NoiseType.RANDOM_WALK_RATE, -2)])
def test_degrees_of_freedom_equal_allantools(noise, alpha):
    """NIST SP 1065 table 5, as allantools.edf_simple computes it, for several N and m."""
    for phase_count in (1001, 100_001):
        for m in (1, 2, 10, 100):
            assert equivalent_dof(phase_count, m, noise) == pytest.approx(
                allantools.edf_simple(phase_count, m, alpha), rel=1e-12)


def test_chi2_quantile_and_interval():
    """The chi-squared quantile (incomplete gamma, no scipy) equals scipy's to 1e-10 for 1..1e5 degrees of
    freedom, tails included; the interval brackets the estimate."""
    for dof in (1.0, 3.0, 10.0, 57.3, 1000.0, 1e5):
        for p in (1e-5, 0.0005, 0.16, 0.5, 0.84, 0.9995, 1 - 1e-5):
            assert chi2_quantile(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-10)
    low, high = confidence_interval(2.0, 50.0)
    assert low < 2.0 < high


def test_power_law_fit_recovers_exact_model_terms():
    """On an exact model curve (quantization, white noise, flat floor, random walk) the fit returns each term
    to 1e-9; a term absent from the curve comes back as nothing the curve shows (its share below 1e-9 of the curve
    at every tau: how close to 0 least squares gets depends on the BLAS kernel the CPU selects)."""
    tau = np.logspace(-2, 4, 40)
    q, n, b, k = 1e-6, 2e-3, 5e-4, 3e-5
    curve = 3 * q**2 / tau**2 + n**2 / tau + b**2 + k**2 * tau / 3
    fit = fit_power_law_terms(tau, curve)
    assert (fit.quantization, fit.white_density, fit.bias_instability, fit.random_walk) == pytest.approx(
        (q, n, b, k), rel=1e-9)
    curve = n**2 / tau + k**2 * tau / 3
    fit = fit_power_law_terms(tau, curve)
    assert np.all(3 * fit.quantization**2 / tau**2 + fit.bias_instability**2 <= 1e-9 * curve)
    assert fit.white_density == pytest.approx(n, rel=1e-9)


def test_two_tau_gauss_markov_solution_inverts_the_model():
    """(sigma, T) from the model's own AVAR at two taus come back to 1e-9, for T below, between and above
    the two taus."""
    for time_s in (0.3, 10.0, 500.0):
        terms = NoiseTerms(gm_sigma=0.02, gm_correlation_time_s=time_s)
        short, long = terms.allan_variance(np.array([2.0, 40.0]))
        sigma, estimate = gauss_markov_from_two_taus(2.0, short, 40.0, long)
        assert (sigma, estimate) == pytest.approx((0.02, time_s), rel=1e-9)


def test_averaging_factors_are_spaced_and_bounded():
    """Half-octave factors from 1 to a quarter of the data, strictly increasing."""
    factors = averaging_factors(100_000)
    assert factors[0] == 1 and factors[-1] <= 25_000 and np.all(np.diff(factors) > 0)
    assert factors.size == pytest.approx(2 * np.log2(25_000), abs=2)


ROUND_TRIP_PRESETS = ("pos830", "stim300", "adis16488")
ROUND_TRIP_INTERVALS = len(ROUND_TRIP_PRESETS) * 2 * 3 * 2  # presets x triads x axes x conventions
FAMILY_CONFIDENCE = 1.0 - 0.05 / ROUND_TRIP_INTERVALS  # Bonferroni: all of them hold together with 95 %


def test_each_convention_maps_bias_instability_to_its_gauss_markov_sigma():
    """plateau: sigma = B / 0.6174 (the peak of the GM's Allan deviation is B); allan_minimum (IEEE Std 952):
    sigma = sqrt(2 ln 2 / pi) B / 0.6174 (the flat stretch is 0.6643 B, flicker noise of coefficient B)."""
    import math

    from inssim_ros.core.scenario.sensor_config import parse_imu
    from inssim_ros.core.sensors.imu_errors import GM_ADEV_PEAK_RATIO

    figure = math.radians(0.5) / 3600.0
    for convention, ratio in (("plateau", 1.0), ("allan_minimum", math.sqrt(2 * math.log(2) / math.pi))):
        _, model = parse_imu("test", {"rate_hz": 100, "bias_instability_convention": convention, "gyro": {
            "bias_instability_deg_h": 0.5, "bias_correlation_time_s": 100.0}})
        np.testing.assert_allclose(model.gyro.bias_gm.sigma, figure * ratio / GM_ADEV_PEAK_RATIO, rtol=1e-15)
        np.testing.assert_allclose(model.gyro.bias_instability, figure, rtol=1e-15)


@pytest.mark.parametrize("convention", ["plateau", "allan_minimum"])
def test_ten_hours_at_rest_read_back_each_presets_bias_instability(convention):
    """Each preset, 10 h at rest (5 Hz), configured by ``convention``: bias_instability_estimate reads back the
    configured B of every gyro and accelerometer axis within its interval, taken family-wise over the 36
    intervals of both conventions (Bonferroni, 1 - 0.05/36 each); and at least 15 of the 18 here within their
    plain 95 % intervals (0.95^18 leaves 3 or more outside with probability 5.8 %; fixed seeds). The ADIS16488's
    short correlation time makes its intervals narrow (+-10 %): read by the other convention (a factor 0.664 or
    1.506 away), its configured B falls outside every one of them."""
    from inssim_ros.analysis.allan import bias_instability_estimate
    from inssim_ros.core.scenario.sensor_config import parse_imu
    from inssim_ros.core.sensors.imu_errors import BiasInstabilityConvention, Sensor, SensorErrorGenerator

    rate_hz, seconds = 5.0, 36_000.0
    n = round(seconds * rate_hz)
    zeros = np.zeros((n, 3))
    inside_95 = 0
    for index, grade in enumerate(ROUND_TRIP_PRESETS):
        _, model = parse_imu("test", {"rate_hz": rate_hz, "grade": grade, "bias_instability_convention": convention})
        for sensor in Sensor:
            triad = model.sensor(sensor)
            generator = SensorErrorGenerator(triad, sensor, seed=100 + index, rate_hz=rate_hz)
            result = overlapping_allan_variance(generator.apply(np.arange(1, n + 1), zeros, zeros).measured,
                                                1.0 / rate_hz)
            for axis in range(3):
                terms = NoiseTerms(white_density=triad.white_noise_density[axis],
                                   random_walk=triad.bias_random_walk[axis], gm_sigma=triad.bias_gm.sigma[axis],
                                   gm_correlation_time_s=triad.bias_gm.correlation_time_s[axis])
                configured = triad.bias_instability[axis]
                family = bias_instability_estimate(result, axis, terms, BiasInstabilityConvention(convention),
                                                   confidence=FAMILY_CONFIDENCE)
                assert family.low <= configured <= family.high, (grade, sensor, axis, family, configured)
                plain = bias_instability_estimate(result, axis, terms, BiasInstabilityConvention(convention))
                inside_95 += plain.low <= configured <= plain.high
                if grade == "adis16488":
                    other = next(c for c in BiasInstabilityConvention if c.value != convention)
                    wrong = bias_instability_estimate(result, axis, terms, other)
                    assert not wrong.low <= configured <= wrong.high, (sensor, axis, wrong, configured)
    assert inside_95 >= 15


def test_noise_free_channels_are_the_constant_and_the_zero_ones():
    """A constant increment (true increments at rest: the rounding of its mean's removal is left) and an all-zero
    channel hold no noise; white noise of 1e-9 of the rate, at the limit's order, and any real IMU noise do."""
    rng = np.random.default_rng(5)
    n = 4_000
    constant = np.full(n, 6.283099051694056e-7)
    noisy = constant + rng.standard_normal(n) * 1e-9
    faint = constant * (1.0 + rng.standard_normal(n) * 1e-8)
    data = np.column_stack([constant, np.zeros(n), noisy, faint])
    result = overlapping_allan_variance(data, 0.1)
    assert noise_free_channels(result, data.mean(axis=0) / 0.1).tolist() == [True, True, False, False]


def test_noise_terms_of_a_run_description_are_checked_per_axis():
    """checked_from_run: the three axes of a triad as an export records them; a word, a negative or NaN term, a
    correlation time <= 0 or a missing key is a ValueError naming the triad (and the axis)."""
    gyro = {"white_noise_density_si": [1e-4] * 3, "bias_random_walk_si": [0.0] * 3, "bias_gm_sigma_si": [1e-6] * 3,
            "bias_gm_correlation_time_s": [100.0, float("inf"), 50.0], "quantization_si": 0.0}
    terms = NoiseTerms.checked_from_run({"gyro": gyro}, "gyro")
    assert [t.gm_correlation_time_s for t in terms] == [100.0, float("inf"), 50.0]
    for key, value, words in (("white_noise_density_si", ["x", 0, 0], "axis x: the noise terms"),
                              ("bias_random_walk_si", [0, -1e-3, 0], "axis y: the noise terms"),
                              ("quantization_si", float("nan"), "axis x: the noise terms"),
                              ("bias_gm_correlation_time_s", [1, 1, 0], "axis z: the noise terms"),
                              ("bias_gm_sigma_si", None, "not an inssim run description's error terms")):
        damaged = {**gyro, key: value} if value is not None else {k: v for k, v in gyro.items() if k != key}
        with pytest.raises(ValueError, match=f"^gyro: {words}"):
            NoiseTerms.checked_from_run({"gyro": damaged}, "gyro")
