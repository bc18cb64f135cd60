"""How fast the live node publishes: on the wall clock, or as fast as its subscribers take the data.

Three pacers, chosen by the node's parameters (:func:`pace_mode`):

- :class:`RealTimePacer` (``realtime_factor > 0``): each epoch at ``start + (stamp - stamp_0) / factor`` on the
  monotonic clock; a late epoch is published at once (the backlog without pause) and its lateness recorded.
- :class:`AcknowledgedPacer` (``realtime_factor: 0``): windows of epochs, each published and then waited for
  until every matched subscriber has acknowledged it (``wait_for_all_acked``).
- :class:`ProgressPacer` (``realtime_factor: 0`` with ``pace_topic``): never more than a window of epochs ahead of
  the consumer's progress, the latest header stamp it publishes on that topic.

Why windows, and why their size (measured with Fast DDS, the Jazzy default RMW, on loopback): a reliable reader
acknowledges only in answer to a writer's heartbeat, 5 ms after it (its ``heartbeat_response_delay``); the
writer sends heartbeats every 3 s (``heartbeat_period``) and, between them, piggybacked on a sample only when
its history is full. Waiting for acknowledgements after a window that does not fill a writer's history waits for
the next periodic heartbeat: the 3 s stalls of earlier versions (windows of 50 epochs in a history of 100). So
every writer's history depth is exactly the number of samples it publishes in a window (:func:`plan_windows`),
and every wait is answered within about 5.5 ms. A keep-last reader acknowledges a sample when it arrives, not
when its application takes it, so a window is at most half the subscribers' queue depth: a subscriber then has
a whole round (5.5 ms) to take one window while the next arrives. The ceiling is ``window / 5.5 ms`` epochs a
second (about 4.5x real time at 200 Hz for windows of 5, for ROS's default depth 10; 9x with windows of 10 for
a subscriber that keeps up), whatever the machine. The consumer's own progress has no such delay: that pacer is
as fast as the consumer takes the data (about 20x real time for a Python subscriber with rclpy's
EventsExecutor).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum

from rclpy.duration import Duration

from inssim_ros.ros.messages import EpochMessages, Topic

ACK_TIMEOUT_S = 10.0
PROGRESS_POLL_S = 0.1
PROGRESS_STALL_S = 5.0  # say so when the consumer's progress has not moved for this long
LAG_REPORT_S = 0.05  # say so when a publish is this late ...
LAG_REPORT_PERIOD_S = 1.0  # ... at most once a second


class PaceMode(Enum):
    """How the node paces its epochs."""

    REAL_TIME = "real_time"
    ACKNOWLEDGED = "acknowledged"
    CONSUMER_PROGRESS = "consumer_progress"


def pace_mode(realtime_factor: float, pace_topic: str) -> PaceMode:
    """The pacer the parameters ask for."""
    if realtime_factor > 0.0:
        return PaceMode.REAL_TIME
    return PaceMode.CONSUMER_PROGRESS if pace_topic else PaceMode.ACKNOWLEDGED


@dataclass(frozen=True)
class WindowPlan:
    """Epochs per acknowledgement window and each topic's publisher depth (its samples per window)."""

    window: int
    depths: dict[Topic, int]


def plan_windows(max_window: int, regular: Mapping[Topic, int], irregular: Mapping[Topic, int]) -> WindowPlan:
    """The longest window of at most ``max_window`` epochs in which every ``regular`` topic (one sample every
    ``step`` epochs) publishes the same number of samples (``window`` a multiple of its step) or at most one
    (``step >= window``), and every ``irregular`` topic (one that may skip a sample: GNSS in an outage) at most
    one: a depth equal to that number is then full at each window's end in which the topic published. Windows
    end at the epochs that are multiples of ``window`` (the first epoch is 1)."""
    for window in range(max(1, max_window), 0, -1):
        if all(step >= window or window % step == 0 for step in regular.values()) and all(
                step >= window for step in irregular.values()):
            depths = {topic: window // step if step <= window else 1 for topic, step in regular.items()}
            return WindowPlan(window=window, depths={**depths, **dict.fromkeys(irregular, 1)})
    raise AssertionError("a window of one epoch always fits")  # pragma: no cover


class RealTimePacer:
    """Sleep until each epoch's wall time; record how late each publish was."""

    def __init__(self, *, realtime_factor: float, start_stamp_ns: int, record: Callable[[float], None],
                 warn: Callable[[str], None]) -> None:
        self.realtime_factor = realtime_factor
        self.start_stamp_ns = start_stamp_ns
        self.start_monotonic = time.monotonic()
        self._record, self._warn = record, warn
        self._last_report = -math.inf

    def before(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Wait for the epoch's scheduled time."""
        due = self.start_monotonic + (epoch.stamp_ns - self.start_stamp_ns) * 1e-9 / self.realtime_factor
        delay = due - time.monotonic()
        if delay > 0.0:
            stop.wait(delay)  # as precise as a sleep, and a stop ends it
        lateness = time.monotonic() - due
        self._record(lateness)
        if lateness > LAG_REPORT_S and time.monotonic() - self._last_report > LAG_REPORT_PERIOD_S:
            self._last_report = time.monotonic()
            self._warn(f"{lateness * 1e3:.1f} ms behind the schedule; publishing the backlog without pause")

    def after(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Nothing to do after an epoch."""

    def finish(self, stop: threading.Event) -> None:
        """Nothing to wait for at the end."""


class AcknowledgedPacer:
    """After every window of epochs, wait until every matched subscriber has acknowledged each publisher that
    published in it (module docstring)."""

    def __init__(self, *, publishers: Mapping[Topic, object], window: int) -> None:
        self.publishers = publishers
        self.window = window
        self._pending: set[Topic] = set()
        self.waits = 0
        self.timeouts = 0

    def before(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Publish at once."""

    def after(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Note what was published; at a window's end, wait for it to be acknowledged."""
        self._pending.update(topic for topic, _ in epoch.messages)
        if epoch.epoch % self.window == 0:
            self._wait(stop)

    def finish(self, stop: threading.Event) -> None:
        """Wait for the last (possibly partial) window."""
        self._wait(stop)

    def _wait(self, stop: threading.Event) -> None:
        for topic in sorted(self._pending, key=lambda t: t.value):
            if stop.is_set():
                return
            self.waits += 1
            if not self.publishers[topic].wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.timeouts += 1
        self._pending.clear()


class ProgressPacer:
    """Stay at most ``lead_ns`` of scenario time ahead of the consumer's progress (its latest header stamp).

    The publishers keep all their samples (keep-all history) until acknowledged: a lead of many epochs sends
    bursts that can overrun a transport buffer, and a lost sample must still be there to be sent again.
    """

    def __init__(self, *, lead_ns: int, publishers: Mapping[Topic, object] | None = None,
                 warn: Callable[[str], None] | None = None) -> None:
        self.lead_ns = lead_ns
        self.publishers = publishers or {}
        self.warn = warn
        self._progress_ns: int | None = None
        self._changed = threading.Condition()
        self.first_stamp_ns: int | None = None
        self.last_stamp_ns: int | None = None

    def progress(self, stamp_ns: int) -> None:
        """The consumer says it has taken everything up to ``stamp_ns`` (called by the subscription)."""
        with self._changed:
            if self._progress_ns is None or stamp_ns > self._progress_ns:
                self._progress_ns = stamp_ns
                self._changed.notify_all()

    def _wait_for(self, stamp_ns: int, stop: threading.Event) -> None:
        waited_since = time.monotonic()
        with self._changed:
            while not stop.is_set() and (self._progress_ns is None or self._progress_ns < stamp_ns):
                self._changed.wait(PROGRESS_POLL_S)
                if self.warn is not None and time.monotonic() - waited_since > PROGRESS_STALL_S:
                    self.warn(f"no progress from the consumer for {PROGRESS_STALL_S:g} s (is it still taking the "
                              "data?); waiting")
                    waited_since = math.inf

    def before(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Wait until the epoch is within the lead of the consumer's progress (the first window goes at once)."""
        if self.first_stamp_ns is None:
            self.first_stamp_ns = epoch.stamp_ns
        if epoch.stamp_ns - self.first_stamp_ns >= self.lead_ns:
            self._wait_for(epoch.stamp_ns - self.lead_ns, stop)

    def after(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Remember the last stamp published."""
        self.last_stamp_ns = epoch.stamp_ns

    def finish(self, stop: threading.Event) -> None:
        """Wait until the consumer has taken the last epoch, or every sample is acknowledged (a consumer that
        reports every n-th sample never reports the last one unless it is an n-th), or a stop."""
        if self.last_stamp_ns is None:
            return
        while not stop.is_set():
            with self._changed:
                if self._progress_ns is not None and self._progress_ns >= self.last_stamp_ns:
                    return
            if all(publisher.wait_for_all_acked(Duration(seconds=PROGRESS_POLL_S))
                   for publisher in self.publishers.values()):
                return


def header_stamp_ns(payload: bytes) -> int:
    """The header stamp of a serialized message that starts with a ``std_msgs/Header`` (CDR, either byte order)."""
    order = "little" if payload[1] == 1 else "big"
    return (int.from_bytes(payload[4:8], order, signed=True) * 1_000_000_000
            + int.from_bytes(payload[8:12], order))
