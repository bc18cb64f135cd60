"""Dual-antenna heading: the baseline's azimuth and elevation against rotation matrices, noise, outages."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import scenario
from scipy.stats import chi2

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.sensors.gnss import FixStatus

QUIET = {"position_noise_m": 0.0, "velocity_noise_mps": 0.0}
BANKED_TURN = [{"combined": {"duration_s": 30, "parts": [{"turn": {"angle_deg": 120}},
                                                          {"roll_change": {"angle_deg": 20}},
                                                          {"pitch_change": {"angle_deg": 10}}]}}]


def whole_run(motion: list, gnss: dict, **kwargs):
    """The single chunk of a run and the truth rows at its GNSS epochs."""
    stream = SampleStream(scenario(motion, gnss=gnss, **kwargs))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    return chunk, chunk.gnss.epoch - 1


def euler_dcm(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """C_b^n = R_z(yaw) R_y(pitch) R_x(roll) (the aerospace sequence), written here."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                     np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                     np.stack([-sp, cp * sr, cp * cr], -1)], 1)


def truth_euler(quat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw of unit quaternions [w, x, y, z] (the standard formulas, written here)."""
    w, x, y, z = quat.T
    return (np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)), np.arcsin(2 * (w * y - x * z)),
            np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def test_noise_free_heading_is_the_baseline_azimuth():
    """The minimal block (5 Hz, baseline [1.5, 0, 0], std 0) on a level turn: heading = yaw to 1e-12 rad; on a
    banked, climbing turn with baseline [0.4, 1.1, -0.2]: heading and pitch = atan2 of C_b^n b (from the truth's
    Euler angles through R_z R_y R_x) to 1e-12 rad."""
    chunk, rows = whole_run([{"turn": {"duration_s": 20, "angle_deg": 200}}],
                            {"rate_hz": 5, "heading": {"baseline_m": [1.5, 0.0, 0.0], "std_deg": 0.0}}, speed_mps=8.0)
    _, _, yaw = truth_euler(chunk.truth.nav.quat_nb[rows])
    wrapped = np.angle(np.exp(1j * (chunk.gnss.heading.heading_rad - yaw)))
    assert len(rows) == 100 and np.max(np.abs(wrapped)) < 1e-12
    baseline = np.array([0.4, 1.1, -0.2])
    chunk, rows = whole_run(BANKED_TURN, {**QUIET, "rate_hz": 10, "heading": {"baseline_m": baseline.tolist()}},
                            speed_mps=15.0)
    b_n = euler_dcm(*truth_euler(chunk.truth.nav.quat_nb[rows])) @ baseline
    heading = np.arctan2(b_n[:, 1], b_n[:, 0])
    pitch = np.arctan2(-b_n[:, 2], np.hypot(b_n[:, 0], b_n[:, 1]))
    assert np.max(np.abs(np.angle(np.exp(1j * (chunk.gnss.heading.heading_rad - heading))))) < 1e-12
    assert np.max(np.abs(chunk.gnss.heading.pitch_rad - pitch)) < 1e-12


def test_heading_noise_has_the_configured_sigma():
    """std 0.2 deg, pitch 0.4 deg at 10 Hz for 2000 s: sums of squared errors over sigma^2 within chi-squared(n)
    at p = 1e-4, and the heading errors of consecutive epochs uncorrelated (|r| < 4/sqrt(n))."""
    chunk, rows = whole_run([{"uniform": {"duration_s": 2000}}],
                            {"rate_hz": 10, "heading": {"baseline_m": [1.0, 0, 0], "std_deg": 0.2,
                                                        "pitch_std_deg": 0.4}}, speed_mps=5.0, rate_hz=100.0)
    _, pitch, yaw = truth_euler(chunk.truth.nav.quat_nb[rows])
    n = len(rows)
    for errors, sigma in ((np.angle(np.exp(1j * (chunk.gnss.heading.heading_rad - yaw))), 0.2),
                          (chunk.gnss.heading.pitch_rad - pitch, 0.4)):
        statistic = np.sum(errors**2) / math.radians(sigma) ** 2
        assert chi2.ppf(0.5e-4, n) <= statistic <= chi2.ppf(1 - 0.5e-4, n)
        assert abs(np.corrcoef(errors[1:], errors[:-1])[0, 1]) < 4 / math.sqrt(n)


def test_no_heading_without_a_fix():
    """In an outage (no_fix) the heading is NaN exactly where the fix is; silent outages drop both."""
    gnss = {"rate_hz": 5, "outages": [{"start_s": 4, "end_s": 7}], "heading": {"baseline_m": [1.2, 0, 0]}}
    chunk, _ = whole_run([{"uniform": {"duration_s": 10}}], gnss, speed_mps=3.0)
    no_fix = chunk.gnss.status == FixStatus.NO_FIX
    assert np.count_nonzero(no_fix) == 15
    assert np.array_equal(np.isnan(chunk.gnss.heading.heading_rad), no_fix)
    chunk, _ = whole_run([{"uniform": {"duration_s": 10}}], {**gnss, "during_outage": "silent"}, speed_mps=3.0)
    assert len(chunk.gnss.heading) == len(chunk.gnss) == 35 and not np.any(np.isnan(chunk.gnss.heading.heading_rad))


@pytest.mark.parametrize(("heading", "field", "message"), [
    ({"baseline_m": [0.05, 0, 0]}, "gnss.heading.baseline_m", "at least 0.1 m"),
    ({"std_deg": 0.1}, "gnss.heading.baseline_m", "missing"),
    ({"baseline_m": [1, 0, 0], "std_deg": -1}, "gnss.heading.std_deg", ">= 0"),
])
def test_bad_heading_blocks_name_the_field(heading, field, message):
    """A bad heading block is refused, naming the key and what was expected."""
    with pytest.raises(ScenarioError) as error:
        scenario([{"uniform": {"duration_s": 10}}], gnss={"heading": heading})
    assert error.value.field == field and message in error.value.message
