"""The live feed for real consumers (inssim_ros.ros.pacing, .transforms, .diagnostics): lossless fast modes for a
depth-10 subscriber in another process, TF, diagnostics, the GNSS velocity conventions, shared parameter files."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess

import numpy as np
import pytest
from conftest import rotation_zyx, run_program
from geometry_msgs.msg import TwistWithCovarianceStamped  # noqa: F401  (rclpy's message modules, after the path)
from nav_msgs.msg import Odometry
from ros_support import TOPICS, Collector, ros_environment, stamp_ns
from sensor_msgs.msg import FluidPressure, Imu, MagneticField
from test_ros_node import C_FRD_FLU, SCENARIO, read_csv, run_node

from inssim_ros.ros.api import node_command

START_NS = 1_700_000_000_000_000_000
# 60 s at 200 Hz, 10 Hz GNSS with an outage, truth at 200 Hz: the fast-mode case.
MINUTE = """\
seed: 8
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200, grade: stim300}
gnss: {grade: mid, rate_hz: 10, lever_arm_m: [0.8, 0.0, -1.2], outages: [{start_s: 20, end_s: 25}]}
motion:
  - {repeat: {count: 2, motion: [{turn: {duration_s: 15, angle_deg: 90}}, [1, 15, 0, 0]]}}
"""


def grid(count: int, rate_hz: float) -> list[int]:
    """The exact stamps of epochs 1 .. count."""
    return [START_NS + k * round(1e9 / rate_hz) for k in range(1, count + 1)]


def check_complete(collector: Collector, *, seconds: float, outage_fixes: int) -> None:
    """Every IMU and truth epoch at 200 Hz and every fix at 10 Hz arrived once, in order, on the exact grid; a
    velocity for every fix outside the outage, none inside."""
    stamps = {name: [stamp_ns(m) for _, m in collector.received[name]] for name in ("imu", "truth", "fix", "vel")}
    imu_epochs, fixes = round(seconds * 200), round(seconds * 10)
    assert stamps["imu"] == stamps["truth"] == grid(imu_epochs, 200)
    assert stamps["fix"] == grid(fixes, 10)
    outage = {START_NS + round(t * 1e9) for t in np.arange(20.0, 25.0, 0.1).round(1)}
    assert len(outage & set(stamps["fix"])) == outage_fixes
    assert stamps["vel"] == [s for s in stamps["fix"] if s not in outage]


def test_acknowledged_fast_mode_delivers_every_sample_to_a_depth_10_subscriber(tmp_path):
    """realtime_factor 0: one reliable keep-last-10 subscriber in another process receives all 6000 IMU, 300
    fixes, 250 velocities (50 fixes fall in the outage) and 6000 truth messages, in order, on the exact grid;
    the node says it paced by acknowledged windows."""
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "start_time": START_NS * 1e-9},
                         MINUTE.replace("count: 2", "count: 1"), depth=10, events=True, raw=True)
    collector.close()
    check_complete(collector, seconds=30.0, outage_fixes=50)
    assert "acknowledged windows of 5 epochs" in collector.output[0]


def test_progress_paced_fast_mode_follows_the_consumer(tmp_path):
    """pace_topic: the consumer (depth 10) reports the header of every 5th IMU sample it took; the node stays
    ack_window epochs ahead of that and everything arrives, in order, on the grid."""
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "start_time": START_NS * 1e-9,
                                    "pace_topic": "/progress"}, MINUTE.replace("count: 2", "count: 1"), depth=10,
                         events=True, raw=True, progress_topic="/progress", progress_every=5)
    collector.close()
    check_complete(collector, seconds=30.0, outage_fixes=50)
    assert "5 epochs ahead of /progress" in collector.output[0]


@pytest.fixture(scope="module")
def tf_run(tmp_path_factory):
    """The test scenario at realtime_factor 1 with publish_tf at 20 Hz; a transient-local /tf_static subscriber
    created only once the node publishes; /tf and /diagnostics collected; and the scenario's bag."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
    from tf2_msgs.msg import TFMessage

    from inssim_ros.ros.api import SimulatorProcess

    tmp_path = tmp_path_factory.mktemp("tf")
    (tmp_path / "scenario.yaml").write_text(SCENARIO)
    env = ros_environment()
    collector = Collector(env, topics={"imu": TOPICS["imu"], "vel": TOPICS["vel"], "tf": ("/tf", TFMessage)})
    collector.received["diagnostics"] = []
    collector.node.create_subscription(DiagnosticArray, "/diagnostics", collector._keeper("diagnostics"), 10)
    with SimulatorProcess(env=env, scenario=str(tmp_path / "scenario.yaml"), realtime_factor=1.0, publish_tf=True,
                          tf_rate_hz=20.0, start_time=START_NS * 1e-9, wait_for_subscribers=1) as simulator:
        # The late subscriber: once IMU data flows, the static transforms were published before it existed.
        collector.spin_until(lambda: collector.received["imu"], timeout_s=60)
        collector.received["static"] = []
        qos = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
        collector.node.create_subscription(TFMessage, "/tf_static", collector._keeper("static"), qos)
        collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=60)
        collector.drain()
    collector.close()
    assert run_program("inssim_bag", tmp_path / "scenario.yaml", "-o", tmp_path / "bag", "--start-time",
                       str(START_NS * 1e-9)).returncode == 0
    return collector, tmp_path / "bag"


def transforms_of(message) -> dict:
    """child -> (parent, translation, rotation) of a TFMessage (rclpy or rosbags message)."""
    return {t.child_frame_id: (t.header.frame_id, (t.transform.translation.x, t.transform.translation.y,
                                                   t.transform.translation.z),
                               (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
                                t.transform.rotation.w)) for t in message.transforms}


def test_a_late_static_listener_gets_the_bags_transforms(tf_run):
    """/tf_static (transient local) reaches a subscriber created after it was published, with base_link ->
    imu_link, base_link -> gnss_link and map -> enu (the frame of gnss/vel: identity, the axes of map) exactly as
    the bag records them."""
    from rosbags.typesys import Stores, get_typestore
    from test_ros_bag import read_raw

    collector, bag = tf_run
    ((_, live),) = collector.received["static"]
    (_, payload), = read_raw(bag)["/tf_static"]
    recorded = get_typestore(Stores.ROS2_JAZZY).deserialize_cdr(payload, "tf2_msgs/msg/TFMessage")
    assert transforms_of(live) == transforms_of(recorded)
    assert transforms_of(live)["gnss_link"] == ("base_link", (0.5, -0.2, 1.0), (0.0, 0.0, 0.0, 1.0))
    assert transforms_of(live)["enu"] == ("map", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    assert {m.header.frame_id for _, m in collector.received["vel"]} == {"enu"}


def test_tf_carries_the_truth_pose_at_its_rate(tf_run):
    """publish_tf at 20 Hz: map -> base_link every 50 ms of the 4 s run (80 transforms), each the pose of the
    truth odometry with the same stamp (checked against the bag's odometry)."""
    from rclpy.serialization import deserialize_message
    from test_ros_bag import TOPIC_CLASSES, read_raw

    collector, bag = tf_run
    tf = [m for _, m in collector.received["tf"]]
    assert [stamp_ns(m.transforms[0]) for m in tf] == grid(80, 20)
    odometry = {stamp_ns(m): m for m in (deserialize_message(p, TOPIC_CLASSES["/ground_truth/odom"])
                                         for _, p in read_raw(bag)["/ground_truth/odom"])}
    for message in tf:
        (transform,) = message.transforms
        pose = odometry[stamp_ns(transform)].pose.pose
        assert (transform.header.frame_id, transform.child_frame_id) == ("map", "base_link")
        assert (transform.transform.translation.x, transform.transform.translation.y,
                transform.transform.translation.z) == (pose.position.x, pose.position.y, pose.position.z)
        assert transform.transform.rotation == pose.orientation


def test_diagnostics_arrive_once_a_second_with_the_documented_fields(tf_run):
    """/diagnostics at 1 Hz (wall clock, 4 s run: at least 3 messages, about 1 s apart); one status named after
    the node's namespace and name, "/inssim_node: simulator", and a hardware id naming both the scenario and the
    node, level OK, with the counts, the lateness, the lag and the GNSS state."""
    collector, _ = tf_run
    messages = collector.received["diagnostics"]
    assert len(messages) >= 3
    gaps = np.diff([received for received, _ in messages]) * 1e-9
    assert np.all((gaps > 0.5) & (gaps < 2.0)), gaps
    (status,) = messages[-1][1].status
    values = {v.key: v.value for v in status.values}
    assert status.name == "/inssim_node: simulator" and status.level in (b"\x00", b"\x01"), (
        status.name, status.level, status.message)
    assert status.hardware_id == "scenario (/inssim_node)"
    for key in ("state", "pacing", "scenario_time_s", "published.imu", "published.truth", "published.tf",
                "lateness_p50_ms", "lateness_p99_ms", "lateness_max_ms", "lag_ms", "gnss"):
        assert key in values, key
    assert values["pacing"] == "real time" and values["gnss"] in ("fix", "outage")
    assert int(values["published.imu"]) > 100


def test_gnss_velocity_in_the_body_frame_is_the_antenna_velocity_in_base_link(tmp_path):
    """gnss_velocity_frame: body: frame base_link, components C_n^v v^n of gnss.csv's velocity with the attitude
    of truth.csv at the same epoch, FRD turned FLU (to 1e-12 m/s); the covariance rotated the same way."""
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "start_time": START_NS * 1e-9,
                                    "gnss_velocity_frame": "body"})
    collector.close()
    assert run_program("inssim_export", tmp_path / "scenario.yaml", "-o", tmp_path / "export").returncode == 0
    gnss, truth = read_csv(tmp_path / "export" / "gnss.csv"), read_csv(tmp_path / "export" / "truth.csv")
    fixed = gnss[gnss[:, 13] != -1]
    velocities = [m for _, m in collector.received["vel"]]
    assert len(velocities) == len(fixed) == 17
    for message, row in zip(velocities, fixed, strict=True):
        epoch = round(row[0] * 100)
        mat_nv = rotation_zyx(*np.radians(truth[epoch, 7:10]))
        body = C_FRD_FLU @ mat_nv.T @ row[4:7]
        v = message.twist.twist.linear
        assert message.header.frame_id == "base_link"
        assert np.allclose([v.x, v.y, v.z], body, rtol=0, atol=1e-12)
        covariance = np.array(message.twist.covariance).reshape(6, 6)[:3, :3]
        expected = C_FRD_FLU @ mat_nv.T @ np.diag(row[10:13] ** 2) @ mat_nv @ C_FRD_FLU
        assert np.allclose(covariance, expected, rtol=0, atol=1e-15)


SHARED = """\
/**:
  ros__parameters:
    frequency: 30.0
    sensor_timeout: 0.1
    realtime_factor: 0.0
inssim_node:
  ros__parameters:
    scenario: {scenario}
"""


def test_a_shared_parameter_file_runs_and_a_typo_under_the_nodes_name_does_not(tmp_path):
    """Keys of other nodes under /** are ignored with one info line naming them and the file; the same key
    misspelled under inssim_node is an error naming it and the file, exit 2."""
    (tmp_path / "s.yaml").write_text(SCENARIO)
    shared = tmp_path / "shared.yaml"
    shared.write_text(SHARED.format(scenario=tmp_path / "s.yaml"))
    env = {**os.environ, **ros_environment()}
    result = subprocess.run([*node_command(), "--ros-args", "--params-file", str(shared)], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"ignoring frequency, sensor_timeout from the /** section of {shared}" in result.stderr
    assert "inssim_node: done: published 400 imu" in result.stderr and not result.stdout
    typo = tmp_path / "typo.yaml"
    typo.write_text(SHARED.format(scenario=tmp_path / "s.yaml").replace("    scenario:", "    scenaro:"))
    result = subprocess.run([*node_command(), "--ros-args", "--params-file", str(typo)], env=env,
                            capture_output=True, text=True, timeout=120)
    (line,) = result.stderr.splitlines()
    assert result.returncode == 2 and line.startswith("inssim_node: error: parameter scenaro: unknown to inssim_node")
    assert f"(in {typo}, line 8); did you mean scenario?" in line


def test_the_filter_harness_example_finishes_both_ways(tmp_path):
    """scripts/filter_harness_example.py, as a user runs it, in a child process and in-process, on a 40 s drive
    with a 90 deg left turn: all 8000 IMU samples reach the toy filter (paced by its progress), and its integrated
    up rate is the truth's 90 deg plus what the toy leaves in, the Earth rate's vertical part over the 40 s
    (Omega sin 30.5 deg = 2.12e-3 deg/s, 0.085 deg; the transport rate adds under 0.002 deg)."""
    from conftest import REPO, SPEC_OMEGA_IE

    scenario = tmp_path / "drive.yaml"
    scenario.write_text("initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 10.0, roll_deg: 0.0, "
                        "pitch_deg: 0.0, yaw_deg: 0.0}\nimu: {rate_hz: 200}\nmotion:\n  - [1, 10, 0, 0]\n"
                        "  - [7, 20, 0, -90]\n  - [1, 10, 0, 0]\n")
    earth_deg = math.degrees(SPEC_OMEGA_IE * math.sin(math.radians(30.5))) * (40.0 - 0.005)
    env = {**os.environ, **ros_environment()}
    for way in ([], ["--in-process"]):
        # Its own session, so that a failure here takes the simulator it started down with it.
        process = subprocess.Popen([str(REPO / ".venv" / "bin" / "python"), str(REPO / "scripts" /
                                    "filter_harness_example.py"), "--scenario", str(scenario), *way], env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            stdout, stderr = process.communicate(timeout=120)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
        result = subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)
        assert result.returncode == 0, result.stderr
        samples, change, truth = (float(result.stdout.split()[i]) for i in (0, 6, 9))
        assert samples == 8000 and truth == 90.0, result.stdout
        assert abs(change - truth - earth_deg) < 0.005, result.stdout


AIDED = """\
seed: 4
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 8.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 30.0}
imu: {rate_hz: 100, grade: stim300}
gnss: {rate_hz: 5, outages: [{start_s: 2, end_s: 3}], heading: {baseline_m: [0.3, 1.2, 0.0], std_deg: 0.1}}
odometer: {rate_hz: 50, lever_arm_m: [-1.0, 0.8, 0.3], grade: wheel_speed}
barometer: {rate_hz: 20, grade: mems}
magnetometer: {rate_hz: 25, grade: mems, hard_iron_ut: [1, 2, 3]}
motion:
  - {turn: {duration_s: 5, angle_deg: 45}}
"""
AIDED_TOPICS = {"imu": ("/imu/data_raw", Imu), "heading": ("/gnss/heading", Imu), "wheel": ("/odom/wheel", Odometry),
                "pressure": ("/barometer/pressure", FluidPressure), "mag": ("/imu/mag", MagneticField),
                }


def test_the_aiding_sensors_are_published_as_their_files_say(tmp_path):
    """Heading, wheel odometer, barometer and magnetometer over DDS from another process: every sample of
    gnss_heading.csv (with a fix), odometer.csv, barometer.csv and magnetometer.csv arrives once on its stamp,
    heading as the baseline frame's yaw (pi/2 - heading) with the configured variance and unknown rates, the
    wheel speed as twist.linear.x of wheel_link in odom, pressure in Pa, the field in FLU tesla; /tf_static
    places wheel_link at the contact point and gnss_heading_link along the baseline."""
    from tf2_msgs.msg import TFMessage

    topics = {**AIDED_TOPICS, "tf_static": ("/tf_static", TFMessage)}
    collector = run_node(tmp_path, {"realtime_factor": 0.0, "start_time": START_NS * 1e-9}, AIDED, topics=topics)
    collector.close()
    assert run_program("inssim_export", tmp_path / "scenario.yaml", "-o", tmp_path / "export").returncode == 0
    export = tmp_path / "export"
    heading, wheel = read_csv(export / "gnss_heading.csv"), read_csv(export / "odometer.csv")
    pressure, mag = read_csv(export / "barometer.csv"), read_csv(export / "magnetometer.csv")
    received = {name: [m for _, m in collector.received[name]] for name in topics}

    def stamps(name):
        return [stamp_ns(m) for m in received[name]]

    fixed = heading[~np.isnan(heading[:, 1])]
    assert len(fixed) == 20 and len(heading) == 25
    for name, rows in (("heading", fixed), ("wheel", wheel), ("pressure", pressure), ("mag", mag)):
        assert stamps(name) == [START_NS + round(t * 1e9) for t in rows[:, 0]], name
    for message, row in zip(received["heading"], fixed, strict=True):
        q = message.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2))
        assert abs(math.remainder(math.pi / 2 - yaw - math.radians(row[1]), 2 * math.pi)) < 1e-12
        assert message.header.frame_id == "gnss_heading_link"
        assert message.orientation_covariance[8] == pytest.approx(math.radians(0.1) ** 2, rel=1e-12)
        assert message.angular_velocity_covariance[0] == -1 and message.linear_acceleration_covariance[0] == -1
    for message, row in zip(received["wheel"], wheel, strict=True):
        assert (message.header.frame_id, message.child_frame_id) == ("odom", "wheel_link")
        assert message.twist.twist.linear.x == row[1]
        assert message.twist.covariance[0] == pytest.approx(row[2] ** 2, rel=1e-12)
    assert [m.fluid_pressure for m in received["pressure"]] == pressure[:, 1].tolist()
    field = np.array([[m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z] for m in received["mag"]])
    assert np.array_equal(field, mag[:, 1:4] * [1, -1, -1]) and received["mag"][0].header.frame_id == "imu_link"
    transforms = {t.child_frame_id: t.transform for t in received["tf_static"][0].transforms}
    wheel_link = transforms["wheel_link"].translation
    assert [wheel_link.x, wheel_link.y, wheel_link.z] == [-1.0, -0.8, -0.3]
    rotation = transforms["gnss_heading_link"].rotation  # yaw -atan2(1.2, 0.3) in FLU
    assert math.atan2(2 * rotation.w * rotation.z, 1 - 2 * rotation.z**2) == pytest.approx(-math.atan2(1.2, 0.3))
