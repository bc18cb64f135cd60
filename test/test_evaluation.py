"""inssim_evaluate and inssim_ros.analysis.evaluation: errors against an independent computation, the truth at
off-grid stamps, the antenna point, outages, estimate layouts and bag messages, and bad input."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pymap3d
import pytest
from conftest import SPEC_A, SPEC_F, run_program

from inssim_ros.analysis.evaluation import evaluate
from inssim_ros.analysis.evaluation import metrics as metrics_of
from inssim_ros.analysis.evaluation_files import load_truth_export, read_estimate_text
from inssim_ros.cli.evaluate import main as evaluate_main

ELLIPSOID = pymap3d.Ellipsoid(semimajor_axis=SPEC_A, semiminor_axis=SPEC_A * (1 - SPEC_F))
SCENARIO = """\
seed: 3
initial: {{lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}}
imu: {{rate_hz: {rate}, grade: stim300}}
gnss: {{grade: mid, rate_hz: 1, lever_arm_m: [0.8, 0.2, -1.2], outages: [{{start_s: 40, end_s: 60}}]{gnss_extra}}}
motion:
  - [1, 10, 0, 0]
  - [3, 10, 10, 0]      # 1 m/s^2 for 10 s
  - [1, 20, 0, 0]
  - [7, 20, 0, -90]     # 10 m/s, 4.5 deg/s: 0.79 m/s^2 centripetal
  - [1, 30, 0, 0]
"""
LARGEST_ACCELERATION_STEP_MPS2 = 1.0  # of the motion above, at a segment join
TRUTH_CSV_COLUMNS = "t_s,lat_deg,lon_deg,h_m,vn_mps,ve_mps,vd_mps,roll_deg,pitch_deg,yaw_deg"


def _export(folder, name: str, *, rate: int = 100, gnss_extra: str = ""):
    scenario = folder / f"{name}.yaml"
    scenario.write_text(SCENARIO.format(rate=rate, gnss_extra=gnss_extra))
    out = folder / name
    result = run_program("inssim_export", scenario, "-o", out, "--format", "csv", "--format", "gins")
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def export(tmp_path_factory):
    """A 90 s drive at 100 Hz with STIM300 errors, 1 Hz GNSS with a lever arm and a 20 s outage."""
    return _export(tmp_path_factory.mktemp("evaluate"), "drive")


def _truth_table(export_folder) -> np.ndarray:
    return np.loadtxt(export_folder / "truth.csv", delimiter=",", skiprows=1)


def _evaluate(truth, estimate, out, *extra):
    result = run_program("inssim_evaluate", truth, estimate, "-o", out, *extra)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    errors = np.loadtxt(out / "errors.csv", delimiter=",", skiprows=1)
    return result, metrics, errors


def test_the_truth_against_itself_has_no_error_in_either_text_layout(export, tmp_path):
    """truth.csv and truth.nav as estimates: every error is zero; the outage epochs are the gap in the fixes."""
    for name in ("truth.csv", "truth.nav"):
        _, metrics, errors = _evaluate(export, export / name, tmp_path / name)
        assert np.all(errors[:, 1:10] == 0.0), name
        assert metrics["all"]["horizontal_rms_m"] == 0.0 and metrics["all"]["yaw_rms_deg"] == 0.0
        # No fix from 40 s to 59 s at 1 Hz: the gap runs from the last fix (39 s) to the next (60 s).
        assert [(o["start_s"], o["end_s"]) for o in metrics["outages"]] == [(39.0, 60.0)]
        assert metrics["in_outages"]["epochs"] == 2099  # 39 s < t < 60 s at 100 Hz
        assert metrics["epochs"] == 9001 and metrics["epochs_outside_truth"] == 0


def test_a_kf_gins_nav_with_week_zero_is_read_in_the_runs_week(export, tmp_path):
    """KF-GINS writes 0 in the .nav week column (its seconds are the IMU file's seconds of week): truth.nav with its
    week zeroed is still the truth, every epoch inside the run, no error."""
    nav = np.loadtxt(export / "truth.nav")
    assert np.all(nav[:, 0] > 2000)  # the run's GPS week
    nav[:, 0] = 0.0
    path = tmp_path / "KF_GINS_Navresult.nav"
    np.savetxt(path, nav, fmt="%.17g")
    _, metrics, errors = _evaluate(export, path, tmp_path / "out")
    assert metrics["epochs"] == 9001 and metrics["epochs_outside_truth"] == 0
    assert np.max(np.abs(errors[:, 1:4])) < 1e-6


def test_errors_and_statistics_equal_an_independent_computation(export, tmp_path):
    """A perturbed estimate with sigmas: errors.csv equals pymap3d's geodetic2ned to ECEF rounding, and every RMS and
    normalized-error figure equals one computed here from the files to 1e-9."""
    truth = _truth_table(export)
    rng = np.random.default_rng(7)
    n = len(truth)
    estimate = truth.copy()
    estimate[:, 1] += rng.normal(0.0, 2e-5, n)  # ~2 m
    estimate[:, 2] += rng.normal(0.0, 2e-5, n)
    estimate[:, 3] += rng.normal(0.0, 1.0, n)
    estimate[:, 4:7] += rng.normal(0.0, 0.1, (n, 3))
    estimate[:, 7:10] += rng.normal(0.0, 0.05, (n, 3))
    estimate[:100, 9] = truth[:100, 9] + 359.99  # a whole turn away, less 0.01 deg: the error is -0.01 deg
    sigma = np.column_stack([np.full((n, 3), [2.2, 2.0, 1.1]), np.full((n, 3), 0.1), np.full((n, 3), 0.05)])
    path = tmp_path / "estimate.csv"
    header = TRUTH_CSV_COLUMNS + ",std_n_m,std_e_m,std_d_m,std_vn_mps,std_ve_mps,std_vd_mps,std_roll_deg," \
        "std_pitch_deg,std_yaw_deg"
    np.savetxt(path, np.column_stack([estimate, sigma]), delimiter=",", header=header, comments="", fmt="%.17g")
    _, metrics, errors = _evaluate(export, path, tmp_path / "out")

    north, east, down = pymap3d.geodetic2ned(estimate[:, 1], estimate[:, 2], estimate[:, 3], truth[:, 1],
                                             truth[:, 2], truth[:, 3], ell=ELLIPSOID)
    expected_position = np.column_stack([north, east, down])
    expected_euler = (estimate[:, 7:10] - truth[:, 7:10] + 180.0) % 360.0 - 180.0
    # Both sides difference two ECEF positions of ~6.4e6 m, each good to a few ulp (9.3e-10 m).
    np.testing.assert_allclose(errors[:, 1:4], expected_position, rtol=0, atol=1e-8)
    np.testing.assert_allclose(errors[:, 4:7], estimate[:, 4:7] - truth[:, 4:7], rtol=0, atol=1e-12)
    np.testing.assert_allclose(errors[:, 7:10], expected_euler, rtol=0, atol=1e-9)
    np.testing.assert_allclose(errors[:100, 9], -0.01, rtol=0, atol=1e-9)

    outage = (truth[:, 0] > 39.0) & (truth[:, 0] < 60.0)
    for key, mask in (("all", np.ones(n, bool)), ("with_gnss", ~outage), ("in_outages", outage)):
        group = metrics[key]
        assert group["epochs"] == np.count_nonzero(mask)
        horizontal = np.hypot(expected_position[mask, 0], expected_position[mask, 1])
        assert group["horizontal_rms_m"] == pytest.approx(np.sqrt(np.mean(horizontal**2)), rel=1e-9)
        assert group["vertical_rms_m"] == pytest.approx(np.sqrt(np.mean(expected_position[mask, 2] ** 2)), rel=1e-9)
        for i, axis in enumerate(("roll", "pitch", "yaw")):
            assert group[f"{axis}_rms_deg"] == pytest.approx(np.sqrt(np.mean(expected_euler[mask, i] ** 2)), rel=1e-9)
    expected_errors = np.column_stack([expected_position, estimate[:, 4:7] - truth[:, 4:7], expected_euler])
    normalized = np.sqrt(np.mean((expected_errors / sigma) ** 2, axis=0))
    names = [f"position_{a}" for a in "ned"] + [f"velocity_{a}" for a in "ned"] + ["roll", "pitch", "yaw"]
    for name, value in zip(names, normalized, strict=True):
        assert metrics["normalized_error_rms"][name] == pytest.approx(value, rel=1e-9), name
    horizontal = np.hypot(expected_position[:, 0], expected_position[:, 1])
    assert metrics["horizontal_percentiles_m"]["p95"] == pytest.approx(np.percentile(horizontal, 95), rel=1e-9)
    (drift,) = metrics["outages"]
    inside = horizontal[outage]
    assert drift["horizontal_max_m"] == pytest.approx(inside.max(), abs=1e-8)
    assert drift["horizontal_end_m"] == pytest.approx(inside[-1], abs=1e-8)
    page = (tmp_path / "out" / "report.html").read_text()
    for figure in ("position_error", "velocity_error", "attitude_error", "horizontal_cdf"):
        assert f"<img id='{figure}'" in page


def test_off_grid_stamps_get_the_truth_interpolated_within_the_spline_bound(export, tmp_path):
    """A 200 Hz truth evaluated against the 100 Hz one: at the off-grid epochs the error equals the mean of its
    on-grid neighbours' (the two truths' own difference) to the cubic spline's bound for a step of acceleration,
    ``h^2 da / 8`` (h = 10 ms)."""
    fine = _export(tmp_path, "fine", rate=200)
    _, _, errors = _evaluate(export, fine / "truth.csv", tmp_path / "out")
    on, off = errors[0:-1:2], errors[1::2]
    neighbours = 0.5 * (on[:, 1:10] + errors[2::2, 1:10])
    bound_m = 0.01**2 * LARGEST_ACCELERATION_STEP_MPS2 / 8.0
    assert np.abs(off[:, 1:4] - neighbours[:, 0:3]).max() < bound_m
    assert np.abs(off[:, 4:7] - neighbours[:, 3:6]).max() < 0.01 * LARGEST_ACCELERATION_STEP_MPS2 / 2.0
    assert np.abs(off[:, 7:10] - neighbours[:, 6:9]).max() < 1e-6  # deg: the turn rate is smooth at 4.5 deg/s


def test_the_antenna_point_is_where_a_noise_free_receiver_puts_it(tmp_path):
    """Noise-free fixes (gnss.csv) against the truth of the antenna: position within 1e-6 m, velocity within
    the left-out transport-rate term and the knot rates' O(h^2) error (1e-4 m/s); the IMU point is the lever
    arm away."""
    folder = _export(tmp_path, "ideal", gnss_extra=", position_noise_m: 0, velocity_noise_mps: 0")
    result, metrics, errors = _evaluate(folder, folder / "gnss.csv", tmp_path / "antenna", "--point", "antenna")
    assert "20 row(s) without a position (NaN) left out" in result.stderr
    assert "columns not evaluated: status" in result.stderr
    assert np.abs(errors[:, 1:4]).max() < 1e-6
    assert np.abs(errors[:, 4:7]).max() < 1e-4
    assert metrics["epochs"] == 70
    assert metrics["normalized_error_rms"]["position_n"] is None  # a sigma of 0 normalizes nothing
    truth = load_truth_export(folder)
    fixes, _ = read_estimate_text(folder / "gnss.csv", truth)
    at_imu = metrics_of(evaluate(truth, fixes))["all"]
    assert at_imu["horizontal_rms_m"] == pytest.approx(math.hypot(0.8, 0.2), abs=1e-3)
    assert at_imu["vertical_rms_m"] == pytest.approx(1.2, abs=1e-3)
    explicit = metrics_of(evaluate(truth, fixes, lever_arm_v_m=np.array([0.8, 0.2, -1.2])))["all"]
    assert explicit["horizontal_rms_m"] == pytest.approx(0.0, abs=1e-6)


def test_estimates_outside_the_truth_are_counted_not_extrapolated(export, tmp_path):
    """Rows past the truth's end are left out and counted; the rest is evaluated."""
    truth = load_truth_export(export)
    rows = _truth_table(export)
    later = rows[-5:].copy()
    later[:, 0] += 10.0
    path = tmp_path / "late.csv"
    np.savetxt(path, np.vstack([rows, later]), delimiter=",", header=TRUTH_CSV_COLUMNS, comments="", fmt="%.17g")
    track, _ = read_estimate_text(path, truth)
    evaluation = evaluate(truth, track)
    assert evaluation.outside_span == 5 and len(evaluation.estimate) == len(rows)
    assert metrics_of(evaluation)["epochs_outside_truth"] == 5


@pytest.mark.parametrize(("content", "expected"), [
    ("t_s,lat_deg,lon_deg\n0,30,114\n", "the column h_m is missing"),
    ("t_s,lat_deg,lon_deg,h_m,vn_mps\n0,30,114,20,1\n", "vn_mps without ve_mps, vd_mps"),
    ("t_s,lat_deg,lon_deg,h_m\n1,30,114,20\n0,30,114,20\n", "line 3: t_s = 0.0 comes before the previous row's 1.0"),
    ("t_s,lat_deg,lon_deg,h_m\n0,30,114,inf\n", "line 2: h_m = inf: expected a number within"),
    ("t_s,lat_deg,lon_deg,h_m\n0,30,114\n", "line 2: expected 4 numbers separated by ',', got 3"),
    ("1 2 3\n", "expected a CSV header starting with t_s"),
    ("t_s,lat_deg,lon_deg,h_m\n1000,30.5,114.3,20\n", "no estimate epoch lies inside the truth's time"),
])
def test_a_bad_estimate_file_is_one_line_naming_it(export, tmp_path, capsys, content, expected):
    """Exit 2, one stderr line naming the file and what was expected, nothing written (the program's main in
    this process; test_corpus runs such cases through the installed program)."""
    path = tmp_path / "bad.csv"
    path.write_text(content)
    status = evaluate_main([str(export), str(path), "-o", str(tmp_path / "out")])
    stderr = capsys.readouterr().err
    assert status == 2
    assert stderr.count("\n") == 1 and str(path) in stderr and expected in stderr
    assert not (tmp_path / "out").exists()


def test_bad_arguments_and_an_existing_output_are_refused(export, tmp_path):
    """--topic with a text file, a bad --point, --point antenna without a receiver's lever arm given, and an
    existing OUT without --force: exit 2, one line."""
    out = tmp_path / "out"
    cases = [(["--topic", "/odom"], "--topic is for a bag"), (["--point", "1,2"], "expected imu, antenna or three")]
    for extra, expected in cases:
        result = run_program("inssim_evaluate", export, export / "truth.csv", "-o", out, *extra)
        assert result.returncode == 2 and expected in result.stderr and result.stderr.count("\n") == 1
    _evaluate(export, export / "truth.csv", out)
    result = run_program("inssim_evaluate", export, export / "truth.csv", "-o", out)
    assert result.returncode == 2 and "use --force" in result.stderr
    assert run_program("inssim_evaluate", export, export / "truth.csv", "-o", out, "--force").returncode == 0


def test_epochs_are_grouped_by_the_fix_state_they_follow(tmp_path):
    """A receiver scripted rtk_fixed until 30 s then single: metrics.json's by_fix_state has both states, each
    with the epochs outside outages whose latest fix had that state (counted here from gnss.csv), and the
    printed table has a row for each."""
    schedule = (", fix_states: {rtk_fixed: {}, single: {}, schedule: [{start_s: 0, state: rtk_fixed}, "
                "{start_s: 30, state: single}]}")
    folder = tmp_path / "states"
    folder.mkdir()
    scenario = folder / "drive.yaml"
    scenario.write_text(SCENARIO.replace("grade: mid, ", "").format(rate=100, gnss_extra=schedule))
    export = folder / "drive"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    result, metrics, errors = _evaluate(export, export / "truth.csv", tmp_path / "out")
    gnss = np.loadtxt(export / "gnss.csv", delimiter=",", skiprows=1)
    fixed = gnss[gnss[:, 13] != -1]
    time_s = errors[:, 0]
    latest = np.searchsorted(fixed[:, 0], time_s + 1e-6, side="right") - 1
    state = np.where(latest >= 0, fixed[np.maximum(latest, 0), 14], -1)
    in_outage = errors[:, -1] == 1
    groups = metrics["by_fix_state"]
    assert set(groups) == {"rtk_fixed", "single"}
    for name, code in (("rtk_fixed", 4), ("single", 1)):
        assert groups[name]["epochs"] == np.count_nonzero((state == code) & ~in_outage) > 0
        assert groups[name]["horizontal_rms_m"] == 0.0
    assert "after rtk_fixed" in result.stdout and "after single" in result.stdout



def test_a_run_without_any_fix_is_evaluated_with_every_epoch_before_a_fix(tmp_path):
    """A receiver in an outage over the whole drive (gnss.csv: no-fix rows only): the truth against itself has
    no error, and by_fix_state has no group (no epoch follows a fix); before, an IndexError."""
    folder = tmp_path / "blind"
    folder.mkdir()
    scenario = folder / "drive.yaml"
    scenario.write_text(SCENARIO.format(rate=50, gnss_extra="").replace("{start_s: 40, end_s: 60}",
                                                                         "{start_s: 0, end_s: 100}"))
    export = folder / "drive"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    gnss = np.loadtxt(export / "gnss.csv", delimiter=",", skiprows=1, ndmin=2)
    assert len(gnss) > 0 and np.all(gnss[:, 13] == -1)
    result, metrics, errors = _evaluate(export, export / "truth.csv", tmp_path / "out")
    assert result.returncode == 0 and np.all(errors[:, 1:4] == 0.0)
    assert metrics["by_fix_state"] == {}

BRIEF_DRIVE = """\
seed: 4
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 5}
motion:
  - [1, 4, 0, 0]
  - [3, 4, 5, 0]
"""  # 8 s at 50 Hz; the ground truth's message n is at n * 0.02 s


@pytest.fixture(scope="module")
def brief_bag(tmp_path_factory):
    """The brief drive as an inssim_bag bag."""
    folder = tmp_path_factory.mktemp("brief")
    (folder / "drive.yaml").write_text(BRIEF_DRIVE)
    assert run_program("inssim_bag", folder / "drive.yaml", "-o", folder / "bag").returncode == 0
    return folder / "bag"


def _set(path: str, value):
    """A change that sets one field (dotted path; ``name[i]`` an element) of a message."""
    def change(message):
        *parents, last = path.split(".")
        target = message
        for name in parents:
            target = getattr(target, name)
        if "[" in last:
            name, index = last.rstrip("]").split("[")
            values = np.array(getattr(target, name), dtype=np.float64)
            values[int(index)] = value
            setattr(target, name, values)
        else:
            setattr(target, last, value)
        return message
    return change


def _zero_quaternion(message):
    orientation = message.pose.pose.orientation
    orientation.x = orientation.y = orientation.z = orientation.w = 0.0
    return message


def _stamp_of_the_previous(message):
    stamp = message.header.stamp
    total = stamp.sec * 1_000_000_000 + stamp.nanosec - 20_000_000  # one IMU interval earlier
    stamp.sec, stamp.nanosec = divmod(total, 1_000_000_000)
    return message


@pytest.mark.parametrize(("topic", "change", "expected"), [
    ("/ground_truth/odom", _set("pose.covariance[0]", -1.0), "message 5: pose.covariance: the variances [-1.0, 0.0"),
    ("/ground_truth/odom", _zero_quaternion, "message 5: orientation = [0.0, 0.0, 0.0, 0.0] (x, y, z, w): expected a "
                                             "quaternion of finite, non-zero norm"),
    ("/ground_truth/odom", _set("pose.pose.position.x", math.nan), "message 5: position = [nan, "),
    # 1e300 m/s along the body x axis, turned into NED by the attitude: about 1e300 north (rounded there)
    ("/ground_truth/odom", _set("twist.twist.linear.x", 1e300), "message 5: vn_mps = 1.* expected a number within "
                                                                "[-12000, 12000]"),
    ("/ground_truth/odom", _stamp_of_the_previous, "message 5: t_s = 0.08 repeats the previous row's 0.08"),
    ("/gnss/fix", _set("position_covariance[4]", -0.09), "message 5: position_covariance: the variances [0.09, -0.09"),
    ("/gnss/fix", _set("latitude", 200.0), "message 5: lat_deg = 200.0: expected a number within [-90, 90]"),
], ids=["negative-variance", "zero-quaternion", "nan-position", "speed-1e300", "repeated-stamp",
        "fix-negative-variance", "fix-latitude-200"])
def test_a_bag_estimate_is_checked_message_by_message(brief_bag, tmp_path, capsys, topic, change, expected):
    """A bag estimate's messages get the text readers' checks (finite, ranges, variances >= 0, stamps increasing),
    each refusal one line naming the bag, the topic and the message; no numpy warning, nothing written."""
    from bag_edit import rewrite_bag

    damaged = tmp_path / "estimate"
    rewrite_bag(brief_bag, damaged, lambda t, n, m: change(m) if (t, n) == (topic, 5) else m)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would fail here
        status = evaluate_main([str(brief_bag), str(damaged), "--topic", topic, "-o", str(tmp_path / "out")])
    stderr = capsys.readouterr().err
    assert status == 2 and stderr.count("\n") == 1, stderr
    head, _, tail = expected.partition("* ")  # "*": any number there
    assert f"{damaged}: {topic}: {head}" in stderr and tail in stderr, stderr
    assert not (tmp_path / "out").exists()


def test_an_estimate_far_from_the_truth_is_evaluated_only_with_force(export, tmp_path):
    """The truth shifted by 0.2 deg of latitude (22 km, more than FAR_FROM_TRUTH_M): refused naming the distance;
    with --force evaluated, said in a note, the horizontal error that distance; 0.05 deg (5.5 km) is evaluated."""
    from inssim_ros.analysis.evaluation import FAR_FROM_TRUTH_M

    truth = _truth_table(export)
    for shift_deg, far in ((0.2, True), (0.05, False)):
        shifted = truth.copy()
        shifted[:, 1] += shift_deg
        path = tmp_path / f"shifted_{shift_deg}.csv"
        np.savetxt(path, shifted, delimiter=",", header=TRUTH_CSV_COLUMNS, comments="", fmt="%.17g")
        distance_m = abs(pymap3d.geodetic2ned(shifted[0, 1], shifted[0, 2], shifted[0, 3], truth[0, 1], truth[0, 2],
                                              truth[0, 3], ell=ELLIPSOID)[0])
        assert bool(distance_m > FAR_FROM_TRUTH_M) is far
        out = tmp_path / f"out_{shift_deg}"
        result = run_program("inssim_evaluate", export, path, "-o", out)
        if far:
            assert result.returncode == 2 and result.stderr.count("\n") == 1 and not out.exists()
            assert f"{distance_m / 1000:.4g} km from the truth" in result.stderr and "--force" in result.stderr
            result, metrics, _ = _evaluate(export, path, out, "--force")
            assert "evaluated (--force)" in result.stderr
        else:
            assert result.returncode == 0, result.stderr
            metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["all"]["horizontal_rms_m"] == pytest.approx(distance_m, rel=1e-3)
