"""Wheel odometer: the forward speed of a wheel's contact point, with scale-factor error, noise and pulse counting.

At every odometer epoch (every ``imu_rate_hz / rate_hz``-th IMU epoch) the true speed is the forward (x) component,
in the vehicle frame v (FRD), of the Earth-referenced velocity of the point at the lever arm ``l^v``:

``v_wheel^v = C_n^v v^n + w_ev^v x l^v``, with ``w_ev^v = w_iv^v - C_n^v w_ie^n`` (the GNSS antenna's form, SPEC
section 6), so a wheel off the centre line runs faster on the outside of a turn.

Measured: ``(1 + s) v_x + n`` with ``s`` = the fixed scale factor plus a turn-on draw (tyre radius), ``n`` white with
``noise_mps`` 1-sigma. With ``pulses_per_m`` > 0 the wheel's travelled distance (the true speed integrated by the
trapezoid rule at the IMU rate, times ``1 + s``) is counted in whole pulses, and the speed is the pulses of the
interval over ``pulses_per_m dt``, plus the white noise: what an encoder read at a fixed rate reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from inssim_ros.core.nav.attitude import dcm_from_quat_array
from inssim_ros.core.nav.earth import rotation_rates_n_array
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.sensors.imu_errors import NoiseSource, noise_generator
from inssim_ros.core.sensors.sampling import epoch_step, sample_rows


class OdometerGrade(Enum):
    """Odometer presets."""

    IDEAL = "ideal"
    WHEEL_SPEED = "wheel_speed"  # an automotive wheel-speed (ABS) sensor read from the vehicle bus
    ENCODER = "encoder"  # a robot's quadrature wheel encoder


@dataclass(frozen=True)
class OdometerModel:
    """An odometer: rate, contact point ``l^v`` (FRD, m), scale factor (fraction), noise (m/s), pulses per metre
    (0: not quantized)."""

    grade: str = OdometerGrade.IDEAL.value
    rate_hz: float = 50.0
    lever_arm_v_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale_factor: float = 0.0
    scale_factor_turn_on_sigma: float = 0.0
    noise_mps: float = 0.0
    pulses_per_m: float = 0.0

    def speed_variance(self) -> float:
        """The measurement's variance (m/s)^2: the white noise and the pulse count's uniform rounding."""
        quantum = 0.0 if self.pulses_per_m == 0.0 else self.rate_hz / self.pulses_per_m
        return self.noise_mps**2 + quantum**2 / 12.0


# Datasheet figures of each class (keys as in the scenario block: fractions in ppm).
ODOMETER_PRESETS: dict[OdometerGrade, dict[str, float]] = {
    OdometerGrade.IDEAL: {},
    # Tyre radius known to ~0.3 % (pressure, wear, load). The ECU times the teeth's edges (48 per revolution) and
    # sends a speed, not counts, so no pulse quantization: 24 pulses per metre counted at 50 Hz would be 2 m/s steps.
    OdometerGrade.WHEEL_SPEED: {"scale_factor_turn_on_sigma_ppm": 3000.0, "noise_mps": 0.02},
    # A 1024-line quadrature encoder (4096 counts per revolution) on a 0.2 m wheel; radius to ~0.1 %.
    OdometerGrade.ENCODER: {"scale_factor_turn_on_sigma_ppm": 1000.0, "noise_mps": 0.005, "pulses_per_m": 6500.0},
}


@dataclass(frozen=True)
class OdometerChunk:
    """Odometer epochs ``(m,)``: time, true and measured forward speed of the contact point (m/s)."""

    epoch: np.ndarray
    time_s: np.ndarray
    true_speed_mps: np.ndarray
    speed_mps: np.ndarray

    def __len__(self) -> int:
        return self.epoch.shape[0]


def contact_point_velocity_v(nav: NavSolution, rate_iv_v: np.ndarray, lever_arm_v: np.ndarray) -> np.ndarray:
    """``C_n^v v^n + (w_iv^v - C_n^v w_ie^n) x l^v`` ``(n, 3)``: the Earth-referenced velocity of the point at the
    lever arm, in the vehicle frame (FRD)."""
    mat_nv = dcm_from_quat_array(nav.quat_nb)
    w_ie_n, _ = rotation_rates_n_array(nav.lat_rad, nav.height_m, nav.velocity_n)
    rate_ev_v = rate_iv_v - np.einsum("nji,nj->ni", mat_nv, w_ie_n)
    return np.einsum("nji,nj->ni", mat_nv, nav.velocity_n) + np.cross(rate_ev_v, lever_arm_v)


class OdometerGenerator:
    """Produces the :class:`OdometerChunk` of each block of truth epochs (consecutive blocks)."""

    def __init__(self, model: OdometerModel, *, seed: int, imu_rate_hz: float) -> None:
        self.model = model
        self.imu_rate_hz = imu_rate_hz
        self.step = epoch_step(model.rate_hz, imu_rate_hz, field="odometer.rate_hz")
        turn_on = model.scale_factor_turn_on_sigma * noise_generator(seed, NoiseSource.ODOMETER_SCALE_FACTOR) \
            .standard_normal()
        self.scale = 1.0 + model.scale_factor + turn_on
        self._white = noise_generator(seed, NoiseSource.ODOMETER_WHITE)
        self._distance_m = 0.0  # the wheel's scaled travel since t = 0 (pulse counting)
        self._last_speed = None  # true speed at the last epoch of the previous block
        self._pulses = 0

    def process(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray, rate_source) -> OdometerChunk:
        """The odometer epochs among ``epochs`` (truth ``nav`` and true increments ``dtheta_v``, vehicle frame);
        ``rate_source(epochs, nav, dtheta_v)`` gives ``w_iv^v`` there. The speed is computed at the odometer's
        epochs only, or at every epoch when pulses are counted (the distance integrates it)."""
        rows = sample_rows(epochs, self.step)
        m = rows.shape[0]
        noise = self.model.noise_mps * self._white.standard_normal(m)
        if self.model.pulses_per_m > 0.0:
            speed = self._speed(epochs, nav, dtheta_v, rate_source)
            true_speed, measured = speed[rows], self._counted(speed, rows) + noise
        else:
            true_speed = self._speed(epochs[rows], nav.rows(rows), dtheta_v[rows], rate_source)
            measured = self.scale * true_speed + noise
        return OdometerChunk(epoch=epochs[rows], time_s=epochs[rows] / self.imu_rate_hz, true_speed_mps=true_speed,
                             speed_mps=measured)

    def _speed(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray, rate_source) -> np.ndarray:
        """The contact point's true forward speed at ``epochs``."""
        rate_iv_v = rate_source(epochs, nav, dtheta_v)
        return contact_point_velocity_v(nav, rate_iv_v, self.model.lever_arm_v_m)[:, 0]

    def _counted(self, speed: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Speed from whole pulses: the scaled distance (trapezoid at the IMU rate) counted at each sample."""
        first = speed[0] if self._last_speed is None else self._last_speed  # the first interval: its end's speed
        previous = np.concatenate([[first], speed[:-1]])
        increments = 0.5 * (previous + speed) / self.imu_rate_hz * self.scale
        # Summed from the carried total, in one order whatever the chunking (bit-identical).
        travel = np.cumsum(np.concatenate([[self._distance_m], increments]))[1:]
        self._distance_m, self._last_speed = float(travel[-1]), float(speed[-1])
        pulses = np.floor(travel[rows] * self.model.pulses_per_m).astype(np.int64)
        counts = np.diff(np.concatenate([[self._pulses], pulses]))
        if pulses.shape[0]:
            self._pulses = int(pulses[-1])
        return counts / (self.model.pulses_per_m / self.model.rate_hz)


def odometer_summary(model: OdometerModel) -> dict:
    """The run record's entry (SI)."""
    return {"grade": model.grade, "rate_hz": model.rate_hz, "lever_arm_v_m": model.lever_arm_v_m.tolist(),
            "scale_factor": model.scale_factor, "scale_factor_turn_on_sigma": model.scale_factor_turn_on_sigma,
            "noise_mps": model.noise_mps, "pulses_per_m": model.pulses_per_m,
            "speed_std_mps": math.sqrt(model.speed_variance())}
