#!/usr/bin/env python3
"""Live benchmark: inssim_node with a subscriber in another process (this one).

    .venv/bin/python scripts/benchmark_live.py [--duration-s 60] [--only realtime|fast]

Prints ``name: value unit`` lines (nothing is asserted).

- realtime: 1 kHz IMU and truth, 10 Hz GNSS, realtime_factor 1: messages received / expected per topic; the
  lateness of each IMU message at the subscriber against its scheduled wall time (stamps are the schedule), so
  it includes the DDS transport; the node's own lateness against its schedule and its CPU share; and, for
  scale, the lateness of a bare Python loop sleeping to the same 1 ms schedule on this machine.
- fast: realtime_factor 0, a 60 s drive at 200 Hz IMU and truth, 10 Hz GNSS, one reliable keep-last-10
  subscriber (rclpy's EventsExecutor): the speed-up over real time and the samples lost, paced by acknowledged
  windows (the default, 5 epochs; and 10) and by the subscriber's progress (``pace_topic``, reported every 5
  IMU samples, 5 epochs ahead).
Targets (issue 12): real time p99 <= 0.5 ms, max <= 5 ms; fast >= 20x, nothing lost.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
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


FAST_SCENARIO = """\
seed: 8
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: mid, rate_hz: 10, lever_arm_m: [0.8, 0.0, -1.2]}
motion:
  - {repeat: {count: 2, motion: [{turn: {duration_s: 15, angle_deg: 90}}, [1, 15, 0, 0]]}}
"""


def bare_sleep_lateness(count: int = 20_000) -> np.ndarray:
    """Lateness (ms) of a Python loop sleeping to a 1 ms schedule: what this machine gives any program."""
    start, lateness = time.monotonic(), []
    for k in range(1, count):
        due = start + k * 1e-3
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        lateness.append(time.monotonic() - due)
    return np.array(lateness) * 1e3


def fast(env: dict[str, str], label: str, **parameters: object) -> None:
    """One realtime_factor 0 run of the 60 s drive; the speed-up and what was lost."""
    progress = parameters.get("pace_topic")
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "fast.yaml"
        scenario.write_text(FAST_SCENARIO)
        collector = Collector(env, raw=True, depth=10, events=True, progress_topic=progress, progress_every=5)
        with SimulatorProcess(env=env, scenario=str(scenario), realtime_factor=0.0, wait_for_subscribers=1,
                              **parameters) as simulator:
            collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=600)
            collector.drain()
            simulator.wait(10)
        collector.close()
    summary = next((line for line in simulator.output if ": done:" in line), "")
    wall_s = float(summary.rsplit(" in ", 1)[1].split()[0])
    expected = {"imu": 12_000, "truth": 12_000, "fix": 600, "vel": 600}
    lost = sum(count - len(collector.received[name]) for name, count in expected.items())
    if lost:
        print(f"  ({label}: received " + ", ".join(f"{n} {len(collector.received[n])}" for n in expected) + ")")
    figure(f"fast_{label}_speedup", 60.0 / wall_s, "x real time")
    figure(f"fast_{label}_lost", lost, f"of {sum(expected.values())} messages")


def realtime(env: dict[str, str], duration_s: float) -> None:
    """The 1 kHz real-time run."""
    with tempfile.TemporaryDirectory() as tmp:
        scenario = scenario_file(Path(tmp), duration_s)
        # bytes (the subscriber only reads the stamps), rclpy's EventsExecutor: 2000 messages a second for 10 minutes
        # outrun the SingleThreadedExecutor, whose backlog would then be measured as transport lateness
        collector = Collector(env, raw=True, events=True)
        with SimulatorProcess(env=env, scenario=str(scenario), wait_for_subscribers=1) as simulator:
            collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=duration_s * 3 + 60)
            collector.drain()
            simulator.wait(10)
        collector.close()
    duration = max(duration_s, 31.0)
    expected = {"imu": round(duration * 1000), "fix": round(duration * 10), "vel": round(duration * 10),
                "truth": round(duration * 1000)}
    for name, count in expected.items():
        figure(f"received_{name}", len(collector.received[name]), f"of {count}")
    lateness = np.array([received - stamp_ns(msg) for received, msg in collector.received["imu"]]) * 1e-6
    for label, q in (("p50", 50), ("p99", 99)):
        figure(f"subscriber_lateness_{label}", float(np.percentile(lateness, q)), "ms")
    figure("subscriber_lateness_max", float(lateness.max()), "ms")
    first_imu_ns = collector.received["imu"][0][0]
    figure("first_imu_after_publishing_line", (first_imu_ns - simulator.ready_time_ns) * 1e-9,
           "s (with wait_for_subscribers 1: discovery and the 0.5 s settling included)")
    summary = next((line for line in simulator.output if ": done:" in line), "")
    print(f"node summary: {summary}")
    if "cpu" in summary:
        figure("node_cpu_share", float(summary.rsplit("(", 1)[1].rstrip("%)")), "% of one core")
    bare = bare_sleep_lateness()
    figure("bare_sleep_loop_lateness_p99", float(np.percentile(bare, 99)), "ms (this machine's floor)")
    figure("bare_sleep_loop_lateness_max", float(bare.max()), "ms")


def main() -> None:
    """Run the benchmarks and report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0, help="of the real-time run")
    parser.add_argument("--only", choices=["realtime", "fast"])
    args = parser.parse_args()
    env = {"ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "77"), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    if args.only != "fast":
        realtime(env, args.duration_s)
    if args.only != "realtime":
        fast(env, "acknowledged_window5")
        fast(env, "acknowledged_window10", ack_window=10)
        fast(env, "progress", pace_topic="/benchmark/progress", ack_window=5)


if __name__ == "__main__":
    main()
