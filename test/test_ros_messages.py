"""The vectorized CDR payloads are exactly what rclpy serializes for the same message values."""

from __future__ import annotations

import numpy as np
from conftest import scenario
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.ros.messages import MESSAGE_TYPES, FrameIds, MessageFactory, Topic, clock_payload

GNSS = {"grade": "mid", "rate_hz": 10, "lever_arm_m": [0.3, 0.1, -1.0], "outages": [{"start_s": 0.5, "end_s": 0.7}]}


def payloads(**factory_options):
    """Every payload of a short turning run with errors and GNSS, by topic."""
    stream = SampleStream(scenario([{"turn": {"duration_s": 2, "angle_deg": 45}}], speed_mps=5.0,
                                   imu={"grade": "adis16488"}, gnss=GNSS))
    factory = MessageFactory(stream, start_ns=1_700_000_000_123_456_789, **factory_options)
    out = {topic: [] for topic in Topic}
    for chunk in stream.chunks(chunk_size=150):
        for epoch in factory.epochs(chunk):
            for topic, payload in epoch.messages:
                out[topic].append(payload)
    return out


def test_payloads_are_canonical_cdr_of_the_real_message_classes():
    """Each payload deserializes into the real message class (rclpy's typesupport) and equals, byte for byte,
    what rosbags' serializer (Jazzy type store) writes for the message it reads from it; rclpy's own
    serialization of the same message deserializes to equal fields (Fast CDR leaves its padding bytes
    unset, so its bytes are compared through rosbags), for every topic, with and without orientation,
    with other frame ids."""
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    names = {Topic.IMU: "sensor_msgs/msg/Imu", Topic.GNSS_FIX: "sensor_msgs/msg/NavSatFix",
             Topic.GNSS_VELOCITY: "geometry_msgs/msg/TwistWithCovarianceStamped", Topic.TRUTH: "nav_msgs/msg/Odometry"}
    for options in ({}, {"publish_orientation": True, "truth_rate_hz": 20.0,
                         "frames": FrameIds(imu="imu_x", gnss="antenna", map="odom_frame", base="vehicle")}):
        by_topic = payloads(**options)
        assert len(by_topic[Topic.IMU]) == 400 and len(by_topic[Topic.GNSS_FIX]) == 20
        for topic, items in by_topic.items():
            for payload in items:
                message = deserialize_message(payload, MESSAGE_TYPES[topic])
                name = names[topic]
                assert typestore.serialize_cdr(typestore.deserialize_cdr(payload, name), name) == payload
                again = typestore.deserialize_cdr(serialize_message(message), names[topic])
                assert typestore.serialize_cdr(again, names[topic]) == payload, topic
    clock = deserialize_message(clock_payload(1_700_000_000_123_456_789), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (1_700_000_000, 123_456_789)


def test_payload_fields_hold_the_values():
    """The deserialized fields carry the stamps, frames, covariances and the NO_FIX outage."""
    by_topic = payloads()
    imu = [deserialize_message(p, MESSAGE_TYPES[Topic.IMU]) for p in by_topic[Topic.IMU]]
    assert imu[0].header.frame_id == "imu_link" and imu[0].orientation_covariance[0] == -1.0
    assert [m.header.stamp.nanosec for m in imu[:2]] == [128_456_789, 133_456_789]
    fixes = [deserialize_message(p, MESSAGE_TYPES[Topic.GNSS_FIX]) for p in by_topic[Topic.GNSS_FIX]]
    statuses = [f.status.status for f in fixes]
    assert statuses.count(-1) == 2 and set(statuses) == {-1, 1}
    assert all(np.isnan(f.latitude) for f in fixes if f.status.status == -1)
    odometry = deserialize_message(by_topic[Topic.TRUTH][0], MESSAGE_TYPES[Topic.TRUTH])
    assert (odometry.header.frame_id, odometry.child_frame_id) == ("map", "base_link")
