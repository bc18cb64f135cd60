"""The report's bag reader checks the numbers it decodes as every reader of a user's file does
(inssim_ros.ros.bag_report.BAG_LAYOUTS through core/number_table.check_columns): a damaged message is named by the
bag, its topic and its number."""

from __future__ import annotations

import math
import shutil
import sqlite3
import struct

import pytest
from conftest import run_program

from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.ros.bag import BAG_TOPICS
from inssim_ros.ros.bag_report import load_bag
from inssim_ros.ros.messages import FrameIds, Topic, message_layouts

SCENARIO = """\
seed: 3
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 20}
gnss: {grade: mid, rate_hz: 2, lever_arm_m: [0.8, 0.3, -1.2]}
motion:
  - [1, 3, 0, 0]
  - [3, 3, 4, 0]
"""


@pytest.fixture(scope="module")
def sqlite_bag(tmp_path_factory):
    """A small sqlite3 bag (its messages are rows: one can be damaged in place)."""
    folder = tmp_path_factory.mktemp("bag")
    (folder / "drive.yaml").write_text(SCENARIO)
    result = run_program("inssim_bag", folder / "drive.yaml", "-o", folder / "bag", "--storage", "sqlite3")
    assert result.returncode == 0, result.stderr
    return folder / "bag"


def damaged(bag, tmp_path, topic: Topic, message: int, field: str, value, fmt: str = "<d", element: int = 0):
    """A copy of ``bag`` whose ``message``-th message (from 1, in time order) of ``topic`` has ``field``'s
    ``element`` set to ``value`` (packed with ``fmt``)."""
    copy = tmp_path / "damaged"
    shutil.copytree(bag, copy)
    (database,) = copy.glob("*.db3")  # the bag's one storage file
    layout = message_layouts(FrameIds())[topic]
    offset = layout.offsets[layout.names.index(field)] + element * struct.calcsize(fmt)
    with sqlite3.connect(database) as connection:
        (topic_id,) = connection.execute("SELECT id FROM topics WHERE name = ?", (BAG_TOPICS[topic],)).fetchone()
        row_id, data = connection.execute("SELECT id, data FROM messages WHERE topic_id = ? ORDER BY timestamp, id "
                                          "LIMIT 1 OFFSET ?", (topic_id, message - 1)).fetchone()
        data = bytearray(data)
        data[offset:offset + struct.calcsize(fmt)] = struct.pack(fmt, value)
        connection.execute("UPDATE messages SET data = ? WHERE id = ?", (bytes(data), row_id))
    return copy


def test_the_bag_as_written_is_read(sqlite_bag):
    """The bag inssim_bag wrote passes every check."""
    data = load_bag(sqlite_bag)
    assert data.duration_s == pytest.approx(6.0) and len(data.gnss_time_s) == 12


@pytest.mark.parametrize(("topic", "message", "field", "value", "fmt", "element", "expected"), [
    (Topic.IMU, 7, "angular_velocity", math.nan, "<d", 0, "message 7: angular_velocity_x_radps = nan: expected a "
     "number within [-2000, 2000]"),
    (Topic.IMU, 9, "linear_acceleration", 1e300, "<d", 2, "message 9: linear_acceleration_z_mps2 = 1e+300: expected "
     "a number within [-196133, 196133]"),
    (Topic.TRUTH, 4, "pose", 2.0, "<d", 6, "message 4: orientation_w = 2.0: expected a number within [-1, 1]"),
    (Topic.TRUTH, 30, "twist", math.inf, "<d", 1, "message 30: linear_y_mps = inf: expected a number within "
     "[-12000, 12000]"),
    (Topic.GNSS_FIX, 3, "position_covariance", -1.0, "<d", 4, "message 3: position_covariance_yy = -1.0: expected a "
     "number of at least 0"),
    (Topic.GNSS_FIX, 5, "position", 200.0, "<d", 0, "message 5: latitude_deg = 200.0: expected a number within "
     "[-90, 90]"),
    (Topic.GNSS_FIX, 2, "status", 7, "<b", 0, "message 2: status = 7.0: expected a number within [-1, 2]"),
    (Topic.GNSS_VELOCITY, 6, "covariance", math.nan, "<d", 14, "message 6: covariance_zz = nan: expected a number of "
     "at least 0"),
    (Topic.IMU, 10, "nanosec", 450_000_000, "<I", 0, "message 10: t_s = 0.45 repeats the previous row's 0.45"),
])
def test_a_damaged_number_is_named_by_topic_and_message(sqlite_bag, tmp_path, topic, message, field, value, fmt,
                                                        element, expected):
    """NaN, an infinity, a value beyond its limit or a negative variance in one message, or a stamp out of order:
    ReportInputError naming the bag's file, the topic and the message (no numpy warning, no garbage plot)."""
    bag = damaged(sqlite_bag, tmp_path, topic, message, field, value, fmt, element)
    with pytest.raises(ReportInputError) as caught:
        load_bag(bag)
    assert str(caught.value).startswith(f"{bag}: {BAG_TOPICS[topic]}: {expected}"), caught.value


def test_inssim_report_refuses_a_damaged_bag_in_one_line(sqlite_bag, tmp_path):
    """The program: exit 2, one line naming the message, no page written."""
    bag = damaged(sqlite_bag, tmp_path, Topic.IMU, 3, "angular_velocity", math.nan)
    result = run_program("inssim_report", bag, "-o", tmp_path / "report.html")
    assert result.returncode == 2 and result.stderr.splitlines() == [
        f"inssim_report: error: {bag}: /imu/data_raw: message 3: angular_velocity_x_radps = nan: expected a "
        "number within [-2000, 2000]"]
    assert not (tmp_path / "report.html").exists()


def test_messages_are_counted_and_ordered_across_blocks():
    """The bag is read block by block: a message is numbered from its topic's first, and a stamp that repeats the
    previous block's last is refused as one inside a block is."""
    import numpy as np

    from inssim_ros.ros.bag_report import REPORT_FIELDS, _BagNumbers

    _, dtype = message_layouts(FrameIds())[Topic.IMU].fields(REPORT_FIELDS[Topic.IMU])
    start_ns = 1_000_000_000

    def block(stamps_ns: list[int]) -> dict:
        fields = np.zeros(len(stamps_ns), dtype=dtype)
        fields["sec"], fields["nanosec"] = np.divmod(np.array(stamps_ns) + start_ns, 1_000_000_000)
        return {BAG_TOPICS[Topic.IMU]: fields}

    numbers = _BagNumbers("bag", start_ns)
    numbers.check(block([50_000_000 * k for k in range(1, 5)]))
    numbers.check(block([50_000_000 * k for k in range(5, 9)]))
    with pytest.raises(ReportInputError, match=r"^bag: /imu/data_raw: message 9: t_s = 0\.4 repeats the previous "):
        numbers.check(block([400_000_000, 450_000_000]))


def test_a_lever_arm_beyond_its_limit_in_tf_static_is_named(sqlite_bag, tmp_path):
    """The GNSS lever arm the report takes from /tf_static (x = 0.8 m forward) made 1e300 m: refused naming the
    topic and the limit, not an overflow in the antenna's position."""
    copy = tmp_path / "damaged"
    shutil.copytree(sqlite_bag, copy)
    (database,) = copy.glob("*.db3")
    with sqlite3.connect(database) as connection:
        (topic_id,) = connection.execute("SELECT id FROM topics WHERE name = '/tf_static'").fetchone()
        row_id, data = connection.execute("SELECT id, data FROM messages WHERE topic_id = ?", (topic_id,)).fetchone()
        assert data.count(struct.pack("<d", 0.8)) == 1
        connection.execute("UPDATE messages SET data = ? WHERE id = ?",
                           (data.replace(struct.pack("<d", 0.8), struct.pack("<d", 1e300)), row_id))
    with pytest.raises(ReportInputError, match=r": /tf_static: transform 1: gnss_link_x_m = 1e\+300: expected a "
                       r"number within \[-500, 500\]"):
        load_bag(copy)
