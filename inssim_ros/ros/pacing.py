"""How fast the live node publishes: on the wall clock, or as fast as its subscribers take the data.

Three pacers, chosen by the node's parameters (:func:`pace_mode`):

- :class:`RealTimePacer` (``realtime_factor > 0``): each epoch at ``start + (stamp - stamp_0) / factor`` on the
  monotonic clock, the schedule starting once the first epoch's messages are built; behind the schedule, the
  backlog goes out at twice the rate, at most :data:`CATCH_UP_BURST_EPOCHS` (4) epochs back to back.
- :class:`AcknowledgedPacer` (``realtime_factor: 0``): windows of epochs, each published and then waited for
  until every matched subscriber has acknowledged it (``wait_for_all_acked``), however long that takes.
- :class:`ProgressPacer` (``realtime_factor: 0`` with ``pace_topic``): never more than a window of epochs ahead of
  the consumer's progress, the latest header stamp it publishes on that topic
  (:func:`~inssim_ros.ros.progress.report_progress`).

What an acknowledgement promises: a DDS reader acknowledges a sample when the sample is in its queue, not when its
application has taken it. So acknowledged windows lose nothing for a KEEP_ALL subscriber (its queue keeps every
sample until taken, and the next window waits for this one), and nothing for a keep-last subscriber that takes
each window within about two windows' time (a window is at most half its queue: ``ack_window`` 5 for ROS's default
depth 10); a keep-last subscriber that falls further behind loses its oldest samples, and no window can prevent
it (rosbag2's ``--wait-for-all-acked`` has the same limit). Only the consumer's own progress (``pace_topic``)
waits for what was taken. The depth of a subscriber in another process is not visible here (DDS discovery
reports its history as unknown, depth 0), so the node checks it only for subscribers it can see.

Why windows, and why their size (measured with Fast DDS, the Jazzy default RMW, on loopback): a reliable reader
acknowledges only in answer to a writer's heartbeat, 5 ms after it (its ``heartbeat_response_delay``); the
writer sends heartbeats periodically (``heartbeat_period``: Fast DDS's default 3 s; the nodes' profile sets 0.1 s,
:mod:`~inssim_ros.ros.node_process`) and, between them, piggybacked on a sample only when its history is full.
Waiting for acknowledgements after a window that does not fill a writer's history waits for the next periodic
heartbeat: the 3 s stalls of earlier versions (windows of 50 epochs in a history of 100). So
every writer's history depth is exactly the number of samples it publishes in a window (:func:`plan_windows`),
and every wait is answered within about 5.5 ms. The ceiling is ``window / 5.5 ms`` epochs a second (about 4.5x
real time at 200 Hz for windows of 5; 9x with windows of 10 for a KEEP_ALL subscriber), whatever the machine.
The consumer's own progress has no such delay: that pacer is as fast as the consumer takes the data.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

from rclpy.duration import Duration

from inssim_ros.ros.messages import EpochMessages, Topic

ACK_TIMEOUT_S = 10.0  # the filter node's wait for its estimates' acknowledgements when it stops
ACK_POLL_S = 1.0  # an acknowledgement wait looks at the stop event this often ...
ACK_STALL_S = 10.0  # ... and says so once when it has lasted this long
FINISH_ACK_S = 5.0  # real time: at the end, wait this long at most for the last epochs' acknowledgements
CATCH_UP_BURST_EPOCHS = 4  # real time, behind the schedule: at most this many epochs back to back ...
CATCH_UP_SPEED = 2.0  # ... then the backlog at this multiple of the rate until on time again
PROGRESS_HISTORY_WINDOWS = 4  # paced by progress: each writer keeps this many windows of samples (at least)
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
    """Sleep until each epoch's wall time; record how late each publish was; catch up in small steps.

    The schedule is anchored by :meth:`start` (the node calls it once the first epoch's messages are built, with
    a start a little ahead, so that the first epoch is on time). After a stall (the machine busy, a page fault) the
    backlog goes out at :data:`CATCH_UP_SPEED` times the rate, at most :data:`CATCH_UP_BURST_EPOCHS` epochs back to
    back (the generic cell rate algorithm, ITU-T I.371: a release interval and a burst tolerance), never all at once:
    a subscriber that keeps up with the rate is never handed more than a few epochs at a time.
    """

    def __init__(self, *, realtime_factor: float, imu_rate_hz: float, record: Callable[[float], None],
                 warn: Callable[[str], None], publishers: Mapping[Topic, Any] | None = None) -> None:
        self.realtime_factor = realtime_factor
        self.publishers = publishers or {}
        period_s = 1.0 / (imu_rate_hz * realtime_factor)
        self._release_interval_s = period_s / CATCH_UP_SPEED
        self._burst_tolerance_s = (CATCH_UP_BURST_EPOCHS - 1) * self._release_interval_s
        self._next_release_s = -math.inf  # the cell rate algorithm's theoretical arrival time
        self.start_stamp_ns = 0
        self.start_monotonic = time.monotonic()
        self._record, self._warn = record, warn
        self._last_report = -math.inf

    def start(self, *, start_stamp_ns: int, start_monotonic: float) -> None:
        """Anchor the schedule: the stamp ``start_stamp_ns`` is due at ``start_monotonic`` (``time.monotonic()``)."""
        self.start_stamp_ns, self.start_monotonic = start_stamp_ns, start_monotonic

    def before(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Wait for the epoch's scheduled time (or, catching up, for its turn)."""
        due = self.start_monotonic + (epoch.stamp_ns - self.start_stamp_ns) * 1e-9 / self.realtime_factor
        release = max(due, self._next_release_s - self._burst_tolerance_s)
        delay = release - time.monotonic()
        if delay > 0.0:
            stop.wait(delay)  # as precise as a sleep, and a stop ends it
        now = time.monotonic()
        self._next_release_s = max(self._next_release_s, now) + self._release_interval_s
        lateness = now - due
        self._record(lateness)
        if lateness > LAG_REPORT_S and now - self._last_report > LAG_REPORT_PERIOD_S:
            self._last_report = now
            self._warn(f"warning: {lateness * 1e3:.1f} ms behind the schedule; catching up at {CATCH_UP_SPEED:g}x "
                       f"the rate, at most {CATCH_UP_BURST_EPOCHS} epochs at once")

    def after(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Nothing to do after an epoch."""

    def finish(self, stop: threading.Event) -> None:
        """Wait (up to :data:`FINISH_ACK_S`) until the subscribers have acknowledged the last epochs: the writers
        are destroyed when the node exits, and a sample still unacknowledged then is never resent."""
        deadline = time.monotonic() + FINISH_ACK_S
        for publisher in self.publishers.values():
            while not stop.is_set() and time.monotonic() < deadline and not publisher.wait_for_all_acked(
                    Duration(seconds=min(ACK_POLL_S, max(deadline - time.monotonic(), 0.0)))):
                pass


class AcknowledgedPacer:
    """After every window of epochs, wait until every matched subscriber has acknowledged each publisher that
    published in it (module docstring). The wait has no end but a stop: the next window never goes out before
    this one is acknowledged (so a KEEP_ALL subscriber loses nothing); a wait longer than :data:`ACK_STALL_S` is
    reported (``warn``) and counted in :attr:`stalls`."""

    def __init__(self, *, publishers: Mapping[Topic, Any], window: int,
                 warn: Callable[[str], None] | None = None) -> None:
        self.publishers = publishers
        self.window = window
        self.warn = warn
        self._pending: set[Topic] = set()
        self.waits = 0
        self.stalls = 0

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
            self.waits += 1
            begun, stalled = time.monotonic(), False
            while not stop.is_set() and not self.publishers[topic].wait_for_all_acked(Duration(seconds=ACK_POLL_S)):
                if not stalled and time.monotonic() - begun >= ACK_STALL_S:
                    stalled = True
                    self.stalls += 1
                    if self.warn is not None:
                        self.warn(f"warning: a subscriber of {topic.value} has not acknowledged for "
                                  f"{ACK_STALL_S:g} s (is it still taking the data?); waiting")
            if stop.is_set():
                return
        self._pending.clear()


class ProgressPacer:
    """Stay at most ``lead_ns`` of scenario time ahead of the consumer's progress (its latest header stamp).

    The first ``lead_ns`` go out at once, so a consumer that creates its progress publisher on its first sample
    (:func:`~inssim_ros.ros.progress.report_progress`) has data to report on; while waiting, ``subscribe`` is
    called until it returns True (it subscribes to the progress topic once a publisher is there). The publishers
    keep the last few windows of samples (keep-last history, :data:`PROGRESS_HISTORY_WINDOWS`): what the consumer
    has not yet acknowledged is always among them, and a subscriber that is not followed and falls further behind
    loses its oldest samples instead of blocking the writer.
    """

    def __init__(self, *, lead_ns: int, publishers: Mapping[Topic, Any] | None = None,
                 warn: Callable[[str], None] | None = None, subscribe: Callable[[], bool] | None = None,
                 topic: str = "") -> None:
        self.lead_ns = lead_ns
        self.publishers = publishers or {}
        self.warn = warn
        self.topic = topic
        self._subscribe = subscribe
        self._subscribed = subscribe is None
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

    def _ensure_subscribed(self) -> None:
        if not self._subscribed and self._subscribe is not None:
            self._subscribed = self._subscribe()

    def _taken(self, stamp_ns: int) -> bool:
        return self._progress_ns is not None and self._progress_ns >= stamp_ns

    def _wait_for(self, stamp_ns: int, stop: threading.Event) -> None:
        waited_since = time.monotonic()
        while not stop.is_set():
            with self._changed:
                if self._taken(stamp_ns) or (self._changed.wait(PROGRESS_POLL_S) and self._taken(stamp_ns)):
                    return
            self._ensure_subscribed()
            if self.warn is not None and time.monotonic() - waited_since > PROGRESS_STALL_S:
                self.warn(self._stall_message())
                waited_since = math.inf

    def _stall_message(self) -> str:
        if not self._subscribed:
            return (f"warning: nothing publishes on {self.topic} yet after {PROGRESS_STALL_S:g} s (the consumer "
                    "reports what it took there: inssim_ros.ros.api.report_progress); waiting")
        return (f"warning: no progress on {self.topic} for {PROGRESS_STALL_S:g} s (is the consumer still taking "
                "the data? a publisher created after the data began must be transient local, as report_progress's "
                "is); waiting")

    def before(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Wait until the epoch is within the lead of the consumer's progress (the first lead goes at once)."""
        if self.first_stamp_ns is None:
            self.first_stamp_ns = epoch.stamp_ns
            self._ensure_subscribed()
        if epoch.stamp_ns - self.first_stamp_ns >= self.lead_ns:
            self._wait_for(epoch.stamp_ns - self.lead_ns, stop)

    def after(self, epoch: EpochMessages, stop: threading.Event) -> None:
        """Remember the last stamp published."""
        self.last_stamp_ns = epoch.stamp_ns

    def describe_end(self, start_ns: int) -> str:
        """What the consumer reported, for the node's summary line."""
        if self._progress_ns is None:
            return f"no progress was reported on {self.topic}"
        taken_s = (self._progress_ns - start_ns) * 1e-9
        last_s = ((self.last_stamp_ns or start_ns) - start_ns) * 1e-9
        return f"the consumer on {self.topic} reported taking up to {taken_s:.3f} s of {last_s:.3f} s"

    def finish(self, stop: threading.Event) -> None:
        """Wait until the consumer has taken the last epoch, or every sample is acknowledged (a consumer that
        reports every n-th sample never reports the last one unless it is an n-th), or a stop."""
        if self.last_stamp_ns is None:
            return
        while not stop.is_set():
            self._ensure_subscribed()
            with self._changed:
                if self._taken(self.last_stamp_ns):
                    return
            if all(publisher.wait_for_all_acked(Duration(seconds=PROGRESS_POLL_S))
                   for publisher in self.publishers.values()):
                return


def header_stamp_ns(payload: bytes) -> int:
    """The header stamp of a serialized message that starts with a ``std_msgs/Header`` (CDR, either byte order)."""
    order = "little" if payload[1] == 1 else "big"
    return (int.from_bytes(payload[4:8], order, signed=True) * 1_000_000_000
            + int.from_bytes(payload[8:12], order))
