"""``inssim_validate``: the thesis' navigation check (section 4.5) end to end.

    inssim_validate [-o OUT] [--scenario FILE] [--force]

The validation drive (``config/scenarios/validation.yaml``: 33 minutes with turns, RTK-grade GNSS with a 60 s
outage every 5 minutes) runs with each IMU preset (pos830, stim300, adis16488) through the reference filter,
in memory (:func:`~inssim_ros.analysis.filter_run.run_closed_loop`); OUT gets ``validation.html`` (a table in
the form of thesis tables 4-11..4-13, our figures beside the thesis' simulated and real-IMU ones, and the
drift in each outage) and ``validation.json`` (every figure of every run).

The figures are the errors inside GNSS outages, between fixes, so a drive given with ``--scenario`` must have a
GNSS receiver, fixes, and at least one outage (``gnss.outages`` or ``gnss.outage_pattern``, a gap of more than
1.5 GNSS periods between fixes); a drive without is refused before anything runs, in one line saying which is
missing. Validating without GNSS would measure pure inertial drift, which is not what the thesis' tables report
(``inssim_filter`` runs any drive, with or without GNSS).
"""

from __future__ import annotations

import html
import json
import math
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from inssim_ros.analysis.evaluation import OUTAGE_GAP_PERIODS, json_safe, metrics
from inssim_ros.cli.common import ArgumentParser, ExitStatus, prepare_output, report, write_folder
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.outputs.html import html_page
from inssim_ros.process import check_signal
from inssim_ros.scratch import OutputExistsError, check_target

if TYPE_CHECKING:
    from inssim_ros.core.scenario.scenario import Scenario

PROGRAM = "inssim_validate"
PRESETS = ("pos830", "stim300", "adis16488")
VALIDATION_SCENARIO = "validation.yaml"
COLUMNS = ("horizontal_rms_m", "vertical_rms_m", "roll_rms_deg", "pitch_rms_deg", "yaw_rms_deg")
# Thesis tables 4-11..4-13 (60 s GNSS outages): horizontal, vertical (m), roll, pitch, yaw (deg), RMS.
# ERR_1: simulated from a discrete trajectory file; ERR_2: simulated from trajectory parameters; ERR_REAL: the IMU.
THESIS_TABLES = {
    "pos830": {"ERR_1": (0.5448, 0.1121, 0.0013, 0.0014, 0.0129), "ERR_2": (0.4903, 0.0843, 0.0015, 0.0014, 0.0152),
               "ERR_REAL": (0.6856, 0.1489, 0.0016, 0.0018, 0.0196)},
    "stim300": {"ERR_1": (7.239, 1.256, 0.033, 0.053, 0.088), "ERR_2": (4.779, 1.257, 0.030, 0.030, 0.063),
                "ERR_REAL": (7.382, 1.984, 0.102, 0.120, 0.173)},
    "adis16488": {"ERR_1": (11.358, 1.668, 0.066, 0.065, 0.250), "ERR_2": (10.085, 1.577, 0.058, 0.068, 0.166),
                  "ERR_REAL": (26.246, 3.588, 0.194, 0.236, 0.485)},
}
THESIS_TABLE_NUMBERS = {"pos830": "4-11", "stim300": "4-12", "adis16488": "4-13"}


class ValidationError(Exception):
    """A drive the validation cannot measure (the message names the scenario file)."""


def check_drive(source: str, scenario: Scenario) -> None:
    """The drive has what the validation measures: a GNSS receiver, fixes, and an outage between them (its
    scripted outages at the receiver's nominal epochs, gaps as :data:`OUTAGE_GAP_PERIODS` define them);
    ScenarioError naming the file and ``gnss`` otherwise."""
    from inssim_ros.core.sensors.fix_states import FixState

    gnss = scenario.gnss
    if gnss is None:
        raise ScenarioError(source, "gnss", "missing: the validation needs a GNSS receiver (its figures are the "
                            "errors inside GNSS outages, thesis section 4.5)")
    duration = scenario.duration_s
    count = math.floor((duration - gnss.latency_s) * gnss.rate_hz * (1.0 + 1e-12))
    epochs = np.arange(1, max(count, 0) + 1) / gnss.rate_hz
    fixes = epochs[~gnss.in_outage(epochs)]
    if all(state.state is FixState.NONE for state in gnss.chain().states):
        fixes = fixes[:0]
    if not fixes.size:
        raise ScenarioError(source, "gnss", f"no GNSS fix in the drive's {duration:g} s (its outages or fix states "
                            "leave none, or the first comes after the end): the validation needs fixes to align "
                            "the filter and outages between them to drift in")
    gaps = np.diff(np.concatenate([[0.0], fixes, [duration]]))
    if not np.any(gaps > OUTAGE_GAP_PERIODS / gnss.rate_hz):
        raise ScenarioError(source, "gnss", "no GNSS outage in the drive: the validation's figures are the errors "
                            "inside outages; give gnss.outages or gnss.outage_pattern (the shipped "
                            f"{VALIDATION_SCENARIO} has a 60 s outage every 5 minutes)")


def run_presets(scenario_path: Path, log) -> dict[str, dict]:
    """Every preset's figures (:func:`~inssim_ros.analysis.evaluation.metrics`) on the scenario."""
    from inssim_ros.analysis.filter_run import run_closed_loop
    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.core.scenario.scenario import load_scenario
    from inssim_ros.core.scenario.sensor_config import parse_imu

    base = load_scenario(scenario_path)
    out = {}
    for grade in PRESETS:
        check_signal()
        _, preset = parse_imu(str(scenario_path), {"rate_hz": base.imu_rate_hz, "grade": grade})
        model = replace(preset, mounting_rad=base.imu_errors.mounting_rad)  # the drive's own mounting
        started = time.perf_counter()
        loop = run_closed_loop(SampleStream(replace(base, imu_errors=model)))
        figures = metrics(loop.evaluation)
        figures["wall_time_s"] = time.perf_counter() - started
        out[grade] = figures
        outage = figures["in_outages"]
        if any(outage[column] is None for column in COLUMNS):
            raise ValidationError(f"{scenario_path}: gnss: with {grade}, no estimate epoch inside a GNSS outage: "
                                  "the validation's figures are the errors inside outages")
        angles = ", ".join(f"{axis} {outage[f'{axis}_rms_deg']:.3g}" for axis in ("roll", "pitch", "yaw"))
        log(f"{grade}: in outages horizontal {outage['horizontal_rms_m']:.4g} m, vertical "
            f"{outage['vertical_rms_m']:.4g} m, {angles} deg RMS ({figures['wall_time_s']:.1f} s)")
    return out


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def page(scenario_path: Path, results: dict[str, dict]) -> str:
    """The HTML page."""
    sections = []
    for grade, figures in results.items():
        head = "<tr><th></th>" + "".join(f"<th>{c}</th>" for c in ("horizontal (m)", "vertical (m)", "roll (deg)",
                                                                    "pitch (deg)", "yaw (deg)")) + "</tr>"
        rows = [("inssim, in outages", [figures["in_outages"][c] for c in COLUMNS]),
                ("inssim, all epochs", [figures["all"][c] for c in COLUMNS])]
        rows += [(f"thesis {name}", list(values)) for name, values in THESIS_TABLES[grade].items()]
        body = "".join(f"<tr><th>{html.escape(name)}</th>" + "".join(f"<td>{_number(v)}</td>" for v in values)
                       + "</tr>" for name, values in rows)
        drifts = "".join(f"<tr><td>{o['start_s']:.0f}</td><td>{o['duration_s']:.0f}</td>"
                         f"<td>{o['horizontal_max_m']:.4g}</td><td>{o['horizontal_end_m']:.4g}</td>"
                         f"<td>{o['vertical_max_m']:.4g}</td></tr>" for o in figures["outages"])
        normalized = ", ".join(f"{k} {_number(v)}" for k, v in figures["normalized_error_rms"].items())
        sections.append(
            f"<h2>{grade} (thesis table {THESIS_TABLE_NUMBERS[grade]})</h2><table id='{grade}'>{head}{body}</table>"
            f"<p>Normalized error (error / 1-sigma, RMS): {html.escape(normalized)}</p>"
            "<table><tr><th>outage start (s)</th><th>duration (s)</th><th>horizontal max (m)</th>"
            f"<th>horizontal at end (m)</th><th>vertical max (m)</th></tr>{drifts}</table>")
    return html_page(
        "inssim validation",
        "<h1>inssim validation: thesis section 4.5</h1>"
        f"<p>Scenario: {html.escape(str(scenario_path))}. Reference filter (21-state error-state EKF), GNSS "
        "position and velocity updates, RMS over the epochs inside the 60 s GNSS outages (the thesis' tables) "
        "and over all epochs. The thesis' drive and filter are its own, so its figures are a scale, not a "
        "target: ERR_1 and ERR_2 are its simulated data (from a trajectory file and from trajectory parameters), "
        f"ERR_REAL the real IMU.</p>{''.join(sections)}")


def build_parser() -> ArgumentParser:
    """The command line."""
    parser = ArgumentParser(prog=PROGRAM, description="The thesis' section 4.5 navigation check: each IMU preset "
                            "through the reference filter on the validation drive, one HTML page.",
                            epilog="The figures are the errors inside GNSS outages: a drive given with --scenario "
                            "needs a GNSS receiver, fixes and at least one outage (gnss.outages or "
                            "gnss.outage_pattern); one without is refused before anything runs.")
    parser.add_argument("-o", "--output", type=Path, default=Path("inssim_validation"), metavar="OUT",
                        help="folder to write (default: inssim_validation)")
    parser.add_argument("--scenario", type=Path, metavar="FILE", help="another drive (default: the shipped "
                        f"{VALIDATION_SCENARIO})")
    parser.add_argument("--force", action="store_true", help="replace an existing OUT written by this program")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    args = build_parser().parse_args(argv)
    from inssim_ros.paths import config_dir

    scenario = args.scenario or config_dir() / "scenarios" / VALIDATION_SCENARIO
    try:
        check_target(args.output, force=args.force, kind="inssim_validate folder", marker="validation.json")
        from inssim_ros.core.scenario.scenario import load_scenario

        check_drive(str(scenario), load_scenario(scenario))
    except (ScenarioError, OutputExistsError) as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    print(f"{PROGRAM}: {scenario}: {', '.join(PRESETS)} through the reference filter", flush=True)
    prepare_output(PROGRAM, args.output)

    def write(folder: Path) -> None:
        results = run_presets(scenario, lambda line: print(f"{PROGRAM}: {line}", flush=True))
        (folder / "validation.json").write_text(json.dumps(json_safe(results), indent=1, allow_nan=False) + "\n",
                                                encoding="utf-8")
        (folder / "validation.html").write_text(page(scenario, results), encoding="utf-8")

    try:
        status, _ = write_folder(PROGRAM, args.output, write)
    except ValidationError as exc:  # the scratch folder is gone: nothing written
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    if status is not None:
        return status
    print(f"wrote {args.output} (validation.html, validation.json)")
    return ExitStatus.OK


if __name__ == "__main__":
    sys.exit(main())
