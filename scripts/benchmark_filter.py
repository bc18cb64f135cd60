#!/usr/bin/env python3
"""Benchmarks of the evaluation bench: print one figure per line as ``name: value unit`` (nothing is asserted).

    .venv/bin/python scripts/benchmark_filter.py [--only filter,evaluate,cli,live] [--live-duration-s 30]

Figures
- reference_filter_*: the reference filter alone (21 states, GNSS position and velocity updates) over the
  vehicle drive repeated to just over an hour (4040 s) at 200 Hz with STIM300 errors and 10 Hz GNSS, the
  sample stream computed beforehand; after warm-up, best of 3; also scaled to one hour.
- evaluate_*: ``evaluate`` + ``metrics`` of that run's estimate against its truth (in memory), per hour.
- cli_*: the programs end to end on a 10-minute export (files written and read): inssim_filter and
  inssim_evaluate, wall time of each.
- live_filter_node_*: inssim_filter_node's CPU share while the simulator publishes the vehicle drive in real
  time at 200 Hz (the node in its own process, subscribed over DDS).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from inssim_ros.analysis.evaluation import evaluate, metrics  # noqa: E402
from inssim_ros.analysis.filter_run import (  # noqa: E402
    fixes_in_chunk,
    initial_imu_state,
    run_closed_loop,
    settings_for,
)
from inssim_ros.core.filter.reference_filter import ReferenceFilter  # noqa: E402
from inssim_ros.core.sample_stream import SampleStream  # noqa: E402
from inssim_ros.core.scenario.scenario import load_scenario  # noqa: E402

VEHICLE = ROOT / "config" / "scenarios" / "vehicle.yaml"
HOUR_S = 3600.0
CLOCK_TICKS = 100  # /proc/<pid>/stat units (USER_HZ)


def figure(name: str, value: float, unit: str) -> None:
    """Print one figure."""
    print(f"{name}: {value:.6g} {unit}", flush=True)


def hour_stream() -> SampleStream:
    """The vehicle drive's sensors over one hour (its motion repeated), 200 Hz, STIM300, 10 Hz GNSS."""
    import yaml

    data = yaml.safe_load(VEHICLE.read_text())
    passes = int(np.ceil(HOUR_S / 505.0))
    data["motion"] = [{"repeat": {"count": passes, "motion": data["motion"]}}]
    scenario = load_scenario(VEHICLE)
    from inssim_ros.core.scenario.scenario import parse_scenario

    scenario = replace(parse_scenario(data, source="benchmark"), imu_errors=scenario.imu_errors)
    return SampleStream(scenario)


def bench_filter_and_evaluate(only: set[str]) -> None:
    """reference_filter_* and evaluate_* figures."""
    stream = hour_stream()
    chunks = list(stream.chunks(chunk_size=65536))
    samples = sum(len(c) for c in chunks)
    model, lever = stream.imu_errors, stream.gnss_model.lever_arm_b_m
    settings = settings_for(model, lever, use_velocity=True)
    state = initial_imu_state(stream.truth.initial, model.mounting_rad)
    fixes = [fixes_in_chunk(c.truth.epoch, c.gnss) for c in chunks]
    ReferenceFilter(state, settings, imu_interval_s=1 / stream.imu_rate_hz).run(
        chunks[0].gyro.measured[:10], chunks[0].accel.measured[:10])  # warm-up
    if "filter" in only:
        best = np.inf
        for _ in range(3):
            engine = ReferenceFilter(state, settings, imu_interval_s=1 / stream.imu_rate_hz)
            started = time.perf_counter()
            for chunk, chunk_fixes in zip(chunks, fixes, strict=True):
                engine.run(chunk.gyro.measured, chunk.accel.measured, chunk_fixes)
            best = min(best, time.perf_counter() - started)
        figure("reference_filter_samples", samples, f"IMU samples ({samples / 200:g} s at 200 Hz, 10 Hz GNSS)")
        figure("reference_filter_time_per_hour_200hz", best * 720_000 / samples, "s")
        figure("reference_filter_throughput", samples / best, "IMU samples/s")
    if "evaluate" in only:
        loop = run_closed_loop(stream)
        started = time.perf_counter()
        evaluation = evaluate(loop.truth, loop.estimate)
        metrics(evaluation)
        seconds = time.perf_counter() - started
        figure("evaluate_time_per_hour_200hz", seconds * 720_001 / len(loop.estimate),
               f"s (in memory; {len(loop.estimate)} epochs took {seconds:.3g} s)")


def run(command: list[str]) -> float:
    """Wall time of a program (it must succeed)."""
    started = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - started


def bench_cli() -> None:
    """cli_* figures on the 10-minute vehicle drive."""
    programs = Path(sys.prefix) / "lib" / "inssim_ros"
    with tempfile.TemporaryDirectory() as folder:
        export, estimate, evaluation = Path(folder) / "export", Path(folder) / "filter", Path(folder) / "evaluate"
        run([str(programs / "inssim_export"), str(VEHICLE), "-o", str(export)])
        figure("cli_inssim_filter_vehicle_505s_200hz",
               run([str(programs / "inssim_filter"), str(export), "-o", str(estimate)]), "s (101,000 epochs)")
        figure("cli_inssim_evaluate_vehicle_505s_200hz",
               run([str(programs / "inssim_evaluate"), str(export), str(estimate / "estimate.csv"), "-o",
                    str(evaluation)]), "s")


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def bench_live(duration_s: float) -> None:
    """live_filter_node_* figures."""
    import os

    from inssim_ros.ros.api import ReferenceFilterProcess, SimulatorProcess

    env = {"ROS_DOMAIN_ID": str(40 + os.getpid() % 50), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with (ReferenceFilterProcess(env=env, scenario=str(VEHICLE)) as node,
          SimulatorProcess(env=env, scenario=str(VEHICLE), realtime_factor=1.0, wait_for_subscribers=1)):
        cpu_before, wall_before = cpu_seconds(node.process.pid), time.monotonic()
        time.sleep(duration_s)
        cpu_after, wall_after = cpu_seconds(node.process.pid), time.monotonic()
    figure("live_filter_node_cpu_share_200hz", 100 * (cpu_after - cpu_before) / (wall_after - wall_before),
           f"% of one core ({duration_s:g} s of the vehicle drive in real time)")
    print(f"filter node: {node.output[-1]}")


def main() -> None:
    """Run the benchmarks asked for."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="filter,evaluate,cli,live", help="comma-separated: filter,evaluate,cli,live")
    parser.add_argument("--live-duration-s", type=float, default=30.0)
    args = parser.parse_args()
    only = set(args.only.split(","))
    if only & {"filter", "evaluate"}:
        bench_filter_and_evaluate(only)
    if "cli" in only:
        bench_cli()
    if "live" in only:
        bench_live(args.live_duration_s)


if __name__ == "__main__":
    main()
