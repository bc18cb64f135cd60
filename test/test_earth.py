"""WGS84 model and geodetic helpers, against pymap3d and against first principles."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from conftest import EPS, INDEPENDENT_GRAVITY, SPEC_A, SPEC_F, SPEC_OMEGA_IE, spec_gravity

from inssim_ros.core.nav import earth
from inssim_ros.core.nav.attitude import dcm_from_quat

WGS84 = pymap3d.Ellipsoid.from_name("wgs84")


def sample_points() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Latitudes over the globe (poles excluded), longitudes, heights from -400 m to 20,000 km."""
    rng = np.random.default_rng(7)
    n = 300
    lat = np.concatenate([rng.uniform(-89.9, 89.9, n), [0.0, 89.9, -89.9, 45.0]])
    lon = np.concatenate([rng.uniform(-180, 180, n), [0.0, 180.0, -180.0, 114.3]])
    height = np.concatenate([rng.uniform(-400, 2e7, n), [0.0, 0.0, 1e5, 20.0]])
    return np.radians(lat), np.radians(lon), height


def test_constants_are_wgs84():
    """a, f, e^2 and the Earth rate are the WGS84 values of SPEC section 2."""
    assert earth.SEMI_MAJOR_AXIS_M == SPEC_A
    assert earth.FLATTENING == SPEC_F
    assert pytest.approx(SPEC_F * (2 - SPEC_F), rel=EPS) == earth.ECCENTRICITY_SQ
    assert earth.EARTH_RATE_RADPS == SPEC_OMEGA_IE


def test_geodetic_to_ecef_matches_pymap3d():
    """Geodetic -> ECEF agrees with pymap3d to 1e-8 m (rounding of 2e7 m coordinates is ~4e-9 m)."""
    lat, lon, h = sample_points()
    expected = np.column_stack(pymap3d.geodetic2ecef(lat, lon, h, ell=WGS84, deg=False))
    np.testing.assert_allclose(earth.geodetic_to_ecef(lat, lon, h), expected, rtol=0, atol=1e-8)


def test_ecef_to_geodetic_inverts_geodetic_to_ecef():
    """ECEF -> geodetic inverts geodetic_to_ecef to 1e-14 rad and 1e-8 m, up to 20,000 km."""
    lat, lon, h = sample_points()
    lat_back, lon_back, h_back = earth.ecef_to_geodetic(earth.geodetic_to_ecef(lat, lon, h))
    np.testing.assert_allclose(lat_back, lat, atol=1e-14)
    np.testing.assert_allclose(np.angle(np.exp(1j * (lon_back - lon))), 0.0, atol=1e-14)
    np.testing.assert_allclose(h_back, h, atol=1e-8)


def test_ecef_to_geodetic_matches_pymap3d_below_100_km():
    """Agreement with pymap3d.ecef2geodetic (whose method loses accuracy at satellite heights, 1e-6 rad at
    20,000 km, so it is compared where vehicles fly): 1e-12 rad, 1e-8 m."""
    rng = np.random.default_rng(11)
    n = 500
    lat = np.radians(rng.uniform(-89.9, 89.9, n))
    lon = np.radians(rng.uniform(-180, 180, n))
    h = rng.uniform(-400, 1e5, n)
    ecef = earth.geodetic_to_ecef(lat, lon, h)
    lat_ours, lon_ours, h_ours = earth.ecef_to_geodetic(ecef)
    p_lat, p_lon, p_h = pymap3d.ecef2geodetic(*ecef.T, ell=WGS84, deg=False)
    np.testing.assert_allclose(lat_ours, p_lat, atol=1e-12)
    np.testing.assert_allclose(lon_ours, p_lon, atol=1e-12)
    np.testing.assert_allclose(h_ours, p_h, atol=1e-8)


def test_geodetic_to_enu_matches_pymap3d():
    """The local ENU frame (the ROS `map` frame) agrees with pymap3d.geodetic2enu to 1e-8 m."""
    lat0, lon0, h0 = math.radians(30.5), math.radians(114.3), 20.0
    rng = np.random.default_rng(3)
    lat = lat0 + rng.uniform(-0.01, 0.01, 100)
    lon = lon0 + rng.uniform(-0.01, 0.01, 100)
    h = h0 + rng.uniform(-50, 3000, 100)
    enu = earth.geodetic_to_enu(lat, lon, h, origin_lat_rad=lat0, origin_lon_rad=lon0, origin_height_m=h0)
    expected = np.column_stack(pymap3d.geodetic2enu(lat, lon, h, lat0, lon0, h0, ell=WGS84, deg=False))
    np.testing.assert_allclose(enu, expected, rtol=0, atol=1e-8)


def test_radii_of_curvature_match_pymap3d():
    """M and N agree with pymap3d.rcurve to 1e-8 m."""
    lat = np.radians(np.linspace(-89, 89, 50))
    meridian, prime_vertical = earth.radii_of_curvature(np.sin(lat))
    np.testing.assert_allclose(meridian, pymap3d.rcurve.meridian(lat, ell=WGS84, deg=False), atol=1e-8)
    np.testing.assert_allclose(prime_vertical, pymap3d.rcurve.transverse(lat, ell=WGS84, deg=False), atol=1e-8)


def test_normal_gravity_is_the_spec_series_and_close_to_somigliana():
    """g follows SPEC section 2 exactly and stays within 2e-6 m/s^2 of the closed-form WGS84 Somigliana value
    at h = 0 (the series uses the GRS80 equatorial gravity 9.7803267715, 1.4e-6 above WGS84's)."""
    lat = np.radians(np.linspace(-90, 90, 37))
    for h in (0.0, 1000.0, 10000.0):
        np.testing.assert_allclose(earth.normal_gravity(np.sin(lat), h), spec_gravity(lat, h), rtol=2 * EPS)
    gamma_e, k, e2 = 9.7803253359, 0.00193185265241, SPEC_F * (2 - SPEC_F)
    s2 = np.sin(lat) ** 2
    somigliana = gamma_e * (1 + k * s2) / np.sqrt(1 - e2 * s2)
    assert np.abs(earth.normal_gravity(np.sin(lat), 0.0) - somigliana).max() < 2e-6


@pytest.mark.parametrize("name", sorted(INDEPENDENT_GRAVITY))
def test_each_gravity_model_is_its_source_formula(name):
    """series, wgs84 (NIMA TR8350.2), kf_gins and pyins reproduce their source's formula, written out in the
    test, to 1e-12 m/s^2 from pole to pole and from -400 m to 20 km."""
    model = earth.GRAVITY_MODELS[earth.GravityChoice(name)]
    lat = np.radians(np.linspace(-90, 90, 73))
    for h in (-400.0, 0.0, 350.0, 5000.0, 20000.0):
        assert np.abs(model.magnitude(np.sin(lat), h) - INDEPENDENT_GRAVITY[name](lat, h)).max() <= 1e-12


def test_gravity_models_differ_as_their_constants_say():
    """The sizes the models differ by: wgs84 and pyins lie 1.4e-6 m/s^2 below the series on the equator (GRS80's
    9.7803267715 against WGS84's 9.7803253359); kf_gins is the series itself; wgs84 and pyins part with height
    (pyins keeps only -2 g h / a)."""
    models = earth.GRAVITY_MODELS
    series, wgs84 = models[earth.GravityChoice.SERIES], models[earth.GravityChoice.WGS84]
    pyins, kf_gins = models[earth.GravityChoice.PYINS], models[earth.GravityChoice.KF_GINS]
    assert series.magnitude(0.0, 0.0) - wgs84.magnitude(0.0, 0.0) == pytest.approx(9.7803267715 - 9.7803253359,
                                                                                 abs=1e-15)
    lat = np.sin(np.radians(np.linspace(-90, 90, 19)))
    assert np.array_equal(series.magnitude(lat, 123.0), kf_gins.magnitude(lat, 123.0))
    assert np.abs(wgs84.magnitude(lat, 0.0) - pyins.magnitude(lat, 0.0)).max() < 1e-9
    difference = pyins.magnitude(0.0, 10000.0) - wgs84.magnitude(0.0, 10000.0)
    h = 10000.0  # on the equator eq. 4-3's factor is 1 - 2 (1 + f + m) h / a + 3 h^2 / a^2; pyins' 1 - 2 h / a
    expected = 9.7803253359 * (2 / SPEC_A * (SPEC_F + 0.00344978650684) * h - 3 * h**2 / SPEC_A**2)
    assert difference == pytest.approx(expected, rel=1e-6)


def test_a_gravity_model_survives_its_run_record():
    """describe() -> from_description() gives the same model, for every named one."""
    for model in earth.GRAVITY_MODELS.values():
        assert earth.GravityModel.from_description(model.describe()) == model


def test_quat_ne_is_the_ned_frame_on_the_ellipsoid():
    """The columns of C_n^e are the north, east and down unit vectors in ECEF, and lat/lon come back."""
    for lat_deg, lon_deg in ((30.5, 114.3), (-45.0, -170.0), (0.0, 0.0), (89.0, 179.9)):
        lat, lon = math.radians(lat_deg), math.radians(lon_deg)
        q = earth.quat_ne_from_geodetic(lat, lon)
        mat = np.array(dcm_from_quat(q)).reshape(3, 3)
        down = -np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat)])
        east = np.array([-math.sin(lon), math.cos(lon), 0.0])
        north = np.cross(east, down)
        np.testing.assert_allclose(mat, np.column_stack([north, east, down]), atol=4 * EPS)
        lat_back, lon_back = earth.geodetic_from_quat_ne(q)
        assert lat_back == pytest.approx(lat, abs=4 * EPS)
        assert lon_back == pytest.approx(lon, abs=4 * EPS)


def test_earth_and_transport_rates_are_the_rotation_of_the_ned_frame():
    """w_ie^n + w_en^n equals the rotation rate of C_n^e along a moving point plus the Earth's spin,
    found by differencing C_n^e(lat(t), lon(t)) (first principles, no formula shared with the code)."""
    lat0, lon0, h = math.radians(30.5), math.radians(114.3), 500.0
    velocity_n = np.array([30.0, -40.0, 0.0])
    sin_lat, cos_lat = math.sin(lat0), math.cos(lat0)
    meridian, prime_vertical = earth.radii_of_curvature(sin_lat)
    lat_rate = velocity_n[0] / (meridian + h)
    lon_rate = velocity_n[1] / ((prime_vertical + h) * cos_lat)

    def c_ne(t: float) -> np.ndarray:
        q_ne = earth.quat_ne_from_geodetic(lat0 + lat_rate * t, lon0 + lon_rate * t)
        return np.array(dcm_from_quat(q_ne)).reshape(3, 3)

    step = 1e-3
    skew = c_ne(0).T @ (c_ne(step) - c_ne(-step)) / (2 * step)  # [w_en^n x]
    w_en_numeric = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    w_en = earth.transport_rate_n(tuple(velocity_n), sin_lat, cos_lat, meridian, prime_vertical, h)
    np.testing.assert_allclose(w_en, w_en_numeric, atol=1e-13)
    w_ie_n = c_ne(0).T @ np.array([0.0, 0.0, SPEC_OMEGA_IE])
    np.testing.assert_allclose(earth.earth_rate_n(sin_lat, cos_lat), w_ie_n, atol=4 * EPS * SPEC_OMEGA_IE)


def test_rotation_rate_arrays_are_the_kernels_row_by_row():
    """rotation_rates_n_array equals earth_rate_n and transport_rate_n on each row, bit for bit."""
    from inssim_ros.core.nav.earth import earth_rate_n, radii_of_curvature, rotation_rates_n_array, transport_rate_n

    rng = np.random.default_rng(3)
    lat, height, velocity = rng.uniform(-1.4, 1.4, 20), rng.uniform(-100, 9000, 20), rng.normal(0, 50, (20, 3))
    w_ie, w_en = rotation_rates_n_array(lat, height, velocity)
    for row in range(20):
        s, c = math.sin(lat[row]), math.cos(lat[row])
        meridian, prime = radii_of_curvature(s)
        assert tuple(w_ie[row]) == earth_rate_n(s, c)
        assert tuple(w_en[row]) == transport_rate_n(tuple(velocity[row]), s, c, meridian, prime, height[row])
