"""Plausibility limits: what no real vehicle or sensor does is refused, with the reason (docs/design.md).

One table, :data:`LIMITS`, keyed by :class:`Bound`; every check in the scenario, trajectory and GNSS
parsers and the programs' arguments takes its numbers and its reason from here, so the message a user
reads and the documented table cannot disagree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

STANDARD_GRAVITY_MPS2 = 9.80665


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
}


def violation(bound: Bound, value: float, *, where: str = "") -> str | None:
    """None if ``value`` (SI) is plausible, else the message naming the limit and its reason."""
    return LIMITS[bound].check(value, where=where)
