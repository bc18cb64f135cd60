"""Where a run holds still: the stretches an Allan analysis (or a report's Allan panel) can use.

Two ways to find them:

- from the truth (:func:`still_stretches_from_truth`): the vehicle at rest, speed below 1 mm/s and the
  attitude unchanged between epochs within 1e-9 rad (a vehicle stopped after driving keeps the mechanization's
  residual, micrometres per second, and its attitude creeps by 1e-15 rad a step; the last tens of milliseconds
  of a stop, below 1 mm/s, count as rest);
- from the measured increments alone (:func:`steady_stretches_from_increments`): consecutive 1 s windows
  whose means differ by less than six standard errors of the windows' own noise on every channel. This
  finds a constant true signal (rest, or driving straight at constant speed, which an IMU cannot tell
  apart and which serves an Allan analysis equally); slow changes of the motion can pass it, so the
  truth is used whenever it is at hand.
"""

from __future__ import annotations

import numpy as np

STILL_SPEED_MPS = 1e-3
STILL_ATTITUDE_STEP_RAD = 1e-9
WINDOW_S = 1.0
STEADY_STANDARD_ERRORS = 6.0
# Below the window noise of any real IMU, above the drift of an ideal one driving straight (gravity and Earth
# rate change with position by ~1e-10 relative per second).
STEADY_FLOOR = np.array([1e-7, 1e-7, 1e-7, 1e-5, 1e-5, 1e-5])  # rad/s (gyro), m/s^2 (accel)


def runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """``[first, last]`` index pairs of the runs of True in ``flags``."""
    padded = np.concatenate([[False], flags, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def still_stretches_from_truth(time_s: np.ndarray, velocity: np.ndarray,
                               euler_rad: np.ndarray) -> list[tuple[float, float]]:
    """``(start, end)`` times of the stretches at rest, from truth epochs ``time_s`` ``(n,)`` with velocities and
    Euler angles ``(n, 3)``: the IMU intervals whose two ends are below 1 mm/s with the same attitude (within
    1e-9 rad)."""
    interval_still = still_intervals(np.linalg.norm(velocity, axis=1), euler_rad)
    return [(float(time_s[a]), float(time_s[b + 1])) for a, b in runs(interval_still)]


def still_intervals(speed: np.ndarray, euler_rad: np.ndarray) -> np.ndarray:
    """``(n - 1,)``: whether the interval between epochs ``i`` and ``i + 1`` is at rest (both ends below 1 mm/s,
    the attitude unchanged within 1e-9 rad), from speeds ``(n,)`` and Euler angles ``(n, 3)``."""
    speed_still = speed < STILL_SPEED_MPS
    same_attitude = np.abs(np.angle(np.exp(1j * np.diff(euler_rad, axis=0)))).max(axis=1) < STILL_ATTITUDE_STEP_RAD
    return speed_still[:-1] & speed_still[1:] & same_attitude


def steady_stretches_from_increments(time_s: np.ndarray, rates: np.ndarray,
                                     interval_s: float) -> list[tuple[float, float]]:
    """``(start, end)`` times of the stretches where the measured rates ``(n, 6)`` (gyro rad/s, accel m/s^2, at
    ``time_s``, the ends of their intervals) are steady (module docstring)."""
    window = max(round(WINDOW_S / interval_s), 10)
    count = rates.shape[0] // window
    if count < 2:
        return []
    blocks = rates[: count * window].reshape(count, window, rates.shape[1])
    means, stds = blocks.mean(axis=1), blocks.std(axis=1, ddof=1)
    tolerance = STEADY_STANDARD_ERRORS * np.sqrt((stds[1:] ** 2 + stds[:-1] ** 2) / window) + STEADY_FLOOR
    steady_pair = np.all(np.abs(np.diff(means, axis=0)) <= tolerance, axis=1)
    stretches = []
    for a, b in runs(steady_pair):  # pair i joins windows i and i + 1
        first, last = a * window, (b + 2) * window - 1
        stretches.append((float(time_s[first] - interval_s), float(time_s[last])))
    return stretches


def longest(stretches: list[tuple[float, float]], *, min_duration_s: float) -> tuple[float, float] | None:
    """The longest stretch, if it lasts at least ``min_duration_s``."""
    best = max(stretches, key=lambda s: s[1] - s[0], default=None)
    if best is None or best[1] - best[0] < min_duration_s:
        return None
    return best
