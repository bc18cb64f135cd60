#!/usr/bin/env python3
"""Live benchmark: inssim_node at 1 kHz IMU and 10 Hz GNSS, a subscriber in another process (this one).

    .venv/bin/python scripts/benchmark_live.py [--duration-s 60]

Prints ``name: value unit`` lines (nothing is asserted): messages received / expected per topic; the
lateness of each IMU message at the subscriber against its scheduled wall time (stamps are the schedule:
start_time is the wall clock at start and realtime_factor 1), so it includes the DDS transport; the
node's own lateness against its schedule and its CPU share (from its summary line).
Targets (issue 5): 0 lost, p99 <= 1 ms, <= 30% of one core.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from ros_support import Collector, stamp_ns  # noqa: E402

from inssim_ros.ros.api import SimulatorProcess  # noqa: E402


def figure(name: str, value: float, unit: str) -> None:
    """Print one figure."""
    print(f"{name}: {value:.6g} {unit}", flush=True)


def scenario_file(directory: Path, duration_s: float) -> Path:
    """The vehicle scenario's first ``duration_s`` (a parked start, then driving) at 1 kHz with 10 Hz GNSS."""
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "vehicle.yaml").read_text())
    data["imu"]["rate_hz"] = 1000
    data["gnss"]["rate_hz"] = 10
    data["motion"] = [[1, 10, 0, 0], {"speed_to": {"duration_s": 10, "speed_mps": 12}},
                      {"turn": {"duration_s": 10, "angle_deg": 90}}, [1, max(duration_s - 30, 1), 0, 0]]
    path = directory / "live.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def main() -> None:
    """Run the node for the duration and report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0)
    args = parser.parse_args()
    env = {"ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    with tempfile.TemporaryDirectory() as tmp:
        scenario = scenario_file(Path(tmp), args.duration_s)
        collector = Collector(env, raw=True)  # bytes: the subscriber only reads the stamps
        with SimulatorProcess(env=env, scenario=str(scenario), wait_for_subscribers=1) as simulator:
            collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=args.duration_s * 3 + 60)
            collector.drain()
            simulator.wait(10)
        collector.close()
    duration = max(args.duration_s, 31.0)
    expected = {"imu": round(duration * 1000), "fix": round(duration * 10), "vel": round(duration * 10),
                "truth": round(duration * 1000)}
    for name, count in expected.items():
        figure(f"received_{name}", len(collector.received[name]), f"of {count}")
    lateness = np.array([received - stamp_ns(msg) for received, msg in collector.received["imu"]]) * 1e-6
    for label, q in (("p50", 50), ("p99", 99)):
        figure(f"subscriber_lateness_{label}", float(np.percentile(lateness, q)), "ms")
    figure("subscriber_lateness_max", float(lateness.max()), "ms")
    summary = next((line for line in simulator.output if ": done:" in line), "")
    print(f"node summary: {summary}")
    if "cpu" in summary:
        figure("node_cpu_share", float(summary.rsplit("(", 1)[1].rstrip("%)")), "% of one core")


if __name__ == "__main__":
    main()
