"""GNSS fix states: the Markov chain's dwell times and occupancies, scripts, per-state noise and status."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import scenario
from scipy.stats import chi2
from test_gnss import ned_errors

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.sensors.fix_states import FixState, FixStateProcess
from inssim_ros.core.sensors.imu_errors import NoiseSource, noise_generator

CHAIN = {"rtk_fixed": {"mean_dwell_s": 6.0, "next": {"rtk_float": 3, "single": 1}},
         "rtk_float": {"mean_dwell_s": 2.0, "next": {"rtk_fixed": 1}},
         "single": {"mean_dwell_s": 1.0}}


def whole_run(fix_states: dict, duration_s: float, *, rate_hz: float = 10.0, gnss_rate_hz: float = 1.0):
    """The stream and its single chunk."""
    stream = SampleStream(scenario([{"uniform": {"duration_s": duration_s}}], rate_hz=rate_hz,
                                   gnss={"rate_hz": gnss_rate_hz, "fix_states": fix_states}))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    return stream, chunk


def test_dwell_times_and_occupancies_are_the_chain_s():
    """The chain above for 20,000 s read at 10 Hz: each state's mean dwell time (from the chain's jumps) within 4
    standard errors mean / sqrt(visits) of its configured value; the jump frequencies from rtk_fixed within 4 binomial
    standard errors of 3:1; each state's share of the GNSS epochs within 4 batch-means standard errors (40
    batches) of the stationary distribution pi Q = 0."""
    stream, chunk = whole_run(CHAIN, 20_000.0, gnss_rate_hz=10.0)
    process_chain = stream.gnss_model.chain()  # the same chain from the same generator gives the jumps behind it
    process = FixStateProcess(process_chain, noise_generator(stream.seed, NoiseSource.GNSS_FIX_STATE_CHAIN))
    states = process.states_at(chunk.gnss.time_s)
    times, entered = np.array([t for t, _ in process.jumps]), np.array([s for _, s in process.jumps])
    dwell = np.diff(times)
    for index, mean in enumerate((6.0, 2.0, 1.0)):
        mine = dwell[entered[:-1] == index]
        assert abs(np.mean(mine) - mean) < 4 * mean / math.sqrt(len(mine)), (index, np.mean(mine), len(mine))
    after_fixed = entered[1:][entered[:-1] == 0]
    share = np.mean(after_fixed == 1)
    assert abs(share - 0.75) < 4 * math.sqrt(0.75 * 0.25 / len(after_fixed))
    pi = process_chain.stationary_distribution()
    codes = {0: 4, 1: 5, 2: 1}  # the GGA quality written for each state
    assert np.array_equal(chunk.gnss.fix_state, np.vectorize(codes.get)(states).astype(np.int8))
    batches = np.array_split(states, 40)
    for index in range(3):
        shares = np.array([np.mean(batch == index) for batch in batches])
        assert abs(np.mean(shares) - pi[index]) < 4 * np.std(shares, ddof=1) / math.sqrt(40), (index, pi)


def test_each_state_has_its_own_noise_and_status():
    """A script: rtk_fixed (2 cm) for 3000 s, single (2.5 m default) for 3000 s, none for 1000 s: the position
    errors of each part have that state's sigma (chi-squared per axis at p = 1e-4), NavSatStatus 2, 0 and -1,
    the reported 1-sigma that of the state, and no values in the none part."""
    fix_states = {"rtk_fixed": {"position_std_m": 0.02}, "single": {}, "none": {},
                  "schedule": [{"start_s": 0, "state": "rtk_fixed"}, {"start_s": 3000, "state": "single"},
                               {"start_s": 6000, "state": "none"}]}
    _, chunk = whole_run(fix_states, 7000.0)
    gnss = chunk.gnss
    position, _ = ned_errors(chunk, gnss.epoch - 1)
    for low, high, sigma, status in ((0, 3000, 0.02, 2), (3000, 6000, 2.5, 0)):
        part = (gnss.time_s >= low) & (gnss.time_s < high)
        n = np.count_nonzero(part)
        statistic = np.sum(position[part] ** 2, axis=0) / sigma**2
        assert np.all((chi2.ppf(0.5e-4, n) <= statistic) & (statistic <= chi2.ppf(1 - 0.5e-4, n))), statistic
        assert np.all(gnss.status[part] == status) and np.allclose(gnss.position_std_m[part], sigma)
    none = gnss.time_s >= 6000
    assert np.all(gnss.status[none] == -1) and np.all(np.isnan(gnss.lat_rad[none]))
    assert np.all(gnss.fix_state[none] == 0)


def test_without_fix_states_the_receiver_is_one_state():
    """The mid grade is one DGNSS state (GGA quality 2, status SBAS) with the grade's figures."""
    stream = SampleStream(scenario([{"uniform": {"duration_s": 10}}], gnss={"grade": "mid"}))
    chain = stream.gnss_model.chain()
    assert [s.state for s in chain.states] == [FixState.DGNSS]
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    assert np.all(chunk.gnss.fix_state == 2) and np.all(chunk.gnss.status == 1)


@pytest.mark.parametrize(("gnss", "field", "message"), [
    ({"fix_states": {}}, "gnss.fix_states", "at least one state"),
    ({"grade": "high", "fix_states": {"rtk_fixed": {}}}, "gnss.grade", "inside the states"),
    ({"fix_states": {"rtk_fixed": {"mean_dwell_s": 5}}}, "gnss.fix_states.rtk_fixed.mean_dwell_s", "nowhere"),
    ({"fix_states": {"rtk_fixed": {"next": {"single": 1}}, "dgnss": {}}}, "gnss.fix_states.rtk_fixed.next.single",
     "unknown key"),
    ({"fix_states": {"single": {"mean_dwell_s": 5}, "none": {}, "schedule": [{"start_s": 0, "state": "single"}]}},
     "gnss.fix_states.single.mean_dwell_s", "either"),
    ({"fix_states": {"single": {}, "schedule": [{"start_s": 0, "state": "dgnss"}]}},
     "gnss.fix_states.schedule[0].state", "unknown value"),
])
def test_bad_fix_state_blocks_name_the_field(gnss, field, message):
    """A bad fix_states block is refused, naming the key and what was expected."""
    with pytest.raises(ScenarioError) as error:
        scenario([{"uniform": {"duration_s": 10}}], gnss=gnss)
    assert error.value.field == field and message in error.value.message
