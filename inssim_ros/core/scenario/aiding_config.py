"""The aiding sensors' blocks of a scenario: ``odometer``, ``barometer``, ``magnetometer``, and inside ``gnss`` the
dual-antenna ``heading`` and the ``fix_states`` (datasheet units in, SI models out).

Each block may name a ``grade`` (a preset, :data:`ODOMETER_PRESETS` and the tables below); its explicit keys
override the preset's. Every key says its unit (``noise_mps``, ``scale_factor_ppm``, ``noise_ut``).
"""

from __future__ import annotations

import math
from dataclasses import replace
from datetime import date
from enum import Enum
from typing import Any

import numpy as np

from inssim_ros.core.scenario.fields import Fields, ScenarioError, describe, matrix3, number, vector3
from inssim_ros.core.scenario.limits import Bound, violation
from inssim_ros.core.sensors.barometer import BarometerModel
from inssim_ros.core.sensors.fix_states import FIX_STATE_FIGURES, FixState, FixStateChain, FixStateModel
from inssim_ros.core.sensors.gnss_heading import MIN_BASELINE_M, HeadingModel
from inssim_ros.core.sensors.imu_errors import GaussMarkov
from inssim_ros.core.sensors.magnetometer import (
    IGRF_FIRST_YEAR,
    IGRF_LAST_YEAR,
    MagnetometerModel,
    geomagnetic_library_missing,
)
from inssim_ros.core.sensors.odometer import ODOMETER_PRESETS, OdometerGrade, OdometerModel

_DEG = math.pi / 180.0
_PPM = 1e-6
_MICROTESLA = 1e-6


def _three(source: str, path: str, value: Any, *, bound: Bound, factor: float = 1.0) -> np.ndarray:
    """Exactly three numbers (a lever arm, a baseline), each within ``bound`` (in SI by ``factor``)."""
    if not (isinstance(value, list) and len(value) == 3):
        raise ScenarioError(source, path, f"expected a list of 3 numbers, got {describe(value)}")
    return vector3(source, path, value, bound=bound, factor=factor)


def _with_preset(fields: Fields, presets: dict, grades: type[Enum], default: Enum) -> tuple[Enum, dict[str, Any]]:
    """The grade and the block's keys over the grade's (``grade`` itself left out)."""
    grade = fields.choice("grade", {g.value: g for g in grades}, default.value)
    return grade, {**presets[grade], **{k: v for k, v in fields.data.items() if k != "grade"}}


def _rate(fields: Fields, values: dict[str, Any], default_hz: float) -> float:
    return number(fields.source, fields.sub("rate_hz"), values.get("rate_hz", default_hz), positive=True)


def _gauss_markov(source: str, path: str, data: Any, sigma_key: str, bound: Bound, shape: int = 3) -> GaussMarkov:
    fields = Fields(source, path, data)
    fields.check_keys((sigma_key, "correlation_time_s"))
    sigma_path = fields.sub(sigma_key)
    sigma = (vector3(source, sigma_path, fields.data[sigma_key], non_negative=True, bound=bound) if shape == 3 else
             np.array([number(source, sigma_path, fields.data[sigma_key], non_negative=True, bound=bound)]))
    return GaussMarkov(sigma=sigma, correlation_time_s=np.full(
        shape, fields.number("correlation_time_s", positive=True, bound=Bound.DURATION)))


def gnss_error_terms(fields: Fields, *, white_keys: tuple[str, str]) -> dict[str, Any]:
    """A receiver's (or a fix state's) error terms as :class:`~inssim_ros.core.sensors.gnss.GnssModel` /
    ``FixStateModel`` fields: the white 1-sigma under ``white_keys`` (position m, velocity m/s; one number or one
    per N/E/D axis) and ``position_gm: {sigma_m, correlation_time_s}``, ``velocity_gm: {sigma_mps, ...}``."""
    source, changes = fields.source, {}
    bounds = (Bound.POSITION_SIGMA, Bound.VELOCITY_SIGMA)
    for key, target, bound in zip(white_keys, ("position_sigma_m", "velocity_sigma_mps"), bounds, strict=True):
        if key in fields.data:
            changes[target] = vector3(source, fields.sub(key), fields.data[key], non_negative=True, bound=bound)
    for (key, sigma_key), bound in zip((("position_gm", "sigma_m"), ("velocity_gm", "sigma_mps")), bounds,
                                       strict=True):
        if key in fields.data:
            changes[key] = _gauss_markov(source, fields.sub(key), fields.data[key], sigma_key, bound)
    return changes


# ----------------------------------------------------------------------------- odometer
ODOMETER_KEYS = ("grade", "rate_hz", "lever_arm_m", "scale_factor_ppm", "scale_factor_turn_on_sigma_ppm", "noise_mps",
                 "pulses_per_m")


def parse_odometer(source: str, data: Any) -> OdometerModel:
    """``odometer: {rate_hz, lever_arm_m (contact point, vehicle frame FRD), scale_factor_ppm,
    scale_factor_turn_on_sigma_ppm, noise_mps, pulses_per_m, grade}``."""
    fields = Fields(source, "odometer", data if data is not None else {})
    fields.check_keys((), ODOMETER_KEYS)
    grade, values = _with_preset(fields, ODOMETER_PRESETS, OdometerGrade, OdometerGrade.IDEAL)
    lever = np.zeros(3)
    if "lever_arm_m" in values:
        lever = _three(source, fields.sub("lever_arm_m"), values["lever_arm_m"], bound=Bound.LEVER_ARM)
        problem = violation(Bound.LEVER_ARM, float(np.linalg.norm(lever)))
        if problem is not None:
            raise ScenarioError(source, fields.sub("lever_arm_m"), problem)

    def value(key: str, bound: Bound, factor: float = 1.0, **checks: bool) -> float:
        return number(source, fields.sub(key), values.get(key, 0.0), bound=bound, factor=factor, **checks) * factor

    return OdometerModel(grade=grade.value, rate_hz=_rate(fields, values, 50.0), lever_arm_v_m=lever,
                         scale_factor=value("scale_factor_ppm", Bound.SCALE_FACTOR, _PPM),
                         scale_factor_turn_on_sigma=value("scale_factor_turn_on_sigma_ppm", Bound.SCALE_FACTOR, _PPM,
                                                          non_negative=True),
                         noise_mps=value("noise_mps", Bound.VELOCITY_SIGMA, non_negative=True),
                         pulses_per_m=value("pulses_per_m", Bound.ODOMETER_PULSES, non_negative=True))


# ----------------------------------------------------------------------------- barometer
class BarometerGrade(Enum):
    """Barometer presets."""

    IDEAL = "ideal"
    MEMS = "mems"  # a MEMS pressure sensor (MS5611 / BMP388 class) on a vehicle


BAROMETER_PRESETS: dict[BarometerGrade, dict[str, Any]] = {
    BarometerGrade.IDEAL: {},
    # ~1.5 Pa rms at high oversampling (~0.13 m); drift with weather and temperature, 20 Pa over minutes; +-1 hPa
    # absolute accuracy (3 sigma) as turn-on.
    BarometerGrade.MEMS: {"noise_pa": 1.5, "bias_turn_on_sigma_pa": 33.0,
                          "drift": {"sigma_pa": 20.0, "correlation_time_s": 300.0}},
}
BAROMETER_KEYS = ("grade", "rate_hz", "geoid_height_m", "bias_pa", "bias_turn_on_sigma_pa", "drift", "noise_pa")


def parse_barometer(source: str, data: Any) -> BarometerModel:
    """``barometer: {rate_hz, geoid_height_m, bias_pa, bias_turn_on_sigma_pa, drift: {sigma_pa, correlation_time_s},
    noise_pa, grade}``."""
    fields = Fields(source, "barometer", data if data is not None else {})
    fields.check_keys((), BAROMETER_KEYS)
    _, values = _with_preset(fields, BAROMETER_PRESETS, BarometerGrade, BarometerGrade.IDEAL)
    model = BarometerModel(rate_hz=_rate(fields, values, 25.0))
    changes: dict[str, Any] = {}
    for key, bound, checks in (("geoid_height_m", Bound.GEOID_HEIGHT, {}), ("bias_pa", Bound.PRESSURE_ERROR, {}),
                               ("bias_turn_on_sigma_pa", Bound.PRESSURE_ERROR, {"non_negative": True}),
                               ("noise_pa", Bound.PRESSURE_ERROR, {"non_negative": True})):
        if key in values:
            changes[key] = number(source, fields.sub(key), values[key], bound=bound, **checks)
    if "drift" in values:
        changes["drift"] = _gauss_markov(source, fields.sub("drift"), values["drift"], "sigma_pa",
                                         Bound.PRESSURE_ERROR, shape=1)
    return replace(model, **changes)


# ----------------------------------------------------------------------------- magnetometer
class MagnetometerGrade(Enum):
    """Magnetometer presets."""

    IDEAL = "ideal"
    MEMS = "mems"  # a MEMS magnetometer (LIS3MDL / AK09916 class)


MAGNETOMETER_PRESETS: dict[MagnetometerGrade, dict[str, Any]] = {
    MagnetometerGrade.IDEAL: {},
    MagnetometerGrade.MEMS: {"noise_ut": 0.3},
}
MAGNETOMETER_KEYS = ("grade", "rate_hz", "model_date", "noise_ut", "hard_iron_ut", "soft_iron")


def parse_magnetometer(source: str, data: Any) -> MagnetometerModel:
    """``magnetometer: {rate_hz, model_date (YYYY-MM-DD), noise_ut, hard_iron_ut [x, y, z], soft_iron (3x3), grade}``
    (axes of the IMU frame b)."""
    fields = Fields(source, "magnetometer", data if data is not None else {})
    fields.check_keys((), MAGNETOMETER_KEYS)
    missing = geomagnetic_library_missing()
    if missing is not None:
        raise ScenarioError(source, "magnetometer", missing)
    _, values = _with_preset(fields, MAGNETOMETER_PRESETS, MagnetometerGrade, MagnetometerGrade.IDEAL)
    model = MagnetometerModel(rate_hz=_rate(fields, values, 50.0))
    changes: dict[str, Any] = {}
    if "model_date" in values:
        changes["model_date"] = _model_date(source, fields.sub("model_date"), values["model_date"])
    if "noise_ut" in values:
        noise = vector3(source, fields.sub("noise_ut"), values["noise_ut"], non_negative=True,
                        bound=Bound.MAGNETIC_FIELD, factor=_MICROTESLA)
        changes["noise_t"] = noise * _MICROTESLA
    if "hard_iron_ut" in values:
        changes["hard_iron_t"] = _three(source, fields.sub("hard_iron_ut"), values["hard_iron_ut"],
                                        bound=Bound.MAGNETIC_FIELD, factor=_MICROTESLA) * _MICROTESLA
    if "soft_iron" in values:
        soft = matrix3(source, fields.sub("soft_iron"), values["soft_iron"], bound=Bound.SOFT_IRON)
        if abs(np.linalg.det(soft)) < 1e-3:
            raise ScenarioError(source, fields.sub("soft_iron"), "must be invertible (a sensor that loses an axis "
                                "of the field); the identity is no soft iron")
        changes["soft_iron"] = soft
    return replace(model, **changes)


def _model_date(source: str, path: str, value: Any) -> date:
    if isinstance(value, date):
        moment = value  # YAML reads an unquoted 2025-06-01 as a date
    else:
        try:
            moment = date.fromisoformat(str(value))
        except ValueError:
            raise ScenarioError(source, path, f"expected a date YYYY-MM-DD, got {describe(value)}") from None
    if not IGRF_FIRST_YEAR <= moment.year < IGRF_LAST_YEAR:
        raise ScenarioError(source, path, f"IGRF-14 covers {IGRF_FIRST_YEAR} to {IGRF_LAST_YEAR}, got {moment}")
    return moment


# ----------------------------------------------------------------------------- gnss.heading and gnss.fix_states
HEADING_KEYS = ("baseline_m",)
HEADING_OPTIONAL = ("std_deg", "pitch_std_deg")


def parse_heading(source: str, path: str, data: Any) -> HeadingModel:
    """``heading: {baseline_m: [x, y, z] (vehicle frame FRD, primary to secondary antenna), std_deg,
    pitch_std_deg (default: std_deg)}``."""
    fields = Fields(source, path, data)
    fields.check_keys(HEADING_KEYS, HEADING_OPTIONAL)
    baseline = _three(source, fields.sub("baseline_m"), fields.data["baseline_m"], bound=Bound.ANTENNA_BASELINE)
    length = float(np.linalg.norm(baseline))
    if length < MIN_BASELINE_M:
        raise ScenarioError(source, fields.sub("baseline_m"), f"the baseline must be at least {MIN_BASELINE_M:g} m "
                            f"long, got {length:g} m")
    problem = violation(Bound.ANTENNA_BASELINE, length, where=" long")
    if problem is not None:
        raise ScenarioError(source, fields.sub("baseline_m"), f"the baseline is {problem}")
    heading_std = fields.number("std_deg", non_negative=True, bound=Bound.ANGLE_SIGMA) if "std_deg" in fields.data \
        else 0.0
    pitch_std = fields.number("pitch_std_deg", non_negative=True, bound=Bound.ANGLE_SIGMA) \
        if "pitch_std_deg" in fields.data else heading_std
    return HeadingModel(baseline_v_m=baseline, heading_std_rad=heading_std, pitch_std_rad=pitch_std)


STATE_NAMES = {state.value: state for state in FixState}
STATE_KEYS = ("position_std_m", "velocity_std_mps", "position_gm", "velocity_gm", "mean_dwell_s", "next")
CHAIN_KEYS = ("initial", "schedule")


def parse_fix_states(source: str, path: str, data: Any) -> FixStateChain:
    """``fix_states: {<state>: {position_std_m, velocity_std_mps, position_gm, velocity_gm, mean_dwell_s, next:
    {<state>: weight}}, ..., initial: <state>, schedule: [{start_s, state}, ...]}`` (module
    :mod:`~inssim_ros.core.sensors.fix_states`); a schedule replaces the dwell times."""
    fields = Fields(source, path, data)
    fields.check_keys((), (*STATE_NAMES, *CHAIN_KEYS))
    named = [STATE_NAMES[key] for key in fields.data if key in STATE_NAMES]
    if not named:
        raise ScenarioError(source, path, f"give at least one state ({', '.join(STATE_NAMES)})")
    if "initial" in fields.data:
        initial = fields.choice("initial", {s.value: s for s in named}, named[0].value)
        named.remove(initial)
        named.insert(0, initial)
    scripted = "schedule" in fields.data
    states = tuple(_fix_state(source, fields.sub(state.value), state, fields.data[state.value], named, scripted)
                   for state in named)
    chain = FixStateChain(states)
    if scripted:
        chain = replace(chain, schedule=_schedule(source, fields.sub("schedule"), fields.data["schedule"], chain))
    return chain


def _fix_state(source: str, path: str, state: FixState, data: Any, named: list[FixState],
               scripted: bool) -> FixStateModel:
    fields = Fields(source, path, data if data is not None else {})
    fields.check_keys((), STATE_KEYS)
    position, velocity = FIX_STATE_FIGURES[state]
    model = FixStateModel(state=state, position_sigma_m=np.full(3, position), velocity_sigma_mps=np.full(3, velocity))
    changes: dict[str, Any] = gnss_error_terms(fields, white_keys=("position_std_m", "velocity_std_mps"))
    if "mean_dwell_s" in fields.data:
        if scripted:
            raise ScenarioError(source, fields.sub("mean_dwell_s"), "a schedule sets when the state changes; give "
                                "either mean_dwell_s on the states or a schedule")
        changes["mean_dwell_s"] = fields.number("mean_dwell_s", positive=True, bound=Bound.DURATION)
    if "next" in fields.data:
        nxt = Fields(source, fields.sub("next"), fields.data["next"])
        others = {s.value: s for s in named if s is not state}
        nxt.check_keys((), tuple(others))
        weights = tuple((others[key], nxt.number(key, non_negative=True, bound=Bound.FIX_STATE_WEIGHT))
                        for key in nxt.data)
        if not any(weight > 0 for _, weight in weights):
            raise ScenarioError(source, nxt.path, "needs a weight > 0 for at least one state")
        changes["next_weights"] = weights
    elif not scripted and len(named) == 1 and "mean_dwell_s" in fields.data:
        raise ScenarioError(source, fields.sub("mean_dwell_s"), "a single state has nowhere to go; list another "
                            "state or leave mean_dwell_s out")
    return replace(model, **changes)


def _schedule(source: str, path: str, data: Any, chain: FixStateChain) -> tuple[tuple[float, int], ...]:
    if not isinstance(data, list) or not data:
        raise ScenarioError(source, path, f"expected a list of {{start_s, state}}, got {describe(data)}")
    out: list[tuple[float, int]] = []
    for index, item in enumerate(data):
        entry = Fields(source, f"{path}[{index}]", item)
        entry.check_keys(("start_s", "state"))
        start = entry.number("start_s", non_negative=True, bound=Bound.DURATION)
        if out and not start > out[-1][0]:
            raise ScenarioError(source, entry.sub("start_s"), f"must be after the previous entry's ({out[-1][0]:g} s)")
        state = entry.choice("state", {s.state.value: s.state for s in chain.states}, chain.states[0].state.value)
        out.append((start, chain.index_of(state)))
    return tuple(out)
