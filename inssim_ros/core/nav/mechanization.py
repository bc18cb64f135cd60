"""Two-sample forward strapdown mechanization in the NED frame (SPEC section 3).

The state is a flat float64 array (layout below) so the compiled step can
update it in place; :class:`Mechanizer` wraps it for Python callers. Its tail holds the
gravity model the state is integrated in (:class:`~inssim_ros.core.nav.earth.GravityModel`), so every
consumer of a state (truth, inverse, reference filter) uses the one model it was made with.
The same :func:`mechanization_step` integrates the true IMU in the truth
generator and closes the loop in the tests. It reads as SPEC section 3: :func:`velocity_update` (with the
mid-epoch :func:`velocity_update_terms`), :func:`position_update`, :func:`attitude_update`; the inverse
(:func:`inverse_increments`) reuses the same stages.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from inssim_ros.core._jit import jit
from inssim_ros.core.nav.attitude import (
    add,
    cross,
    dcm_from_quat,
    dcm_rotate,
    dcm_transpose_rotate,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_renormalize,
    quat_rotated_by_small,
    rotvec_from_quat,
    scale,
)
from inssim_ros.core.nav.earth import (
    DEFAULT_GRAVITY,
    EARTH_RATE_RADPS,
    GRAVITY_MODEL_SIZE,
    GravityModel,
    earth_rate_n,
    geodetic_from_quat_ne,
    gravity_of_model,
    quat_ne_from_geodetic,
    radii_of_curvature,
    sin_cos_lat_from_quat_ne,
    transport_rate_n,
)

# State layout: q_n^e, h, v^n(k-1), v^n(k-2), q_b^n, dtheta(k-1), dv(k-1), the gravity model.
QUAT_NE = slice(0, 4)
HEIGHT = 4
VELOCITY = slice(5, 8)
PREVIOUS_VELOCITY = slice(8, 11)
QUAT_NB = slice(11, 15)
PREVIOUS_DTHETA = slice(15, 18)
PREVIOUS_DVEL = slice(18, 21)
GRAVITY_START = 21
GRAVITY = slice(GRAVITY_START, GRAVITY_START + GRAVITY_MODEL_SIZE)
STATE_SIZE = GRAVITY_START + GRAVITY_MODEL_SIZE


@dataclass(frozen=True)
class NavState:
    """One navigation state: geodetic position, NED velocity, attitude ``q_b^n``."""

    lat_rad: float
    lon_rad: float
    height_m: float
    velocity_n: np.ndarray  # (3,) m/s, NED
    quat_nb: np.ndarray  # (4,) q_b^n


@dataclass(frozen=True)
class NavSolution:
    """A block of ``n`` navigation states, one per epoch."""

    lat_rad: np.ndarray  # (n,)
    lon_rad: np.ndarray  # (n,)
    height_m: np.ndarray  # (n,)
    velocity_n: np.ndarray  # (n, 3) m/s, NED
    quat_nb: np.ndarray  # (n, 4) q_b^n

    def __len__(self) -> int:
        return self.lat_rad.shape[0]

    def rows(self, index: np.ndarray | slice) -> NavSolution:
        """The states at ``index`` (an index array or a slice)."""
        return NavSolution(lat_rad=self.lat_rad[index], lon_rad=self.lon_rad[index], height_m=self.height_m[index],
                           velocity_n=self.velocity_n[index], quat_nb=self.quat_nb[index])

    def then(self, other: NavSolution) -> NavSolution:
        """These states followed by ``other``'s."""
        return NavSolution(*(np.concatenate([a, b]) for a, b in (
            (self.lat_rad, other.lat_rad), (self.lon_rad, other.lon_rad), (self.height_m, other.height_m),
            (self.velocity_n, other.velocity_n), (self.quat_nb, other.quat_nb))))


def make_state(
    initial: NavState,
    *,
    gravity: GravityModel = DEFAULT_GRAVITY,
    previous_velocity_n: np.ndarray | None = None,
    previous_dtheta_b: np.ndarray | None = None,
    previous_dvel_b: np.ndarray | None = None,
) -> np.ndarray:
    """Flat mechanization state at ``initial``.

    The "previous" terms feed the two-sample corrections and the velocity
    extrapolation of the first step; by default the vehicle is taken to have
    had ``initial.velocity_n`` and no increments before the first epoch. ``gravity``: the normal gravity
    the state is integrated in (SPEC section 2).
    """
    state = np.zeros(STATE_SIZE)
    state[GRAVITY] = gravity.array
    state[QUAT_NE] = quat_ne_from_geodetic(initial.lat_rad, initial.lon_rad)
    state[HEIGHT] = initial.height_m
    state[VELOCITY] = initial.velocity_n
    state[PREVIOUS_VELOCITY] = initial.velocity_n if previous_velocity_n is None else previous_velocity_n
    state[QUAT_NB] = initial.quat_nb
    if previous_dtheta_b is not None:
        state[PREVIOUS_DTHETA] = previous_dtheta_b
    if previous_dvel_b is not None:
        state[PREVIOUS_DVEL] = previous_dvel_b
    return state


@jit
def _earth_rate_in_n(q_ne):
    """``w_ie^n`` from ``q_n^e`` itself: ``W_ie`` times the third row of ``C_n^e`` (the e-frame z axis in n)."""
    q0, q1, q2, q3 = q_ne
    return (EARTH_RATE_RADPS * 2.0 * (q1 * q3 - q0 * q2), EARTH_RATE_RADPS * 2.0 * (q2 * q3 + q0 * q1),
            EARTH_RATE_RADPS * (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3))


@jit
def _w_in(q_ne, height_m, velocity_n):
    """``(w_ie^n, w_en^n, sin(lat))`` at the position ``q_ne``, ``height_m``."""
    sin_lat, cos_lat = sin_cos_lat_from_quat_ne(q_ne)
    meridian, prime_vertical = radii_of_curvature(sin_lat)
    w_ie = earth_rate_n(sin_lat, cos_lat)
    w_en = transport_rate_n(velocity_n, sin_lat, cos_lat, meridian, prime_vertical, height_m)
    return w_ie, w_en, sin_lat


@jit
def _moved_frame(q_ne, earth_turn_n, zeta):
    """``q_e(k-1)^e(k) * q_ne * q(zeta)`` (SPEC 3.2), evaluated as ``q_ne * q(-earth_turn_n) * q(zeta)``.

    It is the same product, since ``q_ee * q_ne = q_ne * q(-C_e^n xi)`` and ``C_e^n xi = earth_turn_n``,
    ordered so the two small, nearly cancelling rotations are combined first and applied as a change
    (:func:`quat_rotated_by_small`): applied one at a time to ``q_ne`` they round the same way at every
    step and walk a vehicle at rest by ~1e-16 rad per step (1 cm a day at 200 Hz).
    """
    return quat_rotated_by_small(q_ne, scale(earth_turn_n, -1.0), zeta)


# Offsets of the state's parts, as the kernels read them (numba folds module-level ints into constants).
_Q_NE = QUAT_NE.start
_V = VELOCITY.start
_V_PREV = PREVIOUS_VELOCITY.start
_Q_NB = QUAT_NB.start
_DTHETA_PREV = PREVIOUS_DTHETA.start
_DVEL_PREV = PREVIOUS_DVEL.start


@jit
def _vector_at(state, offset):
    """The 3-vector of ``state`` at ``offset``."""
    return (state[offset], state[offset + 1], state[offset + 2])


@jit
def _quat_at(state, offset):
    """The quaternion of ``state`` at ``offset``."""
    return (state[offset], state[offset + 1], state[offset + 2], state[offset + 3])


# What the velocity update takes from the state alone (SPEC 3.1's mid-epoch extrapolation): the n-frame rotation
# over the interval zeta, the gravity/Coriolis increment, C_b^n(k-1), the mid-epoch position, C_e^n(k-1) xi and
# w_ie^n there.
VelocityTerms = namedtuple("VelocityTerms", ("zeta", "dvel_gn", "mat_nb", "q_ne_mid", "earth_turn", "w_ie_mid"))


@jit
def velocity_update_terms(state, dt):
    """:class:`VelocityTerms` of the step from ``state`` (SPEC 3.1, first bullets)."""
    q_ne = _quat_at(state, _Q_NE)
    height = state[HEIGHT]
    velocity = _vector_at(state, _V)
    velocity_prev = _vector_at(state, _V_PREV)
    earth_turn = scale(_earth_rate_in_n(q_ne), dt)  # C_e^n(k-1) [0, 0, w_ie dt]
    w_ie, w_en, _ = _w_in(q_ne, height, velocity)
    q_ne_mid = _moved_frame(q_ne, scale(earth_turn, 0.5), scale(add(w_ie, w_en), 0.5 * dt))
    height_mid = height - 0.5 * dt * velocity[2]
    velocity_mid = (
        1.5 * velocity[0] - 0.5 * velocity_prev[0],
        1.5 * velocity[1] - 0.5 * velocity_prev[1],
        1.5 * velocity[2] - 0.5 * velocity_prev[2],
    )
    w_ie_mid, w_en_mid, sin_lat_mid = _w_in(q_ne_mid, height_mid, velocity_mid)
    zeta = scale(add(w_ie_mid, w_en_mid), dt)
    gravity = gravity_of_model(state[GRAVITY_START:GRAVITY_START + GRAVITY_MODEL_SIZE], sin_lat_mid, height_mid)
    coriolis = cross(add(scale(w_ie_mid, 2.0), w_en_mid), velocity_mid)
    dvel_gn = (-coriolis[0] * dt, -coriolis[1] * dt, (gravity - coriolis[2]) * dt)
    mat_nb = dcm_from_quat(_quat_at(state, _Q_NB))
    return VelocityTerms(zeta, dvel_gn, mat_nb, q_ne_mid, earth_turn, w_ie_mid)


@jit
def _sculled_dvel_n(dtheta, dvel, dtheta_prev, dvel_prev, mat_nb, zeta):
    """``dv_f^n = (I - [zeta x]/2) C_b^n(k-1) dv_f^b``, with the rotation and two-sample sculling terms."""
    dvel_fb = add(
        add(dvel, scale(cross(dtheta, dvel), 0.5)),
        scale(add(cross(dtheta_prev, dvel), cross(dvel_prev, dtheta)), 1.0 / 12.0),
    )
    dvel_fn_prev_frame = dcm_rotate(mat_nb, dvel_fb)
    return add(dvel_fn_prev_frame, scale(cross(zeta, dvel_fn_prev_frame), -0.5))


@jit
def velocity_update(state, dtheta, dvel, terms):
    """SPEC 3.1: ``v_k = v_(k-1) + dv_f^n + dv_g``."""
    sculled = _sculled_dvel_n(dtheta, dvel, _vector_at(state, _DTHETA_PREV), _vector_at(state, _DVEL_PREV),
                              terms.mat_nb, terms.zeta)
    return add(add(_vector_at(state, _V), sculled), terms.dvel_gn)


# The position update's result, and the mid-interval motion the attitude update's frame rotation is taken at.
PositionUpdate = namedtuple("PositionUpdate", ("q_ne", "height", "zeta", "velocity_avg", "height_avg"))


@jit
def position_update(state, velocity_new, dt, terms):
    """SPEC 3.2: ``h_k = h_(k-1) - v_mid,D dt`` and ``q_n(k)^e(k)`` from ``w_in^n dt`` at the mid position with
    ``v_mid``; a :class:`PositionUpdate`."""
    q_ne = _quat_at(state, _Q_NE)
    height = state[HEIGHT]
    velocity_avg = scale(add(_vector_at(state, _V), velocity_new), 0.5)
    height_new = height - velocity_avg[2] * dt
    height_avg = 0.5 * (height + height_new)
    _, w_en_pos, _ = _w_in(terms.q_ne_mid, height_avg, velocity_avg)
    zeta_pos = scale(add(terms.w_ie_mid, w_en_pos), dt)
    q_ne_new = quat_renormalize(_moved_frame(q_ne, terms.earth_turn, zeta_pos))
    return PositionUpdate(q_ne_new, height_new, zeta_pos, velocity_avg, height_avg)


@jit
def _frame_rotation_b(state, dt, terms, position):
    """The n-frame rotation the attitude update undoes (SPEC 3.3, ``w_in^n`` at the updated mid position and
    velocity), in b: ``-C_n^b w_in^n dt``. ``q(-zeta) * q_nb * q(phi)`` is then evaluated as
    ``q_nb * q(-C_n^b zeta) * q(phi)``, for the reason given in :func:`_moved_frame`."""
    q_ne_mid_updated = _moved_frame(_quat_at(state, _Q_NE), scale(terms.earth_turn, 0.5),
                                    scale(position.zeta, 0.5))
    w_ie_att, w_en_att, _ = _w_in(q_ne_mid_updated, position.height_avg, position.velocity_avg)
    return dcm_transpose_rotate(terms.mat_nb, scale(add(w_ie_att, w_en_att), -dt))


@jit
def _coning_rotation(dtheta, dtheta_prev):
    """``Phi_k = dtheta_k + dtheta_(k-1) x dtheta_k / 12`` (two-sample coning)."""
    return add(dtheta, scale(cross(dtheta_prev, dtheta), 1.0 / 12.0))


@jit
def attitude_update(state, dtheta, frame_rotation_b):
    """SPEC 3.3: ``q_b(k)^n(k) = q_n(k-1)^n(k) * q_b(k-1)^n(k-1) * q(Phi_k)``."""
    phi = _coning_rotation(dtheta, _vector_at(state, _DTHETA_PREV))
    return quat_renormalize(quat_rotated_by_small(_quat_at(state, _Q_NB), frame_rotation_b, phi))


@jit
def set_navigation(state, q_ne, height_m, velocity_n, q_nb):
    """Write the navigation part of ``state``: position ``q_ne``, ``height_m``, ``velocity_n``, attitude ``q_nb``."""
    for i in range(4):
        state[_Q_NE + i] = q_ne[i]
        state[_Q_NB + i] = q_nb[i]
    state[HEIGHT] = height_m
    for i in range(3):
        state[_V + i] = velocity_n[i]


@jit
def mechanization_step(state, dtheta, dvel, dt):
    """Advance ``state`` in place by one epoch with increments ``dtheta``, ``dvel`` (3-tuples, b frame):
    velocity, position, attitude (SPEC section 3)."""
    velocity = _vector_at(state, _V)
    terms = velocity_update_terms(state, dt)
    velocity_new = velocity_update(state, dtheta, dvel, terms)
    position = position_update(state, velocity_new, dt, terms)
    q_nb_new = attitude_update(state, dtheta, _frame_rotation_b(state, dt, terms, position))
    set_navigation(state, position.q_ne, position.height, velocity_new, q_nb_new)
    set_previous_terms(state, velocity, dtheta, dvel)


@jit
def _solve_identity_plus_skew(a, y):
    """``x`` with ``x + a x x = y``: ``(y - a x y + a (a . y)) / (1 + |a|^2)``."""
    a_dot_y = a[0] * y[0] + a[1] * y[1] + a[2] * y[2]
    a_cross_y = cross(a, y)
    inv = 1.0 / (1.0 + a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    return ((y[0] - a_cross_y[0] + a[0] * a_dot_y) * inv, (y[1] - a_cross_y[1] + a[1] * a_dot_y) * inv,
            (y[2] - a_cross_y[2] + a[2] * a_dot_y) * inv)


@jit
def inverse_increments(state, velocity_target, quat_target, dt):
    """The increments ``(dtheta, dvel)`` with which :func:`mechanization_step` takes ``state`` to
    ``velocity_target`` (v^n) and ``quat_target`` (q_b^n) in one step (SPEC section 5), through the same stages.

    Position depends only on the new velocity, so the position update and the n-frame rotation follow
    from the target velocity; then the coning relation is linear in the current dtheta,
    ``Phi = (I + [dtheta_prev x] / 12) dtheta``, and the sculling relation linear in the current dvel,
    ``dv_f^b = (I + [(dtheta / 2 + dtheta_prev / 12) x]) dvel + dvel_prev x dtheta / 12``; both are
    solved in closed form.
    """
    velocity = _vector_at(state, _V)
    q_nb = _quat_at(state, _Q_NB)
    dtheta_prev = _vector_at(state, _DTHETA_PREV)
    dvel_prev = _vector_at(state, _DVEL_PREV)
    terms = velocity_update_terms(state, dt)
    frame_rotation_b = _frame_rotation_b(state, dt, terms, position_update(state, velocity_target, dt, terms))
    # Attitude: q_target = q_nb * q(frame_rotation_b) * q(Phi).
    q_phi = quat_mul(quat_conj(quat_from_rotvec(frame_rotation_b)), quat_mul(quat_conj(q_nb), quat_target))
    dtheta = _solve_identity_plus_skew(scale(dtheta_prev, 1.0 / 12.0), rotvec_from_quat(q_phi))
    # Velocity: v_target = v + (I - [zeta x]/2) C_b^n dv_f^b + dvel_gn.
    dvel_gn = terms.dvel_gn
    dvel_fn = (velocity_target[0] - velocity[0] - dvel_gn[0], velocity_target[1] - velocity[1] - dvel_gn[1],
               velocity_target[2] - velocity[2] - dvel_gn[2])
    dvel_fb = dcm_transpose_rotate(terms.mat_nb, _solve_identity_plus_skew(scale(terms.zeta, -0.5), dvel_fn))
    coupling = scale(cross(dvel_prev, dtheta), 1.0 / 12.0)
    dvel = _solve_identity_plus_skew(add(scale(dtheta, 0.5), scale(dtheta_prev, 1.0 / 12.0)),
                                     (dvel_fb[0] - coupling[0], dvel_fb[1] - coupling[1], dvel_fb[2] - coupling[2]))
    return dtheta, dvel


@jit
def current_position_velocity(state):
    """``(q_ne, height_m, velocity_n)`` of the epoch the state is at."""
    return _quat_at(state, _Q_NE), state[HEIGHT], _vector_at(state, _V)


@jit
def set_previous_terms(state, velocity_n, dtheta, dvel):
    """Store the previous epoch's velocity and increments (two-sample terms, velocity extrapolation)."""
    for i in range(3):
        state[_V_PREV + i] = velocity_n[i]
        state[_DTHETA_PREV + i] = dtheta[i]
        state[_DVEL_PREV + i] = dvel[i]


@jit
def store_state(state, row, lat_lon_h, velocity_n, quat_nb):
    """Copy the navigation part of ``state`` into row ``row`` of the output arrays."""
    lat, lon = geodetic_from_quat_ne(_quat_at(state, _Q_NE))
    lat_lon_h[row, 0] = lat
    lat_lon_h[row, 1] = lon
    lat_lon_h[row, 2] = state[HEIGHT]
    for i in range(3):
        velocity_n[row, i] = state[_V + i]
    for i in range(4):
        quat_nb[row, i] = state[_Q_NB + i]


@jit
def _mechanize_block(state, dtheta_b, dvel_b, dt, lat_lon_h, velocity_n, quat_nb):
    for k in range(dtheta_b.shape[0]):
        mechanization_step(state, (dtheta_b[k, 0], dtheta_b[k, 1], dtheta_b[k, 2]),
                           (dvel_b[k, 0], dvel_b[k, 1], dvel_b[k, 2]), dt)
        store_state(state, k, lat_lon_h, velocity_n, quat_nb)


def solution_from_arrays(lat_lon_h: np.ndarray, velocity_n: np.ndarray, quat_nb: np.ndarray) -> NavSolution:
    """Wrap kernel output arrays as a :class:`NavSolution`."""
    return NavSolution(lat_rad=lat_lon_h[:, 0], lon_rad=lat_lon_h[:, 1], height_m=lat_lon_h[:, 2],
                       velocity_n=velocity_n, quat_nb=quat_nb)


class Mechanizer:
    """Forward mechanization of IMU increments, block by block.

    Parameters
    ----------
    initial : NavState
        State at the epoch before the first increment.
    imu_interval_s : float
        Sample interval ``dt`` of the increments.
    gravity : GravityModel, optional
        The normal gravity (default: SPEC section 2's series).
    previous_velocity_n, previous_dtheta_b, previous_dvel_b : (3,) arrays, optional
        See :func:`make_state`.
    """

    def __init__(
        self,
        initial: NavState,
        *,
        imu_interval_s: float,
        gravity: GravityModel = DEFAULT_GRAVITY,
        previous_velocity_n: np.ndarray | None = None,
        previous_dtheta_b: np.ndarray | None = None,
        previous_dvel_b: np.ndarray | None = None,
    ) -> None:
        if not (imu_interval_s > 0.0 and math.isfinite(imu_interval_s)):
            raise ValueError(f"imu_interval_s must be a positive number, got {imu_interval_s}")
        self.imu_interval_s = imu_interval_s
        self.state = make_state(
            initial,
            gravity=gravity,
            previous_velocity_n=previous_velocity_n,
            previous_dtheta_b=previous_dtheta_b,
            previous_dvel_b=previous_dvel_b,
        )

    def run(self, dtheta_b: np.ndarray, dvel_b: np.ndarray) -> NavSolution:
        """Mechanize increments ``(n, 3)`` (rad, m/s) and return the ``n`` states after each."""
        dtheta_b = np.ascontiguousarray(dtheta_b, dtype=np.float64)
        dvel_b = np.ascontiguousarray(dvel_b, dtype=np.float64)
        if dtheta_b.ndim != 2 or dtheta_b.shape[1] != 3 or dvel_b.shape != dtheta_b.shape:
            raise ValueError(f"increments must both be (n, 3), got {dtheta_b.shape} and {dvel_b.shape}")
        n = dtheta_b.shape[0]
        lat_lon_h, velocity_n, quat_nb = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
        _mechanize_block(self.state, dtheta_b, dvel_b, self.imu_interval_s, lat_lon_h, velocity_n, quat_nb)
        return solution_from_arrays(lat_lon_h, velocity_n, quat_nb)
