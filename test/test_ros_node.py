"""The live node over real DDS, in another process: every message, in order, on the exact grid, equal to
inssim_export's files after the documented ENU/FLU conversion."""

from __future__ import annotations

import csv
import math
import os
import subprocess
import time

import numpy as np
import pymap3d
import pytest
from conftest import SPEC_A, SPEC_F, SPEC_OMEGA_IE, rotation_zyx, run_program, spec_gravity
from nav_msgs.msg import Odometry
from ros_support import Collector, ros_environment, stamp_ns
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu

from inssim_ros.ros.api import SimulatorProcess, node_command

START_NS = 1_700_000_000_000_000_000
SCENARIO = """\
seed: 3
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 4.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
imu: {rate_hz: 100, grade: stim300}
gnss: {grade: mid, rate_hz: 5, lever_arm_m: [0.5, 0.2, -1.0], outages: [{start_s: 1.0, end_s: 1.5}]}
motion:
  - [1, 2, 0, 0]
  - {combined: {duration_s: 2, parts: [{turn: {angle_deg: 90}}, {roll_change: {angle_deg: 10}}]}}
"""
ELLIPSOID = pymap3d.Ellipsoid(semimajor_axis=SPEC_A, semiminor_axis=SPEC_A * (1 - SPEC_F))
C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_FRD_FLU = np.diag([1.0, -1.0, -1.0])


def read_csv(path) -> np.ndarray:
    """The values of a CSV file (header skipped)."""
    with path.open() as handle:
        rows = list(csv.reader(handle))[1:]
    return np.array([[float(x) for x in row] for row in rows])


def ros_quaternion(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """q_FLU^ENU of ZYX NED Euler angles, via matrices (SPEC section 1), scipy's [x, y, z, w] with w >= 0."""
    matrix = C_ENU_NED @ rotation_zyx(*np.radians([roll_deg, pitch_deg, yaw_deg])) @ C_FRD_FLU
    quat = Rotation.from_matrix(matrix).as_quat()
    return quat if quat[3] >= 0 else -quat


def run_node(tmp_path, parameters: dict, scenario_text: str = SCENARIO, **collector_options) -> Collector:
    """Start a collector, then the node in a child process on the same isolated domain; wait for it to finish."""
    env = ros_environment()
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(scenario_text)
    collector = Collector(env, **collector_options)
    try:
        with SimulatorProcess(env=env, scenario=str(scenario), wait_for_subscribers=1, **parameters) as simulator:
            collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=120)
            collector.drain()
            assert simulator.wait(10) == 0, simulator.stderr
            collector.output = simulator.output
    except BaseException:
        collector.close()
        raise
    return collector


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    """One run at realtime_factor 0 (as fast as acknowledged) and the matching export."""
    tmp_path = tmp_path_factory.mktemp("fast")
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "start_time": START_NS * 1e-9, "truth_rate_hz": 50.0})
    collector.close()
    export = tmp_path / "export"
    assert run_program("inssim_export", tmp_path / "scenario.yaml", "-o", export).returncode == 0
    return collector, export


def test_every_imu_sample_arrives_once_in_order_on_the_exact_grid(fast_run):
    """400 Imu messages, stamps start + k * 10 ms exactly, in order; FLU rates and specific force are
    imu.csv's increments / dt with y and z negated, to 1e-12 relative."""
    collector, export = fast_run
    imu = [msg for _, msg in collector.received["imu"]]
    expected = read_csv(export / "imu.csv")
    assert len(imu) == len(expected) == 400
    assert [stamp_ns(m) for m in imu] == [START_NS + k * 10_000_000 for k in range(1, 401)]
    angular = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu])
    linear = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z] for m in imu])
    assert np.allclose(angular, expected[:, 1:4] * 100.0 * [1, -1, -1], rtol=1e-12, atol=1e-12 * 1e-3)
    assert np.allclose(linear, expected[:, 4:7] * 100.0 * [1, -1, -1], rtol=1e-12, atol=1e-12 * 10)
    assert all(m.orientation_covariance[0] == -1.0 and m.header.frame_id == "imu_link" for m in imu)
    assert imu[0].angular_velocity_covariance[0] == pytest.approx((0.15 * math.pi / 180 / 60) ** 2 * 100, rel=1e-12)


def test_gnss_messages_equal_gnss_csv_in_enu(fast_run):
    """20 fixes at 5 Hz (3 in the outage [1.0, 1.5) s: NO_FIX, NaN, covariance unknown); latitude, longitude,
    height and the ENU velocity equal gnss.csv to 1e-12; covariance diagonal known, ENU order, from the grade.
    A velocity only with a fix (17 of them, as drivers publish it), never NaN, in the world-fixed frame "enu"."""
    collector, export = fast_run
    fixes = [msg for _, msg in collector.received["fix"]]
    velocities = {stamp_ns(msg): msg for _, msg in collector.received["vel"]}
    expected = read_csv(export / "gnss.csv")
    assert len(fixes) == len(expected) == 20 and len(velocities) == len(collector.received["vel"]) == 17
    assert [stamp_ns(m) for m in fixes] == [START_NS + round(t * 1e9) for t in expected[:, 0]]
    for fix, row in zip(fixes, expected, strict=True):
        if row[13] == -1:
            assert fix.status.status == -1 and math.isnan(fix.latitude)
            assert fix.position_covariance_type == fix.COVARIANCE_TYPE_UNKNOWN
            assert stamp_ns(fix) not in velocities
            continue
        assert fix.status.status == 1 and fix.position_covariance_type == fix.COVARIANCE_TYPE_DIAGONAL_KNOWN
        assert (fix.latitude, fix.longitude, fix.altitude) == pytest.approx(tuple(row[1:4]), rel=1e-12)
        velocity = velocities[stamp_ns(fix)]
        v = velocity.twist.twist.linear
        assert velocity.header.frame_id == "enu" and not np.any(np.isnan(velocity.twist.covariance))
        assert (v.x, v.y, v.z) == pytest.approx((row[5], row[4], -row[6]), rel=1e-12, abs=1e-12)
        assert list(fix.position_covariance[::4]) == pytest.approx([row[8] ** 2, row[7] ** 2, row[9] ** 2])
    assert sum(row[13] == -1 for row in expected) == 3  # 1.0, 1.2, 1.4 s


def test_truth_odometry_equals_truth_csv_in_map_enu(fast_run):
    """Truth at 50 Hz: position = pymap3d ENU of truth.csv about the initial position (1e-6 m), orientation =
    q_NED^ENU q_b^n q_FLU^FRD of its Euler angles (1e-12), twist linear = FLU body velocity."""
    collector, export = fast_run
    odometry = [msg for _, msg in collector.received["truth"]]
    truth = read_csv(export / "truth.csv")[2::2]  # rows at 20 ms from t = 0.02 s
    assert len(odometry) == len(truth) == 200
    origin = read_csv(export / "truth.csv")[0]
    for msg, row in zip(odometry, truth, strict=True):
        assert stamp_ns(msg) == START_NS + round(row[0] * 1e9)
        assert (msg.header.frame_id, msg.child_frame_id) == ("map", "base_link")
        p = msg.pose.pose.position
        east, north, up = pymap3d.geodetic2enu(*row[1:4], *origin[1:4], ell=ELLIPSOID)
        assert np.allclose([p.x, p.y, p.z], [east, north, up], rtol=0, atol=1e-6)
        o = msg.pose.pose.orientation
        assert np.allclose([o.x, o.y, o.z, o.w], ros_quaternion(*row[7:10]), rtol=0, atol=1e-12)
        body = rotation_zyx(*np.radians(row[7:10])).T @ row[4:7]
        v = msg.twist.twist.linear
        assert np.allclose([v.x, v.y, v.z], C_FRD_FLU @ body, rtol=0, atol=1e-12)


def test_static_level_imu_reads_gravity_up_and_earth_rate_and_yaw_zero_faces_east(tmp_path):
    """An ideal IMU at rest, level, heading east (NED yaw 90 deg): linear_acceleration = [0, 0, +g] (SPEC
    gravity), angular_velocity = FLU of C_n^b w_ie^n = [0, Omega cos L, Omega sin L] (x points east, y north),
    and the published orientation is the identity (ROS yaw 0 faces east), to 1e-12; its covariance says so: a
    known diagonal (not the "unknown" of all zeros, nor -1) whose 1-sigma is within that 1e-12 rad."""
    static = ("seed: 1\ninitial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, "
              "pitch_deg: 0.0, yaw_deg: 90.0}\nimu: {rate_hz: 50}\nmotion:\n  - [1, 1, 0, 0]\n")
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "publish_orientation": True}, static,
                         topics={"imu": ("/imu/data", Imu)})
    collector.close()
    imu = [msg for _, msg in collector.received["imu"]]
    assert len(imu) == 50
    lat = math.radians(30.5)
    gravity = spec_gravity(lat, 20.0)
    for msg in imu:
        a, w, q = msg.linear_acceleration, msg.angular_velocity, msg.orientation
        assert np.allclose([a.x, a.y, a.z], [0.0, 0.0, gravity], rtol=0, atol=1e-12 * gravity)
        assert np.allclose([w.x, w.y, w.z], [0.0, SPEC_OMEGA_IE * math.cos(lat), SPEC_OMEGA_IE * math.sin(lat)],
                           rtol=0, atol=1e-12 * SPEC_OMEGA_IE)
        assert np.allclose([q.x, q.y, q.z, q.w], [0.0, 0.0, 0.0, 1.0], rtol=0, atol=1e-12)
        covariance = np.reshape(msg.orientation_covariance, (3, 3))
        assert np.all(np.diag(covariance) > 0.0) and np.all(np.sqrt(np.diag(covariance)) <= 1e-12)
        assert np.count_nonzero(covariance - np.diag(np.diag(covariance))) == 0


def test_sim_time_subscribers_follow_the_published_clock(tmp_path):
    """publish_clock at realtime_factor 10: a use_sim_time subscriber's clock reads simulated time (never the
    wall clock) and never runs ahead of the last stamp; every IMU stamp has its /clock tick, the ticks are
    increasing, and the 4 s scenario takes at least 0.4 s of wall time."""
    began = time.monotonic()
    collector = run_node(tmp_path, {"realtime_factor": 10.0, "publish_clock": True, "start_time": 100.0},
                         clock=True, use_sim_time=True)
    wall_s = time.monotonic() - began
    collector.close()
    ticks = [msg.clock.sec * 1_000_000_000 + msg.clock.nanosec for _, msg in collector.received["clock"]]
    stamps = [stamp_ns(msg) for _, msg in collector.received["imu"]]
    assert len(stamps) == 400 and set(stamps) <= set(ticks) and ticks == sorted(set(ticks))
    sim_times = np.array(collector.sim_times)
    assert np.all((sim_times >= 100_000_000_000) & (sim_times <= stamps[-1]))
    assert wall_s >= 0.4


def test_sigint_stops_cleanly_and_bad_parameters_exit_2(tmp_path):
    """SIGINT during a real-time run: exit 130 with an "interrupted" line and no traceback. Unknown, mistyped or
    out-of-range parameters: one line naming it, exit 2."""
    env = ros_environment()
    with SimulatorProcess(env=env, realtime_factor=1.0) as simulator:
        time.sleep(1.0)
        status = simulator.stop()
    assert status == 130 and "Traceback" not in simulator.stderr
    assert any("interrupted" in line for line in simulator.output)
    for parameters, message in (({"sed": 1}, "parameter sed: unknown to inssim_node; did you mean seed? (its "
                                             "parameters: scenario, seed"),
                                ({"seed": "abc"}, "parameter seed: expected an integer"),
                                ({"realtime_factor": -1.0}, "parameter realtime_factor: must be within [0, 1000]"),
                                ({"scenario": str(tmp_path / "none.yaml")}, "none.yaml: cannot read the file")):
        result = subprocess.run(node_command(**parameters), env={**os.environ, **env},
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1


def test_in_process_simulator_beside_the_users_node(tmp_path):
    """create_simulator_node in the test's own context and executor, next to a subscriber node: every IMU
    sample of the run arrives (realtime_factor 0, waiting for the subscriber), and finished is set."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy

    from inssim_ros.ros.api import create_simulator_node

    env = ros_environment()
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        simulator = create_simulator_node(context=context, scenario=str(scenario), realtime_factor=0.0,
                                          wait_for_subscribers=1)
        user = Node("my_filter", context=context)
        received = []
        user.create_subscription(Imu, "/imu/data_raw", received.append,
                                 QoSProfile(depth=10_000, reliability=QoSReliabilityPolicy.RELIABLE))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(simulator)
        executor.add_node(user)
        simulator.start()
        deadline = time.monotonic() + 60
        while not (simulator.finished.is_set() and len(received) == 400) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert simulator.error is None and len(received) == 400
        assert [stamp_ns(m) for m in received] == sorted(stamp_ns(m) for m in received)
        simulator.stop()
        simulator.destroy_node()
        user.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_qos_overrides_and_loop_in_process(tmp_path):
    """QoSOverridingOptions: qos_overrides./imu/data_raw.publisher.reliability := best_effort switches the IMU
    publisher (the others stay reliable); loop: the scenario starts again with stamps that keep increasing
    by one IMU interval across the seam."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, QoSReliabilityPolicy

    from inssim_ros.ros.api import create_simulator_node
    from inssim_ros.ros.messages import Topic

    env = ros_environment()
    scenario = tmp_path / "tiny.yaml"
    scenario.write_text("initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, "
                        "pitch_deg: 0.0, yaw_deg: 0.0}\nimu: {rate_hz: 100}\nmotion:\n  - [1, 0.5, 0, 0]\n")
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        simulator = create_simulator_node(context=context, scenario=str(scenario), realtime_factor=0.0, loop=True,
                                          wait_for_subscribers=1, **{
                                              "qos_overrides./imu/data_raw.publisher.reliability": "best_effort"})
        publishers = simulator.publishers_by_topic
        assert publishers[Topic.IMU].qos_profile.reliability == QoSReliabilityPolicy.BEST_EFFORT
        assert publishers[Topic.TRUTH].qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
        user = Node("user", context=context)
        received = []
        user.create_subscription(Odometry, "/ground_truth/odom", received.append,
                                 QoSProfile(depth=10_000, reliability=QoSReliabilityPolicy.RELIABLE))
        user.create_subscription(Imu, "/imu/data_raw", lambda msg: None,
                                 QoSProfile(depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(simulator)
        executor.add_node(user)
        simulator.start()
        deadline = time.monotonic() + 60
        while len(received) < 160 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        simulator.stop()
        stamps = [stamp_ns(m) for m in received[:160]]
        assert len(stamps) == 160 and np.all(np.diff(stamps) == 10_000_000)  # 3 passes of 50, seamless grid
        assert simulator.stats.passes >= 3
        simulator.destroy_node()
        user.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_in_process_parameters_are_refused_with_the_command_lines_words(tmp_path):
    """create_simulator_node (parameter_overrides, no command line) refuses what the command line would, with the
    same line: a NaN, an invalid topic or frame name, a value not among the choices, an unknown parameter."""
    import rclpy
    from rclpy.context import Context

    from inssim_ros.ros.api import create_simulator_node
    from inssim_ros.ros.node import ConfigurationError
    from inssim_ros.ros.parameters import SIMULATOR, CommandLineError, check_command

    env = ros_environment()
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        for name, value, text in (("realtime_factor", float("nan"), "nan"), ("pace_topic", "my progress", None),
                                  ("truth_topic", "truth/2nd", None), ("map_frame", "/map", None),
                                  ("gnss_velocity_frame", "ned", None), ("sed", 1, None)):
            with pytest.raises(CommandLineError) as command_line:
                check_command(["inssim_node", "--ros-args", "-p", f"{name}:={text or value}"], SIMULATOR)
            with pytest.raises(ConfigurationError) as in_process:
                create_simulator_node(context=context, **{name: value})
            assert str(in_process.value) == str(command_line.value), name
            assert in_process.value.parameter == name
    finally:
        rclpy.shutdown(context=context)
