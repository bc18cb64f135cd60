"""Magnetometer: the field against the IGRF library at the same point, rotated into b; iron and noise."""

from __future__ import annotations

import datetime
import math

import numpy as np
import ppigrf
import pytest
from conftest import scenario
from scipy.stats import chi2
from test_gnss_heading import BANKED_TURN, euler_dcm, truth_euler

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError


def whole_run(magnetometer: dict, motion=BANKED_TURN, **kwargs):
    """The single chunk of a run with a magnetometer."""
    stream = SampleStream(scenario(motion, magnetometer=magnetometer, speed_mps=15.0, **kwargs))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    return chunk


def library_field_b(chunk, model_date: datetime.datetime, mounting_deg=(0.0, 0.0, 0.0)) -> np.ndarray:
    """ppigrf.igrf at the truth position of each sample, NED, turned into b by R_z R_y R_x of the truth's and the
    mounting's Euler angles (T)."""
    nav = chunk.truth.nav.rows(chunk.magnetometer.epoch - 1)
    east, north, up = ppigrf.igrf(np.degrees(nav.lon_rad), np.degrees(nav.lat_rad), nav.height_m / 1000.0,
                                  model_date)
    field_n = np.column_stack([north[0], east[0], -up[0]]) * 1e-9
    mat_nv = euler_dcm(*truth_euler(nav.quat_nb))
    mat_bv = euler_dcm(*np.radians(np.array(mounting_deg))[:, None])[0]  # C_b^v
    return np.einsum("ij,nkj,nk->ni", mat_bv.T, mat_nv, field_n)


def test_noise_free_field_is_the_library_at_the_truth_point():
    """A banked, climbing turn at 30.5 N, 114.3 E, IMU mounted [2, -3, 90] deg, model date 2026-06-01: the field
    equals ppigrf's at the same points and date, rotated into b, to 1e-11 of its size (50 uT: 5e-16 T); the
    magnitude is the library's whatever the attitude."""
    chunk = whole_run({"rate_hz": 20, "model_date": "2026-06-01"}, imu={"mounting_deg": [2.0, -3.0, 90.0]})
    expected = library_field_b(chunk, datetime.datetime(2026, 6, 1), (2.0, -3.0, 90.0))
    got = chunk.magnetometer.field_b
    assert len(got) == 600 and 4e-5 < np.linalg.norm(expected[0]) < 6e-5
    assert np.max(np.linalg.norm(got - expected, axis=1) / np.linalg.norm(expected, axis=1)) < 1e-11


def test_hard_and_soft_iron_and_noise():
    """Soft iron M, hard iron h = [5, -3, 12] uT and 0.4 uT noise: (measured - h - M B) / sigma over 30,000
    samples is chi-squared(n) per axis at p = 1e-4 (B the library's field in b)."""
    soft = [[1.05, 0.02, 0.0], [0.02, 0.97, -0.01], [0.0, -0.01, 1.01]]
    chunk = whole_run({"rate_hz": 50, "hard_iron_ut": [5.0, -3.0, 12.0], "soft_iron": soft, "noise_ut": 0.4},
                      motion=[{"turn": {"duration_s": 600, "angle_deg": 720}}], rate_hz=100.0)
    expected = library_field_b(chunk, datetime.datetime(2025, 1, 1)) @ np.array(soft).T + np.array([5, -3, 12]) * 1e-6
    residual = (chunk.magnetometer.field_b - expected) / 0.4e-6
    n = len(residual)
    statistic = np.sum(residual**2, axis=0)
    assert np.all((chi2.ppf(0.5e-4, n) <= statistic) & (statistic <= chi2.ppf(1 - 0.5e-4, n))), statistic
    assert np.max(np.abs(np.corrcoef(residual.T) - np.eye(3))) < 4 / math.sqrt(n)


def test_the_field_is_the_same_whatever_the_chunking():
    """Chunks of 333 and of the whole run give equal bits (the synthesis is per point, not a BLAS product)."""
    stream = SampleStream(scenario(BANKED_TURN, magnetometer={"grade": "mems"}, speed_mps=15.0))
    whole = np.concatenate([c.magnetometer.field_b for c in stream.chunks(chunk_size=stream.truth.last_epoch)])
    assert np.array_equal(whole, np.concatenate([c.magnetometer.field_b for c in stream.chunks(chunk_size=333)]))


@pytest.mark.parametrize(("magnetometer", "field", "message"), [
    ({"model_date": "2031-01-01"}, "magnetometer.model_date", "IGRF-14 covers"),
    ({"model_date": "June"}, "magnetometer.model_date", "YYYY-MM-DD"),
    ({"soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 0]]}, "magnetometer.soft_iron", "invertible"),
    ({"noise_nt": 1}, "magnetometer.noise_nt", "unknown key"),
])
def test_bad_magnetometer_blocks_name_the_field(magnetometer, field, message):
    """A bad magnetometer block is refused, naming the key and what was expected."""
    with pytest.raises(ScenarioError) as error:
        scenario(BANKED_TURN, magnetometer=magnetometer)
    assert error.value.field == field and message in error.value.message
