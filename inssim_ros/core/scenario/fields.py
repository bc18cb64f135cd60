"""Reading YAML, and typed access to it, with errors that name the file and the field.

Every key that carries a unit says it in its suffix (:data:`UNIT_SUFFIXES`); values come back in
SI units. Shared by the scenario, IMU and GNSS configuration parsers, and by the programs that read
a run description back (:func:`read_yaml_file`: any failure is one :class:`ScenarioError`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from inssim_ros.core.scenario.limits import LIMITS, Bound


class ScenarioError(ValueError):
    """Input that cannot be used: ``source`` (file), ``field`` (path or row inside it), ``message``."""

    def __init__(self, source: str, field: str, message: str) -> None:
        super().__init__(f"{source}: {field}: {message}" if field else f"{source}: {message}")
        self.source = source
        self.field = field
        self.message = message


def os_error_text(exc: BaseException) -> str:
    """What went wrong reading a file, for a message (an OSError's own words, or a decoding error's)."""
    if isinstance(exc, UnicodeDecodeError):
        return f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start})"
    return getattr(exc, "strerror", None) or str(exc)


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys instead of keeping the last silently."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:  # an unhashable key (a list or mapping used as a key)
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"a key must be a name, not {type(key).__name__} (line {mark.line + 1})", mark) from None
        if duplicate:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (line {mark.line + 1}, column {mark.column + 1})", mark)
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
# YAML 1.2 reads 1e7 and -2.5e-3 as numbers; PyYAML's YAML 1.1 rules need a dot (1.0e7) and would hand "1e7" over
# as text. (A quoted '1e7' stays text.)
_StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9]+(\.[0-9]*)?[eE][-+]?[0-9]+$"),
                                   list("-+0123456789"))


def parse_yaml_text(text: str, *, source: str) -> Any:
    """YAML text parsed strictly (safe, no duplicate keys); ScenarioError for a syntax error or absurd nesting."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # _StrictLoader is a SafeLoader
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (NUL, other control characters)
        character = repr(chr(exc.character)) if isinstance(exc.character, int) else repr(exc.character)
        raise ScenarioError(source, "", f"YAML syntax error at character {exc.position}: unacceptable character "
                            f"{character}: {exc.reason}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        raise ScenarioError(source, "", f"YAML syntax error{where}: {problem}") from None
    except RecursionError:
        raise ScenarioError(source, "", "the YAML is nested too deeply to be a configuration (hundreds of "
                            "levels)") from None


def read_text_file(path: str | Path, *, what: str = "file") -> str:
    """A small UTF-8 text file (at most the limit of :data:`Bound.SCENARIO_FILE`); ScenarioError naming it for
    anything that goes wrong (unreadable, not UTF-8, too large)."""
    source = str(path)
    limit = LIMITS[Bound.SCENARIO_FILE]
    try:
        with Path(path).open("rb") as handle:
            raw = handle.read(int(limit.high) + 1)
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(source, "", f"cannot read the {what}: {os_error_text(exc)}") from None
    if len(raw) > limit.high:
        raise ScenarioError(source, "", f"larger than {limit.describe()}: {limit.reason}")
    return text


def read_yaml_file(path: str | Path, *, what: str = "file") -> Any:
    """A YAML file parsed strictly (:func:`read_text_file`, :func:`parse_yaml_text`)."""
    return parse_yaml_text(read_text_file(path, what=what), source=str(path))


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


# A unit suffix whose SI value is named otherwise (the rest are SI already: _s, _m, _mps, _mps2, _hz).
SI_SUFFIXES: dict[str, str] = {"_deg": "_rad", "_dps": "_radps"}


def si_key(key: str) -> str:
    """The name of ``key``'s value once in SI (:func:`si_factor`): ``angle_deg`` -> ``angle_rad``."""
    for suffix, si_suffix in SI_SUFFIXES.items():
        if key.endswith(suffix):
            return key[: -len(suffix)] + si_suffix
    return key


def si_factor(key: str) -> float:
    """SI factor of a key from its unit suffix; unitless keys (``ramp_fraction``) give 1."""
    for suffix in sorted(UNIT_SUFFIXES, key=len, reverse=True):
        if key.endswith(suffix):
            return UNIT_SUFFIXES[suffix]
    return 1.0


def describe(value: Any) -> str:
    """A value as an error message shows it."""
    return "nothing" if value is None else f"{type(value).__name__} {value!r}"


_LARGEST_DOUBLE = int(np.finfo(np.float64).max)


def number(source: str, path: str, value: Any, *, positive: bool = False, non_negative: bool = False,
           bound: Bound | None = None, factor: float = 1.0) -> float:
    """``value`` as a finite float, or a :class:`ScenarioError` naming ``path``; with ``bound``, ``value * factor``
    (its SI value) within that limit too (:func:`check_bound`)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(source, path, f"expected a number, got {describe(value)}")
    if isinstance(value, int) and abs(value) > _LARGEST_DOUBLE:
        raise ScenarioError(source, path, f"expected a finite number, got a whole number of {len(str(abs(value)))} "
                            "digits (beyond double precision)")
    if not math.isfinite(value):
        raise ScenarioError(source, path, f"expected a finite number, got {value}")
    if positive and not value > 0:
        raise ScenarioError(source, path, f"must be > 0, got {value}")
    if non_negative and not value >= 0:
        raise ScenarioError(source, path, f"must be >= 0, got {value}")
    if bound is not None:
        check_bound(source, path, float(value) * factor, bound)
    return float(value)


def check_bound(source: str, path: str, si_value: float, bound: Bound) -> None:
    """A :class:`ScenarioError` naming ``path`` unless ``si_value`` is within :data:`LIMITS` ``[bound]`` (a limit
    without a lower end bounds the magnitude: :meth:`~inssim_ros.core.scenario.limits.Limit.check_field`)."""
    problem = LIMITS[bound].check_field(si_value)
    if problem is not None:
        raise ScenarioError(source, path, problem)


def vector3(source: str, path: str, value: Any, *, non_negative: bool = False, bound: Bound | None = None,
            factor: float = 1.0) -> np.ndarray:
    """A per-axis value: one number for all three axes, or a list of three (each within ``bound``, in SI by
    ``factor``, when given)."""
    if isinstance(value, list):
        if len(value) != 3:
            raise ScenarioError(source, path, f"expected one number or a list of 3 (x, y, z), got {len(value)} "
                                "entries")
        return np.array([number(source, f"{path}[{i}]", v, non_negative=non_negative, bound=bound, factor=factor)
                         for i, v in enumerate(value)])
    return np.full(3, number(source, path, value, non_negative=non_negative, bound=bound, factor=factor))


def matrix3(source: str, path: str, value: Any, *, bound: Bound | None = None, factor: float = 1.0) -> np.ndarray:
    """A 3x3 matrix given as three rows of three numbers (each within ``bound``, in SI by ``factor``, when
    given)."""
    if not (isinstance(value, list) and len(value) == 3 and all(isinstance(row, list) and len(row) == 3
                                                                for row in value)):
        raise ScenarioError(source, path, f"expected a 3x3 matrix as three rows of three numbers, got "
                            f"{describe(value)}")
    return np.array([[number(source, f"{path}[{i}][{j}]", v, bound=bound, factor=factor) for j, v in enumerate(row)]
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

    def number(self, key: str, *, positive: bool = False, non_negative: bool = False,
               bound: Bound | None = None) -> float:
        """The value of ``key`` in SI units (by its suffix), within ``bound`` when given."""
        factor = si_factor(key)
        return number(self.source, self.sub(key), self.data[key], positive=positive, non_negative=non_negative,
                      bound=bound, factor=factor) * factor

    def choice(self, key: str, accepted: Mapping[str, Any], default: str) -> Any:
        """The table entry named by ``key``'s string value (``default`` when absent)."""
        name = self.data.get(key, default)
        if name not in accepted:
            raise ScenarioError(self.source, self.sub(key), f"unknown value {name!r} (accepted: "
                                f"{', '.join(accepted)})")
        return accepted[name]
