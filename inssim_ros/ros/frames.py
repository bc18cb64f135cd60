"""The frame flips between the core (NED, FRD) and ROS (ENU, FLU; REP-103/105), SPEC section 1.

This module is the only place where a NED or FRD quantity becomes ENU or FLU; every flip is one
named function, and each is tested. Arrays are ``(..., 3)`` vectors or ``(..., 4)`` quaternions;
core quaternions are ``[w, x, y, z]``, ROS quaternions ``[x, y, z, w]`` (as in geometry_msgs).
"""

from __future__ import annotations

import math

import numpy as np

from inssim_ros.core.nav.attitude import dcm_from_quat_array, quat_mul_array

# q_NED^ENU: C = [[0, 1, 0], [1, 0, 0], [0, 0, -1]], a half turn about (x + y) / sqrt(2).
QUAT_ENU_FROM_NED = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
# q_FLU^FRD: C = diag(1, -1, -1), a half turn about x.
QUAT_FRD_FROM_FLU = np.array([0.0, 1.0, 0.0, 0.0])
_MAT_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # its own inverse
_MAT_FLU_FRD = np.diag([1.0, -1.0, -1.0])  # its own inverse


def ned_to_enu(vector_ned: np.ndarray) -> np.ndarray:
    """World vectors: ``[E, N, -D]``."""
    v = np.asarray(vector_ned, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def frd_to_flu(vector_frd: np.ndarray) -> np.ndarray:
    """Body vectors: ``[F, -R, -D]``."""
    v = np.asarray(vector_frd, dtype=np.float64)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


def ned_variances_to_enu(variances_ned: np.ndarray) -> np.ndarray:
    """Per-axis variances (a diagonal covariance): reordered ``[E, N, D]`` (signs do not change a variance)."""
    v = np.asarray(variances_ned, dtype=np.float64)
    return np.stack([v[..., 1], v[..., 0], v[..., 2]], axis=-1)


def frd_rotation_to_flu(mat_frd: np.ndarray) -> np.ndarray:
    """A rotation between two FRD frames as the rotation between their FLU frames: ``C_FLU^FRD C C_FRD^FLU``."""
    return _MAT_FLU_FRD @ np.asarray(mat_frd, dtype=np.float64) @ _MAT_FLU_FRD


def frd_covariance_to_flu(covariance_frd: np.ndarray) -> np.ndarray:
    """Body covariances ``(..., 3, 3)``: ``C_FLU^FRD P C_FRD^FLU`` (the y and z rows and columns change sign)."""
    return _MAT_FLU_FRD @ np.asarray(covariance_frd, dtype=np.float64) @ _MAT_FLU_FRD


def quat_nb_to_ros(quat_nb: np.ndarray) -> np.ndarray:
    """Attitude ``q_b^n`` (FRD in NED, ``[w, x, y, z]``) to ``q_FLU^ENU`` as ROS ``[x, y, z, w]``:
    ``q_NED^ENU * q_b^n * q_FLU^FRD``, sign chosen with ``w >= 0``."""
    q = quat_mul_array(quat_mul_array(QUAT_ENU_FROM_NED, quat_nb), QUAT_FRD_FROM_FLU)
    q = np.where(q[..., :1] < 0.0, -q, q)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def mat_nb_from_ros(quat_ros: np.ndarray) -> np.ndarray:
    """The inverse of :func:`quat_nb_to_ros`: ``C_b^n`` ``(..., 3, 3)`` of ROS ``[x, y, z, w]`` orientations
    (``C_ENU^NED C_FLU^ENU C_FRD^FLU``; both flips are their own inverses). Each orientation is normalized
    first: a filter's quaternion may be a float32 or a rounded unit, and the DCM formula assumes unit length."""
    q = np.asarray(quat_ros, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    mat = dcm_from_quat_array(np.concatenate([q[..., 3:], q[..., :3]], axis=-1))
    return _MAT_ENU_NED @ mat @ _MAT_FLU_FRD


def ros_yaw_from_ned_yaw(yaw_ned_rad: np.ndarray) -> np.ndarray:
    """Heading (from north, clockwise) to ROS yaw (from east, counter-clockwise): ``pi/2 - yaw``, in (-pi, pi]."""
    yaw = 0.5 * math.pi - np.asarray(yaw_ned_rad, dtype=np.float64)
    return np.pi - np.mod(np.pi - yaw, 2.0 * np.pi)


def enu_covariance_to_ned(covariance_enu: np.ndarray) -> np.ndarray:
    """World covariances ``(..., 3, 3)`` (of a position or of a small rotation about the world axes):
    ``C_ENU^NED P C_NED^ENU`` (the flip is its own inverse)."""
    return _MAT_ENU_NED @ np.asarray(covariance_enu, dtype=np.float64) @ _MAT_ENU_NED

