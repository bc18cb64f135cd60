"""WGS84 Earth model (SPEC section 2) and geodetic helpers.

The n frame is North-East-Down; ``lat``/``lon`` are geodetic, in rad; ``h`` is
the ellipsoidal height in m. The position of the n frame on the ellipsoid is
carried in the mechanization as ``quat_ne`` (``q_n^e``, zero wander angle).

The scalar functions are numba kernels that also accept numpy arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum, IntEnum

import numpy as np

from inssim_ros.core._jit import jit

SEMI_MAJOR_AXIS_M = 6378137.0
FLATTENING = 1.0 / 298.257223563
ECCENTRICITY_SQ = FLATTENING * (2.0 - FLATTENING)
EARTH_RATE_RADPS = 7.2921151467e-5

_ECEF_TO_GEODETIC_ITERATIONS = 8  # each iteration gains a factor ~e^2 (0.0067)


@jit
def radii_of_curvature(sin_lat):
    """Meridian radius M and prime-vertical radius N, in m, at ``sin(lat)``."""
    w = 1.0 - ECCENTRICITY_SQ * sin_lat * sin_lat
    sqrt_w = np.sqrt(w)
    prime_vertical = SEMI_MAJOR_AXIS_M / sqrt_w
    meridian = SEMI_MAJOR_AXIS_M * (1.0 - ECCENTRICITY_SQ) / (w * sqrt_w)
    return meridian, prime_vertical


class GravityForm(IntEnum):
    """How a gravity model's coefficients are read (the first entry of :attr:`GravityModel.array`)."""

    SERIES = 0  # ge (1 + c1 s^2 + c2 s^4 + c3 s^6 + c4 s^8) + h (d1 + d2 s^2) + d3 h^2
    CLOSED = 1  # ge (1 + k s^2) / sqrt(1 - e^2 s^2) * (1 + h (p1 + p2 s^2) + p3 h^2)


GRAVITY_MODEL_SIZE = 10  # the form, then up to nine coefficients


@dataclass(frozen=True)
class GravityModel:
    """Normal gravity, down-positive, m/s^2, as a function of ``s = sin(lat)`` and the ellipsoidal height ``h``
    (SPEC section 2). ``coefficients`` in the order of the :class:`GravityForm` formula, SI (per m, per m^2)."""

    name: str
    form: GravityForm
    coefficients: tuple[float, ...]
    source: str = ""  # where the formula and its numbers come from

    def __post_init__(self) -> None:
        if len(self.coefficients) > GRAVITY_MODEL_SIZE - 1:
            raise ValueError(f"a gravity model has at most {GRAVITY_MODEL_SIZE - 1} coefficients")

    @property
    def array(self) -> np.ndarray:
        """``(GRAVITY_MODEL_SIZE,)``: what the kernels read (:func:`gravity_of_model`)."""
        out = np.zeros(GRAVITY_MODEL_SIZE)
        out[0] = float(self.form)
        out[1:1 + len(self.coefficients)] = self.coefficients
        return out

    def describe(self) -> dict:
        """What ``run.yaml`` records under ``earth`` (read back by :meth:`from_description`)."""
        return {"gravity": self.name, "form": self.form.name.lower(), "coefficients": [float(c) for c in
                                                                                   self.coefficients],
                "source": self.source}

    @staticmethod
    def from_description(description: dict) -> GravityModel:
        """The model :meth:`describe` wrote (KeyError, ValueError, TypeError on anything else)."""
        coefficients = tuple(float(c) for c in description["coefficients"])
        return GravityModel(str(description["gravity"]), GravityForm[str(description["form"]).upper()], coefficients,
                            str(description.get("source", "")))

    def magnitude(self, sin_lat, height_m):
        """Normal gravity at ``sin(lat)`` and ``height_m`` (floats or arrays), m/s^2; evaluated in Python (the
        kernel's own code, without loading numba)."""
        return gravity_of_model.py_func(self.array, sin_lat, height_m)


class GravityChoice(Enum):
    """The models ``earth.gravity`` names (``custom``: the series form with the user's coefficients)."""

    SERIES = "series"
    WGS84 = "wgs84"
    KF_GINS = "kf_gins"
    PYINS = "pyins"
    CUSTOM = "custom"


def series_gravity(name: str, *, equator_mps2: float, sin2: float, sin4: float, sin6: float = 0.0,
                   sin8: float = 0.0, height_per_s2: float = 0.0, height_sin2_per_s2: float = 0.0,
                   height2_per_m_s2: float = 0.0, source: str = "") -> GravityModel:
    """The series form ``ge (1 + c1 s^2 + c2 s^4 + c3 s^6 + c4 s^8) + h (d1 + d2 s^2) + d3 h^2``."""
    return GravityModel(name, GravityForm.SERIES, (equator_mps2, sin2, sin4, sin6, sin8, height_per_s2,
                                                  height_sin2_per_s2, height2_per_m_s2), source)


def closed_gravity(name: str, *, equator_mps2: float, k: float, eccentricity_sq: float, height_per_m: float,
                   height_sin2_per_m: float = 0.0, height2_per_m2: float = 0.0, source: str = "") -> GravityModel:
    """Somigliana's closed form on the ellipsoid times a height factor
    ``ge (1 + k s^2) / sqrt(1 - e^2 s^2) * (1 + h (p1 + p2 s^2) + p3 h^2)``."""
    return GravityModel(name, GravityForm.CLOSED, (equator_mps2, k, eccentricity_sq, height_per_m, height_sin2_per_m,
                                                  height2_per_m2), source)


# NIMA TR8350.2 (WGS84, 3rd edition, amendment 2, 2000): table 3.4 and eqs. 4-1, 4-3.
_TR8350_EQUATOR_MPS2 = 9.7803253359
_TR8350_K = 0.00193185265241
_TR8350_M = 0.00344978650684  # omega^2 a^2 b / GM
# pyins (nmayorov/pyins, pyins/earth.py, gravity): GE, GP, E2 and F = sqrt(1 - E2) GP / GE - 1.
_PYINS_EQUATOR_MPS2 = 9.7803253359
_PYINS_POLE_MPS2 = 9.8321849378
_PYINS_E2 = 6.6943799901413e-3

GRAVITY_MODELS: dict[GravityChoice, GravityModel] = {
    GravityChoice.SERIES: series_gravity(
        "series", equator_mps2=9.7803267715, sin2=0.0052790414, sin4=0.0000232718,
        height_per_s2=-0.0000030876910891, height_sin2_per_s2=0.0000000043977311, height2_per_m_s2=0.0000000000007211,
        source="SPEC section 2 (the thesis' GRS80 series)"),
    GravityChoice.WGS84: closed_gravity(
        "wgs84", equator_mps2=_TR8350_EQUATOR_MPS2, k=_TR8350_K, eccentricity_sq=ECCENTRICITY_SQ,
        height_per_m=-2.0 / SEMI_MAJOR_AXIS_M * (1.0 + FLATTENING + _TR8350_M),
        height_sin2_per_m=4.0 * FLATTENING / SEMI_MAJOR_AXIS_M, height2_per_m2=3.0 / SEMI_MAJOR_AXIS_M**2,
        source="NIMA TR8350.2 eq. 4-1 (Somigliana) and eq. 4-3 (height series)"),
    GravityChoice.KF_GINS: series_gravity(
        "kf_gins", equator_mps2=9.7803267715, sin2=0.0052790414, sin4=0.0000232718,
        height_per_s2=-0.0000030876910891, height_sin2_per_s2=0.0000000043977311, height2_per_m_s2=0.0000000000007211,
        source="KF-GINS src/common/earth.h, Earth::gravity (i2Nav-WHU/KF-GINS)"),
    GravityChoice.PYINS: closed_gravity(
        "pyins", equator_mps2=_PYINS_EQUATOR_MPS2,
        k=math.sqrt(1.0 - _PYINS_E2) * _PYINS_POLE_MPS2 / _PYINS_EQUATOR_MPS2 - 1.0, eccentricity_sq=_PYINS_E2,
        height_per_m=-2.0 / SEMI_MAJOR_AXIS_M, source="pyins/earth.py, gravity (nmayorov/pyins)"),
}
DEFAULT_GRAVITY = GRAVITY_MODELS[GravityChoice.SERIES]


@jit
def gravity_of_model(model, sin_lat, height_m):
    """Normal gravity (down-positive, m/s^2) of ``model`` (:attr:`GravityModel.array`) at ``sin(lat)``,
    ``height_m``. The series form is evaluated term by term in the SPEC's order, so its zero terms add exactly
    nothing."""
    s2 = sin_lat * sin_lat
    if model[0] == 0.0:
        return (model[1] * (1.0 + model[2] * s2 + model[3] * s2 * s2 + model[4] * s2 * s2 * s2
                            + model[5] * s2 * s2 * s2 * s2)
                + height_m * (model[7] * s2 + model[6]) + model[8] * height_m * height_m)
    on_ellipsoid = model[1] * (1.0 + model[2] * s2) / np.sqrt(1.0 - model[3] * s2)
    return on_ellipsoid * (1.0 + height_m * (model[4] + model[5] * s2) + model[6] * height_m * height_m)


def normal_gravity(sin_lat, height_m):
    """The default model's normal gravity (SPEC section 2's series), m/s^2."""
    return DEFAULT_GRAVITY.magnitude(sin_lat, height_m)


@jit
def earth_rate_n(sin_lat, cos_lat):
    """``w_ie^n`` (NED), rad/s."""
    return (EARTH_RATE_RADPS * cos_lat, 0.0, -EARTH_RATE_RADPS * sin_lat)


@jit
def transport_rate_n(velocity_n, sin_lat, cos_lat, meridian_m, prime_vertical_m, height_m):
    """``w_en^n`` (NED), rad/s, from the NED velocity."""
    rn_h = prime_vertical_m + height_m
    return (
        velocity_n[1] / rn_h,
        -velocity_n[0] / (meridian_m + height_m),
        -velocity_n[1] * (sin_lat / cos_lat) / rn_h,
    )


@jit
def quat_ne_from_geodetic(lat_rad, lon_rad):
    """``q_n^e`` of the NED frame at (lat, lon): ``C_n^e = Rz(lon) Ry(-lat - pi/2)``."""
    half_y = 0.5 * (-lat_rad - 0.5 * math.pi)
    half_z = 0.5 * lon_rad
    cy, sy = math.cos(half_y), math.sin(half_y)
    cz, sz = math.cos(half_z), math.sin(half_z)
    return (cz * cy, -sz * sy, cz * sy, sz * cy)


@jit
def sin_cos_lat_from_quat_ne(q):
    """``(sin(lat), cos(lat))`` from ``q_n^e`` without trigonometry."""
    q0, q1, q2, q3 = q
    return -(q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3), 2.0 * (q1 * q3 - q0 * q2)


@jit
def geodetic_from_quat_ne(q):
    """``(lat, lon)`` in rad from ``q_n^e``; lon in (-pi, pi]."""
    q0, q1, q2, q3 = q
    sin_lat, cos_lat = sin_cos_lat_from_quat_ne(q)
    sin_lon = -2.0 * (q1 * q2 - q0 * q3)
    cos_lon = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3
    return math.atan2(sin_lat, cos_lat), math.atan2(sin_lon, cos_lon)


def geodetic_to_ecef(lat_rad, lon_rad, height_m) -> np.ndarray:
    """ECEF position ``(..., 3)`` in m of geodetic coordinates (rad, rad, m)."""
    lat = np.asarray(lat_rad, dtype=np.float64)
    lon = np.asarray(lon_rad, dtype=np.float64)
    h = np.asarray(height_m, dtype=np.float64)
    sin_lat = np.sin(lat)
    _, prime_vertical = radii_of_curvature(sin_lat)
    rho = (prime_vertical + h) * np.cos(lat)
    return np.stack(
        [rho * np.cos(lon), rho * np.sin(lon), (prime_vertical * (1.0 - ECCENTRICITY_SQ) + h) * sin_lat], axis=-1
    )


def ecef_to_geodetic(position_e) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Geodetic ``(lat_rad, lon_rad, height_m)`` of ECEF positions ``(..., 3)`` in m.

    Fixed-point iteration on ``tan(lat) = (z + e^2 N sin(lat)) / p``, with the
    height from the form that stays exact near the poles.
    """
    r = np.asarray(position_e, dtype=np.float64)
    x, y, z = r[..., 0], r[..., 1], r[..., 2]
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1.0 - ECCENTRICITY_SQ))
    for _ in range(_ECEF_TO_GEODETIC_ITERATIONS):
        _, prime_vertical = radii_of_curvature(np.sin(lat))
        lat = np.arctan2(z + ECCENTRICITY_SQ * prime_vertical * np.sin(lat), p)
    sin_lat = np.sin(lat)
    height = p * np.cos(lat) + z * sin_lat - SEMI_MAJOR_AXIS_M * np.sqrt(1.0 - ECCENTRICITY_SQ * sin_lat**2)
    return lat, np.arctan2(y, x), height


@jit
def _rotation_rate_rows(lat_rad, height_m, velocity_n, w_ie, w_en):
    for row in range(lat_rad.shape[0]):
        sin_lat, cos_lat = math.sin(lat_rad[row]), math.cos(lat_rad[row])
        meridian, prime_vertical = radii_of_curvature(sin_lat)
        velocity = (velocity_n[row, 0], velocity_n[row, 1], velocity_n[row, 2])
        earth = earth_rate_n(sin_lat, cos_lat)
        transport = transport_rate_n(velocity, sin_lat, cos_lat, meridian, prime_vertical, height_m[row])
        for i in range(3):
            w_ie[row, i] = earth[i]
            w_en[row, i] = transport[i]


def rotation_rates_n_array(lat_rad: np.ndarray, height_m: np.ndarray,
                           velocity_n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(w_ie^n, w_en^n)`` ``(n, 3)`` for arrays of states: :func:`earth_rate_n` and :func:`transport_rate_n`
    row by row."""
    lat = np.ascontiguousarray(lat_rad, dtype=np.float64)
    w_ie, w_en = np.empty((lat.shape[0], 3)), np.empty((lat.shape[0], 3))
    _rotation_rate_rows(lat, np.ascontiguousarray(height_m, dtype=np.float64),
                        np.ascontiguousarray(velocity_n, dtype=np.float64), w_ie, w_en)
    return w_ie, w_en


def mat_enu_from_ecef(lat_rad: float, lon_rad: float) -> np.ndarray:
    """``C_e^ENU`` (3, 3): rotates ECEF vectors into the ENU frame at (lat, lon)."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    so, co = math.sin(lon_rad), math.cos(lon_rad)
    return np.array([[-so, co, 0.0], [-sl * co, -sl * so, cl], [cl * co, cl * so, sl]])


def geodetic_to_enu(lat_rad, lon_rad, height_m, *, origin_lat_rad: float, origin_lon_rad: float,
                    origin_height_m: float) -> np.ndarray:
    """ENU coordinates ``(..., 3)`` in m relative to a geodetic origin, exact through ECEF."""
    offset_e = geodetic_to_ecef(lat_rad, lon_rad, height_m) - geodetic_to_ecef(
        origin_lat_rad, origin_lon_rad, origin_height_m
    )
    return offset_e @ mat_enu_from_ecef(origin_lat_rad, origin_lon_rad).T


def enu_to_geodetic(position_enu, *, origin_lat_rad: float, origin_lon_rad: float,
                    origin_height_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of :func:`geodetic_to_enu`: geodetic ``(lat_rad, lon_rad, height_m)`` of ENU coordinates
    ``(..., 3)`` in m about a geodetic origin, exact through ECEF."""
    offset_e = np.asarray(position_enu, dtype=np.float64) @ mat_enu_from_ecef(origin_lat_rad, origin_lon_rad)
    return ecef_to_geodetic(offset_e + geodetic_to_ecef(origin_lat_rad, origin_lon_rad, origin_height_m))


def ned_offset(lat_rad, lon_rad, height_m, *, reference_lat_rad, reference_lon_rad, reference_height_m) -> np.ndarray:
    """NED components ``(n, 3)`` in m of each position minus its reference position, row by row, in the NED axes
    at the reference (``C_e^n(ref) (r^e - r^e_ref)``, exact through ECEF)."""
    offset_e = (geodetic_to_ecef(lat_rad, lon_rad, height_m)
                - geodetic_to_ecef(reference_lat_rad, reference_lon_rad, reference_height_m))
    sin_lat, cos_lat = np.sin(reference_lat_rad), np.cos(reference_lat_rad)
    sin_lon, cos_lon = np.sin(reference_lon_rad), np.cos(reference_lon_rad)
    x, y, z = offset_e[..., 0], offset_e[..., 1], offset_e[..., 2]
    north = -sin_lat * cos_lon * x - sin_lat * sin_lon * y + cos_lat * z
    east = -sin_lon * x + cos_lon * y
    down = -cos_lat * cos_lon * x - cos_lat * sin_lon * y - sin_lat * z
    return np.stack([north, east, down], axis=-1)
