"""Kinematic oscillations: what a sway or kinematic-vibration row moves (SPEC section 6)."""

from __future__ import annotations

from enum import IntEnum


class Oscillation(IntEnum):
    """What a kinematic oscillation row moves: an Euler angle, the speed (surge) or the height (heave)."""

    ROLL = 0
    PITCH = 1
    YAW = 2
    SURGE = 3
    HEAVE = 4  # displacement along n-frame down
