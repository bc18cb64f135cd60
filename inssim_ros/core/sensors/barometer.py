"""Barometer: static pressure of the International Standard Atmosphere at the truth height, with errors.

ISA (ISO 2533:1975, ICAO Doc 7488) by layers of constant lapse rate ``L`` in geopotential height
``H = r0 z / (r0 + z)`` (``r0`` = 6 356 766 m): ``p = p_b (T_b / (T_b + L (H - H_b)))^(g0 M / (R L))`` or, where
``L = 0``, ``p = p_b exp(-g0 M (H - H_b) / (R T_b))``. The height above mean sea level is the truth's
ellipsoidal height minus ``geoid_height_m`` (the geoid's height above the ellipsoid at the site, configured).
Errors: a fixed bias, a turn-on draw, a first-order Gauss-Markov drift (weather, temperature) and white noise,
all in Pa. The file also gives the pressure altitude of the measured pressure (ISA inverted): what a filter fuses.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.sensors.imu_errors import GaussMarkov, NoiseSource, noise_generator
from inssim_ros.core.sensors.sampling import GaussMarkovSequence, epoch_step, sample_rows

ISA_G0_MPS2 = 9.80665
ISA_MOLAR_MASS_KG_MOL = 0.0289644
ISA_GAS_CONSTANT_J_MOL_K = 8.31432
ISA_EARTH_RADIUS_M = 6_356_766.0
ISA_SEA_LEVEL_PA = 101_325.0
ISA_SEA_LEVEL_K = 288.15
ISA_EXPONENT = ISA_G0_MPS2 * ISA_MOLAR_MASS_KG_MOL / ISA_GAS_CONSTANT_J_MOL_K  # g0 M / R (K/m)
# (base geopotential height m, lapse rate K/m): troposphere, tropopause, stratosphere 1 and 2.
ISA_LAYERS = ((0.0, -0.0065), (11_000.0, 0.0), (20_000.0, 0.001), (32_000.0, 0.0028))
ISA_TOP_M = 47_000.0  # the model's upper end (geopotential)
ISA_BOTTOM_M = -2_000.0  # below sea level, the troposphere's law extended (as the standard tables do)


@functools.cache
def _layer_bases() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Base height, lapse rate, base temperature and base pressure of every layer."""
    heights, lapses = np.array([h for h, _ in ISA_LAYERS]), np.array([lapse for _, lapse in ISA_LAYERS])
    temperatures, pressures = [ISA_SEA_LEVEL_K], [ISA_SEA_LEVEL_PA]
    for index in range(1, len(ISA_LAYERS)):
        thickness = heights[index] - heights[index - 1]
        temperatures.append(temperatures[-1] + lapses[index - 1] * thickness)
        pressures.append(_layer_pressure(pressures[-1], temperatures[-2], lapses[index - 1], thickness))
    return heights, lapses, np.array(temperatures), np.array(pressures)


def _layer_pressure(base_pa, base_k, lapse, above_m):
    """The pressure ``above_m`` over a layer's base (its pressure, temperature and lapse rate)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        powered = base_pa * (base_k / (base_k + lapse * above_m)) ** (ISA_EXPONENT / np.where(lapse == 0.0, 1.0, lapse))
    return np.where(lapse == 0.0, base_pa * np.exp(-ISA_EXPONENT * above_m / base_k), powered)


def geopotential_height_m(height_msl_m: np.ndarray) -> np.ndarray:
    """``H = r0 z / (r0 + z)``."""
    return ISA_EARTH_RADIUS_M * height_msl_m / (ISA_EARTH_RADIUS_M + height_msl_m)


def isa_pressure_pa(height_msl_m: np.ndarray) -> np.ndarray:
    """ISA static pressure (Pa) at heights above mean sea level (m), within [ISA_BOTTOM_M, ISA_TOP_M]."""
    bases, lapses, temperatures, pressures = _layer_bases()
    geopotential = geopotential_height_m(np.asarray(height_msl_m, dtype=np.float64))
    layer = np.clip(np.searchsorted(bases, geopotential, side="right") - 1, 0, len(bases) - 1)
    return _layer_pressure(pressures[layer], temperatures[layer], lapses[layer], geopotential - bases[layer])


def isa_height_m(pressure_pa: np.ndarray) -> np.ndarray:
    """The height above mean sea level (m) at which the ISA pressure is ``pressure_pa`` (the pressure altitude)."""
    bases, lapses, temperatures, pressures = _layer_bases()
    pressure = np.asarray(pressure_pa, dtype=np.float64)
    layer = np.clip(len(bases) - 1 - np.searchsorted(pressures[::-1], pressure, side="left"), 0, len(bases) - 1)
    base_p, base_t, lapse = pressures[layer], temperatures[layer], lapses[layer]
    with np.errstate(divide="ignore", invalid="ignore"):
        graded = base_t / np.where(lapse == 0.0, 1.0, lapse) * ((pressure / base_p) ** (-lapse / ISA_EXPONENT) - 1.0)
    above = np.where(lapse == 0.0, -base_t / ISA_EXPONENT * np.log(pressure / base_p), graded)
    geopotential = bases[layer] + above
    return ISA_EARTH_RADIUS_M * geopotential / (ISA_EARTH_RADIUS_M - geopotential)


@dataclass(frozen=True)
class BarometerModel:
    """A barometer: rate, geoid height at the site (m), errors in Pa."""

    rate_hz: float = 25.0
    geoid_height_m: float = 0.0
    bias_pa: float = 0.0
    bias_turn_on_sigma_pa: float = 0.0
    drift: GaussMarkov = field(default_factory=lambda: GaussMarkov(np.zeros(1), np.full(1, np.inf)))
    noise_pa: float = 0.0

    @property
    def pressure_std_pa(self) -> float:
        """The reported 1-sigma: white noise and drift (the fixed and turn-on parts are the user's to calibrate)."""
        return math.sqrt(self.noise_pa**2 + float(self.drift.sigma[0]) ** 2)


@dataclass(frozen=True)
class BarometerChunk:
    """Barometer epochs ``(m,)``: time, true and measured pressure (Pa), and the measured pressure's altitude (m)."""

    epoch: np.ndarray
    time_s: np.ndarray
    true_pressure_pa: np.ndarray
    pressure_pa: np.ndarray
    height_m: np.ndarray

    def __len__(self) -> int:
        return self.epoch.shape[0]


class BarometerGenerator:
    """Produces the :class:`BarometerChunk` of each block of truth epochs (consecutive blocks)."""

    def __init__(self, model: BarometerModel, *, seed: int, imu_rate_hz: float) -> None:
        self.model = model
        self.imu_rate_hz = imu_rate_hz
        self.step = epoch_step(model.rate_hz, imu_rate_hz, field="barometer.rate_hz")
        self.bias = model.bias_pa + model.bias_turn_on_sigma_pa * noise_generator(
            seed, NoiseSource.BAROMETER_TURN_ON_BIAS).standard_normal()
        self._white = noise_generator(seed, NoiseSource.BAROMETER_WHITE)
        self._drift = GaussMarkovSequence(model.drift, 1.0 / model.rate_hz,
                                          noise_generator(seed, NoiseSource.BAROMETER_DRIFT), (1,))

    def process(self, epochs: np.ndarray, nav: NavSolution) -> BarometerChunk:
        """The barometer epochs among ``epochs`` (truth ``nav``)."""
        rows = sample_rows(epochs, self.step)
        m = rows.shape[0]
        true_pressure = isa_pressure_pa(nav.height_m[rows] - self.model.geoid_height_m)
        measured = (true_pressure + self.bias + self._drift.advance(m)[:, 0]
                    + self.model.noise_pa * self._white.standard_normal(m))
        return BarometerChunk(epoch=epochs[rows], time_s=epochs[rows] / self.imu_rate_hz,
                              true_pressure_pa=true_pressure, pressure_pa=measured, height_m=isa_height_m(measured))


def barometer_summary(model: BarometerModel) -> dict:
    """The run record's entry (SI)."""
    return {"rate_hz": model.rate_hz, "geoid_height_m": model.geoid_height_m, "bias_pa": model.bias_pa,
            "bias_turn_on_sigma_pa": model.bias_turn_on_sigma_pa, "drift_sigma_pa": float(model.drift.sigma[0]),
            "drift_correlation_time_s": float(model.drift.correlation_time_s[0]), "noise_pa": model.noise_pa,
            "pressure_std_pa": model.pressure_std_pa}
