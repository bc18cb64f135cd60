"""Smooth interpolation of a trajectory to IMU epochs (SPEC section 5).

- Velocity: a cubic spline (C2, so the specific force is continuous and smooth) with not-a-knot
  ends, fourth-order accurate at the ends too.
- Attitude: on the rotation group, never on Euler angles. On each interval
  ``q(t) = q_i * q(theta(s))``, with ``theta`` a cubic Hermite in the rotation vector from 0 to
  ``r_i = log(q_i^-1 q_i+1)`` whose end slopes are the body rates at the knots (mapped through the
  inverse right Jacobian at the far end), so the angular rate is continuous across knots.

Knot rates come from the neighbouring relative rotations by the second-order finite-difference rule
for uneven spacing.
"""

from __future__ import annotations

import math

import numpy as np

from inssim_ros.core._jit import jit
from inssim_ros.core.nav.attitude import add, cross, quat_conj, quat_from_rotvec, quat_mul, rotvec_from_quat, scale


@jit
def _not_a_knot_slopes(t, y):
    """Slopes ``m`` (N, k) of the C2 cubic spline through ``y`` (N, k), N >= 4, with not-a-knot ends
    (third derivative continuous at the second and the second-to-last knots): a tridiagonal system
    solved by the Thomas algorithm. A cubic is reproduced exactly; the error is O(h^4) everywhere."""
    n = t.shape[0]
    k = y.shape[1]
    h = np.empty(n - 1)
    delta = np.empty((n - 1, k))
    for i in range(n - 1):
        h[i] = t[i + 1] - t[i]
        for c in range(k):
            delta[i, c] = (y[i + 1, c] - y[i, c]) / h[i]
    lower = np.zeros(n)  # coefficient of m[i-1] in row i
    diagonal = np.empty(n)
    upper = np.zeros(n)  # coefficient of m[i+1] in row i
    rhs = np.empty((n, k))
    span = h[0] + h[1]
    diagonal[0], upper[0] = h[1], span
    for c in range(k):
        rhs[0, c] = ((h[0] + 2.0 * span) * h[1] * delta[0, c] + h[0] * h[0] * delta[1, c]) / span
    for i in range(1, n - 1):
        lower[i], diagonal[i], upper[i] = h[i], 2.0 * (h[i - 1] + h[i]), h[i - 1]
        for c in range(k):
            rhs[i, c] = 3.0 * (h[i] * delta[i - 1, c] + h[i - 1] * delta[i, c])
    span = h[n - 2] + h[n - 3]
    lower[n - 1], diagonal[n - 1] = span, h[n - 3]
    for c in range(k):
        rhs[n - 1, c] = (h[n - 2] * h[n - 2] * delta[n - 3, c] + (2.0 * span + h[n - 2]) * h[n - 3] * delta[n - 2, c]
                         ) / span
    for i in range(1, n):
        factor = lower[i] / diagonal[i - 1]
        diagonal[i] -= factor * upper[i - 1]
        for c in range(k):
            rhs[i, c] -= factor * rhs[i - 1, c]
    slopes = np.empty((n, k))
    for c in range(k):
        slopes[n - 1, c] = rhs[n - 1, c] / diagonal[n - 1]
    for i in range(n - 2, -1, -1):
        for c in range(k):
            slopes[i, c] = (rhs[i, c] - upper[i] * slopes[i + 1, c]) / diagonal[i]
    return slopes


class CubicSpline:
    """C2 cubic spline of ``values`` (N, k) over strictly increasing ``times`` (N >= 4), not-a-knot ends."""

    def __init__(self, times: np.ndarray, values: np.ndarray) -> None:
        self.times = np.ascontiguousarray(times, dtype=np.float64)
        self.values = np.ascontiguousarray(values, dtype=np.float64)
        self.slopes = _not_a_knot_slopes(self.times, self.values)

    def __call__(self, query: np.ndarray) -> np.ndarray:
        """Values at ``query`` times (inside the knot range), ``(m, k)``."""
        i, s, h = _locate(self.times, query)
        s = s[:, None]
        h = h[:, None]
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        return (h00 * self.values[i] + h10 * h * self.slopes[i] + h01 * self.values[i + 1]
                + h11 * h * self.slopes[i + 1])

    def interval_integrals(self) -> np.ndarray:
        """Integral over each knot interval, ``(N - 1, k)``: ``h (y_i + y_i+1) / 2 + h^2 (m_i - m_i+1) / 12``."""
        h = np.diff(self.times)[:, None]
        return (h * 0.5 * (self.values[:-1] + self.values[1:])
                + h**2 * (self.slopes[:-1] - self.slopes[1:]) / 12.0)


def _locate(times: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval index, fraction ``s`` in [0, 1] and length of the interval holding each query time."""
    i = np.clip(np.searchsorted(times, query, side="right") - 1, 0, times.shape[0] - 2)
    h = times[i + 1] - times[i]
    return i, (query - times[i]) / h, h


@jit
def _inverse_right_jacobian_times(r, y):
    """``J_r(r)^-1 y = y + r x y / 2 + c r x (r x y)``, ``c = 1/a^2 - (1 + cos a) / (2 a sin a)``, a = |r|."""
    angle_sq = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
    if angle_sq < 1e-6:
        c = 1.0 / 12.0 + angle_sq / 720.0
    else:
        angle = math.sqrt(angle_sq)
        c = 1.0 / angle_sq - (1.0 + math.cos(angle)) / (2.0 * angle * math.sin(angle))
    r_cross_y = cross(r, y)
    return add(add(y, scale(r_cross_y, 0.5)), scale(cross(r, r_cross_y), c))


@jit
def _relative_rotations(quat):
    """``r_i = log(q_i^-1 q_i+1)`` (N - 1, 3): the rotation from row i to row i+1 (the same in either body frame)."""
    out = np.empty((quat.shape[0] - 1, 3))
    for i in range(quat.shape[0] - 1):
        a = (quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3])
        b = (quat[i + 1, 0], quat[i + 1, 1], quat[i + 1, 2], quat[i + 1, 3])
        r = rotvec_from_quat(quat_mul(quat_conj(a), b))
        for c in range(3):
            out[i, c] = r[c]
    return out


@jit
def _attitude_at(quat, relative, rates, end_slopes, index, s, h):
    """``q_i * q(theta(s))`` for each query (the Hermite of the module docstring)."""
    out = np.empty((index.shape[0], 4))
    for j in range(index.shape[0]):
        i = index[j]
        u = s[j]
        h10, h01, h11 = u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        theta = (h10 * h[j] * rates[i, 0] + h01 * relative[i, 0] + h11 * h[j] * end_slopes[i, 0],
                 h10 * h[j] * rates[i, 1] + h01 * relative[i, 1] + h11 * h[j] * end_slopes[i, 1],
                 h10 * h[j] * rates[i, 2] + h01 * relative[i, 2] + h11 * h[j] * end_slopes[i, 2])
        q = quat_mul((quat[i, 0], quat[i, 1], quat[i, 2], quat[i, 3]), quat_from_rotvec(theta))
        for c in range(4):
            out[j, c] = q[c]
    return out


@jit
def _end_slopes(relative, rates):
    """``J_r(r_i)^-1 w_i+1``: the slope of theta at the far end of each interval."""
    out = np.empty(relative.shape)
    for i in range(relative.shape[0]):
        y = _inverse_right_jacobian_times((relative[i, 0], relative[i, 1], relative[i, 2]),
                                          (rates[i + 1, 0], rates[i + 1, 1], rates[i + 1, 2]))
        for c in range(3):
            out[i, c] = y[c]
    return out


class AttitudeSpline:
    """C1 interpolation of unit quaternions ``(N, 4)`` (signs continuous) on the rotation group."""

    def __init__(self, times: np.ndarray, quat: np.ndarray) -> None:
        self.times = np.ascontiguousarray(times, dtype=np.float64)
        self.quat = np.ascontiguousarray(quat, dtype=np.float64)
        self.relative = _relative_rotations(self.quat)
        h = np.diff(self.times)[:, None]
        mean_rates = self.relative / h  # rate over each interval, at its middle
        rates = np.empty((self.times.shape[0], 3))
        h_prev, h_next = h[:-1], h[1:]
        rates[1:-1] = (h_next * mean_rates[:-1] + h_prev * mean_rates[1:]) / (h_prev + h_next)
        rates[0] = mean_rates[0] + (mean_rates[0] - mean_rates[1]) * h[0] / (h[0] + h[1])
        rates[-1] = mean_rates[-1] + (mean_rates[-1] - mean_rates[-2]) * h[-1] / (h[-1] + h[-2])
        self.rates = rates
        self.end_slopes = _end_slopes(self.relative, rates)

    def __call__(self, query: np.ndarray) -> np.ndarray:
        """Quaternions at ``query`` times (inside the knot range), ``(m, 4)``."""
        i, s, h = _locate(self.times, query)
        return _attitude_at(self.quat, self.relative, self.rates, self.end_slopes, i, s, h)
