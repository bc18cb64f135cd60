"""Every bad input of test/corpus/ through the program it targets: exit 2, one line, nothing written.

A case is one file (``corpus/<group>/<name>.<ext>``) and its sidecar ``<name>.expect`` (YAML): ``error``, the
words the error line must contain (the field and what was expected); optional ``args`` (more arguments),
``program``, ``names`` (what the line names besides the program: ``file``, the case's input, by default;
``argument``; ``parameter``; ``trajectory``), ``output`` (``file``/``nonempty``/``folder``: what already
stands at OUT), and group-specific keys. Groups: ``scenario`` and ``arguments`` (inssim_export/inssim_bag),
``trajectory`` (a trajectory file a scenario names), ``node`` (inssim_node parameter files and arguments),
``report`` (recipes that damage a good export or bag), ``allan`` (IMU files), ``evaluate`` (estimate files
against a good export), ``filter`` (recipes that damage a good export or bag, for inssim_filter),
``campaign`` (campaign files, beside a good scenario ``drive.yaml``, for inssim_campaign), ``validate``
(inssim_validate), ``filter_node`` (inssim_filter_node).

Any case may instead give its whole command line as ``argv`` (a list after the program's name), with the
placeholders ``{input}`` (the case's input file, if it has one: optional with ``argv``), ``{export}`` (a good csv
export), ``{gins}`` (a good gins export), ``{bag}`` (a good bag), ``{scenario}`` (the scenario of those),
``{missing}`` (a path that does not exist), ``{out}`` (OUT) and ``{work}`` (the case's folder); ``names`` is then
the list of what the line must name (placeholders allowed; default: nothing beyond the program). A case with
``recipe`` (a report-style recipe: ``base`` and its damage) makes ``{input}`` that damaged copy.

Each program runs in its own process under limits (address space 2 GiB, 60 s of CPU), several at a time;
every case must end within 60 s of wall time. The first case of each group runs through the installed console
script; the others run the same entry point in a process forked from a helper that imported the programs'
modules once (test/program_fork.py), which saves each case half a second of interpreter start and imports.
"Nothing written": OUT is as it was (absent unless the case put something there) and no scratch entry
(``*.inssim-*``) is left in the folder.
"""

from __future__ import annotations

import contextlib
import os
import queue
import resource
import shutil
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from conftest import console_script, run_program
from program_fork import ProgramHelper

CORPUS = Path(__file__).resolve().parent / "corpus"
CASES = sorted(CORPUS.glob("*/*.expect"))
MEMORY_LIMIT_BYTES = 2 << 30
CPU_LIMIT_S = 60
WALL_LIMIT_S = 60.0
PARALLEL_RUNS = 3
LIMITS = ((resource.RLIMIT_AS, MEMORY_LIMIT_BYTES), (resource.RLIMIT_CPU, CPU_LIMIT_S))
FIRST_OF_GROUP = {min(c for c in CASES if c.parent == group) for group in {c.parent for c in CASES}}
DEFAULT_PROGRAM = {"scenario": "inssim_export", "arguments": "inssim_export", "trajectory": "inssim_export",
                   "node": "inssim_node", "report": "inssim_report", "allan": "inssim_allan",
                   "evaluate": "inssim_evaluate", "filter": "inssim_filter", "campaign": "inssim_campaign",
                   "validate": "inssim_validate", "filter_node": "inssim_filter_node"}
REPORT_BASE_SCENARIO = """\
seed: 2
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 5}
motion:
  - [1, 20, 0, 0]
  - [3, 10, 5, 0]
"""


def test_the_corpus_is_large_enough():
    """At least 300 cases, every group present, each case with its input file beside its sidecar."""
    assert len(CASES) >= 300
    assert {case.parent.name for case in CASES} == set(DEFAULT_PROGRAM)
    for case in CASES:
        count = len(input_files(case))
        assert count <= 1 if "argv" in yaml.safe_load(case.read_text()) else count == 1, case


def test_every_program_has_its_cases():
    """Each program of the package refuses at least five kinds of bad input in the corpus."""
    from inssim_ros.process import PROGRAMS

    programs = [yaml.safe_load(c.read_text()).get("program", DEFAULT_PROGRAM[c.parent.name]) for c in CASES]
    assert {program: programs.count(program) for program in PROGRAMS if programs.count(program) < 5} == {}


def input_files(case: Path) -> list[Path]:
    """The case's input file (same name, any extension but .expect)."""
    return [p for p in case.parent.glob(f"{case.stem}.*") if p.suffix != ".expect"]


def _limits() -> None:
    for limit, value in LIMITS:
        resource.setrlimit(limit, (value, value))


@dataclass
class Outcome:
    """One program run on one case."""

    returncode: int
    stderr: str
    seconds: float
    names: list[str]  # what the error line must name
    output: Path | None
    output_before: object
    workdir: Path

    def output_state(self) -> object:
        """What stands at OUT now (compared with before)."""
        return snapshot(self.output)


def snapshot(path: Path | None) -> object:
    """A comparable picture of a path: absent, a file's bytes, or a folder's entries and their bytes."""
    if path is None or not (path.exists() or path.is_symlink()):
        return None
    if path.is_file():
        return path.read_bytes()
    return sorted((str(p.relative_to(path)), p.read_bytes() if p.is_file() else None) for p in path.rglob("*"))


def _prepare_output(kind: str | None, out: Path) -> None:
    if kind == "file":
        out.write_text("not a folder\n")
    elif kind == "nonempty":
        out.mkdir()
        (out / "notes.txt").write_text("the user's own file\n")
    elif kind == "folder":
        out.mkdir()


def _apply_recipe(recipe: dict, folder: Path) -> None:
    """Damage a copy of a good export or bag as the report recipe says."""
    if "truncate" in recipe:
        target = folder / recipe["truncate"]["file"]
        target.write_bytes(target.read_bytes()[: recipe["truncate"]["bytes"]])
    if "replace" in recipe:
        (folder / recipe["replace"]["file"]).write_bytes(b"\0" * recipe["replace"]["bytes"])
    if "write" in recipe:
        spec = recipe["write"]
        data = bytes.fromhex(spec["hex"]) if "hex" in spec else spec["text"].encode()
        (folder / spec["file"]).write_bytes(data)
    if "append" in recipe:
        with (folder / recipe["append"]["file"]).open("a") as handle:
            handle.write(recipe["append"]["text"])
    if "delete" in recipe:
        (folder / recipe["delete"]).unlink()
    if "truncate_lines" in recipe:
        target = folder / recipe["truncate_lines"]["file"]
        target.write_text("".join(target.read_text().splitlines(keepends=True)[: recipe["truncate_lines"]["lines"]]))
    if "update_yaml" in recipe:  # set top-level keys of a YAML file of the copy (run.yaml)
        path = folder / recipe["update_yaml"]["file"]
        path.write_text(yaml.safe_dump({**yaml.safe_load(path.read_text()), **recipe["update_yaml"]["set"]}))
    if "metadata_custom" in recipe:
        path = folder / "metadata.yaml"
        metadata = yaml.safe_load(path.read_text())
        metadata["rosbag2_bagfile_information"]["custom_data"].update(recipe["metadata_custom"])
        path.write_text(yaml.safe_dump(metadata))


def _damaged_input(source: Path, work: Path, bases: dict[str, Path]) -> tuple[dict, Path]:
    """A recipe case's input: a copy of its base (an export or a bag) damaged as it says (none for base: none)."""
    recipe = yaml.safe_load(source.read_text())
    target = work / "input"
    if recipe["base"] != "none":
        shutil.copytree(bases[recipe["base"]], target)
        _apply_recipe(recipe, target)
    return recipe, target


def _argv_command(case: Path, expect: dict, work: Path, bases: dict[str, Path]) -> tuple[list[str], list[str],
                                                                                           Path | None]:
    """An ``argv`` case's command line (placeholders filled), what its error must name, and OUT."""
    program = expect.get("program", DEFAULT_PROGRAM[case.parent.name])
    out = work / "out"
    places = {"{export}": bases["export"], "{gins}": bases["gins"], "{bag}": bases["bag"],
              "{scenario}": bases["scenario"], "{missing}": work / "missing.yaml", "{out}": out, "{work}": work}
    sources = input_files(case)
    if sources:
        places["{input}"] = work / sources[0].name
        shutil.copy(sources[0], places["{input}"])
    if "recipe" in expect:
        places["{input}"] = work / "input"
        shutil.copytree(bases[expect["recipe"]["base"]], places["{input}"])
        _apply_recipe(expect["recipe"], places["{input}"])

    def filled(text: str) -> str:
        for key, value in places.items():
            text = text.replace(key, str(value))
        return text

    _prepare_output(expect.get("output"), out)
    return ([str(console_script(program)), *map(filled, map(str, expect["argv"]))],
            [filled(str(name)) for name in expect.get("names", [])], out)


def _command(case: Path, expect: dict, work: Path, bases: dict[str, Path], env: dict) -> tuple[list[str], list[str],
                                                                                                  Path | None]:
    """The command line, what its error must name, and OUT."""
    if "argv" in expect:
        return _argv_command(case, expect, work, bases)
    group = case.parent.name
    program = expect.get("program", DEFAULT_PROGRAM[group])
    (source,) = input_files(case)
    missing = str(work / "missing.yaml")
    args = [a.replace("{missing}", missing) for a in expect.get("args", [])]
    names = {"file": [str(source)], "argument": [a for a in args[:1]] or [str(source)],
             "parameter": ["parameter"], "trajectory": ["does_not_exist.csv"]}[expect.get("names", "file")]
    out = work / "out"
    if group in ("scenario", "arguments", "trajectory"):
        scenario = source
        if group == "trajectory":
            scenario = work / "scenario.yaml"
            scenario.write_text(f"imu: {{rate_hz: 100}}\ntrajectory: {{file: {source}, format: "
                                f"{expect.get('format', 'csv')}}}\n")
        if case.stem.startswith("trajectory_"):  # a scenario naming a trajectory file relative to itself
            scenario = work / source.name
            shutil.copy(source, scenario)
            names = [str(scenario)] if expect.get("names", "file") == "file" else names
        _prepare_output(expect.get("output"), out)
        if "output" in expect:  # refused for what stands at OUT: the line names OUT
            names = [str(out)]
        return [str(console_script(program)), str(scenario), "-o", str(out), *args], names, out
    if group == "node":
        ros_args = [a.replace("{missing}", missing) for a in expect.get("ros_args", [])]
        if not ros_args:
            ros_args = ["--params-file", str(source)]
            names = [str(source)] + (["parameter"] if expect.get("names") == "parameter" else [])
        else:
            names = [missing] if "{missing}" in " ".join(expect["ros_args"]) else [ros_args[0]]
            names = ["parameter"] if expect.get("names") == "parameter" else names
        return [str(console_script(program)), "--ros-args", *ros_args], names, None
    if group == "evaluate":
        _prepare_output(expect.get("output"), out)
        if "output" in expect:
            names = [str(out)]
        return [str(console_script(program)), str(bases["export"]), str(source), "-o", str(out), *args], names, out
    if group == "campaign":
        campaign = work / "campaign.yaml"
        shutil.copy(source, campaign)
        (work / "drive.yaml").write_text(REPORT_BASE_SCENARIO)
        names = names if expect.get("names") == "argument" else [str(campaign)]
        _prepare_output(expect.get("output"), out)
        if "output" in expect:
            names = [str(out)]
        return [str(console_script(program)), str(campaign), "-o", str(out), *args], names, out
    if group == "filter":
        _, target = _damaged_input(source, work, bases)
        return [str(console_script(program)), str(target), "-o", str(out), *args], [str(target)], out
    if group == "report":
        recipe, target = _damaged_input(source, work, bases)
        page = work / "report.html"
        _prepare_output(recipe.get("output"), page)
        extra = []
        if recipe.get("png_dir") == "file":
            (work / "pngs").write_text("a file\n")
            extra = ["--png-dir", str(work / "pngs")]
            names = ["--png-dir"]
        else:
            names = [str(target)]
        if recipe.get("output") == "folder":
            names = [str(page)]
        return [str(console_script(program)), str(target), "-o", str(page), *extra, *args], names, page
    # allan
    imu = work / "imu.csv"
    shutil.copy(source, imu)
    if "run_yaml" in expect:
        (work / "run.yaml").write_text(expect["run_yaml"])
        names = [str(work / "run.yaml")]
    elif "{missing}" in " ".join(expect.get("args", [])):
        names = [missing]
    else:
        names = names if expect.get("names") == "argument" else [str(imu)]
    plot = work / "allan.png"
    _prepare_output(expect.get("output"), plot)
    if expect.get("output") == "folder":
        names = [str(plot)]
    return [str(console_script(program)), str(imu), "-o", str(plot), *args], names, plot


def run_case(case: Path, root: Path, bases: dict[str, Path], env: dict, helpers: queue.Queue) -> Outcome:
    """Run one case in its own folder (through the console script if it is its group's first, else forked)."""
    work = root / f"{case.parent.name}-{case.stem}"
    work.mkdir()
    expect = yaml.safe_load(case.read_text())
    command, names, out = _command(case, expect, work, bases, env)
    before = snapshot(out)
    began = time.monotonic()
    if case in FIRST_OF_GROUP:
        try:
            result = subprocess.run(command, capture_output=True, text=True, env=env, cwd=work, preexec_fn=_limits,
                                    timeout=WALL_LIMIT_S, errors="replace")
            returncode, stderr = result.returncode, result.stderr
        except subprocess.TimeoutExpired as exc:
            returncode, stderr = -1, f"timed out after {WALL_LIMIT_S} s: {exc.stderr}"
    else:
        stderr_path = root / f"{work.name}.stderr"
        helper = helpers.get()
        try:
            status = helper.run(command, cwd=str(work), env=env, stderr_path=str(stderr_path), limits=LIMITS,
                                timeout_s=WALL_LIMIT_S)
        finally:
            helpers.put(helper)
        stderr = stderr_path.read_text(errors="replace")
        returncode, stderr = (-1, f"timed out after {WALL_LIMIT_S} s: {stderr}") if status is None else (status, stderr)
    return Outcome(returncode=returncode, stderr=stderr, seconds=time.monotonic() - began, names=names,
                   output=out, output_before=before, workdir=work)


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory) -> dict[Path, Outcome]:
    """Every case run, a few at a time, against good bases (an export and a bag) for the report recipes."""
    from ros_support import ros_environment

    root = tmp_path_factory.mktemp("corpus")
    bases_folder = root / "bases"
    bases_folder.mkdir()
    (bases_folder / "scenario.yaml").write_text(REPORT_BASE_SCENARIO)
    bases = {"export": bases_folder / "export", "bag": bases_folder / "bag", "gins": bases_folder / "gins",
             "scenario": bases_folder / "scenario.yaml"}
    assert run_program("inssim_export", bases_folder / "scenario.yaml", "-o", bases["export"]).returncode == 0
    assert run_program("inssim_export", bases_folder / "scenario.yaml", "-o", bases["gins"], "--format",
                       "gins").returncode == 0
    assert run_program("inssim_bag", bases_folder / "scenario.yaml", "-o", bases["bag"]).returncode == 0
    env = {**os.environ, **ros_environment()}
    helpers: queue.Queue = queue.Queue()
    with contextlib.ExitStack() as stack:
        for _ in range(PARALLEL_RUNS):
            helpers.put(stack.enter_context(ProgramHelper()))
        with ThreadPoolExecutor(max_workers=PARALLEL_RUNS) as pool:
            futures = {case: pool.submit(run_case, case, root, bases, env, helpers) for case in CASES}
            return {case: future.result() for case, future in futures.items()}


@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c.parent.name}/{c.stem}")
def test_bad_input_is_one_line_exit_2_and_nothing_written(outcomes, case):
    """Exit 2 within the time limit; stderr is exactly one line, ``program: error: ...``, naming the input (file,
    argument or parameter) and saying what the sidecar expects; no traceback; OUT and its folder unchanged."""
    outcome = outcomes[case]
    expect = yaml.safe_load(case.read_text())
    program = expect.get("program", DEFAULT_PROGRAM[case.parent.name])
    lines = outcome.stderr.splitlines()
    assert outcome.returncode == 2, outcome.stderr
    assert len(lines) == 1, outcome.stderr
    assert "Traceback" not in outcome.stderr and lines[0].startswith(f"{program}: error: "), outcome.stderr
    assert expect["error"] in lines[0], lines[0]
    assert all(name in lines[0] for name in outcome.names), (outcome.names, lines[0])
    assert outcome.seconds < WALL_LIMIT_S
    assert outcome.output_state() == outcome.output_before
    assert not [p for p in outcome.workdir.rglob("*") if ".inssim-" in p.name]
