"""The one reader of users' tables (inssim_ros.core.number_table): each check names the file, the line as an
editor numbers it, the column and what was expected."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import endless_fifo

from inssim_ros.core.number_table import (
    Column,
    Header,
    TableError,
    TableLayout,
    check_columns,
    read_table,
)
from inssim_ros.outputs.tables import parse_csv_with_polars

IMU = TableLayout(columns=(Column("t_s", 0.0), Column("gyro_x_rad"), Column("accel_x_mps2")), what="IMU file")
GNSS = TableLayout(columns=(Column("t_s"), Column("lat_deg", -90.0, 90.0, may_be_absent=True)),
                   header=Header.NAMED, required=("t_s",))
NAV = TableLayout(columns=(Column("sow", 0.0, 604800.0), Column("h_m")), delimiter=None, header=Header.NONE,
                  comments=("#", "%"), time_column="sow")


def refusal(tmp_path, text: str | bytes, layout: TableLayout) -> str:
    """The message (after the file name) read_table refuses ``text`` with."""
    path = tmp_path / "table.txt"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(TableError) as caught:
        read_table(path, layout)
    assert str(caught.value).startswith(f"{path}: ")
    return str(caught.value)[len(str(path)) + 2:]


def test_a_good_table_is_read_with_its_names_and_line_numbers(tmp_path):
    """A good table: the columns by name, the file line of each row (the header is line 1)."""
    path = tmp_path / "imu.csv"
    path.write_text("t_s,gyro_x_rad,accel_x_mps2\n0.01,1e-3,9.8\n0.02,-2e-3,9.7\n")
    table = read_table(path, IMU)
    np.testing.assert_array_equal(table.column("gyro_x_rad"), [1e-3, -2e-3])
    assert table.line_of(1) == 3 and len(table) == 2


@pytest.mark.parametrize(("text", "message"), [
    ("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,1\n", "line 3: expected 3 numbers separated by ',', got 2"),
    ("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,x,2\n", "line 3: gyro_x_rad: not a number: 'x'"),
    ("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,nan,2\n", "line 3: gyro_x_rad = nan: expected a finite number"),
    ("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,1,inf\n", "line 3: accel_x_mps2 = inf: expected a finite number"),
    ("t_s,gyro_x_rad,accel_x_mps2\n-0.01,1,2\n", "line 2: t_s = -0.01: expected a number of at least 0"),
    ("t_s,gyro_x_rad,accel_x_mps2\n0.02,1,2\n0.01,1,2\n", "line 3: t_s = 0.01 comes before the previous row's 0.02"),
    ("t_s,gyro_x_rad,accel_x_mps2\n0.02,1,2\n0.02,1,2\n", "line 3: t_s = 0.02 repeats the previous row's 0.02"),
    ("t_s,gyro_x_rad,accel_x_mps2\n", "expected at least 1 row of numbers in the IMU file, got 0"),
    ("", "line 1: expected a header line naming the columns (t_s,gyro_x_rad,accel_x_mps2)"),
    ("t_s,gyro_x_rad\n0.01,1\n", "line 1: expected the header t_s,gyro_x_rad,accel_x_mps2"),
    (b"t_s,gyro_x_rad,accel_x_mps2\n0.01,1,\xff\n", "not a text file (UTF-8): invalid start byte"),
    (b"\0\0\0\0", "not a text file (a NUL byte at byte 0)"),
])
def test_each_check_names_the_line_column_and_expectation(tmp_path, text, message):
    """Width, numbers, finite, range, order, rows, header, text: each refused with its line and column."""
    assert message in refusal(tmp_path, text, IMU)


def test_named_columns_in_any_order_and_nan_where_a_column_may_be_absent(tmp_path):
    """Header.NAMED: any order, extra columns read; NaN only where a column may be absent, in range otherwise."""
    path = tmp_path / "gnss.csv"
    path.write_text("lat_deg,extra,t_s\nnan,1,0.1\n30.5,2,0.2\n")
    table = read_table(path, GNSS)
    assert table.names == ("lat_deg", "extra", "t_s") and math.isnan(table.column("lat_deg")[0])
    assert "line 3: lat_deg = 200.0: expected a number within [-90, 90]" in refusal(
        tmp_path, "lat_deg,t_s\nnan,0.1\n200,0.2\n", GNSS)
    assert "line 1: the column t_s is missing (needed: t_s)" in refusal(tmp_path, "lat_deg\n1\n", GNSS)
    assert "line 1: the column t_s appears more than once" in refusal(tmp_path, "t_s,t_s\n1,2\n", GNSS)


def test_comment_lines_count_in_the_line_numbers_and_whitespace_separates(tmp_path):
    """Comment and blank lines are skipped but counted: the line named is the one an editor shows."""
    text = "# a comment\n100.0   5.0\n% another\n\n100.0 6.0\n"
    assert "line 5: sow = 100.0 repeats the previous row's 100.0" in refusal(tmp_path, text, NAV)


def test_selected_rows_keep_their_file_lines(tmp_path):
    """Rows selected from a table (fixes among epochs) keep the line numbers of the file."""
    path = tmp_path / "gnss.csv"
    path.write_text("t_s,lat_deg\n0.1,nan\n0.2,30\n0.3,nan\n0.4,31\n")
    table = read_table(path, GNSS)
    fixed = table.select(np.isfinite(table.column("lat_deg")))
    assert [fixed.line_of(row) for row in range(len(fixed))] == [3, 5]
    assert str(fixed.error(1, "too far")) == f"{path}: line 5: too far"


def test_a_device_is_read_with_a_bound(tmp_path):
    """/dev/zero ends at its first block (a NUL byte); an endless pipe of text at PIPE_READ_BYTES."""
    with pytest.raises(TableError, match="a NUL byte at byte 0"):
        read_table("/dev/zero", IMU)
    endless = "more than 256 MB from a file that is not a regular file"
    with endless_fifo(tmp_path / "pipe", b"0.01,1,2\n" * 100_000) as writer, pytest.raises(TableError, match=endless):
        read_table(tmp_path / "pipe", TableLayout(columns=IMU.columns, header=Header.NONE))
    assert not writer.is_alive()

def test_arrays_from_a_bag_are_checked_by_message():
    """Numbers decoded from a bag get the same checks, a row named as a message."""
    values = np.array([[1.0, 30.0], [2.0, 95.0]])
    with pytest.raises(TableError, match=r"bag: message 2: lat_deg = 95.0: expected a number within \[-90, 90\]"):
        check_columns("bag", ("t_s", "lat_deg"), values, GNSS, row_word="message")


def test_progress_follows_a_regular_file_block_by_block(tmp_path, monkeypatch):
    """With ``progress``, a regular file is read in blocks of PROGRESS_ROWS rows, each reported by the bytes read so
    far (increasing, the last the file's size), and the numbers and checks are the same as in one read."""
    import inssim_ros.core.number_table as number_table

    monkeypatch.setattr(number_table, "PROGRESS_ROWS", 1000)
    path = tmp_path / "imu.csv"
    rows = np.column_stack([np.arange(1, 3501) * 0.01, np.arange(3500), np.ones(3500)])
    path.write_text("t_s,gyro_x_rad,accel_x_mps2\n" + "".join(f"{t!r},{g!r},{a!r}\n" for t, g, a in rows.tolist()))
    seen: list[int] = []
    table = read_table(path, IMU, progress=seen.append)
    np.testing.assert_array_equal(table.values, read_table(path, IMU).values)
    assert len(seen) == 4 and seen == sorted(seen) and seen[-1] == path.stat().st_size
    path.write_text(path.read_text().replace("\n20.0,", "\n19.0,", 1))
    with pytest.raises(TableError, match=r"line 2001: t_s = 19\.0 comes before the previous row's 19\.99"):
        read_table(path, IMU, progress=seen.append)


def test_columns_not_declared_may_hold_text_when_not_read(tmp_path):
    """read_others=False: a column the layout does not declare holds anything and is NaN in the table (its numbers
    not checked), while each line keeps the header's width and the declared columns are checked as always."""
    layout = TableLayout(columns=(Column("t_s"), Column("lat_deg", -90.0, 90.0)), header=Header.NAMED,
                         read_others=False)
    path = tmp_path / "trajectory.csv"
    path.write_text("note,t_s,lat_deg\nstart,0.1,30\n2,0.2,31\n")
    table = read_table(path, layout)
    assert table.names == ("note", "t_s", "lat_deg") and np.isnan(table.column("note")).all()
    np.testing.assert_array_equal(table.column("lat_deg"), [30.0, 31.0])
    assert "line 3: expected 3 numbers separated by ',', got 4" in refusal(
        tmp_path, "note,t_s,lat_deg\nstart,0.1,30\n2,0.2,31,4\n", layout)
    assert "line 3: lat_deg: not a number: 'north'" in refusal(tmp_path, "note,t_s,lat_deg\na,0.1,30\nb,0.2,north\n",
                                                               layout)
    assert "line 2: lat_deg = 95.0: expected a number within [-90, 90]" in refusal(
        tmp_path, "note,t_s,lat_deg\nx,0.1,95\n", layout)


def test_polars_reads_the_same_doubles_and_leaves_what_it_does_not_take_to_numpy(tmp_path):
    """fast_csv=parse_csv_with_polars: the same values as numpy's reader on a clean file (shortest round-trip
    text, NaN where allowed); a file polars does not take as such (a short row, text) is refused in numpy's words,
    and the layout's checks (range, order) are the same either way."""
    pytest.importorskip("polars")
    rng = np.random.default_rng(3)
    rows = np.column_stack([np.arange(1, 2001) * 0.01, rng.standard_normal(2000) * 1e-3, rng.standard_normal(2000)])
    path = tmp_path / "imu.csv"
    path.write_text("t_s,gyro_x_rad,accel_x_mps2\n" + "".join(f"{t!r},{g!r},{a!r}\n" for t, g, a in rows.tolist()))
    np.testing.assert_array_equal(read_table(path, IMU, fast_csv=parse_csv_with_polars).values, rows)
    for text, message in (("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,1\n", "line 3: expected 3 numbers"),
                          ("t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,x,2\n", "line 3: gyro_x_rad: not a number"),
                          ("t_s,gyro_x_rad,accel_x_mps2\n0.02,1,2\n0.01,1,2\n", "line 3: t_s = 0.01 comes before"),
                          ("t_s,gyro_x_rad,accel_x_mps2\n0.01,nan,2\n", "line 2: gyro_x_rad = nan: expected a finite")):
        path.write_text(text)
        with pytest.raises(TableError, match=re.escape(message)):
            read_table(path, IMU, fast_csv=parse_csv_with_polars)


def test_a_bad_line_before_bytes_that_are_not_utf8_is_named(tmp_path):
    """Text at line 3 and, megabytes later, a byte that is not UTF-8: numpy stops at the text, the line scan names
    it (the scan reads the whole file: the bad byte further on must not end in a decoding error)."""
    path = tmp_path / "imu.csv"
    good = "0.01,1,2\n" * 300_000
    path.write_bytes(b"t_s,gyro_x_rad,accel_x_mps2\n0.01,1,2\n0.02,x,2\n" + good.encode() + b"0.03,1,\xff\n")
    with pytest.raises(TableError, match="line 3: gyro_x_rad: not a number: 'x'"):
        read_table(path, IMU)
