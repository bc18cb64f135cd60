"""Tables of numbers into files, column by column and batch by batch: text (CSV or space separated) and Parquet.

Every value is kept exactly. In text, a double is written as the shortest decimal that reads back to the
same double (``0.1``, ``1e-7``, ``NaN`` for a missing value; a negative zero as ``0.0``) and an
integer column as an integer. The text is made by polars' CSV writer (ryu's shortest round-trip digits,
compiled and multithreaded); without polars (an apt-installed ROS with no pip packages) by Python's
``repr`` with the same digits, about 20x slower, and the programs say so (:func:`text_backend_note`).
Parquet is written by pyarrow's ``ParquetWriter``: one row group per batch, zstd, the column names of the
CSV files, every double bit for bit (negative zeros too), and key-value metadata given by the caller (the run
description).

Rows are gathered into batches of :data:`BATCH_ROWS` before they are formatted, so a long run is written
with memory that does not grow (one batch per table) and the formatter's per-call cost is paid rarely.
With a :class:`BackgroundWriter` the batches are formatted and written in its thread, in order, while the
caller computes the next rows (polars and pyarrow release the GIL); at most :data:`QUEUE_DEPTH` wait.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import signal
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from enum import Enum
from pathlib import Path
from typing import BinaryIO

import numpy as np

from inssim_ros.process import Interrupted

BATCH_ROWS = 1 << 16  # rows per formatting call and per Parquet row group
QUEUE_DEPTH = 8  # batches waiting for the background writer before the caller waits
PARQUET_COMPRESSION = "zstd"


class BackgroundWriter:
    """One thread that runs writes in the order they were given; an error in one is raised by the next
    :meth:`submit` or by :meth:`drain`. A context manager: leaving it waits for every write."""

    def __init__(self, *, depth: int = QUEUE_DEPTH) -> None:
        self.depth = depth
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="inssim-writer")
        self._waiting: deque[Future] = deque()

    def submit(self, write: Callable[..., None], *args: object) -> None:
        """Queue ``write(*args)`` (waiting first while :attr:`depth` writes are queued)."""
        while len(self._waiting) >= self.depth:
            self._waiting.popleft().result()
        self._waiting.append(self._executor.submit(write, *args))

    def drain(self) -> None:
        """Wait for every queued write (raising the first error)."""
        while self._waiting:
            self._waiting.popleft().result()

    def __enter__(self) -> BackgroundWriter:
        return self

    def close(self) -> None:
        """Drop the writes that wait, wait for the one running, end the thread."""
        self._executor.shutdown(wait=True, cancel_futures=True)

    def __exit__(self, *exc_info: object) -> None:
        try:
            if exc_info[0] is None:
                self.drain()
        finally:
            self.close()


def _run(writer: BackgroundWriter | None, write: Callable[..., None], *args: object) -> None:
    if writer is None:
        write(*args)
    else:
        writer.submit(write, *args)


class TextBackend(Enum):
    """What formats text tables."""

    POLARS = "polars"
    PYTHON = "python"


@contextlib.contextmanager
def polars_interrupts() -> Iterator[None]:
    """Turn polars' KeyboardInterrupt into :class:`~inssim_ros.process.Interrupted` (SIGINT).

    On import polars chains its own SIGINT handler to ours, and a query running when SIGINT arrives ends with
    KeyboardInterrupt (in whichever thread runs it). Our handler has recorded the signal too, so the program
    stops as for any signal while it works (:mod:`inssim_ros.process`) instead of dying of the exception.
    """
    try:
        yield
    except KeyboardInterrupt:
        raise Interrupted(signal.SIGINT) from None


def default_text_backend() -> TextBackend:
    """polars when it is installed, else Python."""
    return TextBackend.POLARS if importlib.util.find_spec("polars") is not None else TextBackend.PYTHON


def text_backend_note(backend: TextBackend) -> str | None:
    """What to tell a user whose text tables are formatted by Python (None with polars)."""
    if backend is TextBackend.POLARS:
        return None
    return ("polars is not installed: text files are written by Python's formatter (same values, about 20x "
            "slower); pip install polars to write them at library speed")


def parquet_missing() -> str | None:
    """Why Parquet cannot be written here (None when pyarrow is installed)."""
    if importlib.util.find_spec("pyarrow") is not None:
        return None
    return "--format parquet needs pyarrow, which is not installed (pip install pyarrow)"


def _split(columns: Sequence[np.ndarray]) -> list[np.ndarray]:
    """1-D columns from 1-D and 2-D (one column per row element) arrays: doubles, or integers as int64."""
    out = []
    for array in columns:
        array = np.asarray(array)
        parts = [array] if array.ndim == 1 else [array[:, j] for j in range(array.shape[1])]
        for part in parts:
            out.append(part.astype(np.float64 if part.dtype.kind == "f" else np.int64, copy=False))
    return out


class _Batches:
    """Columns gathered until :data:`BATCH_ROWS` rows are waiting."""

    def __init__(self, names: Sequence[str], batch_rows: int) -> None:
        self.names = tuple(names)
        self.batch_rows = batch_rows
        self._pending: list[list[np.ndarray]] = []
        self._rows = 0
        self.rows_written = 0

    def add(self, columns: Sequence[np.ndarray]) -> list[np.ndarray] | None:
        """Queue one block of rows; returns a full batch when one is ready."""
        split = _split(columns)
        if len(split) != len(self.names):
            raise ValueError(f"a table of {len(self.names)} columns was given {len(split)}")
        rows = len(split[0])
        if rows == 0:
            return None
        self._pending.append(split)
        self._rows += rows
        return self.take() if self._rows >= self.batch_rows else None

    def take(self) -> list[np.ndarray] | None:
        """Everything waiting, as one batch (None if nothing is)."""
        if not self._pending:
            return None
        blocks, self._pending = self._pending, []
        # Owned copies: the batch may be formatted in another thread after the caller reuses its arrays.
        batch = [np.concatenate(parts) for parts in zip(*blocks, strict=True)]
        self.rows_written += self._rows
        self._rows = 0
        return batch


def write_text(handle: BinaryIO, columns: Sequence[np.ndarray], separator: str = ",",
               backend: TextBackend = TextBackend.POLARS) -> None:
    """Rows of 1-D columns (doubles and integers) as text lines into ``handle``, see the module docstring."""
    columns = [column + 0.0 if column.dtype.kind == "f" else column for column in columns]  # -0.0 as 0.0
    if backend is TextBackend.POLARS:
        import polars as pl

        frame = pl.DataFrame({f"c{index}": column for index, column in enumerate(columns)})
        with polars_interrupts():
            frame.write_csv(handle, include_header=False, separator=separator)
        return
    fields = separator.join("%d" if column.dtype.kind in "iu" else "%r" for column in columns) + "\n"
    rows = zip(*(column.tolist() for column in columns), strict=True)
    handle.write("".join(map(fields.__mod__, rows)).encode("ascii"))


def format_text(columns: Sequence[np.ndarray], *, separator: str = ",",
                backend: TextBackend = TextBackend.POLARS) -> bytes:
    """:func:`write_text` into bytes."""
    buffer = io.BytesIO()
    write_text(buffer, columns, separator=separator, backend=backend)
    return buffer.getvalue()


class _BatchedTable:
    """Rows gathered into batches (:class:`_Batches`); each full batch goes to :meth:`_write`."""

    def __init__(self, names: Sequence[str], batch_rows: int, writer: BackgroundWriter | None) -> None:
        self._batches = _Batches(names, batch_rows)
        self.writer = writer

    @property
    def rows(self) -> int:
        """Rows written so far (including the ones waiting in the batch)."""
        return self._batches.rows_written + self._batches._rows

    def add(self, *columns: np.ndarray) -> None:
        """Append rows: 1-D arrays are one column, 2-D arrays one column per row element, in header order."""
        batch = self._batches.add(columns)
        if batch is not None:
            self._write(batch)

    def flush(self) -> None:
        """Write what is waiting."""
        batch = self._batches.take()
        if batch is not None:
            self._write(batch)

    def _write(self, batch: list[np.ndarray]) -> None:
        raise NotImplementedError


class TextTable(_BatchedTable):
    """A text table in ``handle`` (binary, opened by the caller): the header line, then rows in batches."""

    def __init__(self, handle: BinaryIO, names: Sequence[str], *, separator: str = ",", header: bool = True,
                 backend: TextBackend = TextBackend.POLARS, batch_rows: int = BATCH_ROWS,
                 writer: BackgroundWriter | None = None) -> None:
        super().__init__(names, batch_rows, writer)
        self.handle, self.separator, self.backend = handle, separator, backend
        if header:
            handle.write((separator.join(names) + "\n").encode("utf-8"))

    def _write(self, batch: list[np.ndarray]) -> None:
        _run(self.writer, write_text, self.handle, batch, self.separator, self.backend)


class ParquetTable(_BatchedTable):
    """A Parquet file ``path`` with the given column names, ``metadata`` in its key-value metadata."""

    def __init__(self, path: Path, names: Sequence[str], *, integer_columns: Sequence[str] = (),
                 metadata: Mapping[str, str] | None = None, batch_rows: int = BATCH_ROWS,
                 writer: BackgroundWriter | None = None) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        super().__init__(names, batch_rows, writer)
        self._pa = pa
        fields = [pa.field(name, pa.int64() if name in integer_columns else pa.float64(), nullable=False)
                  for name in names]
        self.schema = pa.schema(fields, metadata={key.encode(): value.encode() for key, value in
                                                  (metadata or {}).items()})
        # No dictionaries for the doubles: they almost never repeat, and trying costs 3x the write time.
        self._writer = pq.ParquetWriter(path, self.schema, compression=PARQUET_COMPRESSION,
                                        use_dictionary=list(integer_columns))

    def _write(self, batch: list[np.ndarray]) -> None:
        table = self._pa.Table.from_arrays(batch, schema=self.schema)
        _run(self.writer, self._writer.write_table, table, len(batch[0]))

    def flush(self) -> None:
        """Write what is waiting, then the file's footer (the file is complete)."""
        super().flush()
        _run(self.writer, self._writer.close)

    def abandon(self) -> None:
        """Close the file without writing what waits (it is being thrown away)."""
        self._writer.close()


def parse_csv_with_polars(path: Path, width: int, skip: int) -> np.ndarray | None:
    """``(rows, width)`` doubles of a comma-separated file after ``skip`` header lines, parsed by polars (correctly
    rounded: numpy's doubles), or None: polars is not installed, or the file is not ``width`` numbers a row (the
    shared reader, :func:`inssim_ros.core.number_table.read_table`'s ``fast_csv``, then reads it with numpy, which
    names what is wrong). Polars turns SIGINT into KeyboardInterrupt: a program wraps the call in
    :func:`polars_interrupts`."""
    if importlib.util.find_spec("polars") is None:
        return None
    import polars as pl

    try:
        frame = pl.read_csv(path, has_header=False, skip_rows=skip, schema={f"c{i}": pl.Float64 for i in range(width)})
    except Exception:  # any table polars does not take as such (KeyboardInterrupt passes: the caller's to handle)
        return None
    if frame.height == 0 or any(frame.null_count().row(0)):
        return None
    return frame.to_numpy()
