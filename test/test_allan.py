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
