"""Typed access to parsed YAML with errors that name the file and the field.

Every key that carries a unit says it in its suffix (:data:`UNIT_SUFFIXES`); values come back in
SI units. Shared by the scenario, IMU and GNSS configuration parsers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from inssim_ros.core.scenario_error import ScenarioError

# Unit suffix of a motion key -> factor to SI (the sensor keys have their own tables).
UNIT_SUFFIXES: dict[str, float] = {
    "_deg": math.pi / 180.0,
    "_dps": math.pi / 180.0,
    "_s": 1.0,
    "_m": 1.0,
    "_mps": 1.0,
    "_mps2": 1.0,
    "_hz": 1.0,
}


def si_factor(key: str) -> float:
    """SI factor of a key from its unit suffix; unitless keys (``ramp_fraction``) give 1."""
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if key.endswith(suffix):
            return UNIT_SUFFIXES[suffix]
    return 1.0


def describe(value: Any) -> str:
    """A value as an error message shows it."""
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"


def number(source: str, path: str, value: Any, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float, or a :class:`ScenarioError` naming ``path``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(source, path, f"expected a number, got {describe(value)}")
    if not math.isfinite(value):
        raise ScenarioError(source, path, f"expected a finite number, got {value}")
    if positive and not value > 0:
        raise ScenarioError(source, path, f"must be > 0, got {value}")
    if non_negative and not value >= 0:
        raise ScenarioError(source, path, f"must be >= 0, got {value}")
    return float(value)


def vector3(source: str, path: str, value: Any, *, non_negative: bool = False) -> np.ndarray:
    """A per-axis value: one number for all three axes, or a list of three."""
    if isinstance(value, list):
        if len(value) != 3:
            raise ScenarioError(source, path, f"expected one number or a list of 3 (x, y, z), got {len(value)} "
                                "entries")
        return np.array([number(source, f"{path}[{i}]", v, non_negative=non_negative) for i, v in enumerate(value)])
    return np.full(3, number(source, path, value, non_negative=non_negative))


def matrix3(source: str, path: str, value: Any) -> np.ndarray:
    """A 3x3 matrix given as three rows of three numbers."""
    if not (isinstance(value, list) and len(value) == 3 and all(isinstance(row, list) and len(row) == 3
                                                                for row in value)):
        raise ScenarioError(source, path, f"expected a 3x3 matrix as three rows of three numbers, got "
                            f"{describe(value)}")
    return np.array([[number(source, f"{path}[{i}][{j}]", v) for j, v in enumerate(row)]
                     for i, row in enumerate(value)])


class Fields:
    """Typed access to a mapping with errors that name the field."""

    def __init__(self, source: str, path: str, data: Any) -> None:
        if not isinstance(data, Mapping):
            raise ScenarioError(source, path, f"expected a mapping, got {describe(data)}")
        self.source, self.path, self.data = source, path, data

    def sub(self, key: str) -> str:
        """The field path of ``key`` inside this mapping."""
        return f"{self.path}.{key}" if self.path else key

    def check_keys(self, required: tuple[str, ...], optional: tuple[str, ...] = ()) -> None:
        """Every key known and every required key present."""
        for key in self.data:
            if key not in required and key not in optional:
                accepted = ", ".join(required + optional) or "none"
                raise ScenarioError(self.source, self.sub(str(key)), f"unknown key (accepted: {accepted})")
        for key in required:
            if key not in self.data:
                raise ScenarioError(self.source, self.sub(key), "missing")

    def number(self, key: str, *, positive: bool = False, non_negative: bool = False) -> float:
        """The value of ``key`` in SI units (by its suffix)."""
        return number(self.source, self.sub(key), self.data[key], positive=positive,
                      non_negative=non_negative) * si_factor(key)

    def choice(self, key: str, accepted: Mapping[str, Any], default: str) -> Any:
        """The table entry named by ``key``'s string value (``default`` when absent)."""
        name = self.data.get(key, default)
        if name not in accepted:
            raise ScenarioError(self.source, self.sub(key), f"unknown value {name!r} (accepted: "
                                f"{', '.join(accepted)})")
        return accepted[name]
