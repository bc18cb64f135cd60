"""True IMU increments and the reference trajectory from motion profiles (SPEC section 4).

For every IMU interval ``(t_{k-1}, t_k]`` the generator integrates the true
angular rate and specific force of the motion,

- ``w_ib^b = w_nb^b + C_n^b w_in^n``, ``w_nb^b = E(roll, pitch) [roll_rate, pitch_rate, yaw_rate]``,
- ``f^b = a^b - C_n^b g^n + C_n^b (2 w_ie^n + w_en^n) x v^n``, ``a^b = [a_x, 0, 0] + w_nb^b x [v, 0, 0]``,

by 3-point Gauss-Legendre quadrature on every smooth stretch of the interval
(split at profile boundaries, and into panels of at most
:data:`MAX_QUADRATURE_PANEL_S`), which is exact to rounding for these smooth
integrands: the rule's error, h^7 f^(6) / 2016000, is below 1e-17 of the
signal for h = 10 ms and motion up to a few rad/s. Attitude, speed and their rates come from the
closed-form profile; position inside the interval from the truth state at
``t_{k-1}``. The increments then drive :func:`mechanization_step`, whose output
is the reference trajectory: truth and IMU agree by construction. With
``truth: {method: exact}`` the reference trajectory is the motion itself instead: attitude and
velocity from the profile, position by quadrature of the navigation equations
(:func:`_generate_exact_block`), so any mechanization shows its own algorithm error against it.
(Frames: b = v here; the IMU mounting rotation arrives with the error models.)

The stream yields :class:`TruthChunk` blocks, so any duration runs in bounded memory;
the result does not depend on the chunk size, bit for bit.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from inssim_ros.core._jit import jit, jit_inline
from inssim_ros.core.nav.attitude import (
    add,
    cross,
    dcm_and_body_rate_from_euler,
    dcm_from_quat_array,
    dcm_rotate,
    dcm_transpose_rotate,
    quat_from_euler,
)
from inssim_ros.core.nav.earth import (
    earth_rate_n,
    gravity_of_model,
    quat_ne_from_geodetic,
    radii_of_curvature,
    rotation_rates_n_array,
    sin_cos_lat_from_quat_ne,
    transport_rate_n,
)
from inssim_ros.core.nav.mechanization import (
    Mechanizer,
    NavSolution,
    NavState,
    current_position_velocity,
    make_state,
    mechanization_step,
    set_navigation,
    set_previous_terms,
    solution_from_arrays,
    store_state,
)
from inssim_ros.core.scenario.limits import Bound, violation
from inssim_ros.core.scenario.profiles import Oscillation, ProfileKernelTables, motion_at
from inssim_ros.core.scenario.scenario import Scenario, TruthMethod

DEFAULT_CHUNK_SIZE = 4096
MAX_QUADRATURE_PANEL_S = 0.01

_GAUSS_NODE = math.sqrt(0.6)
_GAUSS_WEIGHT_OUTER = 5.0 / 9.0
_GAUSS_WEIGHT_CENTER = 8.0 / 9.0

# Relative slack when counting whole IMU intervals in the scenario duration.
EPOCH_COUNT_SLACK = 1e-9


@dataclass(frozen=True)
class TruthChunk:
    """Epochs ``k`` (``k >= 1``) of the truth stream.

    ``nav`` holds the vehicle's reference state at ``t_k`` (its ``quat_nb`` is the attitude of the vehicle
    frame v, the body the truth mechanizes); ``dtheta_v``/``dvel_v`` ``(n, 3)`` are the true increments (rad,
    m/s) over ``(t_{k-1}, t_k]`` in the vehicle frame v (FRD). The IMU frame b is v turned by the IMU's
    mounting, which the sample stream applies (:class:`~inssim_ros.core.sample_stream.SampleStream`).
    """

    epoch: np.ndarray  # (n,) int64
    time_s: np.ndarray  # (n,)
    nav: NavSolution
    dtheta_v: np.ndarray
    dvel_v: np.ndarray

    def __len__(self) -> int:
        return self.epoch.shape[0]


# Kinematic oscillation rows (TruthTables.oscillations):
OSCILLATION_COLUMNS = 4  # target, amplitude (rad, m/s or m), omega (rad/s), phase (rad)
# Panel length times the fastest oscillation's angular frequency: the 3-point rule's relative error on a
# sinusoid is then (h w)^6 / 2016000 < 1e-14.
MAX_PANEL_PHASE_RAD = 0.05
_HEAVE = int(Oscillation.HEAVE)
_ROLL = int(Oscillation.ROLL)
_PITCH = int(Oscillation.PITCH)
_SURGE = int(Oscillation.SURGE)


class TruthTables(NamedTuple):
    """What the truth kernels read of a scenario."""

    profile: ProfileKernelTables  # the motion segments (ProfileTable.kernel_tables)
    oscillations: np.ndarray  # (m, OSCILLATION_COLUMNS) sway and kinematic vibration rows
    gravity: np.ndarray  # the gravity model (GravityModel.array; the same the mechanization state carries)
    max_panel_s: float  # the longest Gauss-Legendre panel of the interval integrals


class Reference(NamedTuple):
    """What the quadrature of an interval needs of the state at its start (the position along the interval is
    advanced from it)."""

    time_s: float
    sin_lat: float
    cos_lat: float
    height_m: float
    velocity_n: tuple[float, float, float]
    meridian_m: float  # meridian radius of curvature M


@jit_inline
def oscillation_at(tables, t):
    """The kinematic oscillations (``tables.oscillations``) at ``t``: Euler-angle offsets and their rates,
    surge (speed, acceleration) and heave (n-frame down velocity, acceleration)."""
    d_roll = d_pitch = d_yaw = d_roll_rate = d_pitch_rate = d_yaw_rate = 0.0
    d_speed = d_accel = heave_velocity = heave_accel = 0.0
    rows = tables.oscillations
    for row in range(rows.shape[0]):
        target = int(rows[row, 0])
        amplitude, omega, phase = rows[row, 1], rows[row, 2], rows[row, 3]
        value = amplitude * math.sin(omega * t + phase)
        rate = amplitude * omega * math.cos(omega * t + phase)
        if target == _HEAVE:
            heave_velocity += rate
            heave_accel -= omega * omega * value
        elif target == _SURGE:
            d_speed += value
            d_accel += rate
        elif target == _ROLL:
            d_roll += value
            d_roll_rate += rate
        elif target == _PITCH:
            d_pitch += value
            d_pitch_rate += rate
        else:
            d_yaw += value
            d_yaw_rate += rate
    return (d_roll, d_pitch, d_yaw, d_roll_rate, d_pitch_rate, d_yaw_rate, d_speed, d_accel, heave_velocity,
            heave_accel)


@jit_inline
def body_and_path(tables, piece, t):
    """The body attitude and rate (path attitude + angle oscillations) and the path's velocity and acceleration
    in n: ``(C_b^n, w_nb^b, v^n, dv^n/dt)``. The vehicle moves along the x axis of the *path* frame (the
    segments' attitude); sway and kinematic vibration turn the body about it without steering the path."""
    accel, speed, roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate = motion_at(tables.profile, piece, t)
    mat_path, w_path = dcm_and_body_rate_from_euler(roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate)
    heave_velocity = 0.0
    heave_accel = 0.0
    mat_nb, w_nb_b = mat_path, w_path
    if tables.oscillations.shape[0] > 0:
        (d_roll, d_pitch, d_yaw, d_roll_rate, d_pitch_rate, d_yaw_rate, d_speed, d_accel, heave_velocity,
         heave_accel) = oscillation_at(tables, t)
        speed += d_speed
        accel += d_accel
        mat_nb, w_nb_b = dcm_and_body_rate_from_euler(roll + d_roll, pitch + d_pitch, yaw + d_yaw,
                                                      roll_rate + d_roll_rate, pitch_rate + d_pitch_rate,
                                                      yaw_rate + d_yaw_rate)
    accel_path = (accel, w_path[2] * speed, -w_path[1] * speed)  # [a_x, 0, 0] + w x [v, 0, 0] in the path frame
    velocity_n = (mat_path[0] * speed, mat_path[3] * speed, mat_path[6] * speed + heave_velocity)
    accel_n = dcm_rotate(mat_path, accel_path)
    return mat_nb, w_nb_b, velocity_n, (accel_n[0], accel_n[1], accel_n[2] + heave_accel)


@jit
def initial_motion(tables):
    """``(v^n, roll, pitch, yaw)`` of the body at t = 0 (a cached kernel: calling the inlined helpers from Python
    would compile them in every process)."""
    velocity_n = body_and_path(tables, 0, 0.0)[2]
    motion = motion_at(tables.profile, 0, 0.0)
    offsets = oscillation_at(tables, 0.0)
    return velocity_n, motion[2] + offsets[0], motion[3] + offsets[1], motion[4] + offsets[2]


@jit
def _rates_at(tables, piece, t, reference):
    """True ``(w_ib^b, f^b, v^n)`` at time ``t``; position advanced from the :class:`Reference` state."""
    mat_nb, w_nb_b, velocity_n, accel_n = body_and_path(tables, piece, t)

    # Position at t by the trapezoid rule from the reference (its error is far below what it feeds: g, w_ie, w_en).
    elapsed = t - reference.time_s
    velocity_ref, height_ref = reference.velocity_n, reference.height_m
    dlat = 0.5 * (velocity_ref[0] + velocity_n[0]) * elapsed / (reference.meridian_m + height_ref)
    height = height_ref - 0.5 * (velocity_ref[2] + velocity_n[2]) * elapsed
    cos_dlat = 1.0 - 0.5 * dlat * dlat  # |dlat| < 1e-6 rad: exact to rounding
    sin_lat = reference.sin_lat * cos_dlat + reference.cos_lat * dlat
    cos_lat = reference.cos_lat * cos_dlat - reference.sin_lat * dlat

    meridian, prime_vertical = radii_of_curvature(sin_lat)
    w_ie = earth_rate_n(sin_lat, cos_lat)
    w_en = transport_rate_n(velocity_n, sin_lat, cos_lat, meridian, prime_vertical, height)
    w_ib_b = add(w_nb_b, dcm_transpose_rotate(mat_nb, add(w_ie, w_en)))
    coriolis = cross((2.0 * w_ie[0] + w_en[0], 2.0 * w_ie[1] + w_en[1], 2.0 * w_ie[2] + w_en[2]), velocity_n)
    gravity = gravity_of_model(tables.gravity, sin_lat, height)
    # f^b = C_n^b (dv^n/dt + (2 w_ie + w_en) x v - g^n)
    f_b = dcm_transpose_rotate(mat_nb, (accel_n[0] + coriolis[0], accel_n[1] + coriolis[1],
                                        accel_n[2] + coriolis[2] - gravity))
    return w_ib_b, f_b, velocity_n


@jit
def _angular_rates(tables, pieces, times, lat, height, velocity_n, out):
    """Exact ``w_ib^b`` at ``times`` (in table pieces ``pieces``) at the given positions and velocities."""
    for row in range(times.shape[0]):
        mat_nb, w_nb_b, _, _ = body_and_path(tables, pieces[row], times[row])
        sin_lat, cos_lat = math.sin(lat[row]), math.cos(lat[row])
        meridian, prime_vertical = radii_of_curvature(sin_lat)
        velocity = (velocity_n[row, 0], velocity_n[row, 1], velocity_n[row, 2])
        w_in = add(earth_rate_n(sin_lat, cos_lat),
                   transport_rate_n(velocity, sin_lat, cos_lat, meridian, prime_vertical, height[row]))
        w_ib_b = add(w_nb_b, dcm_transpose_rotate(mat_nb, w_in))
        for i in range(3):
            out[row, i] = w_ib_b[i]


@jit
def _profile_velocities(tables, pieces, times, out):
    """The profile's ``v^n`` at ``times`` (in table pieces ``pieces``)."""
    for row in range(times.shape[0]):
        velocity = body_and_path(tables, pieces[row], times[row])[2]
        for i in range(3):
            out[row, i] = velocity[i]


@jit
def _gauss_panel(tables, piece, mid, half, reference):
    """3-point Gauss-Legendre integrals of ``w_ib^b`` and ``f^b`` over ``[mid - half, mid + half]``."""
    dtheta = (0.0, 0.0, 0.0)
    dvel = (0.0, 0.0, 0.0)
    for offset, weight in ((-_GAUSS_NODE, _GAUSS_WEIGHT_OUTER), (0.0, _GAUSS_WEIGHT_CENTER),
                           (_GAUSS_NODE, _GAUSS_WEIGHT_OUTER)):
        w, f, _ = _rates_at(tables, piece, mid + offset * half, reference)
        scale_ = weight * half
        dtheta = (dtheta[0] + w[0] * scale_, dtheta[1] + w[1] * scale_, dtheta[2] + w[2] * scale_)
        dvel = (dvel[0] + f[0] * scale_, dvel[1] + f[1] * scale_, dvel[2] + f[2] * scale_)
    return dtheta, dvel


@jit
def _integrate_smooth(tables, piece, t_start, length, reference):
    """Integrals of ``w_ib^b`` and ``f^b`` over ``[t_start, t_start + length]`` inside one piece, in equal
    Gauss-Legendre panels no longer than ``tables.max_panel_s`` (:data:`MAX_QUADRATURE_PANEL_S`, shorter with fast
    kinematic oscillations)."""
    max_panel = tables.max_panel_s
    if length <= max_panel:
        return _gauss_panel(tables, piece, t_start + 0.5 * length, 0.5 * length, reference)
    panels = math.ceil(length / max_panel)
    half = 0.5 * length / panels
    dtheta = (0.0, 0.0, 0.0)
    dvel = (0.0, 0.0, 0.0)
    for panel in range(panels):
        d_theta, d_vel = _gauss_panel(tables, piece, t_start + (2 * panel + 1) * half, half, reference)
        dtheta = add(dtheta, d_theta)
        dvel = add(dvel, d_vel)
    return dtheta, dvel


@jit
def _reference(state, time_s):
    """The :class:`Reference` of ``state`` at ``time_s`` (an interval's start)."""
    q_ne, height, velocity = current_position_velocity(state)
    sin_lat, cos_lat = sin_cos_lat_from_quat_ne(q_ne)
    meridian, _ = radii_of_curvature(sin_lat)
    return Reference(time_s, sin_lat, cos_lat, height, velocity, meridian)


@jit
def _piece_at(boundaries, piece, t):
    """The profile piece ``t`` lies in, searched forward from ``piece`` (a piece starts at its boundary)."""
    while boundaries[piece + 1] <= t:
        piece += 1
    return piece


@jit
def _sub_interval(boundaries, piece, t_a, dt, start, consumed):
    """``(length, last)`` of the stretch of ``(t_a, t_a + dt]`` from ``start`` to the end of ``piece`` or of the
    interval. The lengths add up to ``dt`` itself (the last one is what is left of it), not to a difference of
    absolute times; only the split points use ``t``."""
    last = boundaries[piece + 1] - t_a >= dt
    return (dt - consumed if last else boundaries[piece + 1] - start), last


@jit
def _increments(tables, piece, t_a, dt, state):
    """True increments over ``(t_a, t_a + dt]`` from the state at ``t_a``; returns them and the piece at the end.

    The stretches between profile pieces come from :func:`_sub_interval`: their lengths add up to ``dt`` itself,
    not to a difference of absolute times (whose rounding, eps * t, would reach 1e-8 of the increments in a day).
    """
    boundaries = tables.profile.boundaries_s
    reference = _reference(state, t_a)
    piece = _piece_at(boundaries, piece, t_a)
    dtheta = (0.0, 0.0, 0.0)
    dvel = (0.0, 0.0, 0.0)
    start = t_a
    consumed = 0.0
    while True:
        length, last = _sub_interval(boundaries, piece, t_a, dt, start, consumed)
        d_theta, d_vel = _integrate_smooth(tables, piece, start, length, reference)
        dtheta = add(dtheta, d_theta)
        dvel = add(dvel, d_vel)
        if last:
            break
        consumed += length
        start = boundaries[piece + 1]
        piece += 1
    return dtheta, dvel, piece


@jit
def _prime_state(tables, state, rate_hz):
    """Fill the state's "previous" terms with the motion over ``(-dt, 0]`` (the first piece continued back)."""
    dt = 1.0 / rate_hz
    reference = _reference(state, 0.0)
    dtheta, dvel = _integrate_smooth(tables, 0, -dt, dt, reference)
    _, _, velocity_before = _rates_at(tables, 0, -dt, reference)
    set_previous_terms(state, velocity_before, dtheta, dvel)


@jit
def _generate_block(tables, state, cursor, first_epoch, rate_hz, lat_lon_h, velocity_n, quat_nb, dtheta_b, dvel_b):
    """Epochs ``first_epoch ..`` (one per output row): increments, then one mechanization step each."""
    dt = 1.0 / rate_hz
    piece = cursor[0]
    for row in range(lat_lon_h.shape[0]):
        epoch = first_epoch + row
        dtheta, dvel, piece = _increments(tables, piece, (epoch - 1) / rate_hz, dt, state)
        mechanization_step(state, dtheta, dvel, dt)
        store_state(state, row, lat_lon_h, velocity_n, quat_nb)
        for i in range(3):
            dtheta_b[row, i] = dtheta[i]
            dvel_b[row, i] = dvel[i]
    cursor[0] = piece


@jit
def body_attitude_at(tables, piece, t):
    """``q_b^n`` of the body at ``t`` from the profile itself (path angles plus angle oscillations)."""
    motion = motion_at(tables.profile, piece, t)
    roll, pitch, yaw = motion[2], motion[3], motion[4]
    if tables.oscillations.shape[0] > 0:
        offsets = oscillation_at(tables, t)
        roll, pitch, yaw = roll + offsets[0], pitch + offsets[1], yaw + offsets[2]
    return quat_from_euler(roll, pitch, yaw)


@jit
def _position_rates(tables, piece, s, t_a, lat_a, height_a, velocity_a, lat_rate_a, meridian_a):
    """``(dlat/dt, dlon/dt, dh/dt)`` at ``s`` (SPEC section 4, exact truth): the profile's velocity there, and the
    position there predicted from ``t_a`` by the trapezoid rule (its error, ~v' dt^2 / R, moves the radii of
    curvature by 1e-19 of themselves); ``lat_rate_a``, ``meridian_a``: dlat/dt and M at ``t_a``."""
    velocity = body_and_path(tables, piece, s)[2]
    elapsed = s - t_a
    lat = lat_a + 0.5 * elapsed * (lat_rate_a + velocity[0] / (meridian_a + height_a))
    height = height_a - 0.5 * elapsed * (velocity_a[2] + velocity[2])
    sin_lat = math.sin(lat)
    meridian, prime_vertical = radii_of_curvature(sin_lat)
    return (velocity[0] / (meridian + height), velocity[1] / ((prime_vertical + height) * math.cos(lat)),
            -velocity[2])


@jit
def _position_change(tables, piece, t_a, dt, lat_a, height_a, velocity_a):
    """``(dlat, dlon, dh)`` over ``(t_a, t_a + dt]``: 3-point Gauss-Legendre on the increments' panels (split at
    the profile's pieces, no longer than ``tables.max_panel_s``), exact to rounding for these smooth integrands."""
    boundaries = tables.profile.boundaries_s
    max_panel = tables.max_panel_s
    meridian_a, _ = radii_of_curvature(math.sin(lat_a))
    lat_rate_a = velocity_a[0] / (meridian_a + height_a)
    piece = _piece_at(boundaries, piece, t_a)
    change = (0.0, 0.0, 0.0)
    start = t_a
    consumed = 0.0
    while True:
        length, last = _sub_interval(boundaries, piece, t_a, dt, start, consumed)
        panels = 1 if length <= max_panel else math.ceil(length / max_panel)
        half = 0.5 * length / panels
        for panel in range(panels):
            mid = start + (2 * panel + 1) * half
            for offset, weight in ((-_GAUSS_NODE, _GAUSS_WEIGHT_OUTER), (0.0, _GAUSS_WEIGHT_CENTER),
                                   (_GAUSS_NODE, _GAUSS_WEIGHT_OUTER)):
                rates = _position_rates(tables, piece, mid + offset * half, t_a, lat_a, height_a, velocity_a,
                                        lat_rate_a, meridian_a)
                change = add(change, (rates[0] * weight * half, rates[1] * weight * half, rates[2] * weight * half))
        if last:
            break
        consumed += length
        start = boundaries[piece + 1]
        piece += 1
    return change


@jit
def _compensated_add(total, carry, value):
    """Kahan summation: ``(total + value, new carry)``, so a day of 1e-7 rad steps keeps every bit of latitude."""
    y = value - carry
    t = total + y
    return t, (t - total) - y


@jit
def _generate_exact_block(tables, state, position, cursor, first_epoch, rate_hz, lat_lon_h, velocity_n, quat_nb,
                          dtheta_b, dvel_b):
    """``truth.method: exact``: epochs ``first_epoch ..``, each the exact increments from the exact state at the
    interval start, then the exact state at its end: attitude and velocity from the profile, position by
    quadrature of the navigation equations. ``position`` = [lat, lon, h, and their Kahan carries]."""
    dt = 1.0 / rate_hz
    piece = cursor[0]
    for row in range(lat_lon_h.shape[0]):
        epoch = first_epoch + row
        t_a = (epoch - 1) / rate_hz
        dtheta, dvel, piece_end = _increments(tables, piece, t_a, dt, state)
        change = _position_change(tables, piece, t_a, dt, position[0], position[2],
                                  current_position_velocity(state)[2])
        for i in range(3):
            position[i], position[3 + i] = _compensated_add(position[i], position[3 + i], change[i])
        piece = piece_end
        t_b = epoch / rate_hz
        velocity = body_and_path(tables, piece, t_b)[2]
        quat = body_attitude_at(tables, piece, t_b)
        set_navigation(state, quat_ne_from_geodetic(position[0], position[1]), position[2], velocity, quat)
        for i in range(4):
            quat_nb[row, i] = quat[i]
        for i in range(3):
            velocity_n[row, i] = velocity[i]
            lat_lon_h[row, i] = position[i]
            dtheta_b[row, i] = dtheta[i]
            dvel_b[row, i] = dvel[i]
    cursor[0] = piece


def last_epoch_of(duration_s: float, imu_rate_hz: float) -> int:
    """The last IMU epoch ``k`` with ``k / imu_rate_hz`` at or before ``duration_s`` (to :data:`EPOCH_COUNT_SLACK`)."""
    return math.floor(duration_s * imu_rate_hz * (1.0 + EPOCH_COUNT_SLACK))


class EpochStream(ABC):
    """What every truth stream shares: the IMU epoch grid, the chunk loop, a primed mechanizer.

    Epochs are ``t_k = k / imu_rate_hz`` for ``k = 0 .. last_epoch``, the last one at or before the
    end of the input; ``unsampled_tail_s`` is what is left after it (non-zero when the duration is
    not a whole number of intervals). Subclasses set ``initial`` and give the state at t = 0
    (:meth:`_start`) and how a block of epochs is filled (:meth:`_fill`).
    """

    initial: NavState

    def __init__(self, scenario: Scenario, *, imu_rate_hz: float | None, duration_s: float, input_name: str) -> None:
        rate = float(scenario.imu_rate_hz if imu_rate_hz is None else imu_rate_hz)
        if not (rate > 0.0 and math.isfinite(rate)):
            raise ValueError(f"the IMU rate must be a positive number of Hz, got {imu_rate_hz}")
        problem = violation(Bound.IMU_RATE, rate)
        if problem is not None:
            raise ValueError(f"the IMU rate {problem}")
        self.scenario = scenario
        self.imu_rate_hz = rate
        self.imu_interval_s = 1.0 / rate
        self.duration_s = duration_s
        self._input_name = input_name
        self.last_epoch = last_epoch_of(duration_s, rate)
        if self.last_epoch < 1:
            raise ValueError(f"the {input_name} lasts {duration_s} s, shorter than one IMU interval "
                             f"({self.imu_interval_s} s)")
        tail_s = duration_s - self.last_epoch / rate
        self.unsampled_tail_s = tail_s if tail_s > EPOCH_COUNT_SLACK * duration_s else 0.0

    @property
    def epoch_count(self) -> int:
        """Number of truth epochs, including t = 0."""
        return self.last_epoch + 1

    def notes(self) -> list[str]:
        """What the user should know about this run."""
        if self.unsampled_tail_s == 0.0:
            return []
        return [f"the {self._input_name} lasts {self.duration_s} s; the last {self.unsampled_tail_s:.6g} s are "
                "after the last IMU epoch and are not sampled"]

    @abstractmethod
    def _start(self) -> tuple[np.ndarray, object]:
        """The mechanization state at t = 0 and whatever else a pass over the epochs carries."""

    @abstractmethod
    def _fill(self, state: np.ndarray, carried: object, epochs: np.ndarray, lat_lon_h: np.ndarray,
              velocity_n: np.ndarray, quat_nb: np.ndarray, dtheta_v: np.ndarray, dvel_v: np.ndarray) -> None:
        """Advance ``state`` over ``epochs`` (consecutive), writing one row per epoch."""

    def angular_rate_v(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray) -> np.ndarray:
        """``w_iv^v`` ``(n, 3)`` at ``epochs`` (truth ``nav``, increments ``dtheta_v`` of the intervals ending
        there). Here the mean rate of the interval ending at each epoch, off by ``|dw/dt| dt / 2``; streams
        that know the motion in closed form give it exactly."""
        return dtheta_v * self.imu_rate_hz

    def twist_v(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The vehicle's twist in its own frame at ``epochs``: velocity ``C_n^v v^n`` and the angular rate
        relative to the navigation frame, ``w_nv^v = w_iv^v - C_n^v (w_ie^n + w_en^n)`` (SPEC section 3), each
        ``(n, 3)`` (m/s, rad/s; FRD)."""
        mat_nv = dcm_from_quat_array(nav.quat_nb)
        velocity_v = np.einsum("nji,nj->ni", mat_nv, nav.velocity_n)
        w_ie_n, w_en_n = rotation_rates_n_array(nav.lat_rad, nav.height_m, nav.velocity_n)
        rate_nv_v = self.angular_rate_v(epochs, nav, dtheta_v) - np.einsum("nji,nj->ni", mat_nv, w_ie_n + w_en_n)
        return velocity_v, rate_nv_v

    def mechanizer(self) -> Mechanizer:
        """A :class:`Mechanizer` in the stream's state at t = 0 (including the motion just before it):
        fed the stream's increments, it reproduces a mechanized truth bit for bit (an exact truth, by design,
        only to the two-sample algorithm's own error)."""
        mechanizer = Mechanizer(self.initial, imu_interval_s=self.imu_interval_s, gravity=self.scenario.gravity)
        mechanizer.state[:] = self._start()[0]
        return mechanizer

    def chunks(self, *, chunk_size: int = DEFAULT_CHUNK_SIZE) -> Iterator[TruthChunk]:
        """Epochs 1 .. last_epoch in chunks of at most ``chunk_size`` (the state at t = 0 is ``initial``)."""
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        state, carried = self._start()
        first = 1
        while first <= self.last_epoch:
            epochs = np.arange(first, min(first + chunk_size, self.last_epoch + 1), dtype=np.int64)
            n = epochs.shape[0]
            lat_lon_h, velocity_n, quat_nb = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
            dtheta_v, dvel_v = np.empty((n, 3)), np.empty((n, 3))
            self._fill(state, carried, epochs, lat_lon_h, velocity_n, quat_nb, dtheta_v, dvel_v)
            yield TruthChunk(epoch=epochs, time_s=epochs / self.imu_rate_hz,
                             nav=solution_from_arrays(lat_lon_h, velocity_n, quat_nb), dtheta_v=dtheta_v,
                             dvel_v=dvel_v)
            first += n


class TruthStream(EpochStream):
    """The truth of a motion-segment scenario as a stream of chunks.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario with motion segments.
    imu_rate_hz : float, optional
        Overrides the scenario's IMU rate.
    """

    def __init__(self, scenario: Scenario, *, imu_rate_hz: float | None = None) -> None:
        super().__init__(scenario, imu_rate_hz=imu_rate_hz, duration_s=scenario.profile.duration_s,
                         input_name="motion")
        oscillations = np.array(scenario.oscillations, dtype=np.float64).reshape(-1, OSCILLATION_COLUMNS)
        fastest = float(np.max(np.abs(oscillations[:, 2]), initial=0.0))
        max_panel = MAX_QUADRATURE_PANEL_S if fastest == 0.0 else min(MAX_QUADRATURE_PANEL_S,
                                                                       MAX_PANEL_PHASE_RAD / fastest)
        self._tables = TruthTables(profile=scenario.profile.kernel_tables(), oscillations=oscillations,
                                   gravity=scenario.gravity.array, max_panel_s=max_panel)
        velocity_n, roll, pitch, yaw = initial_motion(self._tables)
        self.initial = NavState(
            lat_rad=scenario.initial.lat_rad,
            lon_rad=scenario.initial.lon_rad,
            height_m=scenario.initial.height_m,
            velocity_n=np.array(velocity_n),
            quat_nb=np.array(quat_from_euler(roll, pitch, yaw)),
        )

    def angular_rate_v(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray) -> np.ndarray:
        """Exact ``w_iv^v`` ``(n, 3)`` at ``epochs`` from the motion and the truth ``nav`` there."""
        times = epochs / self.imu_rate_hz
        pieces = np.searchsorted(self._tables.profile.boundaries_s, times, side="right") - 1
        out = np.empty((times.shape[0], 3))
        _angular_rates(self._tables, pieces.astype(np.int64), times, nav.lat_rad, nav.height_m,
                       np.ascontiguousarray(nav.velocity_n), out)
        return out

    def profile_velocity_n(self, times_s: np.ndarray) -> np.ndarray:
        """The motion's own NED velocity ``(n, 3)`` at ``times_s`` (within the scenario), from the closed-form
        profile (what ``truth.method: exact`` integrates into position)."""
        times = np.ascontiguousarray(times_s, dtype=np.float64)
        boundaries = self._tables.profile.boundaries_s
        pieces = np.clip(np.searchsorted(boundaries, times, side="right") - 1, 0, len(boundaries) - 2)
        out = np.empty((times.shape[0], 3))
        _profile_velocities(self._tables, pieces.astype(np.int64), times, out)
        return out

    def notes(self) -> list[str]:
        """Jumps in the motion, and time not sampled."""
        return [f"discontinuous motion at {join.describe()}" for join in self.scenario.profile.joins] + super().notes()

    def _start(self) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
        state = make_state(self.initial, gravity=self.scenario.gravity)
        _prime_state(self._tables, state, self.imu_rate_hz)
        position = np.array([self.initial.lat_rad, self.initial.lon_rad, self.initial.height_m, 0.0, 0.0, 0.0])
        return state, (np.zeros(1, dtype=np.int64), position)  # the profile piece the pass is in; exact position

    def _fill(self, state, carried, epochs, lat_lon_h, velocity_n, quat_nb, dtheta_v, dvel_v) -> None:
        cursor, position = carried
        if self.scenario.truth_method is TruthMethod.EXACT:
            _generate_exact_block(self._tables, state, position, cursor, int(epochs[0]), self.imu_rate_hz, lat_lon_h,
                                  velocity_n, quat_nb, dtheta_v, dvel_v)
        else:
            _generate_block(self._tables, state, cursor, int(epochs[0]), self.imu_rate_hz, lat_lon_h, velocity_n,
                            quat_nb, dtheta_v, dvel_v)
