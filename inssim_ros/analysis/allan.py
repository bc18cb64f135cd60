"""Overlapping Allan variance of IMU increments, its confidence intervals and the noise-term models.

Increments ``d_k`` (rad or m/s per interval ``tau0``) are summed into "phase" ``x_j = sum_{k<=j} d_k``
(``x_0 = 0``, mean rate removed first, which changes nothing but rounding); then

    AVAR(m tau0) = sum_j (x_{j+2m} - 2 x_{j+m} + x_j)^2 / (2 (m tau0)^2 (N - 2m)),   N = len(x) - 1

(IEEE Std 952 / NIST SP 1065 eq. 14). Confidence intervals use the equivalent degrees of freedom of
NIST SP 1065 table 5 for the noise type that dominates at that tau and the chi-squared distribution.

Models of the configured terms (units: SI rate and time), summed:

- white rate noise of density ``N``: ``N^2 / tau``;
- bias random walk ``K``: ``K^2 tau / 3``;
- first-order Gauss-Markov ``(sigma, T)``: :func:`~inssim_ros.core.sensors.imu_errors.gauss_markov_allan_variance`;
- quantization ``Q`` (increment count): ``3 Q^2 / tau^2``.

The bias instability is read where the Gauss-Markov term's Allan deviation peaks (``tau = 1.8926 T``), the
curve's flat bias stretch, with the other configured terms' share there removed, and given by the run's
convention (:class:`~inssim_ros.core.sensors.imu_errors.BiasInstabilityConvention`): :func:`bias_instability_estimate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from inssim_ros.core.sensors.imu_errors import (
    GM_ADEV_PEAK_RATIO,
    GM_ADEV_PEAK_TAU_RATIO,
    BiasInstabilityConvention,
    bias_instability_from_plateau,
    gauss_markov_allan_variance,
)


class NoiseType(Enum):
    """Power-law noise types by the exponent alpha of the rate PSD (NIST SP 1065)."""

    WHITE_PHASE = 2  # quantization of the increments
    WHITE_RATE = 0  # angle / velocity random walk
    FLICKER_RATE = -1  # bias instability
    RANDOM_WALK_RATE = -2  # rate random walk; also the rising side of a Gauss-Markov bias


def averaging_factors(increment_count: int, *, per_octave: int = 2, max_fraction: float = 0.25) -> np.ndarray:
    """Averaging factors ``m`` spaced ``per_octave`` per factor of two, up to ``max_fraction`` of the data."""
    limit = max(1, int(increment_count * max_fraction))
    steps = math.floor(math.log2(limit) * per_octave) + 1
    return np.unique(np.floor(2.0 ** (np.arange(steps) / per_octave)).astype(np.int64))


@dataclass(frozen=True)
class AllanResult:
    """Overlapping Allan variance ``(len(tau_s), k)`` of ``k`` channels; ``phase_count`` = N + 1."""

    tau_s: np.ndarray
    factors: np.ndarray
    avar: np.ndarray
    phase_count: int

    @property
    def adev(self) -> np.ndarray:
        """Allan deviation."""
        return np.sqrt(self.avar)


def overlapping_allan_variance(increments: np.ndarray, interval_s: float,
                               factors: np.ndarray | None = None) -> AllanResult:
    """Overlapping Allan variance of increments ``(n,)`` or ``(n, k)`` sampled every ``interval_s``."""
    data = np.asarray(increments, dtype=np.float64)
    flat = data.ndim == 1
    data = data[:, None] if flat else data
    n = data.shape[0]
    factors = averaging_factors(n) if factors is None else np.asarray(factors, dtype=np.int64)
    if np.any(factors < 1) or np.any(2 * factors > n):
        raise ValueError(f"averaging factors must be within [1, {n // 2}] for {n} increments")
    phase = np.zeros((n + 1, data.shape[1]))
    np.cumsum(data - data.mean(axis=0), axis=0, out=phase[1:])
    avar = np.empty((factors.shape[0], data.shape[1]))
    for row, m in enumerate(factors):
        second_difference = phase[2 * m:] - 2.0 * phase[m:n + 1 - m] + phase[:n + 1 - 2 * m]
        tau = m * interval_s
        avar[row] = np.sum(second_difference**2, axis=0) / (2.0 * tau * tau * (n - 2 * m + 1))
    return AllanResult(tau_s=factors * interval_s, factors=factors, avar=avar[:, 0:1] if flat else avar,
                       phase_count=n + 1)


ROUNDING_ADEV_RATIO = 1e-9  # an Allan deviation below this fraction of the mean rate is the data's rounding


def noise_free_channels(result: AllanResult, mean_rate: np.ndarray) -> np.ndarray:
    """``(k,)``: whether each channel holds no noise, its Allan deviation 0 at some tau or, at every tau, within
    :data:`ROUNDING_ADEV_RATIO` of its mean rate ``(k,)`` (double rounding: true increments, ``imu_true.csv``).
    Such a channel has no terms to fit (the fit weighs by 1 / AVAR)."""
    rounding = ROUNDING_ADEV_RATIO * np.abs(np.asarray(mean_rate, dtype=np.float64))
    return np.any(result.avar <= 0.0, axis=0) | np.all(result.adev <= rounding[None, :], axis=0)


def equivalent_dof(phase_count: int, factor: int, noise: NoiseType) -> float:
    """Equivalent degrees of freedom of an overlapping AVAR estimate (NIST SP 1065, table 5)."""
    n, m = float(phase_count), float(factor)
    if noise is NoiseType.WHITE_PHASE:
        return (n + 1.0) * (n - 2.0 * m) / (2.0 * (n - m))
    if noise is NoiseType.WHITE_RATE:
        return (3.0 * (n - 1.0) / (2.0 * m) - 2.0 * (n - 2.0) / n) * 4.0 * m * m / (4.0 * m * m + 5.0)
    if noise is NoiseType.FLICKER_RATE:
        return 2.0 * (n - 2.0) / (2.3 * n - 4.9) if m == 1 else 5.0 * n * n / (4.0 * m * (n + 3.0 * m))
    return (n - 2.0) / (m * (n - 3.0) ** 2) * ((n - 1.0) ** 2 - 3.0 * m * (n - 1.0) + 4.0 * m * m)


def chi2_quantile(probability: float, dof: float) -> float:
    """Quantile of the chi-squared distribution with ``dof`` (real) degrees of freedom: bisection on the
    regularized incomplete gamma function (to ~1e-12 relative; no scipy needed)."""
    if not 0.0 < probability < 1.0:
        raise ValueError(f"probability must be in (0, 1), got {probability}")
    low, high = 0.0, dof + 20.0 * math.sqrt(2.0 * dof) + 50.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        if _regularized_lower_gamma(0.5 * dof, 0.5 * mid) < probability:
            low = mid
        else:
            high = mid
        if high - low <= 1e-13 * high:
            break
    return 0.5 * (low + high)


def _regularized_lower_gamma(a: float, x: float) -> float:
    """P(a, x): its series below x = a + 1, one minus the continued fraction of Q(a, x) above
    (Numerical Recipes 6.2)."""
    if x <= 0.0:
        return 0.0
    log_prefactor = a * math.log(x) - x - math.lgamma(a)
    if x < a + 1.0:
        term = total = 1.0 / a
        n = a
        while abs(term) > 1e-17 * abs(total):
            n += 1.0
            term *= x / n
            total += term
        return total * math.exp(log_prefactor)
    tiny = 1e-300
    b = x + 1.0 - a
    c, d = 1.0 / tiny, 1.0 / b
    h = d
    i = 1
    while True:
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = tiny if abs(d) < tiny else d
        c = b + an / c
        c = tiny if abs(c) < tiny else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-16:
            break
        i += 1
    return 1.0 - math.exp(log_prefactor) * h


def confidence_interval(avar: float, dof: float, *, confidence: float = 0.683) -> tuple[float, float]:
    """Interval of the true AVAR given an estimate with ``dof`` degrees of freedom."""
    tail = 0.5 * (1.0 - confidence)
    return avar * dof / chi2_quantile(1.0 - tail, dof), avar * dof / chi2_quantile(tail, dof)


@dataclass(frozen=True)
class NoiseTerms:
    """The terms of one sensor axis that shape a static Allan curve (SI rate units)."""

    white_density: float = 0.0
    random_walk: float = 0.0
    gm_sigma: float = 0.0
    gm_correlation_time_s: float = math.inf
    quantization: float = 0.0

    @classmethod
    def from_run(cls, run: dict, triad: str, axis: int) -> NoiseTerms:
        """The terms of one axis as ``run.yaml`` records them (``triad``: gyro or accel; SI)."""
        terms = run[triad]
        return cls(white_density=terms["white_noise_density_si"][axis], random_walk=terms["bias_random_walk_si"][axis],
                   gm_sigma=terms["bias_gm_sigma_si"][axis],
                   gm_correlation_time_s=float(terms["bias_gm_correlation_time_s"][axis]),
                   quantization=terms["quantization_si"])

    @classmethod
    def checked_from_run(cls, run: dict, triad: str) -> list[NoiseTerms]:
        """The three axes' terms of ``run`` (:meth:`from_run`), each a finite number >= 0 and the correlation time
        > 0 (inf: no Gauss-Markov term); ValueError saying which otherwise (a run description that is not what
        inssim_export writes)."""
        out = []
        for axis in range(3):
            try:
                terms = cls.from_run(run, triad, axis)
            except (KeyError, TypeError, IndexError, ValueError) as exc:
                raise ValueError(f"{triad}: not an inssim run description's error terms ({exc!r})") from None
            values = (terms.white_density, terms.random_walk, terms.gm_sigma, terms.quantization)
            if not (all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0.0
                        for v in values) and terms.gm_correlation_time_s > 0.0):
                raise ValueError(f"{triad}: axis {'xyz'[axis]}: the noise terms must be finite numbers >= 0 and the "
                                 f"correlation time > 0, got {terms}")
            out.append(terms)
        return out

    def allan_variance(self, tau_s: np.ndarray) -> np.ndarray:
        """The model AVAR at ``tau_s``."""
        tau = np.asarray(tau_s, dtype=np.float64)
        avar = self.white_density**2 / tau + self.random_walk**2 * tau / 3.0 + 3.0 * self.quantization**2 / tau**2
        if self.gm_sigma > 0.0 and math.isfinite(self.gm_correlation_time_s):
            avar = avar + gauss_markov_allan_variance(tau, self.gm_sigma, self.gm_correlation_time_s)
        return avar

    def dominant_noise(self, tau_s: float) -> NoiseType:
        """The noise type contributing most at ``tau_s`` (for the degrees of freedom); a Gauss-Markov term
        counts as random-walk rate noise, the type with the fewest degrees of freedom (conservative)."""
        parts = {
            NoiseType.WHITE_RATE: self.white_density**2 / tau_s,
            NoiseType.RANDOM_WALK_RATE: self.random_walk**2 * tau_s / 3.0 + (
                float(gauss_markov_allan_variance(np.array([tau_s]), self.gm_sigma, self.gm_correlation_time_s)[0])
                if self.gm_sigma > 0.0 and math.isfinite(self.gm_correlation_time_s) else 0.0),
            NoiseType.WHITE_PHASE: 3.0 * self.quantization**2 / tau_s**2,
        }
        return max(parts, key=parts.get)


@dataclass(frozen=True)
class BiasInstabilityEstimate:
    """A datasheet bias instability read from a measured curve: the value by ``convention``, its interval at
    ``confidence``, and the averaging time it was read at (SI rate units)."""

    value: float
    low: float
    high: float
    tau_s: float
    convention: BiasInstabilityConvention
    confidence: float


def bias_instability_estimate(result: AllanResult, column: int, terms: NoiseTerms,
                              convention: BiasInstabilityConvention, *,
                              confidence: float = 0.95) -> BiasInstabilityEstimate | None:
    """``B`` of one channel from its measured AVAR at the computed tau nearest the Gauss-Markov peak
    ``1.8926 T`` (None without a Gauss-Markov term, or when the data do not reach half that tau).

    ``AVAR_meas(tau) - AVAR_others(tau)`` estimates the Gauss-Markov part there without bias, and divided by that
    part's shape ``AVAR_GM(tau) / AVAR_GM(peak)`` its peak, ``(0.6174 sigma)^2``: the flat stretch's ADEV squared,
    ``(r B)^2`` by the convention. The interval is the chi-squared interval of the measured AVAR (NIST SP 1065,
    random-walk degrees of freedom: the fewest, so the widest) carried through the same steps.
    """
    time_s = terms.gm_correlation_time_s
    if not (terms.gm_sigma > 0.0 and math.isfinite(time_s)):
        return None
    peak_tau = GM_ADEV_PEAK_TAU_RATIO * time_s
    if result.tau_s[-1] < 0.5 * peak_tau:
        return None
    row = int(np.argmin(np.abs(np.log(result.tau_s / peak_tau))))
    tau = float(result.tau_s[row])
    gm_share = float(gauss_markov_allan_variance(np.array([tau]), 1.0, time_s)[0]) / GM_ADEV_PEAK_RATIO**2
    others = float(terms.allan_variance(np.array([tau]))[0]) - float(
        gauss_markov_allan_variance(np.array([tau]), terms.gm_sigma, time_s)[0])
    avar = float(result.avar[row, column])
    dof = equivalent_dof(result.phase_count, int(result.factors[row]), NoiseType.RANDOM_WALK_RATE)
    low, high = confidence_interval(avar, dof, confidence=confidence)

    def figure(value: float) -> float:
        return float(bias_instability_from_plateau(math.sqrt(max(value - others, 0.0) / gm_share), convention))

    return BiasInstabilityEstimate(value=figure(avar), low=figure(low), high=figure(high), tau_s=tau,
                                   convention=convention, confidence=confidence)


@dataclass(frozen=True)
class FittedTerms:
    """Classic Allan fit (IEEE Std 952): quantization, white noise, flat floor, random walk (SI)."""

    quantization: float
    white_density: float
    bias_instability: float  # the floor's Allan deviation (the datasheet figure)
    random_walk: float


def fit_power_law_terms(tau_s: np.ndarray, avar: np.ndarray, weights: np.ndarray | None = None) -> FittedTerms:
    """Non-negative weighted least squares of ``AVAR = 3Q^2/tau^2 + N^2/tau + B^2 + K^2 tau/3`` (relative
    residuals; terms that come out negative are dropped and the rest refitted)."""
    tau = np.asarray(tau_s, dtype=np.float64)
    target = np.asarray(avar, dtype=np.float64)
    basis = np.column_stack([3.0 / tau**2, 1.0 / tau, np.ones_like(tau), tau / 3.0])
    w = (np.ones_like(tau) if weights is None else np.asarray(weights)) / target
    active = np.ones(4, dtype=bool)
    coefficients = np.zeros(4)
    while active.any():
        solution, *_ = np.linalg.lstsq(basis[:, active] * w[:, None], target * w, rcond=None)
        if np.all(solution >= 0.0):
            coefficients[active] = solution
            break
        indices = np.flatnonzero(active)
        active[indices[np.argmin(solution)]] = False
    q2, n2, b2, k2 = coefficients
    return FittedTerms(quantization=math.sqrt(q2), white_density=math.sqrt(n2), bias_instability=math.sqrt(b2),
                       random_walk=math.sqrt(k2))


def gauss_markov_from_two_taus(tau_short_s: float, avar_short: float, tau_long_s: float,
                               avar_long: float) -> tuple[float, float]:
    """``(sigma, T)`` of a pure Gauss-Markov process from its AVAR at two averaging times.

    The ratio ``AVAR(tau_long) / AVAR(tau_short)`` depends on ``T`` alone and is monotonic in it, so ``T``
    follows by bisection (log scale), then ``sigma`` from the short-tau value. Monotonic in both inputs:
    bounds on the two AVARs give bounds on ``T``.
    """
    ratio = avar_long / avar_short

    def model_ratio(time_s: float) -> float:
        values = gauss_markov_allan_variance(np.array([tau_short_s, tau_long_s]), 1.0, time_s)
        return float(values[1] / values[0])

    low, high = math.log(tau_short_s * 1e-4), math.log(tau_long_s * 1e4)
    for _ in range(200):
        mid = 0.5 * (low + high)
        if model_ratio(math.exp(mid)) > ratio:  # the ratio grows with T (the long tau moves up the slope)
            high = mid
        else:
            low = mid
    time_s = math.exp(0.5 * (low + high))
    sigma = math.sqrt(avar_short / float(gauss_markov_allan_variance(np.array([tau_short_s]), 1.0, time_s)[0]))
    return sigma, time_s
