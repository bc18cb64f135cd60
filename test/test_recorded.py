"""The truth source of a scenario, and a recorded truth replayed (inssim_ros.core.truth.recorded)."""

from __future__ import annotations

import numpy as np
import pytest

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.scenario import parse_scenario_text
from inssim_ros.core.truth.recorded import RecordedTruth, open_truth_stream

SCENARIO = """\
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 10.0}
imu: {rate_hz: 100, grade: stim300}
gnss: {rate_hz: 5}
motion:
  - {turn: {duration_s: 8, angle_deg: 90}}
  - {uniform: {duration_s: 4}}
"""


def _arrays(chunks) -> list[np.ndarray]:
    out = []
    for chunk in chunks:
        out += [chunk.truth.epoch, chunk.truth.time_s, chunk.truth.dtheta_v, chunk.gyro.measured, chunk.accel.measured,
                chunk.truth.nav.lat_rad, chunk.truth.nav.quat_nb, chunk.gnss.lat_rad, chunk.gnss.velocity_n]
    return out


def test_a_recorded_truth_replays_the_same_stream_bit_for_bit():
    """Two passes over a recorded truth (the second one replayed) give the sample stream a fresh truth gives, every
    array equal bit for bit, in chunks of 300 as well; the recorded arrays are read-only and their size is counted."""
    scenario = parse_scenario_text(SCENARIO)
    fresh = _arrays(SampleStream(scenario, seed=4).chunks(chunk_size=300))
    recorded = RecordedTruth(open_truth_stream(scenario))
    assert recorded.nbytes == 0 and recorded.last_epoch == 1200
    for _ in range(2):
        replayed = _arrays(SampleStream(scenario, seed=4, truth=recorded, prefetch_truth=False).chunks(chunk_size=300))
        assert len(replayed) == len(fresh)
        for a, b in zip(fresh, replayed, strict=True):
            assert np.array_equal(a, b) and a.dtype == b.dtype
    assert recorded.nbytes == 1200 * 8 * (1 + 1 + 3 + 3 + 3 + 3 + 4)  # epoch, t, dtheta, dvel, lat/lon/h, v, q
    (first, *_) = recorded.chunks(chunk_size=300)
    with pytest.raises(ValueError, match="read-only"):
        first.dvel_v[0, 0] = 1.0
