"""Scenario files: YAML in, a validated :class:`Scenario` (SI units) out (SPEC sections 4, 5).

A scenario is an IMU rate and either an initial state with a list of motion segments, or a
trajectory file (``trajectory: {file: path, format: csv|gins}``, the path relative to the
scenario file).
Every segment is either a thesis row ``[type, duration_s, p3, p4]``
(:data:`THESIS_ROWS`) or a named form ``{name: {duration_s: ..., key: ...}}``
(:data:`SEGMENT_FORMS`); a thesis row is translated to its named form and
parsed by the same code. Every key that carries a unit says it in its suffix
(:data:`inssim_ros.core.scenario.fields.UNIT_SUFFIXES`).

Any problem raises :class:`ScenarioError`, naming the file and the field.
"""

from __future__ import annotations

import bisect
import copy
import hashlib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from typing import Any

from inssim_ros.core.nav.earth import (
    DEFAULT_GRAVITY,
    GRAVITY_MODELS,
    GravityChoice,
    GravityModel,
    series_gravity,
)
from inssim_ros.core.scenario.aiding_config import parse_barometer, parse_magnetometer, parse_odometer
from inssim_ros.core.scenario.fields import (
    Fields,
    ScenarioError,
    describe,
    number,
    parse_yaml_text,
    read_text_file,
    si_key,
)
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation
from inssim_ros.core.scenario.profiles import (
    Ballistic,
    ChangeTo,
    Channel,
    Constant,
    Extreme,
    Linear,
    Oscillation,
    ProfileError,
    ProfileTable,
    Segment,
    Shape,
    Sinusoid,
    SmoothStep,
    Trapezoid,
    build_profile_table,
)
from inssim_ros.core.scenario.sensor_config import parse_gnss, parse_imu, parse_seed
from inssim_ros.core.scenario.trajectory_file import TrajectoryData, TrajectoryFormat, read_trajectory
from inssim_ros.core.sensors.barometer import BarometerModel
from inssim_ros.core.sensors.gnss import GnssModel, GnssTimingError, epoch_timing
from inssim_ros.core.sensors.imu_errors import ImuErrorModel, Sensor, VibrationMode
from inssim_ros.core.sensors.magnetometer import MagnetometerModel
from inssim_ros.core.sensors.odometer import OdometerModel
from inssim_ros.core.sensors.sampling import SensorTimingError, epoch_step

DEFAULT_RAMP_FRACTION = 0.25
RAMP_FRACTION_KEY = "ramp_fraction"


@dataclass(frozen=True)
class SegmentForm:
    """A named segment form: its keys (as written, with their units) and how its parameters become channel
    shapes; ``build`` gets them in SI under their SI names (``angle_deg`` as ``angle_rad``, :func:`si_key`)."""

    keys: tuple[str, ...]
    build: Callable[[dict[str, float]], dict[Channel, Shape]]
    positive: frozenset[str] = frozenset()  # keys that must be > 0
    ramped: bool = False  # takes an optional ramp_fraction
    bounds: Mapping[str, Bound] = field(default_factory=dict)  # a key's limit where it is not SEGMENT_KEY_BOUNDS'

    def bound(self, key: str) -> Bound:
        """The limit of one of the form's keys (:data:`SEGMENT_KEY_BOUNDS`, or the form's own)."""
        return self.bounds.get(key) or SEGMENT_KEY_BOUNDS[key]


# The limit of each segment key (docs/design.md): an angle changes by at most ANGLE_CHANGE, rates and speeds and
# accelerations stay within the motion's own limits (checked again on the sampled motion), periods within a run.
SEGMENT_KEY_BOUNDS: dict[str, Bound] = {
    "angle_deg": Bound.ANGLE_CHANGE,
    "rate_dps": Bound.ANGULAR_RATE, "amplitude_dps": Bound.ANGULAR_RATE, "start_dps": Bound.ANGULAR_RATE,
    "end_dps": Bound.ANGULAR_RATE,
    "period_s": Bound.DURATION,
    "delta_speed_mps": Bound.SPEED, "speed_mps": Bound.SPEED,
    "accel_mps2": Bound.ACCELERATION, "amplitude_mps2": Bound.ACCELERATION, "start_mps2": Bound.ACCELERATION,
    "end_mps2": Bound.ACCELERATION,
}


def _axis_forms(axis: str, channel: Channel, change_name: str) -> dict[str, SegmentForm]:
    """The rate forms of one Euler axis (yaw, pitch, roll): same shapes, one channel."""
    ramp = RAMP_FRACTION_KEY
    return {
        change_name: SegmentForm(
            ("angle_deg",), lambda p: {channel: SmoothStep(p["angle_rad"], p[ramp])}, ramped=True),
        f"{axis}_rate": SegmentForm(("rate_dps",), lambda p: {channel: Constant(p["rate_radps"])}),
        f"sine_{axis}_rate": SegmentForm(
            ("amplitude_dps", "period_s"), lambda p: {channel: Sinusoid(p["amplitude_radps"], p["period_s"])},
            positive=frozenset({"period_s"})),
        f"cosine_{axis}_rate": SegmentForm(
            ("amplitude_dps", "period_s"),
            lambda p: {channel: Sinusoid(p["amplitude_radps"], p["period_s"], 0.5 * math.pi)},
            positive=frozenset({"period_s"})),
        f"linear_{axis}_rate": SegmentForm(
            ("start_dps", "end_dps"), lambda p: {channel: Linear(p["start_radps"], p["end_radps"])}),
    }


def _absolute_angle_form(channel: Channel) -> SegmentForm:
    return SegmentForm(("angle_deg",), lambda p: {channel: ChangeTo(p["angle_rad"], SmoothStep, p[RAMP_FRACTION_KEY])},
                       ramped=True, bounds={"angle_deg": Bound.ATTITUDE_ANGLE})


SEGMENT_FORMS: dict[str, SegmentForm] = {
    "uniform": SegmentForm((), lambda p: {}),
    "speed_change": SegmentForm(
        ("delta_speed_mps",), lambda p: {Channel.ACCELERATION: Trapezoid(p["delta_speed_mps"], p[RAMP_FRACTION_KEY])},
        ramped=True),
    "speed_to": SegmentForm(
        ("speed_mps",),
        lambda p: {Channel.ACCELERATION: ChangeTo(p["speed_mps"], Trapezoid, p[RAMP_FRACTION_KEY])}, ramped=True),
    "constant_acceleration": SegmentForm(("accel_mps2",), lambda p: {Channel.ACCELERATION: Constant(p["accel_mps2"])}),
    "sine_acceleration": SegmentForm(
        ("amplitude_mps2", "period_s"),
        lambda p: {Channel.ACCELERATION: Sinusoid(p["amplitude_mps2"], p["period_s"])},
        positive=frozenset({"period_s"})),
    "linear_acceleration": SegmentForm(
        ("start_mps2", "end_mps2"), lambda p: {Channel.ACCELERATION: Linear(p["start_mps2"], p["end_mps2"])}),
    "ballistic": SegmentForm((), lambda p: {Channel.ACCELERATION: Ballistic(), Channel.PITCH_RATE: Ballistic()}),
    **_axis_forms("yaw", Channel.YAW_RATE, "turn"),
    **_axis_forms("pitch", Channel.PITCH_RATE, "pitch_change"),
    **_axis_forms("roll", Channel.ROLL_RATE, "roll_change"),
    "pitch_to": _absolute_angle_form(Channel.PITCH_RATE),
    "roll_to": _absolute_angle_form(Channel.ROLL_RATE),
}

# Thesis table 3-1: type -> (named form, key fed by p3, key fed by p4); None: must be 0.
THESIS_ROWS: dict[int, tuple[str, str | None, str | None]] = {
    1: ("uniform", None, None),
    2: ("speed_change", "delta_speed_mps", None),
    3: ("speed_to", "speed_mps", None),
    4: ("constant_acceleration", "accel_mps2", None),
    5: ("sine_acceleration", "amplitude_mps2", "period_s"),
    6: ("linear_acceleration", "start_mps2", "end_mps2"),
    7: ("turn", None, "angle_deg"),
    8: ("yaw_rate", "rate_dps", None),
    9: ("sine_yaw_rate", "period_s", "amplitude_dps"),
    91: ("cosine_yaw_rate", "period_s", "amplitude_dps"),
    10: ("linear_yaw_rate", "start_dps", "end_dps"),
}

COMBINED_FORM = "combined"
REPEAT_FORM = "repeat"
DURATION_KEY = "duration_s"

INITIAL_KEYS = ("lat_deg", "lon_deg", "h_m", "speed_mps", "roll_deg", "pitch_deg", "yaw_deg")
# The initial angles without an interval of their own (latitude, longitude and pitch have theirs, the height and
# speed their plausibility limits).
INITIAL_BOUNDS = {"roll_deg": Bound.ATTITUDE_ANGLE, "yaw_deg": Bound.ATTITUDE_ANGLE}
# The two kinds of scenario: motion segments from an initial state, or a trajectory file.
MOTION_KEYS = ("initial", "motion")
TRAJECTORY_KEY = "trajectory"
EARTH_KEY = "earth"
TRUTH_KEY = "truth"
# The aiding sensors' top-level blocks and their parsers (core.scenario.aiding_config).
AIDING_PARSERS = {"odometer": parse_odometer, "barometer": parse_barometer, "magnetometer": parse_magnetometer}
TOP_LEVEL_OPTIONAL = ("name", "description", "seed", "gnss", "odometer", "barometer", "magnetometer", EARTH_KEY,
                      TRUTH_KEY)
SWAY_KEY = "sway"
MOTION_OPTIONAL = (RAMP_FRACTION_KEY, SWAY_KEY)
DEFAULT_SEED = 0
# sway: {roll|pitch|yaw: {amplitude_deg, period_s, phase_deg?}, heave: {amplitude_m, period_s, phase_deg?}}
SWAY_AXES: dict[str, tuple[Oscillation, str]] = {
    "roll": (Oscillation.ROLL, "amplitude_deg"),
    "pitch": (Oscillation.PITCH, "amplitude_deg"),
    "yaw": (Oscillation.YAW, "amplitude_deg"),
    "heave": (Oscillation.HEAVE, "amplitude_m"),
}
# Kinematic vibration: the sensor axis a sinusoid is given on -> what it moves (None: cannot be motion).
KINEMATIC_TARGETS: dict[Sensor, tuple[Oscillation | None, ...]] = {
    Sensor.GYRO: (Oscillation.ROLL, Oscillation.PITCH, Oscillation.YAW),
    Sensor.ACCEL: (Oscillation.SURGE, None, Oscillation.HEAVE),
}
# earth: {gravity: series | wgs84 | kf_gins | pyins | custom, custom_gravity: {...}} (SPEC section 2).
GRAVITY_KEY = "gravity"
CUSTOM_GRAVITY_KEY = "custom_gravity"
CUSTOM_GRAVITY_REQUIRED = ("equator_mps2", "sin2", "sin4", "height_per_s2")
CUSTOM_GRAVITY_OPTIONAL = ("sin6", "sin8", "height_sin2_per_s2", "height2_per_m_s2")
# Normal gravity on the equator is 9.78 m/s^2 in every Earth model; outside this a coefficient is in other units.
EQUATOR_GRAVITY_RANGE_MPS2 = (9.7, 9.9)
# The series' other coefficients, in magnitude: at most 20 times the GRS80 series' own (SPEC section 2; sin6 and sin8,
# 0 there, as sin4); a larger one is in other units (per km instead of per m, a percentage).
CUSTOM_GRAVITY_FACTOR = 20.0
CUSTOM_GRAVITY_SCALE = {"sin2": 0.0052790414, "sin4": 0.0000232718, "sin6": 0.0000232718, "sin8": 0.0000232718,
                        "height_per_s2": 0.0000030876910891, "height_sin2_per_s2": 0.0000000043977311,
                        "height2_per_m_s2": 0.0000000000007211}
TRAJECTORY_KEYS = ("file",)
TRAJECTORY_OPTIONAL = ("format",)


class TruthMethod(Enum):
    """How the reference trajectory of a motion-segment scenario is computed (``truth.method``, SPEC section 4)."""

    MECHANIZED = "mechanized"  # the thesis': the forward mechanization of the exact increments
    EXACT = "exact"  # the motion itself: attitude and velocity from the profile, position by quadrature


@dataclass(frozen=True)
class InitialConditions:
    """The state at t = 0, SI units; the velocity is ``speed_mps`` along the vehicle x axis."""

    lat_rad: float
    lon_rad: float
    height_m: float
    speed_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: where it came from, its IMU rate, and its motion, which is either
    ``initial`` + ``segments`` (+ their ``profile``) or a ``trajectory`` file's data."""

    source: str
    name: str
    imu_rate_hz: float
    initial: InitialConditions | None = None
    segments: tuple[Segment, ...] = ()
    profile: ProfileTable | None = field(default=None, repr=False)
    trajectory: TrajectoryData | None = field(default=None, repr=False)
    imu_errors: ImuErrorModel = field(default_factory=ImuErrorModel)
    gnss: GnssModel | None = None
    odometer: OdometerModel | None = None
    barometer: BarometerModel | None = None
    magnetometer: MagnetometerModel | None = None
    seed: int = DEFAULT_SEED
    # Kinematic oscillations (sway, kinematic vibration): rows (target, amplitude, omega_radps, phase_rad).
    oscillations: tuple[tuple[float, float, float, float], ...] = ()
    content_sha256: str = ""  # of the scenario text (what the outputs record instead of its path)
    gravity: GravityModel = DEFAULT_GRAVITY  # earth.gravity: the one normal-gravity model of the run
    truth_method: TruthMethod = TruthMethod.MECHANIZED
    # The scenario as written (parsed YAML, keys as in the file): what run.yaml embeds instead of a path.
    document: Mapping[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def duration_s(self) -> float:
        """How long the motion (or the trajectory file) lasts."""
        return self.trajectory.duration_s if self.trajectory is not None else self.profile.duration_s


# ----------------------------------------------------------------------------- YAML
def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    return parse_scenario_text(read_text_file(path), source=str(path))


def parse_scenario_text(text: str, *, source: str = "<scenario>") -> Scenario:
    """Validate a scenario given as YAML text; its digest is the text's (UTF-8) SHA-256."""
    scenario = parse_scenario(parse_yaml_text(text, source=source), source=source)
    return replace(scenario, content_sha256=hashlib.sha256(text.encode("utf-8")).hexdigest())


# ----------------------------------------------------------------------------- validation
def _ramp_fraction(source: str, path: str, value: Any) -> float:
    ramp = number(source, path, value)
    if not 0.0 < ramp <= 0.5:
        raise ScenarioError(source, path, f"must be in (0, 0.5] (ramp time / segment duration), got {ramp}")
    return ramp


def parse_scenario(data: Any, *, source: str = "<scenario>") -> Scenario:
    """Validate a scenario given as parsed YAML (a mapping); file paths in it are relative to ``source``."""
    top = Fields(source, "", data)
    document = copy.deepcopy(dict(data))
    by_file = TRAJECTORY_KEY in data
    if by_file and any(key in data for key in MOTION_KEYS):
        raise ScenarioError(source, TRAJECTORY_KEY, "a scenario has either a trajectory file or initial + motion, "
                            "not both")
    if by_file:
        top.check_keys(("imu", TRAJECTORY_KEY), TOP_LEVEL_OPTIONAL)
    else:
        top.check_keys(("imu", *MOTION_KEYS), TOP_LEVEL_OPTIONAL + MOTION_OPTIONAL)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ScenarioError(source, "name", f"expected a string, got {describe(name)}")
    imu_rate_hz, imu_errors = parse_imu(source, data["imu"])
    sensors = {"imu_errors": imu_errors, "seed": parse_seed(source, data.get("seed", DEFAULT_SEED)),
               "gnss": parse_gnss(source, data["gnss"]) if "gnss" in data else None,
               **{key: parser(source, data[key]) for key, parser in AIDING_PARSERS.items() if key in data},
               "gravity": _parse_earth(Fields(source, EARTH_KEY, data[EARTH_KEY])) if EARTH_KEY in data
               else DEFAULT_GRAVITY}
    oscillations = _kinematic_vibration(source, imu_errors)
    if by_file:
        if oscillations:
            raise ScenarioError(source, "imu.vibration_mode", "kinematic vibration needs motion segments; a "
                                "trajectory file already is the motion (use vibration_mode: sensor)")
        if TRUTH_KEY in data and _parse_truth(Fields(source, TRUTH_KEY, data[TRUTH_KEY])) is TruthMethod.EXACT:
            raise ScenarioError(source, f"{TRUTH_KEY}.method", "exact needs motion segments; a trajectory file's "
                                "truth is the forward mechanization of its inverse (SPEC section 5)")
        trajectory = _parse_trajectory(Fields(source, TRAJECTORY_KEY, data[TRAJECTORY_KEY]))
        _check_gnss_timing(source, sensors["gnss"], imu_rate_hz, trajectory.duration_s)
        _check_aiding_rates(source, sensors, imu_rate_hz)
        return Scenario(source=source, name=name, imu_rate_hz=imu_rate_hz, trajectory=trajectory, document=document,
                        **sensors)
    if SWAY_KEY in data:
        oscillations += _parse_sway(Fields(source, SWAY_KEY, data[SWAY_KEY]))
    if oscillations:
        imu_errors = replace(imu_errors, gyro=replace(imu_errors.gyro, vibration=()),
                             accel=replace(imu_errors.accel, vibration=()))
        sensors["imu_errors"] = imu_errors

    ramp = _ramp_fraction(source, RAMP_FRACTION_KEY, data.get(RAMP_FRACTION_KEY, DEFAULT_RAMP_FRACTION))
    initial = _parse_initial(Fields(source, "initial", data["initial"]))
    motion = data["motion"]
    if not isinstance(motion, list) or not motion:
        raise ScenarioError(source, "motion", f"expected a non-empty list of segments, got {describe(motion)}")
    _check_segment_count(source, "motion", motion)
    segments = _parse_motion(source, "motion", motion, ramp)
    problem = violation(Bound.DURATION, math.fsum(segment.duration_s for segment in segments), where=" in all")
    if problem is not None:
        raise ScenarioError(source, "motion", f"the segments last {problem}")
    try:
        profile = build_profile_table(
            segments,
            speed_mps=initial.speed_mps,
            roll_rad=initial.roll_rad,
            pitch_rad=initial.pitch_rad,
            yaw_rad=initial.yaw_rad,
            gravity_mps2=float(sensors["gravity"].magnitude(math.sin(initial.lat_rad), initial.height_m)),
        )
    except ProfileError as exc:
        raise ScenarioError(source, exc.label, exc.message) from None
    _check_envelope(source, initial, segments, profile, oscillations)
    _check_gnss_timing(source, sensors["gnss"], imu_rate_hz, profile.duration_s)
    _check_aiding_rates(source, sensors, imu_rate_hz)
    truth_method = _parse_truth(Fields(source, TRUTH_KEY, data[TRUTH_KEY])) if TRUTH_KEY in data else \
        TruthMethod.MECHANIZED
    return Scenario(source=source, name=name, imu_rate_hz=imu_rate_hz, initial=initial, segments=tuple(segments),
                    profile=profile, oscillations=oscillations, document=document, truth_method=truth_method,
                    **sensors)


def _check_gnss_timing(source: str, gnss: GnssModel | None, imu_rate_hz: float, duration_s: float) -> None:
    """GNSS epochs on the scenario's IMU epochs, and a latency shorter than the run (checked again by the sample
    stream, with an overriding IMU rate)."""
    if gnss is None:
        return
    try:
        epoch_timing(gnss, imu_rate_hz, duration_s=math.floor(duration_s * imu_rate_hz * (1 + 1e-9)) / imu_rate_hz)
    except GnssTimingError as exc:
        raise ScenarioError(source, exc.field, str(exc)) from None


def _check_aiding_rates(source: str, sensors: Mapping[str, Any], imu_rate_hz: float) -> None:
    """Every aiding sensor samples on the scenario's IMU epochs (checked again by the sample stream)."""
    for key in AIDING_PARSERS:
        model = sensors.get(key)
        if model is not None:
            try:
                epoch_step(model.rate_hz, imu_rate_hz, field=f"{key}.rate_hz")
            except SensorTimingError as exc:
                raise ScenarioError(source, exc.field, str(exc)) from None


def _segment_count(source: str, path: str, motion: Any, active: set[int], memo: dict[int, int]) -> int:
    """How many segments ``motion`` expands to (repeat blocks multiplied out), without expanding it; a repeat
    whose expansion alone exceeds the limit is named. YAML anchors may share a list (counted once each, by
    ``memo``) but not contain themselves (``active``)."""
    if not isinstance(motion, list):
        return 1
    if id(motion) in memo:
        return memo[id(motion)]
    if id(motion) in active:
        raise ScenarioError(source, path, "the motion contains itself (a YAML alias of an enclosing list)")
    active.add(id(motion))
    limit = LIMITS[Bound.SEGMENTS]
    total = 0
    for index, entry in enumerate(motion):
        entry_path = f"{path}[{index}]"
        block = entry.get(REPEAT_FORM) if isinstance(entry, Mapping) and len(entry) == 1 else None
        if not isinstance(block, Mapping):
            total += 1
            continue
        count = block.get("count")
        inner = _segment_count(source, f"{entry_path}.{REPEAT_FORM}.motion", block.get("motion"), active, memo)
        if isinstance(count, int) and not isinstance(count, bool) and count * inner > limit.high:
            shown = str(count) if count < 1e20 else f"a {len(str(count))}-digit number of"
            made = f"{count * inner:.3g}" if count * inner < 1e300 else f"a {len(str(count * inner))}-digit number of"
            raise ScenarioError(source, f"{entry_path}.{REPEAT_FORM}.count", f"{shown} repetitions of {inner} "
                                f"segment(s) make {made} segments; the motion may have {limit.describe()} "
                                f"({limit.reason})")
        total += count * inner if isinstance(count, int) and count > 0 else inner
    active.discard(id(motion))
    memo[id(motion)] = total
    return total


def _check_segment_count(source: str, path: str, motion: list) -> None:
    """Refuse a motion that expands to more segments than :data:`Bound.SEGMENTS` allows, before expanding it."""
    total = _segment_count(source, path, motion, set(), {})
    limit = LIMITS[Bound.SEGMENTS]
    if total > limit.high:
        raise ScenarioError(source, path, f"expands to {total:.3g} segments; the motion may have {limit.describe()} "
                            f"({limit.reason})")


def _oscillation_extremes(oscillations: tuple[tuple[float, float, float, float], ...]) -> dict[Extreme, float]:
    """The most the kinematic oscillations add to each extreme of the motion (all peaks at once: a bound)."""
    added = dict.fromkeys(Extreme, 0.0)
    for target, amplitude, omega, _ in oscillations:
        amplitude = abs(amplitude)
        if Oscillation(int(target)) is Oscillation.HEAVE:
            added[Extreme.HEIGHT_MAX] += amplitude
            added[Extreme.HEIGHT_MIN] -= amplitude
            added[Extreme.SPEED] += amplitude * omega
            added[Extreme.ACCELERATION] += amplitude * omega * omega
        elif Oscillation(int(target)) is Oscillation.SURGE:
            added[Extreme.SPEED] += amplitude
            added[Extreme.ACCELERATION] += amplitude * omega
        else:
            added[Extreme.ANGULAR_RATE] += amplitude * omega
    return added


def _check_envelope(source: str, initial: InitialConditions, segments: list[Segment], profile: ProfileTable,
                    oscillations: tuple[tuple[float, float, float, float], ...]) -> None:
    """Refuse motion no vehicle performs: speed, acceleration, angular rate and height against :data:`LIMITS`
    (the profile sampled, plus the oscillations' peaks); the message names the segment and the time."""
    extremes = profile.envelope()
    added = _oscillation_extremes(oscillations)
    checks = ((Extreme.SPEED, Bound.SPEED, "the speed", 0.0), (Extreme.ACCELERATION, Bound.ACCELERATION,
              "the acceleration", 0.0), (Extreme.ANGULAR_RATE, Bound.ANGULAR_RATE, "the angular rate", 0.0),
              (Extreme.HEIGHT_MIN, Bound.HEIGHT, "the height", initial.height_m),
              (Extreme.HEIGHT_MAX, Bound.HEIGHT, "the height", initial.height_m))
    for extreme, bound, what, offset in checks:
        value, time_s, piece = extremes[extreme]
        problem = violation(bound, offset + value + added[extreme], where=f" at t = {time_s:.6g} s")
        if problem is not None:
            piece_start = profile.boundaries_s[int(piece)]
            index = bisect.bisect_right(profile.segment_starts_s, piece_start) - 1
            raise ScenarioError(source, segments[index].label.split(" ")[0], f"{what} reaches {problem}")


def _parse_sway(fields: Fields) -> tuple[tuple[float, float, float, float], ...]:
    """``sway``: roll/pitch/yaw angle and heave oscillations, part of the motion."""
    fields.check_keys((), tuple(SWAY_AXES))
    rows = []
    for axis, (target, amplitude_key) in SWAY_AXES.items():
        if axis not in fields.data:
            continue
        entry = Fields(fields.source, fields.sub(axis), fields.data[axis])
        entry.check_keys((amplitude_key, "period_s"), ("phase_deg",))
        omega = 2.0 * math.pi / entry.number("period_s", positive=True, bound=Bound.DURATION)
        _check_oscillation_frequency(entry.source, entry.sub("period_s"), omega)
        phase = entry.number("phase_deg", bound=Bound.ATTITUDE_ANGLE) if "phase_deg" in entry.data else 0.0
        amplitude = entry.number(amplitude_key, bound=Bound.HEAVE if target is Oscillation.HEAVE
                                 else Bound.ATTITUDE_ANGLE)
        if target is Oscillation.HEAVE:
            problem = violation(Bound.HEAVE, abs(amplitude))
        elif target is not Oscillation.YAW and abs(amplitude) >= 0.5 * math.pi:
            problem = "must be below 90 deg (ZYX Euler angles are singular at 90 deg pitch; a 90 deg roll capsizes)"
        else:
            problem = None
        if problem is not None:
            raise ScenarioError(entry.source, entry.sub(amplitude_key), problem)
        rows.append((float(target), amplitude, omega, phase))
    return tuple(rows)


def _check_oscillation_frequency(source: str, path: str, omega_radps: float) -> None:
    problem = violation(Bound.OSCILLATION_FREQUENCY, omega_radps / (2.0 * math.pi))
    if problem is not None:
        raise ScenarioError(source, path, f"the frequency {problem}")


def _kinematic_vibration(source: str, imu_errors: ImuErrorModel) -> tuple[tuple[float, float, float, float], ...]:
    """In ``kinematic`` mode, the vibration sinusoids as motion: a rate ``R sin(w t + p)`` is the angle
    ``(R / w) sin(w t + p - pi/2)``; an acceleration ``a sin(w t + p)`` along x is the speed
    ``(a / w) sin(w t + p - pi/2)``, along z the heave ``(a / w^2) sin(w t + p + pi)``."""
    if imu_errors.vibration_mode is not VibrationMode.KINEMATIC:
        return ()
    rows = []
    for sensor in Sensor:
        for index, vibration in enumerate(imu_errors.sensor(sensor).vibration):
            target = KINEMATIC_TARGETS[sensor][vibration.axis]
            if target is None:
                raise ScenarioError(source, f"imu.{sensor.value}.vibration[{index}].axis", "the vehicle model has "
                                    "no side-slip, so a lateral (y) acceleration cannot be motion; use "
                                    "vibration_mode: sensor for it")
            omega = 2.0 * math.pi * vibration.frequency_hz
            _check_oscillation_frequency(source, f"imu.{sensor.value}.vibration[{index}].frequency_hz", omega)
            if target is Oscillation.HEAVE:
                rows.append((float(target), vibration.amplitude / omega**2, omega, vibration.phase_rad + math.pi))
            else:
                rows.append((float(target), vibration.amplitude / omega, omega, vibration.phase_rad - 0.5 * math.pi))
    return tuple(rows)


def _parse_truth(fields: Fields) -> TruthMethod:
    """``truth: {method: mechanized | exact}``."""
    fields.check_keys((), ("method",))
    return fields.choice("method", {m.value: m for m in TruthMethod}, TruthMethod.MECHANIZED.value)


def _parse_earth(fields: Fields) -> GravityModel:
    """``earth: {gravity, custom_gravity}``: one of :data:`~inssim_ros.core.nav.earth.GRAVITY_MODELS`, or ``custom``
    with the series form's coefficients (SI: m/s^2, per s^2 for the height terms, per m s^2 for h^2)."""
    fields.check_keys((), (GRAVITY_KEY, CUSTOM_GRAVITY_KEY))
    choice = fields.choice(GRAVITY_KEY, {c.value: c for c in GravityChoice}, GravityChoice.SERIES.value)
    if choice is not GravityChoice.CUSTOM:
        if CUSTOM_GRAVITY_KEY in fields.data:
            raise ScenarioError(fields.source, fields.sub(CUSTOM_GRAVITY_KEY), f"only with gravity: custom (the "
                                f"model here is {choice.value})")
        return GRAVITY_MODELS[choice]
    if CUSTOM_GRAVITY_KEY not in fields.data:
        raise ScenarioError(fields.source, fields.sub(CUSTOM_GRAVITY_KEY), "missing: gravity: custom takes the "
                            f"series coefficients ({', '.join(CUSTOM_GRAVITY_REQUIRED + CUSTOM_GRAVITY_OPTIONAL)})")
    custom = Fields(fields.source, fields.sub(CUSTOM_GRAVITY_KEY), fields.data[CUSTOM_GRAVITY_KEY])
    custom.check_keys(CUSTOM_GRAVITY_REQUIRED, CUSTOM_GRAVITY_OPTIONAL)
    values = {key: custom.number(key) for key in CUSTOM_GRAVITY_REQUIRED + CUSTOM_GRAVITY_OPTIONAL
              if key in custom.data}
    low, high = EQUATOR_GRAVITY_RANGE_MPS2
    if not low <= values["equator_mps2"] <= high:
        raise ScenarioError(custom.source, custom.sub("equator_mps2"), f"must be within [{low}, {high}] m/s^2 "
                            f"(normal gravity on the equator), got {values['equator_mps2']}")
    for key, scale in CUSTOM_GRAVITY_SCALE.items():
        if key in values and not abs(values[key]) <= CUSTOM_GRAVITY_FACTOR * scale:
            raise ScenarioError(custom.source, custom.sub(key), f"{values[key]:.6g} is beyond "
                                f"{CUSTOM_GRAVITY_FACTOR * scale:.6g} in magnitude ({CUSTOM_GRAVITY_FACTOR:g} times "
                                "the GRS80 series' coefficient, SPEC section 2): a larger one is in other units")
    return series_gravity("custom", **values, source="the scenario's earth.custom_gravity")


def _parse_trajectory(fields: Fields) -> TrajectoryData:
    """``trajectory: {file, format}``: read the file (relative to the scenario's directory)."""
    fields.check_keys(TRAJECTORY_KEYS, TRAJECTORY_OPTIONAL)
    file = fields.data["file"]
    if not isinstance(file, str) or not file:
        raise ScenarioError(fields.source, fields.sub("file"), f"expected a file path, got {describe(file)}")
    format_name = fields.data.get("format", TrajectoryFormat.CSV.value)
    accepted = [f.value for f in TrajectoryFormat]
    if format_name not in accepted:
        raise ScenarioError(fields.source, fields.sub("format"), f"unknown format {format_name!r} (accepted: "
                            f"{', '.join(accepted)})")
    path = Path(fields.source).parent / file if not Path(file).is_absolute() else Path(file)
    return read_trajectory(path, TrajectoryFormat(format_name))


def _parse_initial(fields: Fields) -> InitialConditions:
    fields.check_keys(INITIAL_KEYS)
    values = {si_key(key): fields.number(key, bound=INITIAL_BOUNDS.get(key)) for key in INITIAL_KEYS}  # SI
    # Open intervals: NED and ZYX Euler angles are singular at the poles and at pitch +-90 deg.
    for key, why in (("lat_deg", "the NED frame is singular at the poles"),
                     ("pitch_deg", "ZYX Euler angles are singular at +-90 deg")):
        if not -90.0 < fields.data[key] < 90.0:
            raise ScenarioError(fields.source, fields.sub(key),
                                f"must be strictly between -90 and 90 deg ({why}), got {fields.data[key]}")
    if not -180.0 <= fields.data["lon_deg"] <= 180.0:
        raise ScenarioError(fields.source, fields.sub("lon_deg"),
                            f"must be within [-180, 180] deg, got {fields.data['lon_deg']}")
    for key, bound in (("h_m", Bound.HEIGHT), ("speed_mps", Bound.SPEED)):
        problem = violation(bound, abs(values[key]) if bound is Bound.SPEED else values[key])
        if problem is not None:
            raise ScenarioError(fields.source, fields.sub(key), problem)
    return InitialConditions(values["lat_rad"], values["lon_rad"], values["h_m"], values["speed_mps"],
                             values["roll_rad"], values["pitch_rad"], values["yaw_rad"])


def _parse_motion(source: str, path: str, entries: list, ramp: float, label_suffix: str = "") -> list[Segment]:
    segments: list[Segment] = []
    for index, entry in enumerate(entries):
        entry_path = f"{path}[{index}]"
        if isinstance(entry, list):
            segments.append(_parse_thesis_row(source, entry_path, entry, ramp, label_suffix))
        elif isinstance(entry, Mapping):
            segments.extend(_parse_named(source, entry_path, entry, ramp, label_suffix))
        else:
            raise ScenarioError(source, entry_path, "expected a thesis row [type, duration_s, p3, p4] or a named "
                                f"segment {{name: {{...}}}}, got {describe(entry)}")
    return segments


def _parse_thesis_row(source: str, path: str, row: list, ramp: float, label_suffix: str) -> Segment:
    if len(row) != 4:
        raise ScenarioError(source, path, f"a thesis row has 4 entries [type, duration_s, p3, p4], got {len(row)}")
    values = [number(source, f"{path}[{i}]", v) for i, v in enumerate(row)]
    segment_type = values[0]
    if segment_type not in THESIS_ROWS or not float(segment_type).is_integer():
        accepted = ", ".join(str(t) for t in THESIS_ROWS)
        raise ScenarioError(source, path, f"unknown segment type {row[0]!r} (accepted: {accepted})")
    segment_type = int(segment_type)
    form_name, p3_key, p4_key = THESIS_ROWS[segment_type]
    params: dict[str, Any] = {DURATION_KEY: row[1]}
    for position, key, value in ((3, p3_key, row[2]), (4, p4_key, row[3])):
        if key is None:
            if values[position - 1] != 0.0:
                raise ScenarioError(source, f"{path}[{position - 1}]",
                                    f"type {segment_type} does not use p{position}; it must be 0, got {value!r}")
        else:
            params[key] = value
    label = f"{path} (type {segment_type}){label_suffix}"
    try:
        return _build_segment(source, path, form_name, params, ramp, label, duration_given=True)
    except ScenarioError as exc:  # name the row entry the user wrote, not the named form's key
        positions = {f"{path}.{key}": (index, key) for index, key in ((1, DURATION_KEY), (2, p3_key), (3, p4_key))
                     if key is not None}
        if exc.field not in positions:
            raise
        index, key = positions[exc.field]
        raise ScenarioError(source, f"{path}[{index}]", f"{key} {exc.message}") from None


def _parse_named(source: str, path: str, entry: Mapping, ramp: float, label_suffix: str) -> list[Segment]:
    if len(entry) != 1:
        raise ScenarioError(source, path, f"a named segment has exactly one name, got {len(entry)}: "
                            f"{', '.join(map(str, entry))}")
    ((name, params),) = entry.items()
    form_path = f"{path}.{name}"
    if name == REPEAT_FORM:
        return _parse_repeat(source, form_path, params, ramp, label_suffix)
    if name == COMBINED_FORM:
        return [_parse_combined(source, form_path, params, ramp, f"{path} ({name}){label_suffix}")]
    return [_build_segment(source, form_path, name, params, ramp, f"{path} ({name}){label_suffix}",
                           duration_given=True)]


def _build_segment(source: str, path: str, name: Any, params: Any, ramp: float, label: str, *,
                   duration_given: bool, duration_s: float | None = None) -> Segment:
    """One segment of form ``name``; inside ``combined`` the duration comes from outside."""
    if name not in SEGMENT_FORMS:
        accepted = ", ".join([*SEGMENT_FORMS, COMBINED_FORM, REPEAT_FORM])
        raise ScenarioError(source, path, f"unknown segment name {name!r} (accepted: {accepted})")
    form = SEGMENT_FORMS[name]
    fields = Fields(source, path, {} if params is None and not form.keys and not duration_given else params)
    optional = (RAMP_FRACTION_KEY,) if form.ramped else ()
    required = ((DURATION_KEY,) if duration_given else ()) + form.keys
    fields.check_keys(required, optional)
    values = {si_key(key): fields.number(key, positive=key in form.positive, bound=form.bound(key))
              for key in form.keys}
    if duration_given:
        duration_s = fields.number(DURATION_KEY, positive=True, bound=Bound.DURATION)
    if form.ramped:
        given = fields.data.get(RAMP_FRACTION_KEY)
        values[RAMP_FRACTION_KEY] = ramp if given is None else _ramp_fraction(source, fields.sub(RAMP_FRACTION_KEY),
                                                                             given)
    return Segment(duration_s=duration_s, shapes=form.build(values), label=label)


def _parse_combined(source: str, path: str, params: Any, ramp: float, label: str) -> Segment:
    fields = Fields(source, path, params)
    fields.check_keys((DURATION_KEY, "parts"))
    duration_s = fields.number(DURATION_KEY, positive=True, bound=Bound.DURATION)
    parts = fields.data["parts"]
    parts_path = fields.sub("parts")
    if not isinstance(parts, list) or not parts:
        raise ScenarioError(source, parts_path, f"expected a non-empty list of named segments, got {describe(parts)}")
    shapes: dict[Channel, Shape] = {}
    for index, part in enumerate(parts):
        part_path = f"{parts_path}[{index}]"
        if not isinstance(part, Mapping) or len(part) != 1:
            raise ScenarioError(source, part_path, "expected a named segment without duration_s, e.g. "
                                "{turn: {angle_deg: 90}}")
        ((name, part_params),) = part.items()
        if isinstance(part_params, Mapping) and DURATION_KEY in part_params:
            raise ScenarioError(source, f"{part_path}.{name}.{DURATION_KEY}",
                                "set by the combined segment; remove it here")
        segment = _build_segment(source, f"{part_path}.{name}", name, part_params, ramp, label,
                                 duration_given=False, duration_s=duration_s)
        for channel, shape in segment.shapes.items():
            if channel in shapes:
                raise ScenarioError(source, part_path, f"{channel.name.lower()} is already set by another part")
            shapes[channel] = shape
    return Segment(duration_s=duration_s, shapes=shapes, label=label)


def _parse_repeat(source: str, path: str, params: Any, ramp: float, label_suffix: str) -> list[Segment]:
    fields = Fields(source, path, params)
    fields.check_keys(("count", "motion"))
    count = fields.data["count"]
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(source, fields.sub("count"), f"expected a whole number >= 1, got {describe(count)}")
    motion = fields.data["motion"]
    if not isinstance(motion, list) or not motion:
        raise ScenarioError(source, fields.sub("motion"), f"expected a non-empty list of segments, got "
                            f"{describe(motion)}")
    segments = []
    for repetition in range(count):
        suffix = f"{label_suffix} [pass {repetition + 1} of {count}]"
        segments.extend(_parse_motion(source, fields.sub("motion"), motion, ramp, suffix))
    return segments
