#!/usr/bin/env python3
"""Benchmarks: print one figure per line as ``name: value unit`` (nothing is asserted).

    python scripts/benchmark.py [--e2e] [--long]        (or: make bench)

Figures
- jit_compile_cold / jit_load_cached: first use of the kernels in a new process,
  with an empty numba cache and then with the cache it left behind.
- truth_*: truth + true IMU of a 1 h, 200 Hz vehicle scenario (720,000 samples),
  consumed as a stream, after warm-up; best of 5 (the machine jitters by +-20%).
- pipeline_*: the full sample stream of the same hour: truth, STIM300 errors (white noise, Gauss-Markov
  bias, turn-on constants) and a 10 Hz GNSS with lever arm (the shipped vehicle scenario's sensors).
- mechanization_*: the forward mechanization alone over the same increments.
- inverse_*: the same hour's truth fed back as a trajectory (in memory, so file
  parsing is not timed): exact inverse mechanization at 200 Hz (the rows are the
  epochs), and from the same trajectory decimated to 10 Hz (splines to 200 Hz).
- bag_*: that hour (STIM300, truth at 200 Hz, GNSS at 10 Hz) written as an MCAP bag by write_bag
  (720,000 IMU + 720,000 truth + 36,000 x 2 GNSS messages); one run, from a warm process.
- e2e_*: what a user sees: the installed programs on that hour as a scenario file, wall time of the whole
  process (start, kernels loaded, every file written and closed), best of 3, and its peak RSS:
  inssim_export (CSV; Parquet), inssim_bag (MCAP; zstd chunks), inssim_report on the bag; e2e_startup is
  inssim_export of a 1 s scenario (the fixed cost inside every figure). ``--long`` adds a 6 h export
  against the 1 h one (time per hour and peak RSS: memory stays flat).
- closed_loop_*: a 10 min straight run and a 3 deg/s circle against an
  independent DOP853 integration of the same motion (position error, m).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from inssim_ros.core.nav.mechanization import Mechanizer  # noqa: E402
from inssim_ros.core.sample_stream import SampleStream  # noqa: E402
from inssim_ros.core.scenario.scenario import Scenario, load_scenario, parse_scenario  # noqa: E402
from inssim_ros.core.scenario.trajectory_file import TrajectoryData  # noqa: E402
from inssim_ros.core.truth.inverse import TrajectoryTruthStream  # noqa: E402
from inssim_ros.core.truth.motion import TruthChunk, TruthStream  # noqa: E402

HOUR_S = 3600.0
REPEATS = 5
COLD_START_SNIPPET = (
    "import time; t0 = time.perf_counter();"
    "from inssim_ros.core.scenario.scenario import parse_scenario;"
    "from inssim_ros.core.truth.motion import TruthStream;"
    "s = parse_scenario({'initial': dict(lat_deg=30.0, lon_deg=114.0, h_m=0.0, speed_mps=1.0, roll_deg=0.0,"
    " pitch_deg=0.0, yaw_deg=0.0), 'imu': {'rate_hz': 100}, 'motion': [[7, 1, 0, 10]]});"
    "list(TruthStream(s).chunks()); print(time.perf_counter() - t0)"
)


def figure(name: str, value: float, unit: str) -> None:
    """Print one figure."""
    print(f"{name}: {value:.6g} {unit}", flush=True)


def first_use_seconds(cache_dir: str) -> float:
    """Seconds from import to the first chunk in a fresh process using ``cache_dir``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", COLD_START_SNIPPET], env=env, check=True, capture_output=True,
                         text=True)
    return float(out.stdout.strip())


def hour_long_vehicle():
    """The shipped vehicle drive, repeated and padded to exactly one hour."""
    vehicle = load_scenario(ROOT / "config" / "scenarios" / "vehicle.yaml")
    passes = int(HOUR_S // vehicle.profile.duration_s)
    padding_s = HOUR_S - passes * vehicle.profile.duration_s
    import yaml

    data = yaml.safe_load((ROOT / "config" / "scenarios" / "vehicle.yaml").read_text())
    data["motion"] = [{"repeat": {"count": passes, "motion": data["motion"]}}, [1, padding_s, 0, 0]]
    return parse_scenario(data, source="vehicle x1h")


def best_of(repeats: int, run) -> float:
    """Shortest wall time of ``run()`` over ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return min(times)


def as_trajectory(stream: TruthStream, chunk: TruthChunk, every: int) -> Scenario:
    """Every ``every``-th epoch of a truth stream (t = 0 included) as a trajectory-file scenario."""
    def rows(values, first):
        return np.concatenate([[first], values])[::every]

    nav = chunk.nav
    data = TrajectoryData(source="memory", time_s=rows(chunk.time_s, 0.0),
                          lat_rad=rows(nav.lat_rad, stream.initial.lat_rad),
                          lon_rad=rows(nav.lon_rad, stream.initial.lon_rad),
                          height_m=rows(nav.height_m, stream.initial.height_m),
                          velocity_n=np.concatenate([[stream.initial.velocity_n], nav.velocity_n])[::every],
                          quat_nb=np.concatenate([[stream.initial.quat_nb], nav.quat_nb])[::every], first_time_s=0.0)
    return Scenario(source="memory", name="fed back", imu_rate_hz=stream.imu_rate_hz, trajectory=data)


def bag_writing(scenario: Scenario) -> tuple[float, int]:
    """Seconds and messages to write the hour as an MCAP bag (the shipped 10 Hz GNSS)."""
    from inssim_ros.ros.bag import write_bag

    stream = SampleStream(scenario)
    with tempfile.TemporaryDirectory() as directory:
        write_bag(stream, Path(directory) / "warm", start_ns=0, duration_s=1.0)  # loads the kernels
        t0 = time.perf_counter()
        report = write_bag(stream, Path(directory) / "bag", start_ns=0)
        seconds = time.perf_counter() - t0
    return seconds, sum(report.counts.values())


def hour_scenario_file(directory: Path, hours: int = 1) -> Path:
    """The hour-long vehicle drive (``hours`` of it) as a scenario file."""
    import yaml

    vehicle = load_scenario(ROOT / "config" / "scenarios" / "vehicle.yaml")
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "vehicle.yaml").read_text())
    passes = int(hours * HOUR_S // vehicle.profile.duration_s)
    data["motion"] = [{"repeat": {"count": passes, "motion": data["motion"]}},
                      [1, hours * HOUR_S - passes * vehicle.profile.duration_s, 0, 0]]
    path = directory / f"vehicle_{hours}h.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


# Runs the program and prints its peak RSS. Linux keeps a process's peak RSS across fork and exec, so a child
# forked from this (large) process would report at least this one's; the small launcher does not.
LAUNCHER = ("import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")


def run_program(name: str, *args: str | Path) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one run of an installed program (its stdout discarded)."""
    program = Path(sys.prefix) / "lib" / "inssim_ros" / name
    t0 = time.perf_counter()
    result = subprocess.run([sys.executable, "-c", LAUNCHER, str(program), *map(str, args)], capture_output=True,
                            text=True)
    seconds = time.perf_counter() - t0
    if result.returncode != 0:
        raise RuntimeError(f"{name} failed: {result.stderr}")
    return seconds, int(result.stdout.split()[-1]) / 1024.0


def end_to_end(long: bool) -> None:
    """The e2e_* figures (module docstring)."""
    import shutil

    with tempfile.TemporaryDirectory() as directory:
        folder = Path(directory)
        hour = hour_scenario_file(folder)
        tiny = folder / "tiny.yaml"
        tiny.write_text("initial: {lat_deg: 30, lon_deg: 114, h_m: 0, speed_mps: 1, roll_deg: 0, pitch_deg: 0, "
                        "yaw_deg: 0}\nimu: {rate_hz: 200, grade: stim300}\ngnss: {grade: mid, rate_hz: 10}\n"
                        "motion: [[1, 1, 0, 0]]\n")

        def best(name: str, *args: str | Path, output: Path) -> tuple[float, float]:
            runs = []
            for _ in range(3):
                if output.is_dir():
                    shutil.rmtree(output)
                else:
                    output.unlink(missing_ok=True)
                runs.append(run_program(name, *args))
            return min(runs)

        cases = [("e2e_startup_export_1s", "inssim_export", (tiny, "-o", folder / "t"), folder / "t"),
                 ("e2e_export_csv_1h_200hz", "inssim_export", (hour, "-o", folder / "csv"), folder / "csv"),
                 ("e2e_export_parquet_1h_200hz", "inssim_export", (hour, "-o", folder / "pq", "--format", "parquet"),
                  folder / "pq"),
                 ("e2e_bag_zstd_1h_200hz", "inssim_bag", (hour, "-o", folder / "zbag", "--compression", "zstd"),
                  folder / "zbag"),
                 ("e2e_bag_mcap_1h_200hz", "inssim_bag", (hour, "-o", folder / "bag"), folder / "bag"),
                 ("e2e_report_bag_1h_200hz", "inssim_report", (folder / "bag", "-o", folder / "r.html"),
                  folder / "r.html")]
        for name, program, args, output in cases:
            seconds, rss = best(program, *args, output=output)
            figure(name, seconds, "s")
            figure(name + "_peak_rss", rss, "MB")
        if long:
            six = hour_scenario_file(folder, hours=6)
            for label, scenario in (("1h", hour), ("6h", six)):
                shutil.rmtree(folder / "long", ignore_errors=True)
                seconds, rss = run_program("inssim_export", scenario, "-o", folder / "long", "--allow-large")
                hours = 1 if label == "1h" else 6
                figure(f"e2e_export_csv_{label}_per_hour", seconds / hours, "s")
                figure(f"e2e_export_csv_{label}_peak_rss", rss, "MB")


def closed_loop_error_m(yaw_rate_dps: float) -> float:
    """Position error after 10 min at 10 m/s against solve_ivp(DOP853) of the kinematics."""
    from scipy.integrate import solve_ivp

    from inssim_ros.core.nav import earth

    speed, yaw0, lat0, lon0, h0, duration = 10.0, math.radians(30.0), math.radians(30.5), math.radians(114.3), 20.0, 600
    scenario = parse_scenario({"initial": dict(lat_deg=30.5, lon_deg=114.3, h_m=h0, speed_mps=speed, roll_deg=0.0,
                                               pitch_deg=0.0, yaw_deg=30.0),
                               "imu": {"rate_hz": 200},
                               "motion": [{"yaw_rate": {"duration_s": duration, "rate_dps": yaw_rate_dps}}]})
    *_, last = TruthStream(scenario).chunks(chunk_size=200_000)

    def rates(t, y):
        yaw = yaw0 + math.radians(yaw_rate_dps) * t
        meridian, prime_vertical = earth.radii_of_curvature(math.sin(y[0]))
        return [speed * math.cos(yaw) / (meridian + y[2]), speed * math.sin(yaw) / ((prime_vertical + y[2])
                * math.cos(y[0])), 0.0]

    sol = solve_ivp(rates, (0.0, duration), [lat0, lon0, h0], method="DOP853", rtol=1e-13, atol=1e-15)
    reference = earth.geodetic_to_ecef(*sol.y[:, -1])
    simulated = earth.geodetic_to_ecef(last.nav.lat_rad[-1], last.nav.lon_rad[-1], last.nav.height_m[-1])
    return float(np.linalg.norm(simulated - reference))


def main() -> None:
    """Run every benchmark (``--e2e``: only the end-to-end figures; ``--long``: with the 6 h export)."""
    long = "--long" in sys.argv
    if "--e2e" in sys.argv:
        end_to_end(long)
        return
    with tempfile.TemporaryDirectory() as cache_dir:
        figure("jit_compile_cold", first_use_seconds(cache_dir), "s")
        figure("jit_load_cached", first_use_seconds(cache_dir), "s")

    scenario = hour_long_vehicle()
    stream = TruthStream(scenario)
    for _ in stream.chunks():  # warm-up (loads the kernels)
        break
    samples = stream.last_epoch

    def consume() -> None:
        for _ in stream.chunks():
            pass

    seconds = best_of(REPEATS, consume)
    figure("truth_samples", samples, "samples")
    figure("truth_time_1h_200hz", seconds, "s")
    figure("truth_throughput", samples / seconds, "samples/s")

    pipeline = SampleStream(scenario)
    for _ in pipeline.chunks():  # warm-up
        break

    def consume_pipeline() -> None:
        for _ in pipeline.chunks():
            pass

    assert pipeline.imu_errors.grade == "stim300" and pipeline.gnss_model.rate_hz == 10.0  # what the name says
    figure("pipeline_stim300_gnss10hz_throughput", samples / best_of(REPEATS, consume_pipeline), "samples/s")

    chunks = list(stream.chunks(chunk_size=samples))
    dtheta, dvel = chunks[0].dtheta_v, chunks[0].dvel_v
    Mechanizer(stream.initial, imu_interval_s=stream.imu_interval_s).run(dtheta[:10], dvel[:10])  # warm-up
    seconds = best_of(REPEATS, lambda: Mechanizer(stream.initial, imu_interval_s=stream.imu_interval_s)
                      .run(dtheta, dvel))
    figure("mechanization_throughput", samples / seconds, "samples/s")

    for name, every in (("inverse_throughput", 1), ("inverse_from_10hz_throughput", 20)):
        inverse = TrajectoryTruthStream(as_trajectory(stream, chunks[0], every))
        for _ in inverse.chunks():  # warm-up
            break

        def consume_inverse(inverse=inverse) -> None:
            for _ in inverse.chunks():
                pass

        figure(name, inverse.last_epoch / best_of(REPEATS, consume_inverse), "samples/s")

    bag_seconds, bag_messages = bag_writing(scenario)
    figure("bag_time_1h_200hz_mcap", bag_seconds, "s")
    figure("bag_throughput", bag_messages / bag_seconds, "messages/s")

    figure("closed_loop_straight_10min_position_error", closed_loop_error_m(0.0), "m")
    figure("closed_loop_circle_3dps_10min_position_error", closed_loop_error_m(3.0), "m")
    end_to_end(long)


if __name__ == "__main__":
    main()
