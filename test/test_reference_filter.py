"""The reference filter: it reproduces the truth on ideal data, is statistically consistent on graded data,
estimates the sensor errors it can observe, and gives the same estimate from files as in memory."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from bag_edit import rewrite_bag
from conftest import run_program

from inssim_ros.analysis.evaluation import metrics, normalized_error_rms
from inssim_ros.analysis.filter_run import AidingChoice, run_closed_loop
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.scenario import parse_scenario
from inssim_ros.core.scenario.sensor_config import parse_gnss, parse_imu

DRIVE = """\
name: filter-drive
initial: {{lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}}
seed: 1
imu: {{rate_hz: 100{imu}}}
gnss: {{grade: {gnss}, rate_hz: 1, lever_arm_m: [0.8, 0.3, -1.2]{gnss_extra}}}
motion:
  - {{uniform: {{duration_s: 30}}}}
  - {{speed_to: {{duration_s: 15, speed_mps: 12}}}}
  - repeat:
      count: 4
      motion:
        - {{uniform: {{duration_s: 40}}}}
        - {{speed_to: {{duration_s: 5, speed_mps: 7}}}}
        - {{turn: {{duration_s: 10, angle_deg: 90}}}}
        - {{speed_to: {{duration_s: 8, speed_mps: 14}}}}
        - {{uniform: {{duration_s: 30}}}}
        - {{sine_yaw_rate: {{duration_s: 6, amplitude_dps: 4, period_s: 6}}}}
        - {{uniform: {{duration_s: 25}}}}
        - {{pitch_change: {{duration_s: 5, angle_deg: 3}}}}
        - {{uniform: {{duration_s: 10}}}}
        - {{pitch_change: {{duration_s: 5, angle_deg: -3}}}}
        - {{speed_to: {{duration_s: 6, speed_mps: 7}}}}
        - {{turn: {{duration_s: 12, angle_deg: -90}}}}
        - {{speed_to: {{duration_s: 8, speed_mps: 12}}}}
        - {{uniform: {{duration_s: 40}}}}
        - {{yaw_rate: {{duration_s: 20, rate_dps: 3}}}}
        - {{turn: {{duration_s: 25, angle_deg: -150}}}}
  - {{speed_to: {{duration_s: 10, speed_mps: 0}}}}
"""  # 22 minutes
SHORT_DRIVE = DRIVE.replace("count: 4", "count: 1")  # 6.5 minutes
OUTAGES = ", outage_pattern: {period_s: 300, duration_s: 60, first_start_s: 200}"
NOISE_FREE = ", position_noise_m: 0, velocity_noise_mps: 0"
CONSISTENCY_SEEDS = (11, 12, 13, 14)
NORMALIZED_ERROR_BAND = (0.7, 1.4)  # the band for a consistent filter


def drive(*, imu: str = "", gnss: str = "high", gnss_extra: str = "", passes: int = 4):
    """The 22-minute drive (or, with ``passes=1``, its first 6.5 minutes) as a scenario."""
    import yaml

    text = (DRIVE if passes == 4 else SHORT_DRIVE).format(imu=imu, gnss=gnss, gnss_extra=gnss_extra)
    return parse_scenario(yaml.safe_load(text), source="test")


@pytest.mark.parametrize("outages", [False, True], ids=["gnss", "60s-outages"])
def test_ideal_data_give_back_the_truth(outages):
    """Ideal IMU, noise-free GNSS with a lever arm, 22 minutes with turns: position within 1 mm RMS, attitude
    within 1e-5 deg RMS, with and without 60 s outages (the filter's mechanization is the truth's)."""
    loop = run_closed_loop(SampleStream(drive(gnss_extra=NOISE_FREE + (OUTAGES if outages else ""))))
    figures = metrics(loop.evaluation)["all"]
    assert figures["horizontal_rms_m"] <= 1e-3 and figures["vertical_rms_m"] <= 1e-3
    for axis in ("roll", "pitch", "yaw"):
        assert figures[f"{axis}_rms_deg"] <= 1e-5, axis
    if outages:
        assert metrics(loop.evaluation)["in_outages"]["epochs"] > 0


def test_a_mounted_imu_and_its_lever_arm_are_handled():
    """An IMU mounted yawed 90 deg and rolled 180 deg in the vehicle, ideal data: the vehicle attitude and the
    IMU point still come back to 1 mm and 1e-5 deg."""
    scenario = drive(imu=", mounting_deg: [180, 0, 90]", gnss_extra=NOISE_FREE)
    figures = metrics(run_closed_loop(SampleStream(scenario)).evaluation)["all"]
    assert figures["horizontal_rms_m"] <= 1e-3 and figures["vertical_rms_m"] <= 1e-3
    assert max(figures["roll_rms_deg"], figures["pitch_rms_deg"], figures["yaw_rms_deg"]) <= 1e-5


@pytest.mark.parametrize("gnss", ["high", "mid"])
@pytest.mark.parametrize("grade", ["pos830", "stim300", "adis16488"])
def test_graded_data_give_a_consistent_filter(grade, gnss):
    """Each IMU preset with RTK- and mid-grade GNSS and 60 s outages: error / sigma RMS within 0.7-1.4 on every
    axis, pooled over four seeds (the yaw error's correlation time of several hundred seconds leaves one
    22-minute run too few independent samples: single runs spread 0.4-1.6), and the sensor errors it can
    observe (final sigma under half the initial) within 3 sigma of the truth at the end of every run."""
    _, imu = parse_imu("test", {"rate_hz": 100, "grade": grade})
    base = drive(gnss_extra=OUTAGES)
    receiver = parse_gnss("test", {"grade": gnss})
    scenario = replace(base, imu_errors=imu, gnss=replace(base.gnss, grade=receiver.grade,
                                                          position_sigma_m=receiver.position_sigma_m,
                                                          velocity_sigma_mps=receiver.velocity_sigma_mps))
    squares: dict[str, list[float]] = {}
    for seed in CONSISTENCY_SEEDS:
        loop = run_closed_loop(SampleStream(scenario, seed=seed))
        for axis, value in normalized_error_rms(loop.evaluation).items():
            squares.setdefault(axis, []).append(value**2)
        initial, final = loop.sensor_error_std[0], loop.sensor_error_std[-1]
        observable = final < 0.5 * initial
        z = (loop.estimated_sensor_errors[-1] - loop.true_sensor_errors[-1]) / final
        assert np.all(np.abs(z[observable]) < 3.0), (seed, z, observable)
        assert np.all(observable[3:6])  # the accelerometer biases at least
    for axis, values in squares.items():
        pooled = float(np.sqrt(np.mean(values)))
        assert NORMALIZED_ERROR_BAND[0] <= pooled <= NORMALIZED_ERROR_BAND[1], (axis, pooled)


def test_the_program_on_files_equals_the_closed_loop_in_memory(tmp_path):
    """inssim_filter on an export and inssim_evaluate on its estimate.csv give the in-memory loop's estimate
    and figures, to the rounding of the fixes' positions through gnss.csv's degrees (1e-13 deg, 1e-8 m)."""
    scenario = tmp_path / "drive.yaml"
    scenario.write_text(SHORT_DRIVE.format(imu=", grade: stim300", gnss="mid", gnss_extra=OUTAGES))
    export, filtered, evaluated = tmp_path / "export", tmp_path / "filter", tmp_path / "evaluate"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    result = run_program("inssim_filter", export, "-o", filtered)
    assert result.returncode == 0, result.stderr
    assert "initial state: the truth at t = 0 s (no initial error drawn)" in result.stdout
    assert run_program("inssim_evaluate", export, filtered / "estimate.csv", "-o", evaluated).returncode == 0
    loop = run_closed_loop(SampleStream(drive(imu=", grade: stim300", gnss="mid", gnss_extra=OUTAGES, passes=1)))
    estimate = np.loadtxt(filtered / "estimate.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(estimate[:, 1:3], np.degrees(np.column_stack([loop.estimate.lat_rad,
                                                                             loop.estimate.lon_rad])), atol=1e-11)
    np.testing.assert_allclose(estimate[:, 3], loop.estimate.height_m, atol=1e-6)
    np.testing.assert_allclose(estimate[:, 4:7], loop.estimate.velocity_n, atol=1e-8)
    np.testing.assert_allclose(estimate[:, 10:13], loop.estimate.position_std_n_m, rtol=1e-9)
    np.testing.assert_allclose(estimate[1:, 19:31], loop.estimated_sensor_errors, rtol=1e-6, atol=1e-12)
    figures = json.loads((evaluated / "metrics.json").read_text())
    expected = metrics(loop.evaluation)
    for key in ("horizontal_rms_m", "vertical_rms_m", "yaw_rms_deg"):
        assert figures["in_outages"][key] == pytest.approx(expected["in_outages"][key], rel=1e-6)


def test_bad_input_is_one_line(tmp_path):
    """A missing folder, a folder that is not an export, and an existing OUT: exit 2, one line."""
    (tmp_path / "empty").mkdir()
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("")
    for arguments, expected in (((tmp_path / "nope", "-o", tmp_path / "o1"), "no such file or directory"),
                                ((tmp_path / "empty", "-o", tmp_path / "o2"), "imu.csv is missing"),
                                ((tmp_path / "empty", "-o", tmp_path / "taken"), "use --force")):
        result = run_program("inssim_filter", *arguments)
        assert result.returncode == 2 and expected in result.stderr and result.stderr.count("\n") == 1


def test_validate_writes_the_thesis_table_for_every_preset(tmp_path):
    """inssim_validate on a short drive with an outage: one table per preset in the thesis' form, our figures
    equal to validation.json's, the thesis' ERR_1 and ERR_REAL rows beside them."""
    scenario = tmp_path / "short.yaml"
    scenario.write_text(SHORT_DRIVE.format(imu="", gnss="high", gnss_extra=", outages: [{start_s: 200, end_s: 260}]"))
    out = tmp_path / "validation"
    result = run_program("inssim_validate", "-o", out, "--scenario", scenario)
    assert result.returncode == 0, result.stderr
    results = json.loads((out / "validation.json").read_text())
    page = (out / "validation.html").read_text()
    for grade, table in (("pos830", "4-11"), ("stim300", "4-12"), ("adis16488", "4-13")):
        outage = results[grade]["in_outages"]
        assert outage["epochs"] > 0 and outage["horizontal_rms_m"] > 0.0
        section = page.split(f"<table id='{grade}'>")[1].split("</table>")[0]
        assert f"{outage['horizontal_rms_m']:.4g}" in section and f"thesis table {table}" in page
        assert "thesis ERR_1" in section and "thesis ERR_REAL" in section
    assert results["pos830"]["in_outages"]["horizontal_rms_m"] < results["adis16488"]["in_outages"]["horizontal_rms_m"]


def test_every_input_layout_gives_the_same_estimate(tmp_path):
    """The csv export, its gins text files (positions only) and the bag of the same run: inssim_filter gives the
    same estimate from the csv and gins files (to the text's rounding), and from the bag, which starts at the
    first IMU epoch, an estimate within two of the filter's sigmas of the export's."""
    scenario = tmp_path / "drive.yaml"
    scenario.write_text(SHORT_DRIVE.format(imu=", grade: stim300", gnss="mid", gnss_extra=OUTAGES))
    export, bag = tmp_path / "export", tmp_path / "bag"
    assert run_program("inssim_export", scenario, "-o", export, "--format", "csv", "--format", "gins").returncode == 0
    assert run_program("inssim_bag", scenario, "-o", bag).returncode == 0
    gins = tmp_path / "gins_files"
    gins.mkdir()
    for name in ("imu.txt", "gnss.txt", "truth.nav", "run.yaml"):
        (gins / name).write_bytes((export / name).read_bytes())
    estimates = {}
    for name, source, extra in (("csv", export, ()), ("csv-positions", export, ("--no-velocity",)),
                                ("gins", gins, ()), ("bag", bag, ())):
        result = run_program("inssim_filter", source, "-o", tmp_path / f"filtered_{name}", *extra)
        assert result.returncode == 0, result.stderr
        estimates[name] = np.loadtxt(tmp_path / f"filtered_{name}" / "estimate.csv", delimiter=",", skiprows=1)
    assert "GNSS position updates only" in run_program("inssim_filter", gins, "-o", tmp_path / "again").stderr
    np.testing.assert_allclose(estimates["gins"][:, 1:3], estimates["csv-positions"][:, 1:3], rtol=0, atol=1e-10)
    np.testing.assert_allclose(estimates["gins"][:, 3:10], estimates["csv-positions"][:, 3:10], rtol=0, atol=1e-5)
    # The bag has no t = 0: its run starts at the truth of the first epoch, without that interval's sensor error,
    # so it is another run of the same filter on the same data: the two differ by that first error (about the
    # initial sigma), within two of the filter's sigmas everywhere.
    import pymap3d

    csv, from_bag = estimates["csv"][1:], estimates["bag"]
    np.testing.assert_allclose(from_bag[:, 0], csv[:, 0], rtol=0, atol=1e-9)
    offset = np.column_stack(pymap3d.geodetic2ned(*from_bag[:, 1:4].T, *csv[:, 1:4].T))
    assert np.all(np.abs(offset) < 2.0 * csv[:, 10:13])
    assert np.all(np.abs(from_bag[:, 4:7] - csv[:, 4:7]) < 2.0 * csv[:, 13:16])


def test_an_initial_error_is_drawn_only_when_asked_and_said(tmp_path):
    """--initial-error-seed: the first estimate is the truth plus an error within 5 sigma of --initial-std,
    the program and filter.yaml say so; without it the first estimate is the truth."""
    scenario = tmp_path / "drive.yaml"
    scenario.write_text(SHORT_DRIVE.format(imu=", grade: stim300", gnss="mid", gnss_extra=""))
    export = tmp_path / "export"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    truth = np.loadtxt(export / "truth.csv", delimiter=",", skiprows=1, max_rows=1)
    result = run_program("inssim_filter", export, "-o", tmp_path / "drawn", "--initial-std", "2,0.1,0.5",
                         "--initial-error-seed", "4")
    assert result.returncode == 0, result.stderr
    assert "plus an initial error drawn with those sigmas, seed 4" in result.stdout
    assert "seed 4" in (tmp_path / "drawn" / "filter.yaml").read_text()
    first = np.loadtxt(tmp_path / "drawn" / "estimate.csv", delimiter=",", skiprows=1, max_rows=1)
    import pymap3d

    offset = np.array(pymap3d.geodetic2ned(*first[1:4], *truth[1:4]))
    velocity, attitude = first[4:7] - truth[4:7], first[7:10] - truth[7:10]
    assert np.all(offset != 0.0) and np.all(np.abs(offset) < 5 * 2.0)
    assert np.all(velocity != 0.0) and np.all(np.abs(velocity) < 5 * 0.1)
    assert np.all(np.abs(attitude) < 5 * 0.5 * 1.5)  # Euler angles of a rotation about n: within 1.5x at level
    np.testing.assert_allclose(first[10:13], 2.0)
    result = run_program("inssim_filter", export, "-o", tmp_path / "plain")
    assert "(no initial error drawn)" in result.stdout
    plain = np.loadtxt(tmp_path / "plain" / "estimate.csv", delimiter=",", skiprows=1, max_rows=1)
    np.testing.assert_allclose(plain[1:10], truth[1:10], rtol=0, atol=1e-12)  # Euler -> quaternion -> Euler


def test_the_filter_integrates_in_the_runs_gravity_model():
    """A static run in wgs84 gravity, ideal IMU, no GNSS, 120 s: the filter (given the run's model, as every
    program gives it) stays within 1e-6 m of the truth's height; given the series instead, it falls by
    a t^2 / 2 with a the models' 1.4356e-6 m/s^2 difference (1.03 cm), to the 1 % the vertical channel's
    instability adds in 120 s (cosh(t sqrt(2 g / R)) - 1 = 0.6 %)."""
    from inssim_ros.analysis.filter_run import initial_imu_state, settings_for
    from inssim_ros.core.filter.reference_filter import ReferenceFilter
    from inssim_ros.core.nav.earth import GRAVITY_MODELS, GravityChoice

    scenario = parse_scenario({"initial": {"lat_deg": 0.0, "lon_deg": 10.0, "h_m": 0.0, "speed_mps": 0.0,
                                           "roll_deg": 0.0, "pitch_deg": 0.0, "yaw_deg": 0.0},
                               "imu": {"rate_hz": 100}, "earth": {"gravity": "wgs84"},
                               "motion": [[1, 120, 0, 0]]}, source="test")
    stream = SampleStream(scenario)
    chunks = list(stream.chunks())
    heights = {}
    for name in ("wgs84", "series"):
        settings = settings_for(stream.imu_errors, None, use_velocity=False,
                                gravity=GRAVITY_MODELS[GravityChoice(name)])
        engine = ReferenceFilter(initial_imu_state(stream.truth.initial, stream.imu_errors.mounting_rad), settings,
                                 imu_interval_s=0.01)
        heights[name] = np.concatenate([engine.run(c.gyro.measured, c.accel.measured).nav.height_m for c in chunks])
    truth = np.concatenate([c.truth.nav.height_m for c in chunks])
    assert np.abs(heights["wgs84"] - truth).max() < 1e-6
    difference = GRAVITY_MODELS[GravityChoice.SERIES].magnitude(0.0, 0.0) - GRAVITY_MODELS[
        GravityChoice.WGS84].magnitude(0.0, 0.0)
    fall = truth[-1] - heights["series"][-1]
    assert fall == pytest.approx(0.5 * difference * 120.0**2, rel=0.01)


def test_a_filter_started_from_run_yaml_alone_has_the_configured_initial_covariance(tmp_path):
    """inssim_filter on an export whose IMU terms are not the grade's preset: its first 1-sigma of every bias and
    scale factor is the configured sqrt(fixed^2 + turn-on^2 + Gauss-Markov^2) per axis, computed here from the
    datasheet figures (run.yaml is then the only place the filter can have them from; the scenario is deleted)."""
    imu = ("grade: stim300, gyro: {bias_deg_h: [2.0, -1.0, 0.5], bias_turn_on_sigma_deg_h: 7.0, bias_gm_sigma_deg_h: "
           "0.9, scale_factor_turn_on_sigma_ppm: 55.0}, accel: {bias_turn_on_sigma_mg: 1.3, bias_gm_sigma_mg: 0.08, "
           "scale_factor_ppm: 30.0, scale_factor_turn_on_sigma_ppm: [40.0, 50.0, 60.0]}")
    text = ("initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, "
            f"yaw_deg: 30.0}}\nimu: {{rate_hz: 100, {imu}}}\ngnss: {{grade: mid, rate_hz: 1}}\n"
            "motion: [[1, 5, 0, 0]]\n")
    scenario = tmp_path / "drive.yaml"
    scenario.write_text(text)
    export, filtered = tmp_path / "export", tmp_path / "filter"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    scenario.unlink()
    result = run_program("inssim_filter", export, "-o", filtered)
    assert result.returncode == 0, result.stderr
    first = np.loadtxt(filtered / "estimate.csv", delimiter=",", skiprows=1, max_rows=1)
    dph, mg, ppm = np.radians(1.0) / 3600.0, 9.80665e-3, 1e-6
    gyro_bias = np.sqrt(np.array([2.0, -1.0, 0.5]) ** 2 + 7.0**2 + 0.9**2) * dph
    accel_bias = np.full(3, math.hypot(1.3, 0.08)) * mg
    gyro_scale = np.full(3, 55.0) * ppm
    accel_scale = np.sqrt(30.0**2 + np.array([40.0, 50.0, 60.0]) ** 2) * ppm
    np.testing.assert_allclose(first[31:43], np.concatenate([gyro_bias, accel_bias, gyro_scale, accel_scale]),
                               rtol=1e-12)


AIDED_EXTRA = """\
odometer: {rate_hz: 50, lever_arm_m: [-1.2, 0.8, 0.4]}
"""


def aided_drive(*, imu: str = "", gnss_extra: str = "", heading: bool = True):
    """The short drive with a noise-free odometer and (optionally) a noise-free 1.2 m heading baseline."""
    import yaml

    data = yaml.safe_load(SHORT_DRIVE.format(imu=imu, gnss="high", gnss_extra=gnss_extra) + AIDED_EXTRA)
    if heading:
        data["gnss"]["heading"] = {"baseline_m": [0.4, 1.1, -0.1]}
    return parse_scenario(data, source="test")


def test_ideal_data_with_odometer_nhc_and_heading_give_back_the_truth():
    """Ideal IMU mounted [180, 0, 90] deg, noise-free GNSS with 60 s outages, odometer (lever arm [-1.2, 0.8,
    0.4] m), NHC and heading: position within 1 mm RMS and attitude within 1e-5 deg RMS (every update's
    prediction, lever-arm rotation and mounting included, is the truth's)."""
    scenario = aided_drive(imu=", mounting_deg: [180, 0, 90]", gnss_extra=NOISE_FREE + OUTAGES)
    loop = run_closed_loop(SampleStream(scenario), aiding=AidingChoice(odometer=True, nhc=True, heading=True))
    figures = metrics(loop.evaluation)["all"]
    assert figures["horizontal_rms_m"] <= 1e-3 and figures["vertical_rms_m"] <= 1e-3
    assert max(figures["roll_rms_deg"], figures["pitch_rms_deg"], figures["yaw_rms_deg"]) <= 1e-5


def test_vehicle_updates_correct_velocity_and_heading_errors():
    """No GNSS at all, ideal IMU: started 0.3 m/s off in each NED axis and 0.5 deg off in yaw (and told so by its
    initial sigmas), the filter with the odometer + NHC brings the velocity error below 1 cm/s within 60 s, and
    with the heading the yaw error below 0.01 deg; without them neither error shrinks (the Jacobians' signs)."""
    from inssim_ros.analysis.filter_run import initial_imu_state, settings_for, vehicle_measurements, with_aiding
    from inssim_ros.core.filter.reference_filter import Measurements, ReferenceFilter
    from inssim_ros.core.nav.attitude import euler_from_quat_array, quat_from_euler_array
    from inssim_ros.core.nav.mechanization import NavState

    stream = SampleStream(aided_drive(gnss_extra=NOISE_FREE))
    chunks = [c for c in stream.chunks() if c.truth.time_s[-1] <= 110.0]
    start = initial_imu_state(stream.truth.initial, stream.imu_errors.mounting_rad)
    euler = euler_from_quat_array(start.quat_nb) + np.array([0.0, 0.0, math.radians(0.5)])
    wrong = NavState(lat_rad=start.lat_rad, lon_rad=start.lon_rad, height_m=start.height_m,
                     velocity_n=start.velocity_n + 0.3, quat_nb=quat_from_euler_array(euler))
    errors = {}
    for choice in (AidingChoice(), AidingChoice(odometer=True, nhc=True, nhc_std_mps=0.01),
                   AidingChoice(odometer=True, nhc=True, heading=True, nhc_std_mps=0.01)):
        settings = with_aiding(settings_for(stream.imu_errors, None, use_velocity=False), stream, choice)
        settings = replace(settings, initial_velocity_std_mps=np.full(3, 0.5),
                           initial_attitude_std_rad=np.full(3, math.radians(1.0)))
        engine = ReferenceFilter(wrong, settings, imu_interval_s=1.0 / stream.imu_rate_hz)
        for chunk in chunks:
            epochs = chunk.truth.epoch
            known = ~np.isnan(chunk.gnss.heading.heading_rad)
            headings = Measurements(np.searchsorted(epochs, chunk.gnss.epoch[known]),
                                    chunk.gnss.heading.heading_rad[known])
            output = engine.run(chunk.gyro.measured, chunk.accel.measured,
                                vehicle=vehicle_measurements(epochs, chunk, settings, stream.imu_rate_hz),
                                headings=headings)
        truth = chunks[-1].truth.nav
        yaw_error = euler_from_quat_array(output.nav.quat_nb[-1]) - euler_from_quat_array(truth.quat_nb[-1])
        errors[(choice.odometer, choice.heading)] = (np.max(np.abs(output.nav.velocity_n[-1] - truth.velocity_n[-1])),
                                                     abs(math.degrees(yaw_error[2])))
    assert errors[(False, False)][0] > 0.2 and errors[(False, False)][1] > 0.4
    assert errors[(True, False)][0] < 0.01
    assert errors[(True, True)][0] < 0.01 and errors[(True, True)][1] < 0.01, errors


def test_the_program_with_vehicle_aiding_equals_the_closed_loop_in_memory(tmp_path):
    """inssim_filter --odometer --nhc --heading on an export with a wheel_speed odometer and a 0.3 deg heading
    gives the in-memory loop's estimate with the same aiding (to the fixes' rounding through gnss.csv's degrees)
    and records the aiding in filter.yaml; the bag of the run gives the same estimate within two sigmas; on an
    export without an odometer, --odometer is refused naming what is missing."""
    import copy

    import yaml

    outages = ", outage_pattern: {period_s: 100, duration_s: 30, first_start_s: 60}"
    data = yaml.safe_load(SHORT_DRIVE.format(imu=", grade: stim300", gnss="mid", gnss_extra=outages))
    data["motion"] = data["motion"][:2] + data["motion"][2]["repeat"]["motion"][:8]  # 174 s, turns and a climb
    plain_data = copy.deepcopy(data)
    data["odometer"] = {"grade": "wheel_speed", "lever_arm_m": [-1.2, 0.8, 0.4]}
    data["gnss"]["heading"] = {"baseline_m": [1.2, 0.0, 0.0], "std_deg": 0.3}
    scenario = tmp_path / "drive.yaml"
    scenario.write_text(yaml.safe_dump(data))
    export, filtered = tmp_path / "export", tmp_path / "filter"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    result = run_program("inssim_filter", export, "-o", filtered, "--odometer", "--nhc", "0.05", "--heading")
    assert result.returncode == 0, result.stderr
    choice = AidingChoice(odometer=True, nhc=True, heading=True, nhc_std_mps=0.05)
    loop = run_closed_loop(SampleStream(parse_scenario(data, source="test")), aiding=choice)
    estimate = np.loadtxt(filtered / "estimate.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(estimate[:, 1:3], np.degrees(np.column_stack([loop.estimate.lat_rad,
                                                                             loop.estimate.lon_rad])), atol=1e-11)
    np.testing.assert_allclose(estimate[:, 4:7], loop.estimate.velocity_n, atol=1e-8)
    recorded = yaml.safe_load((filtered / "filter.yaml").read_text())
    assert recorded["nhc_std_mps"] == 0.05 and recorded["heading"]["heading_std_rad"] == pytest.approx(
        math.radians(0.3))
    assert recorded["odometer"]["speed_std_mps"] == pytest.approx(0.02)
    # The bag of the same run (odom/wheel, gnss/heading): the same filter from the first IMU epoch, within two of
    # its sigmas of the export's estimate (see test_every_input_layout_gives_the_same_estimate).
    import pymap3d

    bag = tmp_path / "bag"
    assert run_program("inssim_bag", scenario, "-o", bag).returncode == 0
    result = run_program("inssim_filter", bag, "-o", tmp_path / "from_bag", "--odometer", "--nhc", "0.05", "--heading")
    assert result.returncode == 0, result.stderr
    from_bag = np.loadtxt(tmp_path / "from_bag" / "estimate.csv", delimiter=",", skiprows=1)
    csv = estimate[1:]
    offset = np.column_stack(pymap3d.geodetic2ned(*from_bag[:, 1:4].T, *csv[:, 1:4].T))
    assert np.all(np.abs(offset) < 2.0 * csv[:, 10:13])
    assert np.all(np.abs(from_bag[:, 4:7] - csv[:, 4:7]) < 2.0 * csv[:, 13:16])
    plain = tmp_path / "plain.yaml"
    plain.write_text(yaml.safe_dump(plain_data))
    assert run_program("inssim_export", plain, "-o", tmp_path / "plain").returncode == 0
    refused = run_program("inssim_filter", tmp_path / "plain", "-o", tmp_path / "out", "--odometer")
    assert refused.returncode == 2 and "--odometer needs" in refused.stderr and "odometer.csv" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


BRIEF_DRIVE = """\
seed: 4
initial: {{lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}}
imu: {{rate_hz: 50, grade: stim300}}
{gnss}motion:
  - [1, 4, 0, 0]
  - [3, 4, 5, 0]
"""  # 8 s at 50 Hz: 400 IMU epochs


def _refusal(result) -> str:
    """The one error line of a refused run."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1 and lines[0].startswith("inssim_filter: error: "), result.stderr
    return lines[0]


def test_a_run_without_its_fixes_is_refused_unless_no_gnss(tmp_path):
    """This is a GNSS/INS filter: the export and the bag of a run without a receiver are refused naming it, and
    filtered INS-only with --no-gnss (said in a note, no fix used); an export whose gnss.csv is gone likewise."""
    scenario = tmp_path / "ins.yaml"
    scenario.write_text(BRIEF_DRIVE.format(gnss=""))
    export, bag = tmp_path / "export", tmp_path / "bag"
    assert run_program("inssim_export", scenario, "-o", export).returncode == 0
    assert run_program("inssim_bag", scenario, "-o", bag).returncode == 0
    for source in (export, bag):
        line = _refusal(run_program("inssim_filter", source, "-o", tmp_path / "refused"))
        assert str(source) in line and "the run has no GNSS receiver" in line and "--no-gnss" in line
        assert not (tmp_path / "refused").exists()
        result = run_program("inssim_filter", source, "-o", tmp_path / f"ins_{source.name}", "--no-gnss")
        assert result.returncode == 0, result.stderr
        assert "--no-gnss: an INS-only estimate" in result.stderr and ", 0 GNSS fixes used)" in result.stdout
    with_receiver = tmp_path / "gnss.yaml"
    with_receiver.write_text(BRIEF_DRIVE.format(gnss="gnss: {grade: mid, rate_hz: 5}\n"))
    assert run_program("inssim_export", with_receiver, "-o", tmp_path / "cut").returncode == 0
    (tmp_path / "cut" / "gnss.csv").unlink()
    line = _refusal(run_program("inssim_filter", tmp_path / "cut", "-o", tmp_path / "refused"))
    assert "gnss.csv is missing (the run has a 5 Hz receiver)" in line


@pytest.fixture(scope="module")
def brief_bag(tmp_path_factory):
    """The brief drive with a 5 Hz receiver as an inssim_bag bag."""
    folder = tmp_path_factory.mktemp("brief")
    scenario = folder / "drive.yaml"
    scenario.write_text(BRIEF_DRIVE.format(gnss="gnss: {grade: mid, rate_hz: 5}\n"))
    assert run_program("inssim_bag", scenario, "-o", folder / "bag").returncode == 0
    return folder / "bag"


def _nan_rate(message):
    message.angular_velocity.x = math.nan
    return message


def _latitude_200(message):
    message.latitude = 200.0
    return message


@pytest.mark.parametrize(("topic", "number", "change", "expected"), [
    ("/imu/data_raw", 10, _nan_rate, "/imu/data_raw: message 10: angular_velocity.x = nan: expected a number within "
                                     "[-2000, 2000]"),
    ("/imu/data_raw", 10, lambda message: None, "/imu/data_raw: message 10: t_s = 0.22: expected 0.2 (one row per "
                                                "IMU epoch"),
    ("/imu/data_raw", 400, lambda message: None, "/imu/data_raw: 398 IMU messages after the first ground-truth "
                                                 "message, expected 399 (the run: 8 s at 50 Hz"),
    ("/gnss/fix", 3, _latitude_200, "/gnss/fix: message 3: latitude = 200.0: expected a number within [-90, 90]"),
], ids=["nan-rate", "missing-imu-message", "cut-short", "latitude-200"])
def test_a_damaged_bag_is_refused_naming_the_message(brief_bag, tmp_path, topic, number, change, expected):
    """The bag reader checks its messages as the text readers check rows (check_columns): the topic and the
    message number named, nothing written."""
    damaged = tmp_path / "damaged"
    rewrite_bag(brief_bag, damaged, lambda t, n, m: change(m) if (t, n) == (topic, number) else m)
    line = _refusal(run_program("inssim_filter", damaged, "-o", tmp_path / "out"))
    assert str(damaged) in line and expected in line, line
    assert not (tmp_path / "out").exists()
