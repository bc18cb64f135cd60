"""CDR (XCDR1, little endian) serialization of whole blocks of fixed-layout messages with numpy.

rclpy publishes serialized bytes as they are (``Publisher.publish(bytes)``) and rosbag2 stores them, so
the node and the bag writer serialize a chunk's messages in one vectorized step instead of building a
Python message object per sample. Our messages have a fixed layout once their strings (frame ids) are
fixed: a :class:`Layout` lays the fields out as the CDR rules do (every primitive aligned to its size,
counted from the end of the 4-byte encapsulation header; a string is a uint32 length including the
terminating NUL, then its bytes) and gives a numpy structured dtype with those offsets. The tests check
the bytes against ``rclpy.serialization.serialize_message`` and rosbags' serializer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

ENCAPSULATION_LE = b"\x00\x01\x00\x00"  # CDR, little endian, no options
_HEADER_SIZE = len(ENCAPSULATION_LE)


@dataclass
class Layout:
    """Fields in order; ``offset`` counts from the end of the encapsulation header (CDR alignment origin)."""

    names: list[str] = field(default_factory=list)
    formats: list[object] = field(default_factory=list)
    offsets: list[int] = field(default_factory=list)
    constants: list[tuple[int, bytes]] = field(default_factory=list)
    offset: int = 0

    def _align(self, size: int) -> None:
        self.offset = (self.offset + size - 1) // size * size

    def field(self, name: str, dtype: str, count: int = 1) -> Layout:
        """A primitive (``count > 1``: a fixed array of them)."""
        item = np.dtype(dtype)
        self._align(item.itemsize)
        self.names.append(name)
        self.formats.append((item, (count,)) if count > 1 else item)
        self.offsets.append(_HEADER_SIZE + self.offset)
        self.offset += item.itemsize * count
        return self

    def string(self, text: str) -> Layout:
        """A constant string: its length (with the NUL) and bytes, written once into the template."""
        data = text.encode("utf-8") + b"\x00"
        self._align(4)
        self.constants.append((_HEADER_SIZE + self.offset, len(data).to_bytes(4, "little") + data))
        self.offset += 4 + len(data)
        return self

    def stamp(self, prefix: str = "") -> Layout:
        """``builtin_interfaces/Time``: int32 sec, uint32 nanosec (fields ``{prefix}sec``, ``{prefix}nanosec``)."""
        return self.field(f"{prefix}sec", "<i4").field(f"{prefix}nanosec", "<u4")

    def count(self, value: int) -> Layout:
        """A sequence's element count (uint32), constant."""
        self._align(4)
        self.constants.append((_HEADER_SIZE + self.offset, int(value).to_bytes(4, "little")))
        self.offset += 4
        return self

    @property
    def size(self) -> int:
        """Bytes of one message (encapsulation header included)."""
        return _HEADER_SIZE + self.offset

    def fields(self, names: list[str] | tuple[str, ...]) -> tuple[np.ndarray, np.dtype]:
        """The byte positions in a message of the named fields, in order, and the packed dtype that reads those
        bytes (gathered from many messages at once) as the fields."""
        positions, formats = [], []
        for name in names:
            index = self.names.index(name)
            item = np.dtype(self.formats[index])
            positions.append(np.arange(self.offsets[index], self.offsets[index] + item.itemsize))
            formats.append(self.formats[index])
        return np.concatenate(positions), np.dtype({"names": list(names), "formats": formats})

    def block(self, count: int) -> np.ndarray:
        """``count`` zeroed messages with the encapsulation header and the constant strings in place."""
        dtype = np.dtype({"names": self.names, "formats": self.formats, "offsets": self.offsets,
                          "itemsize": self.size})
        template = bytearray(dtype.itemsize)
        template[:_HEADER_SIZE] = ENCAPSULATION_LE
        for offset, data in self.constants:
            template[offset:offset + len(data)] = data
        # A writable view of repeated template bytes: the header, strings and (zero) padding lie outside the
        # named fields, so they must come from the buffer (numpy copies of structured arrays drop them).
        return np.frombuffer(bytearray(bytes(template) * count), dtype=dtype)


def raw_rows(block: np.ndarray) -> np.ndarray:
    """A filled block's bytes as a ``(count, message size)`` uint8 array (indexing it keeps every byte: the
    header, strings and padding too, which indexing the structured block would drop)."""
    return np.frombuffer(block.data, dtype=np.uint8).reshape(len(block), block.dtype.itemsize)


def split_raw(raw: np.ndarray) -> list[bytes]:
    """Each row of a :func:`raw_rows` array as its own ``bytes``."""
    data = raw.tobytes()
    size = raw.shape[1] if raw.ndim == 2 else 0
    return [data[start:start + size] for start in range(0, len(data), size)] if size else []


def split_rows(block: np.ndarray) -> list[bytes]:
    """Each message of a filled block as its own ``bytes``."""
    return split_raw(raw_rows(block))


def set_stamps(block: np.ndarray, stamps_ns: np.ndarray, prefix: str = "") -> None:
    """Fill ``{prefix}sec``/``{prefix}nanosec`` from integer nanosecond stamps."""
    seconds, nanoseconds = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
    block[f"{prefix}sec"] = seconds
    block[f"{prefix}nanosec"] = nanoseconds
