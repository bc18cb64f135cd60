#!/usr/bin/env python3
"""Live benchmark: inssim_node and its subscribers, each in its own process (test/live_peer.py), over DDS.

    .venv/bin/python scripts/benchmark_live.py [--only realtime|idle|paced|acknowledged] [--duration-s 60]
                                               [--domain-id 216]

Prints ``name: value unit`` lines, each run's figures and a one-line summary per case (nothing is asserted). The
scenario is a drive of a 200 Hz STIM300 IMU with a 10 Hz mid-grade receiver, no GNSS outage (so 200 IMU and truth
messages, 10 fixes and 10 velocities per simulated second), except in the idle case (1 kHz IMU and truth).

- realtime: ``realtime_factor: 1``, 30 s, with two busy loops (``python -c "while True: pass"``) occupying both
  cores for each run: what a reliable keep-last-10 subscriber of every topic (SingleThreadedExecutor, rclpy's
  default) receives, the lateness of its IMU samples (receive wall time minus the header stamp, which is the
  schedule: ``start_time`` unset), the first sample's, and the node's own summary (its lateness against the
  schedule, the first epoch's). 5 runs.
- idle: the same figures at 1 kHz IMU and truth (the subscriber on the EventsExecutor: 2000 messages a second),
  ``--duration-s`` (60 s), on an idle machine, and, for scale, the lateness of a bare Python loop sleeping to the
  same 1 ms schedule (this machine's floor). 1 run.
- paced: ``realtime_factor: 0``, ``pace_topic: /inssim/progress``, ``ack_window: 50``, 60 s: a filter-like consumer
  (EventsExecutor, IMU depth 100 + fix + vel, ``report_progress`` every 5th IMU sample): speed-up over real time
  (60 s / the node's wall time) and samples lost, 5 runs; the same with a recorder of every topic beside it
  (depth 20000, 1 ms of work per IMU message, SingleThreadedExecutor), 5 runs; the consumer also taking the truth
  (every topic depth 100), 3 runs. The subscribers' CPU time while taking the data is printed beside the pace.
- acknowledged: ``realtime_factor: 0`` (acknowledged windows of 5, the default), 60 s: a depth-10 subscriber of
  every topic doing nothing (SingleThreadedExecutor), 5 runs; the same with the EventsExecutor, 2 runs; a KEEP_ALL
  subscriber working 300 us on every message, 1 run.
Targets: real time under load whole in 5 of 5 with the first sample on time; paced >= 20x, lossless, and unchanged
with the recorder; acknowledged depth-10 whole at >= 3x; KEEP_ALL with 300 us whole.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from ros_support import PeerProcess, drive_scenario  # noqa: E402

from inssim_ros.ros.api import SimulatorProcess  # noqa: E402
from inssim_ros.ros.progress import PROGRESS_TOPIC  # noqa: E402

SECTIONS = ("realtime", "idle", "paced", "acknowledged")
TOPICS = ("imu", "fix", "vel", "truth")
# Outside the tests' domains (1..200, test/ros_support.py) and the default 0: a test run beside this one cannot
# meet it (a second simulator on the same topics would be refused).
DEFAULT_DOMAIN_ID = 216
BUSY_LOOP = [sys.executable, "-c", "while True: pass"]
RUN_TIMEOUT_S = 600.0
CPU_PATTERN = re.compile(r"cpu ([\d.]+) s in ([\d.]+) s \((\d+)%\)")
LATENESS_PATTERN = re.compile(r"lateness p50 (-?[\d.]+) ms, p99 (-?[\d.]+) ms, max (-?[\d.]+) ms, first (-?[\d.]+) ms")

CONSUMER = ("--events", "--imu-depth", "100", "--pace-topic", PROGRESS_TOPIC, "--report-every", "5")
RECORDER = ("--depth", "20000", "--work-us", "1000", "--work-topics", "imu")
PACED = {"realtime_factor": 0.0, "pace_topic": PROGRESS_TOPIC, "ack_window": 50}


def figure(name: str, value: float, unit: str = "") -> None:
    """Print one figure."""
    print(f"{name}: {value:.6g} {unit}".rstrip(), flush=True)


def load_average() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " ".join(f"{load:.2f}" for load in os.getloadavg())


def section(title: str) -> None:
    """A section's header line, with the load average before it."""
    print(f"\n== {title} (load average before: {load_average()})", flush=True)


def expected_counts(seconds: float, imu_rate_hz: int) -> dict[str, int]:
    """Messages per topic of a run without GNSS outage (truth at the IMU rate)."""
    return {"imu": round(seconds * imu_rate_hz), "fix": round(seconds * 10), "vel": round(seconds * 10),
            "truth": round(seconds * imu_rate_hz)}


def idle_scenario(directory: Path, duration_s: float) -> tuple[Path, float]:
    """The vehicle scenario's start (parked, then driving) at 1 kHz with 10 Hz GNSS; its file and its length."""
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "vehicle.yaml").read_text())
    data["imu"]["rate_hz"] = 1000
    data["gnss"]["rate_hz"] = 10
    data["motion"] = [[1, 10, 0, 0], {"speed_to": {"duration_s": 10, "speed_mps": 12}},
                      {"turn": {"duration_s": 10, "angle_deg": 90}}, [1, max(duration_s - 30, 1), 0, 0]]
    path = directory / "idle.yaml"
    path.write_text(yaml.safe_dump(data))
    return path, max(duration_s, 31.0)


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


@dataclass
class Run:
    """One run: the node's exit status and summary line, and each subscriber's summary (test/live_peer.py)."""

    status: int | None = None
    summary: str = ""
    peers: dict[str, dict] = field(default_factory=dict)
    peer_done_after_node_s: dict[str, float] = field(default_factory=dict)
    error: str = ""

    @property
    def wall_s(self) -> float | None:
        """The node's publishing wall time, from its summary line."""
        match = CPU_PATTERN.search(self.summary)
        return float(match[2]) if match else None

    @property
    def cpu_s(self) -> float | None:
        """The node's publishing CPU time."""
        match = CPU_PATTERN.search(self.summary)
        return float(match[1]) if match else None


def busy_loops(count: int) -> contextlib.ExitStack:
    """``count`` busy-loop processes, killed (by their own handles) when the stack closes."""
    stack = contextlib.ExitStack()
    for _ in range(count):
        process = subprocess.Popen(BUSY_LOOP)

        def end(process: subprocess.Popen = process) -> None:
            process.kill()
            process.wait()
        stack.callback(end)
    return stack


def live_run(env: dict[str, str], scenario: Path, peers: dict[str, Sequence[str]], *, loops: int = 0,
             **parameters: object) -> Run:
    """Start the subscribers, then the node (waiting for them all), let it run to the end; what each reported."""
    run = Run()
    try:
        with busy_loops(loops), contextlib.ExitStack() as stack:
            processes = {name: stack.enter_context(PeerProcess(env, "--name", name, *arguments))
                         for name, arguments in peers.items()}
            with SimulatorProcess(env=env, scenario=str(scenario), wait_for_subscribers=len(processes),
                                  **parameters) as simulator:
                run.status = simulator.wait(RUN_TIMEOUT_S)
            ended = time.monotonic()
            run.summary = next((line for line in reversed(simulator.output) if ": done:" in line),
                               simulator.output[-1] if simulator.output else "")
            for name, process in processes.items():
                try:
                    run.peers[name] = process.result(RUN_TIMEOUT_S)
                    run.peer_done_after_node_s[name] = time.monotonic() - ended
                except (AssertionError, subprocess.TimeoutExpired, ValueError) as exc:
                    run.error += f"{name} failed: {str(exc).strip()[-500:]}; "
    except Exception as exc:  # a benchmark reports a failed run and goes on
        run.error += f"{type(exc).__name__}: {str(exc).strip()[-800:]}"
    return run


def counts(peer: dict, expected: dict[str, int], prefix: str) -> int:
    """Print a subscriber's counts per topic (and whether in order); the samples it lost."""
    lost = 0
    for topic in expected:
        if topic not in peer:
            continue
        got = peer[topic]["count"]
        lost += max(expected[topic] - got, 0)
        order = "" if peer[topic]["increasing"] else " (NOT in order)"
        figure(f"{prefix}_received_{topic}", got, f"of {expected[topic]}{order}")
    figure(f"{prefix}_lost", lost, "messages")
    if "cpu_taking_s" in peer:
        figure(f"{prefix}_subscriber_cpu", peer["cpu_taking_s"], "s (the subscriber process, while taking the data)")
    return lost


def whole(peer: dict | None, expected: dict[str, int], topics: Sequence[str]) -> bool:
    """Every message of each topic, once, in order."""
    return peer is not None and all(peer[t]["count"] == expected[t] and peer[t]["increasing"] for t in topics)


def lateness(peer: dict, prefix: str) -> None:
    """The subscriber's IMU lateness figures."""
    imu = peer["imu"]
    if "lateness_p50_ms" not in imu:
        return
    figure(f"{prefix}_lateness_first", imu["lateness_first_ms"], "ms (first IMU sample, receive time - stamp)")
    figure(f"{prefix}_lateness_p50", imu["lateness_p50_ms"], "ms")
    figure(f"{prefix}_lateness_p99", imu["lateness_p99_ms"], "ms")
    figure(f"{prefix}_lateness_max", imu["lateness_max_ms"], "ms")


def node_figures(run: Run, prefix: str, *, speedup_of_s: float | None = None) -> None:
    """The node's exit status, summary line and the figures in it."""
    figure(f"{prefix}_node_exit_status", -1 if run.status is None else run.status)
    print(f"{prefix}_node_summary: {run.summary}", flush=True)
    match = LATENESS_PATTERN.search(run.summary)
    if match:
        for label, value in zip(("p50", "p99", "max", "first"), match.groups(), strict=True):
            figure(f"{prefix}_node_lateness_{label}", float(value),
                   "ms (first epoch, against its schedule)" if label == "first" else "ms (against the schedule)")
    if run.cpu_s is not None:
        figure(f"{prefix}_node_cpu", run.cpu_s, f"s in {run.wall_s:g} s")
    if speedup_of_s is not None and run.wall_s:
        figure(f"{prefix}_speedup", speedup_of_s / run.wall_s, "x real time")
    if run.error:
        print(f"{prefix}_error: {run.error}", flush=True)


def spread(values: Sequence[float]) -> str:
    """min / median / max of some figures."""
    if not values:
        return "n/a"
    return f"{min(values):.3g} / {statistics.median(values):.3g} / {max(values):.3g}"


def realtime_case(env: dict[str, str], case: str, scenario: Path, seconds: float, imu_rate_hz: int, runs: int,
                  peer: Sequence[str], loops: int) -> None:
    """Real time: each run's counts, the subscriber's lateness and the node's; a summary line."""
    expected = expected_counts(seconds, imu_rate_hz)
    results = []
    for k in range(1, runs + 1):
        run = live_run(env, scenario, {"subscriber": peer}, loops=loops, realtime_factor=1.0)
        taken = run.peers.get("subscriber")
        if taken:
            counts(taken, expected, f"{case}_{k}")
            lateness(taken, f"{case}_{k}")
        node_figures(run, f"{case}_{k}")
        results.append(taken)
    good = [t for t in results if whole(t, expected, TOPICS)]
    firsts = [t["imu"]["lateness_first_ms"] for t in results if t and "lateness_first_ms" in t["imu"]]
    p99s = [t["imu"]["lateness_p99_ms"] for t in results if t and "lateness_p99_ms" in t["imu"]]
    maxima = [t["imu"]["lateness_max_ms"] for t in results if t and "lateness_max_ms" in t["imu"]]
    print(f"{case}: {len(good)} of {runs} runs lossless (every topic whole, in order); first sample lateness "
          f"min/median/max {spread(firsts)} ms; subscriber p99 {spread(p99s)} ms; max {spread(maxima)} ms",
          flush=True)


def realtime(env: dict[str, str], directory: Path) -> None:
    """Section 1: real time at 200 Hz with both cores busy."""
    section("realtime: realtime_factor 1, 200 Hz IMU and truth, 10 Hz GNSS, 30 s, two busy loops "
            f"({' '.join(BUSY_LOOP[1:])!r}, started before and killed after each run)")
    scenario = directory / "drive30.yaml"
    scenario.write_text(drive_scenario(30))
    print("subscriber: test/live_peer.py, reliable keep-last 10 on every topic, SingleThreadedExecutor (rclpy's "
          "default), deserializing")
    realtime_case(env, "realtime_load", scenario, 30, 200, 5, ("--depth", "10"), loops=2)


def idle(env: dict[str, str], directory: Path, duration_s: float) -> None:
    """Section 2: real time at 1 kHz on an idle machine; the bare sleep loop's floor."""
    scenario, seconds = idle_scenario(directory, duration_s)
    section(f"idle: realtime_factor 1, 1 kHz IMU and truth, 10 Hz GNSS, {seconds:g} s, nothing else running")
    print("subscriber: test/live_peer.py, reliable keep-last 10 on every topic, EventsExecutor (2000 messages a "
          "second), deserializing")
    realtime_case(env, "realtime_idle_1khz", scenario, seconds, 1000, 1, ("--depth", "10", "--events"), loops=0)
    bare = bare_sleep_lateness()
    figure("bare_sleep_loop_lateness_p50", float(np.percentile(bare, 50)), "ms (this machine's floor, 1 ms schedule)")
    figure("bare_sleep_loop_lateness_p99", float(np.percentile(bare, 99)), "ms")
    figure("bare_sleep_loop_lateness_max", float(bare.max()), "ms")


def paced(env: dict[str, str], directory: Path) -> None:
    """Section 3: paced by the consumer's progress; with a slow recorder beside it; the consumer taking the truth."""
    section("paced: realtime_factor 0, pace_topic /inssim/progress, ack_window 50, 60 s at 200 Hz")
    scenario = directory / "drive60.yaml"
    scenario.write_text(drive_scenario(60))
    expected = expected_counts(60, 200)
    print("consumer: test/live_peer.py --events --imu-depth 100 (fix, vel: depth 10), report_progress every 5th "
          "IMU sample")

    consumer = (*CONSUMER, "--topics", "imu", "fix", "vel")
    repeated_runs(env, scenario, "paced", 5, ("consumer", consumer), ("imu", "fix", "vel"), **PACED)

    print("\nrecorder beside it: test/live_peer.py --depth 20000 --work-us 1000 --work-topics imu "
          "(every topic, SingleThreadedExecutor, deserializing)")
    speedups, lossless, clean, recorded_whole = [], 0, 0, 0
    for k in range(1, 6):
        run = live_run(env, scenario, {"consumer": consumer, "recorder": RECORDER}, **PACED)
        prefix = f"paced_with_recorder_{k}"
        taken, recorder = run.peers.get("consumer"), run.peers.get("recorder")
        if taken:
            counts(taken, {t: expected[t] for t in ("imu", "fix", "vel")}, f"{prefix}_consumer")
        if recorder:
            counts(recorder, expected, f"{prefix}_recorder")
            figure(f"{prefix}_recorder_done_after_node", run.peer_done_after_node_s["recorder"],
                   "s (taking its queue after the node ended)")
        node_figures(run, prefix, speedup_of_s=60.0)
        clean += run.status == 0
        lossless += whole(taken, expected, ("imu", "fix", "vel"))
        recorded_whole += whole(recorder, expected, TOPICS)
        speedups += [60.0 / run.wall_s] if run.wall_s else []
    print(f"paced_with_recorder: node exit 0 in {clean} of 5; consumer lossless in {lossless} of 5; recorder whole "
          f"in {recorded_whole} of 5; speed-up min/median/max {spread(speedups)} x", flush=True)

    # Every topic the consumer takes needs a queue for ack_window (50) epochs of it: the node runs that far ahead of
    # the IMU progress it reports, on every topic (a depth-10 truth queue loses 5-7 % here).
    print("\nconsumer also taking the truth odometry (every topic depth 100: at least ack_window epochs of each; the "
          "same settings otherwise)")
    with_truth = (*CONSUMER, "--depth", "100", "--topics", *TOPICS)
    repeated_runs(env, scenario, "paced_with_truth", 3, ("consumer", with_truth), TOPICS, **PACED)


def repeated_runs(env: dict[str, str], scenario: Path, case: str, runs: int, peer: tuple[str, Sequence[str]],
                  topics: Sequence[str], **node_parameters: object) -> None:
    """``runs`` runs of the 60 s scenario with one subscriber (``peer``: its name and arguments) taking ``topics``:
    counts, lost, node figures and speed-up per run; a summary line."""
    expected = expected_counts(60, 200)
    name, arguments = peer
    speedups, lossless = [], 0
    for k in range(1, runs + 1):
        run = live_run(env, scenario, {name: arguments}, **node_parameters)
        taken = run.peers.get(name)
        if taken:
            counts(taken, {t: expected[t] for t in topics}, f"{case}_{k}")
        node_figures(run, f"{case}_{k}", speedup_of_s=60.0)
        lossless += whole(taken, expected, topics)
        speedups += [60.0 / run.wall_s] if run.wall_s else []
    print(f"{case}: {lossless} of {runs} runs lossless; speed-up min/median/max {spread(speedups)} x", flush=True)


def acknowledged_case(env: dict[str, str], scenario: Path, case: str, runs: int, peer: Sequence[str]) -> None:
    """Acknowledged windows (the default pace of realtime_factor 0), every topic taken."""
    repeated_runs(env, scenario, case, runs, ("subscriber", peer), TOPICS, realtime_factor=0.0)


def acknowledged(env: dict[str, str], directory: Path) -> None:
    """Section 4: acknowledged windows of 5 (realtime_factor 0, the default ack_window)."""
    section("acknowledged: realtime_factor 0 (acknowledged windows of 5), 60 s at 200 Hz")
    scenario = directory / "drive60.yaml"
    scenario.write_text(drive_scenario(60))
    print("subscriber: test/live_peer.py, reliable keep-last 10 on every topic, doing nothing, "
          "SingleThreadedExecutor, deserializing")
    acknowledged_case(env, scenario, "acknowledged_depth10", 5, ("--depth", "10"))
    print("\nthe same with the EventsExecutor")
    acknowledged_case(env, scenario, "acknowledged_depth10_events", 2, ("--depth", "10", "--events"))
    print("\nKEEP_ALL subscriber of every topic, 300 us of busy work per message, SingleThreadedExecutor")
    acknowledged_case(env, scenario, "acknowledged_keep_all_300us", 1, ("--keep-all", "--work-us", "300"))


def machine() -> None:
    """What this machine is."""
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() else ""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"machine: {platform.node()}, {platform.system()} {platform.release()}, {model}", flush=True)
    figure("cores", os.cpu_count() or 0, f"({usable} usable by this process)")
    print(f"load average: {load_average()} (1, 5, 15 min)")
    print(f"python: {platform.python_version()}; RMW: {os.environ.get('RMW_IMPLEMENTATION', 'default (Fast DDS)')}")


def main() -> None:
    """Run the benchmarks and report."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0, help="of the idle (1 kHz) real-time run")
    parser.add_argument("--only", choices=SECTIONS, help="run only this section (default: all)")
    parser.add_argument("--domain-id", type=int, default=DEFAULT_DOMAIN_ID, help="ROS_DOMAIN_ID of every process")
    args = parser.parse_args()
    env = {"ROS_DOMAIN_ID": str(args.domain_id), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    began = time.monotonic()
    machine()
    print(f"ROS_DOMAIN_ID {args.domain_id}, discovery on this machine only", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        if args.only in (None, "realtime"):
            realtime(env, directory)
        if args.only in (None, "idle"):
            idle(env, directory, args.duration_s)
        if args.only in (None, "paced"):
            paced(env, directory)
        if args.only in (None, "acknowledged"):
            acknowledged(env, directory)
    print(f"\nload average at the end: {load_average()}")
    figure("total_wall_time", time.monotonic() - began, "s")


if __name__ == "__main__":
    main()
