"""MCAP message records of whole blocks of messages, laid out with numpy (what makes ``inssim_bag`` fast).

An MCAP Message record is ``opcode 0x05, uint64 length, uint16 channel_id, uint32 sequence, uint64 log_time,
uint64 publish_time, data`` (little endian, packed). Our messages of one topic all have the same size (fixed
frame ids, :mod:`inssim_ros.ros.cdr`), so a topic's records in a chunk are one ``(k, 31 + size)`` byte array.
:func:`interleave` puts the records of several topics in publishing order (per epoch: the topics in the given
order, an epoch without a topic's message skipping it) without a Python step per message: epochs with the
same set of topics are laid out together as fixed-size rows, and the stream is the runs of consecutive epochs
with the same set, joined. The storage writer (:mod:`inssim_ros.ros.bag`) cuts that stream into chunks and
writes the message indexes from the offsets returned here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

MESSAGE_OPCODE = 0x05
_RECORD_HEADER = np.dtype({"names": ["opcode", "length", "channel_id", "sequence", "log_time", "publish_time"],
                           "formats": ["u1", "<u8", "<u2", "<u4", "<u8", "<u8"], "offsets": [0, 1, 9, 11, 15, 23],
                           "itemsize": 31})
RECORD_HEADER_SIZE = _RECORD_HEADER.itemsize
_LENGTH_FIELD_END = 9  # the record length counts what follows opcode and length


@dataclass(frozen=True)
class TopicMessages:
    """One topic's messages in a block: its channel, the rows (epochs) they belong to, their payload bytes."""

    channel_id: int
    rows: np.ndarray  # (k,) increasing row indices
    payloads: np.ndarray  # (k, size) uint8


@dataclass(frozen=True)
class MessageBlock:
    """Message records in publishing order: the bytes, and per message its channel, log time and byte range."""

    data: bytes
    channel_ids: np.ndarray  # (m,) uint16
    log_times: np.ndarray  # (m,) int64 nanoseconds
    starts: np.ndarray  # (m,) offset of the record in data
    ends: np.ndarray  # (m,) offset just past it


def _record_headers(channel_id: int, stamps_ns: np.ndarray, size: int) -> np.ndarray:
    """``(k, 31)`` uint8: Message record headers for payloads of ``size`` bytes, log and publish time = stamp,
    sequence 0."""
    header = np.zeros(len(stamps_ns), dtype=_RECORD_HEADER)
    header["opcode"] = MESSAGE_OPCODE
    header["length"] = RECORD_HEADER_SIZE - _LENGTH_FIELD_END + size
    header["channel_id"] = channel_id
    header["log_time"] = stamps_ns
    header["publish_time"] = stamps_ns
    return header.view(np.uint8).reshape(len(stamps_ns), RECORD_HEADER_SIZE)


def interleave(stamps_ns: np.ndarray, topics: Sequence[TopicMessages]) -> MessageBlock:
    """The records of ``topics`` for rows ``0 .. len(stamps_ns) - 1`` in publishing order, see the module docstring."""
    rows_count = len(stamps_ns)
    if rows_count == 0:
        empty = np.zeros(0, dtype=np.int64)
        return MessageBlock(data=b"", channel_ids=empty.astype(np.uint16), log_times=empty, starts=empty, ends=empty)
    sizes = np.array([RECORD_HEADER_SIZE + t.payloads.shape[1] for t in topics], dtype=np.int64)
    present = np.zeros((rows_count, len(topics)), dtype=bool)
    for index, topic in enumerate(topics):
        present[topic.rows, index] = True
    pattern = present @ (1 << np.arange(len(topics), dtype=np.int64))
    before = np.cumsum(present * sizes, axis=1) - present * sizes  # bytes of the row's earlier messages
    row_sizes = present @ sizes
    row_starts = np.cumsum(row_sizes) - row_sizes

    tables: dict[int, np.ndarray] = {}
    rank = np.empty(rows_count, dtype=np.int64)
    for value in np.unique(pattern):
        rows = np.flatnonzero(pattern == value)
        rank[rows] = np.arange(len(rows))
        table = np.empty((len(rows), int(sizes[[value >> i & 1 == 1 for i in range(len(topics))]].sum())),
                         dtype=np.uint8)
        column = 0
        for i, topic in enumerate(topics):
            if value >> i & 1:
                mine = np.searchsorted(topic.rows, rows)
                table[:, column:column + RECORD_HEADER_SIZE] = _record_headers(topic.channel_id, stamps_ns[rows],
                                                                               topic.payloads.shape[1])
                table[:, column + RECORD_HEADER_SIZE:column + sizes[i]] = topic.payloads[mine]
                column += int(sizes[i])
        tables[int(value)] = table
    changes = np.flatnonzero(pattern[1:] != pattern[:-1]) + 1
    run_starts = np.concatenate([[0], changes]).tolist()
    run_ends = np.concatenate([changes, [rows_count]]).tolist()
    data = b"".join(tables[int(pattern[a])][rank[a]:rank[a] + b - a] for a, b in zip(run_starts, run_ends,
                                                                                       strict=True))

    starts = np.concatenate([row_starts[t.rows] + before[t.rows, i] for i, t in enumerate(topics)])
    order = np.argsort(starts, kind="stable")
    starts = starts[order]
    return MessageBlock(
        data=data,
        channel_ids=np.concatenate([np.full(len(t.rows), t.channel_id, dtype=np.uint16) for t in topics])[order],
        log_times=np.concatenate([stamps_ns[t.rows] for t in topics]).astype(np.int64)[order],
        starts=starts,
        ends=starts + np.concatenate([np.full(len(t.rows), sizes[i]) for i, t in enumerate(topics)])[order])
