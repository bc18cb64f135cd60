"""``inssim_report``: one self-contained HTML page of the pictures a navigation engineer looks at first.

    inssim_report INPUT -o report.html [--png-dir DIR] [--quiet]

INPUT is an ``inssim_export`` folder or an ``inssim_bag`` directory; a bag is read block by block, with
bounded memory (:mod:`inssim_ros.ros.bag_report`), and series longer than a plot can show are decimated:
every k-th truth epoch and GNSS fix, and the minimum and maximum of each bin of k IMU samples (about 4,000
of each). The page embeds PNG figures (matplotlib, Agg): plan view and altitude with the GNSS fixes and
outages; speed, attitude and the IMU against time with the segment joins; GNSS position and velocity error
against the truth with the configured 1-sigma band; the Allan deviation of every axis over the longest
static stretch with the configured terms' curves; and a table of the run (duration, distance, maxima,
grades, seed).
"""

from __future__ import annotations

import base64
import contextlib
import html
import io
import math
import sys
from pathlib import Path

import numpy as np

from inssim_ros.analysis.allan import NoiseTerms, overlapping_allan_variance
from inssim_ros.analysis.report_data import (
    ReportData,
    ReportInputError,
    load_export,
)
from inssim_ros.cli.common import ArgumentParser, ExitStatus, report, write_guarded
from inssim_ros.cli.progress import ProgressLine, add_quiet_argument
from inssim_ros.core.sensors.fix_states import FIX_STATE_CODES
from inssim_ros.outputs.html import html_page, png_image
from inssim_ros.process import check_signal
from inssim_ros.scratch import OutputExistsError, Scratch, sweep_stale

PROGRAM = "inssim_report"
AXES = ("x", "y", "z")
ENU = ("east", "north", "up")


def load(path: Path, *, quiet: bool = False) -> ReportData:
    """An export folder or a bag (read block by block, with a progress line on a terminal)."""
    if (path / "metadata.yaml").is_file():
        from inssim_ros.ros.bag_report import load_bag, message_total

        with ProgressLine(PROGRAM, message_total(path), unit="messages", quiet=quiet) as progress:
            return load_bag(path, progress=progress.update)
    if not path.is_dir():
        raise ReportInputError(f"{path}: no such directory (expected an inssim_export folder or an inssim_bag bag)")
    return load_export(path)


def png_base64(figure) -> str:
    """A matplotlib figure as base64 PNG (the figure is closed)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)
    import matplotlib.pyplot as plt

    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _joins(axes, data: ReportData) -> None:
    for ax in np.atleast_1d(axes).ravel():
        for t in data.joins_s:
            ax.axvline(t, color="0.7", linewidth=0.6, linestyle=":")


def figures(data: ReportData) -> dict[str, str]:
    """Every figure as base64 PNG, by name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = {}
    fig, (plan, altitude) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [3, 2]},
                                         constrained_layout=True)
    plan.plot(data.plot_position_enu[:, 0], data.plot_position_enu[:, 1], color="k", linewidth=1,
              label="truth (IMU point)")
    fixed = data.gnss_status != -1  # the plotted fixes: every k-th (ReportBuilder)
    if len(data.gnss_time_s):
        plan.plot(data.gnss_enu[fixed, 0], data.gnss_enu[fixed, 1], ".", markersize=2, color="tab:blue",
                  label="GNSS fixes")
        if np.any(~fixed):
            plan.plot(data.antenna_enu[~fixed, 0], data.antenna_enu[~fixed, 1], "x", color="tab:red", markersize=4,
                      label="outage (no fix)")
    plan.set_aspect("equal", adjustable="datalim")
    plan.set_xlabel("east (m)")
    plan.set_ylabel("north (m)")
    plan.set_title("plan view (ENU at the start)")
    plan.legend(fontsize=8, loc="upper right")
    altitude.plot(data.plot_time_s, data.plot_position_enu[:, 2], color="k", linewidth=1)
    altitude.set_xlabel("time (s)")
    altitude.set_ylabel("up (m)")
    altitude.set_title("altitude")
    _joins(altitude, data)
    out["trajectory"] = png_base64(fig)

    fig, axes = plt.subplots(4, 1, figsize=(12, 11), sharex=True, constrained_layout=True)
    axes[0].plot(data.plot_time_s, data.plot_speed_mps, color="k")
    axes[0].set_ylabel("speed (m/s)")
    for i, name in enumerate(("roll", "pitch", "yaw")):
        axes[1].plot(data.plot_time_s, data.plot_euler_deg[:, i], label=name)
    axes[1].set_ylabel("attitude (deg)")
    axes[1].legend(fontsize=8, loc="upper right")
    for i in range(3):
        axes[2].plot(data.imu_plot_time_s, np.degrees(data.imu_plot_rate_b[:, i]), label=AXES[i], linewidth=0.8)
        axes[3].plot(data.imu_plot_time_s, data.imu_plot_accel_b[:, i], label=AXES[i], linewidth=0.8)
    axes[2].set_ylabel(f"{data.imu_label}:\nangular rate (deg/s)")
    axes[3].set_ylabel("specific force (m/s^2)")
    axes[3].set_xlabel("time (s); dotted: segment joins")
    for ax in axes[2:]:
        ax.legend(fontsize=8, loc="upper right")
    _joins(axes, data)
    out["motion"] = png_base64(fig)

    if len(data.gnss_time_s):
        fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True, constrained_layout=True)
        for row, (errors, sigma, unit) in enumerate(((data.position_error_enu, data.gnss_std_enu, "m"),
                                                     (data.velocity_error_enu, data.gnss_velocity_std_enu, "m/s"))):
            for i in range(3):
                ax = axes[row, i]
                ax.fill_between(data.gnss_time_s, -sigma[:, i], sigma[:, i], color="tab:orange", alpha=0.3,
                                label="configured 1 sigma")
                ax.plot(data.gnss_time_s, errors[:, i], ".", markersize=2, color="tab:blue", label="fix - truth")
                ax.set_title(f"{'position' if row == 0 else 'velocity'} {ENU[i]} ({unit})", fontsize=9)
                ax.legend(fontsize=7, loc="upper right")
        axes[1, 1].set_xlabel("time (s)")
        out["gnss_error"] = png_base64(fig)

    if data.aiding or data.fix_states is not None:
        out["aiding"] = _aiding_figure(plt, data)

    stretch = data.static
    if stretch is not None and len(data.static_increments) >= 2:
        result = overlapping_allan_variance(data.static_increments, data.imu_interval_s)
        fig, axes = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
        for panel, triad, offset, scale, unit in ((axes[0], "gyro", 0, 3600 / (math.pi / 180), "deg/h"),
                                                  (axes[1], "accel", 3, 1e5, "mGal")):
            for i in range(3):
                panel.loglog(result.tau_s, result.adev[:, offset + i] * scale, "o-", markersize=3, label=AXES[i])
            if data.run.get(triad):
                model = NoiseTerms.from_run(data.run, triad, 0)
                panel.loglog(result.tau_s, np.sqrt(model.allan_variance(result.tau_s)) * scale, "k--",
                             label="configured (x)")
            panel.set_title(f"{triad} Allan deviation, static {stretch[0]:.0f}-{stretch[1]:.0f} s")
            panel.set_xlabel("tau (s)")
            panel.set_ylabel(unit)
            panel.grid(True, which="both", alpha=0.3)
            panel.legend(fontsize=8, loc="lower left")
        out["allan"] = png_base64(fig)
    return out


def _aiding_figure(plt, data: ReportData):
    """One panel per aiding sensor (its error against the truth, the reported 1-sigma shaded), and the fix states."""
    panels = len(data.aiding) + (data.fix_states is not None)
    fig, axes = plt.subplots(panels, 1, figsize=(12, 2.6 * panels), sharex=True, constrained_layout=True,
                             squeeze=False)
    for ax, series in zip(axes[:, 0], data.aiding, strict=False):
        for column, name in enumerate(series.columns):
            ax.plot(series.plot_time_s, series.plot_error[:, column], ".", markersize=2, label=name)
        sigma = float(np.max(series.reported_std)) if series.reported_std.size else 0.0
        if sigma > 0.0:
            ax.axhspan(-sigma, sigma, color="tab:orange", alpha=0.2, label="reported 1 sigma")
        ax.set_title(f"{series.name}: {series.label}", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    if data.fix_states is not None:
        ax = axes[-1, 0]
        time_s, codes = data.fix_states
        ax.step(time_s, codes, where="post", color="k")
        ax.set_yticks(list(FIX_STATE_NAMES), list(FIX_STATE_NAMES.values()))
        ax.set_title("GNSS fix state (gnss.csv fix_state, GGA quality)", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    return png_base64(fig)


# gnss.csv's fix_state (GGA quality) -> the state's name
FIX_STATE_NAMES = {codes.gga_quality: state.value for state, codes in FIX_STATE_CODES.items()}


def summary_rows(data: ReportData) -> list[tuple[str, str]]:
    """The table of the run."""
    run = data.run
    return [("duration", f"{data.duration_s:.3f} s"), ("distance", f"{data.distance_m:.3f} m"),
            ("max speed", f"{data.max_speed_mps:.3f} m/s"), ("max acceleration", f"{data.max_accel_mps2:.3f} m/s^2"),
            ("max angular rate", f"{math.degrees(data.max_rate_rad_s):.3f} deg/s ({data.imu_label})"),
            ("IMU grade", f"{run.get('imu_grade')} at {run.get('imu_rate_hz')} Hz"),
            ("GNSS grade", f"{run.get('gnss_grade')} at {run.get('gnss_rate_hz')} Hz"),
            ("seed", str(run.get("seed"))),
            ("scenario", f"{run.get('name')} (sha256 {str(run.get('scenario_sha256'))[:12]})")]


def _statistics_table(title: str, table_id: str, columns, statistics: dict[str, list[float]]) -> str:
    """A heading and a table: one row per statistic, one column each, the exact value in ``data-value``."""
    return (f"<h2>{html.escape(title)}</h2><table id='{table_id}'><tr><th></th>"
            + "".join(f"<th>{html.escape(c)}</th>" for c in columns) + "</tr>"
            + "".join(f"<tr><th>{html.escape(name)}</th>" + "".join(f"<td data-value='{v!r}'>{v:.4g}</td>"
                                                                   for v in values) + "</tr>"
                      for name, values in statistics.items()) + "</table>")


def page(data: ReportData, images: dict[str, str]) -> str:
    """The HTML page."""
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in summary_rows(data))
    stats = ""
    if len(data.gnss_time_s):
        stats = _statistics_table("GNSS error against truth", "gnss-error-stats", ENU, data.gnss_statistics)
    for series in data.aiding:
        if series.statistics:
            stats += _statistics_table(f"{series.name}: {series.label}", f"{series.name}-stats", series.columns,
                                       series.statistics)
    if data.fix_states is not None:
        codes = data.fix_states[1]
        shares = {name: [float(np.mean(codes == code))] for code, name in FIX_STATE_NAMES.items()
                  if np.any(codes == code)}
        stats += _statistics_table("GNSS fix states", "fix-states", ("share of epochs",), shares)
    titles = {"trajectory": "Trajectory", "motion": "Motion and IMU", "gnss_error": "GNSS error",
              "aiding": "Aiding sensors", "allan": "Allan deviation"}
    body = "".join(f"<h2>{titles[name]}</h2>{png_image(image, alt=name, element_id=name)}"
                   for name, image in images.items())
    notes = "".join(f"<p class='note'>{html.escape(note)}</p>" for note in data.notes)
    return html_page(f"inssim report: {data.source}", f"<h1>inssim report</h1><p>{html.escape(data.source)}</p>"
                     f"{notes}<table id='summary'>{rows}</table>{stats}{body}")


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="One HTML page of figures for an inssim_export "
                                     "folder or an inssim_bag bag.")
    parser.add_argument("input", type=Path, help="inssim_export folder or inssim_bag directory")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="HTML", help="the page to write")
    parser.add_argument("--png-dir", type=Path, metavar="DIR", help="also write each figure as DIR/NAME.png")
    add_quiet_argument(parser)
    return parser


def check_outputs(output: Path, png_dir: Path | None) -> None:
    """Refuse outputs that cannot be written before the (slow) figures are drawn: the page must not be a
    folder, ``--png-dir`` must not be a file."""
    if output.is_dir():
        raise OutputExistsError(f"{output}: is a folder (give the file name of the page, e.g. "
                                f"{output / 'report.html'})")
    if png_dir is not None and png_dir.exists() and not png_dir.is_dir():
        raise OutputExistsError(f"--png-dir {png_dir}: exists and is not a folder")


def write_outputs(output: Path, png_dir: Path | None, text: str, images: dict[str, str]) -> None:
    """The page and the PNGs, each written as a scratch file and renamed into place once all are written."""
    targets = [(output, text.encode("utf-8"))]
    if png_dir is not None:
        targets += [(png_dir / f"{name}.png", base64.b64decode(image)) for name, image in images.items()]
    with contextlib.ExitStack() as stack:
        scratches = []
        for target, content in targets:
            scratch = stack.enter_context(Scratch(target, directory=False))
            scratch.path.write_bytes(content)
            scratches.append(scratch)
        check_signal()
        for scratch in scratches:
            scratch.commit()


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        check_outputs(args.output, args.png_dir)
        data = load(args.input, quiet=args.quiet)
    except (ReportInputError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    images = figures(data)
    text = page(data, images)
    for folder in {args.output.parent, *(() if args.png_dir is None else (args.png_dir,))}:
        for note in sweep_stale(folder if str(folder) else Path(".")):
            report(PROGRAM, "note", note)
    status, _ = write_guarded(PROGRAM, args.output, lambda: write_outputs(args.output, args.png_dir, text, images),
                              folder=False)
    if status is not None:
        return status
    print(f"wrote {args.output} ({len(images)} figures: {', '.join(images)})")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
