"""The files of one output folder, opened and closed together."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import Enum
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, TextIO

from inssim_ros.outputs.tables import BackgroundWriter, ParquetTable, TextBackend, TextTable, default_text_backend


class TableFormat(Enum):
    """How a table is stored."""

    CSV = "csv"
    PARQUET = "parquet"


TABLE_SUFFIXES = {TableFormat.CSV: ".csv", TableFormat.PARQUET: ".parquet"}


class OutputFiles:
    """Files in ``directory`` (text: UTF-8, ``\\n`` line ends), all completed and closed when the ``with`` block
    ends without an error (after an error they are only closed: the folder is thrown away). Tables are
    formatted and written by one background thread (:class:`~inssim_ros.outputs.tables.BackgroundWriter`).

    The folder is a scratch folder (:class:`inssim_ros.scratch.Scratch`): it becomes the output only once
    complete, so the files carry their final names.
    """

    def __init__(self, directory: str | Path, *, text_backend: TextBackend | None = None) -> None:
        self.directory = Path(directory)
        self.text_backend = default_text_backend() if text_backend is None else text_backend
        self._open: list[TextIO | BinaryIO] = []
        self._tables: list[TextTable | ParquetTable] = []
        self.names: list[str] = []
        self.writer = BackgroundWriter()

    def __enter__(self) -> OutputFiles:
        return self

    def _path(self, name: str) -> Path:
        self.names.append(name)
        return self.directory / name

    def open_text(self, name: str) -> TextIO:
        """A new text file ``directory/name``."""
        handle = self._path(name).open("x", encoding="utf-8", newline="\n")
        self._open.append(handle)
        return handle

    def text_table(self, name: str, columns: Sequence[str], *, separator: str = ",",
                   header: bool = True) -> TextTable:
        """A new text table ``directory/name`` (:class:`~inssim_ros.outputs.tables.TextTable`)."""
        handle = self._path(name).open("xb")
        self._open.append(handle)
        table = TextTable(handle, columns, separator=separator, header=header, backend=self.text_backend,
                          writer=self.writer)
        self._tables.append(table)
        return table

    def table(self, stem: str, columns: Sequence[str], table_format: TableFormat, *,
              integer_columns: Sequence[str] = (), metadata: Mapping[str, str] | None = None
              ) -> TextTable | ParquetTable:
        """A new table ``directory/stem.csv`` or ``stem.parquet`` (``metadata``: Parquet key-value metadata)."""
        name = stem + TABLE_SUFFIXES[table_format]
        if table_format is TableFormat.CSV:
            return self.text_table(name, columns)
        table = ParquetTable(self._path(name), columns, integer_columns=integer_columns, metadata=metadata,
                             writer=self.writer)
        self._tables.append(table)
        return table

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        failure: OSError | None = None
        completed = False
        try:
            if exc_type is None:
                for table in self._tables:
                    table.flush()  # queues what waits
                self.writer.drain()  # waits for every write: a full disk shows here
                completed = True
        except OSError as error:
            failure = error
        finally:  # whatever happened (an error, or a signal coming out of a write), every file is closed
            self.writer.close()
            for table in self._tables:
                if isinstance(table, ParquetTable) and not completed:
                    table.abandon()
            for handle in self._open:
                try:
                    handle.close()  # flushes: a full disk shows here
                except OSError as error:
                    failure = failure or error
        if failure is not None and exc_type is None:
            raise failure
