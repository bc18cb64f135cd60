#!/usr/bin/env python3
"""Compile the package's numba kernels into their on-disk cache once, as the last step of ``make setup``.

A new clone has no compiled kernels: the first program to use them compiles them (about 14 s), and every
program started before the cache is written compiles them too, all at once (a test suite starts dozens).
This runs each kind of kernel once on tiny inputs of the same types (motion segments with sway, sensor
errors, GNSS, a trajectory file's inverse mechanization, the reference filter, the exact truth and the profile's
velocity), so that later processes only
load them (about 0.6 s). Prints how long it took.
"""

from __future__ import annotations

import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = """\
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, grade: stim300, mounting_deg: [0.0, 0.0, 90.0]}
gnss: {rate_hz: 10, lever_arm_m: [0.5, 0.0, -1.0], outages: [{start_s: 1.0, end_s: 1.5}]}
motion:
  - {turn: {duration_s: 1, angle_deg: 10}}
  - {uniform: {duration_s: 1}}
"""


def main() -> None:
    """Run every kind of kernel once."""
    started = time.perf_counter()
    from dataclasses import replace

    import numpy as np

    from inssim_ros.analysis.filter_run import run_closed_loop
    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.core.scenario.scenario import TruthMethod, load_scenario, parse_scenario_text
    from inssim_ros.core.truth.motion import TruthStream

    run_closed_loop(SampleStream(parse_scenario_text(SCENARIO)))
    for path in (ROOT / "config" / "trajectories" / "projectile.yaml", ROOT / "config" / "scenarios" / "ship.yaml"):
        next(SampleStream(load_scenario(path)).chunks(chunk_size=8))
    exact = replace(load_scenario(ROOT / "config" / "scenarios" / "ship.yaml"), truth_method=TruthMethod.EXACT)
    next(SampleStream(exact).chunks(chunk_size=8))
    TruthStream(exact).profile_velocity_n(np.zeros(1))
    print(f"compiled kernels cached in {time.perf_counter() - started:.1f} s", flush=True)


if __name__ == "__main__":
    main()
