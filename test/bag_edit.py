"""Damaged copies of inssim_bag bags for the readers' tests: every message through a function, the run record
kept (rosbags' own reader and writer)."""

from __future__ import annotations


def rewrite_bag(source, target, change) -> None:
    """A copy of an inssim_bag bag (its run record kept), each message through ``change(topic, number, message)``
    (number from 1 on its topic), which returns the message to write or None to leave it out."""
    import yaml
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    custom = yaml.safe_load((source / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    with AnyReader([source], default_typestore=typestore) as reader, Writer(target, version=9) as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, value)
        connections, counts = {}, {}
        for connection, stamp, raw in reader.messages():
            if connection.topic not in connections:
                connections[connection.topic] = writer.add_connection(connection.topic, connection.msgtype,
                                                                      typestore=typestore)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            message = change(connection.topic, counts[connection.topic],
                             reader.deserialize(raw, connection.msgtype))
            if message is not None:
                writer.write(connections[connection.topic], stamp,
                             typestore.serialize_cdr(message, connection.msgtype))
