"""``inssim_node``: the simulator publishing in real time over DDS (SPEC section 7).

    inssim_node [--ros-args -p scenario:=FILE -p realtime_factor:=1.0 ... | --params-file FILE]

A publishing thread walks the sample stream epoch by epoch: it sleeps until each epoch's scheduled
wall time (``start + k / (rate * realtime_factor)``), publishes ``/clock`` (when asked) and then the
epoch's messages, and builds the next epoch's messages while it waits. Every sample is published once,
in order, stamped on the exact grid; when it falls behind it publishes the backlog without sleeping
(and says so); with ``realtime_factor: 0`` it publishes as fast as the subscribers acknowledge. The
executor thread serves the node's parameters and services. At the end: a summary line, exit 0.
"""

from __future__ import annotations

import gc
import importlib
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
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    NameValidationException,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from inssim_ros.core.prefetch import prefetch
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.scenario.fields import ScenarioError, read_yaml_file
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
from inssim_ros.ros.pacing import (
    AcknowledgedPacer,
    PaceMode,
    ProgressPacer,
    RealTimePacer,
    WindowPlan,
    header_stamp_ns,
    pace_mode,
    plan_windows,
)
from inssim_ros.ros.transforms import TF_STATIC_TOPIC, TF_TOPIC, static_transforms, tf_message_payload

NODE_NAME = "inssim_node"
LIVE_CHUNK_SIZE = 256  # epochs per computed chunk: small, so the first sample goes out quickly
SUBSCRIBER_SETTLE_S = 0.5  # after the IMU topic has its subscribers, let the other topics' match too
SUBSCRIBER_SETTLE_MAX_S = 10.0
DIAGNOSTICS_PERIOD_S = 1.0
GIL_SWITCH_INTERVAL_S = 0.0001  # so the publishing thread gets the interpreter within 0.1 ms of waking
# The first stdout line starts with "inssim_node: publishing", once the kernels are loaded (the Python API and the
# tests wait for it); before it a signal ends the process at once, after it the node stops cleanly.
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


@dataclass(frozen=True)
class ParameterSpec:
    """A node parameter: default, description, and range for numbers."""

    default: object
    description: str
    range: tuple[float, float] | None = None


PARAMETERS: dict[str, ParameterSpec] = {
    "scenario": ParameterSpec("", "scenario YAML file (empty: the packaged default scenario)"),
    "seed": ParameterSpec(-1, "random seed (-1: the scenario's seed)", (-1, 2**31 - 1)),
    "realtime_factor": ParameterSpec(1.0, "simulated seconds per wall second (0: as fast as subscribers allow)",
                                     (0.0, 1000.0)),
    "publish_clock": ParameterSpec(False, "publish /clock (before the data it covers)"),
    "start_time": ParameterSpec(-1.0, "stamp of t = 0 in seconds since 1970 (negative: the wall clock at start)",
                                (-1.0, 4.0e9)),
    "truth_rate_hz": ParameterSpec(0.0, "ground-truth odometry rate, dividing the IMU rate (0: the IMU rate)",
                                   (0.0, 10000.0)),
    "publish_orientation": ParameterSpec(False, "fill the Imu orientation with the true attitude (topic imu/data)"),
    "wait_for_subscribers": ParameterSpec(0, "start once this many subscriptions exist on the IMU topic", (0, 1000)),
    "loop": ParameterSpec(False, "start the scenario again at its end (stamps keep increasing)"),
    "qos_depth": ParameterSpec(100, "publisher history depth (reliable, keep last; realtime_factor 0 sets its own)",
                               (1, 100000)),
    "ack_window": ParameterSpec(5, "realtime_factor 0: epochs published between waits for the subscribers' "
                                "acknowledgements (or ahead of pace_topic); at most half the subscribers' queue depth "
                                "(ROS's default: 10)", (1, 10000)),
    "pace_topic": ParameterSpec("", "realtime_factor 0: follow the consumer's progress, the header stamps it "
                                "publishes on this topic (any stamped message), instead of acknowledgements"),
    "imu_topic": ParameterSpec("", "IMU topic (empty: imu/data_raw, or imu/data with orientation)"),
    "gnss_fix_topic": ParameterSpec(DEFAULT_TOPICS[Topic.GNSS_FIX], "NavSatFix topic"),
    "gnss_velocity_topic": ParameterSpec(DEFAULT_TOPICS[Topic.GNSS_VELOCITY], "GNSS velocity topic (only with a fix)"),
    "gnss_velocity_frame": ParameterSpec(VelocityFrame.ENU.value, "GNSS velocity frame: enu (ENU components, frame "
                                         "id enu_frame) or body (the antenna velocity in base_frame, FLU)"),
    "gnss_heading_topic": ParameterSpec(DEFAULT_TOPICS[Topic.GNSS_HEADING], "dual-antenna heading (Imu, orientation "
                                        "only; only with a fix and a gnss.heading block)"),
    "odometer_topic": ParameterSpec(DEFAULT_TOPICS[Topic.ODOMETER], "wheel odometer Odometry (with an odometer block)"),
    "barometer_topic": ParameterSpec(DEFAULT_TOPICS[Topic.BAROMETER], "FluidPressure (with a barometer block)"),
    "magnetometer_topic": ParameterSpec(DEFAULT_TOPICS[Topic.MAGNETOMETER],
                                        "MagneticField (with a magnetometer block)"),
    "truth_topic": ParameterSpec(DEFAULT_TOPICS[Topic.TRUTH], "ground-truth Odometry topic"),
    "publish_tf": ParameterSpec(False, "publish the truth's map -> base_link on /tf (base_link -> imu_link, gnss_link "
                                "are always on /tf_static)"),
    "tf_rate_hz": ParameterSpec(0.0, "rate of /tf, dividing the IMU rate (0: the truth rate)", (0.0, 10000.0)),
    "imu_frame": ParameterSpec("imu_link", "frame id of the Imu messages"),
    "gnss_frame": ParameterSpec("gnss_link", "frame id of the GNSS messages"),
    "map_frame": ParameterSpec("map", "frame id of the truth pose"),
    "base_frame": ParameterSpec("base_link", "child frame id of the truth (the vehicle)"),
    "enu_frame": ParameterSpec("enu", "frame id of the ENU GNSS velocity (world-fixed axes, not rotated by filters)"),
    "odom_frame": ParameterSpec("odom", "frame id of the wheel odometer's Odometry"),
    "wheel_frame": ParameterSpec("wheel_link", "child frame id of the wheel odometer (the contact point)"),
    "heading_frame": ParameterSpec("gnss_heading_link", "frame id of the heading (x along the antenna baseline)"),
}
_TYPE_NAMES = {bool: "true or false", int: "an integer", float: "a double (with a decimal point)", str: "a string"}
BUILT_IN_PARAMETERS = ("use_sim_time", "start_type_description_service")
QOS_OVERRIDE_PREFIX = "qos_overrides."
FRAME_PARAMETERS = ("imu_frame", "gnss_frame", "map_frame", "base_frame", "enu_frame", "odom_frame", "wheel_frame",
                    "heading_frame")
# Progress messages that are themselves a stamp (serialized, they begin with a builtin_interfaces/Time).
STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time", "rosgraph_msgs/msg/Clock")
PARAMETERS_KEY = "ros__parameters"


def _data_qos(depth: int, *, keep_all: bool = False) -> QoSProfile:
    """Reliable, keep last ``depth`` (or keep all), volatile: the data topics' offered QoS (overridable per topic)."""
    history = QoSHistoryPolicy.KEEP_ALL if keep_all else QoSHistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=depth, reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)


def _descriptor(name: str, spec: ParameterSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(name=name, description=spec.description, read_only=True)
    if spec.range is not None and isinstance(spec.default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                              to_value=float(spec.range[1]))]
    elif spec.range is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(spec.range[0]), to_value=int(spec.range[1]))]
    return descriptor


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
        values = self._declare_all()
        self._check_unknown_overrides(shared_parameters or {})
        self.realtime_factor = float(values["realtime_factor"])
        self.publish_clock = bool(values["publish_clock"])
        self.loop = bool(values["loop"])
        self.wait_for_subscribers = int(values["wait_for_subscribers"])
        self.start_time_s = float(values["start_time"])
        scenario_path = Path(values["scenario"]) if values["scenario"] else default_scenario()
        for name in FRAME_PARAMETERS:
            _check_frame_id(name, values[name])
        conventions = {f.value: f for f in VelocityFrame}
        if values["gnss_velocity_frame"] not in conventions:
            raise ConfigurationError(f"parameter gnss_velocity_frame: {values['gnss_velocity_frame']!r} is not one of "
                                     f"{', '.join(conventions)}", parameter="gnss_velocity_frame")
        self.velocity_frame = conventions[values["gnss_velocity_frame"]]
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
        mode = pace_mode(self.realtime_factor, self.pace_topic)
        acknowledged, progress = mode is PaceMode.ACKNOWLEDGED, mode is PaceMode.CONSUMER_PROGRESS
        overriding = QoSOverridingOptions.with_default_policies()
        # A profile per publisher: rclpy applies qos_overrides.* to the profile object it is given, in place.
        self.publishers_by_topic = {}
        message_types = {**MESSAGE_TYPES, Topic.TF: _tf_message_type()}
        for topic, name in self.topic_names.items():
            depth = self.window_plan.depths[topic] if acknowledged else int(values["qos_depth"])
            try:
                self.publishers_by_topic[topic] = self.create_publisher(
                    message_types[topic], name, _data_qos(depth, keep_all=progress), qos_overriding_options=overriding)
            except NameValidationException as exc:
                parameter = "imu_topic" if topic is Topic.IMU else TOPIC_PARAMETERS[topic]
                raise ConfigurationError(f"parameter {parameter}: {name!r} is not a valid ROS topic name "
                                         f"({str(exc).splitlines()[0].split(': ', 1)[-1]})",
                                         parameter=parameter) from None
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
        self.clock_publisher = self.create_publisher(Clock, "/clock", 10) if self.publish_clock else None
        # tf2's static broadcaster QoS: reliable, transient local, keep last 1 (late listeners get it).
        self.tf_static_publisher = self.create_publisher(
            message_types[Topic.TF], TF_STATIC_TOPIC,
            QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                       durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
        self._progress_pacer = ProgressPacer(lead_ns=round(self.window_plan.window * 1e9 / scenario.imu_rate_hz),
                                             publishers=self.publishers_by_topic, warn=self.get_logger().warning)
        self._progress_subscription = None
        self.finished = threading.Event()
        self.ready = threading.Event()  # the kernels are loaded: from here a stop is clean at any moment
        self._stop = threading.Event()
        self.stats = PublishStats(counts={topic: 0 for topic in self.topic_names}, lateness=LatenessHistogram())
        self.health = Health(pacing=self._pacing_description().strip(" ()") or "real time",
                             gnss="none" if scenario.gnss is None else "fix")
        self._active_pacer: RealTimePacer | AcknowledgedPacer | ProgressPacer | None = None
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self.error: BaseException | None = None
        self.recorder = None  # a TopicRecorder, from create_simulator_node(record=...)
        self._thread = threading.Thread(target=self._run, name="inssim-publisher", daemon=True)

    # ------------------------------------------------------------------ parameters
    def _declare_all(self) -> dict:
        values = {}
        for name, spec in PARAMETERS.items():
            try:
                values[name] = self.declare_parameter(name, spec.default, _descriptor(name, spec)).value
            except InvalidParameterTypeException:
                expected = _TYPE_NAMES[type(spec.default)]
                raise ConfigurationError(f"parameter {name}: expected {expected} ({spec.description})",
                                         parameter=name) from None
            except InvalidParameterValueException:
                low, high = spec.range
                raise ConfigurationError(f"parameter {name}: must be within [{low:g}, {high:g}] "
                                         f"({spec.description})", parameter=name) from None
        return values

    def _check_unknown_overrides(self, shared_parameters: Mapping[str, str]) -> None:
        """Overrides from --ros-args / --params-file that name no parameter of this node: an error, unless they come
        only from a section for every node (``/**``) of a shared parameter file (``shared_parameters``: name ->
        file), which other nodes' keys share by convention; those are ignored with one info line."""
        # rclpy keeps the command-line and params-file overrides here; it has no public accessor.
        overrides = getattr(self, "_parameter_overrides", {})
        unknown = sorted(name for name in overrides if name not in PARAMETERS and name not in BUILT_IN_PARAMETERS
                         and not name.startswith(QOS_OVERRIDE_PREFIX))
        foreign = [name for name in unknown if name in shared_parameters]
        unknown = [name for name in unknown if name not in shared_parameters]
        if unknown:
            raise ConfigurationError(f"unknown parameter {', '.join(unknown)} (accepted: {', '.join(PARAMETERS)})",
                                     parameter=unknown[0])
        if foreign:
            files = ", ".join(sorted({shared_parameters[name] for name in foreign}))
            self.get_logger().info(f"ignoring {', '.join(foreign)} from the /** section of {files}: not parameters "
                                   f"of {NODE_NAME}")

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
        return (f"{NODE_NAME}: {READY_LINE} {self.stream.scenario.name} ({self.scenario_path}), seed "
                f"{self.stream.seed}, IMU {self.stream.imu_rate_hz:g} Hz x realtime {self.realtime_factor:g}"
                f"{self._pacing_description()}: {topics}{clock}")

    def _pacing_description(self) -> str:
        mode = pace_mode(self.realtime_factor, self.pace_topic)
        return {PaceMode.REAL_TIME: "",
                PaceMode.ACKNOWLEDGED: f" (acknowledged windows of {self.window_plan.window} epochs)",
                PaceMode.CONSUMER_PROGRESS: f" ({self.window_plan.window} epochs ahead of {self.pace_topic})"}[mode]

    def _publish_diagnostics(self) -> None:
        """The timer's callback (executor thread): /diagnostics from what the publishing thread reports."""
        health = self.health
        health.counts = {topic.value: count for topic, count in self.stats.counts.items()}
        if isinstance(self._active_pacer, AcknowledgedPacer):
            health.ack_waits, health.ack_timeouts = self._active_pacer.waits, self._active_pacer.timeouts
        self.diagnostics_publisher.publish(diagnostic_array(
            health, hardware_id=self.stream.scenario.name, stamp=self.get_clock().now().to_msg(),
            real_time=pace_mode(self.realtime_factor, self.pace_topic) is PaceMode.REAL_TIME))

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

    def _check_subscriber_depths(self) -> None:
        """Warn about a keep-last subscriber whose queue holds less than two windows of this node's samples (the
        margin that lets it take a window while the next is acknowledged)."""
        if pace_mode(self.realtime_factor, self.pace_topic) is PaceMode.REAL_TIME:
            return
        for topic, name in self.topic_names.items():
            window_samples = self.window_plan.depths[topic]
            for info in self.get_subscriptions_info_by_topic(self.resolve_topic_name(name)):
                qos = info.qos_profile
                if qos.history == QoSHistoryPolicy.KEEP_LAST and qos.depth < 2 * window_samples:
                    self.get_logger().warning(
                        f"{info.node_name} keeps only {qos.depth} samples of {name}, less than two windows of "
                        f"{window_samples}: if it falls behind it loses samples (set ack_window to at most half "
                        "its depth)")

    def _follow_progress(self) -> None:
        """Subscribe to the consumer's progress topic once it has a publisher (its type read from the graph)."""
        topic = self.resolve_topic_name(self.pace_topic)
        while not self._stop.is_set():
            types = dict(self.get_topic_names_and_types()).get(topic)
            if types and self.count_publishers(topic) > 0:
                break
            time.sleep(0.05)
        else:
            return
        package, _, name = types[0].partition("/msg/")
        message_type = getattr(importlib.import_module(f"{package}.msg"), name)
        first_field = next(iter(message_type.get_fields_and_field_types().items()), (None, None))
        if types[0] not in STAMP_TYPES and first_field != ("header", "std_msgs/Header"):
            raise ConfigurationError(f"parameter pace_topic: {topic} carries {types[0]}, which does not begin with "
                                     "a stamp (a std_msgs/Header first, or a Header, Time or Clock)",
                                     parameter="pace_topic")
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=10, reliability=QoSReliabilityPolicy.RELIABLE)
        self._progress_subscription = self.create_subscription(
            message_type, topic, lambda payload: self._progress_pacer.progress(header_stamp_ns(payload)), qos,
            raw=True)
        # Matched before the first epoch goes out: the consumer reports progress only on data, so a report it sends
        # before the match would be lost and both sides would wait for each other.
        while not self._stop.is_set() and self._progress_subscription.get_publisher_count() < 1:
            time.sleep(0.01)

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
        """Load the compiled kernels and build one epoch's messages, so the first samples go out on time."""
        chunk = next(self.stream.chunks(chunk_size=1))
        next(MessageFactory(self.stream, start_ns=0, **self._factory_args).epochs(chunk))

    def _run(self) -> None:
        try:
            self._warm_up()
            # Everything allocated so far (numba, rclpy, numpy: hundreds of thousands of objects) leaves the
            # cyclic collector's view, so its full collections no longer pause the publishing for milliseconds.
            gc.freeze()
            self.ready.set()
            self._wait_for_subscribers()
            if pace_mode(self.realtime_factor, self.pace_topic) is PaceMode.CONSUMER_PROGRESS:
                self._follow_progress()
            if self._stop.is_set():
                return
            self._check_subscriber_depths()
            wall_ns = time.time_ns()
            self._start_ns = wall_ns if self.start_time_s < 0 else round(self.start_time_s * 1e9)
            frames = self._factory_args["frames"]
            self.tf_static_publisher.publish(tf_message_payload(
                static_transforms(self.stream, frames), self._start_ns))
            wall, cpu = time.monotonic(), time.process_time()
            try:
                self._publish_all()
            finally:
                self.stats.wall_s, self.stats.cpu_s = time.monotonic() - wall, time.process_time() - cpu
        except BaseException as exc:  # reported by main(); the node must not hang
            self.error = exc
            self.health.state = "failed"
        finally:
            self.ready.set()
            self.finished.set()

    def _record_lateness(self, lateness_s: float) -> None:
        self.stats.lateness.add(lateness_s)
        self.health.recent_lateness_s.append(lateness_s)
        self.health.lag_s = max(lateness_s, 0.0)

    def _pacer(self) -> RealTimePacer | AcknowledgedPacer | ProgressPacer:
        mode = pace_mode(self.realtime_factor, self.pace_topic)
        if mode is PaceMode.REAL_TIME:
            return RealTimePacer(realtime_factor=self.realtime_factor, start_stamp_ns=self._start_ns,
                                 record=self._record_lateness, warn=self.get_logger().warning)
        if mode is PaceMode.ACKNOWLEDGED:
            return AcknowledgedPacer(publishers=self.publishers_by_topic, window=self.window_plan.window)
        return self._progress_pacer

    def _publish_all(self) -> None:
        stats, health = self.stats, self.health
        publishers = self.publishers_by_topic
        pacer = self._active_pacer = self._pacer()
        stop = self._stop
        gnss, rate = self.stream.gnss_model, self.stream.imu_rate_hz
        health.state = "publishing"
        for epoch_messages in self._passes():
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
        """One line: what was published, and how late it got at worst."""
        stats = self.stats
        counts = ", ".join(f"{count} {topic.value}" for topic, count in stats.counts.items())
        lag = ""
        if self.realtime_factor > 0:
            late = stats.lateness
            lag = (f"; lateness p50 {late.quantile_s(0.5) * 1e3:.2f} ms, p99 {late.quantile_s(0.99) * 1e3:.2f} ms, "
                   f"max {late.max_s * 1e3:.2f} ms")
        cpu = f"; cpu {stats.cpu_s:.2f} s in {stats.wall_s:.2f} s ({100 * stats.cpu_s / max(stats.wall_s, 1e-9):.0f}%)"
        return f"{NODE_NAME}: done: published {counts} messages in {stats.passes} pass(es){lag}{cpu}"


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




def _check_frame_id(parameter: str, frame_id: str) -> None:
    """A tf2 frame id: not empty, no whitespace, no leading slash (tf2 refuses or strips those)."""
    if not frame_id or frame_id.startswith("/") or any(c.isspace() for c in frame_id):
        raise ConfigurationError(f"parameter {parameter}: {frame_id!r} is not a frame id (tf2 needs a non-empty "
                                 "name without spaces or a leading '/')", parameter=parameter)


def _parameter_files(argv: list[str]) -> list[tuple[str, dict]]:
    """Every ``--params-file FILE`` after ``--ros-args``, read and checked to be shaped like a ROS 2 parameter file
    (``NODE: {ros__parameters: {...}}``) before rcl parses it (its errors do not name the file plainly)."""
    files = []
    in_ros_args = False
    for index, token in enumerate(argv):
        if token == "--ros-args":
            in_ros_args = True
        elif token == "--" and in_ros_args:
            in_ros_args = False
        elif in_ros_args and token == "--params-file":
            if index + 1 >= len(argv):
                raise ConfigurationError("--params-file: expected a file after it")
            path = argv[index + 1]
            try:
                data = read_yaml_file(path, what="parameter file")
            except ScenarioError as exc:
                raise ConfigurationError(str(exc)) from None
            sections = data.items() if isinstance(data, dict) else ()
            if not sections or not all(isinstance(body, dict) and isinstance(body.get(PARAMETERS_KEY), dict)
                                       for _, body in sections):
                raise ConfigurationError(f"{path}: not a ROS 2 parameter file (expected {NODE_NAME}: "
                                         f"{{{PARAMETERS_KEY}: {{name: value, ...}}}}, or /**: for every node)")
            files.append((path, data))
    return files


def _own_section(section: object) -> bool:
    """Whether a parameter-file section names this node (``inssim_node``, ``/inssim_node``, ``/**/inssim_node``)."""
    return str(section).lstrip("/").removeprefix("**/") == NODE_NAME


def shared_parameters(files: list[tuple[str, dict]]) -> dict[str, str]:
    """Keys set only in sections for every node (``/**``), never in a section naming this node: name -> file."""
    shared, own = {}, set()
    for path, data in files:
        for section, body in data.items():
            for name in body[PARAMETERS_KEY]:
                if _own_section(section):
                    own.add(name)
                elif str(section).strip("/") == "**":
                    shared.setdefault(name, path)
    return {name: path for name, path in shared.items() if name not in own}


def _set_in(files: list[tuple[str, dict]], parameter: str | None) -> str:
    """`` (set in FILE)`` for the last parameter file that sets ``parameter`` for this node, else nothing."""
    found = ""
    for path, data in files:
        for section, body in data.items():
            if (_own_section(section) or str(section).strip("/") == "**") and parameter in body[PARAMETERS_KEY]:
                found = f" (set in {path})"
    return found


def _ros_arguments_error(exc: Exception) -> str:
    """rcl's complaint about the command line, in one line."""
    text = " ".join(str(exc).split())
    if isinstance(exc, rclpy_implementation.UnknownROSArgsError):
        return f"--ros-args: unknown ROS arguments {text}"
    text = text.split(", at ")[0].removeprefix("Failed to parse ROS arguments: ")
    return f"--ros-args: {text}"


def main(args: list[str] | None = None) -> int:
    """Entry point (``inssim_node``, ``ros2 run inssim_ros inssim_node``); returns the exit status.

    Signals: :mod:`inssim_ros.process` installed the handlers before rclpy was imported; rclpy installs none
    (``SignalHandlerOptions.NO``). Until the kernels are loaded a signal ends the process at once (nothing
    published); afterwards the node finishes the current epoch, prints its summary and exits 130/143.
    """
    argv = sys.argv if args is None else args
    try:
        parameter_files = _parameter_files(argv)
        user_args = rclpy.utilities.remove_ros_args(argv)[1:]
    except ConfigurationError as exc:
        print(f"{NODE_NAME}: error: {exc}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    except (rclpy_implementation.RCLInvalidROSArgsError, rclpy_implementation.UnknownROSArgsError) as exc:
        print(f"{NODE_NAME}: error: {_ros_arguments_error(exc)}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    if any(arg in ("-h", "--help") for arg in user_args):
        print(f"usage: {NODE_NAME} [--ros-args -p name:=value ... --params-file FILE]\n")
        print(__doc__.strip())
        print("\nparameters:")
        for name, spec in PARAMETERS.items():
            print(f"  {name} (default {spec.default!r}): {spec.description}")
        return ExitStatus.OK
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    status = ExitStatus.OK
    try:
        node = SimulatorNode(shared_parameters=shared_parameters(parameter_files))
        for note in node.stream.notes():
            print(f"{NODE_NAME}: note: {note}", file=sys.stderr)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        node.start()
        while not node.ready.is_set():  # loading the kernels: a signal still ends the process at once
            executor.spin_once(timeout_sec=0.05)
        with working():
            print(node.describe(), flush=True)  # READY_LINE: from here on a signal stops the node cleanly
            while rclpy.ok() and not node.finished.is_set() and received_signal() is None:
                executor.spin_once(timeout_sec=0.05)
            signum = received_signal()
            if signum is not None:
                node.stop()
                print(f"{NODE_NAME}: interrupted by {signal_name(signum)}; "
                      f"{node.summary().split(': done: ')[1]}", flush=True)
                status = signal_status(signum)
            elif node.error is not None:
                raise node.error
            elif node.finished.is_set():
                print(node.summary(), flush=True)
    except ConfigurationError as exc:
        print(f"{NODE_NAME}: error: {exc}{_set_in(parameter_files, exc.parameter)}", file=sys.stderr)
        status = ExitStatus.BAD_INPUT
    except ExternalShutdownException:
        status = ExitStatus.INTERRUPTED
    except Exception as exc:  # a failure while publishing: one line, not a traceback
        print(f"{NODE_NAME}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        status = ExitStatus.RUNTIME_ERROR
    finally:
        if node is not None:
            node.stop()
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
