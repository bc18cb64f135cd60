"""A campaign file read into runs: scenarios x matrix of overrides x seeds (docs/campaigns.md).

    scenario: drive.yaml            # relative to the campaign file; or scenarios: [a.yaml, b.yaml]
    matrix: {imu.grade: [pos830, stim300], gnss.grade: [high]}
    seeds: 3                        # or a list of seeds
    filter: reference               # or {reference: {use_velocity: false}}, or {command: "...", timeout_s: 600}
    metrics: [in_outages.horizontal_rms_m]    # optional: the metric columns to keep (default: all)
    keep: [bag, export, estimate]   # optional: files each run writes into OUT/runs/<run>/
    seed: 0                         # optional: the campaign seed the runs' seeds derive from

A matrix key is a path into the scenario (``imu.grade``, ``gnss.outage_pattern``, ``motion.2.duration_s``:
mapping keys and list indices); each value replaces what the scenario has there (``null`` removes the key,
so the scenario's default applies). Every run is validated here, before any runs, so a bad value is one
line naming the campaign file and the matrix key.

A run's key names what makes it (``scenario=drive.yaml,imu.grade=pos830,gnss.grade=high,seed=0``); its
stream seed is drawn from ``numpy.random.SeedSequence(campaign seed, spawn_key=words of SHA-256(key))``, so
it depends on nothing but the campaign seed and the key: not on the order, the worker or the other runs.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import pickle
import re
import shlex
import string
from collections import Counter
from dataclasses import dataclass, replace
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import Fields, ScenarioError, describe, number, parse_yaml_text, read_text_file
from inssim_ros.core.scenario.scenario import Scenario, parse_scenario
from inssim_ros.core.scenario.sensor_config import parse_seed
from inssim_ros.core.sensors.gnss import epoch_timing
from inssim_ros.core.sensors.sampling import SensorTimingError
from inssim_ros.core.truth.motion import last_epoch_of

CAMPAIGN_KEYS = ("name", "scenario", "scenarios", "matrix", "seeds", "seed", "filter", "metrics", "keep")
RESERVED_COLUMNS = ("run_key", "cell", "scenario", "seed", "stream_seed", "wall_time_s", "worker", "error")
# The size of a campaign. Every run is planned before the first starts (its spec and stream seed: about 50 us and
# 1 kB each), and this process holds every row (about 12 kB: 80 columns and the drift curve's 2 x 61 numbers) and
# rewrites results.parquet whole as rows come (20,000 rows: 250 MB held, 2-4 s a write, measured on the 2-core
# development machine). Every cell's scenario is parsed and validated first (about 5 ms a cell: 5,000 cells take 25 s).
MAX_RUNS = 20_000
MAX_CELLS = 5_000
RUNS_LIMIT_REASON = ("this process holds every row, about 12 kB each, and rewrites results.parquet whole as runs "
                     "finish; split a larger study into several campaign files")
CELLS_LIMIT_REASON = ("every cell's scenario is validated before the first run, about 5 ms each; split a larger "
                      "matrix into several campaign files")
DEFAULT_ESTIMATE_FILE = "estimate.txt"


class FilterKind(Enum):
    """What estimates each run."""

    REFERENCE = "reference"  # the package's reference filter, in the worker's memory
    COMMAND = "command"  # an external program on the run's gins text files


class Keep(Enum):
    """Files a run may keep in ``OUT/runs/<run>/`` (by default it writes none)."""

    BAG = "bag"  # the rosbag2 (MCAP) inssim_bag writes
    EXPORT = "export"  # the export inssim_export writes (csv and gins layouts)
    ESTIMATE = "estimate"  # the filter's estimate, in a layout inssim_evaluate reads


class Placeholder(Enum):
    """What an external filter command may name, each replaced by a path (or a value) of the run."""

    IMU = "imu"  # imu.txt: sow, increments (gins layout)
    GNSS = "gnss"  # gnss.txt: sow, lat, lon, h, std N/E/D
    TRUTH = "truth"  # truth.nav: the truth (the first line is the initial state)
    RUN_YAML = "run_yaml"  # run.yaml: the run's description (rates, lever arm, error terms)
    RUN_DIR = "run_dir"  # the folder holding those files, the command's working directory
    ESTIMATE = "estimate"  # where the command writes its estimate (the filter's estimate_file)
    IMU_RATE_HZ = "imu_rate_hz"
    SEED = "seed"  # the run's stream seed


@dataclass(frozen=True)
class FilterChoice:
    """The campaign's filter: the reference filter (with or without GNSS velocity), or a command line
    (argument tokens holding :class:`Placeholder` fields) run with a timeout, writing ``estimate_file``."""

    kind: FilterKind
    use_velocity: bool = True
    command: tuple[str, ...] = ()
    timeout_s: float | None = None
    estimate_file: str = DEFAULT_ESTIMATE_FILE
    placeholders: frozenset[str] = frozenset()

    def describe(self) -> str:
        """One phrase for the log."""
        if self.kind is FilterKind.REFERENCE:
            return "the reference filter" + ("" if self.use_velocity else " (GNSS positions only)")
        return f"the command {shlex.join(self.command)}"


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, picklable for a worker: the validated scenario with its overrides applied."""

    key: str
    cell: str
    scenario_label: str
    overrides: tuple[tuple[str, Any], ...]
    seed: int
    stream_seed: int
    scenario: Scenario
    filter: FilterChoice
    keep: frozenset[Keep]
    metrics: tuple[str, ...]
    truth_key: str = ""  # the motion's digest: runs with equal keys have the same truth (:func:`motion_key`)
    keep_dir: str | None = None  # OUT/runs/<slug>, set by the program when the campaign keeps files

    @property
    def slug(self) -> str:
        """A folder name for the run: its key made safe, and a short digest so two keys never share one."""
        safe = re.sub(r"[^A-Za-z0-9._=-]+", "_", self.key.replace(",", "__"))[:120]
        return f"{safe}__{hashlib.sha256(self.key.encode('utf-8')).hexdigest()[:8]}"


@dataclass(frozen=True)
class Campaign:
    """A campaign file, read: its runs in order (scenario, then matrix values, then seeds)."""

    source: str
    name: str
    seed: int
    matrix_keys: tuple[str, ...]
    filter: FilterChoice
    keep: frozenset[Keep]
    metrics: tuple[str, ...]
    runs: tuple[RunSpec, ...]
    digest: str  # SHA-256 of what decides the rows: the campaign's and its scenarios' data (not their comments)

    def matrix_values(self, key: str) -> tuple[Any, ...]:
        """The values the matrix gives ``key``, once each, in the campaign's order."""
        values = {value_text(v): v for spec in self.runs for k, v in spec.overrides if k == key}
        return tuple(values.values())

    def run(self, key: str) -> RunSpec:
        """The run with this key; KeyError if none."""
        for spec in self.runs:
            if spec.key == key:
                return spec
        raise KeyError(key)


def value_text(value: Any) -> str:
    """A matrix value as the run key and the results' text columns show it: strings as they are, everything
    else as compact JSON (``0.5``, ``true``, ``{"duration_s":60,"period_s":300}``). ValueError for a value holding
    a number that is not finite (JSON has none; :func:`load_campaign` refuses such a value first)."""
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def _finite(value: Any) -> bool:
    """Whether every number in a matrix value (nested lists and mappings too) is finite."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    return True


def _shown(value: Any) -> str:
    """A matrix value as a message shows it: :func:`value_text`, with numbers that are not finite as YAML writes
    them (``.inf``, ``-.inf``, ``.nan``), which JSON cannot."""
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else (".inf" if value > 0 else "-.inf")
    if _finite(value):
        return value_text(value)
    if isinstance(value, list):
        return "[" + ",".join(_shown(v) for v in value) + "]"
    items = sorted(value.items(), key=lambda item: str(item[0]))
    return "{" + ",".join(f"{json.dumps(str(k))}:{_shown(v)}" for k, v in items) + "}"


def run_key(scenario_label: str, overrides: tuple[tuple[str, Any], ...], seed: int | None) -> str:
    """``scenario=LABEL,key=value,...,seed=N`` (without ``seed`` when None: the cell's key)."""
    parts = [f"scenario={scenario_label}", *(f"{key}={value_text(value)}" for key, value in overrides)]
    if seed is not None:
        parts.append(f"seed={seed}")
    return ",".join(parts)


def stream_seed(campaign_seed: int, key: str) -> int:
    """The run's seed for its sample stream, from the campaign seed and the run key only (63 bits)."""
    digest = hashlib.sha256(key.encode("utf-8")).digest()
    words = tuple(int.from_bytes(digest[i:i + 4], "little") for i in range(0, 32, 4))
    state = np.random.SeedSequence(campaign_seed, spawn_key=words).generate_state(2, np.uint32)
    return (int(state[0]) | (int(state[1]) << 32)) & ((1 << 63) - 1)


def motion_key(scenario: Scenario) -> str:
    """A digest of what a scenario's truth depends on (IMU rate, initial state, segments and their profile,
    kinematic oscillations, trajectory data), and of nothing else (not the sensors' errors, the GNSS or the seed)."""
    motion = (scenario.imu_rate_hz, scenario.initial, scenario.segments, scenario.profile, scenario.oscillations,
              scenario.trajectory)
    return hashlib.sha256(pickle.dumps(motion, protocol=5)).hexdigest()


def _metric_names() -> tuple[str, ...]:
    from inssim_ros.campaign.runner import METRIC_NAMES

    return METRIC_NAMES


def _set_path(data: Any, path: str, value: Any, *, source: str, field: str) -> None:
    """Set ``data[a][b]...`` for ``path`` ``a.b...`` (mapping keys, list indices); ``None`` removes the key."""
    parts = path.split(".")
    node = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        where = ".".join(parts[:depth + 1])
        if isinstance(node, dict):
            if last:
                if value is None:
                    node.pop(part, None)
                else:
                    node[part] = copy.deepcopy(value)
                return
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
        elif isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(source, field, f"{where}: the scenario has a list of {len(node)} there; "
                                    f"expected an index 0 .. {len(node) - 1}")
            if last:
                node[int(part)] = copy.deepcopy(value)
                return
            node = node[int(part)]
        else:
            raise ScenarioError(source, field, f"{'.'.join(parts[:depth])}: the scenario has {describe(node)} there, "
                                "not a mapping or a list")


def _parse_seeds(fields: Fields) -> tuple[int, ...]:
    value = fields.data.get("seeds", 1)
    if isinstance(value, int) and not isinstance(value, bool):
        if value > MAX_RUNS:
            raise ScenarioError(fields.source, "seeds", f"{value:,} seeds; at most {MAX_RUNS:,} runs "
                                f"({RUNS_LIMIT_REASON})")
        if value < 1:
            raise ScenarioError(fields.source, "seeds", f"expected a number of seeds 1 .. {MAX_RUNS:,} or a list, got "
                                f"{value}")
        return tuple(range(value))
    if not isinstance(value, list) or not value:
        raise ScenarioError(fields.source, "seeds", f"expected a number of seeds or a non-empty list, got "
                            f"{describe(value)}")
    if len(value) > MAX_RUNS:
        raise ScenarioError(fields.source, "seeds", f"a list of {len(value):,} seeds; at most {MAX_RUNS:,} runs "
                            f"({RUNS_LIMIT_REASON})")
    seeds = tuple(parse_seed(fields.source, seed) for seed in value)
    repeated = sorted(seed for seed, count in Counter(seeds).items() if count > 1)
    if repeated:
        raise ScenarioError(fields.source, "seeds", f"the seed {repeated[0]} is listed more than once")
    return seeds


def _parse_matrix(fields: Fields) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    matrix = fields.data.get("matrix", {}) or {}
    if not isinstance(matrix, dict):
        raise ScenarioError(fields.source, "matrix", f"expected a mapping of scenario key paths to lists of values, "
                            f"got {describe(matrix)}")
    out = []
    for key, values in matrix.items():
        field = f"matrix.{key}"
        if not isinstance(key, str) or not re.fullmatch(r"[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*", key):
            raise ScenarioError(fields.source, field, "expected a key path such as imu.grade (names and list "
                                "indices joined by dots)")
        if key in RESERVED_COLUMNS or key == "seed":
            raise ScenarioError(fields.source, field, f"{key!r} is a column of the results"
                                + (" (list the seeds under seeds)" if key == "seed" else ""))
        if not isinstance(values, list) or not values:
            raise ScenarioError(fields.source, field, f"expected a non-empty list of values, got {describe(values)}")
        if len(values) > MAX_CELLS:
            raise ScenarioError(fields.source, field, f"{len(values):,} values; at most {MAX_CELLS:,} cells "
                                f"({CELLS_LIMIT_REASON})")
        texts = [_shown(v) for v in values]
        repeated = sorted(text for text, count in Counter(texts).items() if count > 1)
        if repeated:
            raise ScenarioError(fields.source, field, f"the value {repeated[0]} is listed more than once")
        out.append((key, tuple(values)))
    return tuple(out)


def _parse_filter(fields: Fields) -> FilterChoice:
    value = fields.data.get("filter", FilterKind.REFERENCE.value)
    if value == FilterKind.REFERENCE.value:
        return FilterChoice(FilterKind.REFERENCE)
    accepted = f"expected {FilterKind.REFERENCE.value!r}, {{reference: {{use_velocity: BOOL}}}} or {{command: ...}}"
    if not isinstance(value, dict) or len(value) == 0:
        raise ScenarioError(fields.source, "filter", f"{accepted}, got {describe(value)}")
    block = Fields(fields.source, "filter", value)
    if FilterKind.REFERENCE.value in value:
        block.check_keys((FilterKind.REFERENCE.value,))
        options = Fields(fields.source, "filter.reference", value["reference"] or {})
        options.check_keys((), ("use_velocity",))
        use_velocity = options.data.get("use_velocity", True)
        if not isinstance(use_velocity, bool):
            raise ScenarioError(fields.source, "filter.reference.use_velocity", f"expected true or false, got "
                                f"{describe(use_velocity)}")
        return FilterChoice(FilterKind.REFERENCE, use_velocity=use_velocity)
    block.check_keys(("command",), ("timeout_s", "estimate_file"))
    template = value["command"]
    if not isinstance(template, str) or not template.strip():
        raise ScenarioError(fields.source, "filter.command", f"expected a command line, got {describe(template)}")
    try:
        tokens = tuple(shlex.split(template))
    except ValueError as exc:
        raise ScenarioError(fields.source, "filter.command", f"cannot split it into arguments: {exc}") from None
    accepted_names = {p.value for p in Placeholder}
    used = set()
    for token in tokens:
        try:
            names = [name for _, name, _, _ in string.Formatter().parse(token) if name is not None]
        except ValueError as exc:
            raise ScenarioError(fields.source, "filter.command", f"{token!r}: {exc} (write {{{{ and }}}} for literal "
                                "braces)") from None
        for name in names:
            if name not in accepted_names:
                raise ScenarioError(fields.source, "filter.command", f"unknown placeholder {{{name}}} (accepted: "
                                    f"{', '.join('{' + p.value + '}' for p in Placeholder)})")
            used.add(name)
    timeout = None
    if "timeout_s" in value:
        timeout = number(fields.source, "filter.timeout_s", value["timeout_s"], positive=True)
    estimate_file = value.get("estimate_file", DEFAULT_ESTIMATE_FILE)
    if (not isinstance(estimate_file, str) or not estimate_file or Path(estimate_file).is_absolute()
            or ".." in Path(estimate_file).parts):
        raise ScenarioError(fields.source, "filter.estimate_file", f"expected a file name inside the run's folder, "
                            f"got {describe(estimate_file)}")
    if Placeholder.ESTIMATE.value not in used and "estimate_file" not in value:
        raise ScenarioError(fields.source, "filter.command", "the command must say where it writes its estimate: "
                            "name {estimate}, or give estimate_file (its fixed file name in the run's folder)")
    return FilterChoice(FilterKind.COMMAND, command=tokens, timeout_s=timeout, estimate_file=estimate_file,
                        placeholders=frozenset(used))


def _parse_names(fields: Fields, key: str, accepted: tuple[str, ...]) -> tuple[str, ...]:
    value = fields.data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(fields.source, key, f"expected a list of names, got {describe(value)}")
    for name in value:
        if name not in accepted:
            shown = ", ".join(accepted) if len(accepted) <= 8 else ", ".join(accepted[:8]) + ", ..."
            raise ScenarioError(fields.source, key, f"unknown name {name!r} (accepted: {shown})")
    return tuple(dict.fromkeys(value))


def _scenario_labels(fields: Fields) -> tuple[str, ...]:
    if ("scenario" in fields.data) == ("scenarios" in fields.data):
        raise ScenarioError(fields.source, "scenario", "give either scenario: FILE or scenarios: [FILE, ...]")
    if "scenario" in fields.data:
        labels = [fields.data["scenario"]]
        field = "scenario"
    else:
        labels = fields.data["scenarios"]
        field = "scenarios"
        if not isinstance(labels, list) or not labels:
            raise ScenarioError(fields.source, field, f"expected a non-empty list of files, got {describe(labels)}")
    for label in labels:
        if not isinstance(label, str) or not label:
            raise ScenarioError(fields.source, field, f"expected a file name, got {describe(label)}")
    if len(set(labels)) != len(labels):
        raise ScenarioError(fields.source, field, "a scenario is listed more than once")
    return tuple(labels)


def _check_epochs(scenario: Scenario) -> None:
    """What a run's stream would refuse: a motion shorter than one IMU interval, GNSS epochs off the IMU's (a
    trajectory file's stream is opened, as its checks need its data; segments need no kernel for this)."""
    if scenario.trajectory is not None:
        SampleStream(scenario)
        return
    if last_epoch_of(scenario.duration_s, scenario.imu_rate_hz) < 1:
        raise ScenarioError(scenario.source, "imu.rate_hz", f"the motion lasts {scenario.duration_s:g} s, shorter "
                            f"than one IMU interval ({1.0 / scenario.imu_rate_hz:g} s)")
    if scenario.gnss is not None:
        epoch_timing(scenario.gnss, scenario.imu_rate_hz, duration_s=scenario.duration_s)


def _describe_cell(label: str, overrides: tuple[tuple[str, Any], ...]) -> str:
    """``drive.yaml with imu.grade=pos830, gnss.grade=high``: a cell as messages name it."""
    return label + ("" if not overrides else " with " + ", ".join(f"{k}={_shown(v)}" for k, v in overrides))


def cell_description(spec: RunSpec) -> str:
    """The run's cell as messages name it (``drive.yaml with imu.grade=pos830``)."""
    return _describe_cell(spec.scenario_label, spec.overrides)


def _cell_scenario(source: str, label: str, path: Path, base: Any, overrides: tuple[tuple[str, Any], ...],
                   ) -> Scenario:
    data = copy.deepcopy(base)
    for key, value in overrides:
        _set_path(data, key, value, source=source, field=f"matrix.{key}")
    where = _describe_cell(label, overrides)
    try:
        scenario = parse_scenario(data, source=str(path))
        _check_epochs(scenario)
        for key, value in overrides:  # one the scenario ignores (it validates what it reads)
            if not _finite(value):
                raise ScenarioError(str(path), key, f"expected finite numbers, got {_shown(value)} (run keys and "
                                    "the results hold matrix values as JSON, which has no inf or nan)")
    except SensorTimingError as exc:
        raise ScenarioError(source, "matrix" if overrides else "scenario", f"{where}: {exc.field}: {exc}") from None
    except ScenarioError as exc:
        raise ScenarioError(source, "matrix" if overrides else "scenario", f"{where}: {exc}") from None
    return replace(scenario, content_sha256=hashlib.sha256(_canonical(data)).hexdigest())


def _canonical(data: Any) -> bytes:
    """YAML data as bytes that do not depend on its layout, comments or key order."""
    return yaml.safe_dump(data, sort_keys=True, allow_unicode=True).encode("utf-8")


def load_campaign(path: str | Path) -> Campaign:
    """Read, validate and expand a campaign file (ScenarioError naming the file and field otherwise)."""
    source = str(path)
    text = read_text_file(path, what="campaign file")
    data = parse_yaml_text(text, source=source)
    fields = Fields(source, "", data)
    fields.check_keys((), CAMPAIGN_KEYS)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ScenarioError(source, "name", f"expected a string, got {describe(name)}")
    campaign_seed = parse_seed(source, data.get("seed", 0))
    labels = _scenario_labels(fields)
    matrix = _parse_matrix(fields)
    seeds = _parse_seeds(fields)
    filter_choice = _parse_filter(fields)
    keep = frozenset(Keep(v) for v in _parse_names(fields, "keep", tuple(k.value for k in Keep)))
    metric_names = _metric_names()
    metrics = _parse_names(fields, "metrics", metric_names) or metric_names
    cells = 1
    for _, values in matrix:
        cells *= len(values)
    if len(labels) * cells > MAX_CELLS:
        raise ScenarioError(source, "matrix", f"{len(labels) * cells:,} cells ({len(labels)} scenario(s) x "
                            f"{cells:,} matrix combinations); at most {MAX_CELLS:,} ({CELLS_LIMIT_REASON})")
    if len(labels) * cells * len(seeds) > MAX_RUNS:
        raise ScenarioError(source, "seeds" if cells * len(labels) == 1 else "matrix",
                            f"{len(labels) * cells * len(seeds):,} runs ({len(labels) * cells:,} cells x "
                            f"{len(seeds):,} seeds); at most {MAX_RUNS:,} ({RUNS_LIMIT_REASON})")
    folder = Path(source).parent
    digest = hashlib.sha256(_canonical(data))
    runs = []
    for label in labels:
        scenario_path = folder / label
        try:
            scenario_text = read_text_file(scenario_path, what="scenario file")
        except ScenarioError as exc:
            raise ScenarioError(source, "scenario", str(exc)) from None
        base = parse_yaml_text(scenario_text, source=str(scenario_path))
        digest.update(hashlib.sha256(_canonical(base)).digest())
        if not isinstance(base, dict):
            raise ScenarioError(str(scenario_path), "", f"expected a mapping, got {describe(base)}")
        keys = tuple(key for key, _ in matrix)
        for values in itertools.product(*(values for _, values in matrix)):
            overrides = tuple(zip(keys, values, strict=True))
            scenario = _cell_scenario(source, label, scenario_path, base, overrides)
            if scenario.trajectory is not None:
                digest.update(scenario.trajectory.content_sha256.encode("ascii"))
            if scenario.gnss is None and Placeholder.GNSS.value in filter_choice.placeholders:
                raise ScenarioError(source, "filter.command", f"{label}: names {{gnss}}, but the scenario has no "
                                    "GNSS receiver")
            cell = run_key(label, overrides, None)
            truth_key = motion_key(scenario)
            for seed in seeds:
                key = run_key(label, overrides, seed)
                derived = stream_seed(campaign_seed, key)
                runs.append(RunSpec(key=key, cell=cell, scenario_label=label, overrides=overrides, seed=seed,
                                    stream_seed=derived, scenario=replace(scenario, seed=derived),
                                    filter=filter_choice, keep=keep, metrics=metrics, truth_key=truth_key))
    return Campaign(source=source, name=name, seed=campaign_seed, matrix_keys=tuple(k for k, _ in matrix),
                    filter=filter_choice, keep=keep, metrics=metrics, runs=tuple(runs), digest=digest.hexdigest())
