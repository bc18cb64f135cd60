"""GNSS receiver: lever arm against pymap3d and closed forms, error statistics, outages, latency, rates."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from conftest import SPEC_A, SPEC_F, scenario, spec_transport_rate
from scipy.stats import chi2

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.sensors.gnss import FixStatus

QUIET = {"position_noise_m": 0.0, "velocity_noise_mps": 0.0}
ELLIPSOID = pymap3d.Ellipsoid(semimajor_axis=SPEC_A, semiminor_axis=SPEC_A * (1 - SPEC_F))


def whole_run(motion: list, gnss: dict, **kwargs):
    """The single chunk of a run and the truth rows at its GNSS epochs."""
    stream = SampleStream(scenario(motion, gnss=gnss, **kwargs))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    return chunk, chunk.gnss.epoch - 1


def mat_nb_from_quat(quat: np.ndarray) -> np.ndarray:
    """C_b^n of unit quaternions [w, x, y, z] (the standard formula, written here)."""
    w, x, y, z = quat.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], 1)


def test_antenna_position_through_ecef_matches_pymap3d():
    """Lever arm [0.8, 0.5, -1.2] m on a banked, climbing turn: the antenna's ECEF position equals pymap3d's
    ned2ecef of C_b^n l from the truth position to 1e-6 m."""
    motion = [{"combined": {"duration_s": 30, "parts": [{"turn": {"angle_deg": 120}},
                                                         {"roll_change": {"angle_deg": 20}},
                                                         {"pitch_change": {"angle_deg": 10}}]}}]
    lever = np.array([0.8, 0.5, -1.2])
    chunk, rows = whole_run(motion, {**QUIET, "rate_hz": 10, "lever_arm_m": lever.tolist()}, speed_mps=15.0)
    nav = chunk.truth.nav
    offset = mat_nb_from_quat(nav.quat_nb[rows]) @ lever
    expected = np.array(pymap3d.ned2ecef(offset[:, 0], offset[:, 1], offset[:, 2], nav.lat_rad[rows],
                                         nav.lon_rad[rows], nav.height_m[rows], ell=ELLIPSOID, deg=False)).T
    got = np.array(pymap3d.geodetic2ecef(chunk.gnss.lat_rad, chunk.gnss.lon_rad, chunk.gnss.height_m,
                                         ell=ELLIPSOID, deg=False)).T
    assert len(rows) == 300
    assert np.max(np.linalg.norm(got - expected, axis=1)) < 1e-6


def test_lever_arm_velocity_on_a_turn_is_the_closed_form():
    """10 m/s, 10 deg/s right turn, level, lever [1.0, -0.6, -1.5]: v_ant = v + C_b^n (w x l) + w_en x C_b^n l
    with w = [0, 0, yaw rate], w_en from SPEC section 2, to 1e-12 m/s; the horizontal antenna speed is
    hypot(v - w l_y, w l_x) to 1e-5 m/s (the transport-rate term, v |l| / R)."""
    omega = math.radians(10.0)
    lever = np.array([1.0, -0.6, -1.5])
    motion = [{"yaw_rate": {"duration_s": 20, "rate_dps": 10.0}}]
    chunk, rows = whole_run(motion, {**QUIET, "rate_hz": 5, "lever_arm_m": lever.tolist()}, speed_mps=10.0)
    nav = chunk.truth.nav
    mat = mat_nb_from_quat(nav.quat_nb[rows])
    lat, height, velocity = nav.lat_rad[rows], nav.height_m[rows], nav.velocity_n[rows]
    w_en = spec_transport_rate(lat, height, velocity)
    body_term = np.cross(np.array([0.0, 0.0, omega]), lever)
    expected = velocity + mat @ body_term + np.cross(w_en, mat @ lever)
    assert np.max(np.abs(chunk.gnss.velocity_n - expected)) < 1e-12
    speed = np.hypot(chunk.gnss.velocity_n[:, 0], chunk.gnss.velocity_n[:, 1])
    assert np.max(np.abs(speed - math.hypot(10.0 - omega * lever[1], omega * lever[0]))) < 1e-5


def ned_errors(chunk, rows) -> tuple[np.ndarray, np.ndarray]:
    """Position errors (m, NED, by pymap3d from the truth) and velocity errors of each fix (zero lever arm)."""
    nav = chunk.truth.nav
    position = np.array(pymap3d.geodetic2ned(chunk.gnss.lat_rad, chunk.gnss.lon_rad, chunk.gnss.height_m,
                                             nav.lat_rad[rows], nav.lon_rad[rows], nav.height_m[rows],
                                             ell=ELLIPSOID, deg=False)).T
    return position, chunk.gnss.velocity_n - nav.velocity_n[rows]


def test_white_errors_have_the_configured_sigma():
    """Low grade (3 m, 5 m/s) and custom [0.5, 0.7, 1.1] m at 10 Hz, 20,000 fixes: each axis' sum of squares
    over sigma^2 within the chi-squared(20000) bounds at p = 1e-4; axes and epochs uncorrelated (|r| < 4/sqrt(n))."""
    for gnss, position_sigma, velocity_sigma in (({"grade": "low"}, [3.0] * 3, [5.0] * 3),
                                                 ({"position_noise_m": [0.5, 0.7, 1.1]}, [0.5, 0.7, 1.1], [0.5] * 3)):
        chunk, rows = whole_run([[1, 2000, 0, 0]], {**gnss, "rate_hz": 10}, rate_hz=100.0)
        position, velocity = ned_errors(chunk, rows)
        n = len(rows)
        low, high = chi2.ppf(0.5e-4, n), chi2.ppf(1 - 0.5e-4, n)
        for errors, sigma in ((position, position_sigma), (velocity, velocity_sigma)):
            statistic = np.sum(errors**2, axis=0) / np.square(sigma)
            assert np.all((low <= statistic) & (statistic <= high)), statistic
            correlation = np.corrcoef(np.column_stack([errors[1:], errors[:-1]]).T)
            assert np.max(np.abs(correlation - np.eye(6))) < 4 / math.sqrt(n)


def test_gauss_markov_errors_have_the_configured_sigma_and_time():
    """Position GM sigma 1 m, T 30 s at 1 Hz for 40,000 s: the lag-1 correlation is exp(-1/30) within 4 of its
    standard errors sqrt((1 - phi^2) / n), and the variance within 4 of sqrt(2 sigma^4 (1 + phi^2) / ((1 - phi^2) n))
    (AR(1) sampling theory), per axis."""
    gnss = {**QUIET, "rate_hz": 1, "position_gm": {"sigma_m": 1.0, "correlation_time_s": 30.0}}
    chunk, rows = whole_run([[1, 40_000, 0, 0]], gnss, rate_hz=10.0)
    position, velocity = ned_errors(chunk, rows)
    assert np.max(np.abs(velocity)) < 1e-12
    n, phi = len(rows), math.exp(-1.0 / 30.0)
    for axis in range(3):
        x = position[:, axis]
        lag1 = np.sum(x[1:] * x[:-1]) / np.sum(x * x)
        assert abs(lag1 - phi) <= 4 * math.sqrt((1 - phi**2) / n)
        assert abs(np.mean(x * x) - 1.0) <= 4 * math.sqrt(2 * (1 + phi**2) / ((1 - phi**2) * n))


def test_outages_report_no_fix_or_stay_silent():
    """Outages [10, 20) s and 15 s every 60 s from 30 s: no_fix epochs carry status NO_FIX and NaN; silent
    leaves them out; every other epoch reports the grade's status (high: GBAS fix) with finite values."""
    gnss = {"grade": "high", "rate_hz": 2, "outages": [{"start_s": 10, "end_s": 20}],
            "outage_pattern": {"period_s": 60, "duration_s": 15, "first_start_s": 30}}
    chunk, _ = whole_run([[1, 200, 0, 0]], gnss, rate_hz=100.0)
    time = chunk.gnss.time_s
    inside = ((time >= 10) & (time < 20)) | ((time >= 30) & (np.mod(time - 30, 60) < 15))
    assert len(time) == 400 and inside.sum() == 20 + 3 * 30  # [10, 20) and [30, 45), [90, 105), [150, 165)
    assert np.all(chunk.gnss.status[inside] == FixStatus.NO_FIX) and np.all(np.isnan(chunk.gnss.lat_rad[inside]))
    assert np.all(chunk.gnss.status[~inside] == FixStatus.GBAS_FIX) and np.all(np.isfinite(chunk.gnss.lat_rad[~inside]))
    silent, _ = whole_run([[1, 200, 0, 0]], {**gnss, "during_outage": "silent"}, rate_hz=100.0)
    assert np.array_equal(silent.gnss.time_s, time[~inside])
    assert np.array_equal(silent.gnss.lat_rad, chunk.gnss.lat_rad[~inside])  # same noise realization


def test_latency_reports_the_earlier_state():
    """latency_s 0.25 at a 200 Hz IMU: the fix output at t is the noise-free antenna state at t - 0.25 s,
    across chunk boundaries (chunks of 7 epochs)."""
    motion = [{"yaw_rate": {"duration_s": 10, "rate_dps": 20.0}}]
    gnss = {**QUIET, "rate_hz": 4, "lever_arm_m": [0.5, 0.2, -1.0]}
    prompt = SampleStream(scenario(motion, gnss=gnss, speed_mps=8.0))
    late = SampleStream(scenario(motion, gnss={**gnss, "latency_s": 0.25}, speed_mps=8.0))
    fixes = {}
    for name, stream in (("prompt", prompt), ("late", late)):
        chunks = [c.gnss for c in stream.chunks(chunk_size=7)]
        fixes[name] = {f: np.concatenate([getattr(g, f) for g in chunks]) for f in ("time_s", "lat_rad", "velocity_n")}
    assert fixes["late"]["time_s"][0] == 0.5  # the first output with a state after t = 0 behind it
    shifted = np.isin(fixes["prompt"]["time_s"] + 0.25, fixes["late"]["time_s"])
    assert np.array_equal(fixes["late"]["lat_rad"], fixes["prompt"]["lat_rad"][shifted][: len(fixes["late"]["time_s"])])
    assert np.array_equal(fixes["late"]["velocity_n"],
                          fixes["prompt"]["velocity_n"][shifted][: len(fixes["late"]["time_s"])])


@pytest.mark.parametrize("gnss, message", [
    ({"rate_hz": 3}, "must divide the IMU rate"),
    ({"latency_s": 0.0033}, "whole number of IMU intervals"),
])
def test_rates_and_latency_must_fall_on_imu_epochs(gnss, message):
    """A GNSS rate that does not divide the IMU rate, or a latency between IMU epochs, is refused."""
    with pytest.raises(ValueError, match=message):
        SampleStream(scenario([[1, 10, 0, 0]], gnss=gnss))


@pytest.mark.parametrize("gnss, field, message", [
    ({"rate_hz": 50}, "gnss.rate_hz", "within [1, 20] Hz"),
    ({"grade": "survey"}, "gnss.grade", "accepted: high, mid, low"),
    ({"lever_arm_m": [1, 2]}, "gnss.lever_arm_m", "list of 3"),
    ({"outages": [{"start_s": 5, "end_s": 2}]}, "gnss.outages[0].end_s", "after start_s"),
    ({"outage_pattern": {"period_s": 10, "duration_s": 12}}, "gnss.outage_pattern.duration_s", "shorter"),
    ({"position_gm": {"sigma_m": 1}}, "gnss.position_gm.correlation_time_s", "missing"),
    ({"during_outage": "drop"}, "gnss.during_outage", "accepted: no_fix, silent"),
    ({"noise_m": 1}, "gnss.noise_m", "unknown key (accepted: grade, rate_hz"),
])
def test_bad_gnss_blocks_name_the_field(gnss, field, message):
    """Each mistake names its field and what is accepted."""
    with pytest.raises(ScenarioError) as error:
        scenario([[1, 10, 0, 0]], gnss=gnss)
    assert error.value.field == field and message in error.value.message
