"""Wheel odometer: the contact point's speed against a closed form, scale factor, noise statistics, pulse counting."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import scenario, spec_transport_rate
from scipy.stats import chi2
from test_gnss import mat_nb_from_quat

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError

TURN = [{"uniform": {"duration_s": 5}}, {"yaw_rate": {"duration_s": 20, "rate_dps": 10.0}}]
LEVER = [-1.0, 0.8, 0.3]


def whole_run(motion: list, odometer: dict, **kwargs):
    """The single chunk of a run with an odometer, and the truth rows at its epochs."""
    stream = SampleStream(scenario(motion, odometer=odometer, **kwargs))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    return chunk, chunk.odometer.epoch - 1


def test_noise_free_speed_is_the_contact_point_closed_form():
    """The minimal block (50 Hz, lever [-1.0, 0.8, 0.3], no noise) on a level 10 deg/s turn at 10 m/s, exact
    truth: speed = x of C_n^v v^n + (w_nv^v + C_n^v w_en^n) x l, with w_nv = [0, 0, yaw rate] and w_en written
    here from SPEC section 2, to 1e-9 m/s; in the turn that is 10 - w l_y (the outer wheel faster), to 1e-5."""
    chunk, rows = whole_run(TURN, {"rate_hz": 50, "lever_arm_m": LEVER, "noise_mps": 0.0}, speed_mps=10.0,
                            truth={"method": "exact"})
    nav = chunk.truth.nav
    mat = mat_nb_from_quat(nav.quat_nb[rows])
    lat, height, velocity = nav.lat_rad[rows], nav.height_m[rows], nav.velocity_n[rows]
    w_en = spec_transport_rate(lat, height, velocity)
    yaw_rate = np.where(chunk.odometer.time_s > 5.0, math.radians(10.0), 0.0)
    turning = chunk.odometer.time_s > 5.0 + 1e-9
    w_nv = np.column_stack([np.zeros_like(yaw_rate), np.zeros_like(yaw_rate), yaw_rate])
    w_ev = w_nv + np.einsum("nji,nj->ni", mat, w_en)
    expected = (np.einsum("nji,nj->ni", mat, velocity) + np.cross(w_ev, np.array(LEVER)))[:, 0]
    assert len(rows) == 25 * 50
    assert np.max(np.abs(chunk.odometer.speed_mps[turning] - expected[turning])) < 1e-9
    assert np.max(np.abs(chunk.odometer.speed_mps[turning] - (10.0 - math.radians(10.0) * LEVER[1]))) < 1e-5


def test_scale_factor_and_white_noise_have_the_configured_size():
    """Scale factor 2000 ppm and 0.05 m/s noise at 50 Hz for 400 s at 10 m/s: the mean ratio to the truth is
    1.002 within 4 standard errors, and the sum of squared residuals over sigma^2 is within chi-squared(n) at
    p = 1e-4."""
    chunk, _ = whole_run([{"uniform": {"duration_s": 400}}], {"rate_hz": 50, "scale_factor_ppm": 2000.0,
                                                            "noise_mps": 0.05}, speed_mps=10.0, rate_hz=100.0)
    odometer = chunk.odometer
    residual = odometer.speed_mps - 1.002 * odometer.true_speed_mps
    n = len(residual)
    assert abs(np.mean(residual)) < 4 * 0.05 / math.sqrt(n)
    statistic = np.sum(residual**2) / 0.05**2
    assert chi2.ppf(0.5e-4, n) <= statistic <= chi2.ppf(1 - 0.5e-4, n)
    assert abs(np.corrcoef(residual[1:], residual[:-1])[0, 1]) < 4 / math.sqrt(n)


def test_pulse_counting_keeps_the_distance_and_quantizes_the_speed():
    """100 pulses per metre at 50 Hz, 7.3 m/s for 60 s: every speed is a whole number of pulses per interval
    (quantum 0.5 m/s), their mean is the speed (the counted distance is the true distance to one pulse), and the
    rounding error stays within one quantum."""
    chunk, _ = whole_run([{"uniform": {"duration_s": 60}}], {"rate_hz": 50, "pulses_per_m": 100.0}, speed_mps=7.3,
                         rate_hz=200.0)
    odometer = chunk.odometer
    pulses = odometer.speed_mps / 0.5
    assert np.array_equal(pulses, np.round(pulses))
    assert abs(np.sum(odometer.speed_mps) / 50.0 - 7.3 * 60.0) <= 0.01 + 1e-9
    assert np.max(np.abs(odometer.speed_mps - odometer.true_speed_mps)) <= 0.5 + 1e-9


def test_the_stream_is_the_same_whatever_the_chunking():
    """Preset wheel_speed (scale draw, noise, pulses): chunks of 777 and of the whole run give equal bits."""
    stream = SampleStream(scenario(TURN, odometer={"grade": "wheel_speed", "lever_arm_m": LEVER}, speed_mps=10.0))
    whole = [c.odometer for c in stream.chunks(chunk_size=stream.truth.last_epoch)]
    pieces = [c.odometer for c in stream.chunks(chunk_size=777)]
    for name in ("epoch", "speed_mps", "true_speed_mps"):
        assert np.array_equal(np.concatenate([getattr(o, name) for o in whole]),
                              np.concatenate([getattr(o, name) for o in pieces]))


@pytest.mark.parametrize(("odometer", "field", "message"), [
    ({"rate_hz": 33}, "odometer.rate_hz", "must divide the IMU rate"),
    ({"lever_arm_m": [1.0, 2.0]}, "odometer.lever_arm_m", "list of 3 numbers"),
    ({"noise_mps": -1}, "odometer.noise_mps", ">= 0"),
    ({"noise_m": 0.1}, "odometer.noise_m", "unknown key"),
    ({"grade": "laser"}, "odometer.grade", "unknown value 'laser'"),
])
def test_bad_odometer_blocks_name_the_field(odometer, field, message):
    """A bad odometer block is refused, naming the key and what was expected."""
    with pytest.raises(ScenarioError) as error:
        scenario(TURN, odometer=odometer)
    assert error.value.field == field and message in error.value.message
