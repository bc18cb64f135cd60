"""Plausibility limits (inssim_ros.core.scenario.limits), the motion envelope they are checked against, and the range
of every number of the scenario format."""

from __future__ import annotations

import copy
import math
import re

import pytest
import yaml
from conftest import REPO, scenario

from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation
from inssim_ros.core.scenario.profiles import Extreme
from inssim_ros.core.scenario.scenario import parse_scenario, parse_scenario_text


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
    ([[1, 10, 0, 0], [2, 10, 10_000, 0], [2, 10, 10_000, 0]], "motion[2]", "the speed reaches 20000 m/s at t = 30 s"),
    ([[1, 10, 0, 0], {"combined": {"duration_s": 10, "parts": [{"yaw_rate": {"rate_dps": 100_000}},
                                                               {"roll_rate": {"rate_dps": 100_000}}]}}],
     "motion[1]", "the angular rate reaches 141421 deg/s"),
    ([{"pitch_to": {"duration_s": 10, "angle_deg": -45}}, [3, 10, 100, 0], [1, 300, 0, 0]], "motion[2]",
     "the height reaches"),
])
def test_implausible_motion_is_refused_naming_the_segment(motion, field, what):
    """The envelope's extreme is named by the segment it falls in and its time: motion whose every field is within
    its own range (two speed changes of 10 km/s each; a yaw and a roll rate of 100,000 deg/s each) but whose
    sum is not."""
    with pytest.raises(ScenarioError) as caught:
        scenario(motion)
    assert caught.value.field == field and what in caught.value.message


# Scenarios that between them use every key of the format (every segment form and thesis row, every IMU error
# term, every GNSS, fix-state, heading and aiding key, sway, custom gravity): each number in them is put out of
# range below. Alternatives that exclude each other (arw or noise_density, fix states or a receiver's own noise,
# dwell times or a schedule, the Kalibr keys or the gyro/accel blocks) are in different scenarios.
EVERY_KEY = ["""\
name: every key
description: a scenario with every key of the format
seed: 7
ramp_fraction: 0.25
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 1.0, pitch_deg: 0.5, yaw_deg: 30.0}
sway:
  roll: {amplitude_deg: 2, period_s: 8, phase_deg: 10}
  pitch: {amplitude_deg: 1, period_s: 6}
  yaw: {amplitude_deg: 1, period_s: 10}
  heave: {amplitude_m: 0.5, period_s: 7, phase_deg: 30}
earth:
  gravity: custom
  custom_gravity: {equator_mps2: 9.78, sin2: 0.0053, sin4: 0.00002, sin6: 1.0e-7, sin8: 1.0e-9,
                   height_per_s2: -3.0e-6, height_sin2_per_s2: 4.0e-9, height2_per_m_s2: 7.0e-13}
truth: {method: mechanized}
imu:
  rate_hz: 100
  grade: stim300
  mounting_deg: [0.1, -0.2, 0.3]
  vibration_mode: sensor
  bias_instability_convention: plateau
  gyro:
    bias_deg_h: [1, -2, 3]
    bias_turn_on_sigma_deg_h: 1
    bias_instability_deg_h: 0.5
    bias_correlation_time_s: 1000
    scale_factor_ppm: [10, -20, 30]
    scale_factor_turn_on_sigma_ppm: 50
    scale_factor_gm_sigma_ppm: 10
    scale_factor_correlation_time_s: 500
    cross_coupling_mrad: [[0, 0.1, 0.2], [0.1, 0, 0.3], [0.2, 0.1, 0]]
    arw_deg_rt_h: 0.15
    bias_random_walk_deg_h_rt_h: 1
    g_sensitivity_deg_h_g: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    quantization_urad: 1
    range_dps: 400
    vibration: [{axis: x, amplitude_dps: 0.1, frequency_hz: 50, phase_deg: 10}]
  accel:
    bias_mg: [1, -1, 0.5]
    bias_turn_on_sigma_ug: 100
    bias_instability_mgal: 50
    bias_correlation_time_s: 1000
    scale_factor_ppm: 100
    scale_factor_turn_on_sigma_ppm: 100
    scale_factor_gm_sigma_ppm: 10
    scale_factor_correlation_time_s: 500
    cross_coupling_mrad: [[0, 0.1, 0.2], [0.1, 0, 0.3], [0.2, 0.1, 0]]
    vrw_mps_rt_h: 0.07
    bias_random_walk_ug_rt_h: 10
    quantization_mps: 1.0e-5
    range_g: 10
    vibration: [{axis: z, amplitude_mps2: 0.5, frequency_hz: 80, phase_deg: 5}]
gnss:
  rate_hz: 5
  lever_arm_m: [0.5, 0.1, -1.0]
  outages: [{start_s: 3, end_s: 5}]
  outage_pattern: {period_s: 20, duration_s: 2, first_start_s: 8}
  during_outage: no_fix
  latency_s: 0.2
  heading: {baseline_m: [1.0, 0.0, 0.0], std_deg: 0.2, pitch_std_deg: 0.4}
  fix_states:
    initial: rtk_fixed
    rtk_fixed: {position_std_m: 0.02, velocity_std_mps: 0.03, position_gm: {sigma_m: 0.01, correlation_time_s: 60},
                velocity_gm: {sigma_mps: 0.01, correlation_time_s: 30}, mean_dwell_s: 60,
                next: {rtk_float: 1, dgnss: 2}}
    rtk_float: {mean_dwell_s: 10, next: {rtk_fixed: 1}}
    dgnss: {mean_dwell_s: 10}
    single: {}
    none: {}
odometer: {grade: wheel_speed, rate_hz: 50, lever_arm_m: [0.5, 0.7, 0.3], scale_factor_ppm: 1000,
           scale_factor_turn_on_sigma_ppm: 500, noise_mps: 0.02, pulses_per_m: 100}
barometer: {grade: mems, rate_hz: 25, geoid_height_m: -10, bias_pa: 5, bias_turn_on_sigma_pa: 30,
            drift: {sigma_pa: 20, correlation_time_s: 300}, noise_pa: 1.5}
magnetometer: {grade: mems, rate_hz: 50, model_date: 2025-06-01, noise_ut: 0.3, hard_iron_ut: [10, -5, 3],
               soft_iron: [[1.02, 0.01, 0], [0.01, 0.98, 0], [0, 0, 1]]}
motion:
  - [1, 2, 0, 0]
  - [2, 2, 1, 0]
  - [3, 2, 6, 0]
  - [4, 1, 0.5, 0]
  - [5, 4, 0.2, 2]
  - [6, 2, 0.1, -0.1]
  - [7, 4, 0, 30]
  - [8, 2, 5, 0]
  - [9, 4, 2, 3]
  - [91, 4, 2, 3]
  - [10, 2, 1, -1]
  - {uniform: {duration_s: 1}}
  - {speed_change: {duration_s: 2, delta_speed_mps: 1, ramp_fraction: 0.3}}
  - {speed_to: {duration_s: 2, speed_mps: 6}}
  - {constant_acceleration: {duration_s: 1, accel_mps2: 0.2}}
  - {sine_acceleration: {duration_s: 2, amplitude_mps2: 0.2, period_s: 2}}
  - {linear_acceleration: {duration_s: 2, start_mps2: 0.1, end_mps2: -0.1}}
  - {turn: {duration_s: 4, angle_deg: -30}}
  - {yaw_rate: {duration_s: 1, rate_dps: 2}}
  - {sine_yaw_rate: {duration_s: 2, amplitude_dps: 2, period_s: 2}}
  - {cosine_yaw_rate: {duration_s: 2, amplitude_dps: 2, period_s: 2}}
  - {linear_yaw_rate: {duration_s: 2, start_dps: 1, end_dps: -1}}
  - {pitch_change: {duration_s: 2, angle_deg: 2}}
  - {pitch_rate: {duration_s: 1, rate_dps: 0.5}}
  - {sine_pitch_rate: {duration_s: 2, amplitude_dps: 0.5, period_s: 2}}
  - {cosine_pitch_rate: {duration_s: 2, amplitude_dps: 0.5, period_s: 2}}
  - {linear_pitch_rate: {duration_s: 2, start_dps: 0.5, end_dps: -0.5}}
  - {pitch_to: {duration_s: 2, angle_deg: 1}}
  - {roll_change: {duration_s: 2, angle_deg: 2}}
  - {roll_rate: {duration_s: 1, rate_dps: 0.5}}
  - {sine_roll_rate: {duration_s: 2, amplitude_dps: 0.5, period_s: 2}}
  - {cosine_roll_rate: {duration_s: 2, amplitude_dps: 0.5, period_s: 2}}
  - {linear_roll_rate: {duration_s: 2, start_dps: 0.5, end_dps: -0.5}}
  - {roll_to: {duration_s: 2, angle_deg: 0}}
  - {combined: {duration_s: 4, parts: [{turn: {angle_deg: 20}}, {speed_change: {delta_speed_mps: 1}}]}}
  - {repeat: {count: 2, motion: [[1, 1, 0, 0], {turn: {duration_s: 2, angle_deg: 10}}]}}
  - {ballistic: {duration_s: 0.2}}
  - {pitch_to: {duration_s: 2, angle_deg: 0}}
""", """\
initial: {lat_deg: -33.9, lon_deg: 18.4, h_m: 5.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 200.0}
imu:
  rate_hz: 100
  gyro: {noise_density_deg_s_rt_hz: 0.002, bias_gm_sigma_deg_h: 1, bias_correlation_time_s: 300}
  accel: {noise_density_ug_rt_hz: 60, bias_gm_sigma_mgal: 20, bias_correlation_time_s: 300}
gnss:
  grade: high
  rate_hz: 1
  position_noise_m: [0.02, 0.02, 0.05]
  velocity_noise_mps: 0.02
  position_gm: {sigma_m: 0.01, correlation_time_s: 100}
  velocity_gm: {sigma_mps: 0.01, correlation_time_s: 50}
  fix_status: gbas_fix
motion:
  - [1, 5, 0, 0]
""", """\
initial: {lat_deg: 60.0, lon_deg: 10.0, h_m: 100.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: -90.0}
imu:
  rate_hz: 200
  gyroscope_noise_density: 1.6e-4
  gyroscope_random_walk: 2.0e-5
  accelerometer_noise_density: 2.0e-3
  accelerometer_random_walk: 3.0e-4
gnss:
  fix_states:
    dgnss: {position_std_m: 0.5}
    single: {velocity_std_mps: 0.2}
    schedule: [{start_s: 0, state: dgnss}, {start_s: 2, state: single}]
motion:
  - [1, 5, 0, 0]
"""]


def _numbers(node, path: str = ""):
    """Every number in a parsed YAML tree, with its field path as the parser names it (``a.b[2][0]``)."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _numbers(value, f"{path}.{key}" if path else str(key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            yield from _numbers(value, f"{path}[{index}]")
    elif isinstance(node, int | float) and not isinstance(node, bool):
        yield path


def _replaced(node, path: str, value):
    """A copy of the tree with the number at ``path`` replaced."""
    tree = copy.deepcopy(node)
    steps = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    parent = tree
    for step in steps[:-1]:
        parent = parent[int(step[1:-1])] if step.startswith("[") else parent[step]
    last = steps[-1]
    parent[int(last[1:-1]) if last.startswith("[") else last] = value
    return tree


def _keys(node) -> set[str]:
    """Every mapping key in a parsed YAML tree, and each IMU error term's quantity (its key without the unit)."""
    keys: set[str] = set()
    if isinstance(node, dict):
        for key, value in node.items():
            keys.add(str(key))
            keys |= _keys(value)
    elif isinstance(node, list):
        for value in node:
            keys |= _keys(value)
    return keys


def test_the_scenarios_of_every_key_parse_and_use_every_key_the_parser_knows():
    """The scenarios below parse, and every key of the parser's tables appears in one of them (so that the test
    after this one reaches every number a new key adds): top level, initial state, segment forms and their keys,
    thesis row types, sway, custom gravity, imu (Kalibr keys included), every gyro and accelerometer error term,
    gnss, heading, fix states, odometer, barometer, magnetometer."""
    from inssim_ros.core.scenario import aiding_config, scenario, sensor_config

    documents = [yaml.safe_load(text) for text in EVERY_KEY]
    for text in EVERY_KEY:
        parse_scenario_text(text, source="every_key.yaml")
    used = set().union(*map(_keys, documents))
    known = {*scenario.INITIAL_KEYS, *scenario.TOP_LEVEL_OPTIONAL, *scenario.MOTION_OPTIONAL, *scenario.SEGMENT_FORMS,
             *(key for form in scenario.SEGMENT_FORMS.values() for key in form.keys), scenario.DURATION_KEY,
             scenario.COMBINED_FORM, scenario.REPEAT_FORM, *scenario.SWAY_AXES,
             *(key for _, key in scenario.SWAY_AXES.values()), *scenario.CUSTOM_GRAVITY_REQUIRED,
             *scenario.CUSTOM_GRAVITY_OPTIONAL, *sensor_config.IMU_KEYS, *sensor_config.IMU_OPTIONAL,
             *sensor_config.GNSS_OPTIONAL, *aiding_config.HEADING_KEYS, *aiding_config.HEADING_OPTIONAL,
             *aiding_config.STATE_NAMES, *aiding_config.STATE_KEYS, *aiding_config.CHAIN_KEYS,
             *aiding_config.ODOMETER_KEYS, *aiding_config.BAROMETER_KEYS, *aiding_config.MAGNETOMETER_KEYS}
    assert known - used == set()
    for sensor, quantities in sensor_config.QUANTITIES.items():
        terms = {sensor_config.split_key(key, quantities)[0] for document in documents
                 for key in (document["imu"].get(sensor.value) or {}) if key != sensor_config.VIBRATION_KEY}
        assert set(quantities) - terms == set(), sensor
    rows = {row[0] for document in documents for row in document["motion"] if isinstance(row, list)}
    assert set(scenario.THESIS_ROWS) - rows == set()


def _refused_field(document: dict) -> str | None:
    """The field a scenario is refused for (None: accepted)."""
    try:
        parse_scenario(document, source="every_key.yaml")
    except ScenarioError as exc:
        return exc.field
    return None


@pytest.mark.parametrize("index", range(len(EVERY_KEY)))
def test_every_number_of_the_scenario_format_has_a_range(index):
    """Each number of the scenarios of every key, in turn, made 1e300, -1e300 or a 400-digit whole number: refused,
    naming that field (or, for a vector checked as a whole or a thesis row's type, the list it is in). A field
    without a range, or whose range only a later check of the motion enforces, fails here."""
    document = yaml.safe_load(EVERY_KEY[index])
    paths = list(_numbers(document))
    assert len(paths) > 15
    accepted = []
    for path in paths:
        for value in (1e300, -1e300, 10**400):
            field = _refused_field(_replaced(document, path, value))
            if field not in (path, re.sub(r"\[\d+\]$", "", path)):
                accepted.append((path, value, field))
    assert accepted == []


@pytest.mark.parametrize(("path", "inside", "outside", "message"), [
    ("initial.yaw_deg", 360.0, 360.5, "360.5 deg; it must be within [-360, 360] deg (one turn either way"),
    ("initial.roll_deg", -360.0, -1e308, "-1e+308 deg; it must be within [-360, 360] deg"),
    ("barometer.geoid_height_m", -150.0, 1e9, "1e+09 m; it must be within [-150, 150] m (the geoid lies within"),
    ("gnss.heading.baseline_m[0]", 500.0, 1e6, "1e+06 m; it must be at most 500 m (both antennas are on one vehicle"),
    ("motion[17].turn.angle_deg", -36000.0, -36001.0, "-36001 deg; it must be within [-36000, 36000] deg (a segment"),
    ("imu.gyro.bias_deg_h[1]", -360000.0, -360001.0, "100 deg/s in magnitude; it must be at most 100 deg/s"),
    ("gnss.outages[0].end_s", 31_557_600, 31_557_601, "365.25 days; it must be at most 365.25 days (a run lasts"),
    ("seed", 2**63 - 1, 2**63, "9.22337e+18; it must be within [0, 9.22337e+18] (whole number)"),
])
def test_a_range_holds_at_its_edge_and_names_its_reason(path, inside, outside, message):
    """At the edge of a range the value is accepted; just beyond it (or at the issue's values: yaw 1e308, a geoid
    height of 1e9 m, a baseline of 1e6 m) refused naming the field, the range and its reason."""
    document = yaml.safe_load(EVERY_KEY[0])
    parse_scenario(_replaced(document, path, inside), source="every_key.yaml")
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(_replaced(document, path, outside), source="every_key.yaml")
    assert caught.value.field == path and message in caught.value.message, caught.value
