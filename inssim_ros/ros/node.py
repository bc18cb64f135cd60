"""``inssim_node``: the simulator publishing in real time over DDS (SPEC section 7).

    inssim_node [--ros-args -p scenario:=FILE -p realtime_factor:=1.0 ... --params-file FILE ...]

A publishing thread walks the sample stream epoch by epoch and publishes each epoch's messages (and ``/clock``
first, when asked); a worker thread computes and serializes the next chunk meanwhile. Every sample is published
once, in order, stamped on the exact grid. What the node promises about delivery depends on the pace:

- ``realtime_factor > 0``: each epoch at its wall time ``start + k / (rate * realtime_factor)``; the schedule
  starts once the first chunk is built (so the first epoch is on time). Behind the schedule (a stall), the backlog
  goes out at twice the rate, at most 4 epochs back to back, until on time again: a subscriber that keeps up with
  the rate is never handed a burst. Lateness against the schedule is in the last line and on /diagnostics.
- ``realtime_factor: 0`` (acknowledged windows of ``ack_window`` epochs): each window waits until every matched
  subscriber has acknowledged it. DDS acknowledges a sample when it is in the subscriber's queue, not when the
  subscriber has taken it: lossless for a KEEP_ALL subscriber, and for a keep-last one that keeps up (depth at
  least twice the window: ROS's default 10 for windows of 5); a keep-last subscriber that falls further behind
  loses its oldest samples, which the node cannot see. About 4x real time at 200 Hz.
- ``realtime_factor: 0`` with ``pace_topic``: at most ``ack_window`` epochs ahead of the latest stamp the consumer
  reports there (``inssim_ros.ros.api.report_progress(node, message)`` in its callback), on every topic: lossless
  for that consumer however slow it is, given a queue that holds ``ack_window`` epochs of each topic it takes
  (depth 100 for the truth at the IMU rate with windows of 50), as fast as it takes the data. Other subscribers
  are not waited for (each drops what it falls behind; /diagnostics counts them).

Another node already publishing on the same sensor or truth topics (a second simulator) is refused at start,
unless ``allow_other_publishers``. Lines go through the node's rclpy logger (so also to /rosout and the ROS log
file), printed as ``inssim_node: ...`` on stderr. At the end: a summary line saying what was published and what
the node knows of its delivery, exit 0.

The command line is read before the node starts (:mod:`inssim_ros.ros.parameters`): an argument outside
``--ros-args``, a parameter it does not have, or a value of the wrong type, not finite, out of range, or not a
valid topic or frame name is refused with one line (exit 2), as is a parameter file that is not a ROS 2 one.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import itertools
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
import rclpy.utilities
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.exceptions import (
    NameValidationException,
)
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rosgraph_msgs.msg import Clock

from inssim_ros.core.prefetch import prefetch
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.core.sensors.gnss import epoch_timing
from inssim_ros.core.sensors.sampling import SensorTimingError, epoch_step
from inssim_ros.paths import default_scenario
from inssim_ros.process import ExitStatus, received_signal, signal_name, signal_status, working
from inssim_ros.ros.diagnostics import DIAGNOSTICS_TOPIC, Health, diagnostic_array
from inssim_ros.ros.messages import (
    AIDING_RATE_TOPICS,
    DEFAULT_TOPICS,
    IMU_TOPIC_ORIENTED,
    IMU_TOPIC_RAW,
    MESSAGE_TYPES,
    EpochMessages,
    FrameIds,
    MessageFactory,
    Topic,
    VelocityFrame,
    clock_payload,
    scenario_topics,
    truth_step,
)
from inssim_ros.ros.node_parameters import (
    ParameterError,
    check_overrides,
    declare_parameters,
    start_ros,
)
from inssim_ros.ros.pacing import (
    ACK_STALL_S,
    PROGRESS_HISTORY_WINDOWS,
    AcknowledgedPacer,
    PaceMode,
    ProgressPacer,
    RealTimePacer,
    WindowPlan,
    header_stamp_ns,
    pace_mode,
    plan_windows,
)
from inssim_ros.ros.parameters import SIMULATOR, ParameterSpec
from inssim_ros.ros.transforms import TF_STATIC_TOPIC, TF_TOPIC, static_transforms, tf_message_payload

NODE_NAME = "inssim_node"
LIVE_CHUNK_SIZE = 256  # epochs per computed chunk: small, so the first sample goes out quickly
# After the IMU topic has its subscribers: let the other topics' match too, and the subscribers' own side of the
# discovery end (matching the node's writers: a volatile reader gets nothing written before it). Measured under the
# test suite's load on 2 cores: a subscriber's side ended up to 0.8 s after the node's (0.5 s lost 20-67 epochs in
# 4 of 10 runs).
SUBSCRIBER_SETTLE_S = 1.5
SUBSCRIBER_SETTLE_MAX_S = 10.0
# Other publishers on the node's topics are looked for once discovery has settled: the node at least this old ...
DISCOVERY_MIN_S = 0.5
DISCOVERY_STABLE_S = 0.5  # ... and the graph unchanged for this long (looked at every DISCOVERY_POLL_S) ...
DISCOVERY_POLL_S = 0.05
DISCOVERY_MAX_S = 3.0  # ... or the node this old
# Real time: the schedule starts this far ahead, so that the first chunk is built before its first epoch is due.
SCHEDULE_LEAD_FACTOR = 3.0  # times the build time of a first chunk measured in the warm-up ...
SCHEDULE_LEAD_MIN_S = 0.05  # ... within these bounds
SCHEDULE_LEAD_MAX_S = 1.0
DIAGNOSTICS_PERIOD_S = 1.0
GIL_SWITCH_INTERVAL_S = 0.0001  # so the publishing thread gets the interpreter within 0.1 ms of waking
# The node logs "inssim_node: publishing ..." (stderr, inssim_ros.ros.node_process) once the kernels are loaded and no
# other node publishes on its topics (the Python API and the tests wait for it); before it a signal ends the process
# at once, after it the node stops cleanly.
READY_LINE = "publishing"

TOPIC_PARAMETERS = {Topic.IMU: "imu_topic", Topic.GNSS_FIX: "gnss_fix_topic",
                    Topic.GNSS_VELOCITY: "gnss_velocity_topic", Topic.GNSS_HEADING: "gnss_heading_topic",
                    Topic.ODOMETER: "odometer_topic", Topic.BAROMETER: "barometer_topic",
                    Topic.MAGNETOMETER: "magnetometer_topic", Topic.TRUTH: "truth_topic"}


class ConfigurationError(Exception):
    """A parameter or scenario the node cannot run with; the message says which and why (``parameter``: the
    parameter at fault, when one is)."""

    def __init__(self, message: str, *, parameter: str | None = None) -> None:
        super().__init__(message)
        self.parameter = parameter


PARAMETERS: dict[str, ParameterSpec] = dict(SIMULATOR.parameters)  # the table: inssim_ros.ros.parameters
# Progress messages that are themselves a stamp (serialized, they begin with a builtin_interfaces/Time).
STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time", "rosgraph_msgs/msg/Clock")


def _data_qos(depth: int) -> QoSProfile:
    """Reliable, keep last ``depth``, volatile: the data topics' offered QoS (overridable per topic)."""
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth, reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def _history_depth(mode: PaceMode, window_samples: int, qos_depth: int) -> int:
    """A data writer's history: in real time ``qos_depth``; acknowledged, exactly one window's samples (the
    heartbeat rule of :mod:`~inssim_ros.ros.pacing`); paced by progress, at least a few windows (what the consumer
    has not acknowledged yet is among them, and an unfollowed subscriber that falls further behind loses its
    oldest samples instead of blocking the writer: a keep-all writer would block, then fail to publish)."""
    return {PaceMode.REAL_TIME: qos_depth, PaceMode.ACKNOWLEDGED: window_samples,
            PaceMode.CONSUMER_PROGRESS: max(qos_depth, PROGRESS_HISTORY_WINDOWS * window_samples)}[mode]


class LatenessHistogram:
    """Lateness of the publishes against their scheduled wall times: 10 us bins to 1 s, in bounded memory."""

    BIN_S = 1e-5
    BINS = 100_000

    def __init__(self) -> None:
        self.counts = np.zeros(self.BINS + 1, dtype=np.int64)  # the last bin: 1 s or more
        self.max_s = 0.0

    def add(self, lateness_s: float) -> None:
        """Record one publish (early counts as on time)."""
        self.counts[min(int(max(lateness_s, 0.0) / self.BIN_S), self.BINS)] += 1
        self.max_s = max(self.max_s, lateness_s)

    def quantile_s(self, q: float) -> float:
        """Upper edge of the bin holding the q-quantile."""
        total = int(self.counts.sum())
        if total == 0:
            return 0.0
        index = int(np.searchsorted(np.cumsum(self.counts), q * total))
        return (index + 1) * self.BIN_S


@dataclass
class PublishStats:
    """What the publishing thread did: counts, lateness against the schedule, CPU and wall time."""

    counts: dict
    lateness: LatenessHistogram
    first_lateness_s: float | None = None
    passes: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0


class SimulatorNode(Node):
    """Publishes a scenario's IMU, GNSS, truth (and clock) in real time.

    Parameters are declared in ``__init__`` (:data:`PARAMETERS`); bad ones raise
    :class:`ConfigurationError`. Call :meth:`start` to begin publishing; :attr:`finished` is set at the end.
    """

    def __init__(self, *, node_name: str = NODE_NAME, parameter_overrides: list | None = None,
                 shared_parameters: Mapping[str, str] | None = None, **kwargs) -> None:
        super().__init__(node_name, parameter_overrides=parameter_overrides, **kwargs)
        self._created_monotonic = time.monotonic()
        self._graph_lock = threading.Lock()  # the discovery watch (:meth:`_observe_graph`) from two threads
        self._graph_snapshot: list[str] | None = None
        self._graph_changed_monotonic = self._created_monotonic
        values = self._declare_all()
        self._check_unknown_overrides(shared_parameters or {})
        self.realtime_factor = float(values["realtime_factor"])
        self.publish_clock = bool(values["publish_clock"])
        self.loop = bool(values["loop"])
        self.wait_for_subscribers = int(values["wait_for_subscribers"])
        self.start_time_s = float(values["start_time"])
        scenario_path = Path(values["scenario"]) if values["scenario"] else default_scenario()
        self.velocity_frame = VelocityFrame(values["gnss_velocity_frame"])  # one of them: checked by _declare_all
        try:
            scenario = load_scenario(scenario_path)
        except ScenarioError as exc:
            raise ConfigurationError(str(exc), parameter="scenario") from None
        try:
            truth_step(scenario.imu_rate_hz, float(values["truth_rate_hz"]))
        except ValueError as exc:
            raise ConfigurationError(f"parameter truth_rate_hz: {exc} ({scenario_path})",
                                     parameter="truth_rate_hz") from None
        self.scenario_path = scenario_path
        imu_topic = values["imu_topic"] or (IMU_TOPIC_ORIENTED if values["publish_orientation"] else IMU_TOPIC_RAW)
        present = set(scenario_topics(scenario))
        self.topic_names = {Topic.IMU: imu_topic, **{t: values[TOPIC_PARAMETERS[t]] for t in DEFAULT_TOPICS
                                                    if t in present}}
        self.pace_topic = str(values["pace_topic"])
        try:
            resolved_pace_topic = self.resolve_topic_name(self.pace_topic) if self.pace_topic else ""
        except (NameValidationException, rclpy_implementation.RCLError, ValueError) as exc:
            raise ConfigurationError(f"parameter pace_topic: {self.pace_topic!r} is not a valid ROS topic name "
                                     f"({str(exc).splitlines()[0].split(': ', 1)[-1]})",
                                     parameter="pace_topic") from None
        truth_rate = float(values["truth_rate_hz"])
        self.tf_rate_hz = (float(values["tf_rate_hz"]) or truth_rate) if values["publish_tf"] else None
        if self.tf_rate_hz is not None:
            try:
                truth_step(scenario.imu_rate_hz, self.tf_rate_hz)
            except ValueError as exc:
                raise ConfigurationError(f"parameter tf_rate_hz: {exc} ({scenario_path})", parameter="tf_rate_hz") \
                    from None
            self.topic_names[Topic.TF] = TF_TOPIC
        self.window_plan = _window_plan(scenario, int(values["ack_window"]), truth_rate, self.tf_rate_hz)
        self.mode = pace_mode(self.realtime_factor, self.pace_topic)
        self.allow_other_publishers = bool(values["allow_other_publishers"])
        overriding = QoSOverridingOptions.with_default_policies()
        # A profile per publisher: rclpy applies qos_overrides.* to the profile object it is given, in place.
        self.publishers_by_topic = {}
        message_types = {**MESSAGE_TYPES, Topic.TF: _tf_message_type()}
        for topic, name in self.topic_names.items():
            depth = _history_depth(self.mode, self.window_plan.depths[topic], int(values["qos_depth"]))
            try:
                self.publishers_by_topic[topic] = self.create_publisher(
                    message_types[topic], name, _data_qos(depth), qos_overriding_options=overriding)
            except NameValidationException as exc:
                parameter = "imu_topic" if topic is Topic.IMU else TOPIC_PARAMETERS[topic]
                raise ConfigurationError(f"parameter {parameter}: {name!r} is not a valid ROS topic name "
                                         f"({str(exc).splitlines()[0].split(': ', 1)[-1]})",
                                         parameter=parameter) from None
        self.clock_publisher = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        self._observe_graph()  # the first look at the graph, before the kernels load (the discovery watch)
        # Everything checked: now the stream (the first use of the compiled kernels).
        try:
            self.stream = SampleStream(scenario, seed=None if values["seed"] < 0 else int(values["seed"]))
        except SensorTimingError as exc:
            raise ConfigurationError(f"{scenario_path}: {exc.field}: {exc}", parameter="scenario") from None
        except ValueError as exc:
            raise ConfigurationError(f"{scenario_path}: {exc}", parameter="scenario") from None
        self._factory_args = {"truth_rate_hz": float(values["truth_rate_hz"]), "tf_rate_hz": self.tf_rate_hz,
                              "publish_orientation": bool(values["publish_orientation"]),
                              "frames": FrameIds(imu=values["imu_frame"], gnss=values["gnss_frame"],
                                                 map=values["map_frame"], base=values["base_frame"],
                                                 enu=values["enu_frame"], odom=values["odom_frame"],
                                                 wheel=values["wheel_frame"], heading=values["heading_frame"]),
                              "velocity_frame": self.velocity_frame}
        # tf2's static broadcaster QoS: reliable, transient local, keep last 1 (late listeners get it).
        self.tf_static_publisher = self.create_publisher(
            message_types[Topic.TF], TF_STATIC_TOPIC,
            QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                       durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
        self._progress_pacer = ProgressPacer(lead_ns=round(self.window_plan.window * 1e9 / scenario.imu_rate_hz),
                                             publishers=self.publishers_by_topic, warn=self.get_logger().warning,
                                             subscribe=self._subscribe_progress,
                                             topic=resolved_pace_topic)
        self._progress_subscription = None
        self._first_chunk_s = 0.0  # measured by the warm-up: how long the first chunk of messages takes to build
        self.finished = threading.Event()
        self.ready = threading.Event()  # the kernels are loaded: from here a stop is clean at any moment
        self._stop = threading.Event()
        self.stats = PublishStats(counts={topic: 0 for topic in self.topic_names}, lateness=LatenessHistogram())
        self.health = Health(pacing=self._pacing_description().strip(" ()") or "real time",
                             gnss="none" if scenario.gnss is None else "fix")
        self._active_pacer: RealTimePacer | AcknowledgedPacer | ProgressPacer | None = None
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._graph_timer = self.create_timer(DISCOVERY_POLL_S, self._observe_graph)
        self.error: BaseException | None = None
        self.recorder = None  # a TopicRecorder, from create_simulator_node(record=...)
        self._thread = threading.Thread(target=self._run, name="inssim-publisher", daemon=True)

    # ------------------------------------------------------------------ parameters
    def _declare_all(self) -> dict:
        """Declare every parameter, each value checked as the command line's are
        (:func:`~inssim_ros.ros.node_parameters.declare_parameters`), so that ``parameter_overrides`` given in a
        Python process are refused as they would be on the command line."""
        try:
            return declare_parameters(self, SIMULATOR)
        except ParameterError as exc:
            raise ConfigurationError(str(exc), parameter=exc.parameter) from None

    def _check_unknown_overrides(self, shared_parameters: Mapping[str, str]) -> None:
        """Overrides that name no parameter of this node: an error, unless only from a ``/**`` section of a shared
        parameter file (:func:`~inssim_ros.ros.node_parameters.check_overrides`)."""
        try:
            check_overrides(self, SIMULATOR, shared_parameters, self.get_logger().info)
        except ParameterError as exc:
            raise ConfigurationError(str(exc), parameter=exc.parameter) from None

    # ------------------------------------------------------------------ publishing
    def start(self) -> None:
        """Begin publishing (in the publishing thread)."""
        self._thread.start()

    def stop(self, timeout_s: float = 5.0) -> None:
        """Ask the publishing thread to stop after the current epoch, and wait for it."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    @property
    def start_stamp_ns(self) -> int:
        """The stamp of t = 0 (known once publishing has begun)."""
        return self._start_ns

    def describe(self) -> str:
        """Where the node publishes (one line)."""
        topics = ", ".join(f"{topic.value} on {self.resolve_topic_name(name)}" for topic, name in
                           self.topic_names.items())
        clock = "; /clock" if self.publish_clock else ""
        return (f"{READY_LINE} {self.stream.scenario.name} ({self.scenario_path}), seed "
                f"{self.stream.seed}, IMU {self.stream.imu_rate_hz:g} Hz x realtime {self.realtime_factor:g}"
                f"{self._pacing_description()}: {topics}{clock}")

    def _pacing_description(self) -> str:
        return {PaceMode.REAL_TIME: "",
                PaceMode.ACKNOWLEDGED: f" (acknowledged windows of {self.window_plan.window} epochs)",
                PaceMode.CONSUMER_PROGRESS: f" ({self.window_plan.window} epochs ahead of {self.pace_topic})"}[
                    self.mode]

    def _publish_diagnostics(self) -> None:
        """The timer's callback (executor thread): /diagnostics from what the publishing thread reports."""
        health = self.health
        health.counts = {topic.value: count for topic, count in self.stats.counts.items()}
        if isinstance(self._active_pacer, AcknowledgedPacer):
            health.ack_waits, health.ack_stalls = self._active_pacer.waits, self._active_pacer.stalls
        if self.mode is PaceMode.CONSUMER_PROGRESS:
            health.unpaced_subscribers = self._unpaced_subscribers()
        name = self.get_fully_qualified_name()
        self.diagnostics_publisher.publish(diagnostic_array(
            health, name=f"{name}: simulator", hardware_id=f"{self.stream.scenario.name} ({name})",
            stamp=self.get_clock().now().to_msg(), mode=self.mode))

    def _unpaced_subscribers(self) -> int:
        """Subscribers of the IMU topic besides the pace consumer (not waited for)."""
        return max(self.publishers_by_topic[Topic.IMU].get_subscription_count() - 1, 0)

    def _wait_for_subscribers(self) -> None:
        if self.wait_for_subscribers == 0:
            return
        self.health.state = "waiting for subscribers"
        imu = self.publishers_by_topic[Topic.IMU]
        while not self._stop.is_set() and imu.get_subscription_count() < self.wait_for_subscribers:
            time.sleep(0.01)
        # The other topics' subscriptions are discovered in the same exchange, usually at once: wait until every
        # subscription the graph knows on our topics is matched by our publisher, and nothing has changed for
        # SUBSCRIBER_SETTLE_S (a busy machine processes the exchange's endpoints one by one, seconds apart).
        counts, stable_since, begun = None, time.monotonic(), time.monotonic()
        while not self._stop.is_set() and time.monotonic() - begun < SUBSCRIBER_SETTLE_MAX_S:
            now_counts = [(p.get_subscription_count(), self.count_subscribers(p.topic_name))
                          for p in self.publishers_by_topic.values()]
            if now_counts != counts:
                counts, stable_since = now_counts, time.monotonic()
            elif (time.monotonic() - stable_since >= SUBSCRIBER_SETTLE_S
                  and all(matched >= known for matched, known in counts)):
                return
            time.sleep(0.01)

    def _other_publishers(self) -> list[str]:
        """``topic (node, ...)`` for each sensor, truth or clock topic another node publishes on as well (one of
        the publishers the graph lists is this node's own; /tf and /tf_static are shared by design)."""
        own = self.get_fully_qualified_name()
        publishers = {**{topic: p.topic_name for topic, p in self.publishers_by_topic.items() if topic is not Topic.TF},
                      **({"clock": self.clock_publisher.topic_name} if self.clock_publisher is not None else {})}
        found = []
        for name in publishers.values():
            nodes = [f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                     for info in self.get_publishers_info_by_topic(name)]
            if len(nodes) > 1:
                if own in nodes:
                    nodes.remove(own)
                else:  # this node under another name (remapped): any one entry is ours
                    nodes.pop()
                found.append(f"{name} ({', '.join(sorted(set(nodes)))})")
        return found

    def _observe_graph(self) -> None:
        """Note when the other publishers on this node's topics last changed: the discovery timer's callback from
        the node's creation on, and :meth:`_settled_graph`'s own poll. (Other nodes appearing do not count: a
        subscriber discovered late must not hold the start.)"""
        current = self._other_publishers()
        with self._graph_lock:
            if current != self._graph_snapshot:
                self._graph_snapshot, self._graph_changed_monotonic = current, time.monotonic()

    def _settled_graph(self) -> list[str]:
        """:meth:`_other_publishers` once discovery has settled: at least :data:`DISCOVERY_MIN_S` after the node was
        created, and those publishers unchanged for :data:`DISCOVERY_STABLE_S` (at most :data:`DISCOVERY_MAX_S` in
        all: a machine busy enough to take longer still gets its answer). The graph is watched from the node's creation
        (a timer), so the warm-up's time usually counts towards both."""
        while not self._stop.is_set():
            self._observe_graph()
            now = time.monotonic()
            with self._graph_lock:
                stable_s, snapshot = now - self._graph_changed_monotonic, self._graph_snapshot
            age = now - self._created_monotonic
            if age >= DISCOVERY_MAX_S or (age >= DISCOVERY_MIN_S and stable_s >= DISCOVERY_STABLE_S):
                break
            self._stop.wait(DISCOVERY_POLL_S)
        self._graph_timer.cancel()
        return snapshot or []

    def _check_other_publishers(self) -> None:
        """Refuse to publish where another node already does (a second simulator would mix its samples with the
        first's), unless ``allow_other_publishers`` (:meth:`_settled_graph`). Once publishing, the node does not look
        again: a simulator started beside it is the one that refuses (it finds this one within a fraction of a second,
        :mod:`~inssim_ros.ros.node_process`), and a publisher of another program announcing itself only every 3 s
        (Fast DDS's default) can be missed."""
        others = self._settled_graph()
        if not others:
            return
        if not self.allow_other_publishers:
            raise _other_publishers_error(others)
        self.get_logger().warning(f"warning: other nodes publish on {', '.join(others)} too (allow_other_publishers):"
                                  " their samples mix with this node's")


    def _check_subscriber_depths(self) -> None:
        """Warn about a keep-last subscriber whose queue holds less than two windows of this node's samples (the
        margin that lets it take a window while the next is acknowledged). Only subscribers in this process show
        their depth: DDS discovery does not carry it (the graph says history unknown, depth 0), which is said once."""
        if self.mode is PaceMode.REAL_TIME:
            return
        hidden = 0
        for topic, name in self.topic_names.items():
            window_samples = self.window_plan.depths[topic]
            for info in self.get_subscriptions_info_by_topic(self.resolve_topic_name(name)):
                qos = info.qos_profile
                if qos.history == QoSHistoryPolicy.KEEP_LAST and qos.depth >= 1:
                    if qos.depth < 2 * window_samples:
                        self.get_logger().warning(
                            f"warning: {info.node_name} keeps only {qos.depth} samples of {name}, less than two "
                            f"windows of {window_samples}: if it falls behind it loses samples (set ack_window to at "
                            "most half its depth)")
                elif qos.history != QoSHistoryPolicy.KEEP_ALL:
                    hidden += 1
        if hidden and self.mode is PaceMode.ACKNOWLEDGED:
            self.get_logger().info(
                f"note: the queue depth of subscribers in other processes is not visible here (DDS discovery does not "
                f"carry it): windows of {self.window_plan.window} epochs lose nothing for a KEEP_ALL subscriber, or "
                f"a keep-last one of depth {2 * self.window_plan.window} or more that keeps up")

    def _subscribe_progress(self) -> bool:
        """Subscribe to ``pace_topic`` once a publisher is on it, with its type, reliability and durability (a
        transient-local one, like report_progress's, hands over its latest report when matched); True once
        subscribed. Its type must begin with a stamp."""
        if self._progress_subscription is not None:
            return True
        topic = self._progress_pacer.topic
        publishers = self.get_publishers_info_by_topic(topic)
        if not publishers:
            return False
        type_name = publishers[0].topic_type
        package, _, name = type_name.partition("/msg/")
        message_type = getattr(importlib.import_module(f"{package}.msg"), name)
        first_field = next(iter(message_type.get_fields_and_field_types().items()), (None, None))
        if type_name not in STAMP_TYPES and first_field != ("header", "std_msgs/Header"):
            raise ConfigurationError(f"parameter pace_topic: {topic} carries {type_name}, which does not begin with "
                                     "a stamp (a std_msgs/Header first, or a Header, Time or Clock)",
                                     parameter="pace_topic")
        offered = [info.qos_profile for info in publishers]
        durability = (QoSDurabilityPolicy.TRANSIENT_LOCAL
                      if all(q.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for q in offered)
                      else QoSDurabilityPolicy.VOLATILE)
        reliability = (QoSReliabilityPolicy.RELIABLE if all(q.reliability == QoSReliabilityPolicy.RELIABLE
                                                            for q in offered) else QoSReliabilityPolicy.BEST_EFFORT)
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10, reliability=reliability, durability=durability)
        self._progress_subscription = self.create_subscription(
            message_type, topic, lambda payload: self._progress_pacer.progress(header_stamp_ns(payload)), qos,
            raw=True)
        return True

    def _chunks_of_messages(self) -> Iterator[list[EpochMessages]]:
        """Each chunk's serialized messages, pass after pass when looping (stamps continuing)."""
        start_ns = self._start_ns
        period_count = self.stream.truth.last_epoch
        while True:
            factory = MessageFactory(self.stream, start_ns=start_ns, **self._factory_args)
            for chunk in self.stream.chunks(chunk_size=LIVE_CHUNK_SIZE):
                yield list(factory.epochs(chunk))
            self.stats.passes += 1
            if not self.loop:
                return
            start_ns = factory.grid(period_count)

    def _passes(self) -> Iterator[EpochMessages]:
        """Every epoch's messages; computed and serialized a chunk ahead in a worker thread, so the publishing
        thread only sleeps and publishes."""
        for epochs in prefetch(self._chunks_of_messages()):
            yield from epochs

    def _warm_up(self) -> None:
        """Load the compiled kernels (a one-epoch chunk), then build a whole first chunk of messages, timed: the
        real-time schedule starts that long ahead (:meth:`_schedule_lead_s`), so the first epoch is on time."""
        for chunk_size in (1, LIVE_CHUNK_SIZE):
            begun = time.monotonic()
            with contextlib.closing(self.stream.chunks(chunk_size=chunk_size)) as chunks:
                for _ in MessageFactory(self.stream, start_ns=0, **self._factory_args).epochs(next(chunks)):
                    pass
            self._first_chunk_s = time.monotonic() - begun

    def _schedule_lead_s(self) -> float:
        """How far ahead of now the real-time schedule starts: a few times the first chunk's build time."""
        return min(max(SCHEDULE_LEAD_FACTOR * self._first_chunk_s, SCHEDULE_LEAD_MIN_S), SCHEDULE_LEAD_MAX_S)

    def _run(self) -> None:
        try:
            self._warm_up()
            # Everything allocated so far (numba, rclpy, numpy: hundreds of thousands of objects) leaves the
            # cyclic collector's view, so its full collections no longer pause the publishing for milliseconds.
            gc.freeze()
            self._check_other_publishers()
            self.ready.set()
            self._wait_for_subscribers()
            if self._stop.is_set():
                return
            self._check_subscriber_depths()
            lead_s = self._schedule_lead_s() if self.mode is PaceMode.REAL_TIME else 0.0
            wall_ns, monotonic = time.time_ns(), time.monotonic()  # one instant on both clocks
            self._start_ns = wall_ns + round(lead_s * 1e9) if self.start_time_s < 0 else round(self.start_time_s * 1e9)
            pacer = self._active_pacer = self._pacer()
            if isinstance(pacer, RealTimePacer):
                pacer.start(start_stamp_ns=self._start_ns, start_monotonic=monotonic + lead_s)
            epochs = self._passes()
            first = next(epochs, None)  # the first chunk, built within the lead
            frames = self._factory_args["frames"]
            self.tf_static_publisher.publish(tf_message_payload(
                static_transforms(self.stream, frames, enu_velocity=self.velocity_frame is VelocityFrame.ENU),
                self._start_ns))
            wall, cpu = time.monotonic(), time.process_time()
            try:
                self._publish_all(itertools.chain([first] if first is not None else [], epochs), pacer)
            finally:
                self.stats.wall_s, self.stats.cpu_s = time.monotonic() - wall, time.process_time() - cpu
                epochs.close()
        except BaseException as exc:  # reported by main(); the node must not hang
            self.error = exc
            self.health.state = "failed"
        finally:
            self.ready.set()
            self.finished.set()

    def _record_lateness(self, lateness_s: float) -> None:
        if self.stats.first_lateness_s is None:
            self.stats.first_lateness_s = lateness_s
        self.stats.lateness.add(lateness_s)
        self.health.recent_lateness_s.append(lateness_s)
        self.health.lag_s = max(lateness_s, 0.0)

    def _pacer(self) -> RealTimePacer | AcknowledgedPacer | ProgressPacer:
        if self.mode is PaceMode.REAL_TIME:
            return RealTimePacer(realtime_factor=self.realtime_factor, imu_rate_hz=self.stream.imu_rate_hz,
                                 record=self._record_lateness, warn=self.get_logger().warning,
                                 publishers=self.publishers_by_topic)
        if self.mode is PaceMode.ACKNOWLEDGED:
            return AcknowledgedPacer(publishers=self.publishers_by_topic, window=self.window_plan.window,
                                     warn=self.get_logger().warning)
        return self._progress_pacer

    def _publish_all(self, epochs: Iterator[EpochMessages],
                     pacer: RealTimePacer | AcknowledgedPacer | ProgressPacer) -> None:
        stats, health = self.stats, self.health
        publishers = self.publishers_by_topic
        stop = self._stop
        gnss, rate = self.stream.gnss_model, self.stream.imu_rate_hz
        health.state = "publishing"
        for epoch_messages in epochs:
            if stop.is_set():
                health.state = "stopped"
                return
            pacer.before(epoch_messages, stop)
            if self.clock_publisher is not None:
                self.clock_publisher.publish(clock_payload(epoch_messages.stamp_ns))
            scenario_time_s = epoch_messages.epoch / rate  # within the pass (loop: the scenario starts again)
            for topic, message in epoch_messages.messages:
                publishers[topic].publish(message)
                stats.counts[topic] += 1
                if topic is Topic.GNSS_FIX:
                    health.gnss = "outage" if gnss.in_outage(np.array([scenario_time_s]))[0] else "fix"
            pacer.after(epoch_messages, stop)
            health.scenario_time_s = scenario_time_s
        pacer.finish(stop)
        health.state = "finished"

    def summary(self) -> str:
        """One line: what was published, and what the node knows of its delivery (real time: how late it got)."""
        stats = self.stats
        counts = ", ".join(f"{count} {topic.value}" for topic, count in stats.counts.items())
        if self.mode is PaceMode.REAL_TIME:
            late = stats.lateness
            delivery = (f"; lateness p50 {late.quantile_s(0.5) * 1e3:.2f} ms, p99 {late.quantile_s(0.99) * 1e3:.2f} "
                        f"ms, max {late.max_s * 1e3:.2f} ms, first {(stats.first_lateness_s or 0.0) * 1e3:.2f} ms")
        elif self.mode is PaceMode.ACKNOWLEDGED:
            pacer = self._active_pacer
            stalls = pacer.stalls if isinstance(pacer, AcknowledgedPacer) else 0
            delivery = ("; every window acknowledged by the subscribers matched then (in their queues: a keep-last "
                        "queue not emptied in time drops its oldest)"
                        + (f"; {stalls} wait(s) over {ACK_STALL_S:g} s" if stalls else ""))
        else:
            delivery = f"; {self._progress_pacer.describe_end(self._start_ns)}"
            unpaced = self._unpaced_subscribers()
            if unpaced:
                delivery += f"; {unpaced} other IMU subscriber(s) not waited for (they drop what they fall behind)"
        cpu = f"; cpu {stats.cpu_s:.2f} s in {stats.wall_s:.2f} s ({100 * stats.cpu_s / max(stats.wall_s, 1e-9):.0f}%)"
        return f"done: published {counts} messages in {stats.passes} pass(es){delivery}{cpu}"


def _other_publishers_error(others: list[str]) -> ConfigurationError:
    """The one-line refusal for other publishers on the node's topics."""
    more = f" and {len(others) - 1} more topic(s)" if len(others) > 1 else ""
    return ConfigurationError(f"another node already publishes on {others[0]}{more}: stop it, or give this node other "
                              "topics or a namespace (-r __ns:=/sim2), or set allow_other_publishers",
                              parameter="allow_other_publishers")


def _tf_message_type() -> type:
    """``tf2_msgs/msg/TFMessage`` (built into .venv by ``make setup``; part of any ROS 2 install)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        raise ConfigurationError("the tf2_msgs message package is not installed (make setup builds it into .venv; "
                                 "with an apt-installed Jazzy it is ros-jazzy-tf2-msgs)") from None
    return TFMessage


def _window_plan(scenario, ack_window: int, truth_rate_hz: float, tf_rate_hz: float | None) -> WindowPlan:
    """The acknowledgement windows of a scenario's topics (:func:`~inssim_ros.ros.pacing.plan_windows`)."""
    regular = {Topic.IMU: 1, Topic.TRUTH: truth_step(scenario.imu_rate_hz, truth_rate_hz)}
    if tf_rate_hz is not None:
        regular[Topic.TF] = truth_step(scenario.imu_rate_hz, tf_rate_hz)
    for topic in AIDING_RATE_TOPICS:
        model = getattr(scenario, topic.value)
        if model is not None:
            regular[topic] = epoch_step(model.rate_hz, scenario.imu_rate_hz, field=f"{topic.value}.rate_hz")
    irregular = {}
    if scenario.gnss is not None:
        gnss_step, _ = epoch_timing(scenario.gnss, scenario.imu_rate_hz)
        irregular = {Topic.GNSS_FIX: gnss_step, Topic.GNSS_VELOCITY: gnss_step}
        if scenario.gnss.heading is not None:
            irregular[Topic.GNSS_HEADING] = gnss_step  # only with a fix
    return plan_windows(ack_window, regular, irregular)


def main(args: list[str] | None = None) -> int:
    """Entry point (``inssim_node``, ``ros2 run inssim_ros inssim_node``); returns the exit status.

    Signals: :mod:`inssim_ros.process` installed the handlers before rclpy was imported; rclpy installs none
    (``SignalHandlerOptions.NO``). Until the kernels are loaded a signal ends the process at once (nothing
    published); afterwards the node finishes the current epoch, prints its summary and exits 130/143.
    """
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    command = start_ros(SIMULATOR, NODE_NAME, sys.argv if args is None else args)
    if isinstance(command, int):
        return command
    logger = rclpy.logging.get_logger(NODE_NAME)  # until the node exists (then the node's, which reaches /rosout)
    node = None
    status = ExitStatus.OK
    try:
        node = SimulatorNode(shared_parameters=command.shared_parameters())
        logger = node.get_logger()
        for note in node.stream.notes():
            logger.info(f"note: {note}")
        # rclpy's EventsExecutor (a C++ event loop): the progress reports of a paced consumer (thousands a second)
        # cost the SingleThreadedExecutor a few hundred microseconds of Python each, which the publishing thread
        # would wait for (the interpreter lock).
        executor = EventsExecutor()
        executor.add_node(node)
        node.start()
        while not node.ready.is_set():  # loading the kernels: a signal still ends the process at once
            executor.spin_once(timeout_sec=0.05)
        if node.error is not None:
            raise node.error
        with working():
            logger.info(node.describe())  # READY_LINE: from here on a signal stops the node cleanly
            while rclpy.ok() and not node.finished.is_set() and received_signal() is None:
                executor.spin_once(timeout_sec=0.05)
            signum = received_signal()
            if signum is not None:
                node.stop()
                logger.info(f"interrupted by {signal_name(signum)}; {node.summary().removeprefix('done: ')}")
                status = signal_status(signum)
            elif node.error is not None:
                raise node.error
            elif node.finished.is_set():
                logger.info(node.summary())
    except ConfigurationError as exc:
        logger.error(f"error: {exc}{command.set_in(exc.parameter)}")
        status = ExitStatus.BAD_INPUT
    except ExternalShutdownException:
        status = ExitStatus.INTERRUPTED
    except Exception as exc:  # a failure while publishing: one line, not a traceback
        logger.error(f"error: {type(exc).__name__}: {exc}")
        status = ExitStatus.RUNTIME_ERROR
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
