"""rosbag2 output: the live node's topics and messages, from the same stream and serialization (SPEC section 7).

The bag (rosbags' writer, metadata version 9, MCAP by default or sqlite3) is written into a directory the
caller names; ``inssim_bag`` names it :data:`BAG_NAME` inside a scratch folder and renames it into place when
closed. Message log time = header stamp. Topics as the node's defaults with their offered QoS (reliable,
keep last 100, volatile), plus ``/tf_static`` (transient local) with ``base_link -> imu_link`` (the mounting
rotation) and ``base_link -> gnss_link`` (the lever arm). An interrupt (``stop()`` true, e.g. after SIGINT)
ends the bag after the current epoch: it is closed, readable, marked partial in its metadata, and holds a
prefix of the full run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from io import BytesIO
from pathlib import Path
from typing import ClassVar

import yaml
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

from inssim_ros.core.sensors import SampleStream
from inssim_ros.core.truth import last_epoch_of
from inssim_ros.outputs.csv_files import run_description
from inssim_ros.ros.messages import MessageFactory, Topic
from inssim_ros.ros.transforms import TF_MESSAGE_TYPE, TF_STATIC_TOPIC, static_transforms, tf_message_payload

BAG_TOPICS = {Topic.IMU: "/imu/data_raw", Topic.GNSS_FIX: "/gnss/fix", Topic.GNSS_VELOCITY: "/gnss/vel",
              Topic.TRUTH: "/ground_truth/odom"}
BAG_TYPES = {Topic.IMU: "sensor_msgs/msg/Imu", Topic.GNSS_FIX: "sensor_msgs/msg/NavSatFix",
             Topic.GNSS_VELOCITY: "geometry_msgs/msg/TwistWithCovarianceStamped",
             Topic.TRUTH: "nav_msgs/msg/Odometry"}
# The bag directory's name while it is written: the storage file is named after it (inssim_0.mcap), and the
# metadata records that name, so a fixed one keeps the bytes independent of where the bag ends up.
BAG_NAME = "inssim_0"
BAG_METADATA = "metadata.yaml"
BAG_QOS_DEPTH = 100
PARTIAL_KEY = "inssim_ros.partial"
RUN_KEY = "inssim_ros.run"  # run.yaml's content: seed, grades, resolved error terms, start time
ORIGIN_KEY = "inssim_ros.map_origin"  # lat_deg lon_deg h_m of the map frame's origin
_NO_TIME = QosTime(sec=0, nsec=0)


ROS_DISTRO = "jazzy"
_ROSBAGS_DISTRO = "ros_distro: rosbags"


def _as_jazzy(metadata: str) -> str:
    """rosbags records itself as the ROS distribution; rosbag2 records the distribution (here: Jazzy)."""
    return metadata.replace(_ROSBAGS_DISTRO, f"ros_distro: {ROS_DISTRO}")


class _McapWriter(McapWriter):
    """rosbags' MCAP storage, with the channel metadata rosbag2 (Jazzy) writes: the offered QoS profiles and the
    type hash (``topic_type_hash``), and the distribution in the embedded metadata."""

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """A channel whose metadata map holds ``offered_qos_profiles`` and ``topic_type_hash`` (rosbags' own
        ``add_connection`` with the second entry)."""
        metadata = BytesIO()
        for key, value in (("offered_qos_profiles", offered_qos_profiles), ("topic_type_hash", connection.digest)):
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        """Close, recording the distribution."""
        super().close(version, _as_jazzy(metadata))


class _Sqlite3Writer(Sqlite3Writer):
    """rosbags' sqlite3 storage, recording the distribution in its schema and metadata tables."""

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        super().__init__(path, compression)
        _ = self.cursor.execute("UPDATE schema SET ros_distro = ?", (ROS_DISTRO,))

    def close(self, version: int, metadata: str) -> None:
        """Close, recording the distribution."""
        super().close(version, _as_jazzy(metadata))


class JazzyWriter(Writer):
    """rosbags' rosbag2 writer with the storage plugins above and ``ros_distro: jazzy`` in metadata.yaml."""

    STORAGE_PLUGINS: ClassVar = {StoragePlugin.MCAP: _McapWriter, StoragePlugin.SQLITE3: _Sqlite3Writer}

    def close(self) -> None:
        """Close, then record the distribution in metadata.yaml as well."""
        super().close()
        self.metapath.write_text(_as_jazzy(self.metapath.read_text(encoding="utf-8")), encoding="utf-8")


class BagStorage(Enum):
    """rosbag2 storage plugins."""

    MCAP = "mcap"
    SQLITE3 = "sqlite3"


STORAGE_PLUGINS = {BagStorage.MCAP: StoragePlugin.MCAP, BagStorage.SQLITE3: StoragePlugin.SQLITE3}


def offered_qos(*, transient_local: bool = False, depth: int = BAG_QOS_DEPTH) -> Qos:
    """The QoS a topic is offered with (recorded so ``ros2 bag play`` offers the same)."""
    return Qos(history=QosHistory.KEEP_LAST, depth=depth, reliability=QosReliability.RELIABLE,
               durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               deadline=_NO_TIME, lifespan=_NO_TIME, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=_NO_TIME, avoid_ros_namespace_conventions=False)


@dataclass
class BagReport:
    """What went into the bag."""

    path: Path
    counts: dict[str, int]
    last_stamp_ns: int = 0
    last_time_s: float = 0.0
    partial: bool = False

    @property
    def imu_count(self) -> int:
        """IMU messages written (one per epoch)."""
        return self.counts.get(BAG_TOPICS[Topic.IMU], 0)


def write_bag(stream: SampleStream, bag_dir: Path, *, storage: BagStorage = BagStorage.MCAP, start_ns: int,
              duration_s: float | None = None, stop: Callable[[], bool] | None = None,
              progress: Callable[[float], None] | None = None) -> BagReport:
    """Write the stream as the rosbag2 directory ``bag_dir`` (created; it must not exist), see the module
    docstring; returns what was written. ``stop()`` is asked after every epoch (true: end the bag there)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    factory = MessageFactory(stream, start_ns=start_ns)
    last_epoch = stream.truth.last_epoch
    if duration_s is not None:
        last_epoch = min(last_epoch, last_epoch_of(duration_s, stream.imu_rate_hz))
    report = BagReport(path=bag_dir, counts={})
    with JazzyWriter(bag_dir, version=9, storage_plugin=STORAGE_PLUGINS[storage]) as writer:
        connections = {}
        for topic, name in BAG_TOPICS.items():
            if topic in (Topic.GNSS_FIX, Topic.GNSS_VELOCITY) and stream.gnss_model is None:
                continue
            connections[topic] = writer.add_connection(name, BAG_TYPES[topic], typestore=typestore,
                                                       offered_qos_profiles=[offered_qos()])
            report.counts[name] = 0
        tf = writer.add_connection(TF_STATIC_TOPIC, TF_MESSAGE_TYPE, typestore=typestore,
                                   offered_qos_profiles=[offered_qos(transient_local=True, depth=1)])
        frames = factory.frames
        writer.write(tf, start_ns, tf_message_payload(static_transforms(stream, base=frames.base, imu=frames.imu,
                                                                        gnss=frames.gnss), start_ns))
        report.counts[TF_STATIC_TOPIC] = 1
        _write_epochs(stream, factory, writer, connections, report, last_epoch, stop, progress)
        if report.partial:
            writer.set_custom_data(PARTIAL_KEY, "true")
        initial = stream.truth.initial
        writer.set_custom_data(RUN_KEY, yaml.safe_dump({**run_description(stream), "start_time_unix_ns": start_ns,
                                                        "scenario_duration_s": stream.truth.duration_s}))
        origin = (math.degrees(initial.lat_rad), math.degrees(initial.lon_rad), float(initial.height_m))
        writer.set_custom_data(ORIGIN_KEY, " ".join(map(repr, origin)))
    return report


def _write_epochs(stream, factory, writer, connections, report, last_epoch, stop, progress) -> None:
    """Epoch by epoch, in publishing order; a tight loop (this is where the bag's time goes)."""
    counts = report.counts
    write = writer.write
    imu, truth = connections[Topic.IMU], connections[Topic.TRUTH]
    fix, velocity = connections.get(Topic.GNSS_FIX), connections.get(Topic.GNSS_VELOCITY)
    next_progress = 0.0
    total_s = last_epoch / stream.imu_rate_hz
    for chunk in stream.chunks():
        block = factory.payloads(chunk)
        gnss, truths = block.gnss, block.truth
        written = 0
        for row, stamp in enumerate(block.stamps_ns):
            if block.epochs[row] > last_epoch:
                break
            write(imu, stamp, block.imu[row])
            if row in gnss:
                fix_payload, velocity_payload = gnss[row]
                write(fix, stamp, fix_payload)
                counts[BAG_TOPICS[Topic.GNSS_FIX]] += 1
                if velocity_payload is not None:  # none without a fix, as drivers publish it
                    write(velocity, stamp, velocity_payload)
                    counts[BAG_TOPICS[Topic.GNSS_VELOCITY]] += 1
            if row in truths:
                write(truth, stamp, truths[row])
                counts[BAG_TOPICS[Topic.TRUTH]] += 1
            written = row + 1
            if stop is not None and stop():
                break
        counts[BAG_TOPICS[Topic.IMU]] += written
        if written:
            report.last_stamp_ns = block.stamps_ns[written - 1]
            report.last_time_s = block.epochs[written - 1] / stream.imu_rate_hz
        if written < len(block.epochs) or (stop is not None and stop()):
            stopped = stop is not None and stop()
            report.partial = stopped and (written == 0 or block.epochs[written - 1] < last_epoch)
            return
        if progress is not None and report.last_time_s >= next_progress:
            progress(report.last_time_s / total_s)
            next_progress = report.last_time_s + 0.01 * total_s
