#!/usr/bin/env python3
"""The reference filter's vehicle aiding during GNSS outages: print one figure per line (nothing is asserted).

    .venv/bin/python scripts/benchmark_aiding.py [--seed 1]

The shipped vehicle drive (STIM300 at 200 Hz, mid-grade 10 Hz GNSS) with 60 s outages every 150 s from 90 s
(three outages, all while the car moves), a wheel odometer at 50 Hz (contact point [-1.2, 0.8, 0.4] m, 0.02 m/s
noise; ``calibrated``: no scale-factor error; ``wheel_speed``: that preset's 0.3 % scale-factor draw, which the
filter does not estimate) and a dual-antenna heading (1.2 m baseline, 0.2 deg). The filter runs with GNSS alone
(the IMU alone through the outages), then adding the NHC, the odometer and NHC, and those with the heading. Per
configuration: each outage's largest horizontal error, their mean, and the horizontal RMS outside the outages.
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from inssim_ros.analysis.evaluation import outage_drifts  # noqa: E402
from inssim_ros.analysis.filter_run import AidingChoice, run_closed_loop  # noqa: E402
from inssim_ros.core.sample_stream import SampleStream  # noqa: E402
from inssim_ros.core.scenario.scenario import parse_scenario  # noqa: E402

CHOICES = {"gnss_only": AidingChoice(), "nhc": AidingChoice(nhc=True),
           "odometer_nhc": AidingChoice(odometer=True, nhc=True),
           "odometer_nhc_heading": AidingChoice(odometer=True, nhc=True, heading=True)}
ODOMETERS = {"calibrated": {"noise_mps": 0.02}, "wheel_speed": {"grade": "wheel_speed"}}


def aided_drive(seed: int, odometer: dict):
    """vehicle.yaml with the outages, the odometer and the heading of the module docstring."""
    path = ROOT / "config" / "scenarios" / "vehicle.yaml"
    document = copy.deepcopy(yaml.safe_load(path.read_text()))
    document["seed"] = seed
    document["gnss"].update({"outage_pattern": {"period_s": 150, "duration_s": 60, "first_start_s": 90},
                             "heading": {"baseline_m": [1.2, 0.0, 0.0], "std_deg": 0.2}})
    document["odometer"] = {**odometer, "rate_hz": 50, "lever_arm_m": [-1.2, 0.8, 0.4]}
    return parse_scenario(document, source=str(path))


def main() -> int:
    """Run every configuration and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    for odometer_name, odometer in ODOMETERS.items():
        scenario = aided_drive(args.seed, odometer)
        for name, choice in CHOICES.items():
            if odometer_name != "calibrated" and not choice.odometer:
                continue  # the same run as with the calibrated odometer
            label = name if not choice.odometer else f"{name}_{odometer_name}"
            evaluation = run_closed_loop(SampleStream(scenario), aiding=choice).evaluation
            drifts = outage_drifts(evaluation)
            outside = np.ones(len(evaluation.time_s), dtype=bool)
            for drift in drifts:
                outside &= ~((evaluation.time_s > drift["start_s"]) & (evaluation.time_s < drift["end_s"]))
            peaks = [d["horizontal_max_m"] for d in drifts]
            print(f"{label}_outage_horizontal_max_m: {' '.join(f'{p:.3f}' for p in peaks)}")
            print(f"{label}_outage_horizontal_max_mean_m: {np.mean(peaks):.3f}")
            print(f"{label}_horizontal_rms_outside_outages_m: "
                  f"{np.sqrt(np.nanmean(evaluation.horizontal_error_m[outside] ** 2)):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
