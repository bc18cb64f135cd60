"""inssim_export as a user runs it: the installed console script, its files and its errors."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from conftest import MINIMAL_SCENARIO, run_program

from inssim_ros.core.nav.attitude import euler_from_quat_array
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.core.truth.motion import TruthStream
from inssim_ros.outputs.csv_files import IMU_COLUMNS, TRUTH_COLUMNS


@pytest.fixture
def minimal(tmp_path):
    """The issue's minimal scenario as a file."""
    path = tmp_path / "minimal.yaml"
    path.write_text(MINIMAL_SCENARIO)
    return path


def read_csv(path) -> tuple[list[str], np.ndarray]:
    """Header and values of a CSV file."""
    with path.open() as handle:
        rows = list(csv.reader(handle))
    return rows[0], np.array([[float(x) for x in row] for row in rows[1:]])


def test_export_writes_the_truth_and_true_imu_exactly(minimal, tmp_path):
    """truth.csv has one row per epoch from t = 0 and imu_true.csv one per interval; every value reads
    back to the stream's double exactly."""
    out = tmp_path / "out"
    result = run_program("inssim_export", minimal, "-o", out)
    assert result.returncode == 0, result.stderr
    truth_header, truth = read_csv(out / "truth.csv")
    imu_header, imu = read_csv(out / "imu_true.csv")
    assert tuple(truth_header) == TRUTH_COLUMNS and tuple(imu_header) == IMU_COLUMNS
    assert truth.shape == (18001, 10) and imu.shape == (18000, 7)

    stream = TruthStream(load_scenario(minimal))
    (chunk,) = stream.chunks(chunk_size=stream.last_epoch)
    np.testing.assert_array_equal(truth[0], [0.0, 30.5, 114.3, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(truth[1:, 0], chunk.time_s)
    np.testing.assert_array_equal(truth[1:, 1], np.degrees(chunk.nav.lat_rad))
    np.testing.assert_array_equal(truth[1:, 4:7], chunk.nav.velocity_n)
    np.testing.assert_array_equal(truth[1:, 7:], np.degrees(euler_from_quat_array(chunk.nav.quat_nb)))
    np.testing.assert_array_equal(imu[:, 0], chunk.time_s)
    np.testing.assert_array_equal(imu[:, 1:4], chunk.dtheta_v)
    np.testing.assert_array_equal(imu[:, 4:7], chunk.dvel_v)


def test_export_prints_a_summary(minimal, tmp_path):
    """Distance (60 s rest, 10 s to 10 m/s: 50 m, 20 s at 10 m/s: 200 m), duration, max speed, files."""
    result = run_program("inssim_export", minimal, "-o", tmp_path / "out")
    assert "duration: 90.000 s, 18001 epochs at 200 Hz" in result.stdout
    assert "distance: 250.000 m" in result.stdout
    assert "max speed: 10.000 m/s" in result.stdout
    assert "18001 truth rows, 18000 IMU rows" in result.stdout


def test_imu_rate_override(minimal, tmp_path):
    """--imu-rate-hz replaces the scenario's rate."""
    result = run_program("inssim_export", minimal, "-o", tmp_path / "out", "--imu-rate-hz", "50")
    assert result.returncode == 0, result.stderr
    _, imu = read_csv(tmp_path / "out" / "imu_true.csv")
    assert imu.shape[0] == 4500 and imu[0, 0] == 0.02


def test_discontinuities_and_unsampled_time_are_noted(tmp_path):
    """A jump in specific force and a duration off the IMU grid are told, not silently accepted."""
    path = tmp_path / "jumpy.yaml"
    path.write_text(MINIMAL_SCENARIO.replace("[7, 20, 0, 90]", "[4, 20.0025, 0.2, 0]"))
    result = run_program("inssim_export", path, "-o", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    notes = result.stderr.splitlines()
    assert any("discontinuous motion at t = 70.000000 s, start of motion[2] (type 4): specific force jumps by 0.2"
               in n for n in notes)
    assert any("the last 0.0025 s are after the last IMU epoch" in n for n in notes)


@pytest.mark.parametrize(("change", "field"), [
    (lambda t: t.replace("[3, 10, 10, 0]", "[12, 10, 10, 0]"), "motion[1]: unknown segment type 12"),
    (lambda t: t.replace("h_m: 20.0, ", ""), "initial.h_m: missing"),
    (lambda t: t.replace("rate_hz: 200", "rate_hz: '200'"), "imu.rate_hz: expected a number, got str '200'"),
    (lambda t: t.replace("[1, 60, 0, 0]", "[1, -60, 0, 0]"), "motion[0][1]: duration_s must be > 0, got -60"),
    (lambda t: t.replace("motion:", "motion: [").replace("]\n", "]\n", 1), "YAML syntax error at line"),
])
def test_bad_input_is_one_line_and_status_2(tmp_path, change, field):
    """Bad scenarios end with exit status 2 and one line naming the file and the field; no traceback,
    and nothing is written."""
    path = tmp_path / "bad.yaml"
    path.write_text(change(MINIMAL_SCENARIO))
    out = tmp_path / "out"
    result = run_program("inssim_export", path, "-o", out)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0].startswith(f"inssim_export: error: {path}")
    assert field in lines[0]
    assert not out.exists()


def test_bad_rate_override_and_missing_file_are_status_2(minimal, tmp_path):
    """--imu-rate-hz 0 and a scenario that does not exist are bad input too."""
    result = run_program("inssim_export", minimal, "-o", tmp_path / "out", "--imu-rate-hz", "0")
    assert result.returncode == 2 and "--imu-rate-hz: the IMU rate must be a positive number" in result.stderr
    result = run_program("inssim_export", tmp_path / "missing.yaml", "-o", tmp_path / "out")
    assert result.returncode == 2 and "missing.yaml: cannot read the file" in result.stderr


def test_unwritable_output_is_a_runtime_error(minimal, tmp_path):
    """An output path under a regular file cannot be created: status 1, one line, no partial files."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    result = run_program("inssim_export", minimal, "-o", blocker / "out")
    assert result.returncode == 1
    assert result.stderr.startswith(f"inssim_export: error: cannot write to {blocker / 'out'}")
    assert "Traceback" not in result.stderr


def test_a_write_failure_mid_run_leaves_nothing(minimal, tmp_path):
    """A file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes fail with EFBIG, as on a full disk) stops the
    export part-way: status 1, one line naming OUT, and neither OUT nor a scratch folder is left."""
    import resource
    import signal
    import subprocess

    from conftest import console_script

    def limit_file_size() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1_000_000, 1_000_000))

    out = tmp_path / "out"
    result = subprocess.run([str(console_script("inssim_export")), str(minimal), "-o", str(out)], capture_output=True,
                            text=True, preexec_fn=limit_file_size, timeout=300)
    assert result.returncode == 1, result.stderr
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"inssim_export: error: cannot write to {out}: File too large")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["minimal.yaml"]


def test_an_existing_output_needs_force_and_force_replaces_only_an_export(minimal, tmp_path):
    """An existing non-empty OUT is refused (exit 2, untouched); --force replaces an earlier export, never a
    folder without run.yaml; an empty OUT is fine."""
    out = tmp_path / "out"
    assert run_program("inssim_export", minimal, "-o", out).returncode == 0
    first = (out / "truth.csv").read_bytes()
    again = run_program("inssim_export", minimal, "-o", out, "--seed", "9")
    assert again.returncode == 2 and "exists and is not empty (use --force to replace it)" in again.stderr
    assert run_program("inssim_export", minimal, "-o", out, "--seed", "9", "--force").returncode == 0
    assert (out / "truth.csv").read_bytes() == first and "seed: 9" in (out / "run.yaml").read_text()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    refused = run_program("inssim_export", minimal, "-o", mine, "--force")
    assert refused.returncode == 2 and "not an inssim_export folder" in refused.stderr
    assert [p.name for p in mine.iterdir()] == ["thesis.tex"]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert run_program("inssim_export", minimal, "-o", empty).returncode == 0 and (empty / "run.yaml").is_file()


def test_the_same_content_and_seed_write_the_same_bytes_wherever_they_come_from(tmp_path):
    """The same scenario text in two folders, given once by a relative and once by an absolute path, exported
    to two differently named folders: every file is byte-identical (run.yaml records the content's digest, not
    a path); a different seed changes the bytes."""
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "drive.yaml").write_text(SENSOR_SCENARIO)
    first = run_program("inssim_export", "a/drive.yaml", "-o", "first", "--format", "csv", "--format", "gins",
                        cwd=tmp_path)
    second = run_program("inssim_export", tmp_path / "b" / "drive.yaml", "-o", tmp_path / "elsewhere" / "second",
                         "--format", "csv", "--format", "gins")
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    names = sorted(p.name for p in (tmp_path / "first").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "elsewhere" / "second").iterdir()) and "run.yaml" in names
    for name in names:
        assert (tmp_path / "first" / name).read_bytes() == (tmp_path / "elsewhere" / "second" / name).read_bytes()
    import hashlib

    import yaml

    run = yaml.safe_load((tmp_path / "first" / "run.yaml").read_text())
    assert run["scenario_sha256"] == hashlib.sha256(SENSOR_SCENARIO.encode()).hexdigest()
    assert str(tmp_path) not in (tmp_path / "first" / "run.yaml").read_text()


def test_a_trajectory_scenario_exports_like_any_other(tmp_path):
    """A scenario naming a trajectory file (relative to the scenario) exports truth and true IMU."""
    from conftest import REPO

    result = run_program("inssim_export", REPO / "config" / "trajectories" / "projectile.yaml", "-o", tmp_path / "out")
    assert result.returncode == 0, result.stderr
    _, imu = read_csv(tmp_path / "out" / "imu_true.csv")
    assert imu.shape == (10000, 7) and imu[0, 0] == 0.001


@pytest.mark.parametrize(("body", "message"), [
    ("t_s,lat_deg\n0,1\n", "line 1: the columns lon_deg, h_m"),
    ("t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg\n" + "0,30,114,0,0,0,0,0,0,0\n" * 5,
     "line 3: t_s = 0.0 repeats the previous row's 0.0"),
])
def test_a_bad_trajectory_file_is_one_line_and_status_2(tmp_path, body, message):
    """Bad trajectory files end like bad scenarios: status 2, one line naming the file and the line."""
    (tmp_path / "t.csv").write_text(body)
    (tmp_path / "s.yaml").write_text("imu: {rate_hz: 100}\ntrajectory: {file: t.csv}\n")
    result = run_program("inssim_export", tmp_path / "s.yaml", "-o", tmp_path / "out")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"inssim_export: error: {tmp_path / 't.csv'}: {message}")


SENSOR_SCENARIO = MINIMAL_SCENARIO.replace("imu: {rate_hz: 200}", """seed: 5
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.5, 0.0, -1.0], outages: [{start_s: 30, end_s: 40}]}""")


def test_export_writes_the_sensor_files_of_the_stream(tmp_path):
    """imu.csv, errors.csv and gnss.csv hold exactly the sample stream's values for the scenario's seed (NaN and
    status -1 in the outage); run.yaml records seed and grades; the same seed writes the same bytes."""
    path = tmp_path / "sensors.yaml"
    path.write_text(SENSOR_SCENARIO)
    out = tmp_path / "out"
    assert run_program("inssim_export", path, "-o", out).returncode == 0
    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.outputs.csv_files import ERRORS_COLUMNS, GNSS_COLUMNS

    stream = SampleStream(load_scenario(path))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    header, imu = read_csv(out / "imu.csv")
    assert tuple(header) == IMU_COLUMNS
    np.testing.assert_array_equal(imu[:, 1:4], chunk.gyro.measured)
    np.testing.assert_array_equal(imu[:, 4:7], chunk.accel.measured)
    header, errors = read_csv(out / "errors.csv")
    assert tuple(header) == ERRORS_COLUMNS
    np.testing.assert_array_equal(errors[:, 1:4], chunk.gyro.bias)
    np.testing.assert_array_equal(errors[:, 10:13], chunk.accel.scale_factor)
    header, gnss = read_csv(out / "gnss.csv")
    assert tuple(header) == GNSS_COLUMNS and gnss.shape == (450, 15)
    np.testing.assert_array_equal(gnss[:, 1], np.degrees(chunk.gnss.lat_rad))
    np.testing.assert_array_equal(gnss[:, 4:7], chunk.gnss.velocity_n)
    outage = (gnss[:, 0] >= 30) & (gnss[:, 0] < 40)
    assert np.all(gnss[outage, 13] == -1) and np.all(np.isnan(gnss[outage, 1:7]))
    assert np.all(gnss[~outage, 13] == 1) and np.all(gnss[:, 7:10] == 0.3)
    import yaml

    run = yaml.safe_load((out / "run.yaml").read_text())
    assert (run["seed"], run["imu_grade"], run["gnss_grade"]) == (5, "stim300", "mid")
    again = tmp_path / "again"
    run_program("inssim_export", path, "-o", again)
    assert all((out / name).read_bytes() == (again / name).read_bytes()
               for name in ("imu.csv", "errors.csv", "gnss.csv", "run.yaml"))
    reseeded = tmp_path / "reseeded"
    result = run_program("inssim_export", path, "-o", reseeded, "--seed", "7")
    assert "seed 7" in result.stdout
    _, other = read_csv(reseeded / "imu.csv")
    assert not np.any(other[:, 1:] == imu[:, 1:])
    assert (reseeded / "truth.csv").read_bytes() == (out / "truth.csv").read_bytes()


@pytest.mark.parametrize("edit, args, expected", [
    (("grade: stim300", "grade: stim300, gyro: {arw_deg_h: 1}"), (),
     "imu.gyro.arw_deg_h: unit 'deg_h' not accepted for arw (accepted: arw_deg_rt_h, arw_rad_rt_s)"),
    (("rate_hz: 5,", "rate_hz: 3,"), (), "gnss.rate_hz: the GNSS rate 3 Hz must divide the IMU rate 200 Hz"),
    (("rate_hz: 5,", "rate_hz: 5, latency_s: 0.001,"), (), "gnss.latency_s: the latency 0.001 s must be a whole"),
    (("seed: 5", "seed: -5"), (), "seed: expected a whole number >= 0"),
    (("", ""), ("--seed", "x"), "--seed: expected a whole number >= 0"),
])
def test_sensor_mistakes_give_one_line_and_exit_2(tmp_path, edit, args, expected):
    """A wrong unit, a GNSS rate off the IMU grid or a bad seed: one line naming it, exit status 2, no files."""
    path = tmp_path / "bad.yaml"
    path.write_text(SENSOR_SCENARIO.replace(*edit))
    result = run_program("inssim_export", path, "-o", tmp_path / "out", *args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert expected in lines[-1], result.stderr  # one line (after argparse's usage, for a bad argument)
    assert all(line.startswith(("usage:", " ")) for line in lines[:-1]), result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "out").exists()


def test_gins_text_export_uses_gps_week_and_seconds_of_week(tmp_path):
    """--format gins --start-time 2025-01-01T00:00:00Z: GPS week 2347, t = 0 at 3 days + 18 leap seconds into
    the week (computed here from the calendar); imu.txt holds imu.csv's increments, gnss.txt the fixes (the
    outage left out), truth.nav truth.csv's rows with week and seconds of week."""
    from datetime import UTC, datetime

    path = tmp_path / "sensors.yaml"
    path.write_text(SENSOR_SCENARIO)
    out = tmp_path / "out"
    result = run_program("inssim_export", path, "-o", out, "--format", "gins", "--format", "csv", "--start-time",
                         "2025-01-01T00:00:00Z")
    assert result.returncode == 0, result.stderr
    since_gps_epoch = (datetime(2025, 1, 1, tzinfo=UTC) - datetime(1980, 1, 6, tzinfo=UTC)).total_seconds() + 18
    week, sow0 = divmod(since_gps_epoch, 604800)
    assert (week, sow0) == (2347, 3 * 86400 + 18)
    imu_txt = np.loadtxt(out / "imu.txt")
    _, imu = read_csv(out / "imu.csv")
    np.testing.assert_array_equal(imu_txt[:, 0], sow0 + imu[:, 0])
    np.testing.assert_array_equal(imu_txt[:, 1:], imu[:, 1:])
    _, gnss = read_csv(out / "gnss.csv")
    fixed = gnss[:, 13] != -1
    gnss_txt = np.loadtxt(out / "gnss.txt")
    np.testing.assert_array_equal(gnss_txt[:, 1:4], gnss[fixed, 1:4])
    np.testing.assert_array_equal(gnss_txt[:, 4:], gnss[fixed, 7:10])
    truth_nav = np.loadtxt(out / "truth.nav")
    _, truth = read_csv(out / "truth.csv")
    assert np.all(truth_nav[:, 0] == 2347) and (out / "truth.nav").read_text().startswith("2347 ")
    np.testing.assert_array_equal(truth_nav[:, 1], sow0 + truth[:, 0])
    np.testing.assert_array_equal(truth_nav[:, 2:], truth[:, 1:])


def expected_tables(stream) -> dict[str, np.ndarray]:
    """Every table of the export, computed here from one chunk of the stream (columns as the headers say)."""
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    initial, nav, gnss = stream.truth.initial, chunk.truth.nav, chunk.gnss
    initial_row = np.concatenate([[0.0, np.degrees(initial.lat_rad), np.degrees(initial.lon_rad), initial.height_m],
                                  initial.velocity_n, np.degrees(euler_from_quat_array(initial.quat_nb[None]))[0]])
    time_s = chunk.truth.time_s
    truth = np.column_stack([time_s, np.degrees(nav.lat_rad), np.degrees(nav.lon_rad), nav.height_m, nav.velocity_n,
                             np.degrees(euler_from_quat_array(nav.quat_nb))])
    return {
        "truth": np.vstack([initial_row, truth]),
        "imu_true": np.column_stack([time_s, chunk.dtheta_true_b, chunk.dvel_true_b]),
        "imu": np.column_stack([time_s, chunk.gyro.measured, chunk.accel.measured]),
        "errors": np.column_stack([time_s, chunk.gyro.bias, chunk.accel.bias, chunk.gyro.scale_factor,
                                   chunk.accel.scale_factor]),
        "gnss": np.column_stack([gnss.time_s, np.degrees(gnss.lat_rad), np.degrees(gnss.lon_rad), gnss.height_m,
                                 gnss.velocity_n, gnss.position_std_m, gnss.velocity_std_mps, gnss.status,
                                 gnss.fix_state]),
    }


def same_bits(actual: np.ndarray, expected: np.ndarray) -> bool:
    """Bit-for-bit equal, NaN where NaN."""
    nan = np.isnan(expected)
    return actual.shape == expected.shape and np.array_equal(np.isnan(actual), nan) and np.array_equal(
        actual[~nan].view(np.int64), expected[~nan].view(np.int64))


def test_every_value_of_every_csv_and_parquet_table_is_the_streams_double(tmp_path):
    """--format csv --format parquet: each of the five tables, every column and row, reads back bit for bit to the
    stream's double (CSV writes a negative zero as 0.0; Parquet keeps it); Parquet has the CSV's columns, status as
    int64 and run.yaml's text in its metadata."""
    import pyarrow.parquet as pq

    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.outputs.csv_files import ERRORS_COLUMNS, GNSS_COLUMNS

    path = tmp_path / "sensors.yaml"
    path.write_text(SENSOR_SCENARIO)
    out = tmp_path / "out"
    result = run_program("inssim_export", path, "-o", out, "--format", "csv", "--format", "parquet")
    assert result.returncode == 0, result.stderr
    expected = expected_tables(SampleStream(load_scenario(path)))
    columns = {"truth": TRUTH_COLUMNS, "imu_true": IMU_COLUMNS, "imu": IMU_COLUMNS, "errors": ERRORS_COLUMNS,
               "gnss": GNSS_COLUMNS}
    run_yaml = (out / "run.yaml").read_bytes()
    for name, values in expected.items():
        header, text = read_csv(out / f"{name}.csv")
        assert tuple(header) == columns[name]
        assert same_bits(text, values + 0.0), name
        table = pq.read_table(out / f"{name}.parquet")
        assert tuple(table.schema.names) == columns[name] and table.schema.metadata[b"inssim_ros.run"] == run_yaml
        parquet = np.column_stack([table[c].to_numpy().astype(np.float64) for c in columns[name]])
        assert same_bits(parquet, values), name
    assert str(pq.read_table(out / "gnss.parquet").schema.field("status").type) == "int64"


HIDDEN_LIBRARIES = """import sys
sys.modules["polars"] = None  # as on an apt Jazzy without pip packages: find_spec gives None, import fails
sys.modules["pyarrow"] = None
from inssim_ros.process import run
sys.argv = sys.argv[1:]
run(sys.argv[0])
"""


def test_without_polars_and_pyarrow_the_same_values_come_with_a_note(tmp_path):
    """With polars and pyarrow missing: a note names polars and how to get it, every CSV value is the one written
    with polars, and --format parquet is refused in one line before anything is written (exit 2)."""
    import subprocess
    import sys

    path = tmp_path / "sensors.yaml"
    path.write_text(SENSOR_SCENARIO)

    def hidden(*args):
        return subprocess.run([sys.executable, "-c", HIDDEN_LIBRARIES, "inssim_export", str(path), *map(str, args)],
                              capture_output=True, text=True, timeout=300)

    result = hidden("-o", tmp_path / "plain")
    assert result.returncode == 0 and "note: polars is not installed" in result.stderr, result.stderr
    assert run_program("inssim_export", path, "-o", tmp_path / "fast").returncode == 0
    for name in ("truth", "imu_true", "imu", "errors", "gnss"):
        header, plain = read_csv(tmp_path / "plain" / f"{name}.csv")
        assert read_csv(tmp_path / "fast" / f"{name}.csv")[0] == header
        assert same_bits(plain, read_csv(tmp_path / "fast" / f"{name}.csv")[1]), name
    refused = hidden("-o", tmp_path / "pq", "--format", "parquet")
    assert refused.returncode == 2 and "--format parquet needs pyarrow" in refused.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "pq").exists()


RECORDED_SCENARIO = MINIMAL_SCENARIO.replace("imu: {rate_hz: 200}", """seed: 2
imu: {rate_hz: 200, grade: stim300,
      gyro: {bias_deg_h: [1.0, -2.0, 3.0], scale_factor_ppm: [100, 0, -50],
             cross_coupling_urad: [[0, 10, 0], [0, 0, 0], [0, 0, 0]],
             g_sensitivity_deg_h_g: [[0.5, 0, 0], [0, 0, 0], [0, 0, 0]]},
      accel: {bias_ug: [0, 100, 0]}}
gnss: {grade: mid, rate_hz: 5, latency_s: 0.2, outages: [{start_s: 30, end_s: 40}]}""")


def test_run_yaml_records_every_configured_term():
    """run.yaml holds the fixed bias, constant scale factor, cross-coupling and g-sensitivity of each triad, the
    1-sigma of its turn-on draws, and the receiver's white and Gauss-Markov terms, latency and outages, in SI,
    equal to the model the stream ran with (which the degree and ppm inputs here give exactly)."""
    import math

    import yaml

    from inssim_ros.core.run_record import run_description
    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.core.scenario.scenario import parse_scenario

    stream = SampleStream(parse_scenario(yaml.safe_load(RECORDED_SCENARIO), source="test"))
    run = yaml.safe_load(yaml.safe_dump(run_description(stream)))
    gyro, accel = stream.imu_errors.gyro, stream.imu_errors.accel
    deg_h = math.radians(1.0) / 3600.0
    np.testing.assert_allclose(run["gyro"]["bias_si"], np.array([1.0, -2.0, 3.0]) * deg_h, rtol=1e-15)
    np.testing.assert_allclose(run["gyro"]["scale_factor"], [1e-4, 0.0, -5e-5], rtol=1e-15)
    assert run["gyro"]["cross_coupling"][0][1] == pytest.approx(1e-5, rel=1e-15)
    assert run["gyro"]["g_sensitivity_si"][0][0] == pytest.approx(0.5 * deg_h / 9.80665, rel=1e-12)
    assert run["accel"]["bias_si"] == pytest.approx([0.0, 100e-6 * 9.80665, 0.0], rel=1e-12)
    for triad, model in (("gyro", gyro), ("accel", accel)):
        assert run[triad]["bias_turn_on_sigma_si"] == model.bias_turn_on_sigma.tolist()
        assert run[triad]["scale_factor_turn_on_sigma"] == model.scale_factor_turn_on_sigma.tolist()
        assert max(run[triad]["bias_turn_on_sigma_si"]) > 0  # the STIM300 preset has turn-on terms
    receiver = run["gnss"]
    assert (receiver["latency_s"], receiver["outages_s"], receiver["outage_output"]) == (0.2, [[30.0, 40.0]], "no_fix")
    assert receiver["position_white_sigma_m"] == stream.gnss_model.position_sigma_m.tolist()


def test_the_scenario_embedded_in_run_yaml_runs_the_same_run_again(tmp_path):
    """run.yaml embeds the scenario as written (with the run's seed), its gravity model among it: written to a
    file in another folder and exported again, it gives byte-identical tables, and its run.yaml the same
    embedded scenario."""
    import yaml

    scenario = tmp_path / "drive.yaml"
    scenario.write_text(SENSOR_SCENARIO + "earth: {gravity: wgs84}\n")
    assert run_program("inssim_export", scenario, "-o", tmp_path / "first").returncode == 0
    run = yaml.safe_load((tmp_path / "first" / "run.yaml").read_text())
    assert run["scenario"]["earth"] == {"gravity": "wgs84"} and run["earth"]["gravity"] == "wgs84"
    (tmp_path / "elsewhere").mkdir()
    again = tmp_path / "elsewhere" / "from_run.yaml"
    again.write_text(yaml.safe_dump(run["scenario"]))
    assert run_program("inssim_export", again, "-o", tmp_path / "second").returncode == 0
    for name in ("truth.csv", "imu.csv", "imu_true.csv", "errors.csv", "gnss.csv"):
        assert (tmp_path / "first" / name).read_bytes() == (tmp_path / "second" / name).read_bytes(), name
    assert yaml.safe_load((tmp_path / "second" / "run.yaml").read_text())["scenario"] == run["scenario"]


AIDING_SCENARIO = """\
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 10.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
imu: {rate_hz: 100, grade: stim300}
motion:
  - {uniform: {duration_s: 5}}
  - {turn: {duration_s: 10, angle_deg: 90}}
odometer: {rate_hz: 50, lever_arm_m: [-1.0, 0.8, 0.3], noise_mps: 0.0}
gnss: {rate_hz: 5, heading: {baseline_m: [1.5, 0.0, 0.0], std_deg: 0.0}}
barometer: {grade: mems}
magnetometer: {grade: mems}
"""


@pytest.mark.parametrize("table_format", ["csv", "parquet"])
def test_export_writes_the_aiding_sensors_exactly(tmp_path, table_format):
    """The issue's minimal odometer and heading blocks, a barometer and a magnetometer: odometer.csv (t_s,
    speed_mps, ...), gnss_heading.csv (t_s, heading_deg, ...), barometer.csv and magnetometer.csv (and the same as
    Parquet) hold the stream's values bit for bit, and gnss.csv the fix state."""
    from inssim_ros.core.sample_stream import SampleStream
    from inssim_ros.outputs.csv_files import AIDING_TABLES

    path = tmp_path / "aiding.yaml"
    path.write_text(AIDING_SCENARIO)
    out = tmp_path / "out"
    result = run_program("inssim_export", path, "-o", out, "--format", table_format)
    assert result.returncode == 0, result.stderr
    stream = SampleStream(load_scenario(path))
    (chunk,) = stream.chunks(chunk_size=stream.truth.last_epoch)
    expected = {"odometer": [chunk.odometer.time_s, chunk.odometer.speed_mps],
                "gnss_heading": [chunk.gnss.time_s, np.degrees(chunk.gnss.heading.heading_rad)],
                "barometer": [chunk.barometer.time_s, chunk.barometer.pressure_pa, chunk.barometer.height_m],
                "magnetometer": [chunk.magnetometer.time_s, *chunk.magnetometer.field_b.T]}
    for entry in AIDING_TABLES:
        if table_format == "csv":
            header, values = read_csv(out / f"{entry.stem}.csv")
        else:
            import pyarrow.parquet as pq

            table = pq.read_table(out / f"{entry.stem}.parquet")
            header, values = table.column_names, np.column_stack([c.to_numpy() for c in table.columns])
        assert tuple(header) == entry.columns
        for column, array in enumerate(expected[entry.stem]):
            np.testing.assert_array_equal(values[:, column], array)
    assert entry.columns[:2] == ("t_s", "mag_x_t")
    assert np.allclose(expected["gnss_heading"][1][:5], 30.0, atol=1e-12)  # heading = yaw on the straight
