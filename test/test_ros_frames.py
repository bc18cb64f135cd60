"""Every frame flip of the ROS edge, against matrices written from SPEC section 1."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import rotation_zyx
from scipy.spatial.transform import Rotation

from inssim_ros.ros.frames import (
    frd_to_flu,
    mat_nb_from_ros,
    ned_to_enu,
    ned_variances_to_enu,
    quat_nb_to_ros,
    ros_yaw_from_ned_yaw,
)

C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def test_world_and_body_vector_flips():
    """ned_to_enu is C_NED^ENU, frd_to_flu is C_FLU^FRD (its own inverse), on stacks of vectors."""
    vectors = np.random.default_rng(1).standard_normal((5, 3))
    assert np.array_equal(ned_to_enu(vectors), vectors @ C_ENU_NED.T)
    assert np.array_equal(frd_to_flu(vectors), vectors @ C_FRD_FLU.T)
    assert np.array_equal(frd_to_flu(frd_to_flu(vectors)), vectors)
    assert np.array_equal(ned_variances_to_enu(np.array([1.0, 4.0, 9.0])), [4.0, 1.0, 9.0])


def test_orientation_is_ned_to_enu_times_attitude_times_flu_to_frd():
    """quat_nb_to_ros(q_b^n) is the quaternion of C_NED^ENU C_b^n C_FLU^FRD (scipy), w >= 0, to 1e-15."""
    for roll, pitch, yaw in ((0, 0, 0), (10, -20, 30), (-170, 80, -100), (45, 0, 179.9)):
        mat_nb = rotation_zyx(*np.radians([roll, pitch, yaw]))
        quat_nb = Rotation.from_matrix(mat_nb).as_quat(scalar_first=True)
        expected = Rotation.from_matrix(C_ENU_NED @ mat_nb @ C_FRD_FLU).as_quat()
        expected = expected if expected[3] >= 0 else -expected
        assert np.allclose(quat_nb_to_ros(quat_nb), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize("heading_deg, ros_yaw_deg", [(0, 90), (90, 0), (180, -90), (-90, 180), (45, 45), (-135, -135)])
def test_heading_to_ros_yaw(heading_deg, ros_yaw_deg):
    """North (0) is ROS yaw 90 deg, east (90) is 0, south is -90, west is 180 (in (-180, 180])."""
    assert math.degrees(float(ros_yaw_from_ned_yaw(math.radians(heading_deg)))) == pytest.approx(ros_yaw_deg,
                                                                                                   abs=1e-12)


def test_ros_yaw_is_the_yaw_of_the_published_orientation():
    """For a level vehicle the yaw of quat_nb_to_ros is ros_yaw_from_ned_yaw of the heading."""
    for heading in np.radians([-179.0, -60.0, 0.0, 33.0, 90.0, 170.0]):
        quat_nb = Rotation.from_matrix(rotation_zyx(0.0, 0.0, heading)).as_quat(scalar_first=True)
        yaw = Rotation.from_quat(quat_nb_to_ros(quat_nb)).as_euler("ZYX")[0]
        assert yaw == pytest.approx(float(ros_yaw_from_ned_yaw(heading)), abs=1e-12)


def test_ros_orientation_back_to_the_attitude_matrix():
    """mat_nb_from_ros inverts quat_nb_to_ros: C_b^n comes back to 1e-15."""
    for roll, pitch, yaw in ((0, 0, 0), (10, -20, 30), (-170, 80, -100)):
        mat_nb = rotation_zyx(*np.radians([roll, pitch, yaw]))
        quat_nb = Rotation.from_matrix(mat_nb).as_quat(scalar_first=True)
        assert np.allclose(mat_nb_from_ros(quat_nb_to_ros(quat_nb)), mat_nb, rtol=0, atol=1e-15)


def test_a_quaternion_off_unit_length_gives_an_orthonormal_attitude():
    """A filter's orientation a little off unit length (float32, rounding) still gives a rotation matrix, the one
    of the normalized quaternion."""
    mat_nb = rotation_zyx(*np.radians([10.0, -20.0, 30.0]))
    quat_ros = quat_nb_to_ros(Rotation.from_matrix(mat_nb).as_quat(scalar_first=True))
    for scale in (1.0 + 3e-7, 1.0 - 3e-7, 2.0):
        mat = mat_nb_from_ros(quat_ros * scale)
        np.testing.assert_allclose(mat @ mat.T, np.eye(3), rtol=0, atol=1e-15)
        np.testing.assert_allclose(mat, mat_nb, rtol=0, atol=1e-15)
