"""inssim_report on an export folder and on a bag: the page, every figure, and the GNSS error statistics."""

from __future__ import annotations

import base64
import re

import numpy as np
import pymap3d
import pytest
import yaml
from conftest import SPEC_A, SPEC_F, rotation_zyx, run_program

ELLIPSOID = pymap3d.Ellipsoid(semimajor_axis=SPEC_A, semiminor_axis=SPEC_A * (1 - SPEC_F))
SCENARIO = """\
seed: 4
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.8, 0.3, -1.2], outages: [{start_s: 80, end_s: 85}]}
motion:
  - [1, 70, 0, 0]
  - {speed_to: {duration_s: 10, speed_mps: 10}}
  - {turn: {duration_s: 10, angle_deg: 90}}
"""
FIGURES = ("trajectory", "motion", "gnss_error", "allan")


def figures_of(page: str) -> dict[str, bytes]:
    """The embedded PNGs of a page, by id."""
    return {name: base64.b64decode(data) for name, data in
            re.findall(r"<img id='(\w+)' alt='\w+' src='data:image/png;base64,([A-Za-z0-9+/=]+)'>", page)}


def statistics_of(page: str, table_id: str = "gnss-error-stats") -> dict[str, list[float]]:
    """A statistics table's exact values (data-value attributes), by row."""
    table = page.split(f"<table id='{table_id}'>")[1].split("</table>")[0]
    return {name: [float(v) for v in re.findall(r"data-value='([^']+)'", cells)] for name, cells in
            re.findall(r"<tr><th>(\w+)</th>(.*?)</tr>", table)}


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """The scenario exported and bagged, and the report of each."""
    tmp = tmp_path_factory.mktemp("report")
    (tmp / "scenario.yaml").write_text(SCENARIO)
    assert run_program("inssim_export", tmp / "scenario.yaml", "-o", tmp / "export").returncode == 0
    assert run_program("inssim_bag", tmp / "scenario.yaml", "-o", tmp / "bag").returncode == 0
    for name in ("export", "bag"):
        result = run_program("inssim_report", tmp / name, "-o", tmp / f"{name}.html")
        assert result.returncode == 0, result.stderr
    return tmp


@pytest.mark.parametrize("name", ["export", "bag"])
def test_page_and_every_figure_exist(outputs, name):
    """Both inputs give a page with the summary table, the GNSS statistics and the four figures, each a
    non-trivial PNG (the static first 70 s make the Allan figure)."""
    page = (outputs / f"{name}.html").read_text()
    assert "<table id='summary'>" in page and "stim300" in page and "<th>seed</th><td>4</td>" in page
    images = figures_of(page)
    assert set(images) == set(FIGURES)
    assert all(png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000 for png in images.values())


def test_gnss_error_statistics_equal_those_from_the_files(outputs):
    """The page's mean, std and RMS of fix minus true antenna (E, N, U) equal a computation from gnss.csv,
    truth.csv and imu_true.csv done here with pymap3d (antenna = ned2geodetic of C_b^n l, ENU about the
    start), to 1e-9 m (m/s); the outage's fixes are left out."""
    export = outputs / "export"
    run = yaml.safe_load((export / "run.yaml").read_text())
    truth = np.loadtxt(export / "truth.csv", delimiter=",", skiprows=1)
    imu_true = np.loadtxt(export / "imu_true.csv", delimiter=",", skiprows=1)
    gnss = np.loadtxt(export / "gnss.csv", delimiter=",", skiprows=1)
    gnss = gnss[gnss[:, 13] != -1]
    assert len(gnss) == 450 - 25
    rows = np.rint(gnss[:, 0] * 50).astype(int)
    lever = np.array(run["gnss_lever_arm_b_m"])
    origin = truth[0, 1:4]
    position_errors, velocity_errors = [], []
    for fix, row in zip(gnss, rows, strict=True):
        mat = rotation_zyx(*np.radians(truth[row, 7:10]))
        north, east, down = mat @ lever
        antenna = pymap3d.ned2geodetic(north, east, down, *truth[row, 1:4], ell=ELLIPSOID)
        true_enu = np.array(pymap3d.geodetic2enu(*antenna, *origin, ell=ELLIPSOID))
        fix_enu = np.array(pymap3d.geodetic2enu(*fix[1:4], *origin, ell=ELLIPSOID))
        position_errors.append(fix_enu - true_enu)
        rate = imu_true[row - 1, 1:4] * 50
        v_ned = truth[row, 4:7] + mat @ np.cross(rate, lever)
        velocity_errors.append(fix[[5, 4, 6]] * [1, 1, -1] - v_ned[[1, 0, 2]] * [1, 1, -1])
    page = statistics_of((outputs / "export.html").read_text())
    for name, errors in (("position", np.array(position_errors)), ("velocity", np.array(velocity_errors))):
        assert np.allclose(page[f"{name}_mean"], errors.mean(axis=0), rtol=0, atol=1e-9)
        assert np.allclose(page[f"{name}_std"], errors.std(axis=0, ddof=1), rtol=0, atol=1e-9)
        assert np.allclose(page[f"{name}_rms"], np.sqrt(np.mean(errors**2, axis=0)), rtol=0, atol=1e-9)


def test_bag_report_agrees_with_the_export_report(outputs):
    """The bag's report (truth from the odometry, lever arm from /tf_static, origin from the metadata) gives the
    export's GNSS error statistics to 1e-4 m and m/s: the odometry orientation is relative to the local ENU at
    the vehicle, whose axes turn from the map's by distance / R (2e-5 rad over the 130 m here, times the 1.5 m
    lever arm), and the bag's body rate is the exact one, not the interval mean."""
    export = statistics_of((outputs / "export.html").read_text())
    bag = statistics_of((outputs / "bag.html").read_text())
    for key, values in export.items():
        assert np.allclose(bag[key], values, rtol=0, atol=1e-4), key


def test_report_refuses_what_it_cannot_read(tmp_path):
    """A folder that is neither an export nor a bag: one line naming it, exit 2."""
    result = run_program("inssim_report", tmp_path, "-o", tmp_path / "r.html")
    assert result.returncode == 2 and "not an inssim_export folder (truth.csv is missing)" in result.stderr


def test_bag_and_export_give_the_same_run_summary_and_allan_data(outputs, tmp_path):
    """Read back in blocks, the bag gives the export's duration, distance and maxima of the truth (to 1e-6; the
    acceleration to 1e-5), the same
    longest still stretch (from its first odometry, one IMU interval after the export's t = 0 row), and in it the
    measured increments of imu.csv (to 1e-12 relative: the bag holds them as rates); an sqlite3 bag and a
    zstd-compressed MCAP bag give exactly the MCAP bag's report data."""
    from inssim_ros.analysis.report_data import load_export
    from inssim_ros.ros.bag_report import load_bag

    export, bag = load_export(outputs / "export"), load_bag(outputs / "bag")
    for name in ("duration_s", "distance_m", "max_speed_mps"):
        assert abs(getattr(bag, name) - getattr(export, name)) < 1e-6, name
    # The odometry's orientation is relative to the local ENU at the vehicle (see above): its velocity turns by
    # distance / R against the map's, by 2e-5 rad here, and the difference quotient sees that turn change.
    assert abs(bag.max_accel_mps2 - export.max_accel_mps2) < 1e-5
    assert bag.static[1] == export.static[1] and 0 <= bag.static[0] - export.static[0] <= 0.02 + 1e-9
    assert len(bag.static_increments) == round((bag.static[1] - bag.static[0]) * 50) > 3000
    np.testing.assert_allclose(bag.static_increments, export.static_increments[-len(bag.static_increments):],
                               rtol=1e-12, atol=1e-18)
    for args in (("--storage", "sqlite3"), ("--compression", "zstd")):
        other = tmp_path / args[1]
        assert run_program("inssim_bag", outputs / "scenario.yaml", "-o", other, *args).returncode == 0
        again = load_bag(other)
        for field in ("plot_position_enu", "imu_plot_rate_b", "gnss_enu", "antenna_velocity_enu", "static_increments"):
            np.testing.assert_array_equal(getattr(again, field), getattr(bag, field), err_msg=field)


def test_the_segment_joins_come_from_the_run_record_wherever_the_files_are(outputs, tmp_path):
    """The export and the bag carry the segment start times themselves: copied to a folder with no scenario file,
    both give the joins at 70 s and 80 s (the scenario's segment starts after t = 0)."""
    import shutil

    from inssim_ros.analysis.report_data import load_export
    from inssim_ros.ros.bag_report import load_bag

    for name in ("export", "bag"):
        shutil.copytree(outputs / name, tmp_path / name)
    moved = {"export": load_export(tmp_path / "export"), "bag": load_bag(tmp_path / "bag")}
    for name, data in moved.items():
        assert data.joins_s == (70.0, 80.0), name


def test_the_aiding_sensors_are_reported_against_their_truth(tmp_path):
    """An export with an odometer (0.05 m/s noise), a noise-free heading, a barometer (4 Pa bias) and a scripted
    fix state: the page has the aiding figure, the odometer's RMS is that of odometer.csv's speed - true_speed,
    the heading error is below 1e-9 deg, the barometer's mean error 4 Pa, and the fix-state shares the script's;
    the report of the run's bag says which aiding topics it holds and that their errors need the export."""
    data = yaml.safe_load(SCENARIO)
    data["gnss"] = {"rate_hz": 5, "heading": {"baseline_m": [0.5, 1.0, 0.0]},
                    "fix_states": {"rtk_fixed": {}, "single": {}, "schedule": [{"start_s": 0, "state": "rtk_fixed"},
                                                                                {"start_s": 60, "state": "single"}]}}
    data["odometer"] = {"noise_mps": 0.05}
    data["barometer"] = {"bias_pa": 4.0}
    scenario = tmp_path / "aided.yaml"
    scenario.write_text(yaml.safe_dump(data))
    assert run_program("inssim_export", scenario, "-o", tmp_path / "export").returncode == 0
    result = run_program("inssim_report", tmp_path / "export", "-o", tmp_path / "report.html")
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "report.html").read_text()
    assert "aiding" in figures_of(page)
    odometer = np.loadtxt(tmp_path / "export" / "odometer.csv", delimiter=",", skiprows=1)
    assert statistics_of(page, "odometer-stats")["rms"][0] == pytest.approx(
        np.sqrt(np.mean((odometer[:, 1] - odometer[:, 3]) ** 2)), rel=1e-12)
    assert max(abs(v) for v in statistics_of(page, "gnss_heading-stats")["rms"]) < 1e-9
    assert statistics_of(page, "barometer-stats")["mean"][0] == pytest.approx(4.0, abs=1e-6)
    shares = statistics_of(page, "fix-states")
    assert shares["rtk_fixed"][0] == pytest.approx(299 / 450) and shares["single"][0] == pytest.approx(151 / 450)
    assert run_program("inssim_bag", scenario, "-o", tmp_path / "bag").returncode == 0
    result = run_program("inssim_report", tmp_path / "bag", "-o", tmp_path / "bag.html")
    assert result.returncode == 0, result.stderr
    note = (tmp_path / "bag.html").read_text().split("<p class='note'>")[1].split("</p>")[0]
    assert "/odom/wheel (4500 messages)" in note and "/gnss/heading (450 messages)" in note and "export" in note
