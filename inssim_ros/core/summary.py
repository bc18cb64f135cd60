"""Figures a user checks first: duration, distance travelled, top speed."""

from __future__ import annotations

import numpy as np

from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.core.truth.motion import TruthChunk


class TrajectorySummary:
    """Accumulates summary figures over the chunks of a truth stream (trapezoidal distance)."""

    def __init__(self, initial: NavState) -> None:
        self.duration_s = 0.0
        self.distance_m = 0.0
        self._last_time_s = 0.0
        self._last_speed_mps = float(np.linalg.norm(initial.velocity_n))
        self.max_speed_mps = self._last_speed_mps

    def add(self, chunk: TruthChunk) -> None:
        """Take in the next chunk."""
        speed = np.linalg.norm(chunk.nav.velocity_n, axis=1)
        times = np.concatenate(([self._last_time_s], chunk.time_s))
        speeds = np.concatenate(([self._last_speed_mps], speed))
        self.distance_m += float(np.sum(0.5 * (speeds[1:] + speeds[:-1]) * np.diff(times)))
        self.max_speed_mps = max(self.max_speed_mps, float(speed.max()))
        self._last_time_s = float(chunk.time_s[-1])
        self._last_speed_mps = float(speed[-1])
        self.duration_s = self._last_time_s
