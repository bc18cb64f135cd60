"""Plausibility limits: what no real vehicle or sensor does is refused, with the reason (docs/design.md).

One table, :data:`LIMITS`, keyed by :class:`Bound`; every check in the scenario, trajectory and GNSS
parsers and the programs' arguments takes its numbers and its reason from here, so the message a user
reads and the documented table cannot disagree. Every number of the scenario format has a range: one of these
(a field takes it with ``bound=`` in :mod:`~inssim_ros.core.scenario.fields`; a limit without a lower end
bounds a signed value's magnitude), or a field's own interval where the parser states it (latitude, pitch,
longitude, the GNSS rate, a ramp fraction, the custom gravity series' coefficients).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

STANDARD_GRAVITY_MPS2 = 9.80665
_DEG_PER_RAD = 180.0 / math.pi


class Bound(Enum):
    """The quantities with a plausibility limit."""

    IMU_RATE = "imu_rate"
    SPEED = "speed"
    HEIGHT = "height"
    ACCELERATION = "acceleration"
    ANGULAR_RATE = "angular_rate"
    GNSS_LATENCY = "gnss_latency"
    LEVER_ARM = "lever_arm"
    HEAVE = "heave"
    OSCILLATION_FREQUENCY = "oscillation_frequency"
    SEGMENTS = "segments"
    SCENARIO_FILE = "scenario_file"
    TRAJECTORY_FILE = "trajectory_file"
    TABLE_FILE = "table_file"
    # The scenario format's own numbers (every field has a range: test_limits.py checks each one).
    ATTITUDE_ANGLE = "attitude_angle"
    ANGLE_CHANGE = "angle_change"
    DURATION = "duration"
    VIBRATION_FREQUENCY = "vibration_frequency"
    ANTENNA_BASELINE = "antenna_baseline"
    GEOID_HEIGHT = "geoid_height"
    PRESSURE_ERROR = "pressure_error"
    POSITION_SIGMA = "position_sigma"
    VELOCITY_SIGMA = "velocity_sigma"
    ANGLE_SIGMA = "angle_sigma"
    GYRO_BIAS = "gyro_bias"
    ACCEL_BIAS = "accel_bias"
    GYRO_NOISE_DENSITY = "gyro_noise_density"
    ACCEL_NOISE_DENSITY = "accel_noise_density"
    GYRO_RANDOM_WALK = "gyro_random_walk"
    ACCEL_RANDOM_WALK = "accel_random_walk"
    SCALE_FACTOR = "scale_factor"
    MISALIGNMENT = "misalignment"
    G_SENSITIVITY = "g_sensitivity"
    GYRO_QUANTIZATION = "gyro_quantization"
    ACCEL_QUANTIZATION = "accel_quantization"
    MAGNETIC_FIELD = "magnetic_field"
    SOFT_IRON = "soft_iron"
    ODOMETER_PULSES = "odometer_pulses"
    FIX_STATE_WEIGHT = "fix_state_weight"
    SEED = "seed"


@dataclass(frozen=True)
class Limit:
    """``low <= value <= high`` in SI units; ``shown`` turns SI into the unit of the message."""

    low: float
    high: float
    unit: str
    reason: str
    shown: float = 1.0

    def describe(self) -> str:
        """The accepted interval, as a message shows it."""
        if self.low == -math.inf:
            return f"at most {self.high * self.shown:g} {self.unit}"
        return f"within [{self.low * self.shown:g}, {self.high * self.shown:g}] {self.unit}"

    def check(self, value: float, *, where: str = "") -> str | None:
        """None if ``value`` (SI) is accepted, else ``"<value> <unit><where>; it must be <interval> (<reason>)"``."""
        if self.low <= value <= self.high:
            return None
        return f"{value * self.shown:.6g} {self.unit}{where}; it must be {self.describe()} ({self.reason})"

    def check_field(self, value: float) -> str | None:
        """:meth:`check` of a scenario field's value (SI): a limit without a lower end bounds the magnitude (a
        negative value is named as such)."""
        if self.low == -math.inf and value < 0.0:
            return self.check(-value, where=" in magnitude")
        return self.check(value)


LIMITS: dict[Bound, Limit] = {
    Bound.IMU_RATE: Limit(-math.inf, 100_000.0, "Hz", "no IMU outputs faster than 100 kHz (navigation IMUs run at "
                          "100 Hz to 2 kHz)"),
    Bound.SPEED: Limit(-math.inf, 12_000.0, "m/s", "nothing near the Earth moves faster than 12 km/s (above the "
                       "escape velocity, 11.2 km/s)"),
    Bound.HEIGHT: Limit(-12_000.0, 1_000_000.0, "m", "from the deepest ocean trench (-11 km) to low Earth orbit; "
                        "the normal-gravity series (SPEC section 2) is a near-Earth model"),
    Bound.ACCELERATION: Limit(-math.inf, 20_000.0 * STANDARD_GRAVITY_MPS2, "g", "20,000 g is the rating of "
                              "gun-hardened IMUs, the most any IMU survives", shown=1.0 / STANDARD_GRAVITY_MPS2),
    Bound.ANGULAR_RATE: Limit(-math.inf, 2000.0, "deg/s", "2000 rad/s (318 rev/s) is beyond the spin of "
                              "spin-stabilized shells, the fastest-turning bodies IMUs ride", shown=180.0 / math.pi),
    Bound.GNSS_LATENCY: Limit(-math.inf, 10.0, "s", "receivers deliver a fix within milliseconds to about a second"),
    Bound.LEVER_ARM: Limit(-math.inf, 500.0, "m", "the largest ships are about 400 m long"),
    Bound.HEAVE: Limit(-math.inf, 100.0, "m", "ocean swell heaves a ship by metres, the largest waves by ~30 m"),
    Bound.OSCILLATION_FREQUENCY: Limit(-math.inf, 1000.0, "Hz", "a vehicle body does not move (kinematic "
                                       "vibration, sway) above 1 kHz; faster vibration of the sensor mount is "
                                       "vibration_mode: sensor"),
    Bound.SEGMENTS: Limit(-math.inf, 100_000.0, "segments", "after expanding repeat blocks; a longer motion "
                          "belongs in a trajectory file"),
    Bound.SCENARIO_FILE: Limit(-math.inf, 16e6, "MB", "a scenario is a few kB of YAML; recorded motion belongs in a "
                               "trajectory file", shown=1e-6),
    Bound.TRAJECTORY_FILE: Limit(-math.inf, 2e9, "GB", "it is read into memory whole (about 3x its size)", shown=1e-9),
    Bound.TABLE_FILE: Limit(-math.inf, 4e9, "GB", "the export budget (cli/budget.py): a larger table is no run this "
                            "package wrote, and a reader holds its numbers in memory", shown=1e-9),
    Bound.ATTITUDE_ANGLE: Limit(-2.0 * math.pi, 2.0 * math.pi, "deg", "one turn either way holds every attitude and "
                                "phase in either convention (0 to 360 or -180 to 180 deg); beyond it is a units or "
                                "typing mistake", shown=_DEG_PER_RAD),
    Bound.ANGLE_CHANGE: Limit(-200.0 * math.pi, 200.0 * math.pi, "deg", "a segment turns by at most 100 revolutions "
                              "(a long circle drive); a longer spin is a repeat block of turns", shown=_DEG_PER_RAD),
    Bound.DURATION: Limit(-math.inf, 365.25 * 86400.0, "days", "a run lasts at most a year (the longest INS "
                          "campaigns, marine surveys, last months); every time in a scenario (a duration, period, "
                          "correlation time, outage or schedule time) is within it", shown=1.0 / 86400.0),
    Bound.VIBRATION_FREQUENCY: Limit(-math.inf, 100_000.0, "Hz", "the vibration of a sensor mount; MEMS resonances "
                                     "lie at 5 to 30 kHz"),
    Bound.ANTENNA_BASELINE: Limit(-math.inf, 500.0, "m", "both antennas are on one vehicle; the largest ships are "
                                  "about 400 m long"),
    Bound.GEOID_HEIGHT: Limit(-150.0, 150.0, "m", "the geoid lies within -107 m and +86 m of the WGS-84 ellipsoid "
                              "(EGM2008), with margin for other models"),
    Bound.PRESSURE_ERROR: Limit(-math.inf, 10_000.0, "Pa", "100 hPa is about 800 m of height near sea level; "
                                "weather keeps sea-level pressure within 870 to 1085 hPa"),
    Bound.POSITION_SIGMA: Limit(-math.inf, 1000.0, "m", "a standalone GNSS fix is good to metres, a degraded one to "
                                "tens of metres; a 1-sigma beyond 1 km is no fix"),
    Bound.VELOCITY_SIGMA: Limit(-math.inf, 100.0, "m/s", "GNSS Doppler and wheel speeds are good to centimetres per "
                                "second; a 1-sigma beyond 100 m/s measures no vehicle's motion"),
    Bound.ANGLE_SIGMA: Limit(-math.inf, math.pi, "deg", "a 1-sigma of half a turn already says nothing about an "
                             "angle", shown=_DEG_PER_RAD),
    Bound.GYRO_BIAS: Limit(-math.inf, math.radians(100.0), "deg/s", "the worst consumer MEMS gyros are specified to "
                           "+-20 deg/s of zero-rate offset (MPU-6050 class); for the bias, its turn-on sigma, "
                           "instability and Gauss-Markov sigma", shown=_DEG_PER_RAD),
    Bound.ACCEL_BIAS: Limit(-math.inf, STANDARD_GRAVITY_MPS2, "g", "the worst consumer MEMS accelerometers are "
                            "specified to +-150 mg of zero-g offset (MPU-6050 class); for the bias, its turn-on sigma, "
                            "instability and Gauss-Markov sigma", shown=1.0 / STANDARD_GRAVITY_MPS2),
    Bound.GYRO_NOISE_DENSITY: Limit(-math.inf, math.radians(1.0), "deg/s/sqrt(Hz)", "consumer MEMS gyros have 0.005 "
                                    "to 0.05 deg/s/sqrt(Hz) (MPU-6050: 0.005)", shown=_DEG_PER_RAD),
    Bound.ACCEL_NOISE_DENSITY: Limit(-math.inf, 0.1, "m/s^2/sqrt(Hz)", "consumer MEMS accelerometers have 100 to 400 "
                                     "ug/sqrt(Hz) (MPU-6050: 400 ug/sqrt(Hz), 0.004 m/s^2/sqrt(Hz))"),
    Bound.GYRO_RANDOM_WALK: Limit(-math.inf, 0.01, "rad/s^2/sqrt(Hz)", "MEMS gyros' rate random walk is 1e-5 to 1e-4 "
                                  "rad/s^2/sqrt(Hz) (Kalibr figures)"),
    Bound.ACCEL_RANDOM_WALK: Limit(-math.inf, 0.1, "m/s^3/sqrt(Hz)", "MEMS accelerometers' bias random walk is 1e-4 "
                                   "to 1e-3 m/s^3/sqrt(Hz) (Kalibr figures)"),
    Bound.SCALE_FACTOR: Limit(-math.inf, 0.5, "%", "consumer MEMS scale factors are within +-3 %; a sensor 50 % off "
                              "does not measure its quantity (IMU and odometer scale factors and their sigmas)",
                              shown=100.0),
    Bound.MISALIGNMENT: Limit(-math.inf, 0.1, "mrad", "consumer MEMS axes are misaligned by up to 2 % (20 mrad); the "
                              "small-angle cross-coupling model holds to a few degrees", shown=1000.0),
    Bound.G_SENSITIVITY: Limit(-math.inf, math.radians(10.0) / STANDARD_GRAVITY_MPS2, "deg/s/g", "MEMS gyros' "
                               "g-sensitivity is up to about 0.1 deg/s/g",
                               shown=_DEG_PER_RAD * STANDARD_GRAVITY_MPS2),
    Bound.GYRO_QUANTIZATION: Limit(-math.inf, 0.01, "rad", "an increment's least significant bit is 1e-8 to 1e-5 "
                                   "rad; a step of 0.01 rad (0.6 deg) would hide the motion"),
    Bound.ACCEL_QUANTIZATION: Limit(-math.inf, 0.1, "m/s", "an increment's least significant bit is 1e-6 to 1e-3 m/s; "
                                    "a step of 0.1 m/s would hide the motion"),
    Bound.MAGNETIC_FIELD: Limit(-math.inf, 5e-3, "uT", "MEMS magnetometers saturate at +-1600 uT (LIS3MDL) to "
                                "+-4900 uT (AK09916); the Earth's field is 25 to 65 uT (noise and hard iron)",
                                shown=1e6),
    Bound.SOFT_IRON: Limit(-10.0, 10.0, "times", "soft iron scales and skews the field by percents to tens of "
                           "percents; a gain of 10 is no sensor's"),
    Bound.ODOMETER_PULSES: Limit(-math.inf, 1e6, "pulses/m", "1 um a pulse is finer than any wheel encoder "
                                 "(hundreds to thousands of pulses a metre)"),
    Bound.FIX_STATE_WEIGHT: Limit(-math.inf, 1e6, "(relative)", "the weights of a fix state's next states are "
                                  "relative; a ratio of 1e6 already makes one never chosen"),
    Bound.SEED: Limit(0, 2**63 - 1, "(whole number)", "a ROS 2 integer parameter (the node's seed) is a signed 64-bit "
                      "integer"),
}


def violation(bound: Bound, value: float, *, where: str = "") -> str | None:
    """None if ``value`` (SI) is plausible, else the message naming the limit and its reason."""
    return LIMITS[bound].check(value, where=where)


def field_violation(bound: Bound, value: float) -> str | None:
    """:func:`violation` of a scenario field's value (SI; :meth:`Limit.check_field`: magnitudes where the limit
    has no lower end)."""
    return LIMITS[bound].check_field(value)
