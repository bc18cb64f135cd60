"""Tables of numbers from a user's file: one reader and one set of checks for every program (numpy only).

Every reader of a user's file (the export's CSV and gins text, KF-GINS ``.nav``, IMU files; arrays decoded
from a bag through :func:`check_columns`) takes its numbers through here, so that each refuses the same things
with the same words, and a new reader gets them by declaring its :class:`TableLayout`:

- **bounded**: a regular file is at most :data:`Bound.TABLE_FILE`'s size; anything else (a pipe, a device such
  as ``/dev/zero``) is read into memory up to :data:`PIPE_READ_BYTES`, and a NUL byte in the first block
  (binary data) ends the reading at once;
- **text**: UTF-8; each data line has the layout's width (a header, when the layout has one, names the columns);
- **numbers**: every field parses as a number; every declared column is finite (NaN only where the column
  means "no value" by it, :attr:`Column.may_be_absent`) and within its :class:`Column` range;
- **time**: the layout's time column increases strictly (rows in time order, no repeated stamp);
- **enough rows**: at least :attr:`TableLayout.min_rows`.

A problem raises :class:`TableError`, ``"<file>: line <n>: <column> = <value>: expected ..."``, with the
line as an editor numbers it (header and comment lines counted). Callers turn it into their own error class
with ``str(error)`` and add nothing: the message is complete.
"""

from __future__ import annotations

import io
import math
import os
import stat
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np

from inssim_ros.core.scenario.fields import os_error_text
from inssim_ros.core.scenario.limits import Bound, violation

PIPE_READ_BYTES = 256 * 2**20  # what is read of a file that is not a regular file (a pipe, a device)
_BLOCK_BYTES = 1 << 20
PROGRESS_ROWS = 1 << 17  # rows per block when the caller follows the reading (read_table's progress)
NUL = b"\0"  # in no text table: binary data
# A faster parser of a comma-separated file (path, width, header lines) -> (rows, width) doubles, or None when it
# does not take the file as such (numpy's reader then names what is wrong).
FastCsvParser = Callable[[Path, int, int], "np.ndarray | None"]


class TableError(ValueError):
    """A table that is not what its reader expects: names the file, the line (if any) and the column."""

    def __init__(self, source: str, where: str, message: str) -> None:
        super().__init__(f"{source}: {where}: {message}" if where else f"{source}: {message}")
        self.source, self.where, self.message = source, where, message


@dataclass(frozen=True)
class Column:
    """A column a reader knows: its name (with its unit), the accepted interval, and whether NaN means "no value"
    in it (else every value must be finite)."""

    name: str
    low: float = -math.inf
    high: float = math.inf
    may_be_absent: bool = False

    def describe(self) -> str:
        """What the column accepts, as a message says it."""
        if self.low == -math.inf and self.high == math.inf:
            return "a finite number"
        if self.high == math.inf:
            return f"a number of at least {self.low:g}"
        if self.low == -math.inf:
            return f"a number of at most {self.high:g}"
        return f"a number within [{self.low:g}, {self.high:g}]"


class Header(Enum):
    """How a table names its columns."""

    NONE = "none"  # no header line: the columns are the layout's, in its order
    EXACT = "exact"  # a header line naming exactly the layout's columns, in its order
    NAMED = "named"  # a header line naming the columns in any order: the required ones present, others read too


@dataclass(frozen=True)
class TableLayout:
    """What a reader expects of a table: its columns, how they are separated and named, its time column."""

    columns: tuple[Column, ...]
    delimiter: str | None = ","  # None: runs of whitespace
    header: Header = Header.EXACT
    required: tuple[str, ...] | None = None  # with Header.NAMED: the columns that must be there (None: all)
    comments: tuple[str, ...] = ()  # line prefixes of comment lines
    time_column: str | None = "t_s"  # must increase strictly (None: no order)
    min_rows: int = 1
    what: str = "table"  # what the file is, for messages ("IMU file", "estimate")
    # With Header.NAMED: False reads only the declared columns; the others may hold anything (text), are NaN in the
    # table, and each line still has the header's width.
    read_others: bool = True

    def ignored(self, names: Sequence[str]) -> list[int]:
        """The indexes of the file's columns that are not read (:attr:`read_others`)."""
        if self.read_others:
            return []
        declared = {column.name for column in self.columns}
        return [index for index, name in enumerate(names) if name not in declared]

    def names(self, source: str, first_line: str) -> tuple[str, ...]:
        """The columns of the file, from its header line (or the layout's, without one)."""
        declared = tuple(column.name for column in self.columns)
        if self.header is Header.NONE:
            return declared
        separator = self.delimiter if self.delimiter is not None else None
        header = tuple(name.strip() for name in first_line.strip().split(separator))
        if self.header is Header.EXACT:
            if header != declared:
                raise TableError(source, "line 1", f"expected the header {(self.delimiter or ' ').join(declared)}")
            return header
        repeated = sorted({name for name in header if header.count(name) > 1})
        if repeated:
            raise TableError(source, "line 1", f"the column {repeated[0]} appears more than once")
        missing = [name for name in (self.required or declared) if name not in header]
        if missing:
            raise TableError(source, "line 1", f"the column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                             f"{'are' if len(missing) > 1 else 'is'} missing (needed: "
                             f"{', '.join(self.required or declared)})")
        return header


class _DataLines:
    """The data lines of a table and their line numbers, found only when a message needs them."""

    def __init__(self, read_text: Callable[[], str], *, skip: int, comments: tuple[str, ...]) -> None:
        self._read_text, self._skip, self._comments = read_text, skip, comments
        self._numbered: list[tuple[int, str]] | None = None

    def numbered(self) -> list[tuple[int, str]]:
        if self._numbered is None:
            lines = self._read_text().splitlines()
            self._numbered = [(i + 1, line) for i, line in enumerate(lines) if i >= self._skip and line.strip()
                              and not (self._comments and line.lstrip().startswith(self._comments))]
        return self._numbered

    def line_of(self, row: int) -> int:
        """The file line of data row ``row`` (0-based)."""
        return self.numbered()[row][0]


@dataclass
class NumberTable:
    """The numbers of a table, ``values`` ``(rows, len(names))``, and the file line of each row (``line_of``)."""

    source: str
    names: tuple[str, ...]
    values: np.ndarray
    line_of: Callable[[int], int] = field(repr=False)

    def __len__(self) -> int:
        return int(self.values.shape[0])

    def has(self, name: str) -> bool:
        """Whether the table has the column ``name``."""
        return name in self.names

    def column(self, name: str) -> np.ndarray:
        """One column's values ``(rows,)`` (a view)."""
        return self.values[:, self.names.index(name)]

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """Several columns ``(rows, len(names))`` (a copy)."""
        return self.values[:, [self.names.index(name) for name in names]]

    def error(self, row: int, message: str) -> TableError:
        """A TableError at data row ``row`` (0-based), for a reader's own checks beyond the layout's."""
        return TableError(self.source, f"line {self.line_of(row)}", message)

    def select(self, keep: np.ndarray) -> NumberTable:
        """The rows where ``keep`` (a boolean mask) holds; their line numbers stay those of the file."""
        rows = np.flatnonzero(keep)
        line_of = self.line_of
        return NumberTable(self.source, self.names, self.values[rows], lambda row: line_of(int(rows[row])))


def _bounded_source(path: Path, source: str) -> tuple[Path | io.StringIO, Callable[[], str]]:
    """What numpy reads (the path of a regular file, or the text of anything else, bounded) and how to get the
    text for line numbers."""
    try:
        status = os.stat(path)
        with path.open("rb") as handle:
            first = handle.read(_BLOCK_BYTES)
            if NUL in first:
                raise TableError(source, "", f"not a text file (a NUL byte at byte {first.index(NUL)}); "
                                 "expected lines of numbers")
            if stat.S_ISREG(status.st_mode):
                problem = violation(Bound.TABLE_FILE, status.st_size)
                if problem is not None:
                    raise TableError(source, "", f"its size, {problem}")
                return path, lambda: path.read_text(encoding="utf-8", errors="replace")
            blocks = [first]
            total = len(first)
            while total <= PIPE_READ_BYTES:
                block = handle.read(_BLOCK_BYTES)
                if not block:
                    break
                blocks.append(block)
                total += len(block)
            if total > PIPE_READ_BYTES:
                raise TableError(source, "", f"more than {PIPE_READ_BYTES // 2**20} MB from a file that is not a "
                                 "regular file (a pipe or a device); give a regular file")
        text = b"".join(blocks).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TableError(source, "", f"not a text file (UTF-8): {exc.reason} at byte {exc.start}") from None
    except OSError as exc:
        raise TableError(source, "", f"cannot read it: {os_error_text(exc)}") from None
    return io.StringIO(text), lambda: text


def _first_line(numpy_source: Path | io.StringIO, source: str) -> str:
    if isinstance(numpy_source, io.StringIO):
        line = numpy_source.readline()
        numpy_source.seek(0)
        return line
    try:
        with numpy_source.open("rb") as handle:
            return handle.readline(_BLOCK_BYTES).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TableError(source, "", f"not a text file (UTF-8): {exc.reason} at byte {exc.start}") from None
    except OSError as exc:
        raise TableError(source, "", f"cannot read it: {os_error_text(exc)}") from None


def _not_read(_: str) -> float:
    """What a column that is not read holds (:attr:`TableLayout.read_others`)."""
    return math.nan


def _load_in_blocks(path: Path, layout: TableLayout, skip: int, progress: Callable[[int], None],
                    converters: dict[int, Callable[[str], float]] | None) -> np.ndarray:
    """numpy's reader on a regular file, :data:`PROGRESS_ROWS` rows at a time, ``progress(bytes read)`` after
    each block."""
    parts = []
    with path.open(encoding="utf-8") as handle:
        for _ in range(skip):
            handle.readline()
        while (part := np.loadtxt(handle, delimiter=layout.delimiter, comments=list(layout.comments) or None,
                                  ndmin=2, dtype=np.float64, max_rows=PROGRESS_ROWS, converters=converters)).size:
            parts.append(part)
            progress(handle.buffer.tell())
    if len({part.shape[1] for part in parts}) > 1:
        raise ValueError("rows of different widths")
    return np.concatenate(parts) if parts else np.zeros((0, 0))


def _parse(numpy_source: Path | io.StringIO, source: str, layout: TableLayout, names: tuple[str, ...],
           lines: _DataLines, max_rows: int | None, progress: Callable[[int], None] | None = None,
           fast_csv: FastCsvParser | None = None) -> np.ndarray:
    """The numbers ``(rows, len(names))``: numpy's C reader (or ``fast_csv``), and on its failure a line-by-line
    scan naming the first line that is not that many numbers."""
    width = len(names)
    skip = 0 if layout.header is Header.NONE else 1
    ignored = layout.ignored(names)
    if (fast_csv is not None and isinstance(numpy_source, Path) and layout.delimiter == "," and not layout.comments
            and not ignored and max_rows is None and progress is None):
        values = fast_csv(numpy_source, width, skip)
        if values is not None:
            return values
    converters = dict.fromkeys(ignored, _not_read) or None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": said by the row count's check
            if progress is not None and max_rows is None and isinstance(numpy_source, Path):
                values = _load_in_blocks(numpy_source, layout, skip, progress, converters)
            else:
                values = np.loadtxt(numpy_source, delimiter=layout.delimiter, skiprows=skip,
                                    comments=list(layout.comments) or None, ndmin=2, dtype=np.float64,
                                    encoding="utf-8", max_rows=max_rows, converters=converters)
        if values.size == 0:
            return values.reshape(0, width)
        if values.shape[1] == width:
            return values
    except UnicodeDecodeError as exc:
        raise TableError(source, "", f"not a text file (UTF-8): {exc.reason} at byte {exc.start}") from None
    except (ValueError, IndexError):
        pass
    numbered = lines.numbered()
    for number, line in numbered if max_rows is None else numbered[:max_rows]:
        fields = line.split(layout.delimiter)
        if len(fields) != width:
            raise TableError(source, f"line {number}", f"expected {width} numbers separated by "
                             f"{'whitespace' if layout.delimiter is None else repr(layout.delimiter)}, "
                             f"got {len(fields)}")
        for index, text in enumerate(fields):
            if index in ignored:
                continue
            try:
                float(text)
            except ValueError:
                raise TableError(source, f"line {number}", f"{names[index]}: not a number: {text.strip()!r}") from None
    raise TableError(source, "", "cannot read it as lines of numbers")


def check_columns(source: str, names: Sequence[str], values: np.ndarray, layout: TableLayout, *,
                  line_of: Callable[[int], int] | None = None, row_word: str = "line") -> None:
    """The layout's checks on numbers already in memory ``(rows, len(names))`` (a table read here, or arrays
    decoded from a bag: ``row_word`` then says what a row is, e.g. "message", and ``line_of`` its number)."""
    number_of = line_of or (lambda row: row + 1)
    if values.shape[0] < layout.min_rows:
        raise TableError(source, "", f"expected at least {layout.min_rows} row{'s' if layout.min_rows > 1 else ''} "
                         f"of numbers in the {layout.what}, got {values.shape[0]}")
    for column in layout.columns:
        if column.name not in names:
            continue
        data = values[:, list(names).index(column.name)]
        inside = (data >= column.low) & (data <= column.high)
        bad = ~(inside | (np.isnan(data) & column.may_be_absent)) | np.isinf(data)
        if np.any(bad):
            row = int(np.flatnonzero(bad)[0])
            raise TableError(source, f"{row_word} {number_of(row)}",
                             f"{column.name} = {float(data[row])!r}: expected {column.describe()}")
    if layout.time_column is not None and layout.time_column in names:
        time = values[:, list(names).index(layout.time_column)]
        step = np.diff(time)
        if np.any(~(step > 0.0)):
            row = int(np.flatnonzero(~(step > 0.0))[0]) + 1
            how = "repeats" if step[row - 1] == 0.0 else "comes before"
            raise TableError(source, f"{row_word} {number_of(row)}",
                             f"{layout.time_column} = {float(time[row])!r} {how} the previous row's "
                             f"{float(time[row - 1])!r}: expected the rows in time order, each time once")


def read_table(path: str | Path, layout: TableLayout, *, max_rows: int | None = None,
               progress: Callable[[int], None] | None = None, fast_csv: FastCsvParser | None = None) -> NumberTable:
    """Read a user's table and check it against ``layout`` (module docstring); TableError names what is wrong.
    ``max_rows``: only the first rows (their checks too); ``progress(bytes read)``: called as a regular file is
    read, every :data:`PROGRESS_ROWS` rows (for a progress line); ``fast_csv``: a faster parser of a regular
    comma-separated file (:func:`inssim_ros.outputs.tables.parse_csv_with_polars`; the same doubles and the same
    checks, and a file it does not take, None, is read by numpy, which names the problem)."""
    source = str(path)
    numpy_source, read_text = _bounded_source(Path(path), source)
    first_line = "" if layout.header is Header.NONE else _first_line(numpy_source, source)
    if layout.header is not Header.NONE and not first_line.strip():
        raise TableError(source, "line 1", "expected a header line naming the columns "
                         f"({(layout.delimiter or ' ').join(c.name for c in layout.columns)})")
    names = layout.names(source, first_line)
    lines = _DataLines(read_text, skip=0 if layout.header is Header.NONE else 1, comments=layout.comments)
    values = _parse(numpy_source, source, layout, names, lines, max_rows, progress, fast_csv)
    check_columns(source, names, values, layout, line_of=lines.line_of)
    return NumberTable(source, names, values, lines.line_of)
