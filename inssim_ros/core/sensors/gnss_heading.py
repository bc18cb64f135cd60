"""Dual-antenna GNSS heading: the azimuth and elevation of the baseline between two antennas, with noise.

The baseline ``b^v`` (vehicle frame, FRD, from the primary antenna to the secondary) turned into the navigation
frame, ``b^n = C_v^n b^v``, gives the heading (azimuth, clockwise from north, like yaw) ``atan2(b_E, b_N)`` in
``(-pi, pi]`` and the pitch (elevation, positive up) ``atan2(-b_D, sqrt(b_N^2 + b_E^2))``; white noise of
``std`` on each. The solution exists only at GNSS epochs with a fix (both antennas tracking): in an outage there
is none. It is of the same epoch as the fix (the receiver's latency applies to both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from inssim_ros.core.sensors.imu_errors import NoiseSource, noise_generator

MIN_BASELINE_M = 0.1  # a shorter baseline gives no usable heading (receivers refuse it)


@dataclass(frozen=True)
class HeadingModel:
    """A dual-antenna receiver's heading output: baseline ``b^v`` (FRD, m) and the 1-sigma of heading and pitch."""

    baseline_v_m: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    heading_std_rad: float = 0.0
    pitch_std_rad: float = 0.0

    @property
    def mounting_yaw_rad(self) -> float:
        """The baseline's azimuth in the vehicle frame (clockwise from the vehicle's x axis): the heading it reports
        on a level vehicle is the vehicle's yaw plus this."""
        return math.atan2(float(self.baseline_v_m[1]), float(self.baseline_v_m[0]))


@dataclass(frozen=True)
class HeadingChunk:
    """Heading epochs ``(m,)`` (those of the GNSS chunk; NaN without a fix): heading and pitch of the baseline
    (rad)."""

    heading_rad: np.ndarray
    pitch_rad: np.ndarray

    def __len__(self) -> int:
        return self.heading_rad.shape[0]


def baseline_angles(mat_nv: np.ndarray, baseline_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading and pitch ``(n,)`` of the baseline ``b^v`` for attitudes ``C_v^n`` ``(n, 3, 3)`` (module docstring)."""
    baseline_n = mat_nv @ baseline_v
    north, east, down = baseline_n[:, 0], baseline_n[:, 1], baseline_n[:, 2]
    return np.arctan2(east, north), np.arctan2(-down, np.hypot(north, east))


class HeadingGenerator:
    """Heading and pitch at the GNSS epochs handed to it (consecutive blocks)."""

    def __init__(self, model: HeadingModel, *, seed: int) -> None:
        self.model = model
        self._white = (noise_generator(seed, NoiseSource.GNSS_HEADING_WHITE),
                       noise_generator(seed, NoiseSource.GNSS_PITCH_WHITE))

    def process(self, mat_nv: np.ndarray, fixed: np.ndarray) -> HeadingChunk:
        """The solution at epochs of attitude ``C_v^n`` ``(m, 3, 3)``; ``fixed`` ``(m,)`` says which have a fix."""
        heading, pitch = baseline_angles(mat_nv, self.model.baseline_v_m)
        m = heading.shape[0]
        heading = heading + self.model.heading_std_rad * self._white[0].standard_normal(m)
        pitch = pitch + self.model.pitch_std_rad * self._white[1].standard_normal(m)
        heading = np.arctan2(np.sin(heading), np.cos(heading)) if self.model.heading_std_rad > 0.0 else heading
        heading[~fixed] = math.nan
        pitch[~fixed] = math.nan
        return HeadingChunk(heading_rad=heading, pitch_rad=pitch)


def heading_summary(model: HeadingModel) -> dict:
    """The run record's entry (SI)."""
    return {"baseline_v_m": model.baseline_v_m.tolist(), "heading_std_rad": model.heading_std_rad,
            "pitch_std_rad": model.pitch_std_rad}
