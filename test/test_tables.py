"""Text and Parquet tables keep every double exactly; text uses the shortest round-trip decimal."""

from __future__ import annotations

import io

import numpy as np
import pytest

from inssim_ros.outputs.tables import (
    BackgroundWriter,
    ParquetTable,
    TextBackend,
    TextTable,
    default_text_backend,
    format_text,
    text_backend_note,
)

SPECIAL = np.array([0.0, -0.0, 1.0, -1.0, 0.1, 0.2 + 0.1, 1e-5, 1e-7, 1e15, 1e16, 2.0**53, 2.0**53 + 2.0,
                    123456789012345678.0, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, np.pi, np.nan])


def awkward_doubles(count: int, seed: int) -> np.ndarray:
    """Doubles over the whole exponent range, with the special values first."""
    rng = np.random.default_rng(seed)
    values = rng.standard_normal(count) * 10.0 ** rng.integers(-320, 300, count)
    values[:len(SPECIAL)] = SPECIAL
    return values


def significant_digits(text: str) -> int:
    """Significant digits of a decimal (``-1.25e-07`` has 3)."""
    mantissa = text.lstrip("-").lower().split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return max(len(mantissa), 1)


def read_text(data: bytes, columns: int, separator: str = ",") -> list[list[str]]:
    """The fields of each line."""
    rows = [line.split(separator) for line in data.decode("ascii").splitlines()]
    assert all(len(row) == columns for row in rows)
    return rows


@pytest.mark.parametrize("backend", list(TextBackend))
def test_text_reads_back_to_the_same_doubles_with_the_fewest_digits(backend):
    """Every double (subnormals, the largest, 2^53 + 2, 0.1 + 0.2) reads back bit for bit, negative zero as zero;
    no value has more significant digits than Python's repr (the shortest round-trip form)."""
    values = awkward_doubles(20_000, seed=1)
    fields = [row[0] for row in read_text(format_text([values], backend=backend), 1)]
    back = np.array([float(field) for field in fields])
    expected = np.where(values == 0.0, 0.0, values)  # -0.0 is written as 0.0
    finite = np.isfinite(values)
    assert np.array_equal(back[finite].view(np.int64), expected[finite].view(np.int64))
    assert np.all(np.isnan(back[~finite]))
    digits = [significant_digits(field) <= significant_digits(repr(float(value)))
              for field, value in zip(fields, values, strict=True) if np.isfinite(value)]
    assert all(digits)


def test_both_backends_write_the_same_numbers_and_integers_as_integers():
    """polars and the Python fallback give the same values column by column; int64 columns are plain integers."""
    values = awkward_doubles(3_000, seed=2)
    status = np.resize(np.array([1, -1, 4, 0]), len(values))
    tables = {backend: read_text(format_text([values, status], separator=" ", backend=backend), 2, " ")
              for backend in TextBackend}
    for rows in tables.values():
        assert [int(row[1]) for row in rows] == status.tolist()
        assert all(row[1].lstrip("-").isdigit() for row in rows)
    polars_values = np.array([float(row[0]) for row in tables[TextBackend.POLARS]])
    python_values = np.array([float(row[0]) for row in tables[TextBackend.PYTHON]])
    assert np.array_equal(polars_values, python_values, equal_nan=True)


def test_batched_and_background_writes_equal_one_write():
    """Rows added in many small blocks, through the background writer, give the bytes of one formatting call."""
    rng = np.random.default_rng(3)
    time_s = np.arange(1, 10_001) / 200.0
    values = rng.standard_normal((10_000, 3))
    expected = b"t_s,a,b,c\n" + format_text([time_s, values[:, 0], values[:, 1], values[:, 2]])
    buffer = io.BytesIO()
    with BackgroundWriter(depth=2) as writer:
        table = TextTable(buffer, ("t_s", "a", "b", "c"), batch_rows=1_000, writer=writer)
        for start in range(0, 10_000, 333):
            table.add(time_s[start:start + 333], values[start:start + 333])
        table.flush()
    assert buffer.getvalue() == expected and table.rows == 10_000


def test_a_failing_write_is_raised_in_the_caller():
    """An error in the background thread (here a closed file) comes out of the next write or the drain."""
    handle = io.BytesIO()
    handle.close()
    table = TextTable(io.BytesIO(), ("a",), batch_rows=1)
    table.handle = handle
    with pytest.raises((OSError, ValueError), match="closed"), BackgroundWriter() as writer:
        table.writer = writer
        table.add(np.ones(1))
        writer.drain()


def test_parquet_keeps_every_bit_the_integers_and_the_metadata(tmp_path):
    """Parquet holds the doubles bit for bit (negative zero and NaN too), int64 columns as int64, and the key-value
    metadata; pyarrow and polars read it."""
    import polars as pl
    import pyarrow.parquet as pq

    values = awkward_doubles(5_000, seed=4)
    status = np.resize(np.array([1, -1]), len(values))
    path = tmp_path / "t.parquet"
    table = ParquetTable(path, ("x_m", "status"), integer_columns=("status",), metadata={"inssim_ros.run": "seed: 1"},
                         batch_rows=700)
    for start in range(0, len(values), 999):
        table.add(values[start:start + 999], status[start:start + 999])
    table.flush()
    read = pq.read_table(path)
    assert read.schema.metadata[b"inssim_ros.run"] == b"seed: 1"
    assert str(read.schema.field("status").type) == "int64"
    assert np.array_equal(read["x_m"].to_numpy().view(np.int64), values.view(np.int64))
    frame = pl.read_parquet(path)
    assert np.array_equal(frame["x_m"].to_numpy().view(np.int64), values.view(np.int64))
    assert frame["status"].to_list() == status.tolist()
    assert pq.ParquetFile(path).metadata.num_row_groups == -(-len(values) // 999)  # each add of 999 rows fills a batch


def test_the_backend_is_polars_when_installed_and_the_fallback_says_so():
    """With polars installed (the development environment) it formats; the Python fallback comes with a note."""
    assert default_text_backend() is TextBackend.POLARS and text_backend_note(TextBackend.POLARS) is None
    assert "pip install polars" in text_backend_note(TextBackend.PYTHON)


def test_polars_keyboard_interrupt_is_the_programs_interruption():
    """polars ends a query with KeyboardInterrupt when SIGINT arrives (its handler chains to ours): inside a write
    that becomes Interrupted(SIGINT), which the programs handle as any signal while working."""
    import signal

    from inssim_ros.outputs.tables import polars_interrupts
    from inssim_ros.process import Interrupted

    with pytest.raises(Interrupted) as caught, polars_interrupts():
        raise KeyboardInterrupt
    assert caught.value.signum == signal.SIGINT
