"""rosbag2 output: the live node's topics and messages, from the same stream and serialization (SPEC section 7).

The bag (rosbags' writer, metadata version 9, MCAP by default or sqlite3) is written into a directory the
caller names; ``inssim_bag`` names it :data:`BAG_NAME` inside a scratch folder and renames it into place when
closed. Message log time = header stamp. Topics as the node's defaults with their offered QoS (reliable,
keep last 100, volatile), plus ``/tf_static`` (transient local) with ``base_link -> imu_link`` (the mounting
rotation) and ``base_link -> gnss_link`` (the lever arm). An interrupt (``stop()`` true, e.g. after SIGINT)
ends the bag after the current block of epochs (one chunk of the stream): it is closed, readable, marked
partial in its metadata, and holds a prefix of the full run.

MCAP is written a block of messages at a time: the records of a chunk of the stream are laid out with numpy
(:mod:`inssim_ros.ros.mcap_blocks`) and cut into MCAP chunks exactly where rosbags' writer cuts them, so the
file is byte for byte what rosbags writes message by message (5x slower), with the chunks optionally
compressed (zstd or lz4, :class:`ChunkCompression`). The mcap library's own writer is per message too
(3.9 us a message, 5.8 s for an hour's 1.5 M messages), so it is not used.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from io import BytesIO
from pathlib import Path
from typing import ClassVar

import numpy as np
import yaml
from rosbags.interfaces import Connection, Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import (
    Channel,
    McapWriter,
    PendingChunk,
    write_channel,
    write_record,
    write_string,
    write_uint16,
    write_uint32,
    write_uint64,
)
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.typesys import Stores, get_typestore

from inssim_ros.core.run_record import run_description
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.truth.motion import last_epoch_of
from inssim_ros.ros.mcap_blocks import MessageBlock, TopicMessages, interleave
from inssim_ros.ros.messages import DEFAULT_TOPICS, MESSAGE_TYPES, MessageFactory, Topic, scenario_topics
from inssim_ros.ros.transforms import TF_MESSAGE_TYPE, TF_STATIC_TOPIC, static_transforms, tf_message_payload

BAG_TOPICS = {Topic.IMU: "/imu/data_raw", **{topic: f"/{name}" for topic, name in DEFAULT_TOPICS.items()}}
BAG_TYPES = {topic: f"{message.__module__.split('.')[0]}/msg/{message.__name__}"
             for topic, message in MESSAGE_TYPES.items()}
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


class ChunkCompression(Enum):
    """How the MCAP chunks are compressed (rosbag2's storage presets offer zstd and lz4 too)."""

    NONE = "none"
    ZSTD = "zstd"
    LZ4 = "lz4"


def zstd_module():
    """The zstd module rosbags uses: the standard library's from Python 3.14, else backports.zstd."""
    try:
        from compression import zstd
    except ImportError:  # before Python 3.14
        from backports import zstd
    return zstd


def chunk_compressor(compression: ChunkCompression) -> tuple[str, Callable[[bytes], bytes]]:
    """The MCAP compression name and function (both libraries come with rosbags)."""
    if compression is ChunkCompression.ZSTD:
        return "zstd", zstd_module().compress
    if compression is ChunkCompression.LZ4:
        import lz4.frame

        return "lz4", lz4.frame.compress
    return "", bytes


def _index_pairs(parts: list) -> np.ndarray:
    """``(n, 2)`` uint64 (log time, offset) from a chunk's index entries: array pairs from
    :meth:`_McapWriter.write_block`, integer pairs from rosbags' per-message ``write``."""
    if all(isinstance(time, int) for time, _ in parts):
        return np.array(parts, dtype="<u8").reshape(-1, 2)
    return np.concatenate([np.column_stack([np.atleast_1d(times), np.atleast_1d(offsets)]).astype("<u8")
                           for times, offsets in parts])


MCAP_CHUNK_BYTES = 1 << 20  # a chunk is closed after the message that takes it past this (as rosbags does)


class _McapWriter(McapWriter):
    """rosbags' MCAP storage, with the channel metadata rosbag2 (Jazzy) writes (the offered QoS profiles and the
    type hash, ``topic_type_hash``), the distribution in the embedded metadata, a chosen chunk compression, and
    whole blocks of message records written at once (:meth:`write_block`): the file is byte for byte what
    rosbags' per-message ``write`` makes of the same messages."""

    def set_chunk_compression(self, compression: ChunkCompression) -> None:
        """Compress the chunks closed from now on (call before any message)."""
        self.compression, self.compressor = chunk_compressor(compression)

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

    def write_block(self, block: MessageBlock) -> None:
        """Append a block's records, closing a chunk after the message that takes it past
        :data:`MCAP_CHUNK_BYTES`."""
        first, count = 0, len(block.starts)
        while first < count:
            limit = block.starts[first] + (MCAP_CHUNK_BYTES - self.chunk.bio.tell())
            closing = first + int(np.searchsorted(block.ends[first:], limit, side="right"))
            end = min(closing + 1, count)
            self._append(block, first, end)
            if closing < count:
                self.close_chunk()
            first = end

    def _append(self, block: MessageBlock, first: int, end: int) -> None:
        base = self.chunk.bio.tell() - int(block.starts[first])
        self.chunk.bio.write(memoryview(block.data)[block.starts[first]:block.ends[end - 1]])
        channels, times = block.channel_ids[first:end], block.log_times[first:end]
        offsets = block.starts[first:end] + base
        _, first_seen = np.unique(channels, return_index=True)
        for channel in channels[np.sort(first_seen)].tolist():  # the chunk's index order: first message first
            mine = channels == channel
            self.chunk.msgs[channel].append((times[mine], offsets[mine]))
            self.channel_stats[channel] += int(np.count_nonzero(mine))
        start, stop = int(times.min()), int(times.max())
        self.chunk.message_start_time = min(start, self.chunk.message_start_time)
        self.chunk.message_end_time = max(stop, self.chunk.message_end_time)
        self.message_start_time = min(start, self.message_start_time)
        self.message_end_time = max(stop, self.message_end_time)

    def close_chunk(self) -> None:
        """The pending chunk, its message indexes and its chunk index entry (rosbags' layout; the index entries
        written from arrays)."""
        content = self.chunk.bio.getvalue()
        record = BytesIO()
        for value in (self.chunk.message_start_time, self.chunk.message_end_time, len(content)):
            write_uint64(record, value)
        write_uint32(record, 0)  # no CRC
        compressed = self.compressor(content)
        write_string(record, self.compression)
        write_uint64(record, len(compressed))
        record.write(compressed)
        chunk_start = self.bio.tell()
        write_record(self.bio, 0x06, record)
        chunk_end = self.bio.tell()
        index_offsets = []
        for channel, parts in self.chunk.msgs.items():
            index_offsets.append((channel, self.bio.tell()))
            pairs = _index_pairs(parts)
            record = BytesIO()
            write_uint16(record, channel)
            write_uint32(record, pairs.size * 8)
            record.write(pairs.tobytes())
            write_record(self.bio, 0x07, record)
        record = BytesIO()
        for value in (self.chunk.message_start_time, self.chunk.message_end_time, chunk_start,
                      chunk_end - chunk_start):
            write_uint64(record, value)
        write_uint32(record, len(index_offsets) * 10)
        for channel, offset in index_offsets:
            write_uint16(record, channel)
            write_uint64(record, offset)
        write_uint64(record, self.bio.tell() - chunk_end)
        write_string(record, self.compression)
        write_uint64(record, len(compressed))
        write_uint64(record, len(content))
        self.chunks.append(record)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))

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
    """rosbags' rosbag2 writer with the storage plugins above and ``ros_distro: jazzy`` in metadata.yaml; MCAP
    chunks compressed as ``chunk_compression`` says, and blocks of messages written at once (:meth:`write_block`)."""

    STORAGE_PLUGINS: ClassVar = {StoragePlugin.MCAP: _McapWriter, StoragePlugin.SQLITE3: _Sqlite3Writer}

    def __init__(self, path: Path, *, version: int, storage_plugin: StoragePlugin,
                 chunk_compression: ChunkCompression = ChunkCompression.NONE) -> None:
        super().__init__(path, version=version, storage_plugin=storage_plugin)
        if chunk_compression is not ChunkCompression.NONE and storage_plugin is not StoragePlugin.MCAP:
            raise ValueError("chunk compression applies to MCAP storage only")
        self.chunk_compression = chunk_compression

    def open(self) -> None:
        """Open the storage, set to the chosen chunk compression."""
        super().open()
        if isinstance(self.storage, _McapWriter):
            self.storage.set_chunk_compression(self.chunk_compression)

    def write_block(self, block: MessageBlock) -> None:
        """Write a block of message records (MCAP storage), counted as :meth:`write` counts messages."""
        assert isinstance(self.storage, _McapWriter), "blocks are written to MCAP storage only"
        if not len(block.starts):
            return
        self.storage.write_block(block)
        channels, counts = np.unique(block.channel_ids, return_counts=True)
        for channel, count in zip(channels.tolist(), counts.tolist(), strict=True):
            self.counts[channel] += count
        self.min_timestamp = min(int(block.log_times.min()), self.min_timestamp)
        self.max_timestamp = max(int(block.log_times.max()), self.max_timestamp)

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
              progress: Callable[[int], None] | None = None,
              compression: ChunkCompression = ChunkCompression.NONE, per_message: bool = False) -> BagReport:
    """Write the stream as the rosbag2 directory ``bag_dir`` (created; it must not exist), see the module
    docstring; returns what was written. ``stop()`` is asked after every block of epochs (true: end the bag
    there); ``progress(epochs)`` is told the epochs written so far. MCAP chunks are compressed as
    ``compression`` says. MCAP is written a block of messages at a time (:mod:`inssim_ros.ros.mcap_blocks`);
    ``per_message`` writes each message through rosbags' own ``write`` instead (the same bytes, 5x slower;
    sqlite3 always is)."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    factory = MessageFactory(stream, start_ns=start_ns)
    last_epoch = stream.truth.last_epoch
    if duration_s is not None:
        last_epoch = min(last_epoch, last_epoch_of(duration_s, stream.imu_rate_hz))
    report = BagReport(path=bag_dir, counts={})
    with JazzyWriter(bag_dir, version=9, storage_plugin=STORAGE_PLUGINS[storage],
                     chunk_compression=compression) as writer:
        connections = {}
        for topic in scenario_topics(stream.scenario):
            connections[topic] = writer.add_connection(BAG_TOPICS[topic], BAG_TYPES[topic], typestore=typestore,
                                                       offered_qos_profiles=[offered_qos()])
        tf = writer.add_connection(TF_STATIC_TOPIC, TF_MESSAGE_TYPE, typestore=typestore,
                                   offered_qos_profiles=[offered_qos(transient_local=True, depth=1)])
        frames = factory.frames
        writer.write(tf, start_ns, tf_message_payload(static_transforms(stream, frames), start_ns))
        if storage is BagStorage.MCAP and not per_message:
            _write_blocks(stream, factory, writer, connections, report, last_epoch, stop, progress)
        else:
            _write_epochs(stream, factory, writer, connections, report, last_epoch, stop, progress)
        report.counts = {connection.topic: writer.counts[connection.id] for connection in writer.connections}
        if report.partial:
            writer.set_custom_data(PARTIAL_KEY, "true")
        initial = stream.truth.initial
        writer.set_custom_data(RUN_KEY, yaml.safe_dump({**run_description(stream), "start_time_unix_ns": start_ns,
                                                        "scenario_duration_s": stream.truth.duration_s}))
        origin = (math.degrees(initial.lat_rad), math.degrees(initial.lon_rad), float(initial.height_m))
        writer.set_custom_data(ORIGIN_KEY, " ".join(map(repr, origin)))
    return report


def _block_written(report: BagReport, last: tuple[int, int] | None, last_epoch: int, rate_hz: float,
                   stop: Callable[[], bool] | None, progress: Callable[[int], None] | None) -> bool:
    """After a block: record its last written ``(epoch, stamp)`` (None: nothing was), tell ``progress``; true when
    the bag ends here (complete, or stopped: then it is partial)."""
    if last is not None:
        report.last_stamp_ns, report.last_time_s = last[1], last[0] / rate_hz
    done = last is None or last[0] >= last_epoch
    if progress is not None:
        progress(0 if last is None else last[0])
    if done or (stop is not None and stop()):
        report.partial = not done
        return True
    return False


def _write_blocks(stream, factory, writer, connections, report, last_epoch, stop, progress) -> None:
    """Chunk by chunk of the stream, each as one block of message records in publishing order."""
    order = list(connections)  # publishing order (scenario_topics)
    for chunk in stream.chunks():
        blocks = factory.blocks(chunk)
        kept = int(np.searchsorted(blocks.epochs, last_epoch, side="right"))
        topics = []
        for topic in order:
            block = blocks.topics.get(topic)
            if block is not None:
                count = int(np.searchsorted(block.rows, kept))
                topics.append(TopicMessages(connections[topic].id, block.rows[:count], block.raw[:count]))
        writer.write_block(interleave(blocks.stamps_ns[:kept], topics))
        last = (int(blocks.epochs[kept - 1]), int(blocks.stamps_ns[kept - 1])) if kept else None
        if _block_written(report, last, last_epoch, stream.imu_rate_hz, stop, progress):
            return


def _write_epochs(stream, factory, writer, connections, report, last_epoch, stop, progress) -> None:
    """Epoch by epoch (:meth:`MessageFactory.epochs`, publishing order), each message through rosbags' ``write``."""
    for chunk in stream.chunks():
        last = None
        for epoch in factory.epochs(chunk):
            if epoch.epoch > last_epoch:
                break
            for topic, payload in epoch.messages:
                writer.write(connections[topic], epoch.stamp_ns, payload)
            last = (epoch.epoch, epoch.stamp_ns)
        if _block_written(report, last, last_epoch, stream.imu_rate_hz, stop, progress):
            return
