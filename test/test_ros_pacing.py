"""Acknowledgement windows and progress stamps (inssim_ros.ros.pacing), without DDS: the arithmetic the live
tests rely on."""

from __future__ import annotations

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Header

from inssim_ros.ros.messages import Topic
from inssim_ros.ros.pacing import PaceMode, header_stamp_ns, pace_mode, plan_windows


@pytest.mark.parametrize(("max_window", "truth_step", "gnss_step", "window", "truth_depth"), [
    (5, 1, 20, 5, 5),  # 200 Hz IMU and truth, 10 Hz GNSS: windows of 5, one fix at most per window
    (10, 4, 20, 8, 2),  # truth at 50 Hz: the window shrinks to a multiple of 4
    (10, 1, 5, 5, 5),  # 20 Hz GNSS at 100 Hz: a fix every 5 epochs, so windows of at most 5
    (10, 3, 4, 3, 1),  # truth every 3 epochs, a fix every 4: windows of 3 (one truth each, a fix at most)
    (1, 7, 13, 1, 1),
])
def test_every_writer_history_is_full_at_a_windows_end(max_window, truth_step, gnss_step, window, truth_depth):
    """The plan's window, and the count of each topic's samples in every window (epochs 1, 2, ...) equals its
    depth when it publishes at all: the condition for Fast DDS to send its heartbeat with the last sample."""
    plan = plan_windows(max_window, {Topic.IMU: 1, Topic.TRUTH: truth_step}, {Topic.GNSS_FIX: gnss_step})
    assert (plan.window, plan.depths[Topic.TRUTH]) == (window, truth_depth)
    assert plan.depths[Topic.IMU] == window and plan.depths[Topic.GNSS_FIX] == 1
    for first in range(1, 400, window):
        epochs = range(first, first + window)
        for topic, step in ((Topic.IMU, 1), (Topic.TRUTH, truth_step), (Topic.GNSS_FIX, gnss_step)):
            count = sum(epoch % step == 0 for epoch in epochs)
            assert count in (0, plan.depths[topic]), (topic, first)


def test_a_progress_stamp_is_read_from_any_stamped_message():
    """The stamp that opens a serialized Header (and so any message whose first field is a header)."""
    header = Header()
    header.stamp.sec, header.stamp.nanosec = 1_700_000_123, 456_789_000
    header.frame_id = "imu_link"
    assert header_stamp_ns(serialize_message(header)) == 1_700_000_123_456_789_000


def test_the_pacer_follows_the_parameters():
    """Real time for a positive factor; at 0, acknowledgements, or the consumer's progress with a pace topic."""
    assert pace_mode(1.0, "") is PaceMode.REAL_TIME and pace_mode(2.0, "/p") is PaceMode.REAL_TIME
    assert pace_mode(0.0, "") is PaceMode.ACKNOWLEDGED and pace_mode(0.0, "/p") is PaceMode.CONSUMER_PROGRESS
