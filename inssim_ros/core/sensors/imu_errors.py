"""IMU measurement errors (SPEC section 6; thesis sections 2.5, 3.2).

Per sensor axis, in the IMU frame b, on the increments of each interval ``(t_{k-1}, t_k]``:

- gyro:  ``dtheta~ = (I + S_g + N_g) dtheta + b_g dt + G_g dvel + n_g``
- accel: ``dvel~   = (I + S_a + N_a) dvel + b_a dt + n_a``

with ``S`` the diagonal scale-factor error (constant + random constant + first-order Gauss-Markov),
``N`` the cross-coupling (off-diagonal constants), ``G_g`` the g-sensitivity, ``b`` the bias (fixed +
random constant drawn once per run + random walk + first-order Gauss-Markov) and ``n`` white noise.
Then, when configured, saturation at the sensor's range and quantization of the increments (with
the remainder carried to the next sample, as an IMU that outputs accumulated counts does).

Discrete forms (SPEC section 6): Gauss-Markov ``x_k = exp(-dt/T) x_{k-1} + w_k``,
``var(w) = sigma^2 (1 - exp(-2 dt/T))``, started stationary; random walk ``var(w) = q dt``; white
rate noise of density ``N`` gives increment noise of std ``N sqrt(dt)``.

Every random term has its own generator (:class:`NoiseSource`), derived from the run's seed and a
fixed key: the same seed reproduces every term bit for bit, whatever the chunk size, and switching
one term on or off never changes the realization of another.

A datasheet bias instability ``B`` becomes a Gauss-Markov bias whose Allan-deviation peak (``0.6174 sigma`` at
``tau = 1.8926 T``, the curve's flat bias stretch) is ``B`` itself (``plateau``, the default) or, as IEEE Std
952 reads a datasheet's flat Allan floor, ``sqrt(2 ln 2 / pi) B = 0.6643 B`` (``allan_minimum``):
``sigma = r B / GM_ADEV_PEAK_RATIO`` with ``r`` = :data:`FLAT_ADEV_PER_BIAS_INSTABILITY` (``docs/design.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum, IntEnum
from typing import NamedTuple

import numpy as np

from inssim_ros.core._jit import jit

# Allan deviation of a first-order Gauss-Markov process (sigma, T):
# AVAR(tau) = sigma^2 (2x - 3 + 4 exp(-x) - exp(-2x)) / x^2, x = tau / T; its maximum:
GM_ADEV_PEAK_RATIO = 0.6173642831444414  # max ADEV / sigma
GM_ADEV_PEAK_TAU_RATIO = 1.892617863485724  # tau of the maximum / T
_GM_SERIES_BELOW = 0.05


def gauss_markov_allan_variance(tau_s: np.ndarray, sigma: float, correlation_time_s: float) -> np.ndarray:
    """Allan variance of a stationary first-order Gauss-Markov process at averaging times ``tau_s``."""
    x = np.asarray(tau_s, dtype=np.float64) / correlation_time_s
    small = x < _GM_SERIES_BELOW
    # The closed form cancels catastrophically for small x (relative error eps / x^2); its Taylor series
    # there, truncated after x^6 (next term 1.4e-3 x^7: below 1e-11 relative for x < 0.05).
    safe = np.where(small, 1.0, x)
    closed = (2.0 * safe - 3.0 + 4.0 * np.exp(-safe) - np.exp(-2.0 * safe)) / (safe * safe)
    series = x * (2.0 / 3.0 + x * (-0.5 + x * (7.0 / 30.0 + x * (-1.0 / 12.0 + x * (31.0 / 1260.0 - x / 160.0)))))
    return sigma * sigma * np.where(small, series, closed)


class BiasInstabilityConvention(Enum):
    """What a datasheet bias instability ``B`` is on the Allan-deviation curve."""

    PLATEAU = "plateau"  # the curve's flat bias stretch (the Gauss-Markov peak) is B
    ALLAN_MINIMUM = "allan_minimum"  # IEEE Std 952: the flat floor is sqrt(2 ln 2 / pi) B (flicker noise of B)


# IEEE Std 952-1997, annex C: bias-instability (flicker) noise of coefficient B has a flat Allan deviation
# sqrt(2 ln 2 / pi) B; a datasheet quoting the floor of its Allan curve divides by this.
IEEE952_FLOOR_RATIO = math.sqrt(2.0 * math.log(2.0) / math.pi)
# The Allan deviation of the flat bias stretch per unit of B, by convention.
FLAT_ADEV_PER_BIAS_INSTABILITY: dict[BiasInstabilityConvention, float] = {
    BiasInstabilityConvention.PLATEAU: 1.0,
    BiasInstabilityConvention.ALLAN_MINIMUM: IEEE952_FLOOR_RATIO,
}


def sigma_from_bias_instability(bias_instability, convention: BiasInstabilityConvention):
    """Gauss-Markov sigma whose Allan-deviation peak is the flat stretch that ``convention`` makes of a datasheet
    bias instability."""
    return bias_instability * FLAT_ADEV_PER_BIAS_INSTABILITY[convention] / GM_ADEV_PEAK_RATIO


def bias_instability_from_plateau(plateau_adev, convention: BiasInstabilityConvention):
    """The datasheet figure ``B`` an Allan deviation ``plateau_adev`` of the flat bias stretch stands for."""
    return plateau_adev / FLAT_ADEV_PER_BIAS_INSTABILITY[convention]


class Sensor(Enum):
    """The two sensor triads."""

    GYRO = "gyro"
    ACCEL = "accel"


class NoiseSource(IntEnum):
    """One independent random generator per term; the values are the seed-sequence keys (never reuse)."""

    GYRO_TURN_ON_BIAS = 1
    ACCEL_TURN_ON_BIAS = 2
    GYRO_TURN_ON_SCALE_FACTOR = 3
    ACCEL_TURN_ON_SCALE_FACTOR = 4
    GYRO_WHITE = 5
    ACCEL_WHITE = 6
    GYRO_BIAS_WALK = 7
    ACCEL_BIAS_WALK = 8
    GYRO_BIAS_GM = 9
    ACCEL_BIAS_GM = 10
    GYRO_SCALE_FACTOR_GM = 11
    ACCEL_SCALE_FACTOR_GM = 12
    GNSS_POSITION_WHITE = 20
    GNSS_VELOCITY_WHITE = 21
    GNSS_POSITION_GM = 22
    GNSS_VELOCITY_GM = 23
    GNSS_HEADING_WHITE = 24
    GNSS_PITCH_WHITE = 25
    GNSS_FIX_STATE_CHAIN = 26
    ODOMETER_WHITE = 30
    ODOMETER_SCALE_FACTOR = 31
    BAROMETER_WHITE = 40
    BAROMETER_DRIFT = 41
    BAROMETER_TURN_ON_BIAS = 42
    MAGNETOMETER_WHITE = 50


def noise_generator(seed: int, source: NoiseSource, *instance: int) -> np.random.Generator:
    """The generator of one noise source for a run's seed (``instance``: which of several, e.g. a GNSS fix state's;
    none for the first, so a source's first instance keeps the generator it always had)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(int(source), *instance))))


_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class GaussMarkov:
    """A first-order Gauss-Markov process per axis: stationary ``sigma`` (SI), ``correlation_time_s``."""

    sigma: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    correlation_time_s: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))

    @property
    def enabled(self) -> bool:
        """Whether any axis has a non-zero sigma."""
        return bool(np.any(self.sigma > 0.0))

    def step_terms(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(exp(-dt/T), sigma sqrt(1 - exp(-2 dt/T)))`` per axis (zero-sigma axes give (1, 0))."""
        phi = np.exp(-dt / self.correlation_time_s)
        return phi, self.sigma * np.sqrt(-np.expm1(-2.0 * dt / self.correlation_time_s))


@dataclass(frozen=True)
class Vibration:
    """A sensor-frame sinusoid ``amplitude sin(2 pi f t + phase)`` on one axis (rate or specific force, SI)."""

    axis: int
    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0


class VibrationMode(Enum):
    """``sensor``: added to the IMU output only (thesis); ``kinematic``: part of the motion, in the truth."""

    SENSOR = "sensor"
    KINEMATIC = "kinematic"


@dataclass(frozen=True)
class SensorErrorModel:
    """The error terms of one triad in SI units (rad/s or m/s^2 based); all zero is an ideal sensor.

    ``white_noise_density``: rad/s/sqrt(Hz) or m/s^2/sqrt(Hz); ``bias_random_walk``: per sqrt(s);
    scale factors and cross-coupling are fractions; ``g_sensitivity`` (gyro): rad/s per m/s^2;
    ``quantization``: rad or m/s per count (0: off); ``range``: rad/s or m/s^2 (inf: off).
    """

    bias: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    bias_turn_on_sigma: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    bias_random_walk: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    bias_gm: GaussMarkov = field(default_factory=GaussMarkov)
    white_noise_density: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    scale_factor: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    scale_factor_turn_on_sigma: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    scale_factor_gm: GaussMarkov = field(default_factory=GaussMarkov)
    cross_coupling: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    g_sensitivity: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    quantization: float = 0.0
    range: float = math.inf
    vibration: tuple[Vibration, ...] = ()
    bias_instability: np.ndarray = field(default_factory=lambda: _ZERO3.copy())  # as configured (0: sigma given)


@dataclass(frozen=True)
class ImuErrorModel:
    """Both triads, the mounting of the IMU in the vehicle and where the vibration goes.

    ``mounting_rad``: ZYX Euler angles (roll, pitch, yaw) of the IMU frame b in the vehicle frame v,
    ``C_b^v = Rz(yaw) Ry(pitch) Rx(roll)``.
    """

    grade: str = "ideal"
    gyro: SensorErrorModel = field(default_factory=SensorErrorModel)
    accel: SensorErrorModel = field(default_factory=SensorErrorModel)
    mounting_rad: np.ndarray = field(default_factory=lambda: _ZERO3.copy())
    vibration_mode: VibrationMode = VibrationMode.SENSOR
    bias_instability_convention: BiasInstabilityConvention = BiasInstabilityConvention.PLATEAU

    def sensor(self, sensor: Sensor) -> SensorErrorModel:
        """The model of one triad."""
        return self.gyro if sensor is Sensor.GYRO else self.accel

    def with_sensor(self, sensor: Sensor, model: SensorErrorModel) -> ImuErrorModel:
        """A copy with one triad replaced."""
        return replace(self, **{sensor.value: model})


class TriadCoefficients(NamedTuple):
    """One triad's error model as the measurement kernel reads it, per step of ``dt`` (SPEC section 5)."""

    dt_s: float
    bias: np.ndarray  # (3,) fixed + turn-on bias (rad/s or m/s^2)
    walk_std: np.ndarray  # (3,) bias random-walk step sigma
    bias_gm_phi: np.ndarray  # (3,) Gauss-Markov bias: transition
    bias_gm_drive: np.ndarray  # (3,) and driving-noise sigma per step
    white_std: np.ndarray  # (3,) white-noise sigma of one increment
    scale_factor: np.ndarray  # (3,) fixed + turn-on scale factor
    scale_gm_phi: np.ndarray  # (3,) Gauss-Markov scale factor: transition
    scale_gm_drive: np.ndarray  # (3,) and driving-noise sigma per step
    cross_coupling: np.ndarray  # (3, 3) off-diagonal cross-coupling
    g_sensitivity: np.ndarray  # (3, 3) gyro g-sensitivity (zero for the accelerometer)
    quantum: float  # quantization step of an increment (0: none)
    limit: float  # largest increment the range allows


class TriadDraws(NamedTuple):
    """Standard normal draws ``(n, 3)`` of one block, one array per noise source."""

    white: np.ndarray
    walk: np.ndarray
    bias_gm: np.ndarray
    scale_gm: np.ndarray


# The triad's running state, (12,): its four parts' offsets.
_WALK, _BIAS_GM, _SCALE_GM, _REMAINDER = 0, 3, 6, 9
TRIAD_STATE_SIZE = 12


@jit
def _apply_sensor(model, true_inc, other_inc, draws, state, measured, bias_out, sf_out):
    """The measurement model (:class:`TriadCoefficients` ``model``) over one block of true increments, with the
    block's :class:`TriadDraws`; ``state`` = [walk(3), bias GM(3), scale GM(3), quantization remainder(3)]."""
    quantum, limit = model.quantum, model.limit
    for k in range(true_inc.shape[0]):
        for i in range(3):
            state[_WALK + i] += model.walk_std[i] * draws.walk[k, i]
            state[_BIAS_GM + i] = (model.bias_gm_phi[i] * state[_BIAS_GM + i]
                                   + model.bias_gm_drive[i] * draws.bias_gm[k, i])
            state[_SCALE_GM + i] = (model.scale_gm_phi[i] * state[_SCALE_GM + i]
                                    + model.scale_gm_drive[i] * draws.scale_gm[k, i])
            bias = model.bias[i] + state[_WALK + i] + state[_BIAS_GM + i]
            scale_factor = model.scale_factor[i] + state[_SCALE_GM + i]
            x = true_inc[k, i]
            y = x + scale_factor * x + bias * model.dt_s + model.white_std[i] * draws.white[k, i]
            for j in range(3):
                y += model.cross_coupling[i, j] * true_inc[k, j] + model.g_sensitivity[i, j] * other_inc[k, j]
            if y > limit:
                y = limit
            elif y < -limit:
                y = -limit
            if quantum > 0.0:
                total = y + state[_REMAINDER + i]
                y = quantum * math.floor(total / quantum + 0.5)
                state[_REMAINDER + i] = total - y
            measured[k, i] = y
            bias_out[k, i] = bias
            sf_out[k, i] = scale_factor


def vibration_increments(vibrations: tuple[Vibration, ...], epochs: np.ndarray, rate_hz: float) -> np.ndarray:
    """Exact integrals ``(n, 3)`` of the sinusoids over the intervals ending at ``epochs``."""
    out = np.zeros((epochs.shape[0], 3))
    end = epochs / rate_hz
    start = (epochs - 1) / rate_hz
    for vibration in vibrations:
        omega = 2.0 * math.pi * vibration.frequency_hz
        # integral of A sin(w t + p) over (t0, t1] = (A / w) (cos(w t0 + p) - cos(w t1 + p))
        out[:, vibration.axis] += vibration.amplitude / omega * (np.cos(omega * start + vibration.phase_rad)
                                                                 - np.cos(omega * end + vibration.phase_rad))
    return out


@dataclass(frozen=True)
class SensorOutput:
    """One block of one triad: measured increments and the realized error states ``(n, 3)``."""

    measured: np.ndarray
    bias: np.ndarray
    scale_factor: np.ndarray


class SensorErrorGenerator:
    """Applies one triad's :class:`SensorErrorModel` to consecutive blocks of true increments."""

    def __init__(self, model: SensorErrorModel, sensor: Sensor, *, seed: int, rate_hz: float) -> None:
        self.model = model
        self.rate_hz = rate_hz
        self.dt = 1.0 / rate_hz
        sources = {Sensor.GYRO: (NoiseSource.GYRO_TURN_ON_BIAS, NoiseSource.GYRO_TURN_ON_SCALE_FACTOR,
                                 NoiseSource.GYRO_WHITE, NoiseSource.GYRO_BIAS_WALK, NoiseSource.GYRO_BIAS_GM,
                                 NoiseSource.GYRO_SCALE_FACTOR_GM),
                   Sensor.ACCEL: (NoiseSource.ACCEL_TURN_ON_BIAS, NoiseSource.ACCEL_TURN_ON_SCALE_FACTOR,
                                  NoiseSource.ACCEL_WHITE, NoiseSource.ACCEL_BIAS_WALK, NoiseSource.ACCEL_BIAS_GM,
                                  NoiseSource.ACCEL_SCALE_FACTOR_GM)}[sensor]
        turn_on_bias, turn_on_scale, white, walk, bias_gm, scale_gm = (noise_generator(seed, s) for s in sources)
        # Random constants, drawn once per run.
        self.turn_on_bias = model.bias_turn_on_sigma * turn_on_bias.standard_normal(3)
        self.turn_on_scale_factor = model.scale_factor_turn_on_sigma * turn_on_scale.standard_normal(3)
        coupling = np.array(model.cross_coupling, dtype=np.float64)
        np.fill_diagonal(coupling, 0.0)
        gm_phi, gm_drive = model.bias_gm.step_terms(self.dt)
        sf_phi, sf_drive = model.scale_factor_gm.step_terms(self.dt)
        self._coefficients = TriadCoefficients(
            dt_s=self.dt, bias=model.bias + self.turn_on_bias, walk_std=model.bias_random_walk * math.sqrt(self.dt),
            bias_gm_phi=gm_phi, bias_gm_drive=gm_drive, white_std=model.white_noise_density * math.sqrt(self.dt),
            scale_factor=model.scale_factor + self.turn_on_scale_factor, scale_gm_phi=sf_phi, scale_gm_drive=sf_drive,
            cross_coupling=coupling, g_sensitivity=np.ascontiguousarray(model.g_sensitivity, dtype=np.float64),
            quantum=float(model.quantization), limit=float(model.range * self.dt))
        self._state = np.zeros(TRIAD_STATE_SIZE)
        # Gauss-Markov terms start stationary (their first draws).
        self._state[_BIAS_GM:_BIAS_GM + 3] = model.bias_gm.sigma * bias_gm.standard_normal(3)
        self._state[_SCALE_GM:_SCALE_GM + 3] = model.scale_factor_gm.sigma * scale_gm.standard_normal(3)
        # Each TriadDraws field's generator, and whether it is drawn at all (a zero term's draws are zeros).
        self._sources: dict[str, tuple[np.random.Generator, bool]] = {
            "white": (white, bool(np.any(self._coefficients.white_std > 0))),
            "walk": (walk, bool(np.any(self._coefficients.walk_std > 0))),
            "bias_gm": (bias_gm, model.bias_gm.enabled), "scale_gm": (scale_gm, model.scale_factor_gm.enabled)}

    def apply(self, epochs: np.ndarray, true_inc: np.ndarray, other_inc: np.ndarray) -> SensorOutput:
        """Measured increments for the intervals ending at ``epochs`` (consecutive, continuing the last block)."""
        n = epochs.shape[0]
        draws = TriadDraws(**{name: generator.standard_normal((n, 3)) if enabled else np.zeros((n, 3))
                              for name, (generator, enabled) in self._sources.items()})
        sensed = true_inc
        if self.model.vibration:
            sensed = true_inc + vibration_increments(self.model.vibration, epochs, self.rate_hz)
        measured, bias, scale_factor = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        _apply_sensor(self._coefficients, np.ascontiguousarray(sensed), np.ascontiguousarray(other_inc),
                      draws, self._state, measured, bias, scale_factor)
        return SensorOutput(measured=measured, bias=bias, scale_factor=scale_factor)
