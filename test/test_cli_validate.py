"""inssim_validate's check of a drive before it runs: what the validation measures must be in it."""

from __future__ import annotations

import pytest
from conftest import REPO

from inssim_ros.cli.validate import check_drive
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.scenario import load_scenario, parse_scenario_text

DRIVE = """\
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 50}
motion:
  - [1, 20, 0, 0]
"""


def test_the_shipped_validation_drive_has_fixes_and_outages():
    """config/scenarios/validation.yaml passes (a 60 s outage every 5 minutes, RTK fixes around them)."""
    path = REPO / "config" / "scenarios" / "validation.yaml"
    check_drive(str(path), load_scenario(path))


@pytest.mark.parametrize(("gnss", "accepted"), [
    ("{rate_hz: 1, outages: [{start_s: 5, end_s: 10}]}", True),  # an outage between fixes
    ("{rate_hz: 1, outages: [{start_s: 17.5, end_s: 40}]}", True),  # the last 2.5 s without a fix: an outage too
    ("{rate_hz: 1, outages: [{start_s: 5, end_s: 6}]}", True),  # one epoch lost: a gap of 2 periods (> 1.5)
    ("{rate_hz: 2, outages: [{start_s: 5.1, end_s: 5.4}]}", False),  # between the epochs at 5.0 s and 5.5 s: none lost
    ("{rate_hz: 1}", False),  # fixes throughout
    ("{rate_hz: 1, outages: [{start_s: 0, end_s: 30}]}", False),  # no fix
    ("{rate_hz: 1, latency_s: 0.5, outage_pattern: {period_s: 10, duration_s: 4}}", True),
])
def test_a_drive_needs_a_fix_and_a_gap_of_more_than_one_and_a_half_periods(gnss, accepted):
    """The gaps between the receiver's nominal fixes (and from the start, and to the end) against the evaluation's
    outage threshold of 1.5 GNSS periods; a drive without fixes or without a gap is refused naming gnss."""
    scenario = parse_scenario_text(DRIVE + f"gnss: {gnss}\n", source="drive.yaml")
    if accepted:
        check_drive("drive.yaml", scenario)
        return
    with pytest.raises(ScenarioError) as caught:
        check_drive("drive.yaml", scenario)
    assert caught.value.source == "drive.yaml" and caught.value.field == "gnss"
