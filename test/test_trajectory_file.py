"""Trajectory files: both layouts, and every kind of bad file named by file and line or column."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import EPS

from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.trajectory_file import CSV_COLUMNS, SECONDS_PER_WEEK, TrajectoryFormat, read_trajectory

HEADER = ",".join(CSV_COLUMNS)


def straight_rows(n: int = 50, rate_hz: float = 10.0) -> np.ndarray:
    """A vehicle heading 60 deg at 10 m/s: rows in the CSV column order (degrees)."""
    t = np.arange(n) / rate_hz
    north, east = 10 * math.cos(math.radians(60)) * t, 10 * math.sin(math.radians(60)) * t
    lat = 30.5 + np.degrees(north / 6.3e6)
    lon = 114.3 + np.degrees(east / (6.4e6 * math.cos(math.radians(30.5))))
    ones = np.ones_like(t)
    return np.column_stack([t, lat, lon, 20 * ones, 5 * ones, 10 * math.sin(math.radians(60)) * ones, 0 * ones,
                            0.5 * ones, -1.0 * ones, 60 * ones])


def write_csv(path, rows: np.ndarray, header: str = HEADER) -> None:
    """A trajectory CSV with full-precision values."""
    path.write_text(header + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in rows.tolist()))


def test_csv_reads_in_si_units_with_time_from_the_first_row(tmp_path):
    """Degrees become radians, time counts from the first row (whose own value is kept), the attitude
    becomes q_b^n."""
    rows = straight_rows()
    rows[:, 0] += 1000.0
    write_csv(tmp_path / "t.csv", rows)
    data = read_trajectory(tmp_path / "t.csv", TrajectoryFormat.CSV)
    assert data.first_time_s == 1000.0 and data.time_s[0] == 0.0
    np.testing.assert_allclose(data.time_s, rows[:, 0] - 1000.0, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(data.lat_rad, np.radians(rows[:, 1]))
    np.testing.assert_array_equal(data.velocity_n, rows[:, 4:7])
    yaw = np.arctan2(2 * (data.quat_nb[:, 1] * data.quat_nb[:, 2] + data.quat_nb[:, 0] * data.quat_nb[:, 3]),
                     1 - 2 * (data.quat_nb[:, 2] ** 2 + data.quat_nb[:, 3] ** 2))
    np.testing.assert_allclose(yaw, math.radians(60.0), atol=8 * EPS)


def test_csv_columns_may_come_in_any_order_with_extra_columns(tmp_path):
    """The header names the columns; unknown columns (even text) are ignored."""
    rows = straight_rows()
    order = [9, 0, 3, 1, 2, 5, 4, 6, 8, 7]
    header = ",".join([CSV_COLUMNS[i] for i in order] + ["comment"])
    text = header + "\n" + "".join(",".join(map(repr, r)) + ",ok\n" for r in rows[:, order].tolist())
    (tmp_path / "t.csv").write_text(text)
    data = read_trajectory(tmp_path / "t.csv", TrajectoryFormat.CSV)
    np.testing.assert_array_equal(data.height_m, rows[:, 3])
    np.testing.assert_array_equal(data.velocity_n[:, 0], rows[:, 4])


def test_gins_layout_reads_week_and_seconds_of_week(tmp_path):
    """The 11-column layout with comments and a week rollover gives the same trajectory as the CSV."""
    rows = straight_rows()
    sow = 604799.0 + rows[:, 0]  # crosses into the next week
    week = np.where(sow >= SECONDS_PER_WEEK, 2301.0, 2300.0)
    sow = np.where(sow >= SECONDS_PER_WEEK, sow - SECONDS_PER_WEEK, sow)
    table = np.column_stack([week, sow, rows[:, 1:]])
    body = "".join(" ".join(map(repr, r)) + "\n" for r in table.tolist())
    (tmp_path / "t.nav").write_text("# week sow lat lon h vn ve vd roll pitch yaw\n% produced by a tool\n" + body)
    write_csv(tmp_path / "t.csv", rows)
    gins = read_trajectory(tmp_path / "t.nav", TrajectoryFormat.GINS)
    csv = read_trajectory(tmp_path / "t.csv", TrajectoryFormat.CSV)
    np.testing.assert_allclose(gins.time_s, csv.time_s, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(gins.quat_nb, csv.quat_nb)
    assert gins.first_time_s == 2300 * SECONDS_PER_WEEK + 604799.0


def bad(rows_or_text, tmp_path, fmt=TrajectoryFormat.CSV) -> ScenarioError:
    """The error reading a bad file raises."""
    path = tmp_path / "bad.csv"
    if isinstance(rows_or_text, str):
        path.write_text(rows_or_text)
    else:
        write_csv(path, rows_or_text)
    with pytest.raises(ScenarioError) as caught:
        read_trajectory(path, fmt)
    assert caught.value.source == str(path)
    return caught.value


def test_missing_columns_are_named(tmp_path):
    """A header without yaw_deg and pitch_deg names both and lists the expected layout."""
    error = bad(HEADER.replace(",pitch_deg,yaw_deg", "") + "\n1,2,3\n", tmp_path)
    assert error.field == "line 1" and "the columns pitch_deg, yaw_deg are missing (needed: t_s," in error.message


def test_time_that_does_not_increase_names_the_first_offending_line(tmp_path):
    """Row 6 (line 7) repeating the time of row 5 is named."""
    rows = straight_rows()
    rows[6, 0] = rows[5, 0]
    error = bad(rows, tmp_path)
    assert error.field == "line 8" and "t_s = 0.5 repeats the previous row's 0.5: expected the rows in time order" \
        in error.message


def test_nan_and_text_are_named_with_their_line(tmp_path):
    """A NaN or a word where a number belongs names its line and column."""
    rows = straight_rows()
    rows[10, 5] = math.nan
    error = bad(rows, tmp_path)
    assert error.field == "line 12" and "ve_mps = nan: expected a finite number" in error.message
    lines = (HEADER + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in straight_rows().tolist())).splitlines()
    lines[4] = lines[4].replace(",20.0,", ",twenty,", 1)
    error = bad("\n".join(lines) + "\n", tmp_path)
    assert error.field == "line 5" and "h_m: not a number: 'twenty'" in error.message


def test_too_few_rows_and_an_empty_file(tmp_path):
    """Fewer than four rows cannot be splined; an empty file says what a header is."""
    too_few = bad(straight_rows(3), tmp_path)
    assert "expected at least 4 rows of numbers in the trajectory file, got 3" in too_few.message
    assert "expected a header line" in bad("", tmp_path).message


def test_wrong_number_of_gins_columns(tmp_path):
    """A 10-column line in the 11-column layout names the line."""
    error = bad("2300 1.0 30 114 20 0 0 0 0 0\n", tmp_path, TrajectoryFormat.GINS)
    assert error.field == "line 1" and "expected 11 numbers separated by whitespace, got 10" in error.message


def test_out_of_range_degrees_are_refused(tmp_path):
    """|pitch| >= 90 deg and |lat| >= 90 deg are not angles in degrees of a trajectory: beyond 90 by the shared
    reader's range, 90 itself by the open interval (the Euler angles and the NED frame are singular there)."""
    rows = straight_rows()
    rows[7, 8] = 95.0
    error = bad(rows, tmp_path)
    assert error.field == "line 9" and "pitch_deg = 95.0: expected a number within [-90, 90]" in error.message
    rows[7, 8] = 90.0
    error = bad(rows, tmp_path)
    assert error.field == "line 9" and "pitch_deg = 90.0: expected a number strictly within (-90, 90)" in error.message
    rows = straight_rows()
    rows[3, 2] = 400.0
    error = bad(rows, tmp_path)
    assert error.field == "line 5" and "lon_deg = 400.0: expected a number within [-360, 360]" in error.message


def test_radians_in_degree_columns_are_detected(tmp_path):
    """lat/lon written in radians move the positions 57.3 times less than the velocities; a yaw in radians
    is 57.3 times too small to match the direction of travel."""
    rows = straight_rows(200)
    in_radians = rows.copy()
    in_radians[:, 1:3] = np.radians(rows[:, 1:3])
    error = bad(in_radians, tmp_path)
    assert error.field == "lat_deg, lon_deg" and "look like radians" in error.message
    yaw_radians = rows.copy()
    yaw_radians[:, 9] = np.radians(rows[:, 9])
    error = bad(yaw_radians, tmp_path)
    assert error.field == "yaw_deg" and "looks like radians" in error.message


def test_a_vehicle_at_rest_passes_the_unit_checks(tmp_path):
    """Checks that need motion do not fire without it."""
    rows = straight_rows()
    rows[:, 1:3] = rows[0, 1:3]
    rows[:, 4:7] = 0.0
    write_csv(tmp_path / "rest.csv", rows)
    assert len(read_trajectory(tmp_path / "rest.csv", TrajectoryFormat.CSV)) == 50


def test_a_binary_file_is_refused_clearly(tmp_path):
    """Bytes that are not UTF-8 text, past the first read buffer, give a message, not a traceback."""
    text = HEADER + "\n" + "".join(",".join(map(repr, r)) + "\n" for r in straight_rows(400).tolist())
    (tmp_path / "bad.csv").write_bytes(text.encode() + b"\xff\xfe\x00\x01garbage\n")
    with pytest.raises(ScenarioError, match="not a text file"):
        read_trajectory(tmp_path / "bad.csv", TrajectoryFormat.CSV)


def test_gins_time_is_checked_once_weeks_and_seconds_are_combined(tmp_path):
    """A gins row whose week and seconds of week go back in time (here: the week rolls over while the seconds of
    week keep counting) is named by its line; seconds of week beyond a week are refused as such."""
    rows = straight_rows()
    table = np.column_stack([np.full(len(rows), 2300.0), 604000.0 + rows[:, 0], rows[:, 1:]])
    table[20:, 0] = 2301.0
    table[20:, 1] -= 1.0  # 2301 weeks and 604001 s: a week later, not the next epoch
    table[30, 0] = 2300.0  # one row back in the week before
    body = "".join(" ".join(map(repr, r)) + "\n" for r in table.tolist())
    error = bad("# week sow ...\n" + body, tmp_path, TrajectoryFormat.GINS)
    assert error.field == "line 32" and "week * 604800 + sow = " in error.message and "comes before" in error.message
    table[30, 0], table[5, 1] = 2301.0, 604800.5
    error = bad("".join(" ".join(map(repr, r)) + "\n" for r in table.tolist()), tmp_path, TrajectoryFormat.GINS)
    assert error.field == "line 6" and "sow = 604800.5: expected a number within [0, 604800]" in error.message


def test_a_pipe_is_refused_before_it_is_read(tmp_path):
    """A trajectory is read twice (its numbers, then its digest for the run record): a FIFO is refused at once,
    naming the file, without waiting for a writer."""
    import os

    fifo = tmp_path / "trajectory.csv"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match="expected a regular file"):
        read_trajectory(fifo, TrajectoryFormat.CSV)
