"""Barometer: ISA pressure against the standard's tables and its closed form, its inverse, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import scenario
from scipy.stats import chi2

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.sensors.barometer import ISA_EARTH_RADIUS_M, isa_height_m, isa_pressure_pa

CLIMB = [{"uniform": {"duration_s": 5}}, {"pitch_change": {"duration_s": 5, "angle_deg": 10}},
         {"uniform": {"duration_s": 40}}]


def geometric(geopotential_m: float) -> float:
    """The geometric height of a geopotential height (the tables are given in geopotential metres)."""
    return ISA_EARTH_RADIUS_M * geopotential_m / (ISA_EARTH_RADIUS_M - geopotential_m)


@pytest.mark.parametrize(("geopotential_m", "pressure_pa"), [
    (0.0, 101_325.0), (1000.0, 89_874.57), (5000.0, 54_019.9), (11_000.0, 22_632.06), (20_000.0, 5_474.889),
    (32_000.0, 868.0187), (-500.0, 107_477.5),
])
def test_pressure_is_the_standard_atmosphere_table(geopotential_m, pressure_pa):
    """ISA pressures at layer bases and inside layers (ICAO Doc 7488 / US Standard Atmosphere 1976 tables, 7
    figures) to their last figure."""
    assert isa_pressure_pa(np.array([geometric(geopotential_m)]))[0] == pytest.approx(pressure_pa, rel=2e-6)


def test_pressure_altitude_inverts_the_pressure():
    """isa_height_m(isa_pressure_pa(h)) = h to 1e-9 m from -1 km to 45 km."""
    heights = np.linspace(-1000.0, 45_000.0, 4001)
    assert np.max(np.abs(isa_height_m(isa_pressure_pa(heights)) - heights)) < 1e-9


def test_noise_free_pressure_is_the_troposphere_formula_at_the_truth_height():
    """A climb, geoid height 12 m, no errors: p = 101325 (1 - 0.0065 H / 288.15)^5.25588 at H, the geopotential
    height of (truth h - 12 m), to 1e-9 relative; the file's height is h - 12 m to 1e-6 m."""
    stream = SampleStream(scenario(CLIMB, speed_mps=20.0, barometer={"rate_hz": 20, "geoid_height_m": 12.0}))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    baro = chunk.barometer
    height = chunk.truth.nav.height_m[baro.epoch - 1] - 12.0
    geopotential = ISA_EARTH_RADIUS_M * height / (ISA_EARTH_RADIUS_M + height)
    exponent = 9.80665 * 0.0289644 / (8.31432 * 0.0065)
    expected = 101_325.0 * (1 - 0.0065 * geopotential / 288.15) ** exponent
    assert len(baro) == 50 * 20 and np.ptp(height) > 50.0
    assert np.max(np.abs(baro.pressure_pa / expected - 1.0)) < 1e-9
    assert np.max(np.abs(baro.height_m - height)) < 1e-6


def test_bias_and_noise_have_the_configured_size():
    """Bias 30 Pa and 2 Pa white noise at 50 Hz for 400 s: the mean error is 30 Pa within 4 standard errors and
    the squared residuals over sigma^2 within chi-squared(n) at p = 1e-4."""
    stream = SampleStream(scenario([{"uniform": {"duration_s": 400}}], rate_hz=100.0,
                                   barometer={"rate_hz": 50, "bias_pa": 30.0, "noise_pa": 2.0}))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    error = chunk.barometer.pressure_pa - chunk.barometer.true_pressure_pa
    n = len(error)
    assert abs(np.mean(error) - 30.0) < 4 * 2.0 / math.sqrt(n)
    statistic = np.sum((error - 30.0) ** 2) / 4.0
    assert chi2.ppf(0.5e-4, n) <= statistic <= chi2.ppf(1 - 0.5e-4, n)


def test_drift_is_a_gauss_markov_process():
    """Drift sigma 10 Pa, T 20 s at 10 Hz for 20,000 s: lag-1 correlation exp(-0.1 / 20) and variance 100 Pa^2
    within 4 of their AR(1) standard errors."""
    stream = SampleStream(scenario([{"uniform": {"duration_s": 20_000}}], rate_hz=10.0,
                                   barometer={"rate_hz": 10, "drift": {"sigma_pa": 10.0, "correlation_time_s": 20.0}}))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    x = chunk.barometer.pressure_pa - chunk.barometer.true_pressure_pa
    n, phi = len(x), math.exp(-0.1 / 20.0)
    assert abs(np.sum(x[1:] * x[:-1]) / np.sum(x * x) - phi) <= 4 * math.sqrt((1 - phi**2) / n)
    assert abs(np.mean(x * x) / 100.0 - 1.0) <= 4 * math.sqrt(2 * (1 + phi**2) / ((1 - phi**2) * n))


@pytest.mark.parametrize(("barometer", "field", "message"), [
    ({"rate_hz": 0}, "barometer.rate_hz", "> 0"),
    ({"noise_hpa": 1}, "barometer.noise_hpa", "unknown key"),
    ({"drift": {"sigma_pa": 1}}, "barometer.drift.correlation_time_s", "missing"),
])
def test_bad_barometer_blocks_name_the_field(barometer, field, message):
    """A bad barometer block is refused, naming the key and what was expected."""
    with pytest.raises(ScenarioError) as error:
        scenario(CLIMB, barometer=barometer)
    assert error.value.field == field and message in error.value.message
