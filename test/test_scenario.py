"""Scenario files: the thesis rows verbatim, the named forms, combined/repeat, and every kind of bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import MINIMAL_SCENARIO, REPO, scenario

from inssim_ros.core.scenario.profiles import Channel, motion_at
from inssim_ros.core.scenario.scenario import (
    SEGMENT_FORMS,
    THESIS_ROWS,
    ScenarioError,
    load_scenario,
    parse_scenario_text,
)


def end_state(profile) -> tuple[float, ...]:
    """(accel, speed, roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate) at the end of a profile."""
    return motion_at(profile.kernel_tables(), len(profile.boundaries_s) - 2, profile.duration_s)


def test_the_minimal_scenario_of_the_issue_works_as_written():
    """The three-row scenario from the issue: 60 s at rest, to 10 m/s in 10 s, a 90 deg turn in 20 s."""
    parsed = parse_scenario_text(MINIMAL_SCENARIO, source="minimal.yaml")
    assert [s.duration_s for s in parsed.segments] == [60.0, 10.0, 20.0]
    assert parsed.imu_rate_hz == 200.0
    assert parsed.initial.lat_rad == math.radians(30.5)
    _, speed, _, _, yaw, *_ = end_state(parsed.profile)
    assert speed == pytest.approx(10.0, rel=1e-15)
    assert yaw == pytest.approx(math.pi / 2, rel=1e-15)
    assert parsed.profile.joins == ()


THESIS_EQUIVALENTS = [
    ([1, 4, 0, 0], {"uniform": {"duration_s": 4}}),
    ([2, 4, 3, 0], {"speed_change": {"duration_s": 4, "delta_speed_mps": 3}}),
    ([3, 4, 9, 0], {"speed_to": {"duration_s": 4, "speed_mps": 9}}),
    ([4, 4, 0.5, 0], {"constant_acceleration": {"duration_s": 4, "accel_mps2": 0.5}}),
    ([5, 4, 0.5, 2], {"sine_acceleration": {"duration_s": 4, "amplitude_mps2": 0.5, "period_s": 2}}),
    ([6, 4, 0.1, 0.4], {"linear_acceleration": {"duration_s": 4, "start_mps2": 0.1, "end_mps2": 0.4}}),
    ([7, 4, 0, 30], {"turn": {"duration_s": 4, "angle_deg": 30}}),
    ([8, 4, 5, 0], {"yaw_rate": {"duration_s": 4, "rate_dps": 5}}),
    ([9, 4, 2, 6], {"sine_yaw_rate": {"duration_s": 4, "period_s": 2, "amplitude_dps": 6}}),
    ([91, 4, 2, 6], {"cosine_yaw_rate": {"duration_s": 4, "period_s": 2, "amplitude_dps": 6}}),
    ([10, 4, 1, -3], {"linear_yaw_rate": {"duration_s": 4, "start_dps": 1, "end_dps": -3}}),
]


def test_every_thesis_type_is_covered():
    """The equivalence table below covers every type of thesis table 3-1."""
    assert sorted(row[0] for row, _ in THESIS_EQUIVALENTS) == sorted(THESIS_ROWS)


@pytest.mark.parametrize(("row", "named"), THESIS_EQUIVALENTS, ids=[str(r[0]) for r, _ in THESIS_EQUIVALENTS])
def test_thesis_rows_equal_their_named_forms(row, named):
    """A verbatim thesis row and its named form give the same profile, array for array."""
    by_row = scenario([[1, 1, 0, 0], row], speed_mps=5.0).profile
    by_name = scenario([[1, 1, 0, 0], named], speed_mps=5.0).profile
    for name in ("boundaries_s", "kind", "origin_s", "base", "coef"):
        np.testing.assert_array_equal(getattr(by_row, name), getattr(by_name, name), err_msg=name)


def valid_parameters(form_name: str) -> dict:
    """A valid parameter set for a named form, from its key names."""
    values = {"period_s": 2.0, "speed_mps": 12.0, "angle_deg": 10.0}
    return {"duration_s": 4.0, **{key: values.get(key, 0.5) for key in SEGMENT_FORMS[form_name].keys}}


@pytest.mark.parametrize("form_name", sorted(SEGMENT_FORMS))
def test_every_named_form_parses_and_runs(form_name):
    """Each named form builds a segment of its duration that drives the channels it names."""
    parsed = scenario([{form_name: valid_parameters(form_name)}], speed_mps=30.0)
    (segment,) = parsed.segments
    assert segment.duration_s == 4.0
    assert parsed.profile.duration_s == 4.0


def test_smooth_pitch_and_roll_and_absolute_targets():
    """pitch_change/roll_change move by their angle; pitch_to/roll_to reach their angle from anywhere."""
    parsed = scenario([{"pitch_change": {"duration_s": 3, "angle_deg": 7}}, {"roll_change": {"duration_s": 3,
                                                                                             "angle_deg": -20}},
                       {"pitch_to": {"duration_s": 3, "angle_deg": -2}}], pitch_deg=1.0, speed_mps=5.0)
    _, _, roll, pitch, *_ = end_state(parsed.profile)
    assert math.degrees(roll) == pytest.approx(-20.0, rel=1e-14)
    assert math.degrees(pitch) == pytest.approx(-2.0, rel=1e-14)


def test_combined_segments_drive_several_channels_at_once():
    """A combined segment applies each part over its whole duration (a climbing, accelerating turn)."""
    parsed = scenario([{"combined": {"duration_s": 10, "parts": [{"turn": {"angle_deg": 45}},
                                                                 {"pitch_change": {"angle_deg": 5}},
                                                                 {"speed_change": {"delta_speed_mps": 4}}]}}],
                      speed_mps=20.0)
    (segment,) = parsed.segments
    assert set(segment.shapes) == {Channel.YAW_RATE, Channel.PITCH_RATE, Channel.ACCELERATION}
    _, speed, _, pitch, yaw, *_ = end_state(parsed.profile)
    assert (speed, math.degrees(pitch), math.degrees(yaw)) == pytest.approx((24.0, 5.0, 45.0), rel=1e-14)


def test_repeat_expands_its_segments_with_labels_per_pass():
    """repeat: count passes of its motion list, labelled so reports say which pass."""
    parsed = scenario([{"repeat": {"count": 3, "motion": [[1, 2, 0, 0], [7, 3, 0, 120]]}}], speed_mps=4.0)
    assert len(parsed.segments) == 6
    assert parsed.segments[3].label == "motion[0].repeat.motion[1] (type 7) [pass 2 of 3]"
    assert math.degrees(end_state(parsed.profile)[4]) == pytest.approx(360.0, rel=1e-14)


def test_ramp_fraction_has_a_scenario_default_and_a_per_segment_override():
    """ramp_fraction at the top applies to ramped segments without their own."""
    default = scenario([[7, 10, 0, 90]], ramp_fraction=0.5).profile
    own = scenario([{"turn": {"duration_s": 10, "angle_deg": 90, "ramp_fraction": 0.5}}]).profile
    np.testing.assert_array_equal(default.coef, own.coef)
    assert len(scenario([[7, 10, 0, 90]]).profile.boundaries_s) == 6  # 0.25 default: five pieces


GOOD_INITIAL = "initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, " \
               "yaw_deg: 0.0}\nimu: {rate_hz: 200}\n"
BAD_SCENARIOS = [
    # (YAML text, field named, words in the message)
    (GOOD_INITIAL + "motion:\n  - [1, 6, 0, 0]\n  - [1, 6, 0, 0]\n  - [1, 6, 0, 0]\n  - [12, 6, 0, 0]\n",
     "motion[3]", "unknown segment type 12"),
    (GOOD_INITIAL + "motion:\n  - [1, -5, 0, 0]\n", "motion[0][1]", "duration_s must be > 0, got -5"),
    (GOOD_INITIAL + "motion:\n  - [9, 5, 0, 3]\n", "motion[0][2]", "period_s must be > 0, got 0"),
    (GOOD_INITIAL + "motion:\n  - {uniform: {duration_s: -5}}\n", "motion[0].uniform.duration_s",
     "must be > 0, got -5"),
    (GOOD_INITIAL + "motion:\n  - [7, 10, 0, ninety]\n", "motion[0][3]", "expected a number, got str 'ninety'"),
    (GOOD_INITIAL + "motion:\n  - [7, 10, 5, 90]\n", "motion[0][2]", "type 7 does not use p3"),
    (GOOD_INITIAL + "motion:\n  - [7, 10, 90]\n", "motion[0]", "4 entries"),
    (GOOD_INITIAL + "motion:\n  - {turn: {duration_s: 10}}\n", "motion[0].turn.angle_deg", "missing"),
    (GOOD_INITIAL + "motion:\n  - {turn: {duration_s: 10, angle_deg: 9, angle_rad: 1}}\n",
     "motion[0].turn.angle_rad", "unknown key (accepted: duration_s, angle_deg, ramp_fraction)"),
    (GOOD_INITIAL + "motion:\n  - {spin: {duration_s: 10}}\n", "motion[0].spin", "unknown segment name 'spin'"),
    (GOOD_INITIAL + "motion:\n  - {turn: {duration_s: 10, angle_deg: 9, ramp_fraction: 0.7}}\n",
     "motion[0].turn.ramp_fraction", "must be in (0, 0.5]"),
    (GOOD_INITIAL + "motion:\n  - {sine_yaw_rate: {duration_s: 10, amplitude_dps: 9, period_s: 0}}\n",
     "motion[0].sine_yaw_rate.period_s", "must be > 0"),
    (GOOD_INITIAL + "motion:\n  - {uniform: {duration_s: true}}\n", "motion[0].uniform.duration_s",
     "expected a number, got bool True"),
    (GOOD_INITIAL + "motion: []\n", "motion", "non-empty list"),
    (GOOD_INITIAL + "motion:\n  - {repeat: {count: 0, motion: [[1, 1, 0, 0]]}}\n", "motion[0].repeat.count",
     "whole number >= 1"),
    (GOOD_INITIAL + "motion:\n  - combined: {duration_s: 5, parts: [{turn: {angle_deg: 9}}, {yaw_rate: {rate_dps: 1}}]}"
     "\n", "motion[0].combined.parts[1]", "yaw_rate is already set by another part"),
    (GOOD_INITIAL + "motion:\n  - combined: {duration_s: 5, parts: [{turn: {angle_deg: 9, duration_s: 5}}]}\n",
     "motion[0].combined.parts[0].turn.duration_s", "set by the combined segment"),
    ("imu: {rate_hz: 200}\nmotion:\n  - [1, 6, 0, 0]\n", "initial", "missing"),
    (GOOD_INITIAL.replace("h_m: 20.0, ", "") + "motion:\n  - [1, 6, 0, 0]\n", "initial.h_m", "missing"),
    (GOOD_INITIAL.replace("lat_deg: 30.5", "lat_deg: 95") + "motion:\n  - [1, 6, 0, 0]\n", "initial.lat_deg",
     "strictly between -90 and 90"),
    (GOOD_INITIAL.replace("rate_hz: 200", "rate_hz: fast") + "motion:\n  - [1, 6, 0, 0]\n", "imu.rate_hz",
     "expected a number"),
    (GOOD_INITIAL + "motion:\n  - [1, 6, 0, 0]\ncamera: {rate_hz: 1}\n", "camera", "unknown key"),
    (GOOD_INITIAL + "motion:\n  - {uniform: {duration_s: 1}, turn: {duration_s: 1, angle_deg: 3}}\n", "motion[0]",
     "exactly one name, got 2"),
    (GOOD_INITIAL + "motion:\n  - [1, 6, 0, 0]\ntrajectory: {file: t.csv}\n", "trajectory",
     "either a trajectory file or initial + motion"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv, format: kml}\n", "trajectory.format",
     "unknown format 'kml' (accepted: csv, gins)"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv, rate_hz: 5}\n", "trajectory.rate_hz",
     "unknown key (accepted: file, format)"),
    ("imu: {rate_hz: 100}\ntrajectory: {format: csv}\n", "trajectory.file", "missing"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {gravity: egm2008}\n", "earth.gravity",
     "unknown value 'egm2008' (accepted: series, wgs84, kf_gins, pyins, custom)"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {gravity: custom}\n", "earth.custom_gravity",
     "missing: gravity: custom takes the series coefficients (equator_mps2, sin2"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {gravity: wgs84, custom_gravity: {}}\n",
     "earth.custom_gravity", "only with gravity: custom (the model here is wgs84)"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {gravity: custom, custom_gravity: {equator_mps2: 978.03, "
     "sin2: 0.005, sin4: 0.0, height_per_s2: -3.1e-6}}\n", "earth.custom_gravity.equator_mps2",
     "must be within [9.7, 9.9] m/s^2 (normal gravity on the equator), got 978.03"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {gravity: custom, custom_gravity: {equator_mps2: 9.78, "
     "sin2: 0.005, sin4: 0.0}}\n", "earth.custom_gravity.height_per_s2", "missing"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\nearth: {geoid: egm96}\n", "earth.geoid",
     "unknown key (accepted: gravity, custom_gravity)"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\ntruth: {method: exact}\n", "truth.method",
     "exact needs motion segments; a trajectory file's truth is the forward mechanization of its inverse"),
    ("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\ntruth: {method: rk4}\n", "truth.method",
     "unknown value 'rk4' (accepted: mechanized, exact)"),
    ("initial: {lat_deg: 0, lon_deg: 0, h_m: 0, speed_mps: 0, roll_deg: 0, pitch_deg: 0, yaw_deg: 0}\n"
     "imu: {rate_hz: 100}\nmotion: [[1, 10, 0, 0]]\ntruth: {mode: exact}\n", "truth.mode",
     "unknown key (accepted: method)"),
]


@pytest.mark.parametrize(("text", "field", "words"), BAD_SCENARIOS, ids=[f for _, f, _ in BAD_SCENARIOS])
def test_bad_scenarios_name_the_file_and_the_field(text, field, words):
    """Every invalid scenario is refused with 'file: field: message'."""
    with pytest.raises(ScenarioError) as caught:
        parse_scenario_text(text, source="bad.yaml")
    assert caught.value.field == field
    assert str(caught.value).startswith(f"bad.yaml: {field}: ")
    assert words in caught.value.message


def test_the_issue_example_message_reads_as_specified():
    """An unknown type in the fourth row reads 'motion[3]: unknown segment type 12 (...)'."""
    with pytest.raises(ScenarioError, match=r"^bad\.yaml: motion\[3\]: unknown segment type 12 \(accepted: 1, 2"):
        parse_scenario_text(BAD_SCENARIOS[0][0], source="bad.yaml")


@pytest.mark.parametrize(("text", "words"), [
    ("initial: {lat_deg: 30.5\nimu: [", "YAML syntax error at line"),
    ("initial: {lat_deg: 1}\ninitial: {lat_deg: 2}\n", "duplicate key 'initial' (line 2, column 1)"),
    ("- just\n- a list\n", "expected a mapping, got list"),
    ("", "expected a mapping, got nothing"),
])
def test_files_that_are_not_scenarios(text, words):
    """YAML syntax errors (with line and column), duplicate keys and non-mappings are refused clearly."""
    with pytest.raises(ScenarioError) as caught:
        parse_scenario_text(text, source="bad.yaml")
    assert words in str(caught.value)


def test_a_missing_file_is_named(tmp_path):
    """A path that does not exist is reported with the path."""
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ScenarioError, match=rf"^{missing}: cannot read the file"):
        load_scenario(missing)


def test_the_design_notes_list_every_named_form():
    """docs/design.md documents every named segment form the parser accepts."""
    notes = (REPO / "docs" / "design.md").read_text()
    missing = [name for name in [*SEGMENT_FORMS, "combined", "repeat"] if f"`{name}`" not in notes]
    assert not missing


def test_a_missing_trajectory_file_is_named_relative_to_the_scenario(tmp_path):
    """trajectory.file is resolved next to the scenario file, and a missing one is named."""
    with pytest.raises(ScenarioError, match=rf"^{tmp_path / 'gone.csv'}: cannot read the file"):
        parse_scenario_text("imu: {rate_hz: 100}\ntrajectory: {file: gone.csv}\n", source=str(tmp_path / "s.yaml"))


def test_values_in_si_carry_si_names():
    """A key's value converted to SI is named for its SI unit (degrees become angle_rad, deg/s rate_radps); keys
    already in SI keep their names."""
    from inssim_ros.core.scenario.fields import si_factor, si_key

    assert [si_key(k) for k in ("angle_deg", "rate_dps", "period_s", "speed_mps", "accel_mps2", "h_m")] == [
        "angle_rad", "rate_radps", "period_s", "speed_mps", "accel_mps2", "h_m"]
    assert si_factor("angle_deg") == math.pi / 180.0 and si_factor("period_s") == 1.0
