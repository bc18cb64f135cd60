"""inssim_bag: rosbag2 files read back three independent ways, equal to inssim_export's prediction."""

from __future__ import annotations

import math
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import console_script, run_program
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from test_ros_node import SCENARIO, read_csv

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.ros.bag import PARTIAL_KEY, ChunkCompression, chunk_compressor, write_bag
from inssim_ros.ros.messages import DEFAULT_TOPICS, MESSAGE_TYPES, Topic

START = "1700000000"
START_NS = 1_700_000_000 * 1_000_000_000
TOPIC_CLASSES = {"/imu/data_raw": MESSAGE_TYPES[Topic.IMU], "/gnss/fix": MESSAGE_TYPES[Topic.GNSS_FIX],
                 "/gnss/vel": MESSAGE_TYPES[Topic.GNSS_VELOCITY], "/ground_truth/odom": MESSAGE_TYPES[Topic.TRUTH]}


def write(tmp_path: Path, name: str, *args: str) -> Path:
    """The test scenario as a bag (and the scenario file)."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / name
    result = run_program("inssim_bag", scenario, "-o", out, "--start-time", START, *args)
    assert result.returncode == 0, result.stderr
    return out


def read_raw(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """(log time, payload) per topic, with rosbags' AnyReader."""
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for connection, timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append((timestamp, bytes(raw)))
    return out


@pytest.fixture(scope="module")
def mcap_bag(tmp_path_factory):
    """The test scenario as an MCAP bag and as inssim_export files, same seed."""
    tmp_path = tmp_path_factory.mktemp("bag")
    bag = write(tmp_path, "run")
    export = tmp_path / "export"
    assert run_program("inssim_export", tmp_path / "scenario.yaml", "-o", export).returncode == 0
    return bag, export


def test_three_readers_find_the_predicted_messages(mcap_bag):
    """rosbags AnyReader (deserializing with the Jazzy type store), the mcap + mcap-ros2-support reader and
    rclpy's deserialize_message of every payload agree; counts, log times (= header stamps) and values are
    inssim_export's: IMU = FLU of imu.csv / dt, fixes = gnss.csv (NaN in the outage, and no velocity), to 1e-12."""
    bag, export = mcap_bag
    raw = read_raw(bag)
    imu_csv, gnss_csv = read_csv(export / "imu.csv"), read_csv(export / "gnss.csv")
    assert {topic: len(items) for topic, items in raw.items()} == {
        "/tf_static": 1, "/imu/data_raw": 400, "/gnss/fix": 20, "/gnss/vel": 17, "/ground_truth/odom": 400}
    rclpy_messages = {topic: [deserialize_message(payload, TOPIC_CLASSES[topic]) for _, payload in items]
                      for topic, items in raw.items() if topic in TOPIC_CLASSES}
    for topic, items in raw.items():
        if topic in TOPIC_CLASSES:
            stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in rclpy_messages[topic]]
            assert [t for t, _ in items] == stamps
    imu = rclpy_messages["/imu/data_raw"]
    assert np.allclose([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu],
                       imu_csv[:, 1:4] * 100 * [1, -1, -1], rtol=1e-12, atol=1e-15)
    assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in imu] == [
        START_NS + k * 10_000_000 for k in range(1, 401)]
    fixes = rclpy_messages["/gnss/fix"]
    latitude = np.array([f.latitude for f in fixes])
    assert np.allclose(latitude, gnss_csv[:, 1], rtol=1e-15, atol=0, equal_nan=True)
    with bag.joinpath("inssim_0.mcap").open("rb") as handle:
        mcap_messages = {}
        reader = make_reader(handle, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            mcap_messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    assert {topic: len(items) for topic, items in mcap_messages.items()} == {t: len(i) for t, i in raw.items()}
    for (log_time, a), b in zip(mcap_messages["/imu/data_raw"], imu, strict=True):
        assert log_time == b.header.stamp.sec * 10**9 + b.header.stamp.nanosec
        assert (a.linear_acceleration.z, a.header.frame_id) == (b.linear_acceleration.z, "imu_link")
    odometry = mcap_messages["/ground_truth/odom"][5][1]
    assert (odometry.header.frame_id, odometry.child_frame_id) == ("map", "base_link")


def test_payloads_are_rosbags_own_serialization_and_qos_is_recorded(mcap_bag):
    """Every payload is byte-identical to rosbags' serializer on the message it deserializes to; the metadata
    (version 9) records reliable/volatile QoS for the data topics and transient-local for /tf_static, whose
    transforms are base_link -> imu_link (no mounting: identity), base_link -> gnss_link (the lever arm
    [0.5, 0.2, -1.0] FRD = [0.5, -0.2, 1.0] FLU) and map -> enu (identity: the GNSS velocity's frame)."""
    bag, _ = mcap_bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag], default_typestore=typestore) as reader:
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            assert typestore.serialize_cdr(message, connection.msgtype) == bytes(raw), connection.topic
            qos = connection.ext.offered_qos_profiles[0]
            assert qos.reliability.name == "RELIABLE"
            assert qos.durability.name == ("TRANSIENT_LOCAL" if connection.topic == "/tf_static" else "VOLATILE")
            if connection.topic == "/tf_static":
                transforms = {t.child_frame_id: t for t in message.transforms}
    import yaml

    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9 and metadata["storage_identifier"] == "mcap"
    gnss = transforms["gnss_link"].transform.translation
    assert (gnss.x, gnss.y, gnss.z) == (0.5, -0.2, 1.0)
    rotation = transforms["imu_link"].transform.rotation
    assert (rotation.x, rotation.y, rotation.z, rotation.w) == (0.0, 0.0, 0.0, 1.0)
    assert {child: t.header.frame_id for child, t in transforms.items()} == {
        "imu_link": "base_link", "gnss_link": "base_link", "enu": "map"}
    rotation = transforms["enu"].transform.rotation
    assert (rotation.x, rotation.y, rotation.z, rotation.w) == (0.0, 0.0, 0.0, 1.0)


def test_sqlite3_bag_holds_the_same_payloads(mcap_bag, tmp_path):
    """--storage sqlite3 stores the same payloads at the same times (rosbags and rclpy read it)."""
    bag, _ = mcap_bag
    sqlite = write(tmp_path, "sq", "--storage", "sqlite3")
    assert (sqlite / "inssim_0.db3").exists()
    assert read_raw(sqlite) == read_raw(bag)
    for _, payload in read_raw(sqlite)["/gnss/vel"]:
        deserialize_message(payload, TOPIC_CLASSES["/gnss/vel"])


def test_bag_messages_equal_the_live_nodes(mcap_bag, tmp_path):
    """The live node at realtime_factor 0 with the same start time publishes the bag's payloads, in the same
    order per topic: byte for byte, up to the zero padding DDS adds to a multiple of 4 bytes."""
    from ros_support import Collector, ros_environment

    from inssim_ros.ros.api import SimulatorProcess

    bag, _ = mcap_bag
    env = ros_environment()
    collector = Collector(env, raw=True)
    try:
        with SimulatorProcess(env=env, scenario=str(bag.parent / "scenario.yaml"), realtime_factor=0.0,
                              start_time=1_700_000_000.0, wait_for_subscribers=1) as simulator:
            collector.spin_until(lambda: simulator.process.poll() is not None, timeout_s=60)
            collector.drain()
    finally:
        collector.close()
    raw = read_raw(bag)
    for name, topic in (("imu", "/imu/data_raw"), ("fix", "/gnss/fix"), ("vel", "/gnss/vel"),
                        ("truth", "/ground_truth/odom")):
        received = [payload for _, payload in collector.received[name]]
        written = [payload for _, payload in raw[topic]]
        assert len(received) == len(written), name
        for got, expected in zip(received, written, strict=True):
            assert got[: len(expected)] == expected and set(got[len(expected):]) <= {0} and len(got) - len(
                expected) == -len(expected) % 4, name


def test_interrupted_bag_is_readable_and_a_prefix(tmp_path):
    """SIGINT once the bag says it is writing a 20-minute scenario: exit 130, says it is partial; the bag is closed,
    readable, marked partial, and its messages are the first ones of the complete bag."""
    scenario = tmp_path / "long.yaml"
    scenario.write_text(SCENARIO.replace("  - [1, 2, 0, 0]", "  - [1, 1200, 0, 0]"))
    process = subprocess.Popen([str(console_script("inssim_bag")), str(scenario), "-o", str(tmp_path / "cut"),
                                "--start-time", START], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in process.stdout:  # the program's own signal that it is writing
        if line.startswith("inssim_bag: writing"):
            break
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130 and "partial bag" in stderr and "Traceback" not in stderr, stderr
    cut = read_raw(tmp_path / "cut")
    assert 0 < len(cut["/imu/data_raw"]) < 120_000
    import yaml

    metadata = yaml.safe_load((tmp_path / "cut" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["custom_data"][PARTIAL_KEY] == "true"
    count = len(cut["/imu/data_raw"])
    full = run_program("inssim_bag", scenario, "-o", tmp_path / "full", "--start-time", START, "--duration-s",
                       str(math.ceil(count / 100) + 1))
    assert full.returncode == 0
    complete = read_raw(tmp_path / "full")
    for topic, items in cut.items():
        assert items == complete[topic][: len(items)], topic
    assert not [p for p in tmp_path.iterdir() if ".inssim-" in p.name]


def test_existing_output_needs_force_and_bad_input_leaves_nothing(tmp_path):
    """An existing OUT: exit 2 without --force, replaced with it; a bad scenario: exit 2, no OUT, no scratch."""
    bag = write(tmp_path, "run", "--duration-s", "0.5")
    again = run_program("inssim_bag", tmp_path / "scenario.yaml", "-o", bag)
    assert again.returncode == 2 and "exists and is not empty (use --force" in again.stderr
    assert run_program("inssim_bag", tmp_path / "scenario.yaml", "-o", bag, "--force", "--duration-s",
                       "1").returncode == 0
    assert len(read_raw(bag)["/imu/data_raw"]) == 100
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.replace("grade: stim300", "grade: stim3000"))
    result = run_program("inssim_bag", bad, "-o", tmp_path / "nothing")
    assert result.returncode == 2 and "imu.grade: unknown value 'stim3000'" in result.stderr
    assert not (tmp_path / "nothing").exists() and not [p for p in tmp_path.iterdir() if ".inssim-" in p.name]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bags_of_the_same_content_and_seed_are_byte_identical_wherever_written(tmp_path, storage):
    """The same scenario text in two folders (relative and absolute path), bagged into differently named folders:
    the same files (the storage file is inssim_0.*, whatever the folder) with the same bytes."""
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "drive.yaml").write_text(SCENARIO)
    first = run_program("inssim_bag", "a/drive.yaml", "-o", "one", "--storage", storage, cwd=tmp_path)
    second = run_program("inssim_bag", tmp_path / "b" / "drive.yaml", "-o", tmp_path / "x" / "another_name",
                         "--storage", storage)
    assert first.returncode == second.returncode == 0, first.stderr + second.stderr
    one, other = tmp_path / "one", tmp_path / "x" / "another_name"
    names = sorted(p.name for p in one.iterdir())
    assert names == sorted(p.name for p in other.iterdir()) and len(names) == 2
    for name in names:
        assert (one / name).read_bytes() == (other / name).read_bytes(), name


def test_the_bag_records_what_rosbag2_jazzy_records(mcap_bag, tmp_path):
    """metadata.yaml says ros_distro: jazzy; every MCAP channel's metadata holds offered_qos_profiles and
    topic_type_hash (the RIHS01 hash metadata.yaml gives the topic, read by mcap's own reader), and the sqlite3
    storage records jazzy in its schema table."""
    import sqlite3

    import yaml

    bag, _ = mcap_bag
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["ros_distro"] == "jazzy"
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in metadata["topics_with_message_count"]}
    with bag.joinpath("inssim_0.mcap").open("rb") as handle:
        channels = make_reader(handle).get_summary().channels.values()
    assert {c.topic: c.metadata["topic_type_hash"] for c in channels} == hashes
    assert all(h.startswith("RIHS01_") for h in hashes.values())
    assert all("reliability: reliable" in c.metadata["offered_qos_profiles"] for c in channels)
    sqlite = write(tmp_path, "sq", "--storage", "sqlite3", "--duration-s", "0.5")
    with sqlite3.connect(sqlite / "inssim_0.db3") as connection:
        assert connection.execute("SELECT ros_distro FROM schema").fetchall() == [("jazzy",)]


@pytest.mark.parametrize("compression", list(ChunkCompression))
def test_block_writing_gives_rosbags_own_bytes(tmp_path, compression):
    """The MCAP written a block at a time is byte for byte what rosbags' per-message writer makes of the same
    messages (chunk boundaries, message indexes, summary and metadata.yaml included), for every chunk compression,
    over several MCAP chunks and stream chunks, a GNSS outage and a duration that ends inside a stream chunk."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO.replace("  - [1, 2, 0, 0]", "  - [1, 80, 0, 0]"))
    stream = SampleStream(load_scenario(scenario))
    files = {}
    for per_message in (False, True):
        bag = tmp_path / str(per_message) / "bag"
        bag.parent.mkdir()
        report = write_bag(stream, bag, start_ns=START_NS, duration_s=61.23, compression=compression,
                           per_message=per_message)
        files[per_message] = [(bag / name).read_bytes() for name in ("bag.mcap", "metadata.yaml")]
        assert report.imu_count == 6123 and not report.partial
    assert files[False] == files[True]
    with (tmp_path / "False" / "bag" / "bag.mcap").open("rb") as handle:
        summary = make_reader(handle).get_summary()
    assert len(summary.chunk_indexes) > 4
    assert {index.compression for index in summary.chunk_indexes} == {chunk_compressor(compression)[0]}


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_compressed_bags_hold_the_same_messages(mcap_bag, tmp_path, compression):
    """--compression zstd|lz4: rosbags and the mcap reader read the same payloads at the same times as from the
    uncompressed bag, and the bag is smaller."""
    bag = write(tmp_path, "packed", "--compression", compression)
    reference, _ = mcap_bag
    assert read_raw(bag) == read_raw(reference)
    with bag.joinpath("inssim_0.mcap").open("rb") as handle:
        packed = [(m.log_time, m.data) for _, _, m in make_reader(handle).iter_messages()]
    with reference.joinpath("inssim_0.mcap").open("rb") as handle:
        plain = [(m.log_time, m.data) for _, _, m in make_reader(handle).iter_messages()]
    assert packed == plain
    assert (bag / "inssim_0.mcap").stat().st_size < (reference / "inssim_0.mcap").stat().st_size / 2


def test_compression_of_a_sqlite3_bag_is_refused(tmp_path):
    """--compression with --storage sqlite3: one line saying it applies to MCAP, exit 2, nothing written."""
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    result = run_program("inssim_bag", scenario, "-o", tmp_path / "out", "--storage", "sqlite3", "--compression", "lz4")
    assert result.returncode == 2 and "compresses MCAP chunks" in result.stderr.strip().splitlines()[-1]
    assert "Traceback" not in result.stderr and not (tmp_path / "out").exists()


def test_the_aiding_sensors_topics_are_read_alike_by_three_readers(tmp_path):
    """Heading, wheel odometer, barometer and magnetometer in an MCAP bag: rosbags, mcap-ros2 and rclpy read the
    same counts, stamps (= log times) and values, each payload is rosbags' own serialization, and the block writer
    gives the per-message writer's bytes."""
    from test_ros_live import AIDED

    scenario = tmp_path / "aided.yaml"
    scenario.write_text(AIDED)
    stream = SampleStream(load_scenario(scenario))
    files = {}
    for per_message in (False, True):
        bag = tmp_path / str(per_message) / "bag"
        bag.parent.mkdir()
        write_bag(stream, bag, start_ns=START_NS, per_message=per_message)
        files[per_message] = (bag / "bag.mcap").read_bytes()
    assert files[False] == files[True]
    bag = tmp_path / "False" / "bag"
    raw = read_raw(bag)
    expected = {"/gnss/heading": 20, "/odom/wheel": 250, "/barometer/pressure": 100, "/imu/mag": 125}
    assert {topic: len(raw[topic]) for topic in expected} == expected
    typestore = get_typestore(Stores.ROS2_JAZZY)
    classes = {f"/{name}": MESSAGE_TYPES[topic] for topic, name in DEFAULT_TOPICS.items()}
    with bag.joinpath("bag.mcap").open("rb") as handle:
        decoded = {}
        for _, channel, message, value in make_reader(handle, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((message.log_time, value))
    for topic in expected:
        msgtype = f"{classes[topic].__module__.split('.')[0]}/msg/{classes[topic].__name__}"
        for (log_time, payload), (mcap_time, mcap_value) in zip(raw[topic], decoded[topic], strict=True):
            ours = deserialize_message(payload, classes[topic])
            theirs = typestore.deserialize_cdr(payload, msgtype)
            assert typestore.serialize_cdr(theirs, msgtype) == payload
            assert log_time == mcap_time == ours.header.stamp.sec * 10**9 + ours.header.stamp.nanosec
            assert mcap_value.header.frame_id == ours.header.frame_id == theirs.header.frame_id
    pressures = [deserialize_message(p, classes["/barometer/pressure"]).fluid_pressure for _, p in
                 raw["/barometer/pressure"]]
    assert pressures == [v.fluid_pressure for _, v in decoded["/barometer/pressure"]]
    chunks = list(stream.chunks())
    assert pressures == np.concatenate([c.barometer.pressure_pa for c in chunks]).tolist()
