"""Read an inssim_bag rosbag2 back into the report's :class:`~inssim_ros.analysis.report_data.ReportData`.

The bag carries everything needed: the truth (``/ground_truth/odom``, ENU in ``map``), the measured IMU,
the fixes, ``/tf_static`` (the lever arm), and in its metadata the run description and the map origin.
Converting back from ENU/FLU uses the same frame functions as writing (each is its own inverse).

The bag is read block by block, never whole: an MCAP file chunk by chunk through its summary's chunk index
and each chunk's message indexes (the records are located by offset and only the bytes of the fields in
:data:`REPORT_FIELDS` are gathered, with numpy), an sqlite3 file in batches of rows. Every message must have
the layout inssim_bag writes (its size and frame ids; checked), so the fields sit at known offsets.

The numbers decoded are checked as every reader's are (:func:`~inssim_ros.core.number_table.check_columns`,
:data:`BAG_LAYOUTS`): finite (a fix's position NaN only without a fix), within the plausibility limits (rates,
accelerations, speeds, the height), quaternion components within [-1, 1], covariance diagonals >= 0, and each
topic's stamps strictly increasing; a problem names the bag, the topic and the message (counted from the
topic's first).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from inssim_ros.analysis.report_data import ReportBuilder, ReportData, ReportInputError, checked_run
from inssim_ros.core.nav.attitude import dcm_from_quat_array, euler_from_dcm_array
from inssim_ros.core.nav.earth import geodetic_to_enu
from inssim_ros.core.number_table import Column, Header, TableError, TableLayout, check_columns
from inssim_ros.core.scenario.fields import ScenarioError, parse_yaml_text, read_yaml_file
from inssim_ros.core.scenario.limits import LIMITS, Bound
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.ros.bag import BAG_TOPICS, ORIGIN_KEY, RUN_KEY, zstd_module
from inssim_ros.ros.frames import frd_to_flu, mat_nb_from_ros
from inssim_ros.ros.messages import AIDING_TOPICS, FrameIds, Topic, message_layouts
from inssim_ros.ros.transforms import TF_STATIC_TOPIC

_SPEED = (-LIMITS[Bound.SPEED].high, LIMITS[Bound.SPEED].high)
_RATE = (-LIMITS[Bound.ANGULAR_RATE].high, LIMITS[Bound.ANGULAR_RATE].high)
_ACCEL = (-LIMITS[Bound.ACCELERATION].high, LIMITS[Bound.ACCELERATION].high)
_UNIT = (-1.0, 1.0)
_VARIANCE = (0.0, math.inf)
_ANY = (-math.inf, math.inf)


def _layout(columns: tuple[tuple[str, tuple[float, float]], ...], what: str, *, absent: tuple[str, ...] = ()
            ) -> TableLayout:
    return TableLayout(columns=tuple(Column(name, *span, may_be_absent=name in absent) for name, span in columns),
                       header=Header.NONE, min_rows=0, what=what)


# What the report reads of each topic, as columns (t_s: seconds from t = 0, from the header stamp).
BAG_LAYOUTS = {
    Topic.IMU: _layout((("t_s", _ANY), *((f"angular_velocity_{a}_radps", _RATE) for a in "xyz"),
                        *((f"linear_acceleration_{a}_mps2", _ACCEL) for a in "xyz")), "IMU messages"),
    Topic.TRUTH: _layout((("t_s", _ANY), *((f"position_{a}_m", _ANY) for a in "xyz"),
                          *((f"orientation_{a}", _UNIT) for a in "xyzw"), *((f"linear_{a}_mps", _SPEED) for a in "xyz"),
                          *((f"angular_{a}_radps", _RATE) for a in "xyz")), "odometry messages"),
    Topic.GNSS_FIX: _layout((("t_s", _ANY), ("status", (float(FixStatus.NO_FIX), float(FixStatus.GBAS_FIX))),
                             ("latitude_deg", (-90.0, 90.0)), ("longitude_deg", (-180.0, 360.0)),
                             ("altitude_m", (LIMITS[Bound.HEIGHT].low, LIMITS[Bound.HEIGHT].high)),
                             *((f"position_covariance_{a}{a}", _VARIANCE) for a in "xyz")), "fix messages",
                            absent=("latitude_deg", "longitude_deg", "altitude_m")),
    Topic.GNSS_VELOCITY: _layout((("t_s", _ANY), *((f"linear_{a}_mps", _SPEED) for a in "xyz"),
                                  *((f"covariance_{a}{a}", _VARIANCE) for a in "xyz")), "velocity messages"),
}


def _columns(topic: Topic, fields: np.ndarray, start_ns: int) -> np.ndarray:
    """The numbers of one topic's messages in :data:`BAG_LAYOUTS` order."""
    time_s = _seconds(fields, start_ns)[:, None]
    if topic is Topic.IMU:
        return np.hstack([time_s, fields["angular_velocity"], fields["linear_acceleration"]])
    if topic is Topic.TRUTH:
        return np.hstack([time_s, fields["pose"], fields["twist"]])
    if topic is Topic.GNSS_FIX:
        return np.hstack([time_s, fields["status"].astype(np.float64)[:, None], fields["position"],
                          fields["position_covariance"][:, [0, 4, 8]]])
    return np.hstack([time_s, fields["twist"][:, :3], fields["covariance"][:, [0, 7, 14]]])


class _BagNumbers:
    """Each block's numbers checked topic by topic (:data:`BAG_LAYOUTS`), messages counted from each topic's first
    and its stamps in order across blocks."""

    def __init__(self, path: Path, start_ns: int) -> None:
        self.path, self.start_ns = path, start_ns
        self.seen: dict[Topic, int] = {}
        self.last: dict[Topic, np.ndarray] = {}

    def check(self, block: dict[str, np.ndarray]) -> None:
        """ReportInputError naming the bag, the topic and the message for the first number out of its layout."""
        for topic, layout in BAG_LAYOUTS.items():
            fields = block.get(BAG_TOPICS[topic])
            if fields is None or not len(fields):
                continue
            values = _columns(topic, fields, self.start_ns)
            seen, previous = self.seen.get(topic, 0), self.last.get(topic)
            first = seen if previous is None else seen - 1  # the row before: the previous block's last message
            names = tuple(column.name for column in layout.columns)
            try:
                check_columns(f"{self.path}: {BAG_TOPICS[topic]}", names,
                              values if previous is None else np.vstack([previous, values]), layout,
                              line_of=lambda row, first=first: first + row + 1, row_word="message")
            except TableError as exc:
                raise ReportInputError(str(exc)) from None
            self.seen[topic], self.last[topic] = seen + len(values), values[-1:]


def read_run_metadata(path: Path) -> tuple[dict, int, tuple[float, float, float]]:
    """What inssim_bag put in a bag's metadata: the run description, the stamp of t = 0 (ns) and the map
    origin (lat_deg, lon_deg, h_m); ReportInputError naming the metadata file otherwise."""
    metadata_path = path / "metadata.yaml"
    try:
        metadata = read_yaml_file(metadata_path, what="bag metadata")
        custom = metadata["rosbag2_bagfile_information"].get("custom_data") or {}
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    except (KeyError, TypeError, AttributeError) as exc:
        raise ReportInputError(f"{metadata_path}: not rosbag2 metadata (no {exc})") from None
    if not isinstance(custom, dict) or RUN_KEY not in custom or ORIGIN_KEY not in custom:
        raise ReportInputError(f"{metadata_path}: not written by inssim_bag (no {RUN_KEY} in its custom_data)")
    try:
        run = checked_run(parse_yaml_text(custom[RUN_KEY], source=str(metadata_path)), str(metadata_path))
        lat0, lon0, h0 = (float(v) for v in custom[ORIGIN_KEY].split())
    except (ScenarioError, ValueError, AttributeError) as exc:
        raise ReportInputError(f"{metadata_path}: custom_data: {exc}") from None
    start_ns = run.get("start_time_unix_ns")
    if isinstance(start_ns, bool) or not isinstance(start_ns, int):
        raise ReportInputError(f"{metadata_path}: custom_data: {RUN_KEY} has no start_time_unix_ns")
    return run, start_ns, (lat0, lon0, h0)


# The fields the report reads of each topic (the rest of each message is skipped unread).
REPORT_FIELDS = {
    Topic.IMU: ("sec", "nanosec", "angular_velocity", "linear_acceleration"),
    Topic.TRUTH: ("sec", "nanosec", "pose", "twist"),
    Topic.GNSS_FIX: ("sec", "nanosec", "status", "position", "position_covariance"),
    Topic.GNSS_VELOCITY: ("sec", "nanosec", "twist", "covariance"),
}
_MESSAGE_HEADER = 31  # MCAP Message record: opcode, length, channel, sequence, log time, publish time
_COMPRESSED = {"": lambda data, _: data, "zstd": lambda data, _: zstd_module().decompress(data),
               "lz4": lambda data, _: _lz4().decompress(data)}


def _lz4():
    import lz4.frame

    return lz4.frame


@dataclass(frozen=True)
class _TopicReader:
    """How to read one topic's messages: their size, the bytes of the wanted fields and their dtype."""

    topic: str
    size: int
    positions: np.ndarray
    dtype: np.dtype
    constants: list[tuple[int, bytes]]

    def decode(self, field_bytes: np.ndarray) -> np.ndarray:
        """The fields from ``(k, len(positions))`` bytes gathered at :attr:`positions` of each message."""
        return np.ascontiguousarray(field_bytes).view(self.dtype).reshape(-1)

    def check(self, message: bytes | np.ndarray, source: str) -> None:
        """One message has the layout inssim_bag writes (its frame ids where they belong); ReportInputError if not."""
        data = bytes(message)
        if len(data) != self.size or any(data[o:o + len(c)] != c for o, c in self.constants):
            raise ReportInputError(f"{source}: {self.topic}: messages of another layout than inssim_bag writes "
                                   f"({len(data)} bytes, expected {self.size} with its frame ids)")


def _topic_readers() -> dict[str, _TopicReader]:
    layouts = message_layouts(FrameIds())
    readers = {}
    for topic, names in REPORT_FIELDS.items():
        layout = layouts[topic]
        positions, dtype = layout.fields(names)
        readers[BAG_TOPICS[topic]] = _TopicReader(BAG_TOPICS[topic], layout.size, positions, dtype, layout.constants)
    return readers


def _uint(data: bytes, offset: int, size: int) -> int:
    return int.from_bytes(data[offset:offset + size], "little")


@dataclass(frozen=True)
class _ChunkIndex:
    """An MCAP Chunk Index record: where a chunk and its message indexes are, and its time span."""

    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    uncompressed_size: int


_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_SIZE = 1 + 8 + 20  # opcode, length, summary start, summary offset start, summary CRC


def _string(data: bytes, at: int) -> tuple[str, int]:
    length = _uint(data, at, 4)
    return data[at + 4:at + 4 + length].decode(), at + 4 + length


def _mcap_summary(path: Path, handle) -> tuple[dict[int, str], list[_ChunkIndex]]:
    """The channels (id: topic) and chunk indexes of an MCAP file's summary section (MCAP spec: Footer,
    Channel 0x04, Chunk Index 0x08)."""
    size = handle.seek(0, 2)
    handle.seek(size - _FOOTER_SIZE - len(_MAGIC))
    footer = handle.read(_FOOTER_SIZE + len(_MAGIC))
    if footer[-len(_MAGIC):] != _MAGIC or footer[0] != 0x02 or not _uint(footer, 9, 8):
        raise ReportInputError(f"{path}: an MCAP file without a summary (not closed?)")
    start, end = _uint(footer, 9, 8), _uint(footer, 17, 8) or size - _FOOTER_SIZE - len(_MAGIC)
    handle.seek(start)
    summary = handle.read(end - start)
    channels, indexes, at = {}, [], 0
    while at < len(summary):
        opcode, length = summary[at], _uint(summary, at + 1, 8)
        body = summary[at + 9:at + 9 + length]
        if opcode == 0x04:
            channels[_uint(body, 0, 2)] = _string(body, 4)[0]
        elif opcode == 0x08:
            map_length = _uint(body, 32, 4)
            offsets = {_uint(body, 36 + i, 2): _uint(body, 38 + i, 8) for i in range(0, map_length, 10)}
            rest = 36 + map_length
            _, after_name = _string(body, rest + 8)
            indexes.append(_ChunkIndex(_uint(body, 0, 8), _uint(body, 8, 8), _uint(body, 16, 8), _uint(body, 24, 8),
                                       offsets, _uint(body, rest, 8), _uint(body, after_name + 8, 8)))
        at += 9 + length
    if not indexes:
        raise ReportInputError(f"{path}: an MCAP file without a chunk index")
    return channels, indexes


def _mcap_blocks(path: Path, readers: dict[str, _TopicReader], window_ns: tuple[int, int] | None
                 ) -> Iterator[dict[str, np.ndarray]]:
    """Per MCAP chunk (those overlapping ``window_ns``), the wanted fields of each topic's messages. The summary,
    chunk and message index records are read directly; the messages are gathered with the index offsets."""
    with path.open("rb") as handle:
        all_channels, chunk_indexes = _mcap_summary(path, handle)
        channels = {cid: topic for cid, topic in all_channels.items() if topic in readers}
        for index in sorted(chunk_indexes, key=lambda c: c.chunk_start_offset):
            if window_ns is not None and (index.message_end_time < window_ns[0]
                                          or index.message_start_time > window_ns[1]):
                continue
            if not channels.keys() & index.message_index_offsets.keys():
                continue
            handle.seek(index.chunk_start_offset)
            record = handle.read(index.chunk_length + index.message_index_length)
            name_length = _uint(record, 37, 4)
            compression = record[41:41 + name_length].decode()
            size = _uint(record, 41 + name_length, 8)
            start = 49 + name_length
            content = np.frombuffer(_COMPRESSED[compression](record[start:start + size], index.uncompressed_size),
                                    dtype=np.uint8)
            block = {}
            for cid, offset in index.message_index_offsets.items():
                if cid not in channels:
                    continue
                at = offset - index.chunk_start_offset
                length = _uint(record, at + 11, 4)
                pairs = np.frombuffer(record, dtype="<u8", count=length // 8, offset=at + 15).reshape(-1, 2)
                reader = readers[channels[cid]]
                starts = pairs[:, 1].astype(np.int64) + _MESSAGE_HEADER
                reader.check(content[starts[0]:starts[0] + reader.size], str(path))
                lengths = np.frombuffer(np.ascontiguousarray(content[(starts - 30)[:, None] + np.arange(8)]),
                                        dtype="<u8")  # the record length: what follows it, header and data
                if np.any(lengths != reader.size + _MESSAGE_HEADER - 9):
                    raise ReportInputError(f"{path}: {reader.topic}: messages of different sizes (not written by "
                                           "inssim_bag)")
                block[channels[cid]] = reader.decode(content[starts[:, None] + reader.positions[None, :]])
            yield block


def _sqlite_blocks(path: Path, readers: dict[str, _TopicReader], window_ns: tuple[int, int] | None,
                   batch: int = 65_536) -> Iterator[dict[str, np.ndarray]]:
    """Per batch of rows in time order (within ``window_ns``), the wanted fields of each topic's messages."""
    import sqlite3

    connection = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        topics = {tid: name for tid, name in connection.execute("SELECT id, name FROM topics") if name in readers}
        low, high = window_ns if window_ns is not None else (0, 2**63 - 1)
        marks = ",".join("?" * len(topics))
        cursor = connection.execute(f"SELECT topic_id, data FROM messages WHERE topic_id IN ({marks}) AND "
                                    "timestamp BETWEEN ? AND ? ORDER BY timestamp, id", (*topics, low, high))
        while rows := cursor.fetchmany(batch):
            by_topic: dict[int, list[bytes]] = {}
            for tid, data in rows:
                by_topic.setdefault(tid, []).append(data)
            block = {}
            for tid, payloads in by_topic.items():
                reader = readers[topics[tid]]
                reader.check(payloads[0], str(path))
                joined = b"".join(payloads)
                if len(joined) != reader.size * len(payloads):
                    raise ReportInputError(f"{path}: {reader.topic}: messages of different sizes (not written by "
                                           "inssim_bag)")
                messages = np.frombuffer(joined, dtype=np.uint8).reshape(-1, reader.size)
                block[topics[tid]] = reader.decode(messages[:, reader.positions])
            yield block
    finally:
        connection.close()


def bag_blocks(path: Path, *, window_ns: tuple[int, int] | None = None) -> Iterator[dict[str, np.ndarray]]:
    """The report's fields of an inssim_bag bag, block by block in time order (see :data:`REPORT_FIELDS`)."""
    metadata = read_yaml_file(path / "metadata.yaml", what="bag metadata")["rosbag2_bagfile_information"]
    storage = metadata.get("storage_identifier")
    files = metadata.get("relative_file_paths") or []
    readers = _topic_readers()
    blocks = {"mcap": _mcap_blocks, "sqlite3": _sqlite_blocks}.get(storage)
    if blocks is None or len(files) != 1:
        raise ReportInputError(f"{path / 'metadata.yaml'}: a {storage} bag of {len(files)} file(s) (inssim_bag "
                               "writes one mcap or sqlite3 file)")
    yield from blocks(path / files[0], readers, window_ns)


def merged_blocks(blocks: Iterator[dict[str, np.ndarray]], *, rows: int = 1 << 15) -> Iterator[dict[str, np.ndarray]]:
    """Consecutive blocks joined until one holds ``rows`` messages (fewer, larger steps; memory still bounded)."""
    pending: list[dict[str, np.ndarray]] = []
    count = 0
    for block in blocks:
        pending.append(block)
        count += sum(len(fields) for fields in block.values())
        if count >= rows:
            yield _join(pending)
            pending, count = [], 0
    if pending:
        yield _join(pending)


def _join(blocks: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    topics = dict.fromkeys(topic for block in blocks for topic in block)
    return {topic: np.concatenate([block[topic] for block in blocks if topic in block]) for topic in topics}


def _message_counts(path: Path) -> dict[str, int]:
    metadata = read_yaml_file(path / "metadata.yaml", what="bag metadata")["rosbag2_bagfile_information"]
    return {entry["topic_metadata"]["name"]: int(entry["message_count"])
            for entry in metadata.get("topics_with_message_count") or []}


def message_total(path: Path) -> int:
    """Messages of the topics the report reads (from the metadata; 0 if it cannot say)."""
    try:
        counts = _message_counts(path)
    except (ScenarioError, KeyError, TypeError, ValueError):
        return 0
    return sum(counts.get(BAG_TOPICS[topic], 0) for topic in REPORT_FIELDS)


_LEVER_ARM = _layout(tuple((f"gnss_link_{a}_m", (-LIMITS[Bound.LEVER_ARM].high, LIMITS[Bound.LEVER_ARM].high))
                           for a in "xyz"), "transforms")


def _lever_arm_flu(path: Path) -> np.ndarray:
    """The GNSS lever arm (FLU) from ``/tf_static`` (zero if the bag has none), within the lever-arm limit."""
    lever_flu = _tf_lever_arm_flu(path)
    try:
        check_columns(f"{path}: {TF_STATIC_TOPIC}", tuple(c.name for c in _LEVER_ARM.columns), lever_flu[None, :],
                      _LEVER_ARM, row_word="transform")
    except TableError as exc:
        raise ReportInputError(str(exc)) from None
    return lever_flu


def _tf_lever_arm_flu(path: Path) -> np.ndarray:
    """The GNSS lever arm (FLU) as ``/tf_static`` holds it."""
    lever_flu = np.zeros(3)
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if c.topic == TF_STATIC_TOPIC]
        for connection, _, raw in reader.messages(connections=connections):
            for transform in reader.deserialize(raw, connection.msgtype).transforms:
                if transform.child_frame_id == "gnss_link":
                    t = transform.transform.translation
                    lever_flu = np.array([t.x, t.y, t.z])
    return lever_flu


def _seconds(fields: np.ndarray, start_ns: int) -> np.ndarray:
    """Seconds from t = 0 of the messages' header stamps (from integer nanoseconds: exact to the rounding of
    the last step, where seconds since 1970 as a double would lose 0.2 microseconds)."""
    return (_stamps_ns(fields) - start_ns) / 1e9


def _stamps_ns(fields: np.ndarray) -> np.ndarray:
    return fields["sec"].astype(np.int64) * 1_000_000_000 + fields["nanosec"]


def _matching(sorted_stamps: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``stamps``: its index in ``sorted_stamps`` and whether it is there."""
    at = np.searchsorted(sorted_stamps, stamps)
    found = (at < len(sorted_stamps)) & (sorted_stamps[np.minimum(at, len(sorted_stamps) - 1)] == stamps)
    return at, found


class _BagGnss:
    """Fixes wait here until the truth of their epoch arrives (the odometry follows the fix and the velocity of
    the same epoch), then go to the builder with the true antenna."""

    def __init__(self, builder: ReportBuilder, origin: tuple[float, float, float], lever_flu: np.ndarray,
                 start_ns: int) -> None:
        self.builder, self.origin, self.lever_flu, self.start_ns = builder, origin, lever_flu, start_ns
        self.fixes: list[np.ndarray] = []
        self.velocities: list[np.ndarray] = []

    def add(self, fixes: np.ndarray | None, velocities: np.ndarray | None) -> None:
        if fixes is not None:
            self.fixes.append(fixes)
        if velocities is not None:
            self.velocities.append(velocities)

    def match(self, truth_stamps: np.ndarray, position: np.ndarray, mat_enu_flu: np.ndarray,
              velocity_enu: np.ndarray, body_rate: np.ndarray) -> None:
        """Hand over the waiting fixes of these truth epochs."""
        if not self.fixes:
            return
        fixes = np.concatenate(self.fixes)
        rows, found = _matching(truth_stamps, _stamps_ns(fixes))
        self.fixes = [fixes[~found]] if np.any(~found) else []
        if not np.any(found):
            return
        fixes, rows = fixes[found], rows[found]
        stamps = _stamps_ns(fixes)
        velocities = np.concatenate(self.velocities) if self.velocities else None
        nan3 = np.full((len(fixes), 3), math.nan)
        gnss_velocity, velocity_std = nan3.copy(), nan3.copy()
        if velocities is not None and len(velocities):
            velocity_stamps = _stamps_ns(velocities)
            at, has = _matching(velocity_stamps, stamps)
            matched = velocities[at[has]]
            gnss_velocity[has] = matched["twist"][:, :3]
            velocity_std[has] = np.sqrt(matched["covariance"][:, [0, 7, 14]])
            self.velocities = [velocities[velocity_stamps > stamps.max()]]
        lat0, lon0, h0 = self.origin
        position_fix = fixes["position"]
        lever = self.lever_flu
        self.builder.add_gnss(
            _seconds(fixes, self.start_ns),
            geodetic_to_enu(np.radians(position_fix[:, 0]), np.radians(position_fix[:, 1]), position_fix[:, 2],
                            origin_lat_rad=np.radians(lat0), origin_lon_rad=np.radians(lon0), origin_height_m=h0),
            gnss_velocity, np.sqrt(fixes["position_covariance"][:, [0, 4, 8]]), velocity_std,
            fixes["status"].astype(float), position[rows] + mat_enu_flu[rows] @ lever,
            velocity_enu[rows] + np.einsum("nij,nj->ni", mat_enu_flu[rows], np.cross(body_rate[rows], lever)))

    def finish(self, path: Path) -> None:
        if self.fixes and any(len(f) for f in self.fixes):
            raise ReportInputError(f"{path}: its topics do not fit together (GNSS fixes without the truth of their "
                                   "epoch)")


def load_bag(path: Path, *, progress: Callable[[int], None] | None = None) -> ReportData:
    """An inssim_bag directory, read block by block (memory bounded by the decimated series and the fixes); the
    Allan panel's still stretch is read again on its own. ``progress(messages)`` after each block."""
    run, start_ns, origin = read_run_metadata(path)
    counts = _message_counts(path)
    if not counts.get(BAG_TOPICS[Topic.TRUTH]) or not counts.get(BAG_TOPICS[Topic.IMU]):
        raise ReportInputError(f"{path}: the bag has no /ground_truth/odom or /imu/data_raw messages")
    try:
        builder = ReportBuilder(source=str(path), run=run, truth_count=counts.get(BAG_TOPICS[Topic.TRUTH], 0),
                                imu_count=counts.get(BAG_TOPICS[Topic.IMU], 0),
                                imu_label="measured IMU (the bag has no true IMU)",
                                gnss_count=counts.get(BAG_TOPICS[Topic.GNSS_FIX], 0))
        gnss = _BagGnss(builder, origin, _lever_arm_flu(path), start_ns)
        numbers = _BagNumbers(path, start_ns)
        done = 0
        for block in merged_blocks(bag_blocks(path)):
            numbers.check(block)
            _add_block(builder, gnss, block, start_ns)
            done += sum(len(fields) for fields in block.values())
            if progress is not None:
                progress(done)
        gnss.finish(path)
        static = builder.static_stretch()
        increments = None
        interval_s = 1.0 / float(run["imu_rate_hz"])
        if static is not None:
            window = (start_ns + math.floor(static[0] * 1e9), start_ns + math.ceil(static[1] * 1e9))
            parts = []
            for block in bag_blocks(path, window_ns=window):
                imu = block.get(BAG_TOPICS[Topic.IMU])
                if imu is not None and len(imu):
                    time_s = _seconds(imu, start_ns)
                    inside = (time_s > static[0]) & (time_s <= static[1])
                    parts.append(frd_to_flu(np.column_stack([imu["angular_velocity"], imu["linear_acceleration"]])
                                            .reshape(-1, 2, 3)).reshape(-1, 6)[inside] * interval_s)
            increments = np.concatenate(parts) if parts else np.zeros((0, 6))
        data = builder.finish(static_increments=increments, imu_interval_s=interval_s)
        aiding = [f"{BAG_TOPICS[t]} ({counts[BAG_TOPICS[t]]} messages)" for t in sorted(AIDING_TOPICS, key=str)
                  if counts.get(BAG_TOPICS[t])]
        if aiding:  # said, not silently left out
            data = replace(data, notes=(f"The bag holds {', '.join(aiding)}; their errors against the truth need "
                                        "the truth behind them, which only an export has (its files' true_* "
                                        "columns): inssim_report on the export of the same run shows them.",))
        return data
    except ReportInputError:
        raise
    except (ValueError, IndexError) as exc:  # a bag whose topics do not fit together
        raise ReportInputError(f"{path}: its topics do not fit together ({exc})") from None
    except Exception as exc:  # whatever the storage reader makes of a damaged file: one line naming the bag
        raise ReportInputError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from None


def _add_block(builder: ReportBuilder, gnss: _BagGnss, block: dict[str, np.ndarray], start_ns: int) -> None:
    """One block of the bag into the builder (FLU back to FRD, ENU as the odometry gives it)."""
    gnss.add(block.get(BAG_TOPICS[Topic.GNSS_FIX]), block.get(BAG_TOPICS[Topic.GNSS_VELOCITY]))
    odometry = block.get(BAG_TOPICS[Topic.TRUTH])
    if odometry is not None and len(odometry):
        pose, twist = odometry["pose"], odometry["twist"]
        quat_ros = pose[:, 3:7]
        mat_enu_flu = dcm_from_quat_array(quat_ros[:, [3, 0, 1, 2]])  # the orientation itself: FLU into ENU
        velocity_enu = np.einsum("nij,nj->ni", mat_enu_flu, twist[:, :3])
        builder.add_truth(_seconds(odometry, start_ns), pose[:, :3], velocity_enu,
                          np.degrees(euler_from_dcm_array(mat_nb_from_ros(quat_ros))))
        gnss.match(_stamps_ns(odometry), pose[:, :3], mat_enu_flu, velocity_enu, twist[:, 3:])
    imu = block.get(BAG_TOPICS[Topic.IMU])
    if imu is not None and len(imu):
        # FLU back to FRD: the flip is its own inverse.
        builder.add_imu(_seconds(imu, start_ns), frd_to_flu(imu["angular_velocity"]),
                        frd_to_flu(imu["linear_acceleration"]))
