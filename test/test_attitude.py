"""Attitude conversions: consistency between parameterizations and round trips near singularities."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import EPS, rotation_zyx

from inssim_ros.core.nav import attitude

RNG_SEED = 20261214


def angle_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b wrapped to (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi


def random_euler(n: int) -> np.ndarray:
    """Random (roll, pitch, yaw) with |pitch| < 90 deg."""
    rng = np.random.default_rng(RNG_SEED)
    return np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-np.pi, np.pi, n)])


def test_dcm_from_euler_matches_elementary_rotations():
    """C_b^n equals Rz(yaw) Ry(pitch) Rx(roll) built from elementary matrices."""
    euler = random_euler(200)
    expected = np.array([rotation_zyx(*e) for e in euler])
    np.testing.assert_allclose(attitude.dcm_from_euler_array(euler), expected, rtol=0, atol=8 * EPS)


def test_quaternion_and_dcm_describe_the_same_rotation():
    """q_b^n from Euler angles rotates vectors exactly as C_b^n does."""
    euler = random_euler(200)
    quat = attitude.quat_from_euler_array(euler)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(attitude.dcm_from_quat_array(quat), attitude.dcm_from_euler_array(euler), atol=8 * EPS)
    vector = (0.3, -1.2, 2.5)
    for q, c in zip(quat, attitude.dcm_from_euler_array(euler), strict=True):
        np.testing.assert_allclose(attitude.quat_rotate(tuple(q), vector), c @ vector, atol=16 * EPS)


@pytest.mark.parametrize("pitch_deg", [0.0, 45.0, -60.0, 89.0, 89.999, 90 - 1e-6, -(90 - 1e-6)])
def test_euler_round_trips_near_gimbal_lock(pitch_deg):
    """Euler -> quaternion -> Euler and Euler -> DCM -> Euler hold; roll/yaw conditioning is 1/cos(pitch)."""
    rng = np.random.default_rng(RNG_SEED)
    n = 100
    euler = np.column_stack([rng.uniform(-3.1, 3.1, n), np.full(n, math.radians(pitch_deg)), rng.uniform(-3.1, 3.1, n)])
    # Roll and yaw are recovered from matrix elements scaled by cos(pitch): their error is eps / cos(pitch).
    roll_yaw_tolerance = 16 * EPS / math.cos(math.radians(pitch_deg))
    for back in (attitude.euler_from_quat_array(attitude.quat_from_euler_array(euler)),
                 attitude.euler_from_dcm_array(attitude.dcm_from_euler_array(euler))):
        assert np.abs(back[:, 1] - euler[:, 1]).max() <= 16 * EPS
        assert np.abs(angle_difference(back[:, 0], euler[:, 0])).max() <= roll_yaw_tolerance
        assert np.abs(angle_difference(back[:, 2], euler[:, 2])).max() <= roll_yaw_tolerance


def test_euler_at_exact_gimbal_lock_keeps_the_rotation():
    """At pitch = +-90 deg the angles are not unique, but the returned set gives back the same DCM."""
    for pitch in (math.pi / 2, -math.pi / 2):
        mat = attitude.dcm_from_euler_array([0.4, pitch, -1.1])
        back = attitude.euler_from_dcm_array(mat)
        np.testing.assert_allclose(attitude.dcm_from_euler_array(back), mat, atol=8 * EPS)


def test_quat_from_dcm_is_stable_at_every_branch():
    """Shepperd's method returns q0 >= 0 and the same rotation for angles near 0, pi/2 and pi about each axis."""
    rotvecs = []
    for axis in np.eye(3):
        for angle in (0.0, 1e-9, math.pi / 2, math.pi - 1e-9, math.pi):
            rotvecs.append(axis * angle)
    rotvecs.append(np.array([1.0, 1.0, 1.0]) / math.sqrt(3) * math.pi)
    quat = attitude.quat_from_rotvec_array(np.array(rotvecs))
    back = attitude.quat_from_dcm_array(attitude.dcm_from_quat_array(quat))
    assert (back[:, 0] >= 0).all()
    np.testing.assert_allclose(attitude.dcm_from_quat_array(back), attitude.dcm_from_quat_array(quat), atol=8 * EPS)


@pytest.mark.parametrize("angle", [0.0, 1e-20, 1e-12, 1e-8, 0.99e-4, 1.01e-4, 0.1, 1.0, 3.0, math.pi - 1e-9])
def test_rotation_vector_round_trip(angle):
    """rotvec -> quaternion -> rotvec returns the vector, relative error a few eps at every angle."""
    axis = np.array([0.48, -0.6, 0.64])
    rotvec = axis * angle
    back = attitude.rotvec_from_quat_array(attitude.quat_from_rotvec_array(rotvec))
    np.testing.assert_allclose(back, rotvec, rtol=0, atol=8 * EPS * max(angle, 1e-300))


@pytest.mark.parametrize("angle", [1e-10, 1e-6, 0.5e-4, 0.999e-4])
def test_small_angle_series_equals_the_closed_form(angle):
    """Below the series threshold q(phi) equals cos/sin evaluated directly (no cancellation there) to 2 eps."""
    axis = np.array([0.0, 0.6, 0.8])
    q = attitude.quat_from_rotvec(tuple(axis * angle))
    expected = np.concatenate([[math.cos(angle / 2)], axis * math.sin(angle / 2)])
    np.testing.assert_allclose(q, expected, rtol=2 * EPS, atol=0)
    back = attitude.rotvec_from_quat(q)
    np.testing.assert_allclose(back, axis * angle, rtol=4 * EPS, atol=0)


def test_rotation_by_pi_round_trips_as_a_rotation():
    """At exactly pi the axis sign is arbitrary; the rotation must come back."""
    rotvec = np.array([0.0, 0.0, math.pi])
    back = attitude.rotvec_from_quat_array(attitude.quat_from_rotvec_array(rotvec))
    np.testing.assert_allclose(np.linalg.norm(back), math.pi, atol=4 * EPS)
    np.testing.assert_allclose(attitude.dcm_from_quat_array(attitude.quat_from_rotvec_array(back)),
                               attitude.dcm_from_quat_array(attitude.quat_from_rotvec_array(rotvec)), atol=8 * EPS)


def test_quaternion_product_composes_rotations():
    """q(a) * q(b) is the DCM product C(a) C(b)."""
    qa = attitude.quat_from_euler(0.3, -0.2, 1.0)
    qb = attitude.quat_from_euler(-1.1, 0.7, -2.0)
    product = np.array(attitude.quat_mul(qa, qb))
    expected = rotation_zyx(0.3, -0.2, 1.0) @ rotation_zyx(-1.1, 0.7, -2.0)
    np.testing.assert_allclose(attitude.dcm_from_quat_array(product), expected, atol=8 * EPS)


def test_quaternion_products_of_arrays_compose_rotations_row_by_row():
    """quat_mul_array broadcasts one quaternion against rows, and each row is the DCM product C(a) C(b_k)."""
    qa = np.array(attitude.quat_from_euler(0.3, -0.2, 1.0))
    eulers = np.array([[-1.1, 0.7, -2.0], [0.0, 0.0, 0.0], [2.5, -1.4, 3.1]])
    products = attitude.quat_mul_array(qa, attitude.quat_from_euler_array(eulers))
    assert products.shape == (3, 4)
    for product, euler in zip(products, eulers, strict=True):
        np.testing.assert_allclose(attitude.dcm_from_quat_array(product),
                                   rotation_zyx(0.3, -0.2, 1.0) @ rotation_zyx(*euler), atol=8 * EPS)


def test_body_rate_from_euler_rates_matches_the_derivative_of_the_dcm():
    """E(roll, pitch) [rates] equals the skew part of C^T dC/dt, by central differences of the DCM."""
    angles = np.array([0.4, -0.7, 2.0])
    rates = np.array([0.3, -0.5, 0.9])
    h = 1e-6
    c_plus = rotation_zyx(*(angles + rates * h))
    c_minus = rotation_zyx(*(angles - rates * h))
    skew = rotation_zyx(*angles).T @ (c_plus - c_minus) / (2 * h)
    expected = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    # Central differences: error ~ h^2 |third derivative| ~ 1e-12; rounding ~ eps / h ~ 1e-10.
    np.testing.assert_allclose(attitude.euler_rates_to_body_rate(*angles[:2], *rates), expected, atol=1e-9)
