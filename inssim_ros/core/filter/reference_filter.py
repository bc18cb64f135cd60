"""The reference GNSS/INS filter: a loosely coupled error-state EKF with 21 states (docs/reference_filter.md).

Error state ``dx`` (estimate minus truth for the navigation states, residual error of the compensated
measurement for the sensor states; the usual convention of open-source GNSS/INS filters):

====================  =========  ===========================================================
states                unit       meaning
====================  =========  ===========================================================
``POSITION``          m          NED position error of the IMU point
``VELOCITY``          m/s        NED velocity error
``ATTITUDE``          rad        ``phi``: ``C_b^n(estimated) = (I - [phi x]) C_b^n``
``GYRO_BIAS``         rad/s      compensated rate = true rate + ``dbg`` + ``diag(w) dsg``
``ACCEL_BIAS``        m/s^2      compensated specific force = true + ``dba`` + ``diag(f) dsa``
``GYRO_SCALE``        1          (fraction)
``ACCEL_SCALE``       1          (fraction)
====================  =========  ===========================================================

The navigation state is propagated by the project's own mechanization (SPEC section 3,
:func:`~inssim_ros.core.nav.mechanization.mechanization_step`) with the increments compensated by the estimated
sensor errors, ``(dtheta - b_g dt) / (1 + s_g)`` (the inverse of the measurement model of SPEC section 6).
The covariance follows the first-order error model of the NED mechanization (Shin 2005, chapter 2;
Groves 2013, section 14.2) with ``Phi = I + F dt`` per IMU interval. The sensor errors are first-order
Gauss-Markov states with correlation time ``T`` (``F = -1/T``; ``T = inf``: random constant plus random walk).
A GNSS fix updates the antenna position (lever arm ``l^b``); its velocity, if used, the antenna velocity
``v + C_b^n (w_ib^b x l^b) - w_ie^n x C_b^n l^b``. After every update the error state is fed back and reset.

Vehicle aiding (options, :class:`VehicleAiding`, :class:`HeadingAiding`):

- wheel odometer: the forward (vehicle x) component of the contact point's velocity,
  ``C_b^v [C_n^b v^n + (w_ib^b - C_n^b w_ie^n) x l^b]`` (``l^b = C_v^b l^v``), against the measured speed;
- non-holonomic constraint (NHC): the lateral and vertical components of the vehicle point's velocity in the
  vehicle frame, ``C_b^v C_n^b v^n``, are zero (a wheeled vehicle does not slide sideways or jump), with the
  constraint's own 1-sigma; applied at the odometer's epochs;
- dual-antenna heading: the azimuth ``atan2(b_E, b_N)`` of the baseline ``b^n = C_b^n b^b`` against the measured
  heading (innovation wrapped to (-pi, pi]).

Their Jacobians for ``dx`` (estimate minus truth): velocity ``C_b^v C_n^b``; attitude ``-C_b^v C_n^b [v^n x]``
(``C_n^b,est = C_n^b (I + [phi x])``); gyro bias ``-C_b^v [l^b x]`` and scale ``-C_b^v [l^b x] diag(w)``; heading
``g^T [b^n x]`` with ``g = [-b_E, b_N, 0] / (b_N^2 + b_E^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from inssim_ros.core._jit import jit, jit_inline
from inssim_ros.core.nav.attitude import cross, dcm_from_quat, quat_from_rotvec, quat_mul, quat_renormalize
from inssim_ros.core.nav.earth import (
    DEFAULT_GRAVITY,
    EARTH_RATE_RADPS,
    ECCENTRICITY_SQ,
    GRAVITY_MODEL_SIZE,
    GravityModel,
    geodetic_from_quat_ne,
    gravity_of_model,
    quat_ne_from_geodetic,
    radii_of_curvature,
)
from inssim_ros.core.nav.mechanization import GRAVITY_START, NavSolution, NavState, make_state, mechanization_step

STATE_COUNT = 21
POSITION, VELOCITY, ATTITUDE = slice(0, 3), slice(3, 6), slice(6, 9)
GYRO_BIAS, ACCEL_BIAS, GYRO_SCALE, ACCEL_SCALE = slice(9, 12), slice(12, 15), slice(15, 18), slice(18, 21)
_P, _V, _A, _BG, _BA, _SG, _SA = 0, 3, 6, 9, 12, 15, 18
# Sensor-error estimate vector: gyro bias, accel bias, gyro scale, accel scale (3 each).
SENSOR_ERROR_COUNT = 12
MIN_GNSS_STD_M = 1e-3  # a receiver reporting 0 (noise-free data) is taken at 1 mm, so the update stays defined
MIN_GNSS_VELOCITY_STD_MPS = 1e-3
MIN_SPEED_STD_MPS = 1e-3  # noise-free odometer data is taken at 1 mm/s, as a noise-free fix at 1 mm
MIN_HEADING_STD_RAD = 1e-5


def _f_pattern() -> tuple[np.ndarray, np.ndarray]:
    """Row and column of every entry of F that can be non-zero (the covariance products skip the rest)."""
    mask = np.zeros((STATE_COUNT, STATE_COUNT), dtype=bool)
    for row, col in ((_P, _P), (_P, _V), (_V, _P), (_V, _V), (_V, _A), (_V, _BA), (_V, _SA), (_A, _P), (_A, _V),
                     (_A, _A), (_A, _BG), (_A, _SG)):
        mask[row:row + 3, col:col + 3] = True
    for first in (_BG, _BA, _SG, _SA):
        mask[first:first + 3, first:first + 3] |= np.eye(3, dtype=bool)
    rows, cols = np.nonzero(mask)
    return rows.astype(np.int64), cols.astype(np.int64)


@dataclass(frozen=True)
class SensorNoise:
    """One triad's error model as the filter sees it, SI per axis ``(3,)``.

    ``white_density``: rad/s/sqrt(Hz) or m/s^2/sqrt(Hz); ``bias_sigma``: initial 1-sigma of the bias;
    ``bias_density``: spectral density of the bias' driving noise (per s^(3/2)); ``bias_correlation_time_s``
    (inf: no decay); the same for the scale factor (fraction).
    """

    white_density: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bias_sigma: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bias_density: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bias_correlation_time_s: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    scale_sigma: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale_density: np.ndarray = field(default_factory=lambda: np.zeros(3))
    scale_correlation_time_s: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))


@dataclass(frozen=True)
class VehicleAiding:
    """The wheel odometer and the non-holonomic constraint: the IMU mounting ``C_b^v``, the contact point ``l^b``
    (m), the speed's 1-sigma (m/s; used when ``use_odometer``), the constraint's (m/s; 0: no constraint)."""

    mat_bv: np.ndarray = field(default_factory=lambda: np.eye(3))
    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    speed_std_mps: float = 0.05
    use_odometer: bool = True
    nhc_std_mps: float = 0.1


@dataclass(frozen=True)
class HeadingAiding:
    """The dual-antenna heading: the baseline ``b^b`` (m, IMU frame) and the heading's 1-sigma (rad)."""

    baseline_b_m: np.ndarray
    heading_std_rad: float


@dataclass(frozen=True)
class FilterSettings:
    """Everything the filter is configured with (SI); the initial 1-sigma of the navigation states are
    ``initial_position_std_m`` (NED), ``initial_velocity_std_mps``, ``initial_attitude_std_rad`` (about n)."""

    gyro: SensorNoise
    accel: SensorNoise
    lever_arm_b_m: np.ndarray
    use_velocity: bool = True
    initial_position_std_m: np.ndarray = field(default_factory=lambda: np.full(3, 1e-3))
    initial_velocity_std_mps: np.ndarray = field(default_factory=lambda: np.full(3, 1e-4))
    initial_attitude_std_rad: np.ndarray = field(default_factory=lambda: np.full(3, math.radians(1e-4)))
    gravity: GravityModel = DEFAULT_GRAVITY  # the filter's normal gravity (the run's, for the reference filter)
    vehicle: VehicleAiding | None = None  # odometer and NHC updates (None: none)
    heading: HeadingAiding | None = None  # dual-antenna heading updates (None: none)

    def initial_covariance(self) -> np.ndarray:
        """``P0`` (21, 21), diagonal."""
        sigma = np.concatenate([self.initial_position_std_m, self.initial_velocity_std_mps,
                                self.initial_attitude_std_rad, self.gyro.bias_sigma, self.accel.bias_sigma,
                                self.gyro.scale_sigma, self.accel.scale_sigma])
        return np.diag(sigma**2)

    def kernel_tables(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(decay_rates (12,), process_variances (21,), per-step sensor-estimate decay (12,))``: ``1/T`` of each
        sensor state, the white-noise variance per step of each state (velocity and attitude in b, from the
        white noise; the sensor states from their driving noise; none on position), and ``exp(-dt/T)``."""
        times = np.concatenate([self.gyro.bias_correlation_time_s, self.accel.bias_correlation_time_s,
                                self.gyro.scale_correlation_time_s, self.accel.scale_correlation_time_s])
        rates = np.where(np.isfinite(times), 1.0 / times, 0.0)
        densities = np.concatenate([self.accel.white_density, self.gyro.white_density, self.gyro.bias_density,
                                    self.accel.bias_density, self.gyro.scale_density, self.accel.scale_density])
        variances = np.concatenate([np.zeros(3), densities**2 * dt])
        return rates, variances, np.exp(-rates * dt)


@jit
def _skew_into(m, row, col, v):
    """Write ``[v x]`` into the 3x3 block of ``m`` at ``(row, col)``."""
    m[row, col + 1] = -v[2]
    m[row, col + 2] = v[1]
    m[row + 1, col] = v[2]
    m[row + 1, col + 2] = -v[0]
    m[row + 2, col] = -v[1]
    m[row + 2, col + 1] = v[0]


@jit
def _fill_f(f, pattern_rows, pattern_cols, lat, height, v, mat_nb, accel_b, rate_b, decay_rates, gravity_model):
    """The error model's F (module docstring) at the previous epoch's state (``gravity_model``: the state's)."""
    for p in range(pattern_rows.shape[0]):
        f[pattern_rows[p], pattern_cols[p]] = 0.0
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    tan_lat = sin_lat / cos_lat
    meridian, prime = radii_of_curvature(sin_lat)
    rm, rn = meridian + height, prime + height
    vn, ve, vd = v[0], v[1], v[2]
    w = EARTH_RATE_RADPS
    g = gravity_of_model(gravity_model, sin_lat, height)
    # position
    f[0, 0] = -vd / rm
    f[0, 2] = vn / rm
    f[1, 0] = ve * tan_lat / rn
    f[1, 1] = -(vd + vn * tan_lat) / rn
    f[1, 2] = ve / rn
    for i in range(3):
        f[i, _V + i] = 1.0
    # velocity
    f[3, 0] = -2.0 * ve * w * cos_lat / rm - ve * ve / (rm * rn * cos_lat * cos_lat)
    f[3, 2] = vn * vd / (rm * rm) - ve * ve * tan_lat / (rn * rn)
    f[4, 0] = 2.0 * w * (vn * cos_lat - vd * sin_lat) / rm + vn * ve / (rm * rn * cos_lat * cos_lat)
    f[4, 2] = (ve * vd + vn * ve * tan_lat) / (rn * rn)
    f[5, 0] = 2.0 * w * ve * sin_lat / rm
    f[5, 2] = -ve * ve / (rn * rn) - vn * vn / (rm * rm) + 2.0 * g / (math.sqrt(meridian * prime) + height)
    f[3, 3] = vd / rm
    f[3, 4] = -2.0 * (w * sin_lat + ve * tan_lat / rn)
    f[3, 5] = vn / rm
    f[4, 3] = 2.0 * w * sin_lat + ve * tan_lat / rn
    f[4, 4] = (vd + vn * tan_lat) / rn
    f[4, 5] = 2.0 * w * cos_lat + ve / rn
    f[5, 3] = -2.0 * vn / rm
    f[5, 4] = -2.0 * (w * cos_lat + ve / rn)
    accel_n = (mat_nb[0] * accel_b[0] + mat_nb[1] * accel_b[1] + mat_nb[2] * accel_b[2],
               mat_nb[3] * accel_b[0] + mat_nb[4] * accel_b[1] + mat_nb[5] * accel_b[2],
               mat_nb[6] * accel_b[0] + mat_nb[7] * accel_b[1] + mat_nb[8] * accel_b[2])
    _skew_into(f, _V, _A, accel_n)
    for i in range(3):
        for j in range(3):
            f[_V + i, _BA + j] = mat_nb[3 * i + j]
            f[_V + i, _SA + j] = mat_nb[3 * i + j] * accel_b[j]
            f[_A + i, _BG + j] = -mat_nb[3 * i + j]
            f[_A + i, _SG + j] = -mat_nb[3 * i + j] * rate_b[j]
    # attitude
    f[6, 0] = -w * sin_lat / rm
    f[6, 2] = ve / (rn * rn)
    f[7, 2] = -vn / (rm * rm)
    f[8, 0] = -w * cos_lat / rm - ve / (rm * rn * cos_lat * cos_lat)
    f[8, 2] = -ve * tan_lat / (rn * rn)
    f[6, 4] = 1.0 / rn
    f[7, 3] = -1.0 / rm
    f[8, 4] = -tan_lat / rn
    w_in = (w * cos_lat + ve / rn, -vn / rm, -w * sin_lat - ve * tan_lat / rn)
    _skew_into(f, _A, _A, (-w_in[0], -w_in[1], -w_in[2]))
    for i in range(12):
        f[_BG + i, _BG + i] = -decay_rates[i]


@jit
def _propagate_covariance(cov, f, fp, work, pattern_rows, pattern_cols, dt, mat_nb, variances):
    """``P = Phi P Phi^T + Qd`` with ``Phi = I + F dt``: ``P + dt (F P + (F P)^T) + dt^2 F P F^T + Qd``."""
    n = cov.shape[0]
    fp[:, :] = 0.0
    for p in range(pattern_rows.shape[0]):
        i, k = pattern_rows[p], pattern_cols[p]
        value = f[i, k]
        if value != 0.0:
            for j in range(n):
                fp[i, j] += value * cov[k, j]
    work[:, :] = 0.0  # F P F^T
    for p in range(pattern_rows.shape[0]):
        j, k = pattern_rows[p], pattern_cols[p]
        value = f[j, k]
        if value != 0.0:
            for i in range(n):
                work[i, j] += fp[i, k] * value
    dt2 = dt * dt
    for i in range(n):
        for j in range(i, n):
            value = cov[i, j] + dt * (fp[i, j] + fp[j, i]) + dt2 * work[i, j]
            cov[i, j] = value
            cov[j, i] = value
    # White noise (``variances`` is indexed by state): velocity (accel) and attitude (gyro) through C_b^n.
    for block in (_V, _A):
        for i in range(3):
            for j in range(3):
                q = 0.0
                for k in range(3):
                    q += mat_nb[3 * i + k] * variances[block + k] * mat_nb[3 * j + k]
                cov[block + i, block + j] += q
    for i in range(_BG, n):
        cov[i, i] += variances[i]


@jit
def _invert_small(a, m):
    """The inverse of the symmetric positive definite ``m x m`` block of ``a`` (Gauss-Jordan, no pivoting
    needed for such a matrix)."""
    work = np.zeros((m, 2 * m))
    for i in range(m):
        for j in range(m):
            work[i, j] = a[i, j]
        work[i, m + i] = 1.0
    for i in range(m):
        pivot = work[i, i]
        for j in range(2 * m):
            work[i, j] /= pivot
        for r in range(m):
            if r != i:
                factor = work[r, i]
                for j in range(2 * m):
                    work[r, j] -= factor * work[i, j]
    return work[:, m:]


@jit_inline
def _product(a, b, rows, columns, inner):
    """``a[:rows, :inner] @ b[:inner, :columns]``, each sum in index order (small matrices of the update)."""
    out = np.zeros((rows, columns))
    for i in range(rows):
        for j in range(columns):
            s = 0.0
            for k in range(inner):
                s += a[i, k] * b[k, j]
            out[i, j] = s
    return out


@jit
def _update(cov, dx, h, dz, r_diag, m):
    """One EKF update with the first ``m`` rows of ``h`` (6, 21), innovation ``dz``, diagonal ``R``; Joseph
    form ``(I - K H) P (I - K H)^T + K R K^T``."""
    n = cov.shape[0]
    ph = _product(cov, h.T, n, m, n)  # P H^T
    innovation_cov = _product(h, ph, m, m, n)
    for a in range(m):
        innovation_cov[a, a] += r_diag[a]
    gain = _product(ph, _invert_small(innovation_cov, m), n, m, m)
    for i in range(n):
        s = 0.0
        for a in range(m):
            s += gain[i, a] * dz[a]
        dx[i] += s
    ikh = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            s = 1.0 if i == j else 0.0
            for a in range(m):
                s -= gain[i, a] * h[a, j]
            ikh[i, j] = s
    left = np.zeros((n, n))  # (I - K H) P
    for i in range(n):
        for k in range(n):
            value = ikh[i, k]
            if value != 0.0:
                for j in range(n):
                    left[i, j] += value * cov[k, j]
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += left[i, k] * ikh[j, k]
            for a in range(m):
                s += gain[i, a] * r_diag[a] * gain[j, a]
            cov[i, j] = s
            cov[j, i] = s


@jit
def _ecef(lat, lon, height):
    sin_lat = math.sin(lat)
    _, prime = radii_of_curvature(sin_lat)
    rho = (prime + height) * math.cos(lat)
    return (rho * math.cos(lon), rho * math.sin(lon), (prime * (1.0 - ECCENTRICITY_SQ) + height) * sin_lat)


@jit
def _ned_of_ecef_offset(lat, lon, d):
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return (-sl * co * d[0] - sl * so * d[1] + cl * d[2], -so * d[0] + co * d[1],
            -cl * co * d[0] - cl * so * d[1] - sl * d[2])


@jit
def _ecef_of_ned(lat, lon, v):
    """``C_n^e v``."""
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    return (-sl * co * v[0] - so * v[1] - cl * co * v[2], -sl * so * v[0] + co * v[1] - cl * so * v[2],
            cl * v[0] - sl * v[2])


@jit
def _gnss_update(nav, errors, cov, dx, h, dz, r_diag, rate_b, lever_b, fix_e, fix_std, velocity, velocity_std,
                 use_velocity):
    """Position (and velocity) of the antenna against a fix, then feedback (module docstring)."""
    lat, lon = geodetic_from_quat_ne((nav[0], nav[1], nav[2], nav[3]))
    height = nav[4]
    mat_nb = dcm_from_quat((nav[11], nav[12], nav[13], nav[14]))
    lever_n = (mat_nb[0] * lever_b[0] + mat_nb[1] * lever_b[1] + mat_nb[2] * lever_b[2],
               mat_nb[3] * lever_b[0] + mat_nb[4] * lever_b[1] + mat_nb[5] * lever_b[2],
               mat_nb[6] * lever_b[0] + mat_nb[7] * lever_b[1] + mat_nb[8] * lever_b[2])
    position = _ecef(lat, lon, height)
    lever_e = _ecef_of_ned(lat, lon, lever_n)
    offset = (position[0] + lever_e[0] - fix_e[0], position[1] + lever_e[1] - fix_e[1],
              position[2] + lever_e[2] - fix_e[2])
    innovation = _ned_of_ecef_offset(lat, lon, offset)
    h[:, :] = 0.0
    m = 3
    for i in range(3):
        h[i, _P + i] = 1.0
        dz[i] = innovation[i]
        r_diag[i] = max(fix_std[i], MIN_GNSS_STD_M) ** 2
    _skew_into(h, 0, _A, lever_n)
    if use_velocity and not math.isnan(velocity[0]):
        w_x_l = cross(rate_b, lever_b)
        w_x_l_n = (mat_nb[0] * w_x_l[0] + mat_nb[1] * w_x_l[1] + mat_nb[2] * w_x_l[2],
                   mat_nb[3] * w_x_l[0] + mat_nb[4] * w_x_l[1] + mat_nb[5] * w_x_l[2],
                   mat_nb[6] * w_x_l[0] + mat_nb[7] * w_x_l[1] + mat_nb[8] * w_x_l[2])
        sin_lat, cos_lat = math.sin(lat), math.cos(lat)
        w_ie = (EARTH_RATE_RADPS * cos_lat, 0.0, -EARTH_RATE_RADPS * sin_lat)
        earth_term = cross(w_ie, lever_n)
        for i in range(3):
            dz[3 + i] = nav[5 + i] + w_x_l_n[i] - earth_term[i] - velocity[i]
            h[3 + i, _V + i] = 1.0
            r_diag[3 + i] = max(velocity_std[i], MIN_GNSS_VELOCITY_STD_MPS) ** 2
        # attitude: [(C (w x l)) x] - [w_ie x][(C l) x]
        skew_wl = np.zeros((3, 3))
        skew_l = np.zeros((3, 3))
        skew_w = np.zeros((3, 3))
        _skew_into(skew_wl, 0, 0, w_x_l_n)
        _skew_into(skew_l, 0, 0, lever_n)
        _skew_into(skew_w, 0, 0, w_ie)
        earth_block = np.zeros((3, 3))
        for i in range(3):
            for j in range(3):
                for k in range(3):
                    earth_block[i, j] += skew_w[i, k] * skew_l[k, j]
        # gyro bias: -C [l x]; gyro scale: -C [l x] diag(w)
        skew_lb = np.zeros((3, 3))
        _skew_into(skew_lb, 0, 0, lever_b)
        for i in range(3):
            for j in range(3):
                h[3 + i, _A + j] = skew_wl[i, j] - earth_block[i, j]
                c_skew = 0.0
                for k in range(3):
                    c_skew += mat_nb[3 * i + k] * skew_lb[k, j]
                h[3 + i, _BG + j] = -c_skew
                h[3 + i, _SG + j] = -c_skew * rate_b[j]
        m = 6
    for i in range(dx.shape[0]):
        dx[i] = 0.0
    _update(cov, dx, h, dz, r_diag, m)
    _feedback(nav, errors, dx, lat, lon)


@jit
def _vehicle_update(nav, errors, cov, dx, h, dz, r_diag, rate_b, mat_bv, lever_b, speed, speed_std, nhc_std):
    """The odometer's speed (unless ``speed`` is NaN) and the NHC (unless ``nhc_std`` is 0), then feedback (module
    docstring)."""
    lat, lon = geodetic_from_quat_ne((nav[0], nav[1], nav[2], nav[3]))
    mat_nb = dcm_from_quat((nav[11], nav[12], nav[13], nav[14]))
    v_n = (nav[5], nav[6], nav[7])
    w_ie = (EARTH_RATE_RADPS * math.cos(lat), 0.0, -EARTH_RATE_RADPS * math.sin(lat))
    v_b = np.zeros(3)
    w_eb = np.zeros(3)
    for i in range(3):
        v_b[i] = mat_nb[i] * v_n[0] + mat_nb[3 + i] * v_n[1] + mat_nb[6 + i] * v_n[2]
        w_eb[i] = rate_b[i] - (mat_nb[i] * w_ie[0] + mat_nb[3 + i] * w_ie[1] + mat_nb[6 + i] * w_ie[2])
    w_x_l = cross((w_eb[0], w_eb[1], w_eb[2]), lever_b)
    skew_v = np.zeros((3, 3))
    _skew_into(skew_v, 0, 0, v_n)
    skew_l = np.zeros((3, 3))
    _skew_into(skew_l, 0, 0, lever_b)
    # Rows of the vehicle-frame velocity: (C_b^v C_n^b) and its products, for each vehicle axis a.
    h[:, :] = 0.0
    m = 0
    first_axis = 0 if not math.isnan(speed) else 1
    last_axis = 3 if nhc_std > 0.0 else 1
    for axis in range(first_axis, last_axis):
        c_row = np.zeros(3)  # row a of C_b^v C_n^b
        for j in range(3):
            for k in range(3):
                c_row[j] += mat_bv[axis, k] * mat_nb[3 * j + k]
        predicted = 0.0
        for k in range(3):
            predicted += mat_bv[axis, k] * (v_b[k] + (w_x_l[k] if axis == 0 else 0.0))
        for j in range(3):
            h[m, _V + j] = c_row[j]
            s = 0.0
            for k in range(3):
                s -= c_row[k] * skew_v[k, j]
            h[m, _A + j] = s
        if axis == 0:  # the lever-arm term: gyro bias and scale
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s -= mat_bv[0, k] * skew_l[k, j]
                h[m, _BG + j] = s
                h[m, _SG + j] = s * rate_b[j]
            dz[m] = predicted - speed
            r_diag[m] = max(speed_std, MIN_SPEED_STD_MPS) ** 2
        else:
            dz[m] = predicted
            r_diag[m] = nhc_std**2
        m += 1
    if m == 0:
        return
    for i in range(dx.shape[0]):
        dx[i] = 0.0
    _update(cov, dx, h, dz, r_diag, m)
    _feedback(nav, errors, dx, lat, lon)


@jit
def _heading_update(nav, errors, cov, dx, h, dz, r_diag, baseline_b, heading, heading_std):
    """The baseline's azimuth against a measured heading, then feedback (module docstring)."""
    lat, lon = geodetic_from_quat_ne((nav[0], nav[1], nav[2], nav[3]))
    mat_nb = dcm_from_quat((nav[11], nav[12], nav[13], nav[14]))
    b_n = (mat_nb[0] * baseline_b[0] + mat_nb[1] * baseline_b[1] + mat_nb[2] * baseline_b[2],
           mat_nb[3] * baseline_b[0] + mat_nb[4] * baseline_b[1] + mat_nb[5] * baseline_b[2],
           mat_nb[6] * baseline_b[0] + mat_nb[7] * baseline_b[1] + mat_nb[8] * baseline_b[2])
    horizontal = b_n[0] * b_n[0] + b_n[1] * b_n[1]
    gradient = (-b_n[1] / horizontal, b_n[0] / horizontal, 0.0)
    skew_b = np.zeros((3, 3))
    _skew_into(skew_b, 0, 0, b_n)
    h[:, :] = 0.0
    for j in range(3):
        h[0, _A + j] = gradient[0] * skew_b[0, j] + gradient[1] * skew_b[1, j] + gradient[2] * skew_b[2, j]
    difference = math.atan2(b_n[1], b_n[0]) - heading
    dz[0] = math.atan2(math.sin(difference), math.cos(difference))
    r_diag[0] = max(heading_std, MIN_HEADING_STD_RAD) ** 2
    for i in range(dx.shape[0]):
        dx[i] = 0.0
    _update(cov, dx, h, dz, r_diag, 1)
    _feedback(nav, errors, dx, lat, lon)


@jit
def _feedback(nav, errors, dx, lat, lon):
    """Apply the estimated error state to the navigation state and the sensor-error estimates."""
    sin_lat = math.sin(lat)
    meridian, prime = radii_of_curvature(sin_lat)
    height = nav[4]
    new_lat = lat - dx[0] / (meridian + height)
    new_lon = lon - dx[1] / ((prime + height) * math.cos(lat))
    q_ne = quat_ne_from_geodetic(new_lat, new_lon)
    for i in range(4):
        nav[i] = q_ne[i]
    nav[4] = height + dx[2]
    for i in range(3):
        nav[5 + i] -= dx[3 + i]
        nav[8 + i] -= dx[3 + i]  # the previous velocity too: the extrapolation sees no jump
    q = quat_renormalize(quat_mul(quat_from_rotvec((dx[6], dx[7], dx[8])), (nav[11], nav[12], nav[13], nav[14])))
    for i in range(4):
        nav[11 + i] = q[i]
    for i in range(12):
        errors[i] += dx[9 + i]


@jit
def _filter_block(nav, errors, cov, f, fp, work, h, dx, dz, r_diag, pattern_rows, pattern_cols, decay_rates,
                  variances, estimate_decay, lever_b, use_velocity, dt, dtheta, dvel, update_rows, fix_e, fix_std,
                  fix_velocity, fix_velocity_std, vehicle_rows, vehicle_speed, mat_bv, odometer_lever_b, speed_std,
                  nhc_std, heading_rows, heading_values, baseline_b, heading_std, out_lat_lon_h, out_velocity, out_quat,
                  out_std, out_attitude_cov, out_errors):
    """Filter ``n`` IMU intervals; ``update_rows``, ``vehicle_rows`` and ``heading_rows`` (each sorted) are the rows
    after which a fix, an odometer speed (NaN: the constraint alone) and a heading are used, in that order."""
    next_update = 0
    next_vehicle = 0
    next_heading = 0
    for k in range(dtheta.shape[0]):
        dtheta_c = ((dtheta[k, 0] - errors[0] * dt) / (1.0 + errors[6]),
                    (dtheta[k, 1] - errors[1] * dt) / (1.0 + errors[7]),
                    (dtheta[k, 2] - errors[2] * dt) / (1.0 + errors[8]))
        dvel_c = ((dvel[k, 0] - errors[3] * dt) / (1.0 + errors[9]),
                  (dvel[k, 1] - errors[4] * dt) / (1.0 + errors[10]),
                  (dvel[k, 2] - errors[5] * dt) / (1.0 + errors[11]))
        rate_b = (dtheta_c[0] / dt, dtheta_c[1] / dt, dtheta_c[2] / dt)
        accel_b = (dvel_c[0] / dt, dvel_c[1] / dt, dvel_c[2] / dt)
        lat, _ = geodetic_from_quat_ne((nav[0], nav[1], nav[2], nav[3]))
        mat_nb = dcm_from_quat((nav[11], nav[12], nav[13], nav[14]))
        _fill_f(f, pattern_rows, pattern_cols, lat, nav[4], (nav[5], nav[6], nav[7]), mat_nb, accel_b, rate_b,
                decay_rates, nav[GRAVITY_START:GRAVITY_START + GRAVITY_MODEL_SIZE])
        mechanization_step(nav, dtheta_c, dvel_c, dt)
        _propagate_covariance(cov, f, fp, work, pattern_rows, pattern_cols, dt, mat_nb, variances)
        for i in range(12):
            errors[i] *= estimate_decay[i]
        while next_update < update_rows.shape[0] and update_rows[next_update] == k:
            _gnss_update(nav, errors, cov, dx, h, dz, r_diag, rate_b, lever_b, fix_e[next_update],
                         fix_std[next_update], fix_velocity[next_update], fix_velocity_std[next_update], use_velocity)
            next_update += 1
        while next_vehicle < vehicle_rows.shape[0] and vehicle_rows[next_vehicle] == k:
            _vehicle_update(nav, errors, cov, dx, h, dz, r_diag, rate_b, mat_bv, odometer_lever_b,
                            vehicle_speed[next_vehicle], speed_std, nhc_std)
            next_vehicle += 1
        while next_heading < heading_rows.shape[0] and heading_rows[next_heading] == k:
            _heading_update(nav, errors, cov, dx, h, dz, r_diag, baseline_b, heading_values[next_heading], heading_std)
            next_heading += 1
        lat, lon = geodetic_from_quat_ne((nav[0], nav[1], nav[2], nav[3]))
        out_lat_lon_h[k, 0] = lat
        out_lat_lon_h[k, 1] = lon
        out_lat_lon_h[k, 2] = nav[4]
        for i in range(3):
            out_velocity[k, i] = nav[5 + i]
        for i in range(4):
            out_quat[k, i] = nav[11 + i]
        for i in range(STATE_COUNT):
            out_std[k, i] = math.sqrt(max(cov[i, i], 0.0))
        for i in range(3):
            for j in range(3):
                out_attitude_cov[k, 3 * i + j] = cov[_A + i, _A + j]
        for i in range(12):
            out_errors[k, i] = errors[i]


@dataclass(frozen=True)
class FilterOutput:
    """One block of estimates, one row per IMU epoch: the navigation state of the IMU point (attitude of the
    IMU frame b), the 1-sigma of all 21 states ``(n, 21)``, the attitude error covariance ``(n, 3, 3)`` (about
    n) and the sensor-error estimates ``(n, 12)`` (gyro bias rad/s, accel bias m/s^2, gyro and accel scale)."""

    nav: NavSolution
    std: np.ndarray
    attitude_covariance_n: np.ndarray
    sensor_errors: np.ndarray


@dataclass(frozen=True)
class GnssFixes:
    """Fixes to use, ``(m,)`` / ``(m, 3)``: the IMU row (within a block) after which each applies, the antenna's
    ECEF position (m), its NED 1-sigma (m), NED velocity (m/s, NaN if none) and its 1-sigma."""

    rows: np.ndarray
    position_e: np.ndarray
    position_std_m: np.ndarray
    velocity_n: np.ndarray
    velocity_std_mps: np.ndarray

    @staticmethod
    def none() -> GnssFixes:
        """No fix."""
        return GnssFixes(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)),
                         np.zeros((0, 3)))


@dataclass(frozen=True)
class Measurements:
    """Scalar measurements ``(m,)`` of one block: the IMU row after which each applies and its value (odometer
    speed m/s, NaN for the constraint alone; or heading rad)."""

    rows: np.ndarray
    values: np.ndarray

    @staticmethod
    def none() -> Measurements:
        """None."""
        return Measurements(np.zeros(0, dtype=np.int64), np.zeros(0))

    def sorted(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and values in row order, contiguous (the kernel's arguments)."""
        order = np.argsort(self.rows, kind="stable")
        return (np.ascontiguousarray(self.rows[order], dtype=np.int64),
                np.ascontiguousarray(self.values[order], dtype=np.float64))


class ReferenceFilter:
    """The filter of the module docstring, run block by block (state kept between blocks).

    Parameters
    ----------
    initial : NavState
        Navigation state of the IMU point at the first epoch (attitude of the IMU frame b).
    settings : FilterSettings
    imu_interval_s : float
    """

    def __init__(self, initial: NavState, settings: FilterSettings, *, imu_interval_s: float) -> None:
        self.settings = settings
        self.dt = float(imu_interval_s)
        self.nav = make_state(initial, gravity=settings.gravity)
        self.errors = np.zeros(SENSOR_ERROR_COUNT)
        self.covariance = settings.initial_covariance()
        self._f = np.zeros((STATE_COUNT, STATE_COUNT))
        self._fp = np.zeros((STATE_COUNT, STATE_COUNT))
        self._work = np.zeros((STATE_COUNT, STATE_COUNT))
        self._h = np.zeros((6, STATE_COUNT))
        self._dx = np.zeros(STATE_COUNT)
        self._dz = np.zeros(6)
        self._r = np.zeros(6)
        self._pattern = _f_pattern()
        self._decay_rates, self._variances, self._estimate_decay = settings.kernel_tables(self.dt)
        self._lever = np.ascontiguousarray(settings.lever_arm_b_m, dtype=np.float64)

    def run(self, dtheta_b: np.ndarray, dvel_b: np.ndarray, fixes: GnssFixes | None = None, *,
            vehicle: Measurements | None = None, headings: Measurements | None = None) -> FilterOutput:
        """Filter measured increments ``(n, 3)`` (rad, m/s, IMU frame) and the fixes, odometer epochs and headings
        that fall in the block (the last two used only as the settings ask)."""
        fixes = GnssFixes.none() if fixes is None else fixes
        aiding, heading = self.settings.vehicle, self.settings.heading
        vehicle = Measurements.none() if vehicle is None or aiding is None else vehicle
        if aiding is not None and not aiding.use_odometer:
            vehicle = Measurements(vehicle.rows, np.full(vehicle.values.shape, math.nan))
        headings = Measurements.none() if headings is None or heading is None else headings
        aiding = aiding or VehicleAiding()
        baseline = np.ones(3) if heading is None else np.ascontiguousarray(heading.baseline_b_m, dtype=np.float64)
        dtheta_b = np.ascontiguousarray(dtheta_b, dtype=np.float64)
        dvel_b = np.ascontiguousarray(dvel_b, dtype=np.float64)
        n = dtheta_b.shape[0]
        lat_lon_h, velocity, quat = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4))
        std, attitude_cov, errors = np.empty((n, STATE_COUNT)), np.empty((n, 9)), np.empty((n, SENSOR_ERROR_COUNT))
        order = np.argsort(fixes.rows, kind="stable")
        _filter_block(self.nav, self.errors, self.covariance, self._f, self._fp, self._work, self._h, self._dx,
                      self._dz, self._r, self._pattern[0], self._pattern[1], self._decay_rates, self._variances,
                      self._estimate_decay, self._lever, self.settings.use_velocity, self.dt, dtheta_b, dvel_b,
                      np.ascontiguousarray(fixes.rows[order], dtype=np.int64),
                      np.ascontiguousarray(fixes.position_e[order]), np.ascontiguousarray(fixes.position_std_m[order]),
                      np.ascontiguousarray(fixes.velocity_n[order]),
                      np.ascontiguousarray(fixes.velocity_std_mps[order]), *vehicle.sorted(),
                      np.ascontiguousarray(aiding.mat_bv, dtype=np.float64),
                      np.ascontiguousarray(aiding.lever_arm_b_m, dtype=np.float64), float(aiding.speed_std_mps),
                      float(aiding.nhc_std_mps), *headings.sorted(), baseline,
                      0.0 if heading is None else float(heading.heading_std_rad), lat_lon_h, velocity, quat, std,
                      attitude_cov, errors)
        nav = NavSolution(lat_rad=lat_lon_h[:, 0], lon_rad=lat_lon_h[:, 1], height_m=lat_lon_h[:, 2],
                          velocity_n=velocity, quat_nb=quat)
        return FilterOutput(nav=nav, std=std, attitude_covariance_n=attitude_cov.reshape(n, 3, 3),
                            sensor_errors=errors)


def _noise_of(bias: np.ndarray, turn_on_sigma: np.ndarray, walk: np.ndarray, gm_sigma: np.ndarray,
              gm_time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(initial sigma, driving density, correlation time)`` of one first-order state for an error that is a
    constant (a fixed part the filter does not know, and a turn-on draw), a random walk and a Gauss-Markov term.

    An axis with a constant part gets ``T = inf`` (random constant plus random walk, the walk's density
    ``2 sigma^2 / T`` being the Gauss-Markov term's short-term increments): a decaying state would forget
    the constant. An axis without one keeps the Gauss-Markov term's own ``T``.
    """
    gm_rate = np.where(np.isfinite(gm_time_s) & (gm_sigma > 0.0), 1.0 / gm_time_s, 0.0)
    density = np.sqrt(2.0 * gm_sigma**2 * gm_rate + walk**2)
    constant = bias**2 + turn_on_sigma**2
    sigma = np.sqrt(constant + gm_sigma**2)
    time_s = np.where((constant > 0.0) | (gm_rate == 0.0), np.inf, gm_time_s)
    return sigma, density, time_s


def sensor_noise(model) -> SensorNoise:
    """The filter's view of one triad's :class:`~inssim_ros.core.sensors.imu_errors.SensorErrorModel` (its white noise,
    bias and scale factor; cross-coupling, g-sensitivity, quantization and vibration are not modelled)."""
    bias_sigma, bias_density, bias_time = _noise_of(model.bias, model.bias_turn_on_sigma, model.bias_random_walk,
                                                    model.bias_gm.sigma, model.bias_gm.correlation_time_s)
    scale_sigma, scale_density, scale_time = _noise_of(model.scale_factor, model.scale_factor_turn_on_sigma,
                                                       np.zeros(3), model.scale_factor_gm.sigma,
                                                       model.scale_factor_gm.correlation_time_s)
    return SensorNoise(white_density=np.asarray(model.white_noise_density, dtype=np.float64), bias_sigma=bias_sigma,
                       bias_density=bias_density, bias_correlation_time_s=bias_time, scale_sigma=scale_sigma,
                       scale_density=scale_density, scale_correlation_time_s=scale_time)
