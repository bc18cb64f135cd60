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


class _Epoch:
    """What the pacer reads of an epoch: its stamp."""

    def __init__(self, stamp_ns: int) -> None:
        self.stamp_ns, self.epoch, self.messages = stamp_ns, 0, []


def test_behind_the_schedule_the_backlog_goes_out_at_most_four_epochs_back_to_back():
    """A 100 ms stall at 200 Hz (20 epochs due at once): the first 4 go out together, then one every half period
    (2.5 ms) until on time: any 5 consecutive releases span at least half a period, and the 30 epochs span at least
    (30 - 4) half periods. Lower bounds only: a sleep never ends early, however busy the machine."""
    import threading
    import time

    from inssim_ros.ros.pacing import CATCH_UP_BURST_EPOCHS, CATCH_UP_SPEED, RealTimePacer

    period_ns = 5_000_000
    pacer = RealTimePacer(realtime_factor=1.0, imu_rate_hz=200.0, record=lambda lateness_s: None,
                          warn=lambda line: None)
    pacer.start(start_stamp_ns=0, start_monotonic=time.monotonic() - 0.1)  # 20 epochs overdue at once
    releases = []
    for k in range(1, 31):
        pacer.before(_Epoch(k * period_ns), threading.Event())
        releases.append(time.monotonic())
    spacing_s = period_ns * 1e-9 / CATCH_UP_SPEED
    burst = CATCH_UP_BURST_EPOCHS
    spans = [releases[i + burst] - releases[i] for i in range(len(releases) - burst)]
    assert min(spans) >= 0.99 * spacing_s, spans
    assert releases[-1] - releases[0] >= 0.99 * (len(releases) - burst) * spacing_s


def test_paced_by_a_consumer_the_diagnostics_warn_of_subscribers_not_waited_for():
    """pace_topic: IMU subscribers besides the consumer are counted and the status turns WARN, saying they are not
    waited for; none, OK."""
    from builtin_interfaces.msg import Time

    from inssim_ros.ros.diagnostics import Health, diagnostic_array

    def status(unpaced: int):
        health = Health(state="publishing", unpaced_subscribers=unpaced)
        (only,) = diagnostic_array(health, name="/sim/inssim_node: simulator", hardware_id="h", stamp=Time(),
                                   mode=PaceMode.CONSUMER_PROGRESS).status
        return only

    warned, quiet = status(1), status(0)
    assert warned.level == b"\x01" and "not waited for" in warned.message and warned.name.startswith("/sim/")
    assert {v.key: v.value for v in warned.values}["unpaced_subscribers"] == "1"
    assert quiet.level == b"\x00"
