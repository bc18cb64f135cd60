"""``inssim_allan``: overlapping Allan deviation of an IMU file, printed and plotted.

    inssim_allan DIR/imu.csv [-o allan.png] [--model DIR/run.yaml] [--start-s S] [--end-s S] [--quiet]

Reads increments in the ``imu.csv`` / ``imu_true.csv`` layout, computes the overlapping Allan
deviation of each gyro and accelerometer axis (for a static stretch of the data), fits the classic
terms (quantization, white noise, bias-instability floor, random walk) and prints them in datasheet
units. With the run's ``run.yaml`` (found next to the file, or ``--model``) the configured terms'
expected curve is printed and drawn beside the data, with the slopes of the individual terms, and the bias
instability is read back by the run's convention (``plateau`` or ``allan_minimum``,
:func:`~inssim_ros.analysis.allan.bias_instability_estimate`) with its 95 % interval.

The file is read by the shared table reader (:mod:`inssim_ros.core.number_table`): a regular file up to its
size limit, anything else (a pipe, a device such as ``/dev/zero``) up to 256 MB and refused beyond; the exact
header, seven finite numbers a row, times strictly increasing and evenly spaced, at least :data:`MIN_INCREMENTS`
rows. An axis without noise (true increments, ``imu_true.csv``) says so instead of a fit; a file without noise
on any axis is refused.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inssim_ros.analysis.allan import (
    AllanResult,
    NoiseTerms,
    NoiseType,
    bias_instability_estimate,
    confidence_interval,
    equivalent_dof,
    fit_power_law_terms,
    noise_free_channels,
    overlapping_allan_variance,
)
from inssim_ros.analysis.static import longest, steady_stretches_from_increments, still_stretches_from_truth
from inssim_ros.cli.common import ArgumentParser, ExitStatus, finite_float, parse_arguments, report, write_guarded
from inssim_ros.cli.progress import ProgressLine, add_quiet_argument
from inssim_ros.core.number_table import Column, TableError, TableLayout, read_table
from inssim_ros.core.run_record import recorded_convention
from inssim_ros.core.scenario.fields import ScenarioError, read_yaml_file
from inssim_ros.core.sensors.imu_errors import BiasInstabilityConvention
from inssim_ros.outputs.csv_files import IMU_COLUMNS, RUN_YAML, TRUTH_COLUMNS, TRUTH_CSV
from inssim_ros.process import check_signal
from inssim_ros.scratch import Scratch, sweep_stale

PROGRAM = "inssim_allan"
NUMERIC_OPTIONS = ("--start-s", "--end-s")
MIN_INCREMENTS = 100
MIN_STATIC_S = 60.0
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class DisplayUnits:
    """How one triad's terms are printed: name and factor from SI for each."""

    rate: tuple[str, float]
    white: tuple[str, float]
    floor: tuple[str, float]
    walk: tuple[str, float]
    quantization: tuple[str, float]


DISPLAY = {
    "gyro": DisplayUnits(rate=("deg/h", 3600.0 / _DEG), white=("deg/sqrt(h)", 60.0 / _DEG),
                         floor=("deg/h", 3600.0 / _DEG), walk=("deg/h/sqrt(h)", 3600.0 * 60.0 / _DEG),
                         quantization=("rad", 1.0)),
    "accel": DisplayUnits(rate=("mGal", 1e5), white=("m/s/sqrt(h)", 60.0), floor=("mGal", 1e5),
                          walk=("m/s/h/sqrt(h)", 3600.0 * 60.0), quantization=("m/s", 1.0)),
}
CHANNELS = (("gyro", 0), ("gyro", 1), ("gyro", 2), ("accel", 0), ("accel", 1), ("accel", 2))


class InputError(Exception):
    """A file that cannot be analysed: the message names the file."""


IMU_LAYOUT = TableLayout(columns=tuple(Column(name) for name in IMU_COLUMNS), min_rows=MIN_INCREMENTS,
                         what="IMU file")
TRUTH_LAYOUT = TableLayout(columns=tuple(Column(name) for name in TRUTH_COLUMNS), what="truth file")
EVEN_SPACING_RTOL = 1e-6  # a step may differ from the first by this much (the time column's printed digits)


def read_increments(path: Path, *, progress: Callable[[int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Times ``(n,)`` and increments ``(n, 6)`` of an IMU CSV file (:data:`IMU_LAYOUT`, read by
    :func:`~inssim_ros.core.number_table.read_table`: bounded, finite, in time order, at least
    :data:`MIN_INCREMENTS` rows; evenly spaced); ``progress(bytes)`` as the rows are read."""
    try:
        table = read_table(path, IMU_LAYOUT, progress=progress)
    except TableError as exc:
        raise InputError(str(exc)) from None
    time_s = table.column("t_s")
    steps = np.diff(time_s)
    uneven = np.flatnonzero(~np.isclose(steps, steps[0], rtol=EVEN_SPACING_RTOL, atol=0.0))
    if uneven.size:
        row = int(uneven[0]) + 1
        raise InputError(str(table.error(row, f"t_s: the samples are not evenly spaced (a step of "
                                         f"{steps[row - 1]:.9g} s after steps of {steps[0]:.9g} s; steps from "
                                         f"{steps.min():.9g} to {steps.max():.9g} s in the file): the Allan "
                                         "analysis needs one sampling interval")))
    return time_s.copy(), table.values[:, 1:].copy()


def truth_beside(path: Path, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """``truth.csv`` next to an IMU file, if it is the same run's (one truth row per IMU epoch from t = 0):
    times, NED velocities and Euler angles (rad). A truth file that is not that run's (or not a truth file) is
    not used: the stretch is then found from the data, and the line saying where it was found says so."""
    truth_path = path.parent / TRUTH_CSV
    if not truth_path.is_file():
        return None
    try:
        truth = read_table(truth_path, TRUTH_LAYOUT).values
    except TableError:
        return None
    if truth.shape != (time_s.shape[0] + 1, len(TRUTH_COLUMNS)) or not np.allclose(truth[1:, 0], time_s):
        return None
    return truth[:, 0], truth[:, 4:7], np.radians(truth[:, 7:10])


def find_static_stretch(path: Path, time_s: np.ndarray, increments: np.ndarray) -> tuple[tuple[float, float],
                                                                                         str] | None:
    """The longest static stretch of at least :data:`MIN_STATIC_S` and where it was found (the truth beside the
    file, or the data)."""
    truth = truth_beside(path, time_s)
    interval = float(time_s[1] - time_s[0])
    if truth is not None:
        stretches, source = still_stretches_from_truth(*truth), f"at rest in {TRUTH_CSV} beside it"
    else:
        beside = f"the {TRUTH_CSV} beside it is not this run's" if (path.parent / TRUTH_CSV).is_file() else \
            f"no {TRUTH_CSV} beside it"
        stretches, source = steady_stretches_from_increments(time_s, increments / interval, interval), \
            f"steady in the data ({beside})"
    stretch = longest(stretches, min_duration_s=MIN_STATIC_S)
    return None if stretch is None else (stretch, source)


def load_run(path: Path | None) -> dict | None:
    """``run.yaml`` if there is one."""
    if path is None or not path.is_file():
        return None
    try:
        run = read_yaml_file(path, what="run description")
    except ScenarioError as exc:
        raise InputError(str(exc)) from None
    if not isinstance(run, dict):
        raise InputError(f"{path}: not an inssim run description (a mapping), got {type(run).__name__}")
    try:
        for triad in ("gyro", "accel"):
            NoiseTerms.checked_from_run(run, triad)
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None
    try:
        run_convention(run)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    return run


def analyse(result: AllanResult, run: dict | None, quiet: np.ndarray | None = None) -> list[str]:
    """One line per channel: fitted terms, and the configured ones when known; a channel without noise
    (``quiet``, :func:`~inssim_ros.analysis.allan.noise_free_channels`) says so instead."""
    lines = []
    for column, (triad, axis) in enumerate(CHANNELS):
        units = DISPLAY[triad]
        if quiet is not None and quiet[column]:
            lines.append(f"{triad} {'xyz'[axis]}: no noise (the Allan deviation is 0, or the rounding of the "
                         "numbers, at every averaging time): no terms to fit")
            continue
        terms = NoiseTerms.from_run(run, triad, axis) if run is not None else None
        noise = [terms.dominant_noise(float(tau)) if terms is not None else None for tau in result.tau_s]
        dof = np.array([equivalent_dof(result.phase_count, int(m), kind) if kind is not None else
                        equivalent_dof(result.phase_count, int(m), _noise_from_slope(result, column, row))
                        for row, (m, kind) in enumerate(zip(result.factors, noise, strict=True))])
        fit = fit_power_law_terms(result.tau_s, result.avar[:, column], np.sqrt(dof))
        name = f"{triad} {'xyz'[axis]}"
        line = (f"{name}: white {fit.white_density * units.white[1]:.4g} {units.white[0]}, bias instability "
                f"(flattest point) {flattest_adev(result, column) * units.floor[1]:.4g} {units.floor[0]}, random walk "
                f"{fit.random_walk * units.walk[1]:.4g} {units.walk[0]}, quantization "
                f"{fit.quantization * units.quantization[1]:.3g} {units.quantization[0]}")
        if terms is not None:
            convention = run_convention(run)
            estimate = bias_instability_estimate(result, column, terms, convention)
            if estimate is not None:
                line += (f" | bias instability ({convention.value}) {estimate.value * units.floor[1]:.4g} "
                         f"[{estimate.low * units.floor[1]:.4g}, {estimate.high * units.floor[1]:.4g}] "
                         f"{units.floor[0]} ({estimate.confidence:.0%}, at tau {estimate.tau_s:g} s)")
            configured = float(run[triad].get("bias_instability_si", [0.0] * 3)[axis])
            line += (f" | configured: white {terms.white_density * units.white[1]:.4g}, "
                     + (f"bias instability {configured * units.floor[1]:.4g} {units.floor[0]} ({convention.value}), "
                        if configured > 0.0 else "")
                     + f"Gauss-Markov sigma {terms.gm_sigma * units.rate[1]:.4g} {units.rate[0]} "
                     f"(T {terms.gm_correlation_time_s:g} s), random walk {terms.random_walk * units.walk[1]:.4g}")
        lines.append(line)
    return lines


def run_convention(run: dict) -> BiasInstabilityConvention:
    """The bias-instability convention the run was configured with (:func:`recorded_convention`)."""
    try:
        return recorded_convention(run)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def flattest_adev(result: AllanResult, column: int) -> float:
    """The ADEV where the log-log slope is closest to zero: the floor of a flicker curve, the plateau of a
    Gauss-Markov bias (both what datasheets call bias instability)."""
    log_tau, log_adev = np.log(result.tau_s), np.log(result.adev[:, column])
    slopes = np.diff(log_adev) / np.diff(log_tau)
    flattest = int(np.argmin(np.abs(slopes)))
    return float(np.exp(0.5 * (log_adev[flattest] + log_adev[flattest + 1])))


def _noise_from_slope(result: AllanResult, column: int, row: int) -> NoiseType:
    """Without a model: the noise type from the local log-log slope of the AVAR."""
    lo, hi = max(row - 1, 0), min(row + 1, len(result.tau_s) - 1)
    slope = (math.log(result.avar[hi, column] / result.avar[lo, column])
             / math.log(result.tau_s[hi] / result.tau_s[lo])) if hi > lo else -1.0
    if slope < -1.5:
        return NoiseType.WHITE_PHASE
    if slope < -0.5:
        return NoiseType.WHITE_RATE
    if slope < 0.5:
        return NoiseType.FLICKER_RATE
    return NoiseType.RANDOM_WALK_RATE


def plot(result: AllanResult, run: dict | None, output: Path, title: str, quiet: np.ndarray | None = None) -> None:
    """Two panels (gyro, accel): measured ADEV with 1-sigma intervals (not of a channel without noise,
    ``quiet``), configured model and its terms."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    colors = ("tab:red", "tab:green", "tab:blue")
    for panel, triad in zip(axes, ("gyro", "accel"), strict=True):
        units = DISPLAY[triad]
        factor = units.rate[1]
        for axis in range(3):
            column = CHANNELS.index((triad, axis))
            adev = result.adev[:, column] * factor
            terms = NoiseTerms.from_run(run, triad, axis) if run is not None else None
            if quiet is not None and quiet[column]:
                continue
            low, high = [], []
            for row, m in enumerate(result.factors):
                kind = terms.dominant_noise(float(result.tau_s[row])) if terms is not None else \
                    _noise_from_slope(result, column, row)
                a, b = confidence_interval(result.avar[row, column], equivalent_dof(result.phase_count, int(m), kind))
                low.append(math.sqrt(a) * factor)
                high.append(math.sqrt(b) * factor)
            panel.fill_between(result.tau_s, low, high, color=colors[axis], alpha=0.15, linewidth=0)
            panel.loglog(result.tau_s, adev, "o-", color=colors[axis], markersize=3, label=f"{'xyz'[axis]} measured")
            if terms is not None:
                panel.loglog(result.tau_s, np.sqrt(terms.allan_variance(result.tau_s)) * factor, "--",
                             color=colors[axis], linewidth=1, label=f"{'xyz'[axis]} configured")
        if run is not None:
            terms = NoiseTerms.from_run(run, triad, 0)
            tau = result.tau_s
            for value, curve, label in (
                    (terms.white_density, terms.white_density / np.sqrt(tau), "white: slope -1/2"),
                    (terms.random_walk, terms.random_walk * np.sqrt(tau / 3.0), "random walk: slope +1/2"),
                    (terms.quantization, math.sqrt(3.0) * terms.quantization / tau, "quantization: slope -1")):
                if value > 0.0:
                    panel.loglog(tau, curve * factor, ":", color="0.4", linewidth=1, label=label)
        panel.set_xlabel("averaging time tau (s)")
        panel.set_ylabel(f"Allan deviation ({units.rate[0]})")
        panel.set_title(f"{triad}: {title}")
        panel.grid(True, which="both", alpha=0.3)
        if quiet is not None and all(quiet[CHANNELS.index((triad, axis))] for axis in range(3)):
            panel.text(0.5, 0.5, "no noise on any axis", transform=panel.transAxes, ha="center", va="center")
        if panel.get_legend_handles_labels()[0]:
            panel.legend(fontsize=7)
    figure.savefig(output, dpi=110, format="png")
    plt.close(figure)


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="Overlapping Allan deviation of an IMU CSV file "
                                     "(imu.csv layout), with the configured error terms when run.yaml is known.",
                            epilog="FILE is read with bounds (a pipe or device up to 256 MB) and checked row by row: "
                            "the exact header, seven finite numbers, times strictly increasing and evenly spaced, "
                            f"at least {MIN_INCREMENTS} rows. An axis without noise (true increments) is said "
                            "instead of fitted; a file without noise on any axis (imu_true.csv) is refused.")
    parser.add_argument("file", type=Path, help="imu.csv (or imu_true.csv) from inssim_export")
    parser.add_argument("-o", "--output", type=Path, metavar="PNG", help="plot file (default: FILE with .png)")
    parser.add_argument("--model", type=Path, metavar="RUN_YAML", help=f"the run's {RUN_YAML} (default: next to FILE)")
    parser.add_argument("--start-s", type=finite_float, metavar="S", help="use samples after this time (default: "
                        "the longest static stretch, found from truth.csv beside FILE or from the data)")
    parser.add_argument("--end-s", type=finite_float, metavar="S", help="use samples up to this time")
    add_quiet_argument(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = parse_arguments(build_parser(), argv, NUMERIC_OPTIONS)
    if args.model is not None and not args.model.is_file():
        report(PROGRAM, "error", f"{args.model}: no such file")
        return ExitStatus.BAD_INPUT
    output = args.output or args.file.with_suffix(".png")
    try:
        if output.is_dir():
            raise InputError(f"{output}: is a folder (give the PNG file name)")
        size = args.file.stat().st_size if args.file.is_file() else 0
        with ProgressLine(PROGRAM, size, unit="bytes", quiet=args.quiet) as progress:
            time_s, increments = read_increments(args.file, progress=progress.update)
        run = load_run(args.model or args.file.parent / RUN_YAML)
        if args.start_s is None and args.end_s is None:
            found = find_static_stretch(args.file, time_s, increments)
            if found is None:
                raise InputError(f"{args.file}: no static stretch of at least {MIN_STATIC_S:g} s (looked for the "
                                 "sensor at rest, from truth.csv beside it or else the data); Allan analysis needs "
                                 "a sensor at rest: give the window with --start-s/--end-s")
            (start_s, end_s), source = found
            print(f"analysing {start_s:g} .. {end_s:g} s, the longest stretch {source}")
        else:
            start_s, end_s = args.start_s, args.end_s
        keep = np.ones(time_s.shape[0], dtype=bool)
        if start_s is not None:
            keep &= time_s > start_s
        if end_s is not None:
            keep &= time_s <= end_s
        if keep.sum() < MIN_INCREMENTS:
            raise InputError(f"{args.file}: {int(keep.sum())} increments in the selected time; at least "
                             f"{MIN_INCREMENTS} are needed")
        time_s, increments = time_s[keep], increments[keep]
        interval = float(time_s[1] - time_s[0])
        result = overlapping_allan_variance(increments, interval)
        quiet = noise_free_channels(result, increments.mean(axis=0) / interval)
        if quiet.all():
            raise InputError(f"{args.file}: no noise on any axis (the Allan deviation is 0, or the rounding of "
                             "the numbers, at every averaging time): data without noise, such as imu_true.csv, "
                             "have no noise terms to fit; give the measured imu.csv")
    except InputError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    for line in analyse(result, run, quiet):
        print(line)
    for note in sweep_stale(output.parent if str(output.parent) else Path(".")):
        report(PROGRAM, "note", note)
    def written() -> None:
        with Scratch(output, directory=False) as scratch:
            plot(result, run, scratch.path, f"{args.file.name}, {time_s.shape[0]} samples at {1.0 / interval:g} Hz",
                 quiet)
            check_signal()
            scratch.commit()

    status, _ = write_guarded(PROGRAM, output, written, folder=False)
    if status is not None:
        return status
    print(f"wrote: {output}")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
