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
from pathlib import Path

import numpy as np
import yaml
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from inssim_ros.core.attitude import quat_from_dcm_array
from inssim_ros.core.sensors import SampleStream
from inssim_ros.core.truth import last_epoch_of
from inssim_ros.outputs.csv_files import run_description
from inssim_ros.ros.frames import frd_to_flu
from inssim_ros.ros.messages import FrameIds, MessageFactory, Topic, time_fields

BAG_TOPICS = {Topic.IMU: "/imu/data_raw", Topic.GNSS_FIX: "/gnss/fix", Topic.GNSS_VELOCITY: "/gnss/vel",
              Topic.TRUTH: "/ground_truth/odom"}
BAG_TYPES = {Topic.IMU: "sensor_msgs/msg/Imu", Topic.GNSS_FIX: "sensor_msgs/msg/NavSatFix",
             Topic.GNSS_VELOCITY: "geometry_msgs/msg/TwistWithCovarianceStamped",
             Topic.TRUTH: "nav_msgs/msg/Odometry"}
TF_STATIC_TOPIC = "/tf_static"
# The bag directory's name while it is written: the storage file is named after it (inssim_0.mcap), and the
# metadata records that name, so a fixed one keeps the bytes independent of where the bag ends up.
BAG_NAME = "inssim_0"
BAG_METADATA = "metadata.yaml"
BAG_QOS_DEPTH = 100
PARTIAL_KEY = "inssim_ros.partial"
RUN_KEY = "inssim_ros.run"  # run.yaml's content: seed, grades, resolved error terms, start time
ORIGIN_KEY = "inssim_ros.map_origin"  # lat_deg lon_deg h_m of the map frame's origin
_NO_TIME = QosTime(sec=0, nsec=0)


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


def tf_static_payload(typestore, stream: SampleStream, frames: FrameIds, stamp_ns: int) -> bytes:
    """``tf2_msgs/TFMessage``: base_link -> imu_link (mounting), base_link -> gnss_link (lever arm), FLU."""
    names = typestore.types
    transform_stamped = names["geometry_msgs/msg/TransformStamped"]
    header = names["std_msgs/msg/Header"]
    time = names["builtin_interfaces/msg/Time"]
    transform = names["geometry_msgs/msg/Transform"]
    vector = names["geometry_msgs/msg/Vector3"]
    quaternion = names["geometry_msgs/msg/Quaternion"]
    sec, nanosec = time_fields(stamp_ns)
    flip = np.diag([1.0, -1.0, -1.0])  # C_FLU^FRD (its own inverse)
    mat_vb = stream.mat_vb
    # imu_link (FLU of b) in base_link (FLU of v): C = flip C_b^v flip
    w, x, y, z = quat_from_dcm_array(flip @ mat_vb.T @ flip)
    lever_v = mat_vb.T @ (stream.gnss_model.lever_arm_b_m if stream.gnss_model is not None else np.zeros(3))
    children = [(frames.imu, np.zeros(3), (x, y, z, w))]
    if stream.gnss_model is not None:
        children.append((frames.gnss, frd_to_flu(lever_v), (0.0, 0.0, 0.0, 1.0)))
    transforms = [transform_stamped(header=header(stamp=time(sec=sec, nanosec=nanosec), frame_id=frames.base),
                                    child_frame_id=child,
                                    transform=transform(translation=vector(x=float(t[0]), y=float(t[1]), z=float(t[2])),
                                                        rotation=quaternion(x=float(q[0]), y=float(q[1]),
                                                                            z=float(q[2]), w=float(q[3]))))
                  for child, t, q in children]
    message = names["tf2_msgs/msg/TFMessage"](transforms=transforms)
    return typestore.serialize_cdr(message, "tf2_msgs/msg/TFMessage")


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
    with Writer(bag_dir, version=9, storage_plugin=STORAGE_PLUGINS[storage]) as writer:
        connections = {}
        for topic, name in BAG_TOPICS.items():
            if topic in (Topic.GNSS_FIX, Topic.GNSS_VELOCITY) and stream.gnss_model is None:
                continue
            connections[topic] = writer.add_connection(name, BAG_TYPES[topic], typestore=typestore,
                                                       offered_qos_profiles=[offered_qos()])
            report.counts[name] = 0
        tf = writer.add_connection(TF_STATIC_TOPIC, "tf2_msgs/msg/TFMessage", typestore=typestore,
                                   offered_qos_profiles=[offered_qos(transient_local=True, depth=1)])
        writer.write(tf, start_ns, tf_static_payload(typestore, stream, factory.frames, start_ns))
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
                write(velocity, stamp, velocity_payload)
                counts[BAG_TOPICS[Topic.GNSS_FIX]] += 1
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
