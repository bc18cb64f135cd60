"""Plausibility limits (inssim_ros.core.scenario.limits) and the motion envelope they are checked against."""

from __future__ import annotations

import math
import re

import pytest
from conftest import REPO, scenario

from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation
from inssim_ros.core.scenario.profiles import Extreme


def test_the_documented_table_is_the_table_the_checks_read():
    """docs/design.md lists every limit with the interval and the reason the code states, and nothing else."""
    text = (REPO / "docs" / "design.md").read_text()
    rows = {name: (accepted.strip(), why.strip()) for name, accepted, why in
            re.findall(r"^  \| (\w+) \| ([^|]+) \| ([^|]+) \|$", text, flags=re.MULTILINE) if name != "quantity"}
    assert rows == {bound.value: (limit.describe(), limit.reason) for bound, limit in LIMITS.items()}


def test_a_violation_names_the_value_the_limit_and_the_reason():
    """In the unit of the limit (speed in m/s, acceleration in g, rate in deg/s); None within the limit."""
    assert violation(Bound.SPEED, 11_999.0) is None
    assert violation(Bound.SPEED, 1e6) == (f"1e+06 m/s; it must be at most 12000 m/s ({LIMITS[Bound.SPEED].reason})")
    assert violation(Bound.ACCELERATION, 9.80665 * 30_000).startswith("30000 g; it must be at most 20000 g")
    assert violation(Bound.ANGULAR_RATE, 3000.0, where=" at t = 2 s").startswith(
        f"{math.degrees(3000.0):.6g} deg/s at t = 2 s; it must be at most 114592 deg/s")
    assert violation(Bound.HEIGHT, -12_000.0) is None and violation(Bound.HEIGHT, -12_001.0) is not None


def test_the_envelope_of_a_turn_and_a_climb_is_their_closed_form():
    """A 10 deg/s turn at 10 m/s: angular rate 10 deg/s and centripetal acceleration v w = 1.745 m/s^2 (the
    ramps stay below); then a climb at 30 deg for 100 s at 10 m/s: the trapezoid rule is exact for the constant
    climb rate v sin(30 deg), so the height rises by the pitch ramp's rise plus 500 m."""
    turn = scenario([{"yaw_rate": {"duration_s": 10, "rate_dps": 10}}], speed_mps=10.0)
    extremes = turn.profile.envelope()
    assert extremes[Extreme.ANGULAR_RATE, 0] == pytest.approx(math.radians(10), rel=1e-12)
    assert extremes[Extreme.ACCELERATION, 0] == pytest.approx(10 * math.radians(10), rel=1e-12)
    assert extremes[Extreme.SPEED, 0] == 10.0
    climb = scenario([{"pitch_to": {"duration_s": 10, "angle_deg": 30}}, [1, 100, 0, 0]], speed_mps=10.0)
    ramp_only = scenario([{"pitch_to": {"duration_s": 10, "angle_deg": 30}}], speed_mps=10.0)
    rise = climb.profile.envelope()[Extreme.HEIGHT_MAX, 0] - ramp_only.profile.envelope()[Extreme.HEIGHT_MAX, 0]
    assert rise == pytest.approx(500.0, rel=1e-12)
    assert climb.profile.envelope()[Extreme.HEIGHT_MIN, 0] == 0.0


@pytest.mark.parametrize(("motion", "field", "what"), [
    ([[1, 10, 0, 0], [3, 10, 20_000, 0]], "motion[1]", "the speed reaches 20000 m/s at t = 20 s"),
    ([[1, 10, 0, 0], [8, 10, 200_000, 0]], "motion[1]", "the angular rate reaches 200000 deg/s"),
    ([{"pitch_to": {"duration_s": 10, "angle_deg": -45}}, [3, 10, 100, 0], [1, 300, 0, 0]], "motion[2]",
     "the height reaches"),
])
def test_implausible_motion_is_refused_naming_the_segment(motion, field, what):
    """The envelope's extreme is named by the segment it falls in and its time."""
    with pytest.raises(ScenarioError) as caught:
        scenario(motion)
    assert caught.value.field == field and what in caught.value.message
