"""The ``imu`` and ``gnss`` blocks of a scenario: datasheet units in, SI error models out (SPEC section 6).

Every error key is ``<quantity>_<unit>`` (``arw_deg_rt_h``, ``bias_instability_mgal``); the accepted
units of each quantity are in :data:`GYRO_QUANTITIES` / :data:`ACCEL_QUANTITIES`, and a wrong unit or
an unknown key names the key and the accepted alternatives. An IMU ``grade`` (:data:`IMU_PRESETS`)
fills every term with that class's figures, written in the same keys; explicit keys override the
preset's entry for the same quantity, whatever its unit. The Kalibr/OpenVINS keys
(:data:`KALIBR_KEYS`) are accepted at the ``imu`` level.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from enum import Enum
from typing import Any

import numpy as np

from inssim_ros.core.scenario.aiding_config import gnss_error_terms, parse_fix_states, parse_heading
from inssim_ros.core.scenario.fields import Fields, ScenarioError, describe, matrix3, number, vector3
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation
from inssim_ros.core.sensors.gnss import (
    GNSS_GRADES,
    FixStatus,
    GnssGrade,
    GnssModel,
    OutageOutput,
    OutagePattern,
)
from inssim_ros.core.sensors.imu_errors import (
    BiasInstabilityConvention,
    GaussMarkov,
    ImuErrorModel,
    Sensor,
    SensorErrorModel,
    Vibration,
    VibrationMode,
    sigma_from_bias_instability,
)

STANDARD_GRAVITY_MPS2 = 9.80665
_DEG = math.pi / 180.0

# Unit factors to SI. Gyro: rad/s, rad/sqrt(s) (= rad/s/sqrt(Hz)), rad/s/sqrt(s) (= rad/s^2/sqrt(Hz)).
GYRO_RATE_UNITS = {"deg_h": _DEG / 3600.0, "deg_s": _DEG, "rad_s": 1.0}
GYRO_WHITE_UNITS = {"deg_rt_h": _DEG / 60.0, "rad_rt_s": 1.0}
GYRO_DENSITY_UNITS = {"deg_s_rt_hz": _DEG, "rad_s_rt_hz": 1.0}
GYRO_WALK_UNITS = {"deg_h_rt_h": _DEG / 3600.0 / 60.0, "rad_s_rt_s": 1.0}
# Accelerometer: m/s^2, m/s/sqrt(s) (= m/s^2/sqrt(Hz)), m/s^2/sqrt(s) (= m/s^3/sqrt(Hz)).
ACCEL_UNITS = {"mps2": 1.0, "mg": 1e-3 * STANDARD_GRAVITY_MPS2, "ug": 1e-6 * STANDARD_GRAVITY_MPS2, "mgal": 1e-5}
ACCEL_WHITE_UNITS = {"mps_rt_h": 1.0 / 60.0, "mps_rt_s": 1.0}
ACCEL_DENSITY_UNITS = {"ug_rt_hz": 1e-6 * STANDARD_GRAVITY_MPS2, "mps2_rt_hz": 1.0}
ACCEL_WALK_UNITS = {"mps2_rt_s": 1.0, "ug_rt_h": 1e-6 * STANDARD_GRAVITY_MPS2 / 60.0, "mps_h_rt_h": 1.0 / 3600.0 / 60.0}
FRACTION_UNITS = {"ppm": 1e-6, "percent": 1e-2}
SMALL_ANGLE_UNITS = {"ppm": 1e-6, "urad": 1e-6, "mrad": 1e-3}
TIME_UNITS = {"s": 1.0}


class Kind(Enum):
    """How a quantity is written: one number, per axis (one number or three), or a 3x3 matrix."""

    SCALAR = "scalar"
    VECTOR = "vector"
    MATRIX = "matrix"


@dataclass(frozen=True)
class Quantity:
    """An error term as configured: accepted units, shape, and the model field it sets.

    Quantities with the same ``field`` are alternatives (``arw`` or ``noise_density``); one may be given. ``bound``
    is the limit of its SI value (:data:`~inssim_ros.core.scenario.limits.LIMITS`; of each entry of a vector or
    matrix).
    """

    units: Mapping[str, float]
    field: str
    bound: Bound
    kind: Kind = Kind.VECTOR
    non_negative: bool = True


def _common(rate_units: Mapping[str, float], bias: Bound) -> dict[str, Quantity]:
    return {
        "bias": Quantity(rate_units, "bias", bias, non_negative=False),
        "bias_turn_on_sigma": Quantity(rate_units, "bias_turn_on_sigma", bias),
        "bias_instability": Quantity(rate_units, "bias_gm_sigma", bias),
        "bias_gm_sigma": Quantity(rate_units, "bias_gm_sigma", bias),
        "bias_correlation_time": Quantity(TIME_UNITS, "bias_correlation_time", Bound.DURATION),
        "scale_factor": Quantity(FRACTION_UNITS, "scale_factor", Bound.SCALE_FACTOR, non_negative=False),
        "scale_factor_turn_on_sigma": Quantity(FRACTION_UNITS, "scale_factor_turn_on_sigma", Bound.SCALE_FACTOR),
        "scale_factor_gm_sigma": Quantity(FRACTION_UNITS, "scale_factor_gm_sigma", Bound.SCALE_FACTOR),
        "scale_factor_correlation_time": Quantity(TIME_UNITS, "scale_factor_correlation_time", Bound.DURATION),
        "cross_coupling": Quantity(SMALL_ANGLE_UNITS, "cross_coupling", Bound.MISALIGNMENT, Kind.MATRIX,
                                   non_negative=False),
    }


GYRO_QUANTITIES: dict[str, Quantity] = {
    **_common(GYRO_RATE_UNITS, Bound.GYRO_BIAS),
    "arw": Quantity(GYRO_WHITE_UNITS, "white_noise_density", Bound.GYRO_NOISE_DENSITY),
    "noise_density": Quantity(GYRO_DENSITY_UNITS, "white_noise_density", Bound.GYRO_NOISE_DENSITY),
    "bias_random_walk": Quantity(GYRO_WALK_UNITS, "bias_random_walk", Bound.GYRO_RANDOM_WALK),
    "g_sensitivity": Quantity({"deg_h_g": _DEG / 3600.0 / STANDARD_GRAVITY_MPS2,
                               "deg_s_g": _DEG / STANDARD_GRAVITY_MPS2, "rad_s_mps2": 1.0},
                              "g_sensitivity", Bound.G_SENSITIVITY, Kind.MATRIX, non_negative=False),
    "quantization": Quantity({"rad": 1.0, "urad": 1e-6, "deg": _DEG, "arcsec": _DEG / 3600.0}, "quantization",
                             Bound.GYRO_QUANTIZATION, Kind.SCALAR),
    "range": Quantity({"dps": _DEG, "rad_s": 1.0}, "range", Bound.ANGULAR_RATE, Kind.SCALAR),
}
ACCEL_QUANTITIES: dict[str, Quantity] = {
    **_common(ACCEL_UNITS, Bound.ACCEL_BIAS),
    "vrw": Quantity(ACCEL_WHITE_UNITS, "white_noise_density", Bound.ACCEL_NOISE_DENSITY),
    "noise_density": Quantity(ACCEL_DENSITY_UNITS, "white_noise_density", Bound.ACCEL_NOISE_DENSITY),
    "bias_random_walk": Quantity(ACCEL_WALK_UNITS, "bias_random_walk", Bound.ACCEL_RANDOM_WALK),
    "quantization": Quantity({"mps": 1.0}, "quantization", Bound.ACCEL_QUANTIZATION, Kind.SCALAR),
    "range": Quantity({"g": STANDARD_GRAVITY_MPS2, "mps2": 1.0}, "range", Bound.ACCELERATION, Kind.SCALAR),
}
QUANTITIES = {Sensor.GYRO: GYRO_QUANTITIES, Sensor.ACCEL: ACCEL_QUANTITIES}
VIBRATION_KEY = "vibration"
VIBRATION_AMPLITUDE_UNITS = {Sensor.GYRO: {"dps": _DEG, "rad_s": 1.0},
                             Sensor.ACCEL: {"mps2": 1.0, "g": STANDARD_GRAVITY_MPS2}}
VIBRATION_AMPLITUDE_BOUNDS = {Sensor.GYRO: Bound.ANGULAR_RATE, Sensor.ACCEL: Bound.ACCELERATION}
AXES = {"x": 0, "y": 1, "z": 2}

# Kalibr / OpenVINS imu.yaml keys (SI, continuous-time densities) -> (sensor, model field).
KALIBR_KEYS: dict[str, tuple[Sensor, str]] = {
    "gyroscope_noise_density": (Sensor.GYRO, "white_noise_density"),  # rad/s/sqrt(Hz)
    "gyroscope_random_walk": (Sensor.GYRO, "bias_random_walk"),  # rad/s^2/sqrt(Hz)
    "accelerometer_noise_density": (Sensor.ACCEL, "white_noise_density"),  # m/s^2/sqrt(Hz)
    "accelerometer_random_walk": (Sensor.ACCEL, "bias_random_walk"),  # m/s^3/sqrt(Hz)
}


class ImuGrade(Enum):
    """IMU presets: thesis table 4-10 plus an error-free ``ideal``."""

    IDEAL = "ideal"
    POS830 = "pos830"
    STIM300 = "stim300"
    ADIS16488 = "adis16488"


# Thesis table 4-10 gives bias instability and ARW/VRW; the other terms are typical figures for the
# class (datasheet +- limits taken as 3 sigma); see docs/design.md. Correlation times are the class's
# typical ones, at least 9 N^2 / (1.89 B^2): the white noise at the plateau (tau = 1.89 T) is then at
# most B / 3, so the plateau stands within 5.4% of B on the total curve.
IMU_PRESETS: dict[ImuGrade, dict[str, dict[str, Any]]] = {
    ImuGrade.IDEAL: {"gyro": {}, "accel": {}},
    ImuGrade.POS830: {
        "gyro": {"bias_instability_deg_h": 0.005, "arw_deg_rt_h": 0.0022, "bias_correlation_time_s": 3600.0,
                 "bias_turn_on_sigma_deg_h": 0.01, "scale_factor_turn_on_sigma_ppm": 10.0},
        "accel": {"bias_instability_mgal": 25.0, "vrw_mps_rt_h": 0.00075, "bias_correlation_time_s": 3600.0,
                  "bias_turn_on_sigma_ug": 50.0, "scale_factor_turn_on_sigma_ppm": 20.0},
    },
    ImuGrade.STIM300: {
        "gyro": {"bias_instability_deg_h": 0.5, "arw_deg_rt_h": 0.15, "bias_correlation_time_s": 1600.0,
                 "bias_turn_on_sigma_deg_h": 3.3, "scale_factor_turn_on_sigma_ppm": 167.0},
        "accel": {"bias_instability_mgal": 50.0, "vrw_mps_rt_h": 0.07, "bias_correlation_time_s": 1000.0,
                  "bias_turn_on_sigma_mg": 0.25, "scale_factor_turn_on_sigma_ppm": 100.0},
    },
    ImuGrade.ADIS16488: {
        "gyro": {"bias_instability_deg_h": 8.0, "arw_deg_rt_h": 0.26, "bias_correlation_time_s": 100.0,
                 "bias_turn_on_sigma_deg_s": 0.067, "scale_factor_turn_on_sigma_percent": 0.17},
        "accel": {"bias_instability_mgal": 129.0, "vrw_mps_rt_h": 0.029, "bias_correlation_time_s": 100.0,
                  "bias_turn_on_sigma_mg": 5.3, "scale_factor_turn_on_sigma_percent": 0.17},
    },
}

IMU_KEYS = ("rate_hz",)
CONVENTION_KEY = "bias_instability_convention"  # plateau | allan_minimum (imu_errors.BiasInstabilityConvention)
IMU_OPTIONAL = ("grade", "mounting_deg", "vibration_mode", CONVENTION_KEY, "gyro", "accel", *KALIBR_KEYS)


def split_key(key: str, quantities: Mapping[str, Quantity]) -> tuple[str, str] | None:
    """``(quantity, unit)`` of a key like ``bias_instability_deg_h`` (the longest quantity that fits)."""
    for name in sorted(quantities, key=len, reverse=True):
        if key.startswith(name + "_"):
            return name, key[len(name) + 1:]
    return None


def _accepted(name: str, quantity: Quantity) -> str:
    return ", ".join(f"{name}_{unit}" for unit in quantity.units)


@dataclass(frozen=True)
class _Entry:
    """One configured error term: where it was written and its SI value."""

    path: str
    quantity: str
    value: Any


def _parse_sensor_block(source: str, path: str, data: Any, sensor: Sensor) -> dict[str, _Entry]:
    """``{model field: entry}`` of one ``gyro``/``accel`` block (vibration excluded)."""
    quantities = QUANTITIES[sensor]
    fields = Fields(source, path, data)
    entries: dict[str, _Entry] = {}
    for key, value in fields.data.items():
        key_path = fields.sub(str(key))
        if key == VIBRATION_KEY:
            continue
        split = split_key(str(key), quantities)
        if split is None or split[1] not in quantities[split[0]].units:
            if split is not None:
                raise ScenarioError(source, key_path, f"unit {split[1]!r} not accepted for {split[0]} (accepted: "
                                    f"{_accepted(split[0], quantities[split[0]])})")
            keys = [f"{name}_<{'|'.join(q.units)}>" for name, q in quantities.items()] + [VIBRATION_KEY]
            raise ScenarioError(source, key_path, f"unknown key (accepted: {', '.join(keys)})")
        name, unit = split
        quantity = quantities[name]
        factor = quantity.units[unit]
        limit = {"bound": quantity.bound, "factor": factor}
        if quantity.kind is Kind.MATRIX:
            si = matrix3(source, key_path, value, **limit) * factor
        elif quantity.kind is Kind.SCALAR:
            si = number(source, key_path, value, positive=name == "range", non_negative=True, **limit) * factor
        else:
            si = vector3(source, key_path, value, non_negative=quantity.non_negative, **limit) * factor
            if "correlation_time" in name and not np.all(si > 0):
                raise ScenarioError(source, key_path, f"must be > 0, got {value}")
        if quantity.field in entries:
            raise ScenarioError(source, key_path, f"{entries[quantity.field].path} already sets this term; give "
                                "one of them")
        entries[quantity.field] = _Entry(key_path, name, si)  # a bias instability becomes a sigma in _sensor_model
    return entries


def _gauss_markov(source: str, entries: dict[str, _Entry], sigma_field: str, time_field: str,
                  path: str) -> GaussMarkov:
    sigma, time = entries.get(sigma_field), entries.get(time_field)
    if sigma is None and time is None:
        return GaussMarkov()
    if sigma is None or time is None:
        given, missing = (sigma, time_field) if sigma is not None else (time, sigma_field)
        raise ScenarioError(source, given.path, f"needs its partner {path}.{missing}_<unit> too (a Gauss-Markov "
                            "process has a sigma and a correlation time)")
    return GaussMarkov(sigma=sigma.value, correlation_time_s=time.value)


def _sensor_model(source: str, path: str, entries: dict[str, _Entry], vibration: tuple[Vibration, ...],
                  convention: BiasInstabilityConvention) -> SensorErrorModel:
    def get(name: str, default: Any) -> Any:
        entry = entries.get(name)
        return default if entry is None else entry.value

    instability = np.zeros(3)
    gm = entries.get("bias_gm_sigma")
    if gm is not None and gm.quantity == "bias_instability":
        instability = gm.value
        entries = {**entries, "bias_gm_sigma": replace(gm, value=sigma_from_bias_instability(gm.value, convention))}

    coupling = entries.get("cross_coupling")
    if coupling is not None and np.any(np.diag(coupling.value) != 0.0):
        raise ScenarioError(source, coupling.path, "the diagonal must be 0 (scale factors go in scale_factor_*)")
    return SensorErrorModel(
        bias=get("bias", np.zeros(3)),
        bias_turn_on_sigma=get("bias_turn_on_sigma", np.zeros(3)),
        bias_random_walk=get("bias_random_walk", np.zeros(3)),
        bias_gm=_gauss_markov(source, entries, "bias_gm_sigma", "bias_correlation_time", path),
        white_noise_density=get("white_noise_density", np.zeros(3)),
        scale_factor=get("scale_factor", np.zeros(3)),
        scale_factor_turn_on_sigma=get("scale_factor_turn_on_sigma", np.zeros(3)),
        scale_factor_gm=_gauss_markov(source, entries, "scale_factor_gm_sigma", "scale_factor_correlation_time",
                                      path),
        cross_coupling=get("cross_coupling", np.zeros((3, 3))),
        g_sensitivity=get("g_sensitivity", np.zeros((3, 3))),
        quantization=get("quantization", 0.0),
        range=get("range", math.inf),
        vibration=vibration,
        bias_instability=instability,
    )


def parse_vibration(source: str, path: str, data: Any, sensor: Sensor) -> tuple[Vibration, ...]:
    """``vibration: [{axis: x|y|z, amplitude_<unit>, frequency_hz, phase_deg?}, ...]``."""
    if not isinstance(data, list):
        raise ScenarioError(source, path, f"expected a list of sinusoids, got {describe(data)}")
    units = VIBRATION_AMPLITUDE_UNITS[sensor]
    amplitude_keys = tuple(f"amplitude_{unit}" for unit in units)
    out = []
    for index, item in enumerate(data):
        fields = Fields(source, f"{path}[{index}]", item)
        given = [key for key in amplitude_keys if key in fields.data]
        if len(given) != 1:
            raise ScenarioError(source, fields.sub("amplitude"), f"give exactly one of {', '.join(amplitude_keys)}")
        fields.check_keys(("axis", given[0], "frequency_hz"), ("phase_deg",))
        axis = fields.choice("axis", AXES, "x")
        unit = units[given[0].removeprefix("amplitude_")]
        amplitude = number(source, fields.sub(given[0]), fields.data[given[0]],
                           bound=VIBRATION_AMPLITUDE_BOUNDS[sensor], factor=unit) * unit
        frequency = fields.number("frequency_hz", positive=True, bound=Bound.VIBRATION_FREQUENCY)
        phase = fields.number("phase_deg", bound=Bound.ATTITUDE_ANGLE) if "phase_deg" in fields.data else 0.0
        out.append(Vibration(axis=axis, amplitude=amplitude, frequency_hz=frequency, phase_rad=phase))
    return tuple(out)


def parse_imu(source: str, data: Any) -> tuple[float, ImuErrorModel]:
    """The ``imu`` block: its rate (Hz) and error model."""
    fields = Fields(source, "imu", data)
    fields.check_keys(IMU_KEYS, IMU_OPTIONAL)
    rate_hz = fields.number("rate_hz", positive=True)
    _refuse_implausible(source, fields.sub("rate_hz"), Bound.IMU_RATE, rate_hz)
    grade = fields.choice("grade", {g.value: g for g in ImuGrade}, ImuGrade.IDEAL.value)
    mode = fields.choice("vibration_mode", {m.value: m for m in VibrationMode}, VibrationMode.SENSOR.value)
    convention = fields.choice(CONVENTION_KEY, {c.value: c for c in BiasInstabilityConvention},
                               BiasInstabilityConvention.PLATEAU.value)
    mounting = np.zeros(3)
    if "mounting_deg" in fields.data:
        mounting = vector_of_three(source, fields.sub("mounting_deg"), fields.data["mounting_deg"],
                                   bound=Bound.ATTITUDE_ANGLE, factor=_DEG) * _DEG
    preset = IMU_PRESETS[grade]
    kalibr: dict[Sensor, dict[str, _Entry]] = {Sensor.GYRO: {}, Sensor.ACCEL: {}}
    for key, (sensor, model_field) in KALIBR_KEYS.items():
        if key in fields.data:
            bound = next(q.bound for q in QUANTITIES[sensor].values() if q.field == model_field)
            kalibr[sensor][model_field] = _Entry(fields.sub(key), key, vector3(
                source, fields.sub(key), fields.data[key], non_negative=True, bound=bound))
    model = ImuErrorModel(grade=grade.value, mounting_rad=mounting, vibration_mode=mode,
                          bias_instability_convention=convention)
    for sensor in Sensor:
        path = fields.sub(sensor.value)
        user_block = fields.data.get(sensor.value) or {}
        user = _parse_sensor_block(source, path, user_block, sensor)
        for model_field, entry in kalibr[sensor].items():
            if model_field in user:
                raise ScenarioError(source, entry.path, f"{user[model_field].path} already sets this term; give "
                                    "one of them")
            user[model_field] = entry
        entries = {**_parse_sensor_block(f"preset {grade.value}", sensor.value, preset[sensor.value], sensor), **user}
        vibration = ()
        if isinstance(user_block, Mapping) and VIBRATION_KEY in user_block:
            vibration = parse_vibration(source, f"{path}.{VIBRATION_KEY}", user_block[VIBRATION_KEY], sensor)
        model = model.with_sensor(sensor, _sensor_model(source, path, entries, vibration, convention))
    return rate_hz, model


def vector_of_three(source: str, path: str, value: Any, *, bound: Bound, factor: float = 1.0) -> np.ndarray:
    """Exactly three numbers (no single-number shorthand): angles, lever arms; each within ``bound`` (in SI by
    ``factor``)."""
    if not (isinstance(value, list) and len(value) == 3):
        raise ScenarioError(source, path, f"expected a list of 3 numbers, got {describe(value)}")
    return vector3(source, path, value, bound=bound, factor=factor)


# ----------------------------------------------------------------------------- GNSS
GNSS_OPTIONAL = ("grade", "rate_hz", "lever_arm_m", "position_noise_m", "velocity_noise_mps", "position_gm",
                 "velocity_gm", "outages", "outage_pattern", "during_outage", "latency_s", "fix_status", "heading",
                 "fix_states")
# What a fix-state chain sets per state, so the receiver-wide keys would be ignored next to it.
PER_STATE_KEYS = ("grade", "position_noise_m", "velocity_noise_mps", "position_gm", "velocity_gm", "fix_status")
GNSS_MAX_RATE_HZ = 20.0
GNSS_MIN_RATE_HZ = 1.0
FIX_STATUS_NAMES = {"fix": FixStatus.FIX, "sbas_fix": FixStatus.SBAS_FIX, "gbas_fix": FixStatus.GBAS_FIX}


def parse_gnss(source: str, data: Any) -> GnssModel:
    """The ``gnss`` block: a receiver model (grade figures, then explicit keys)."""
    fields = Fields(source, "gnss", data if data is not None else {})
    fields.check_keys((), GNSS_OPTIONAL)
    grade = fields.choice("grade", {g.value: g for g in GnssGrade}, GnssGrade.MID.value)
    figures = GNSS_GRADES[grade]
    model = GnssModel(grade=grade.value, position_sigma_m=np.full(3, figures.position_sigma_m),
                      velocity_sigma_mps=np.full(3, figures.velocity_sigma_mps), status=figures.status)
    changes: dict[str, Any] = {}
    if "rate_hz" in fields.data:
        rate = fields.number("rate_hz", positive=True)
        if not GNSS_MIN_RATE_HZ <= rate <= GNSS_MAX_RATE_HZ:
            raise ScenarioError(source, fields.sub("rate_hz"), f"must be within [{GNSS_MIN_RATE_HZ:g}, "
                                f"{GNSS_MAX_RATE_HZ:g}] Hz, got {fields.data['rate_hz']}")
        changes["rate_hz"] = rate
    if "lever_arm_m" in fields.data:
        changes["lever_arm_b_m"] = vector_of_three(source, fields.sub("lever_arm_m"), fields.data["lever_arm_m"],
                                                   bound=Bound.LEVER_ARM)
        _refuse_implausible(source, fields.sub("lever_arm_m"), Bound.LEVER_ARM,
                            float(np.linalg.norm(changes["lever_arm_b_m"])))
    changes.update(gnss_error_terms(fields, white_keys=("position_noise_m", "velocity_noise_mps")))
    if "outages" in fields.data:
        changes["outages_s"] = _parse_outages(source, fields.sub("outages"), fields.data["outages"])
    if "outage_pattern" in fields.data:
        pattern = Fields(source, fields.sub("outage_pattern"), fields.data["outage_pattern"])
        pattern.check_keys(("period_s", "duration_s"), ("first_start_s",))
        period = pattern.number("period_s", positive=True, bound=Bound.DURATION)
        duration = pattern.number("duration_s", positive=True, bound=Bound.DURATION)
        if duration >= period:
            raise ScenarioError(source, pattern.sub("duration_s"), f"must be shorter than period_s ({period:g} s), "
                                f"got {duration:g}")
        first = pattern.number("first_start_s", non_negative=True, bound=Bound.DURATION) \
            if "first_start_s" in pattern.data else 0.0
        changes["outage_pattern"] = OutagePattern(period_s=period, duration_s=duration, first_start_s=first)
    changes["outage_output"] = fields.choice("during_outage", {o.value: o for o in OutageOutput},
                                             OutageOutput.NO_FIX.value)
    if "latency_s" in fields.data:
        changes["latency_s"] = fields.number("latency_s", non_negative=True)
        _refuse_implausible(source, fields.sub("latency_s"), Bound.GNSS_LATENCY, changes["latency_s"])
    if "fix_status" in fields.data:
        changes["status"] = fields.choice("fix_status", FIX_STATUS_NAMES, "fix")
    if "heading" in fields.data:
        changes["heading"] = parse_heading(source, fields.sub("heading"), fields.data["heading"])
    if "fix_states" in fields.data:
        for key in PER_STATE_KEYS:
            if key in fields.data:
                raise ScenarioError(source, fields.sub(key), "fix_states sets the noise and status of each state; "
                                    f"give {key} inside the states instead")
        changes["fix_chain"] = parse_fix_states(source, fields.sub("fix_states"), fields.data["fix_states"])
        changes["grade"] = "fix_states"
    return replace(model, **changes)


def _parse_outages(source: str, path: str, data: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(data, list):
        raise ScenarioError(source, path, f"expected a list of {{start_s, end_s}}, got {describe(data)}")
    out = []
    for index, item in enumerate(data):
        fields = Fields(source, f"{path}[{index}]", item)
        fields.check_keys(("start_s", "end_s"))
        start = fields.number("start_s", non_negative=True, bound=Bound.DURATION)
        end = fields.number("end_s", bound=Bound.DURATION)
        if not end > start:
            raise ScenarioError(source, fields.sub("end_s"), f"must be after start_s ({start:g} s), got {end:g}")
        out.append((start, end))
    return tuple(out)


def _refuse_implausible(source: str, path: str, bound: Bound, value: float) -> None:
    problem = violation(bound, value)
    if problem is not None:
        raise ScenarioError(source, path, problem)


def parse_seed(source: str, value: Any) -> int:
    """``seed``: a whole number within :data:`Bound.SEED`'s limit."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ScenarioError(source, "seed", f"expected a whole number >= 0, got {describe(value)}")
    limit = LIMITS[Bound.SEED]
    if value > limit.high:
        raise ScenarioError(source, "seed", f"{value:.6g}; it must be {limit.describe()} ({limit.reason})" if
                            value < 1e300 else f"a whole number of {len(str(value))} digits; it must be "
                            f"{limit.describe()} ({limit.reason})")
    return value
