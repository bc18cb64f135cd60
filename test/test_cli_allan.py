"""inssim_allan as a user runs it on an inssim_export folder."""

from __future__ import annotations

from conftest import endless_fifo, run_program

STATIC = """\
seed: 2
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, grade: adis16488, bias_instability_convention: allan_minimum}
motion:
  - [1, 1200, 0, 0]
"""


def test_allan_prints_fitted_and_configured_terms_and_writes_a_png(tmp_path):
    """Six lines (gyro and accel x, y, z), the configured terms from run.yaml, and a PNG file. The classic fit's
    white noise is within 3% of the preset's 0.26 deg/sqrt(h) and 0.029 m/s/sqrt(h): the short-tau points it
    rests on have 1-sigma 0.4% at 120,000 samples, and the rest allows for the classic basis lacking the
    Gauss-Markov term (the statistical recovery of every term is in test_imu_errors.py). The run is configured
    allan_minimum: every line gives the bias instability by that convention with its 95 % interval, and the
    configured figure (8 deg/h, 129 mGal) lies in it on at least 5 of 6 axes (fixed seed; at most one outside
    has probability 97 % for six 95 % intervals)."""
    scenario = tmp_path / "static.yaml"
    scenario.write_text(STATIC)
    out = tmp_path / "out"
    assert run_program("inssim_export", scenario, "-o", out).returncode == 0
    result = run_program("inssim_allan", out / "imu.csv", "-o", tmp_path / "allan.png")
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith(("gyro", "accel"))]
    assert len(lines) == 6 and all("| configured: white" in line for line in lines)
    for line, expected in zip(lines, [0.26] * 3 + [0.029] * 3, strict=True):
        fitted = float(line.split("white ")[1].split()[0])
        assert abs(fitted / expected - 1) < 0.03, line
    inside = 0
    for line, configured in zip(lines, [8.0] * 3 + [129.0] * 3, strict=True):
        part = line.split("| bias instability (allan_minimum) ")[1]
        low, high = (float(v) for v in part.split("[")[1].split("]")[0].split(", "))
        assert f"bias instability {configured:.4g} " in line, line
        inside += low <= configured <= high
    assert inside >= 5
    png = (tmp_path / "allan.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_allan_refuses_a_file_that_is_not_an_imu_file(tmp_path):
    """A truth file (wrong header): one line naming the file and line 1, exit 2."""
    bad = tmp_path / "truth.csv"
    bad.write_text("t_s,lat_deg\n0,1\n")
    result = run_program("inssim_allan", bad)
    assert result.returncode == 2 and "line 1: expected the header t_s,dtheta_x_rad" in result.stderr
    assert "Traceback" not in result.stderr


MIXED = """\
seed: 3
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 100, grade: stim300}
motion:
  - [1, 80, 0, 0]
  - {speed_to: {duration_s: 10, speed_mps: 8}}
  - {turn: {duration_s: 15, angle_deg: 90}}
  - {sine_yaw_rate: {duration_s: 20, amplitude_dps: 5, period_s: 10}}
  - {speed_to: {duration_s: 10, speed_mps: 0}}
  - [1, 300, 0, 0]
  - {speed_to: {duration_s: 10, speed_mps: 5}}
"""


def test_allan_finds_the_longest_stretch_at_rest_from_the_truth_beside_it(tmp_path):
    """Without a window: 80 s at rest, a drive, 300 s at rest, a drive. From truth.csv beside imu.csv the longest
    stretch at rest is the 300 s one, 135 .. 435 s, widened by the last and first 0.1 s of the stop and the start
    (speed below 1 mm/s there: the ramps end as t^2), and the program says so."""
    scenario = tmp_path / "mixed.yaml"
    scenario.write_text(MIXED)
    out = tmp_path / "out"
    assert run_program("inssim_export", scenario, "-o", out).returncode == 0
    result = run_program("inssim_allan", out / "imu.csv", "-o", tmp_path / "allan.png")
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("analysing"))
    start, end = (float(v) for v in line.split()[1:4:2])
    assert line.endswith("s, the longest stretch at rest in truth.csv beside it")
    assert 134.9 <= start <= 135.0 and 435.0 <= end <= 435.1, line


def test_allan_finds_a_steady_stretch_from_the_data_alone(tmp_path):
    """The same imu.csv alone (no truth.csv): the steady-signal detector (1 s windows, six standard errors of the
    STIM300 noise) finds the 300 s rest to within two windows at each end."""
    scenario = tmp_path / "mixed.yaml"
    scenario.write_text(MIXED)
    out = tmp_path / "out"
    assert run_program("inssim_export", scenario, "-o", out).returncode == 0
    alone = tmp_path / "alone"
    alone.mkdir()
    (alone / "imu.csv").write_bytes((out / "imu.csv").read_bytes())
    result = run_program("inssim_allan", alone / "imu.csv", "-o", tmp_path / "allan.png")
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.startswith("analysing"))
    start, end = (float(v) for v in line.split()[1:4:2])
    assert "steady in the data (no truth.csv beside it)" in line
    assert abs(start - 135) <= 2 and abs(end - 435) <= 2, line



def test_allan_refuses_an_endless_pipe_with_one_line(tmp_path):
    """A FIFO fed lines of numbers without end: read up to the bound for what is not a regular file, then one line
    naming the file (exit 2), not memory without limit; the writer sees the pipe close."""
    fifo = tmp_path / "imu.csv"
    with endless_fifo(fifo, ("0.01,0,0,0,0,0,0\n" * 50_000).encode()) as writer:
        result = run_program("inssim_allan", fifo, "-o", tmp_path / "allan.png")
    lines = result.stderr.splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert lines[0].startswith(f"inssim_allan: error: {fifo}: more than 256 MB from a file that is not a regular file")
    assert not writer.is_alive() and not (tmp_path / "allan.png").exists()


NOISE_ON_THE_GYROS_ONLY = """\
seed: 4
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 10, gyro: {arw_deg_rt_h: 0.1}}
motion:
  - [1, 200, 0, 0]
"""


def test_axes_without_noise_are_named_and_true_increments_refused(tmp_path):
    """White noise on the gyros only: the three accelerometer lines say there is no noise to fit (no fit of zeros,
    no numpy warning) and the gyro lines are fitted; imu_true.csv of the same run, noise on no axis, is refused in
    one line that says what to give instead."""
    scenario = tmp_path / "gyros.yaml"
    scenario.write_text(NOISE_ON_THE_GYROS_ONLY)
    out = tmp_path / "out"
    assert run_program("inssim_export", scenario, "-o", out).returncode == 0
    result = run_program("inssim_allan", out / "imu.csv", "-o", tmp_path / "allan.png")
    assert result.returncode == 0 and result.stderr == "", result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith(("gyro", "accel"))]
    assert [line.split(":")[1].strip().startswith("no noise") for line in lines] == [False] * 3 + [True] * 3
    assert all("| configured: white 0.1," in line for line in lines[:3])
    refused = run_program("inssim_allan", out / "imu_true.csv", "-o", tmp_path / "true.png")
    assert refused.returncode == 2 and refused.stderr.splitlines() == [
        f"inssim_allan: error: {out / 'imu_true.csv'}: no noise on any axis (the Allan deviation is 0, or the "
        "rounding of the numbers, at every averaging time): data without noise, such as imu_true.csv, have no "
        "noise terms to fit; give the measured imu.csv"]
    assert not (tmp_path / "true.png").exists()
