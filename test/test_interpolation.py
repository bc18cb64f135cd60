"""Interpolation to IMU epochs: the velocity spline and the attitude spline on the rotation group."""

from __future__ import annotations

import math

import numpy as np
from conftest import EPS

from inssim_ros.core.nav.attitude import quat_from_euler_array, quat_from_rotvec_array, quat_mul, rotvec_from_quat_array
from inssim_ros.core.nav.interpolation import AttitudeSpline, CubicSpline
from inssim_ros.core.scenario.trajectory_file import continuous_signs

UNEVEN_TIMES = np.cumsum(np.r_[0.0, np.random.default_rng(5).uniform(0.05, 0.15, 40)])


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Quaternion product a * b."""
    return np.array(quat_mul(tuple(a), tuple(b)))


def conj(q: np.ndarray) -> np.ndarray:
    """Quaternion conjugate."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def rotation_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between each pair of quaternions."""
    return np.linalg.norm(rotvec_from_quat_array(np.array([compose(conj(x), y) for x, y in zip(a, b, strict=True)])),
                          axis=1)


def test_cubic_spline_reproduces_cubics_exactly_on_uneven_knots():
    """Not-a-knot ends reproduce any cubic: values between knots and the integral over each interval."""
    def cubic(t):
        return np.column_stack([1 + 2 * t - 0.5 * t**2 + 0.3 * t**3, -4 + t**3, 0.7 * t - 0.1 * t**2])

    def antiderivative(t):
        return np.column_stack([t + t**2 - t**3 / 6 + 0.075 * t**4, -4 * t + t**4 / 4, 0.35 * t**2 - t**3 / 30])

    spline = CubicSpline(UNEVEN_TIMES, cubic(UNEVEN_TIMES))
    query = np.linspace(UNEVEN_TIMES[0], UNEVEN_TIMES[-1], 1001)
    np.testing.assert_allclose(spline(query), cubic(query), rtol=0, atol=1e-12)
    np.testing.assert_allclose(spline.interval_integrals(), np.diff(antiderivative(UNEVEN_TIMES), axis=0), rtol=0,
                               atol=1e-12)


def test_cubic_spline_is_fourth_order_and_smooth():
    """For sin(t): away from the ends the error is within the classical (5/384) h^4 max|f''''|; halving h
    divides the largest error (ends included) by about 16 (at least 12); the slope is continuous at knots."""
    largest = []
    for h in (0.2, 0.1):
        times = np.arange(0, 20 + h / 2, h)
        spline = CubicSpline(times, np.sin(times)[:, None])
        query = np.linspace(0, 20, 40001)
        error = np.abs(spline(query)[:, 0] - np.sin(query))
        interior = (query > 2) & (query < 18)
        assert error[interior].max() <= 5 / 384 * h**4
        largest.append(error.max())
    assert largest[0] / largest[1] >= 12
    knots = times[5:-5]
    step = 1e-7
    left = (spline(knots - step) - spline(knots - 2 * step))[:, 0] / step
    right = (spline(knots + 2 * step) - spline(knots + step))[:, 0] / step
    np.testing.assert_allclose(left, right, atol=1e-5)  # one-sided differences: ~step |f''| + rounding/step


def test_attitude_spline_passes_through_the_knots_and_is_exact_for_a_constant_rate():
    """The interpolated attitude is each knot's at the knots, and a constant-rate rotation about a fixed
    axis (rotation vector linear in time) is reproduced between knots to rounding."""
    rate = np.array([0.3, -0.8, 0.5])
    start = quat_from_euler_array([0.2, -0.4, 2.5])
    quat = np.array([compose(start, quat_from_rotvec_array(rate * t)) for t in UNEVEN_TIMES])
    spline = AttitudeSpline(UNEVEN_TIMES, quat)
    np.testing.assert_allclose(spline(UNEVEN_TIMES), quat, rtol=0, atol=8 * EPS)
    query = np.linspace(UNEVEN_TIMES[0], UNEVEN_TIMES[-1], 777)
    expected = np.array([compose(start, quat_from_rotvec_array(rate * t)) for t in query])
    assert rotation_error(spline(query), expected).max() < 1e-13


def test_attitude_spline_angular_rate_is_continuous_across_knots():
    """For a wobbling rotation with 10 Hz knots, the body rate just before and just after each knot agree to
    the resolution of one-sided differences (step x angular acceleration ~1e-6 rad/s)."""
    times = np.arange(0, 10.0001, 0.1)
    euler = np.column_stack([0.3 * np.sin(1.3 * times), 0.2 * np.cos(0.7 * times), 1.5 * times])
    spline = AttitudeSpline(times, continuous_signs(quat_from_euler_array(euler)))
    step = 1e-6

    def body_rate(t0: float, t1: float) -> np.ndarray:
        q0, q1 = spline(np.array([t0, t1]))
        return rotvec_from_quat_array(compose(conj(q0), q1)) / (t1 - t0)

    for knot in times[3:-3]:
        np.testing.assert_allclose(body_rate(knot - 2 * step, knot - step), body_rate(knot + step, knot + 2 * step),
                                   atol=1e-4)


def test_attitude_spline_converges_with_spacing():
    """Halving the knot spacing of a smooth motion divides the attitude error by at least 8 (the Hermite is
    cubic; the knot rates from finite differences are second-order, so the error is O(h^3) or better)."""
    def attitude(t):
        return quat_from_euler_array(np.column_stack([0.3 * np.sin(t), 0.2 * np.cos(0.7 * t), 0.4 * t]))

    query = np.linspace(1, 7, 3001)
    errors = []
    for spacing in (0.2, 0.1):
        times = np.arange(0, 8 + spacing / 2, spacing)
        errors.append(rotation_error(AttitudeSpline(times, attitude(times))(query), attitude(query)).max())
    assert errors[1] < errors[0] / 8


def test_yaw_through_the_wrap_takes_the_short_way():
    """Yaw going 170 -> 190 deg (written as +-180 wrapping Euler angles) is interpolated through 180 deg."""
    times = np.arange(0, 1.01, 0.1)
    yaw = np.radians(170 + 20 * times)
    yaw_wrapped = (yaw + np.pi) % (2 * np.pi) - np.pi
    quat = quat_from_euler_array(np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw_wrapped]))
    midway = AttitudeSpline(times, continuous_signs(quat))(np.array([0.55]))
    assert rotation_error(midway, quat_from_euler_array([[0.0, 0.0, math.radians(181.0)]]))[0] < 1e-12
