"""Trajectory-file input by exact inverse mechanization (SPEC section 5): closed loops and analytic paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from conftest import EPS, SCENARIOS, run_program, run_whole

from inssim_ros.core.nav import earth
from inssim_ros.core.nav.attitude import euler_from_quat_array, quat_mul, rotvec_from_quat_array
from inssim_ros.core.scenario.scenario import parse_scenario
from inssim_ros.core.truth.inverse import TrajectoryTruthStream
from inssim_ros.core.truth.motion import TruthStream
from inssim_ros.core.truth.recorded import open_truth_stream
from inssim_ros.outputs.csv_files import TRUTH_COLUMNS, initial_solution, truth_rows, write_rows


def trajectory_scenario(path, rate_hz: float = 200.0, fmt: str = "csv"):
    """A scenario that names a trajectory file."""
    return parse_scenario({"imu": {"rate_hz": rate_hz}, "trajectory": {"file": str(path), "format": fmt}},
                          source=str(path.parent / "scenario.yaml"))


def read_csv(path) -> np.ndarray:
    """Values of a CSV file with a header."""
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def attitude_difference_rad(quat_a: np.ndarray, quat_b: np.ndarray) -> np.ndarray:
    """Rotation angle between each pair of attitudes."""
    conj = quat_a * np.array([1.0, -1.0, -1.0, -1.0])
    return np.linalg.norm(rotvec_from_quat_array(np.array([quat_mul(tuple(a), tuple(b))
                                                           for a, b in zip(conj, quat_b, strict=True)])), axis=1)


# The attitude a CSV row carries is ZYX Euler angles in degrees, each exact only to a few ulps of its size
# (<= pi rad): 4 eps pi per angle, three angles. An increment is the difference of two such attitudes.
CSV_ATTITUDE_FLOOR_RAD = 2 * 3 * 4 * EPS * math.pi


def test_the_vehicle_truth_fed_back_gives_the_same_imu(tmp_path):
    """inssim_export on the vehicle scenario, then on its own truth.csv as a trajectory file: imu_true.csv
    agrees to 1e-9 of each increment, or, for the gyro increments, to the attitude resolution of the CSV
    (Earth-rate-sized increments, 3.7e-7 rad, are within a few ulps of the file's Euler angles)."""
    first, second = tmp_path / "first", tmp_path / "second"
    assert run_program("inssim_export", SCENARIOS / "vehicle.yaml", "-o", first).returncode == 0
    (first / "back.yaml").write_text("imu: {rate_hz: 200}\ntrajectory: {file: truth.csv, format: csv}\n")
    result = run_program("inssim_export", first / "back.yaml", "-o", second)
    assert result.returncode == 0, result.stderr
    original, again = read_csv(first / "imu_true.csv"), read_csv(second / "imu_true.csv")
    np.testing.assert_array_equal(again[:, 0], original[:, 0])
    dtheta, dtheta_again = original[:, 1:4], again[:, 1:4]
    dvel, dvel_again = original[:, 4:7], again[:, 4:7]
    dvel_error = np.linalg.norm(dvel_again - dvel, axis=1)
    assert (dvel_error <= 1e-9 * np.linalg.norm(dvel, axis=1)).all()
    dtheta_error = np.linalg.norm(dtheta_again - dtheta, axis=1)
    assert (dtheta_error <= 1e-9 * np.linalg.norm(dtheta, axis=1) + CSV_ATTITUDE_FLOOR_RAD).all()
    # And the truth is the same trajectory: position, velocity and attitude as written.
    truth, truth_again = read_csv(first / "truth.csv"), read_csv(second / "truth.csv")
    np.testing.assert_allclose(truth_again[:, 1:3], truth[:, 1:3], rtol=0, atol=1e-12)  # degrees: 0.1 mm
    np.testing.assert_allclose(truth_again[:, 3:7], truth[:, 3:7], rtol=0, atol=1e-9)
    assert "positions and velocities" not in result.stderr


def hour_long_vehicle():
    """The shipped vehicle drive repeated to an hour (3535 s of it, plus 65 s at rest)."""
    data = yaml.safe_load((SCENARIOS / "vehicle.yaml").read_text())
    data["motion"] = [{"repeat": {"count": 7, "motion": data["motion"]}}, [1, 65, 0, 0]]
    return parse_scenario(data, source="vehicle-1h")


def test_an_hour_of_driving_fed_back_closes_to_a_millimetre(tmp_path):
    """1 h at 200 Hz through truth.csv and back: within 1 mm, 1e-6 m/s and 1e-7 deg of the original at every
    epoch (the issue's bounds; the inverse reaches the file's velocity and attitude at each epoch, and the
    position is their integral by the same algorithm)."""
    original = TruthStream(hour_long_vehicle())
    path = tmp_path / "truth.csv"
    with path.open("w") as handle:
        handle.write(",".join(TRUTH_COLUMNS) + "\n")
        write_rows(handle, truth_rows(np.zeros(1), initial_solution(original.initial)))
        for chunk in original.chunks(chunk_size=50_000):
            write_rows(handle, truth_rows(chunk.time_s, chunk.nav))
    again = TrajectoryTruthStream(trajectory_scenario(path))
    assert again.last_epoch == original.last_epoch == 720_000 and not again.interpolated
    worst = np.zeros(3)
    for a, b in zip(original.chunks(chunk_size=50_000), again.chunks(chunk_size=50_000), strict=True):
        position = np.linalg.norm(earth.geodetic_to_ecef(a.nav.lat_rad, a.nav.lon_rad, a.nav.height_m)
                                  - earth.geodetic_to_ecef(b.nav.lat_rad, b.nav.lon_rad, b.nav.height_m), axis=1)
        velocity = np.abs(a.nav.velocity_n - b.nav.velocity_n).max(axis=1)
        attitude = np.degrees(attitude_difference_rad(a.nav.quat_nb, b.nav.quat_nb))
        worst = np.maximum(worst, [position.max(), velocity.max(), attitude.max()])
    assert worst[0] <= 1e-3 and worst[1] <= 1e-6 and worst[2] <= 1e-7, worst


# A closed-form path for the interpolation test: east at V, weaving north A sin(W t), climbing B (1 - cos(W2 t)).
LAT0, LON0, H0 = math.radians(30.5), math.radians(114.3), 50.0
V, A, W, B, W2 = 20.0, 40.0, 2 * math.pi / 90, 30.0, 2 * math.pi / 300


def geodetic_path(enu: np.ndarray, enu_velocity: np.ndarray):
    """Exact geodetic position, NED velocity and ZYX attitude (along the velocity, roll 0) of a path given in
    the ENU tangent plane at (LAT0, LON0, H0)."""
    mat_e_enu = earth.mat_enu_from_ecef(LAT0, LON0).T
    lat, lon, height = earth.ecef_to_geodetic(earth.geodetic_to_ecef(LAT0, LON0, H0) + enu @ mat_e_enu.T)
    velocity_e = enu_velocity @ mat_e_enu.T
    local = np.array([earth.mat_enu_from_ecef(la, lo) @ v for la, lo, v in zip(lat, lon, velocity_e, strict=True)])
    velocity_n = np.column_stack([local[:, 1], local[:, 0], -local[:, 2]])
    euler = np.column_stack([np.zeros(len(lat)), np.arctan2(-velocity_n[:, 2], np.hypot(*velocity_n[:, :2].T)),
                             np.arctan2(velocity_n[:, 1], velocity_n[:, 0])])
    return lat, lon, height, velocity_n, euler


def analytic_path(t: np.ndarray):
    """The weaving, climbing path at times t (see geodetic_path for what is returned)."""
    enu = np.column_stack([V * t, A * np.sin(W * t), B * (1 - np.cos(W2 * t))])
    enu_velocity = np.column_stack([np.full_like(t, V), A * W * np.cos(W * t), B * W2 * np.sin(W2 * t)])
    return geodetic_path(enu, enu_velocity)


def write_trajectory(path, t: np.ndarray, lat, lon, height, velocity_n, euler) -> None:
    """A trajectory CSV from SI arrays."""
    with path.open("w") as handle:
        handle.write(",".join(TRUTH_COLUMNS) + "\n")
        write_rows(handle, np.column_stack([t, np.degrees(lat), np.degrees(lon), height, velocity_n,
                                            np.degrees(euler)]))


def test_a_10_hz_closed_form_path_is_followed_within_its_derived_bound(tmp_path):
    """30 min of the path sampled at 10 Hz, IMU at 200 Hz: the forward mechanization of that IMU stays within
    the bound derived from the algorithm, and so within the issue's 1 cm, of the analytic path.

    The mechanized velocity equals the velocity spline at every IMU epoch and the position is its integral,
    so the position error is at most (a) the spline's error integrated, (5/384) h^4 max|v''''| T, plus (b)
    the trapezoidal position update over dt, (dt^2 / 12) max|v''| T; max|v''''| = A W^5 + B W2^5 and
    max|v''| = A W^3 + B W2^3 (the NED frame's turning along the path adds terms ~v/R smaller).
    """
    duration, h, dt = 1800.0, 0.1, 1.0 / 200.0
    t = np.arange(0, duration + h / 2, h)
    path = tmp_path / "path.csv"
    write_trajectory(path, t, *analytic_path(t))
    stream = TrajectoryTruthStream(trajectory_scenario(path))
    assert stream.interpolated
    chunk = run_whole(stream)
    nav = stream.mechanizer().run(chunk.dtheta_v, chunk.dvel_v)
    spline_term = 5 / 384 * h**4 * (A * W**5 + B * W2**5) * duration
    trapezoid_term = dt**2 / 12 * (A * W**3 + B * W2**3) * duration
    bound = spline_term + trapezoid_term
    assert bound < 0.01
    check = slice(9, None, 20)  # every 0.1 s, halfway between the file's rows
    lat_a, lon_a, height_a, velocity_a, euler_a = analytic_path(chunk.time_s[check])
    error = np.linalg.norm(earth.geodetic_to_ecef(nav.lat_rad[check], nav.lon_rad[check], nav.height_m[check])
                           - earth.geodetic_to_ecef(lat_a, lon_a, height_a), axis=1)
    assert error.max() <= bound
    assert np.abs(nav.velocity_n[check] - velocity_a).max() <= 5 / 384 * h**4 * (A * W**5 + B * W2**5) * 2
    attitude_error = np.abs((euler_from_quat_array(nav.quat_nb[check]) - euler_a + np.pi) % (2 * np.pi) - np.pi)
    assert attitude_error.max() < 1e-9  # the attitude spline, O(h^3): the path turns at <= 0.14 rad/s


def turning_file(tmp_path, *, n: int = 400, rate_hz: float = 50.0, position_scale: float = 1.0):
    """A 50 Hz file of a vehicle on a 750 m radius arc at 15 m/s, its positions optionally scaled (so they
    disagree with its velocities by that factor)."""
    t = np.arange(n) / rate_hz
    radius, speed = 750.0, 15.0
    angle = speed / radius * t
    enu = np.column_stack([radius * (1 - np.cos(angle)), radius * np.sin(angle), np.zeros_like(t)])
    enu_velocity = speed * np.column_stack([np.sin(angle), np.cos(angle), np.zeros_like(t)])
    *_, velocity_n, euler = geodetic_path(enu, enu_velocity)
    lat, lon, height, *_ = geodetic_path(enu * position_scale, enu_velocity)
    path = tmp_path / f"drive-{position_scale}.csv"
    write_trajectory(path, t, lat, lon, height, velocity_n, euler)
    return path


def test_chunking_does_not_change_a_bit_and_the_mechanizer_reproduces_the_truth(tmp_path):
    """Chunks of 1, 333 or all epochs give identical arrays, and the stream's mechanizer fed its increments
    gives its truth bit for bit (the truth is the forward mechanization of the IMU)."""
    stream = TrajectoryTruthStream(trajectory_scenario(turning_file(tmp_path), rate_hz=200.0))
    whole = run_whole(stream)
    for chunk_size in (1, 333):
        parts = list(stream.chunks(chunk_size=chunk_size))
        np.testing.assert_array_equal(np.concatenate([p.dtheta_v for p in parts]), whole.dtheta_v)
        np.testing.assert_array_equal(np.concatenate([p.nav.quat_nb for p in parts]), whole.nav.quat_nb)
    nav = stream.mechanizer().run(whole.dtheta_v, whole.dvel_v)
    for name in ("lat_rad", "lon_rad", "height_m", "velocity_n", "quat_nb"):
        np.testing.assert_array_equal(getattr(nav, name), getattr(whole.nav, name))


def test_the_truth_meets_the_files_velocity_and_attitude_at_its_rows(tmp_path):
    """At epochs that are rows of the file (50 Hz rows, 200 Hz IMU: every fourth), velocity and attitude equal
    the row's to rounding, while the epochs between are interpolated."""
    path = turning_file(tmp_path)
    stream = TrajectoryTruthStream(trajectory_scenario(path))
    assert stream.interpolated
    chunk = run_whole(stream)
    rows = slice(3, None, 4)
    np.testing.assert_allclose(chunk.nav.velocity_n[rows], stream.data.velocity_n[1:len(chunk) // 4 + 1], rtol=0,
                               atol=1e-12)
    assert attitude_difference_rad(chunk.nav.quat_nb[rows], stream.data.quat_nb[1:len(chunk) // 4 + 1]).max() < 1e-14


def test_disagreeing_positions_and_velocities_are_told_with_their_size(tmp_path):
    """Positions 1 % off the velocities: the stream says by how much (1 % of the 119.7 m driven), and the
    truth follows the velocities. Exactly consistent positions say nothing (the spline's integral of the
    velocity is exact to (h^4 / 720) max|v| T ~ 1e-13 m here)."""
    stream = TrajectoryTruthStream(trajectory_scenario(turning_file(tmp_path, position_scale=1.01)))
    assert stream.position_mismatch_m == pytest.approx(0.01 * 15 * 399 / 50, rel=0.01)
    assert any("positions and velocities" in note and "m from the positions" in note for note in stream.notes())
    consistent = TrajectoryTruthStream(trajectory_scenario(turning_file(tmp_path)))
    assert consistent.position_mismatch_m < 1e-6 and consistent.notes() == []


def test_the_gins_layout_gives_the_same_truth(tmp_path):
    """The same trajectory as week/seconds-of-week text gives the same stream as the CSV, to the time
    resolution of seconds of week: ulp(3.5e5 s) = 5.8e-11 s moves the knots, so the velocity targets by
    |a| ulp (a = v^2 / R = 0.3 m/s^2 here), and an increment by at most twice that."""
    csv_path = turning_file(tmp_path)
    rows = read_csv(csv_path)
    sow = 345600.0 + rows[:, 0]
    gins_path = tmp_path / "drive.nav"
    with gins_path.open("w") as handle:
        handle.write("# week sow lat lon h vn ve vd roll pitch yaw\n")
        table = np.column_stack([np.full(len(rows), 2345.0), sow, rows[:, 1:]])
        handle.write("".join(" ".join(map(repr, row)) + "\n" for row in table.tolist()))
    a = run_whole(open_truth_stream(trajectory_scenario(csv_path)))
    b = run_whole(open_truth_stream(trajectory_scenario(gins_path, fmt="gins")))
    tolerance = 2 * 15.0**2 / 750.0 * np.spacing(sow.max())
    np.testing.assert_allclose(b.dvel_v, a.dvel_v, rtol=0, atol=tolerance)
    np.testing.assert_allclose(b.nav.velocity_n, a.nav.velocity_n, rtol=0, atol=tolerance)


def test_shipped_trajectories_run_and_are_what_the_script_writes(tmp_path):
    """config/trajectories: each scenario runs; the files are what scripts/make_trajectories.py writes: the same
    header and rows, every value to the rounding of its computation (numpy's sin/cos are SIMD kernels chosen by
    the CPU, whose last bit differs between machines, and the ECEF -> geodetic height amplifies it to 1e-9 m;
    the files were written on another machine): positions to 1e-8 m, velocities to 1e-12 m/s, angles to 1e-11
    deg, times exactly."""
    import subprocess
    import sys

    from conftest import REPO

    subprocess.run([sys.executable, str(REPO / "scripts" / "make_trajectories.py"), "--output-dir", str(tmp_path)],
                   check=True, capture_output=True)
    for name in ("projectile", "aircraft"):
        shipped = REPO / "config" / "trajectories" / f"{name}.csv"
        written = (tmp_path / f"{name}.csv").read_text().splitlines()
        assert written[0] == shipped.read_text().splitlines()[0]
        metre_deg = 1.0 / 111_000.0
        tolerance = np.array([0.0, 1e-8 * metre_deg, 1e-8 * metre_deg, 1e-8, 1e-12, 1e-12, 1e-12, 1e-11, 1e-11,
                              1e-11])
        assert np.all(np.abs(read_csv(tmp_path / f"{name}.csv") - read_csv(shipped)) <= tolerance)
        from inssim_ros.core.scenario.scenario import load_scenario

        stream = open_truth_stream(load_scenario(REPO / "config" / "trajectories" / f"{name}.yaml"))
        chunk = run_whole(stream)
        assert np.isfinite(chunk.dvel_v).all() and stream.notes() == []


def test_rows_between_imu_epochs_are_not_dropped_silently(tmp_path):
    """A 50 Hz file for a 20 Hz IMU: the notes say the rows between epochs only shape the interpolation."""
    stream = TrajectoryTruthStream(trajectory_scenario(turning_file(tmp_path), rate_hz=20.0))
    assert stream.interpolated
    assert any("400 rows for 160 IMU epochs" in note for note in stream.notes())


def test_a_trajectory_file_is_inverted_in_the_selected_gravity(tmp_path):
    """A file at rest, earth.gravity wgs84: the inverse gives an IMU that reads TR8350.2's gravity (to 1e-12
    relative, averaged over the run) and the truth stays on the file's position."""
    from conftest import tr8350_gravity

    t = np.arange(0.0, 10.01, 1.0)
    lat, height = math.radians(52.0), 250.0
    path = tmp_path / "still.csv"
    write_trajectory(path, t, np.full(t.shape, lat), np.full(t.shape, math.radians(4.0)), np.full(t.shape, height),
                     np.zeros((len(t), 3)), np.zeros((len(t), 3)))
    stream = TrajectoryTruthStream(parse_scenario({"imu": {"rate_hz": 100}, "earth": {"gravity": "wgs84"},
                                                   "trajectory": {"file": str(path)}},
                                                  source=str(tmp_path / "scenario.yaml")))
    chunk = run_whole(stream)
    assert np.mean(chunk.dvel_v[:, 2]) * 100 == pytest.approx(-tr8350_gravity(lat, height), rel=1e-12)
    assert np.abs(chunk.nav.height_m - height).max() < 1e-9
