"""Forward mechanization (SPEC section 3) on closed-form motions, and the truth-stream closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import EPS, SPEC_A, SPEC_OMEGA_IE, rotation_zyx, run_whole, scenario, spec_gravity

from inssim_ros.core.nav.attitude import dcm_from_quat_array, quat_from_euler_array
from inssim_ros.core.nav.mechanization import Mechanizer, NavState
from inssim_ros.core.truth.motion import TruthStream

DT = 0.005
TEN_MINUTES = 120_000  # steps at 200 Hz


def constant_increments(mat_nb: np.ndarray, w_ib_n: np.ndarray, f_n: np.ndarray, steps: int):
    """Increments of a motion whose body rate and specific force are constant in b."""
    dtheta = np.tile(mat_nb.T @ w_ib_n * DT, (steps, 1))
    dvel = np.tile(mat_nb.T @ f_n * DT, (steps, 1))
    return dtheta, dvel


def test_rest_stays_at_rest_within_the_rounding_budget():
    """Static increments (Earth rate, gravity) keep a tilted IMU at rest for 10 min.

    Budget, derived rather than measured: each step's quaternion products round by <= 4 eps, and a
    step repeated on the same numbers rounds the same way, so attitude error grows at most linearly,
    N 4 eps = 1.1e-10 rad; velocity then at most g (N 4 eps) T / 2 plus the algorithm's second-order
    term N (g dt^3 W^2 / 4); position at most that velocity times T. A missing rotation-compensation
    or zeta term would leave ~8e-9 m/s per step, 9e-4 m/s after 10 min: far outside.
    """
    lat = math.radians(30.5)
    euler = np.array([0.1, -0.05, 2.0])
    mat_nb = rotation_zyx(*euler)
    w_ie_n = SPEC_OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    gravity = spec_gravity(lat, 20.0)
    dtheta, dvel = constant_increments(mat_nb, w_ie_n, np.array([0.0, 0.0, -gravity]), TEN_MINUTES)
    initial = NavState(lat, math.radians(114.3), 20.0, np.zeros(3), quat_from_euler_array(euler))
    nav = Mechanizer(initial, imu_interval_s=DT, previous_dtheta_b=dtheta[0], previous_dvel_b=dvel[0]).run(
        dtheta, dvel)
    duration = TEN_MINUTES * DT
    attitude_budget = TEN_MINUTES * 4 * EPS
    velocity_budget = gravity * attitude_budget * duration / 2 + TEN_MINUTES * gravity * DT**3 * SPEC_OMEGA_IE**2 / 4
    position_budget = velocity_budget * duration
    np.testing.assert_allclose(dcm_from_quat_array(nav.quat_nb), np.broadcast_to(mat_nb, (TEN_MINUTES, 3, 3)),
                               atol=attitude_budget)
    assert np.abs(nav.velocity_n).max() < velocity_budget
    assert np.abs(nav.lat_rad - lat).max() * SPEC_A < position_budget
    assert np.abs(nav.height_m - 20.0).max() < position_budget


def test_due_east_along_the_equator_follows_the_closed_form():
    """Heading east on the equator at constant speed, body rate and specific force are constant in b:
    lat stays 0, lon = v t / (a + h), the velocity and attitude hold (SPEC's transport rate and Coriolis terms)."""
    speed, height = 50.0, 100.0
    radius = SPEC_A + height  # prime vertical radius at the equator is a
    mat_nb = rotation_zyx(0.0, 0.0, math.pi / 2)
    w_ie_n = np.array([SPEC_OMEGA_IE, 0.0, 0.0])
    w_en_n = np.array([speed / radius, 0.0, 0.0])
    velocity_n = np.array([0.0, speed, 0.0])
    f_n = -np.array([0.0, 0.0, spec_gravity(0.0, height)]) + np.cross(2 * w_ie_n + w_en_n, velocity_n)
    dtheta, dvel = constant_increments(mat_nb, w_ie_n + w_en_n, f_n, TEN_MINUTES)
    initial = NavState(0.0, 0.0, height, velocity_n, quat_from_euler_array([0.0, 0.0, math.pi / 2]))
    nav = Mechanizer(initial, imu_interval_s=DT, previous_dtheta_b=dtheta[0], previous_dvel_b=dvel[0]).run(
        dtheta, dvel)
    t = DT * np.arange(1, TEN_MINUTES + 1)
    # Second-order term as in the static case, here -0.25 dt^3 |w_in|^2 f_D along D: ~1e-15 m/s per step.
    assert np.abs(nav.lat_rad).max() * SPEC_A < 1e-6
    np.testing.assert_allclose(nav.lon_rad * radius, speed * t / radius * radius, atol=1e-6)
    np.testing.assert_allclose(nav.height_m, height, atol=1e-6)
    np.testing.assert_allclose(nav.velocity_n, np.tile(velocity_n, (TEN_MINUTES, 1)), atol=1e-9)
    np.testing.assert_allclose(dcm_from_quat_array(nav.quat_nb[-1]), mat_nb, atol=1e-12)


def test_truth_is_the_forward_mechanization_of_the_true_increments():
    """IMU -> mechanization -> trajectory: the stream's own increments, mechanized again from its initial
    state, give its truth bit for bit (truth and IMU agree by construction)."""
    stream = TruthStream(scenario([[1, 5, 0, 0], [3, 10, 15, 0], [7, 8, 0, -120], [9, 10, 10, 12],
                                   {"pitch_change": {"duration_s": 4, "angle_deg": 6}}]))
    chunk = run_whole(stream)
    nav = stream.mechanizer().run(chunk.dtheta_v, chunk.dvel_v)
    for name in ("lat_rad", "lon_rad", "height_m", "velocity_n", "quat_nb"):
        np.testing.assert_array_equal(getattr(nav, name), getattr(chunk.nav, name), err_msg=name)


def test_mechanizer_rejects_malformed_input():
    """Increment arrays of the wrong shape and a non-positive interval are refused with a clear message."""
    initial = NavState(0.5, 2.0, 0.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="imu_interval_s"):
        Mechanizer(initial, imu_interval_s=0.0)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        Mechanizer(initial, imu_interval_s=DT).run(np.zeros((4, 3)), np.zeros((3, 3)))

