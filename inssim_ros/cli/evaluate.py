"""``inssim_evaluate``: a filter's estimate against the simulator's truth.

    inssim_evaluate TRUTH ESTIMATE -o OUT [--topic T] [--point imu|antenna|X,Y,Z] [--force]

TRUTH is an ``inssim_export`` folder or an ``inssim_bag`` bag. ESTIMATE is a rosbag2 directory (a topic of
type nav_msgs/Odometry, geometry_msgs/PoseWithCovarianceStamped, PoseStamped or sensor_msgs/NavSatFix) or a
text file (truth.csv's layout with optional std_* columns, ``inssim_filter``'s estimate.csv, or a KF-GINS
``.nav``). ``--point`` says which point of the vehicle the estimate is of: the IMU (default), the GNSS
antenna, or a lever arm X,Y,Z in metres in the vehicle frame (FRD), at most 500 m long (the plausibility limit
of a lever arm, ``LIMITS[Bound.LEVER_ARM]``: the largest ships are about 400 m long). OUT gets ``errors.csv``,
``metrics.json`` and ``report.html``; the definitions are in :mod:`inssim_ros.analysis.evaluation`
and docs/evaluation.md.

What is refused (docs/evaluation.md, "What inssim_evaluate refuses"): every estimate epoch is checked as a row
of numbers (finite; latitude within [-90, 90] deg, longitude within [-180, 360], height and speeds within the
plausibility limits, attitude within its ranges, every ``std_*`` finite, >= 0 and within its quantity's range;
stamps increasing strictly); an estimate far from the truth (a median horizontal distance of more than 10 km
over the evaluated epochs: :data:`~inssim_ros.analysis.evaluation.FAR_FROM_TRUTH_M`) is not this run's, and is
refused unless ``--force``.
"""

from __future__ import annotations

import argparse
import html
import json
import math
import sys
from pathlib import Path

import numpy as np

from inssim_ros.analysis.evaluation import (
    ERRORS_COLUMNS,
    FAR_FROM_TRUTH_M,
    Evaluation,
    Track,
    Truth,
    evaluate,
    json_safe,
    median_distance_m,
    metrics,
)
from inssim_ros.analysis.evaluation_files import TruthExport, read_estimate_text, read_truth_export
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.cli.common import ArgumentParser, ExitStatus, prepare_output, report, write_folder
from inssim_ros.core.scenario.limits import LIMITS, Bound, violation
from inssim_ros.outputs.csv_files import write_rows
from inssim_ros.outputs.html import html_page, png_image
from inssim_ros.scratch import OutputExistsError, check_target

PROGRAM = "inssim_evaluate"
ERRORS_CSV = "errors.csv"
METRICS_JSON = "metrics.json"
REPORT_HTML = "report.html"
MAX_PLOTTED_POINTS = 20000
GROUPS = (("all", "all epochs"), ("with_gnss", "with GNSS"), ("in_outages", "in GNSS outages"))


def group_rows(figures_: dict) -> list[tuple[str, dict]]:
    """The table's rows: :data:`GROUPS`, then one per GNSS fix state the run had (``by_fix_state``)."""
    return [(title, figures_[key]) for key, title in GROUPS] + [
        (f"after {name}", group) for name, group in figures_.get("by_fix_state", {}).items()]


def point_argument(text: str) -> str:
    """``--point``: ``imu``, ``antenna`` or ``X,Y,Z`` (m, vehicle frame FRD)."""
    if text in ("imu", "antenna"):
        return text
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected imu, antenna or three numbers X,Y,Z (m, vehicle frame FRD), "
                                         f"got {text!r}")
    problem = violation(Bound.LEVER_ARM, math.hypot(*values), where=" from the IMU")
    if problem is not None:
        raise argparse.ArgumentTypeError(f"{text!r}: a lever arm X,Y,Z of {problem}")
    return ",".join(repr(v) for v in values)


def lever_arm_of_point(point: str, truth: Truth) -> np.ndarray | None:
    """The lever arm (vehicle frame) of the ``--point``; None for the IMU point."""
    if point == "imu":
        return None
    if point == "antenna":
        if truth.gnss_rate_hz is None:
            raise ReportInputError(f"{truth.source}: --point antenna: the run has no GNSS receiver")
        return truth.lever_arm_v_m
    return np.array([float(v) for v in point.split(",")])


def far_from_truth(estimate: Path, distance_m: float, evaluation: Evaluation, truth: Truth) -> str:
    """What is said of an estimate whose median horizontal distance from the truth is ``distance_m``."""
    return (f"{estimate}: the estimate is {distance_m / 1000:.4g} km from the truth {truth.source} (the median "
            f"horizontal distance over its {len(evaluation.estimate)} epochs in the truth's time), more than "
            f"{FAR_FROM_TRUTH_M / 1000:g} km: not an estimate of this run (another run's, or dated or placed "
            "wrongly?)")


def load_truth(path: Path) -> Truth | TruthExport:
    """A bag's truth, or an export folder's tables (its :class:`Truth` built once the estimate is read)."""
    if (path / "metadata.yaml").is_file():
        from inssim_ros.ros.estimates import load_truth_bag

        return load_truth_bag(path)
    if not path.is_dir():
        raise ReportInputError(f"{path}: no such directory (expected an inssim_export folder or an inssim_bag bag)")
    return read_truth_export(path)


def built(truth: Truth | TruthExport) -> Truth:
    """The truth itself."""
    return truth.truth() if isinstance(truth, TruthExport) else truth


def load_estimate(path: Path, truth: Truth | TruthExport, topic: str | None) -> tuple[Track, list[str]]:
    """A bag topic or a text file; notes on what is left out."""
    if path.is_dir():
        if not (path / "metadata.yaml").is_file():
            raise ReportInputError(f"{path}: a folder but not a rosbag2 bag (no metadata.yaml); give a bag or a "
                                   "text file")
        from inssim_ros.ros.estimates import read_estimate_bag

        converted = read_estimate_bag(path, built(truth), topic=topic)
        notes = [f"{path}: {converted.skipped_no_fix} message(s) without a fix left out"] if converted.skipped_no_fix \
            else []
        return converted.track, notes
    if topic is not None:
        raise ReportInputError(f"{path}: --topic is for a bag, and this is a text file")
    if not path.is_file():
        raise ReportInputError(f"{path}: no such file or bag")
    return read_estimate_text(path, truth)


def _decimated(count: int) -> slice:
    return slice(None, None, max(1, count // MAX_PLOTTED_POINTS))


def figures(evaluation: Evaluation) -> dict[str, str]:
    """The report's figures as base64 PNG, by name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from inssim_ros.cli.report import png_base64

    every = _decimated(len(evaluation.time_s))
    t = evaluation.time_s[every]
    e = evaluation.estimate
    panels = [("position_error", "position error (m)", evaluation.position_error_n_m, e.position_std_n_m, 1.0,
               ("north", "east", "down")),
              ("velocity_error", "velocity error (m/s)", evaluation.velocity_error_n_mps, e.velocity_std_n_mps, 1.0,
               ("north", "east", "down")),
              ("attitude_error", "attitude error (deg)", evaluation.euler_error_rad, e.euler_std_rad, 180.0 / math.pi,
               ("roll", "pitch", "yaw"))]
    out = {}
    for name, label, errors, sigma, scale, axes in panels:
        if not np.any(np.isfinite(errors)):
            continue
        fig, rows = plt.subplots(3, 1, figsize=(12, 7), sharex=True, constrained_layout=True)
        for i, ax in enumerate(rows):
            for start, end in evaluation.outages:
                ax.axvspan(start, end, color="tab:orange", alpha=0.15, linewidth=0)
            ax.plot(t, errors[every, i] * scale, color="k", linewidth=0.8, label="error")
            if np.any(np.isfinite(sigma[:, i])):
                bound = 3.0 * sigma[every, i] * scale
                ax.plot(t, bound, color="tab:red", linewidth=0.6, linestyle="--", label="+-3 sigma")
                ax.plot(t, -bound, color="tab:red", linewidth=0.6, linestyle="--")
            ax.set_ylabel(f"{axes[i]}")
            ax.grid(alpha=0.3)
        rows[0].set_title(f"{label}, estimate minus truth (shaded: GNSS outages)")
        rows[0].legend(loc="upper right", fontsize="small")
        rows[-1].set_xlabel("time (s)")
        out[name] = png_base64(fig)
    horizontal = np.sort(evaluation.horizontal_error_m[np.isfinite(evaluation.horizontal_error_m)])
    if horizontal.size:
        fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
        probability = np.arange(1, horizontal.size + 1) / horizontal.size
        keep = _decimated(horizontal.size)
        ax.plot(horizontal[keep], probability[keep], color="k")
        ax.set_xlabel("horizontal error (m)")
        ax.set_ylabel("fraction of epochs")
        ax.set_title("CDF of the horizontal error")
        ax.grid(alpha=0.3)
        out["horizontal_cdf"] = png_base64(fig)
    return out


def _cell(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def summary_lines(figures_: dict) -> list[str]:
    """The thesis-form table as text lines (what the program prints)."""
    lines = [f"{'':18s} {'horiz RMS m':>12s} {'vert RMS m':>12s} {'roll RMS deg':>13s} {'pitch RMS deg':>13s} "
             f"{'yaw RMS deg':>12s} {'epochs':>8s}"]
    for title, g in group_rows(figures_):
        lines.append(f"{title:18s} {_cell(g['horizontal_rms_m']):>12s} {_cell(g['vertical_rms_m']):>12s} "
                     f"{_cell(g['roll_rms_deg']):>13s} {_cell(g['pitch_rms_deg']):>13s} "
                     f"{_cell(g['yaw_rms_deg']):>12s} {g['epochs']:>8d}")
    return lines


def page(truth: Truth, estimate_source: str, figures_: dict, images: dict[str, str]) -> str:
    """The HTML page."""
    head = ("<tr><th></th><th>horizontal RMS (m)</th><th>vertical RMS (m)</th><th>roll RMS (deg)</th>"
            "<th>pitch RMS (deg)</th><th>yaw RMS (deg)</th><th>epochs</th></tr>")
    rows = "".join(f"<tr><th>{html.escape(title)}</th>" + "".join(
        f"<td>{_cell(group[name])}</td>" for name in ("horizontal_rms_m", "vertical_rms_m", "roll_rms_deg",
                                                     "pitch_rms_deg", "yaw_rms_deg"))
        + f"<td>{group['epochs']}</td></tr>" for title, group in group_rows(figures_))
    normalized = figures_["normalized_error_rms"]
    nees = ("<h2>Normalized error (error / 1-sigma, RMS; 1 for a consistent filter)</h2><table id='normalized'>"
            + "<tr>" + "".join(f"<th>{html.escape(k)}</th>" for k in normalized) + "</tr><tr>"
            + "".join(f"<td>{_cell(v, 3)}</td>" for v in normalized.values()) + "</tr></table>"
            ) if any(v is not None for v in normalized.values()) else (
        "<p>The estimate has no covariance: no normalized error.</p>")
    drift_rows = "".join(
        f"<tr><td>{o['start_s']:.1f}</td><td>{o['end_s']:.1f}</td><td>{o['duration_s']:.1f}</td>"
        f"<td>{o['horizontal_max_m']:.4g}</td><td>{o['horizontal_end_m']:.4g}</td><td>{o['vertical_max_m']:.4g}</td>"
        f"<td>{o['vertical_end_m']:.4g}</td></tr>" for o in figures_["outages"])
    drifts = ("<h2>Drift inside each GNSS outage</h2><table id='outages'><tr><th>start (s)</th><th>end (s)</th>"
              "<th>duration (s)</th><th>horizontal max (m)</th><th>horizontal at end (m)</th>"
              f"<th>vertical max (m)</th><th>vertical at end (m)</th></tr>{drift_rows}</table>"
              ) if drift_rows else "<p>No GNSS outage inside the estimate's span.</p>"
    percentiles = ", ".join(f"{k}: {_cell(v)} m" for k, v in figures_["horizontal_percentiles_m"].items())
    body = "".join(png_image(image, alt=name, element_id=name) for name, image in images.items())
    return html_page("inssim evaluation", "<h1>inssim evaluation</h1>"
                     f"<p>truth: {html.escape(truth.source)}<br>estimate: {html.escape(estimate_source)} (point: "
                     f"{html.escape(figures_['point'])}; {figures_['epochs']} epochs evaluated, "
                     f"{figures_['epochs_outside_truth']} outside the truth's span)</p>"
                     f"<h2>Navigation error (RMS, thesis tables 4-11..4-13)</h2><table id='rms'>{head}{rows}</table>"
                     f"<p>Horizontal error percentiles: {percentiles}</p>{nees}{drifts}{body}")


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="A filter's estimate against the simulator's truth: "
                            "errors.csv, metrics.json and report.html.",
                            epilog="Refused, one line naming the file and line (or the bag topic and message; "
                            "docs/evaluation.md): numbers that are not finite or out of range (latitude [-90, 90], "
                            "longitude [-180, 360] deg, speeds within the plausibility limit, std_* >= 0), rows out of "
                            "time order or repeated, and an estimate more than "
                            f"{FAR_FROM_TRUTH_M / 1000:g} km (median horizontal distance) from the truth unless "
                            "--force: not this run's estimate.")
    parser.add_argument("truth", type=Path, help="inssim_export folder or inssim_bag directory")
    parser.add_argument("estimate", type=Path, help="rosbag2 directory (with --topic) or text file")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="OUT", help="folder to write")
    parser.add_argument("--topic", help="the bag topic holding the estimate (needed when the bag has several)")
    parser.add_argument("--point", type=point_argument, default="imu",
                        help="the point the estimate is of: imu (default), antenna, or X,Y,Z (m, vehicle frame FRD, "
                        f"at most {LIMITS[Bound.LEVER_ARM].high:g} m from the IMU)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing OUT written by this program, and evaluate an estimate far from the "
                        f"truth (a median horizontal distance of more than {FAR_FROM_TRUTH_M / 1000:g} km, refused "
                        "without it as not this run's)")
    return parser


def write_outputs(folder: Path, evaluation: Evaluation, figures_: dict, text: str) -> None:
    """The three files into ``folder``."""
    with (folder / ERRORS_CSV).open("w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(ERRORS_COLUMNS) + "\n")
        write_rows(handle, evaluation.table())
    (folder / METRICS_JSON).write_text(json.dumps(json_safe(figures_), indent=1, allow_nan=False) + "\n",
                                       encoding="utf-8")
    (folder / REPORT_HTML).write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        check_target(args.output, force=args.force, kind="inssim_evaluate folder", marker=METRICS_JSON)
        truth_files = load_truth(args.truth)
        estimate, notes = load_estimate(args.estimate, truth_files, args.topic)
        truth = built(truth_files)
        try:
            evaluation = evaluate(truth, estimate, lever_arm_v_m=lever_arm_of_point(args.point, truth),
                                  point=args.point)
        except ValueError as exc:
            raise ReportInputError(f"{args.estimate}: {exc}") from None
        distance = median_distance_m(evaluation)
        if distance > FAR_FROM_TRUTH_M and not args.force:
            raise ReportInputError(far_from_truth(args.estimate, distance, evaluation, truth) + " (--force evaluates "
                                   "it anyway)")
    except (ReportInputError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    for note in notes:
        report(PROGRAM, "note", note)
    if distance > FAR_FROM_TRUTH_M:
        report(PROGRAM, "note", far_from_truth(args.estimate, distance, evaluation, truth) + "; evaluated (--force)")
    if evaluation.outside_span:
        report(PROGRAM, "note", f"{args.estimate}: {evaluation.outside_span} estimate epoch(s) outside the truth's "
               f"time ({truth.span_s[0]:g} .. {truth.span_s[1]:g} s) left out")
    figures_ = metrics(evaluation)
    text = page(truth, str(args.estimate) + (f" {args.topic}" if args.topic else ""), figures_, figures(evaluation))
    prepare_output(PROGRAM, args.output)
    status, _ = write_folder(PROGRAM, args.output, lambda folder: write_outputs(folder, evaluation, figures_, text))
    if status is not None:
        return status
    for line in summary_lines(figures_):
        print(line)
    print(f"wrote {args.output} ({ERRORS_CSV}, {METRICS_JSON}, {REPORT_HTML}; {figures_['epochs']} epochs)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
