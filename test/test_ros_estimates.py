"""inssim_ros.ros.estimates: the truth of a bag equals the export's; Odometry, pose and NavSatFix estimates come
back to NED/FRD with their covariances; bag topics are chosen and refused clearly."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pymap3d
import pytest
from conftest import SPEC_A, SPEC_F, run_program
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from inssim_ros.analysis.evaluation_files import load_truth_export
from inssim_ros.cli.evaluate import main as evaluate_main
from inssim_ros.ros.estimates import load_truth_bag

ELLIPSOID = pymap3d.Ellipsoid(semimajor_axis=SPEC_A, semiminor_axis=SPEC_A * (1 - SPEC_F))
SCENARIO = """\
seed: 5
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 20.0}
imu: {rate_hz: 50, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.8, 0.2, -1.2], outages: [{start_s: 30, end_s: 40}]}
motion:
  - [1, 5, 0, 0]
  - [3, 10, 10, 0]
  - [7, 20, 0, -120]
  - [1, 15, 0, 0]
"""
POSE_VARIANCES = (4.0, 9.0, 16.0, 1e-4, 4e-4, 9e-4)  # x, y, z (ENU, m^2), rotation about x, y, z (rad^2)
TWIST_VARIANCES = (0.01, 0.04, 0.09)  # FLU, (m/s)^2


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same scenario as an export folder and as a bag."""
    folder = tmp_path_factory.mktemp("estimates")
    scenario = folder / "drive.yaml"
    scenario.write_text(SCENARIO)
    for program, out in (("inssim_export", folder / "export"), ("inssim_bag", folder / "bag")):
        result = run_program(program, scenario, "-o", out)
        assert result.returncode == 0, result.stderr
    return folder / "export", folder / "bag"


def _estimate_bag(source, target, *, shift_enu=(1.0, -2.0, 3.0), msgtype="nav_msgs/msg/Odometry",
                  topic="/filter/odom"):
    """The bag's ground truth, shifted and given covariances, as ``topic`` of a new bag (Odometry or a pose)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([source], default_typestore=typestore) as reader:
        connections = [c for c in reader.connections if c.topic == "/ground_truth/odom"]
        messages = [(t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages(connections=connections)]
    pose_covariance = np.diag(POSE_VARIANCES).ravel()
    twist_covariance = np.diag([*TWIST_VARIANCES, 1.0, 1.0, 1.0]).ravel()
    with Writer(target, version=9) as writer:
        connection = writer.add_connection(topic, msgtype, typestore=typestore)
        for stamp, message in messages:
            position = message.pose.pose.position
            position.x, position.y, position.z = (position.x + shift_enu[0], position.y + shift_enu[1],
                                                  position.z + shift_enu[2])
            message.pose.covariance = pose_covariance.copy()
            message.twist.covariance = twist_covariance.copy()
            if msgtype == "geometry_msgs/msg/PoseWithCovarianceStamped":
                cls = typestore.types[msgtype]
                message = cls(header=message.header, pose=message.pose)
            writer.write(connection, stamp, typestore.serialize_cdr(message, msgtype))
    return messages


def test_the_bags_truth_equals_the_exports(runs):
    """load_truth_bag against load_truth_export: same epochs, positions within 1e-8 m (through ENU and back),
    velocity and attitude to rounding, same fixes and lever arm."""
    export, bag = runs
    from_export, from_bag = load_truth_export(export), load_truth_bag(bag)
    from_export.nav = from_export.nav.rows(slice(1, None))  # the bag's truth starts at the first IMU epoch
    from_export.time_s = from_export.time_s[1:]
    np.testing.assert_allclose(from_bag.time_s, from_export.time_s, rtol=0, atol=1e-9)
    north, east, down = pymap3d.geodetic2ned(np.degrees(from_bag.nav.lat_rad), np.degrees(from_bag.nav.lon_rad),
                                             from_bag.nav.height_m, np.degrees(from_export.nav.lat_rad),
                                             np.degrees(from_export.nav.lon_rad), from_export.nav.height_m,
                                             ell=ELLIPSOID)
    assert np.abs(np.column_stack([north, east, down])).max() < 1e-8
    np.testing.assert_allclose(from_bag.nav.velocity_n, from_export.nav.velocity_n, rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.abs(np.sum(from_bag.nav.quat_nb * from_export.nav.quat_nb, axis=1)), 1.0,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(from_bag.fix_time_s, from_export.fix_time_s, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(from_bag.lever_arm_v_m, from_export.lever_arm_v_m)
    assert from_bag.outages().tolist() == from_export.outages().tolist()


def test_an_odometry_estimate_comes_back_to_ned_with_its_covariance(runs, tmp_path):
    """A shifted ground truth with known covariances: the position error is the shift (pymap3d), velocity and
    attitude errors vanish, and the sigmas are the covariances rotated from ENU/FLU into NED and Euler angles
    (checked in closed form at level attitude: yaw rotates the body axes in the horizontal plane)."""
    export, bag = runs
    estimate = tmp_path / "estimate"
    messages = _estimate_bag(bag, estimate)
    out = tmp_path / "out"
    result = run_program("inssim_evaluate", export, estimate, "-o", out)  # the only estimate topic: no --topic
    assert result.returncode == 0, result.stderr
    errors = np.loadtxt(out / "errors.csv", delimiter=",", skiprows=1)
    truth = np.loadtxt(export / "truth.csv", delimiter=",", skiprows=1)
    origin = truth[0, 1:4]
    truth = truth[1:]  # the bag's truth starts at the first IMU epoch
    shifted = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z]
                        for _, m in messages])
    lat, lon, height = pymap3d.enu2geodetic(*shifted.T, *origin, ell=ELLIPSOID)
    expected = np.column_stack(pymap3d.geodetic2ned(lat, lon, height, *truth[:, 1:4].T, ell=ELLIPSOID))
    np.testing.assert_allclose(errors[:, 1:4], expected, rtol=0, atol=1e-7)
    assert np.abs(errors[:, 4:7]).max() < 1e-9 and np.abs(errors[:, 7:10]).max() < 1e-9
    level = (np.abs(truth[:, 7]) < 1e-9) & (np.abs(truth[:, 8]) < 1e-9)
    assert np.count_nonzero(level) > 100 and np.ptp(truth[level, 9]) > 100.0  # level epochs over many headings
    yaw = np.radians(truth[level, 9])
    c2, s2 = np.cos(yaw) ** 2, np.sin(yaw) ** 2
    std = errors[level, 10:19]
    np.testing.assert_allclose(std[:, 0:3], np.broadcast_to([3.0, 2.0, 4.0], std[:, 0:3].shape), rtol=1e-12)
    vx, vy, vz = TWIST_VARIANCES  # FLU: forward, left, up
    np.testing.assert_allclose(std[:, 3], np.sqrt(c2 * vx + s2 * vy), rtol=1e-9)
    np.testing.assert_allclose(std[:, 4], np.sqrt(s2 * vx + c2 * vy), rtol=1e-9)
    np.testing.assert_allclose(std[:, 5], np.sqrt(vz), rtol=1e-9)
    about_east, about_north, about_up = POSE_VARIANCES[3:]  # rotations about ENU x, y, z
    np.testing.assert_allclose(np.radians(std[:, 6]), np.sqrt(c2 * about_north + s2 * about_east), rtol=1e-9)
    np.testing.assert_allclose(np.radians(std[:, 7]), np.sqrt(s2 * about_north + c2 * about_east), rtol=1e-9)
    np.testing.assert_allclose(np.radians(std[:, 8]), np.sqrt(about_up), rtol=1e-9)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["normalized_error_rms"]["position_e"] == pytest.approx(1.0 / 2.0, rel=1e-3)  # 1 m over 2 m


def test_a_pose_estimate_has_position_and_attitude_only(runs, tmp_path):
    """PoseWithCovarianceStamped: no velocity error (NaN), the position and attitude as for Odometry."""
    export, bag = runs
    estimate = tmp_path / "pose"
    _estimate_bag(bag, estimate, shift_enu=(0.0, 0.0, 0.0), msgtype="geometry_msgs/msg/PoseWithCovarianceStamped",
                  topic="/pose")
    out = tmp_path / "out"
    result = run_program("inssim_evaluate", export, estimate, "-o", out, "--topic", "/pose")
    assert result.returncode == 0, result.stderr
    errors = np.loadtxt(out / "errors.csv", delimiter=",", skiprows=1)
    assert np.all(np.isnan(errors[:, 4:7])) and np.abs(errors[:, 1:4]).max() < 1e-7
    assert np.abs(errors[:, 7:10]).max() < 1e-9


def test_the_bags_own_fixes_evaluate_against_the_antenna(runs, tmp_path):
    """/gnss/fix of the truth bag as the estimate, --point antenna: the fixes without a fix are left out and said,
    the sigmas are the receiver's, and the errors equal those of gnss.csv against the export."""
    export, bag = runs
    from_bag, from_export = tmp_path / "bag", tmp_path / "export"
    result = run_program("inssim_evaluate", bag, bag, "-o", from_bag, "--topic", "/gnss/fix", "--point", "antenna")
    assert result.returncode == 0, result.stderr
    assert "message(s) without a fix left out" in result.stderr
    assert run_program("inssim_evaluate", export, export / "gnss.csv", "-o", from_export, "--point",
                       "antenna").returncode == 0
    a = np.loadtxt(from_bag / "errors.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(from_export / "errors.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(a[:, 0], b[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a[:, 1:4], b[:, 1:4], rtol=0, atol=1e-6)
    np.testing.assert_allclose(a[:, 10:13], 0.3, rtol=1e-12)


def test_bag_topics_are_chosen_or_refused_with_the_list(runs, tmp_path, capsys):
    """A bag with several estimate topics needs --topic (the error lists them); an unknown topic, a folder that
    is not a bag and a damaged bag are one line each, exit 2."""
    export, bag = runs
    cases = [((bag,), "say which topic holds the estimate"), ((bag, "--topic", "/nope"), "no such topic"),
             ((tmp_path,), "not a rosbag2 bag")]
    damaged = tmp_path / "damaged"
    shutil.copytree(bag, damaged)
    for storage in damaged.glob("*.mcap"):
        storage.write_bytes(storage.read_bytes()[:200])
    cases.append(((damaged, "--topic", "/ground_truth/odom"), "cannot read the bag"))
    for index, (arguments, expected) in enumerate(cases):
        status = evaluate_main([str(export), *map(str, arguments), "-o", str(tmp_path / f"out{index}")])
        stderr = capsys.readouterr().err
        assert status == 2, stderr
        assert expected in stderr and stderr.count("\n") == 1, stderr
