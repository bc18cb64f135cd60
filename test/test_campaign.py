"""Campaigns (inssim_ros.campaign, inssim_campaign) on a real distributed.LocalCluster of 2 worker processes."""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")
pq = pytest.importorskip("pyarrow.parquet")

from conftest import console_script, run_program  # noqa: E402

from inssim_ros.campaign import cluster as executors  # noqa: E402
from inssim_ros.campaign.plan import load_campaign  # noqa: E402
from inssim_ros.campaign.runner import METRIC_NAMES, TruthCache, execute_run  # noqa: E402
from inssim_ros.core.scenario.fields import ScenarioError  # noqa: E402

POSITION_SIGMA_M = 0.3  # the test drive's GNSS white noise per horizontal axis
DRIVE = f"""\
name: drive
initial: {{lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 45.0}}
imu: {{rate_hz: 100, grade: stim300}}
gnss: {{rate_hz: 10, position_noise_m: [{POSITION_SIGMA_M}, {POSITION_SIGMA_M}, 0.5], velocity_noise_mps: 0.05,
       outages: [{{start_s: 30, end_s: 45}}]}}
motion:
  - {{uniform: {{duration_s: 5}}}}
  - {{speed_to: {{duration_s: 10, speed_mps: 10}}}}
  - {{turn: {{duration_s: 10, angle_deg: 90}}}}
  - {{uniform: {{duration_s: 35}}}}
"""
# The test's own filter: it reads the gins files (truth.nav's first line for the start time, gnss.txt, run.yaml)
# and writes the GNSS fixes as its estimate (t_s,lat_deg,lon_deg,h_m); it fails for the scenario named
# "diverges"; for "dies" it kills its parent (the worker running it); for "hangs" it starts a child process, writes
# both pids to the file "pids" beside itself and never ends; with a gate folder, only the first two runs pass at
# once, the others wait for the gate file.
FILTER_PROGRAM = textwrap.dedent("""\
    import os, signal, subprocess, sys, time
    truth, gnss, run_yaml, estimate = sys.argv[1:5]
    gate = sys.argv[5] if len(sys.argv) > 5 else None
    lines = open(run_yaml).read().splitlines()
    if "name: diverges" in lines:
        sys.exit("diverged: covariance not positive definite")
    if "name: dies" in lines:
        os.kill(os.getppid(), signal.SIGKILL)
        sys.exit(1)
    if "name: hangs" in lines:
        child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
        with open(os.path.join(os.path.dirname(os.path.abspath(sys.argv[0])), "pids"), "a") as out:
            out.write(f"{os.getpid()} {child.pid}\\n")
        time.sleep(600)
    if gate is not None:
        os.makedirs(os.path.join(gate, "tokens"), exist_ok=True)
        parent = os.getppid()
        for token in ("0", "1"):
            try:
                os.close(os.open(os.path.join(gate, "tokens", token), os.O_CREAT | os.O_EXCL))
                break
            except FileExistsError:
                pass
        else:
            while not os.path.exists(os.path.join(gate, "open")):
                if os.getppid() != parent:
                    sys.exit(1)
                time.sleep(0.05)
    week, sow0 = open(truth).readline().split()[:2]
    with open(estimate, "w") as out:
        out.write("t_s,lat_deg,lon_deg,h_m\\n")
        for line in open(gnss):
            sow, lat, lon, h = line.split()[:4]
            out.write(f"{float(sow) - float(sow0)!r},{lat},{lon},{h}\\n")
""")
VARYING = ("wall_time_s", "worker")


def write_campaign(folder: Path, body: str) -> Path:
    """The test drive and a campaign file on it in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "drive.yaml").write_text(DRIVE, encoding="utf-8")
    path = folder / "campaign.yaml"
    path.write_text(textwrap.dedent(body), encoding="utf-8")
    return path


def command_campaign(folder: Path, matrix: str, seeds: int, *, gate: Path | None = None,
                     timeout_s: float = 120) -> Path:
    """A campaign whose filter is :data:`FILTER_PROGRAM`."""
    program = folder / "gnss_only_filter.py"
    folder.mkdir(parents=True, exist_ok=True)
    program.write_text(FILTER_PROGRAM, encoding="utf-8")
    command = f"{sys.executable} {program} {{truth}} {{gnss}} {{run_yaml}} {{estimate}}"
    if gate is not None:
        command += f" {gate}"
    return write_campaign(folder, f"""\
        scenario: drive.yaml
        matrix: {matrix}
        seeds: {seeds}
        filter: {{command: "{command}", timeout_s: {timeout_s:g}}}
        """)


def comparable(rows: list[dict]) -> list[dict]:
    """Rows without what depends on the machine (wall time, worker)."""
    return [{k: v for k, v in row.items() if k not in VARYING} for row in rows]


def scheduler(cluster) -> str:
    """The address of the cluster's scheduler, for ``inssim_campaign --scheduler``."""
    return cluster.client.scheduler.address


@pytest.fixture(scope="module")
def local_cluster():
    """A real LocalCluster of 2 single-threaded worker processes, shared by this module's tests (in process, and the
    program's runs through ``--scheduler``: its own local cluster is tested once, with the smallest campaign)."""
    cluster = executors.connect(scheduler=None, workers=2)
    yield cluster
    cluster.close()



def test_long_lists_are_refused_by_their_length_first(tmp_path):
    """A seed list longer than the run limit, or a matrix list longer than the cell limit, is refused for its
    length before its entries are compared (a quadratic search for repeats took minutes on 200,000 seeds)."""
    from inssim_ros.campaign.plan import MAX_CELLS, MAX_RUNS

    seeds = ", ".join(map(str, range(MAX_RUNS + 1)))
    with pytest.raises(ScenarioError, match=f"seeds: a list of {MAX_RUNS + 1:,} seeds; at most {MAX_RUNS:,} runs"):
        load_campaign(write_campaign(tmp_path / "seeds", f"scenario: drive.yaml\nseeds: [{seeds}]\n"))
    rates = ", ".join(str(100 + i) for i in range(MAX_CELLS + 1))
    with pytest.raises(ScenarioError, match=f"matrix.imu.rate_hz: {MAX_CELLS + 1:,} values; at most {MAX_CELLS:,}"):
        load_campaign(write_campaign(tmp_path / "cells", f"scenario: drive.yaml\nmatrix: {{imu.rate_hz: [{rates}]}}\n"))

def test_run_keys_and_seeds_depend_on_the_key_only(tmp_path):
    """A run's stream seed is a function of the campaign seed and its key: the same key in another campaign (other
    seeds listed, in another order) gets the same seed, another key or campaign seed another one."""
    first = load_campaign(write_campaign(tmp_path / "a", """\
        scenario: drive.yaml
        matrix: {imu.grade: [pos830, stim300], gnss.grade: [high]}
        seeds: [0, 1]
        """))
    second = load_campaign(write_campaign(tmp_path / "b", """\
        scenario: drive.yaml
        matrix: {imu.grade: [stim300], gnss.grade: [high]}
        seeds: [7, 1]
        """))
    other_seed = load_campaign(write_campaign(tmp_path / "c", """\
        scenario: drive.yaml
        matrix: {imu.grade: [stim300], gnss.grade: [high]}
        seeds: [1]
        seed: 5
        """))
    key = "scenario=drive.yaml,imu.grade=stim300,gnss.grade=high,seed=1"
    assert [spec.key for spec in first.runs] == [
        "scenario=drive.yaml,imu.grade=pos830,gnss.grade=high,seed=0",
        "scenario=drive.yaml,imu.grade=pos830,gnss.grade=high,seed=1",
        "scenario=drive.yaml,imu.grade=stim300,gnss.grade=high,seed=0", key]
    assert first.run(key).stream_seed == second.run(key).stream_seed == first.run(key).scenario.seed
    assert other_seed.run(key).stream_seed != first.run(key).stream_seed
    assert len({spec.stream_seed for spec in first.runs}) == 4
    assert first.run(key).scenario.imu_errors.grade == "stim300"
    assert first.runs[0].scenario.imu_errors.grade == "pos830"


@pytest.mark.parametrize(("body", "field"), [
    ("scenario: drive.yaml\nmatrix: {imu.grade: [pos830, navigation]}\n", "matrix"),
    ("scenario: drive.yaml\nmatrix: {gnss.rate_hz: [3]}\n", "matrix"),
    ("scenario: drive.yaml\nmatrix: {motion.9.uniform: [1]}\n", "matrix.motion.9.uniform"),
    ("scenario: drive.yaml\nmatrix: {seed: [1, 2]}\n", "matrix.seed"),
    ("scenario: drive.yaml\nseeds: [1, 1]\n", "seeds"),
    ("scenario: drive.yaml\nmetrics: [horizontal_rms]\n", "metrics"),
    ("scenario: drive.yaml\nfilter: {command: 'kf-gins {config}'}\n", "filter.command"),
    ("scenario: drive.yaml\nfilter: {command: 'kf-gins {imu}'}\n", "filter.command"),
    ("scenario: missing.yaml\n", "scenario"),
    ("scenarios: []\n", "scenarios"),
    ("scenario: drive.yaml\nkeep: [video]\n", "keep"),
])
def test_bad_campaigns_name_the_file_and_the_field(tmp_path, body, field):
    """Every bad campaign file is refused before any run, naming the campaign file and the field."""
    path = write_campaign(tmp_path, body)
    with pytest.raises(ScenarioError) as raised:
        load_campaign(path)
    assert raised.value.source == str(path)
    assert raised.value.field == field, str(raised.value)


def test_metric_names_are_what_a_run_reports(tmp_path):
    """METRIC_NAMES (the results' metric columns) are exactly the scalars the evaluation's metrics give."""
    campaign = load_campaign(write_campaign(tmp_path, "scenario: drive.yaml\n"))
    row = execute_run(campaign.runs[0])
    assert row["error"] is None
    assert tuple(name for name in row if name in METRIC_NAMES) == METRIC_NAMES
    assert row["outages"] == 1 and row["in_outages.epochs"] > 0
    assert row["max_drift_m"] >= row["in_outages.horizontal_rms_m"] > 0.0
    assert len(row["drift_time_s"]) == len(row["drift_horizontal_m"]) > 2


def test_runs_of_one_motion_share_its_truth_within_a_bounded_cache(tmp_path):
    """Cells that differ only in sensors have one motion key and share one recorded truth; another motion (a longer
    drive) has another; the cache keeps at most its byte limit, dropping the least recently used."""
    campaign = load_campaign(write_campaign(tmp_path, """\
        scenario: drive.yaml
        matrix: {imu.grade: [pos830, adis16488], motion.3.uniform.duration_s: [35, 40]}
        """))
    keys = [spec.truth_key for spec in campaign.runs]
    assert keys[0] != keys[1] and keys[0] == keys[2] and keys[1] == keys[3]
    cache = TruthCache(limit_bytes=7000 * 144)  # one 60 s drive at 100 Hz (6001 epochs, 144 bytes each), not two
    first = cache.get(campaign.runs[0])
    list(first.chunks())
    assert first.nbytes == 6000 * 144
    assert cache.get(campaign.runs[2]) is first
    second = cache.get(campaign.runs[1])
    list(second.chunks())
    assert cache.get(campaign.runs[1]) is second  # now over the limit: the older one goes
    assert cache.get(campaign.runs[0]) is not first


def test_cluster_rows_equal_serial_rows_bit_for_bit(tmp_path, local_cluster):
    """A 2 x 3 campaign on the 2-worker LocalCluster gives the rows the same runs give one after another in this
    process, bit for bit (floats compared exactly), whatever worker ran which."""
    campaign = load_campaign(write_campaign(tmp_path, """\
        scenario: drive.yaml
        matrix: {imu.grade: [pos830, adis16488]}
        seeds: 3
        """))
    on_cluster: list[dict] = []
    executors.run_on_cluster(local_cluster, list(campaign.runs), on_cluster.append, lambda: False)
    serial: list[dict] = []
    executors.run_serially(reversed(campaign.runs), serial.append, lambda: False)
    by_key = {row["run_key"]: row for row in comparable(on_cluster)}
    assert len(by_key) == 6 and all(row["error"] is None for row in on_cluster)
    for row in comparable(serial):
        assert by_key[row["run_key"]] == row
    workers = {row["worker"] for row in on_cluster}
    assert all(worker.split(":")[1] != str(os.getpid()) for worker in workers)


def test_smallest_campaign_file_gives_the_results_table(tmp_path):
    """The issue's smallest campaign file as written: 6 rows with run_key, seed, one column per matrix key named as
    the key, the metrics; a summary page; and one run alone (--only, serially) has the same figures."""
    path = write_campaign(tmp_path, """\
        scenario: drive.yaml            # relative to the campaign file; or scenarios: [a.yaml, b.yaml]
        matrix: {imu.grade: [pos830, stim300], gnss.grade: [high]}
        seeds: 3                        # or a list
        filter: reference
        """)
    result = run_program("inssim_campaign", path, "-o", tmp_path / "out", "--workers", "2")
    assert result.returncode == 0, result.stderr
    assert "Dask dashboard: http" in result.stdout
    table = pq.read_table(tmp_path / "out" / "results.parquet")
    assert table.num_rows == 6
    names = table.schema.names
    assert {"run_key", "seed", "imu.grade", "gnss.grade", "wall_time_s", "error", *METRIC_NAMES} <= set(names)
    rows = table.to_pylist()
    assert [row["seed"] for row in rows] == [0, 1, 2, 0, 1, 2]
    assert [row["imu.grade"] for row in rows] == ["pos830"] * 3 + ["stim300"] * 3
    assert all(row["error"] is None for row in rows)
    page = (tmp_path / "out" / "summary.html").read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == 2 and "stim300" in page
    # a better IMU drifts less in the outage, in every seed
    pos830 = [r["in_outages.horizontal_rms_m"] for r in rows[:3]]
    stim300 = [r["in_outages.horizontal_rms_m"] for r in rows[3:]]
    assert np.median(pos830) < np.median(stim300)
    key = rows[4]["run_key"]
    alone = run_program("inssim_campaign", path, "-o", tmp_path / "alone", "--serial", "--only", key)
    assert alone.returncode == 0, alone.stderr
    (single,) = pq.read_table(tmp_path / "alone" / "results.parquet").to_pylist()
    assert comparable([single]) == comparable([rows[4]])


def test_external_command_and_a_failing_run(tmp_path, local_cluster):
    """The external-command path: the test's own program reads the gins files and estimates with the GNSS fixes, so
    its horizontal RMS is the fixes' white noise (2 sigma^2 per fix, within the estimator's own spread); the runs of
    the scenario it fails on are rows with the command's error, and the others are not stopped (exit 1)."""
    path = command_campaign(tmp_path, "{name: [drive, diverges]}", 2)
    result = run_program("inssim_campaign", path, "-o", tmp_path / "out", "--scheduler", scheduler(local_cluster))
    assert result.returncode == 1, result.stderr
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert [row["name"] for row in rows] == ["drive", "drive", "diverges", "diverges"]
    for row in rows[2:]:
        assert row["error"] == ("the filter command exited with status 1: diverged: covariance not positive "
                                "definite")
        assert row["all.horizontal_rms_m"] is None
    for row in rows[:2]:
        assert row["error"] is None
        fixes = row["with_gnss.epochs"]
        assert fixes == 10 * 45  # 10 Hz for the 60 s but the 15 s outage (its edges are fixes)
        mean_square = row["with_gnss.horizontal_rms_m"] ** 2
        expected = 2 * POSITION_SIGMA_M**2
        assert abs(mean_square - expected) < 5 * expected / math.sqrt(fixes)  # sd of the mean of sigma^2 chi2_2
    assert "FAILED" in result.stdout and "2 failed" in result.stdout


def test_interrupted_campaign_keeps_its_rows_and_resume_runs_only_the_rest(tmp_path, local_cluster):
    """SIGINT to the whole process group (a Ctrl-C) while two runs are finished and four wait on the test's gate:
    exit 130, results.parquet holds exactly those two rows; --resume runs the four others only (the two rows are
    kept as they were, wall times included)."""
    gate = tmp_path / "gate"
    path = command_campaign(tmp_path, "{imu.grade: [pos830, stim300]}", 3, gate=gate)
    out = tmp_path / "out"
    process = subprocess.Popen([str(console_script("inssim_campaign")), str(path), "-o", str(out), "--scheduler",
                                scheduler(local_cluster)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = []
    for line in process.stdout:
        lines.append(line)
        if line.startswith("inssim_campaign: run 2/6 done"):
            break
    os.killpg(process.pid, signal.SIGINT)
    rest, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, "".join(lines) + rest + stderr
    assert "interrupted by SIGINT: 2 of 6 runs finished" in stderr
    kept = pq.read_table(out / "results.parquet").to_pylist()
    assert len(kept) == 2 and all(row["error"] is None for row in kept)
    (gate / "open").touch()
    resumed = run_program("inssim_campaign", path, "-o", out, "--resume", "--scheduler", scheduler(local_cluster))
    assert resumed.returncode == 0, resumed.stderr
    assert "6 runs (6 selected, 2 already in" in resumed.stdout
    assert resumed.stdout.count("done: scenario=") == 4
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert len(rows) == 6
    by_key = {row["run_key"]: row for row in rows}
    for row in kept:
        assert by_key[row["run_key"]] == row


def test_a_serial_campaign_interrupted_inside_a_run_records_no_failure(tmp_path):
    """--serial, SIGINT to the process group while the third run's command waits on the gate (the command gets the
    signal too and dies of it): exit 130, the two finished rows kept, and no row for the interrupted run (it is not
    the command's failure)."""
    path = command_campaign(tmp_path, "{imu.grade: [stim300]}", 4, gate=tmp_path / "gate")
    out = tmp_path / "out"
    process = subprocess.Popen([str(console_script("inssim_campaign")), str(path), "-o", str(out), "--serial"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    for line in process.stdout:
        if line.startswith("inssim_campaign: run 2/4 done"):
            break
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [row["seed"] for row in rows] == [0, 1] and all(row["error"] is None for row in rows)


def test_kept_files_give_the_rows_figures_again_and_resume_knows_its_campaign(tmp_path):
    """keep: [bag, export, estimate]: the run's bag (read back by rosbags), its export and the reference filter's
    estimate.csv are in OUT/runs/<run>/, and inssim_evaluate on them gives the row's figures (to the degree <->
    radian round trip of the text files); the campaign's digest ignores a comment, and --resume refuses OUT once
    the campaign's data changed."""
    from rosbags.highlevel import AnyReader

    path = write_campaign(tmp_path, """\
        scenario: drive.yaml
        keep: [bag, export, estimate]
        """)
    out = tmp_path / "out"
    result = run_program("inssim_campaign", path, "-o", out, "--serial")
    assert result.returncode == 0, result.stderr
    (row,) = pq.read_table(out / "results.parquet").to_pylist()
    (folder,) = (out / "runs").iterdir()
    evaluated = run_program("inssim_evaluate", folder / "export", folder / "estimate.csv", "-o", tmp_path / "eval")
    assert evaluated.returncode == 0, evaluated.stderr
    figures = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    for group, name in (("in_outages", "horizontal_rms_m"), ("all", "vertical_rms_m"), ("with_gnss", "yaw_rms_deg")):
        assert figures[group][name] == pytest.approx(row[f"{group}.{name}"], rel=1e-9, abs=1e-12)
    assert figures["epochs"] == row["epochs"] == 6001
    with AnyReader([folder / "bag"]) as reader:
        counts = {c.msgtype: c.msgcount for c in reader.connections}
    assert counts["sensor_msgs/msg/Imu"] == 6000 and counts["sensor_msgs/msg/NavSatFix"] == 600
    digest = load_campaign(path).digest
    path.write_text(path.read_text() + "# the same campaign\n", encoding="utf-8")
    assert load_campaign(path).digest == digest
    path.write_text(path.read_text() + "seeds: 2\n", encoding="utf-8")
    assert load_campaign(path).digest != digest
    changed = run_program("inssim_campaign", path, "-o", out, "--resume", "--serial")
    assert changed.returncode == 2 and "holds another campaign" in changed.stderr, changed.stderr


MARK_VARIABLE = "INSSIM_TEST_CAMPAIGN_MARK"  # set for one program run: its workers and commands inherit it


def marked_environment(tmp_path: Path, **settings: str) -> dict[str, str]:
    """The environment for one program run, marked so that every process it starts can be found afterwards."""
    return {**os.environ, MARK_VARIABLE: str(tmp_path), **settings}


def still_running(find) -> list[str]:
    """What ``find()`` lists (processes) once it lists nothing, or after 5 s: a killed orphan is reaped by init
    a moment after its death."""
    deadline = time.monotonic() + 5.0
    left = find()
    while left and time.monotonic() < deadline:
        time.sleep(0.05)
        left = find()
    return left


def processes_left(mark: str) -> list[str]:
    """The processes still running (zombies aside) that inherited the mark of a program run (its worker processes,
    the commands they ran, whatever those started)."""
    import psutil

    def marked() -> list[str]:
        found = []
        for process in psutil.process_iter(["pid", "cmdline", "status"]):
            with contextlib.suppress(psutil.Error):
                if (process.info["status"] != psutil.STATUS_ZOMBIE
                        and process.environ().get(MARK_VARIABLE) == mark):
                    found.append(f"{process.pid}: {' '.join(process.info['cmdline'] or [])[:120]}")
        return found

    return still_running(marked)


def pids_running(pids: list[int]) -> list[str]:
    """Those of ``pids`` that are still running processes (zombies aside)."""
    import psutil

    def running() -> list[str]:
        found = []
        for pid in pids:
            with contextlib.suppress(psutil.Error):
                if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                    found.append(str(pid))
        return found

    return still_running(running)


def start_campaign(path: Path, out: Path, *options: str, env: dict[str, str]) -> subprocess.Popen:
    """inssim_campaign as a process of its own (its own process group, as a shell starts a job), output piped."""
    return subprocess.Popen([str(console_script("inssim_campaign")), str(path), "-o", str(out), *options],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def wait_for_line(process: subprocess.Popen, start: str) -> list[str]:
    """The program's stdout lines up to the first one starting with ``start`` (fails if it ends before)."""
    lines = []
    for line in process.stdout:
        lines.append(line)
        if line.startswith(start):
            return lines
    pytest.fail(f"the program ended (stderr: {process.stderr.read()}) without the line {start!r}: {''.join(lines)}")


def wait_for_a_worker_process(process: subprocess.Popen) -> None:
    """Until the program has started a worker process of its local cluster (Dask spawns them with multiprocessing),
    which it does while it starts the cluster (fails if the program ends first or none appears within 60 s)."""
    import psutil

    program = psutil.Process(process.pid)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline and process.poll() is None:
        with contextlib.suppress(psutil.Error):
            if any("spawn_main" in " ".join(child.cmdline()) for child in program.children()):
                return
        time.sleep(0.02)
    pytest.fail(f"no worker process appeared (exit status {process.poll()})")


def test_ctrl_c_stops_a_local_cluster_at_once_and_resume_runs_the_rest(tmp_path, local_cluster):
    """The issue's Ctrl-C with --workers 2 (SIGINT to the whole process group) once two runs are finished and the
    others wait on the test's gate: exit 130 with one line, the two rows kept, the program's own workers and the
    commands they ran are gone (they would otherwise wait on the gate forever, and the program with them); --resume
    runs the other four only."""
    gate = tmp_path / "gate"
    path = command_campaign(tmp_path, "{imu.grade: [pos830, stim300]}", 3, gate=gate)
    out = tmp_path / "out"
    process = start_campaign(path, out, "--workers", "2", env=marked_environment(tmp_path))
    wait_for_line(process, "inssim_campaign: run 2/6 done")
    os.killpg(process.pid, signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert stderr.splitlines() == [f"inssim_campaign: interrupted by SIGINT: 2 of 6 runs finished are in "
                                   f"{out / 'results.parquet'}; --resume runs the rest"]
    assert processes_left(str(tmp_path)) == []
    kept = pq.read_table(out / "results.parquet").to_pylist()
    assert len(kept) == 2 and all(row["error"] is None for row in kept)
    (gate / "open").touch()
    resumed = run_program("inssim_campaign", path, "-o", out, "--resume", "--scheduler", scheduler(local_cluster))
    assert resumed.returncode == 0, resumed.stderr
    assert "6 runs (6 selected, 2 already in" in resumed.stdout and resumed.stdout.count("done: scenario=") == 4
    by_key = {row["run_key"]: row for row in pq.read_table(out / "results.parquet").to_pylist()}
    assert len(by_key) == 6 and all(by_key[row["run_key"]] == row for row in kept)


def test_sigterm_while_the_local_cluster_starts_is_not_lost(tmp_path, local_cluster):
    """SIGTERM to the program alone while it starts its local cluster (once the first worker process exists: the
    issue's signal 4 s after the start, which was lost, and the campaign ran to its end): exit 143 with one line, no
    run done, no worker left; --resume then runs both runs."""
    path = write_campaign(tmp_path, "scenario: drive.yaml\nseeds: 2\n")
    out = tmp_path / "out"
    process = start_campaign(path, out, "--workers", "2", env=marked_environment(tmp_path))
    wait_for_line(process, "inssim_campaign: starting a local cluster of 2 worker processes")
    wait_for_a_worker_process(process)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143, stderr
    assert stderr.splitlines() == [f"inssim_campaign: interrupted by SIGTERM: 0 of 2 runs finished are in "
                                   f"{out / 'results.parquet'}; --resume runs the rest"]
    assert processes_left(str(tmp_path)) == []
    assert pq.read_table(out / "results.parquet").num_rows == 0
    resumed = run_program("inssim_campaign", path, "-o", out, "--resume", "--scheduler", scheduler(local_cluster))
    assert resumed.returncode == 0, resumed.stderr
    assert resumed.stdout.count("done: scenario=") == 2


def test_a_command_over_its_timeout_and_a_dying_worker_fail_only_their_runs(tmp_path):
    """On the program's own cluster of 2 workers (one run at a time each, no retry of a run whose worker died): a
    command that never ends (and started a child process) fails its run, 'did not finish within 2 s' (filter.
    timeout_s), and neither it nor its child is left; a command that kills its worker fails its run, 'the worker
    running it died' (Dask's KilledWorker); the third run goes on and finishes; exit 1, a FAILED line for each
    failure, and no process of the program's left afterwards."""
    path = command_campaign(tmp_path, "{name: [hangs, dies, drive]}", 1, timeout_s=2)
    out = tmp_path / "out"
    env = marked_environment(tmp_path, DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES="0",
                             DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION="1.0")
    result = subprocess.run([str(console_script("inssim_campaign")), str(path), "-o", str(out), "--workers", "2"],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 1, result.stdout + result.stderr
    assert result.stderr == ""
    rows = pq.read_table(out / "results.parquet").to_pylist()
    assert [row["name"] for row in rows] == ["hangs", "dies", "drive"]
    assert [row["error"] for row in rows] == ["the filter command did not finish within 2 s",
                                              "the worker running it died", None]
    assert rows[0]["wall_time_s"] >= 2.0
    pids = [int(pid) for pid in (tmp_path / "pids").read_text().split()]
    assert len(pids) == 2 and pids_running(pids) == []
    assert result.stdout.count("FAILED") == 2 and "1 of 3 runs finished, 2 failed" in result.stdout
    assert processes_left(str(tmp_path)) == []


def test_allow_large_runs_a_cell_over_the_budget(tmp_path):
    """A 100 h cell, which the budget refuses (the corpus's cell cases), runs with --allow-large (here serially,
    until a SIGTERM once the program has said what it runs: exit 143, one line, no row)."""
    path = write_campaign(tmp_path, "scenario: drive.yaml\nmatrix: {motion.3.uniform.duration_s: [360000]}\n")
    out = tmp_path / "out"
    process = start_campaign(path, out, "--serial", "--allow-large", env=dict(os.environ))
    wait_for_line(process, f"inssim_campaign: {path}: 1 run (1 selected)")
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 143, stderr
    assert stderr.splitlines() == [f"inssim_campaign: interrupted by SIGTERM: 0 of 1 runs finished are in "
                                   f"{out / 'results.parquet'}; --resume runs the rest"]
    assert pq.read_table(out / "results.parquet").num_rows == 0
