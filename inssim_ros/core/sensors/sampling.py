"""When an aiding sensor samples: on IMU epochs, every ``imu_rate_hz / rate_hz``-th from ``t = 1 / rate_hz``."""

from __future__ import annotations

import numpy as np

from inssim_ros.core.sensors.imu_errors import GaussMarkov


class SensorTimingError(ValueError):
    """A sensor rate (or latency) that does not fall on IMU epochs; ``field`` is the scenario key at fault."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def epoch_step(rate_hz: float, imu_rate_hz: float, *, field: str) -> int:
    """IMU epochs per sensor epoch; :class:`SensorTimingError` (naming ``field``) unless it is a whole number."""
    ratio = imu_rate_hz / rate_hz
    step = round(ratio)
    if abs(ratio - step) > 1e-9 * ratio or step < 1:
        raise SensorTimingError(field, f"the rate {rate_hz:g} Hz must divide the IMU rate {imu_rate_hz:g} Hz "
                                "(the sensor samples on IMU epochs)")
    return step


def sample_rows(epochs: np.ndarray, step: int) -> np.ndarray:
    """The rows of ``epochs`` that are sensor epochs."""
    return np.flatnonzero(epochs % step == 0)


class GaussMarkovSequence:
    """A scalar or per-axis first-order Gauss-Markov error advanced at a fixed interval, started stationary (SPEC
    section 6); each call continues where the previous one stopped, so the values do not depend on chunking."""

    def __init__(self, process: GaussMarkov, dt: float, generator: np.random.Generator, shape: tuple[int, ...]) -> None:
        self.enabled = process.enabled
        self.phi, self.drive = (np.broadcast_to(term, shape) for term in process.step_terms(dt))
        self.generator = generator
        self.shape = shape
        self.state = np.broadcast_to(process.sigma, shape) * generator.standard_normal(shape)

    def advance(self, count: int) -> np.ndarray:
        """The next ``count`` values, ``(count, *shape)``."""
        out = np.zeros((count, *self.shape))
        if not self.enabled:
            return out
        noise = self.generator.standard_normal((count, *self.shape))
        state = self.state
        for row in range(count):
            state = self.phi * state + self.drive * noise[row]
            out[row] = state
        self.state = state
        return out
