"""Attitude parameterizations and conversions (SPEC section 1, 3).

Conventions
-----------
- Quaternion ``(q0, q1, q2, q3)``, scalar first, Hamilton product. ``quat_nb``
  is ``q_b^n``: it rotates b-frame vectors into the n frame, ``v_n = q v_b q*``.
- DCM ``mat_nb`` = ``C_b^n`` (``v_n = mat_nb @ v_b``); scalar kernels pass it as a
  row-major 9-tuple.
- Euler angles are ZYX: ``C_b^n = Rz(yaw) Ry(pitch) Rx(roll)``.
- Rotation vector ``phi``: rotation by ``|phi|`` about ``phi/|phi|``;
  ``q(phi) = [cos(|phi|/2), sin(|phi|/2) phi/|phi|]``, evaluated by its series
  for small ``|phi|`` so it is exact to rounding at any angle.

Two layers: scalar kernels on tuples (``quat_mul``, ``quat_from_euler``, ...),
compiled with numba and used inside the sequential loops without allocating;
and array functions (``*_array``) that apply a kernel to every row of an
``(..., k)`` array for Python callers.
"""

from __future__ import annotations

import math
from enum import IntEnum

import numpy as np

from inssim_ros.core._jit import jit, jit_inline

# |phi|^2 below which q(phi) uses its Taylor series (|phi| < 1e-4 rad): the first
# omitted term is |phi|^6/46080 relative, far below double precision.
_ROTVEC_SERIES_THRESHOLD_SQ = 1e-8
# x = |q_vec|/q0 below which 2 atan(x)/x uses its series (first omitted term x^6/7).
_ATAN_SERIES_THRESHOLD = 1e-4


# ----------------------------------------------------------------------------- vectors
@jit
def cross(a, b):
    """Cross product of two 3-tuples."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def dot(a, b):
    """Dot product of two 3-tuples."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def add(a, b):
    """Sum of two 3-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def scale(a, s):
    """3-tuple ``a`` times scalar ``s``."""
    return (a[0] * s, a[1] * s, a[2] * s)


# ----------------------------------------------------------------------------- quaternions
@jit
def quat_mul(a, b):
    """Hamilton product ``a * b``."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@jit
def quat_conj(q):
    """Conjugate (the inverse rotation for a unit quaternion)."""
    return (q[0], -q[1], -q[2], -q[3])


@jit
def quat_normalize(q):
    """Scale ``q`` to unit norm (sign kept, so a time series stays continuous)."""
    inv = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] * inv, q[1] * inv, q[2] * inv, q[3] * inv)


@jit
def quat_rotate(q, v):
    """Rotate 3-tuple ``v`` by unit quaternion ``q``: ``q v q*``."""
    u = (q[1], q[2], q[3])
    t = scale(cross(u, v), 2.0)
    return add(add(v, scale(t, q[0])), cross(u, t))


@jit
def quat_from_rotvec(phi):
    """Quaternion of rotation vector ``phi`` (series form for small angles)."""
    angle_sq = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if angle_sq < _ROTVEC_SERIES_THRESHOLD_SQ:
        c = 1.0 - angle_sq / 8.0 + angle_sq * angle_sq / 384.0
        s = 0.5 - angle_sq / 48.0 + angle_sq * angle_sq / 3840.0
    else:
        angle = math.sqrt(angle_sq)
        c = math.cos(0.5 * angle)
        s = math.sin(0.5 * angle) / angle
    return (c, s * phi[0], s * phi[1], s * phi[2])


@jit
def quat_from_rotvec_minus_identity(phi):
    """``q(phi) - (1, 0, 0, 0)`` without cancellation in the scalar part: ``cos(a/2) - 1 = -2 sin(a/4)^2``."""
    angle_sq = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if angle_sq < _ROTVEC_SERIES_THRESHOLD_SQ:
        c_minus_1 = -angle_sq / 8.0 + angle_sq * angle_sq / 384.0
        s = 0.5 - angle_sq / 48.0 + angle_sq * angle_sq / 3840.0
    else:
        angle = math.sqrt(angle_sq)
        c_minus_1 = -2.0 * math.sin(0.25 * angle) ** 2
        s = math.sin(0.5 * angle) / angle
    return (c_minus_1, s * phi[0], s * phi[1], s * phi[2])


@jit
def quat_rotated_by_small(q, phi_a, phi_b):
    """``q * q(phi_a) * q(phi_b)`` for small (nearly cancelling) rotations, as ``q + q * (d - 1)``.

    ``d = q(phi_a) q(phi_b)`` is formed as a difference from the identity, so when it is the identity
    to rounding, ``q`` comes back unchanged instead of being re-rounded in the same direction every time
    the product is repeated (a bias that walks a state at rest).
    """
    a0, a1, a2, a3 = quat_from_rotvec_minus_identity(phi_a)
    b0, b1, b2, b3 = quat_from_rotvec_minus_identity(phi_b)
    # (1 + a0, va) (1 + b0, vb) - 1 = (a0 + b0 + a0 b0 - va.vb, (1 + a0) vb + (1 + b0) va + va x vb)
    va, vb = (a1, a2, a3), (b1, b2, b3)
    d0 = a0 + b0 + a0 * b0 - dot(va, vb)
    dv = add(add(scale(vb, 1.0 + a0), scale(va, 1.0 + b0)), cross(va, vb))
    delta = quat_mul(q, (d0, dv[0], dv[1], dv[2]))
    return (q[0] + delta[0], q[1] + delta[1], q[2] + delta[2], q[3] + delta[3])


# A quaternion whose squared norm is this close to 1 is unit to working precision.
_UNIT_NORM_TOLERANCE = 8.0 * 2.220446049250313e-16


@jit
def quat_renormalize(q):
    """Normalize ``q`` unless it is already unit to working precision (then it is returned as is,
    so repeated normalization cannot drift a constant quaternion)."""
    norm_sq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    if abs(norm_sq - 1.0) <= _UNIT_NORM_TOLERANCE:
        return q
    return quat_normalize(q)


@jit
def rotvec_from_quat(q):
    """Rotation vector of unit quaternion ``q``, angle in [0, pi]."""
    q0, q1, q2, q3 = q
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    vec_norm = math.sqrt(q1 * q1 + q2 * q2 + q3 * q3)
    if vec_norm < _ATAN_SERIES_THRESHOLD * q0:
        x_sq = (vec_norm / q0) ** 2
        factor = (2.0 / q0) * (1.0 - x_sq / 3.0 + x_sq * x_sq / 5.0)
    else:
        factor = 2.0 * math.atan2(vec_norm, q0) / vec_norm
    return (factor * q1, factor * q2, factor * q3)


# ----------------------------------------------------------------------------- DCM
@jit
def dcm_from_quat(q):
    """``C_b^n`` (row-major 9-tuple) of unit quaternion ``q_b^n``."""
    q0, q1, q2, q3 = q
    return (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
        2.0 * (q1 * q2 - q0 * q3),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3),
        q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
        2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q2 * q3 + q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )


@jit
def quat_from_dcm(c):
    """Unit quaternion (q0 >= 0) of a DCM, by Shepperd's method (stable at any angle)."""
    c00, c01, c02, c10, c11, c12, c20, c21, c22 = c
    trace = c00 + c11 + c22
    if trace >= c00 and trace >= c11 and trace >= c22:
        q0 = 0.5 * math.sqrt(1.0 + trace)
        f = 0.25 / q0
        q = (q0, (c21 - c12) * f, (c02 - c20) * f, (c10 - c01) * f)
    elif c00 >= c11 and c00 >= c22:
        q1 = 0.5 * math.sqrt(1.0 + c00 - c11 - c22)
        f = 0.25 / q1
        q = ((c21 - c12) * f, q1, (c01 + c10) * f, (c02 + c20) * f)
    elif c11 >= c22:
        q2 = 0.5 * math.sqrt(1.0 - c00 + c11 - c22)
        f = 0.25 / q2
        q = ((c02 - c20) * f, (c01 + c10) * f, q2, (c12 + c21) * f)
    else:
        q3 = 0.5 * math.sqrt(1.0 - c00 - c11 + c22)
        f = 0.25 / q3
        q = ((c10 - c01) * f, (c02 + c20) * f, (c12 + c21) * f, q3)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return q


@jit
def dcm_rotate(c, v):
    """``C @ v`` for a row-major 9-tuple ``C``."""
    return (
        c[0] * v[0] + c[1] * v[1] + c[2] * v[2],
        c[3] * v[0] + c[4] * v[1] + c[5] * v[2],
        c[6] * v[0] + c[7] * v[1] + c[8] * v[2],
    )


@jit
def dcm_transpose_rotate(c, v):
    """``C.T @ v`` for a row-major 9-tuple ``C``."""
    return (
        c[0] * v[0] + c[3] * v[1] + c[6] * v[2],
        c[1] * v[0] + c[4] * v[1] + c[7] * v[2],
        c[2] * v[0] + c[5] * v[1] + c[8] * v[2],
    )


# ----------------------------------------------------------------------------- Euler ZYX
@jit
def dcm_from_euler(roll, pitch, yaw):
    """``C_b^n = Rz(yaw) Ry(pitch) Rx(roll)`` as a row-major 9-tuple."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    return (
        cp * cy,
        -cr * sy + sr * sp * cy,
        sr * sy + cr * sp * cy,
        cp * sy,
        cr * cy + sr * sp * sy,
        -sr * cy + cr * sp * sy,
        -sp,
        sr * cp,
        cr * cp,
    )


@jit
def euler_from_dcm(c):
    """ZYX Euler angles (roll, pitch, yaw) of a DCM; yaw in (-pi, pi].

    At pitch = +-90 deg exactly (gimbal lock) roll is set to 0 and the whole
    rotation about the vertical goes to yaw.
    """
    cos_pitch = math.sqrt(c[7] * c[7] + c[8] * c[8])
    pitch = math.atan2(-c[6], cos_pitch)
    if cos_pitch == 0.0:
        return (0.0, pitch, math.atan2(-c[1], c[4]))
    return (math.atan2(c[7], c[8]), pitch, math.atan2(c[3], c[0]))


@jit
def quat_from_euler(roll, pitch, yaw):
    """``q_b^n`` of ZYX Euler angles, ``qz(yaw) * qy(pitch) * qx(roll)``."""
    sr, cr = math.sin(0.5 * roll), math.cos(0.5 * roll)
    sp, cp = math.sin(0.5 * pitch), math.cos(0.5 * pitch)
    sy, cy = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@jit
def euler_from_quat(q):
    """ZYX Euler angles (roll, pitch, yaw) of unit quaternion ``q_b^n``."""
    return euler_from_dcm(dcm_from_quat(q))


@jit
def dcm_and_body_rate_from_euler(roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate):
    """:func:`dcm_from_euler` and :func:`euler_rates_to_body_rate` sharing one set of sines and cosines."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    mat = (cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy,
           cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy,
           -sp, sr * cp, cr * cp)
    body_rate = (roll_rate - yaw_rate * sp, pitch_rate * cr + yaw_rate * sr * cp, -pitch_rate * sr + yaw_rate * cr * cp)
    return mat, body_rate


@jit
def euler_rates_to_body_rate(roll, pitch, roll_rate, pitch_rate, yaw_rate):
    """``w_nb^b = E(roll, pitch) [roll_rate, pitch_rate, yaw_rate]`` (ZYX Euler kinematics)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return (
        roll_rate - yaw_rate * sp,
        pitch_rate * cr + yaw_rate * sr * cp,
        -pitch_rate * sr + yaw_rate * cr * cp,
    )


# ----------------------------------------------------------------------------- array layer
class RowConversion(IntEnum):
    """The array layer's row-wise conversions; :data:`ROW_SHAPES` gives each one's input and output shape."""

    QUAT_FROM_EULER = 0
    EULER_FROM_QUAT = 1
    DCM_FROM_EULER = 2
    EULER_FROM_DCM = 3
    DCM_FROM_QUAT = 4
    QUAT_FROM_DCM = 5
    QUAT_FROM_ROTVEC = 6
    ROTVEC_FROM_QUAT = 7


ROW_SHAPES: dict[RowConversion, tuple[tuple[int, ...], tuple[int, ...]]] = {
    RowConversion.QUAT_FROM_EULER: ((3,), (4,)),
    RowConversion.EULER_FROM_QUAT: ((4,), (3,)),
    RowConversion.DCM_FROM_EULER: ((3,), (3, 3)),
    RowConversion.EULER_FROM_DCM: ((3, 3), (3,)),
    RowConversion.DCM_FROM_QUAT: ((4,), (3, 3)),
    RowConversion.QUAT_FROM_DCM: ((3, 3), (4,)),
    RowConversion.QUAT_FROM_ROTVEC: ((3,), (4,)),
    RowConversion.ROTVEC_FROM_QUAT: ((4,), (3,)),
}
_QUAT_FROM_EULER, _EULER_FROM_QUAT, _DCM_FROM_EULER, _EULER_FROM_DCM, _DCM_FROM_QUAT, _QUAT_FROM_DCM, \
    _QUAT_FROM_ROTVEC, _ROTVEC_FROM_QUAT = (int(c) for c in RowConversion)


@jit_inline
def _store(row, values):
    for j in range(len(values)):
        row[j] = values[j]


@jit
def _convert_rows(conversion, rows, out):
    """``out[i]`` = the :class:`RowConversion` ``conversion`` of ``rows[i]`` (rows flattened to their widths).

    One kernel for every conversion: numba caches neither closures nor kernels that take a kernel as an
    argument, so a factory would compile in every process; the scalar function is chosen per row instead.
    """
    for i in range(rows.shape[0]):
        r = rows[i]
        if conversion == _QUAT_FROM_EULER:
            _store(out[i], quat_from_euler(r[0], r[1], r[2]))
        elif conversion == _EULER_FROM_QUAT:
            _store(out[i], euler_from_quat((r[0], r[1], r[2], r[3])))
        elif conversion == _DCM_FROM_EULER:
            _store(out[i], dcm_from_euler(r[0], r[1], r[2]))
        elif conversion == _EULER_FROM_DCM:
            _store(out[i], euler_from_dcm((r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])))
        elif conversion == _DCM_FROM_QUAT:
            _store(out[i], dcm_from_quat((r[0], r[1], r[2], r[3])))
        elif conversion == _QUAT_FROM_DCM:
            _store(out[i], quat_from_dcm((r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])))
        elif conversion == _QUAT_FROM_ROTVEC:
            _store(out[i], quat_from_rotvec((r[0], r[1], r[2])))
        else:
            _store(out[i], rotvec_from_quat((r[0], r[1], r[2], r[3])))


def convert_rows(conversion: RowConversion, values: np.ndarray) -> np.ndarray:
    """Apply ``conversion`` to an ``(..., *in_shape)`` array, giving ``(..., *out_shape)`` (:data:`ROW_SHAPES`)."""
    in_shape, out_shape = ROW_SHAPES[conversion]
    array = np.asarray(values, dtype=np.float64)
    lead = array.shape[: array.ndim - len(in_shape)]
    if array.shape[len(lead) :] != in_shape:
        raise ValueError(f"expected an array of shape (..., {', '.join(map(str, in_shape))}), got {array.shape}")
    rows = np.ascontiguousarray(array.reshape(-1, math.prod(in_shape)))
    out = np.empty((rows.shape[0], math.prod(out_shape)))
    _convert_rows(int(conversion), rows, out)
    return out.reshape(lead + out_shape)


@jit
def _quat_mul_rows(a, b, out):
    for i in range(out.shape[0]):
        _store(out[i], quat_mul((a[i, 0], a[i, 1], a[i, 2], a[i, 3]), (b[i, 0], b[i, 1], b[i, 2], b[i, 3])))


def quat_mul_array(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a * b`` of ``(..., 4)`` quaternions, row by row (broadcasting): :func:`quat_mul`."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    shape = np.broadcast_shapes(a.shape, b.shape)
    if shape[-1:] != (4,):
        raise ValueError(f"expected arrays of shape (..., 4), got {a.shape} and {b.shape}")
    rows_a, rows_b = (np.array(np.broadcast_to(q, shape).reshape(-1, 4)) for q in (a, b))  # own, writable copies
    out = np.empty_like(rows_a)
    _quat_mul_rows(rows_a, rows_b, out)
    return out.reshape(shape)


def quat_from_euler_array(euler_rad: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` of ZYX Euler angles ``(..., 3)`` [roll, pitch, yaw] in rad."""
    return convert_rows(RowConversion.QUAT_FROM_EULER, euler_rad)


def euler_from_quat_array(quat: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``(..., 3)`` in rad of quaternions ``(..., 4)``."""
    return convert_rows(RowConversion.EULER_FROM_QUAT, quat)


def dcm_from_euler_array(euler_rad: np.ndarray) -> np.ndarray:
    """DCMs ``(..., 3, 3)`` of ZYX Euler angles ``(..., 3)`` in rad."""
    return convert_rows(RowConversion.DCM_FROM_EULER, euler_rad)


def euler_from_dcm_array(mat: np.ndarray) -> np.ndarray:
    """ZYX Euler angles ``(..., 3)`` in rad of DCMs ``(..., 3, 3)``."""
    return convert_rows(RowConversion.EULER_FROM_DCM, mat)


def dcm_from_quat_array(quat: np.ndarray) -> np.ndarray:
    """DCMs ``(..., 3, 3)`` of quaternions ``(..., 4)``."""
    return convert_rows(RowConversion.DCM_FROM_QUAT, quat)


def quat_from_dcm_array(mat: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` (q0 >= 0) of DCMs ``(..., 3, 3)``."""
    return convert_rows(RowConversion.QUAT_FROM_DCM, mat)


def quat_from_rotvec_array(rotvec_rad: np.ndarray) -> np.ndarray:
    """Quaternions ``(..., 4)`` of rotation vectors ``(..., 3)`` in rad."""
    return convert_rows(RowConversion.QUAT_FROM_ROTVEC, rotvec_rad)


def rotvec_from_quat_array(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors ``(..., 3)`` in rad (angle in [0, pi]) of quaternions ``(..., 4)``."""
    return convert_rows(RowConversion.ROTVEC_FROM_QUAT, quat)


def wrap_angle_rad(angle_rad: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return np.mod(np.asarray(angle_rad, dtype=np.float64) + math.pi, 2.0 * math.pi) - math.pi


def euler_rate_matrix_n(euler_rad: np.ndarray) -> np.ndarray:
    """``E_n`` ``(..., 3, 3)`` with ``w^n = E_n d[roll, pitch, yaw]``: the n-frame rotation of small ZYX Euler
    changes (columns ``Rz Ry e_x``, ``Rz e_y``, ``e_z``)."""
    euler = np.asarray(euler_rad, dtype=np.float64)
    pitch, yaw = euler[..., 1], euler[..., 2]
    sp, cp, sy, cy = np.sin(pitch), np.cos(pitch), np.sin(yaw), np.cos(yaw)
    zero, one = np.zeros_like(pitch), np.ones_like(pitch)
    return np.stack([np.stack([cy * cp, -sy, zero], -1), np.stack([sy * cp, cy, zero], -1),
                     np.stack([-sp, zero, one], -1)], -2)


def euler_covariance_from_rotation_n(euler_rad: np.ndarray, covariance_n: np.ndarray) -> np.ndarray:
    """Covariance ``(..., 3, 3)`` of ZYX Euler angles from that of a small attitude error rotation about the
    n axes (``E_n^-1 P E_n^-T``, first order; undefined at pitch +-90 deg)."""
    inverse = np.linalg.inv(euler_rate_matrix_n(euler_rad))
    return inverse @ np.asarray(covariance_n, dtype=np.float64) @ np.swapaxes(inverse, -1, -2)
