"""One campaign run, as a worker executes it: scenario -> sample stream -> filter -> evaluation -> one row.

The row holds the run's identity (key, cell, scenario, matrix values, seeds), the evaluation's scalar
metrics (:data:`METRIC_NAMES`, flattened from :func:`~inssim_ros.analysis.evaluation.metrics` with dots),
the drift curve (horizontal error against time into the GNSS outages: ``drift_time_s``,
``drift_horizontal_m``), its wall time, where it ran, and the error message if it failed: a failing run
is a row, never an exception (but a signal this process received stops the run between chunks:
:class:`~inssim_ros.process.Interrupted`, and the run has no row; in a worker, whose signals are blocked, it
never happens). Nothing here imports Dask; the reference filter runs in memory and writes
nothing unless the campaign keeps files (:class:`~inssim_ros.campaign.plan.Keep`); an external command
gets the run's gins text files in a scratch folder, removed afterwards unless the export is kept; it runs in a
process group of its own, killed whole when it outlasts the filter's ``timeout_s`` or a signal stops the run.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from inssim_ros.analysis.evaluation import (
    AXES_NED,
    EULER_AXES,
    HORIZONTAL_PERCENTILES,
    Evaluation,
    Track,
    evaluate,
    metrics,
)
from inssim_ros.analysis.evaluation_files import STD_COLUMNS, read_estimate_text
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.campaign.plan import FilterKind, Keep, Placeholder, RunSpec
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.gps_time import DEFAULT_START_TIME, gps_week_and_start_sow, parse_start_time_ns
from inssim_ros.core.truth.recorded import RecordedTruth, open_truth_stream
from inssim_ros.outputs.csv_files import TRUTH_COLUMNS, write_rows
from inssim_ros.process import check_signal

GROUPS = ("all", "with_gnss", "in_outages")
GROUP_STATISTICS = ("epochs", "horizontal_rms_m", "vertical_rms_m", *(f"{a}_rms_deg" for a in EULER_AXES),
                    *(f"position_{a}_rms_m" for a in AXES_NED), *(f"velocity_{a}_rms_mps" for a in AXES_NED),
                    "horizontal_max_m")
NORMALIZED = (*(f"position_{a}" for a in AXES_NED), *(f"velocity_{a}" for a in AXES_NED), *EULER_AXES)
METRIC_NAMES = ("epochs", "epochs_outside_truth", *(f"{g}.{s}" for g in GROUPS for s in GROUP_STATISTICS),
                *(f"horizontal_percentiles_m.p{q:g}" for q in HORIZONTAL_PERCENTILES),
                *(f"normalized_error_rms.{n}" for n in NORMALIZED), "outages", "max_drift_m", "max_vertical_drift_m")
DRIFT_POINTS = 61  # samples of the drift curve, from the outage's start to the longest outage's end
START_TIME_NS = parse_start_time_ns(DEFAULT_START_TIME)  # t = 0 of the kept files and the gins files
ESTIMATE_CSV = "estimate.csv"
COMMAND_LOG = "filter.log"
COMMAND_POLL_S = 0.1  # how often a run waiting for its filter command looks for a signal this process received


class TruthCache:
    """This process's recorded truth streams (:class:`~inssim_ros.core.truth.recorded.RecordedTruth`) by motion key:
    the runs of one motion (seeds, sensor grades) compute its truth once. At most :data:`TRUTH_CACHE_BYTES` in
    all, the least recently used dropped first; a truth larger than that is not kept."""

    def __init__(self, limit_bytes: int) -> None:
        self.limit_bytes = limit_bytes
        self._entries: dict[str, RecordedTruth] = {}

    def get(self, spec: RunSpec) -> RecordedTruth:
        """The recorded truth of the run's motion (a new, empty recording if none is kept)."""
        truth = self._entries.pop(spec.truth_key, None)
        if truth is None:
            truth = RecordedTruth(open_truth_stream(spec.scenario))
        self._entries[spec.truth_key] = truth  # most recent last
        while sum(t.nbytes for t in self._entries.values()) > self.limit_bytes and self._entries:
            self._entries.pop(next(iter(self._entries)))
        return truth


TRUTH_CACHE_BYTES = 512 * 2**20  # 10 min at 200 Hz is 17 MB
_TRUTHS = TruthCache(TRUTH_CACHE_BYTES)


class RunFailedError(Exception):
    """A run that could not finish for a reason the row states (the command failed, its estimate is bad)."""


def metric_values(figures: dict) -> dict[str, Any]:
    """The scalar metrics of :func:`~inssim_ros.analysis.evaluation.metrics` as ``{dotted name: value}``."""
    out: dict[str, Any] = {"epochs": figures["epochs"], "epochs_outside_truth": figures["epochs_outside_truth"]}
    for group in GROUPS:
        for name in GROUP_STATISTICS:
            out[f"{group}.{name}"] = figures[group][name]
    for name, value in figures["horizontal_percentiles_m"].items():
        out[f"horizontal_percentiles_m.{name}"] = value
    for name, value in figures["normalized_error_rms"].items():
        out[f"normalized_error_rms.{name}"] = value
    outages = figures["outages"]
    out["outages"] = len(outages)
    out["max_drift_m"] = max((o["horizontal_max_m"] for o in outages), default=None)
    out["max_vertical_drift_m"] = max((o["vertical_max_m"] for o in outages), default=None)
    return out


def drift_curve(evaluation: Evaluation) -> tuple[list[float], list[float | None]]:
    """Horizontal error against time into the outage: at :data:`DRIFT_POINTS` times from 0 to the last estimate
    epoch inside the longest outage, the RMS over the outages still running then (linear between epochs)."""
    horizontal = evaluation.horizontal_error_m
    pieces = []
    for start, end in evaluation.outages:
        inside = (evaluation.time_s > start) & (evaluation.time_s < end) & np.isfinite(horizontal)
        if np.any(inside):
            pieces.append((evaluation.time_s[inside] - start, horizontal[inside]))
    if not pieces:
        return [], []
    grid = np.linspace(0.0, max(into[-1] for into, _ in pieces), DRIFT_POINTS)
    squares = np.zeros(DRIFT_POINTS)
    counts = np.zeros(DRIFT_POINTS)
    for into, error in pieces:
        running = grid <= into[-1]
        squares[running] += np.interp(grid[running], into, error) ** 2
        counts[running] += 1
    rms = np.sqrt(squares / np.maximum(counts, 1))
    return grid.tolist(), [float(v) if n else None for v, n in zip(rms, counts, strict=True)]


def _write_estimate_csv(path: Path, estimate: Track) -> None:
    """The estimate in truth.csv's columns and their 1-sigma (what inssim_evaluate reads)."""
    rows = np.column_stack([estimate.time_s, np.degrees(estimate.lat_rad), np.degrees(estimate.lon_rad),
                            estimate.height_m, estimate.velocity_n, np.degrees(estimate.euler_rad),
                            estimate.position_std_n_m, estimate.velocity_std_n_mps, np.degrees(estimate.euler_std_rad)])
    with path.open("w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join((*TRUTH_COLUMNS, *STD_COLUMNS)) + "\n")
        write_rows(handle, rows)


def _export(stream: SampleStream, folder: Path, *, gins_only: bool, recorder=None) -> None:
    """The run's export (gins text files, and the csv files unless ``gins_only``) into ``folder``."""
    from inssim_ros.cli.export import ExportFormat, write_export
    from inssim_ros.core.summary import TrajectorySummary

    week, sow = gps_week_and_start_sow(START_TIME_NS)
    formats = {ExportFormat.GINS} if gins_only else {ExportFormat.GINS, ExportFormat.CSV}
    write_export(stream, folder, formats, start_time_ns=START_TIME_NS, week=week, start_sow=sow,
                 summary=TrajectorySummary(stream.truth.initial), observer=None if recorder is None else recorder.add)


def _keep_files(spec: RunSpec, stream_factory, *, estimate: Track | None, exported: bool) -> None:
    """What the campaign keeps of this run, into ``spec.keep_dir``."""
    folder = Path(spec.keep_dir)
    folder.mkdir(parents=True, exist_ok=True)
    if Keep.EXPORT in spec.keep and not exported:
        target = folder / "export"
        shutil.rmtree(target, ignore_errors=True)
        target.mkdir()
        _export(stream_factory(), target, gins_only=False)
    if Keep.BAG in spec.keep:
        from inssim_ros.ros.bag import write_bag

        target = folder / "bag"
        shutil.rmtree(target, ignore_errors=True)
        write_bag(stream_factory(), target, start_ns=START_TIME_NS)
    if Keep.ESTIMATE in spec.keep and estimate is not None:
        _write_estimate_csv(folder / ESTIMATE_CSV, estimate)


def _reference(spec: RunSpec, stream: SampleStream) -> tuple[Evaluation, Track]:
    from inssim_ros.analysis.filter_run import run_closed_loop

    loop = run_closed_loop(stream, use_velocity=spec.filter.use_velocity, progress=lambda _: check_signal())
    return loop.evaluation, loop.estimate


def _last_line(path: Path) -> str:
    try:
        lines = [line.strip() for line in path.read_text(encoding="utf-8", errors="replace").splitlines()]
    except OSError:
        return ""
    lines = [line for line in lines if line]
    return lines[-1][:300] if lines else ""


def _run_command(argv: list[str], run_dir: Path, log: Path, timeout_s: float | None) -> int:
    """Run the filter command in ``run_dir`` (output into ``log``) and return its exit status. It runs in a process
    group of its own: when it outlasts ``timeout_s`` (RunFailedError), or this process receives a signal
    (:class:`~inssim_ros.process.Interrupted`; the status is looked at every :data:`COMMAND_POLL_S`), the whole group
    is killed, so nothing it started then outlives the run (a command that ends by itself leaving a background
    process behind leaves it running: that is the command's own doing, as in a shell)."""
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    with log.open("wb") as handle:
        try:
            process = subprocess.Popen(argv, cwd=run_dir, stdin=subprocess.DEVNULL, stdout=handle,
                                       stderr=subprocess.STDOUT, start_new_session=True)
        except FileNotFoundError:
            raise RunFailedError(f"the filter command {argv[0]!r} was not found") from None
        except PermissionError:
            raise RunFailedError(f"the filter command {argv[0]!r} cannot be executed (permission denied)") from None
        try:
            while True:
                wait_s = COMMAND_POLL_S if deadline is None else min(COMMAND_POLL_S, deadline - time.monotonic())
                try:
                    return process.wait(timeout=max(wait_s, 0.0))
                except subprocess.TimeoutExpired:
                    check_signal()
                    if deadline is not None and time.monotonic() >= deadline:
                        raise RunFailedError(f"the filter command did not finish within {timeout_s:g} s") from None
        finally:
            if process.returncode is None:  # timed out or interrupted: the command and what it started
                with contextlib.suppress(OSError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def _command(spec: RunSpec, stream: SampleStream) -> tuple[Evaluation, Track, Path | None]:
    """The external filter on the run's gins files; returns the evaluation, the estimate and the folder the
    files are in when it is to be kept."""
    from inssim_ros.analysis.filter_run import TruthRecorder
    from inssim_ros.outputs.csv_files import RUN_YAML
    from inssim_ros.outputs.gins_files import GNSS_TXT, IMU_TXT, TRUTH_NAV

    keep_export = Keep.EXPORT in spec.keep
    if keep_export:
        run_dir = Path(spec.keep_dir) / "export"
        shutil.rmtree(run_dir, ignore_errors=True)
        run_dir.mkdir(parents=True)
    else:
        run_dir = Path(tempfile.mkdtemp(prefix="inssim_campaign_run_"))
    try:
        week, sow = gps_week_and_start_sow(START_TIME_NS)
        recorder = TruthRecorder(stream, start_time_unix_ns=START_TIME_NS, gps_week=week, gps_start_sow=sow)
        _export(stream, run_dir, gins_only=not keep_export, recorder=recorder)
        estimate_path = run_dir / spec.filter.estimate_file
        values = {Placeholder.IMU: run_dir / IMU_TXT, Placeholder.GNSS: run_dir / GNSS_TXT,
                  Placeholder.TRUTH: run_dir / TRUTH_NAV, Placeholder.RUN_YAML: run_dir / RUN_YAML,
                  Placeholder.RUN_DIR: run_dir, Placeholder.ESTIMATE: estimate_path,
                  Placeholder.IMU_RATE_HZ: repr(float(stream.imu_rate_hz)), Placeholder.SEED: spec.stream_seed}
        fields = {placeholder.value: str(value) for placeholder, value in values.items()}
        argv = [token.format(**fields) for token in spec.filter.command]
        log = run_dir / COMMAND_LOG
        returncode = _run_command(argv, run_dir, log, spec.filter.timeout_s)
        if returncode != 0:
            last = _last_line(log)
            raise RunFailedError(f"the filter command exited with status {returncode}" + (f": {last}" if last else ""))
        if not estimate_path.is_file():
            raise RunFailedError(f"the filter command wrote no estimate at {{estimate}} ({spec.filter.estimate_file})")
        truth = recorder.truth()
        track, _ = read_estimate_text(estimate_path, truth)
        evaluation = evaluate(truth, track)
        if Keep.ESTIMATE in spec.keep:
            Path(spec.keep_dir).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(estimate_path, Path(spec.keep_dir) / spec.filter.estimate_file)
        return evaluation, track, run_dir if keep_export else None
    finally:
        if not keep_export:
            shutil.rmtree(run_dir, ignore_errors=True)


def _os_error(exc: OSError) -> str:
    return f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else "")


def identity(spec: RunSpec) -> dict[str, Any]:
    """The columns that say which run a row is."""
    return {"run_key": spec.key, "cell": spec.cell, "scenario": spec.scenario_label, "seed": spec.seed,
            "stream_seed": spec.stream_seed, **dict(spec.overrides)}


def execute_run(spec: RunSpec, *, prefetch_truth: bool = True) -> dict[str, Any]:
    """The row of one run (see the module docstring); never raises for a failing run. ``prefetch_truth``: let the
    stream compute truth in a second thread (no change to any value; off in a worker whose cores are busy)."""
    started = time.perf_counter()
    row = identity(spec)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"

    truth = None

    def open_stream() -> SampleStream:
        return SampleStream(spec.scenario, prefetch_truth=prefetch_truth, truth=truth)

    try:
        truth = _TRUTHS.get(spec) if spec.truth_key else None
        if spec.filter.kind is FilterKind.REFERENCE:
            evaluation, estimate = _reference(spec, open_stream())
            exported = False
        else:  # its estimate file is kept as it wrote it
            evaluation, _, kept = _command(spec, open_stream())
            estimate, exported = None, kept is not None
        values = metric_values(metrics(evaluation))
        row.update({name: values[name] for name in spec.metrics})
        row["drift_time_s"], row["drift_horizontal_m"] = drift_curve(evaluation)
        if spec.keep:
            _keep_files(spec, open_stream, estimate=estimate, exported=exported)
        row["error"] = None
    except (RunFailedError, ReportInputError, ScenarioError, ValueError, OSError) as exc:
        row["error"] = str(exc) if not isinstance(exc, OSError) else _os_error(exc)
    except MemoryError:
        row["error"] = "out of memory"
    except Exception as exc:  # a defect, but one run's: recorded, the others go on
        row["error"] = f"internal error: {type(exc).__name__}: {exc}"
    row["wall_time_s"] = time.perf_counter() - started
    return row
