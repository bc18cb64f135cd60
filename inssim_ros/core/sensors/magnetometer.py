"""Magnetometer: the Earth's main field from IGRF at the truth position, in the sensor frame, with iron and noise.

The field comes from the International Geomagnetic Reference Field (IGRF-14, IAGA) at the truth's geodetic
position and at ``model_date`` (a date of the scenario, not the run's stamps, so every output path gives the same
bits; the main field drifts some 10-100 nT a year). The coefficients, and their interpolation to the date, are
the ``ppigrf`` library's; the synthesis is :func:`_igrf_ned`, ppigrf's own formulas (WGS84 to geocentric,
Schmidt semi-normalized Legendre recursion, degree 13, back to geodetic axes) evaluated point by point: ppigrf's
vectorized sum goes through BLAS, whose last bit depends on how many points one call holds, and the stream must
not depend on its chunking. Its east/north/up components (nT) become ``B^n`` (NED, T).

The magnetometer shares the IMU's axes (b, FRD): ``B^b = C_v^b C_n^v B^n``. Measured: ``M B^b + h + n``, with
``M`` the soft-iron matrix (identity: none), ``h`` the hard-iron offset and ``n`` white noise (T).
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass, field
from datetime import date, datetime

import numpy as np

from inssim_ros.core._jit import jit
from inssim_ros.core.nav.attitude import dcm_from_quat_array
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.sensors.imu_errors import NoiseSource, noise_generator
from inssim_ros.core.sensors.sampling import epoch_step, sample_rows

NANOTESLA = 1e-9
DEFAULT_MODEL_DATE = date(2025, 1, 1)  # the default start time's date (core.scenario.gps_time)
IGRF_FIRST_YEAR, IGRF_LAST_YEAR = 1900, 2030  # IGRF-14's span: 1900 to 2025 definitive/provisional, then forecast


def geomagnetic_library_missing() -> str | None:
    """Why the field cannot be computed here (None when ``ppigrf`` is installed)."""
    if importlib.util.find_spec("ppigrf") is not None:
        return None
    return "the magnetometer needs the IGRF library ppigrf, which is not installed (pip install ppigrf)"


IGRF_REFERENCE_RADIUS_KM = 6371.2
WGS84_A_KM, WGS84_E2 = 6378.137, 0.00669437999014  # ppigrf's ellipsoid constants


def igrf_coefficients(model_date: date) -> tuple[np.ndarray, np.ndarray]:
    """IGRF's ``g`` and ``h`` (nT) at ``model_date`` as ``(N + 1, N + 1)`` arrays indexed ``[n, m]`` (ppigrf's
    coefficient file and its interpolation in time)."""
    from ppigrf.ppigrf import read_shc

    g, h = read_shc()
    moment = np.array([datetime(model_date.year, model_date.month, model_date.day)])
    index = g.index.union(moment)
    g = g.reindex(index).groupby(index).first().interpolate(method="time").loc[moment, :]
    h = h.reindex(index).groupby(index).first().interpolate(method="time").loc[moment, :]
    degree = max(n for n, _ in g.columns)
    g_nm, h_nm = np.zeros((degree + 1, degree + 1)), np.zeros((degree + 1, degree + 1))
    for column, (n, m) in enumerate(g.columns):
        g_nm[n, m], h_nm[n, m] = g.values[0, column], h.values[0, column]
    return g_nm, h_nm


@jit
def _igrf_ned(lat_rad, lon_rad, height_m, g_nm, h_nm, out):
    """The field ``(n, 3)`` (NED, nT) at each geodetic position, point by point (module docstring)."""
    degree = g_nm.shape[0] - 1
    a = WGS84_A_KM
    b = a * math.sqrt(1.0 - WGS84_E2)
    p = np.zeros((degree + 1, degree + 1))
    dp = np.zeros((degree + 1, degree + 1))
    schmidt = np.zeros((degree + 1, degree + 1))
    schmidt[0, 0] = 1.0
    for n in range(1, degree + 1):
        for m in range(n + 1):
            if m == 0:
                schmidt[n, 0] = schmidt[n - 1, 0] * (2.0 * n - 1.0) / n
            else:
                schmidt[n, m] = schmidt[n, m - 1] * math.sqrt((n - m + 1) * ((1.0 if m == 1 else 0.0) + 1.0) / (n + m))
    for k in range(lat_rad.shape[0]):
        lat, height = lat_rad[k], height_m[k] / 1000.0
        sin2, cos2 = math.sin(lat) ** 2, math.cos(lat) ** 2
        tmp = height * math.sqrt(a * a * cos2 + b * b * sin2)
        beta = math.atan((tmp + b * b) / (tmp + a * a) * math.tan(lat))
        theta = math.pi / 2.0 - beta
        r = math.sqrt(height * height + 2.0 * tmp + a * a * (1.0 - (1.0 - (b / a) ** 4) * sin2)
                      / (1.0 - (1.0 - (b / a) ** 2) * sin2))
        sin_t, cos_t = math.sin(theta), math.cos(theta)
        p[:, :] = 0.0
        dp[:, :] = 0.0
        p[0, 0] = 1.0
        for n in range(1, degree + 1):
            for m in range(n + 1):
                if n == m:
                    p[n, n] = sin_t * p[n - 1, m - 1]
                    dp[n, n] = sin_t * dp[n - 1, m - 1] + cos_t * p[n - 1, n - 1]
                elif n == 1:
                    p[n, m] = cos_t * p[n - 1, m]
                    dp[n, m] = cos_t * dp[n - 1, m] - sin_t * p[n - 1, m]
                else:
                    knm = ((n - 1) ** 2 - m ** 2) / ((2 * n - 1) * (2 * n - 3))
                    p[n, m] = cos_t * p[n - 1, m] - knm * p[n - 2, m]
                    dp[n, m] = cos_t * dp[n - 1, m] - sin_t * p[n - 1, m] - knm * dp[n - 2, m]
        b_r, b_theta, b_phi = 0.0, 0.0, 0.0
        ratio = IGRF_REFERENCE_RADIUS_KM / r
        for n in range(1, degree + 1):
            scale = ratio ** (n + 2)
            for m in range(n + 1):
                cos_m, sin_m = math.cos(m * lon_rad[k]), math.sin(m * lon_rad[k])
                pn, dpn = p[n, m] * schmidt[n, m], dp[n, m] * schmidt[n, m]
                harmonic = g_nm[n, m] * cos_m + h_nm[n, m] * sin_m
                b_r += scale * (n + 1) * pn * harmonic
                b_theta -= scale * dpn * harmonic
                b_phi -= scale * m * pn * (h_nm[n, m] * cos_m - g_nm[n, m] * sin_m) / sin_t
        psi = math.sin(lat) * sin_t - math.cos(lat) * cos_t
        out[k, 0] = -math.cos(psi) * b_theta - math.sin(psi) * b_r
        out[k, 1] = b_phi
        out[k, 2] = -(-math.sin(psi) * b_theta + math.cos(psi) * b_r)


def field_n_tesla(lat_rad: np.ndarray, lon_rad: np.ndarray, height_m: np.ndarray,
                  coefficients: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """IGRF's main field ``B^n`` ``(n, 3)`` (NED, T) at geodetic positions (rad, m above the ellipsoid), with the
    coefficients of :func:`igrf_coefficients`."""
    out = np.empty((np.shape(lat_rad)[0], 3))
    _igrf_ned(np.ascontiguousarray(lat_rad, dtype=np.float64), np.ascontiguousarray(lon_rad, dtype=np.float64),
              np.ascontiguousarray(height_m, dtype=np.float64), coefficients[0], coefficients[1], out)
    return out * NANOTESLA


@dataclass(frozen=True)
class MagnetometerModel:
    """A magnetometer: rate, model date, soft-iron matrix, hard-iron offset (T) and white-noise 1-sigma (T)."""

    rate_hz: float = 50.0
    model_date: date = DEFAULT_MODEL_DATE
    soft_iron: np.ndarray = field(default_factory=lambda: np.eye(3))
    hard_iron_t: np.ndarray = field(default_factory=lambda: np.zeros(3))
    noise_t: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class MagnetometerChunk:
    """Magnetometer epochs ``(m,)``: time, the true field in b and the measured field ``(m, 3)`` (T, FRD)."""

    epoch: np.ndarray
    time_s: np.ndarray
    true_field_b: np.ndarray
    field_b: np.ndarray

    def __len__(self) -> int:
        return self.epoch.shape[0]


class MagnetometerGenerator:
    """Produces the :class:`MagnetometerChunk` of each block of truth epochs (consecutive blocks)."""

    def __init__(self, model: MagnetometerModel, *, seed: int, imu_rate_hz: float, mat_vb: np.ndarray) -> None:
        self.model = model
        self.imu_rate_hz = imu_rate_hz
        self.mat_vb = mat_vb
        self.step = epoch_step(model.rate_hz, imu_rate_hz, field="magnetometer.rate_hz")
        self._white = noise_generator(seed, NoiseSource.MAGNETOMETER_WHITE)
        self._coefficients = igrf_coefficients(model.model_date)

    def process(self, epochs: np.ndarray, nav: NavSolution) -> MagnetometerChunk:
        """The magnetometer epochs among ``epochs`` (truth ``nav``)."""
        rows = sample_rows(epochs, self.step)
        truth = nav.rows(rows)
        field_n = field_n_tesla(truth.lat_rad, truth.lon_rad, truth.height_m, self._coefficients)
        mat_nv = dcm_from_quat_array(truth.quat_nb)
        field_b = np.einsum("nji,nj->ni", mat_nv, field_n) @ self.mat_vb.T
        measured = field_b @ self.model.soft_iron.T + self.model.hard_iron_t + \
            self.model.noise_t * self._white.standard_normal((rows.shape[0], 3))
        return MagnetometerChunk(epoch=epochs[rows], time_s=epochs[rows] / self.imu_rate_hz, true_field_b=field_b,
                                 field_b=measured)


def magnetometer_summary(model: MagnetometerModel) -> dict:
    """The run record's entry (SI)."""
    return {"rate_hz": model.rate_hz, "model": "IGRF-14 (ppigrf)", "model_date": model.model_date.isoformat(),
            "soft_iron": model.soft_iron.tolist(), "hard_iron_t": model.hard_iron_t.tolist(),
            "noise_t": model.noise_t.tolist()}
