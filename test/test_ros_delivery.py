"""What the live node promises a subscriber in another process, in each pace (inssim_ros.ros.pacing), over DDS:
real time to a depth-10 subscriber, acknowledged windows to a slow KEEP_ALL subscriber, the consumer's own pace
with a second, slow subscriber beside it; a second simulator on the same topics refused; the node's lines on
/rosout. The subscribers are test/live_peer.py processes, as a user's node would be. Counts, order and exit
statuses only: how fast is measured by scripts/benchmark_live.py."""

from __future__ import annotations

import os
import re
import subprocess

import pytest
from rcl_interfaces.msg import Log
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from ros_support import Collector, PeerProcess, drive_scenario, ros_environment

from inssim_ros.ros.api import PROGRESS_TOPIC, SimulatorProcess, node_command

START_NS = 1_700_000_000_000_000_000


def assert_whole(summary: dict, seconds: int, topics: tuple[str, ...] = ("imu", "fix", "vel", "truth")) -> None:
    """Every epoch of each topic arrived once, in order (200 Hz IMU and truth, 10 Hz fix and velocity)."""
    expected = {"imu": 200 * seconds, "truth": 200 * seconds, "fix": 10 * seconds, "vel": 10 * seconds}
    for topic in topics:
        assert summary[topic]["count"] == expected[topic] and summary[topic]["increasing"], (topic, summary[topic])


def test_real_time_reaches_a_depth_10_subscriber_whole_from_the_first_epoch(tmp_path):
    """realtime_factor 1, 5 s: a reliable keep-last-10 subscriber of every topic in another process gets every
    sample in order, the first IMU message being the first epoch's (start + 5 ms); the node's lines (the ready
    line and the summary, which gives the first epoch's lateness) reach /rosout from the node's logger."""
    env = ros_environment()
    (tmp_path / "s.yaml").write_text(drive_scenario(5))
    rosout = Collector(env, topics={})
    # /rosout as a log viewer takes it: transient local, as rcl offers it (a viewer matched late gets the lines).
    rosout.received["rosout"] = []
    rosout.node.create_subscription(Log, "/rosout", rosout._keeper("rosout"), QoSProfile(
        depth=1000, reliability=QoSReliabilityPolicy.RELIABLE, durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
    with PeerProcess(env, "--depth", "10", "--events") as peer:
        with SimulatorProcess(env=env, scenario=str(tmp_path / "s.yaml"), start_time=START_NS * 1e-9,
                              wait_for_subscribers=1) as simulator:
            rosout.spin_until(lambda: simulator.process.poll() is not None, timeout_s=120)
            assert simulator.wait(30) == 0, simulator.stderr
            rosout.drain()
        summary = peer.result()
    rosout.close()
    assert_whole(summary, 5)
    assert summary["imu"]["first_stamp_ns"] == START_NS + 5_000_000
    assert "first" in simulator.output[-1] and "lateness" in simulator.output[-1]
    logged = [message for _, message in rosout.received["rosout"] if message.name == "inssim_node"]
    assert any(m.msg.startswith("publishing ") for m in logged) and any(m.msg.startswith("done: ") for m in logged)


def test_acknowledged_windows_lose_nothing_for_a_slow_keep_all_subscriber(tmp_path):
    """realtime_factor 0 (acknowledged windows of 5): a KEEP_ALL subscriber in another process that works 300 us on
    every message gets all of them, in order; the summary says what an acknowledgement promises."""
    env = ros_environment()
    (tmp_path / "s.yaml").write_text(drive_scenario(6))
    with PeerProcess(env, "--keep-all", "--work-us", "300") as peer:
        with SimulatorProcess(env=env, scenario=str(tmp_path / "s.yaml"), realtime_factor=0.0,
                              wait_for_subscribers=1) as simulator:
            assert simulator.wait(120) == 0, simulator.stderr
        summary = peer.result()
    assert_whole(summary, 6)
    assert "acknowledged by the subscribers matched then" in simulator.output[-1]


def test_paced_by_its_consumer_a_slow_second_subscriber_loses_only_its_own_samples(tmp_path):
    """pace_topic, 60 s at 200 Hz: a filter-like consumer (EventsExecutor, IMU depth 100 and the GNSS topics,
    reporting every 5th IMU sample with report_progress) gets every sample while a recorder of every topic (depth
    20000, 1 ms of work per IMU message, the SingleThreadedExecutor: the issue's recorder) falls thousands of
    samples behind beside it: the node neither blocks nor fails (exit 0; keep-all writers failed to publish here),
    the recorder's samples are in order (it drops its own), and the summary counts it as not waited for."""
    env = ros_environment()
    (tmp_path / "s.yaml").write_text(drive_scenario(60))
    consumer = ("--name", "consumer", "--events", "--imu-depth", "100", "--topics", "imu", "fix", "vel",
                "--pace-topic", PROGRESS_TOPIC, "--report-every", "5")
    recorder = ("--name", "recorder", "--depth", "20000", "--work-us", "1000", "--work-topics", "imu", "--no-drain")
    with PeerProcess(env, *consumer) as paced, PeerProcess(env, *recorder) as slow:
        with SimulatorProcess(env=env, scenario=str(tmp_path / "s.yaml"), realtime_factor=0.0, ack_window=50,
                              pace_topic=PROGRESS_TOPIC, wait_for_subscribers=2) as simulator:
            assert simulator.wait(120) == 0, simulator.stderr
        taken, recorded = paced.result(), slow.result()
    assert_whole(taken, 60, ("imu", "fix", "vel"))
    assert all(recorded[topic]["increasing"] and recorded[topic]["count"] <= taken["imu"]["count"]
               for topic in ("imu", "truth"))
    assert "1 other IMU subscriber(s) not waited for" in simulator.output[-1]
    # The summary says how far the consumer's reports went: at most the lead (50 epochs) and one report interval (5)
    # short of the end (the node ends once every sample is acknowledged, which can come before the last reports).
    reported_s = float(re.search(r"reported taking up to ([\d.]+) s of 60\.000 s", simulator.output[-1]).group(1))
    assert 60.0 - (50 + 5) / 200 - 1e-9 <= reported_s <= 60.0


@pytest.fixture
def long_scenario(tmp_path):
    """A scenario longer than any test waits for (the first simulator runs it until stopped)."""
    path = tmp_path / "long.yaml"
    path.write_text(drive_scenario(3600))
    return path


def test_a_second_simulator_on_the_same_topics_refuses_to_start_naming_the_first(long_scenario):
    """While one simulator publishes, a second one on the same domain and topics exits 2 with one line naming the
    topic and the node already on it, having published nothing; in its own namespace it runs."""
    env = ros_environment()
    short = long_scenario.with_name("short.yaml")
    short.write_text(drive_scenario(1))
    with SimulatorProcess(env=env, scenario=str(long_scenario)):
        second = subprocess.run(node_command(scenario=str(short), realtime_factor=0.0), capture_output=True,
                                text=True, timeout=120, env={**os.environ, **env})
        (line,) = second.stderr.splitlines()
        assert second.returncode == 2 and not second.stdout, second.stderr
        assert line.startswith("inssim_node: error: another node already publishes on /imu/data_raw (/inssim_node)")
        namespaced = subprocess.run([*node_command(scenario=str(short), realtime_factor=0.0), "-r", "__ns:=/sim2"],
                                    capture_output=True, text=True, timeout=120, env={**os.environ, **env})
        assert namespaced.returncode == 0, namespaced.stderr
        assert "imu on /sim2/imu/data_raw" in namespaced.stderr
