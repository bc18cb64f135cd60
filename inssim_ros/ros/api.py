"""Start the simulator from a Python script or a filter's test harness (no ``ros2 launch`` needed).

In-process, beside your own nodes::

    rclpy.init()
    node = create_simulator_node(scenario="my.yaml", realtime_factor=1.0)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node); executor.add_node(my_filter)
    node.start()
    while not node.finished.is_set():
        executor.spin_once(timeout_sec=0.1)

As a separate process that a ``with`` block starts and stops::

    with SimulatorProcess(scenario="my.yaml", wait_for_subscribers=1) as simulator:
        ...  # subscribe; the simulator starts once your IMU subscription is matched
        simulator.wait(timeout_s=60)   # or leave the block: SIGINT, then a clean exit

Evaluating a filter under test live: name its output topics in ``record`` (topic -> message type, one of
:data:`~inssim_ros.ros.estimates.ESTIMATE_TYPES`); they are recorded beside the truth, and at the end
``simulator.evaluation(topic)`` is the :class:`~inssim_ros.analysis.evaluation.Evaluation` of that topic
against the truth (``metrics(...)`` gives its figures)::

    with SimulatorProcess(scenario="my.yaml", wait_for_subscribers=1, realtime_factor=0.0,
                          record={"filter/odom": Odometry}) as simulator:
        simulator.wait(timeout_s=600)
    print(metrics(simulator.evaluation("filter/odom"))["all"])

In-process, a :class:`TopicRecorder` on any node does the same (``recorder.evaluation(topic)``).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import TracebackType

import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import NavSatFix

from inssim_ros.analysis.evaluation import Evaluation, evaluate
from inssim_ros.environment import provide_log_folder
from inssim_ros.ros.filter_node import NODE_NAME as FILTER_NODE_NAME
from inssim_ros.ros.filter_node import READY_LINE as FILTER_READY_LINE
from inssim_ros.ros.messages import DEFAULT_TOPICS, Topic
from inssim_ros.ros.node import NODE_NAME, READY_LINE, SimulatorNode
from inssim_ros.ros.node_process import CONSOLE_FORMAT, CONSOLE_FORMAT_VARIABLE, logged_line
from inssim_ros.ros.pacing import ACK_TIMEOUT_S
from inssim_ros.ros.progress import PROGRESS_TOPIC, report_progress

__all__ = ["PROGRESS_TOPIC", "ReferenceFilterProcess", "SimulatorProcess", "TopicRecorder", "create_simulator_node",
           "node_command", "report_progress"]

STARTUP_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 10.0


def create_simulator_node(*, context: Context | None = None, record: Mapping[str, type] | None = None,
                          **parameters: object) -> SimulatorNode:
    """A :class:`SimulatorNode` with these parameters (``rclpy.init()`` first; ``context`` as for any node);
    call ``start()`` to publish. Raises :class:`~inssim_ros.ros.node.ConfigurationError` for bad ones.

    ``record`` (topic -> message type): the node also records those topics and its own truth, in the executor
    it spins in; after the run ``node.recorder.evaluation(topic)`` evaluates one against the truth."""
    node = SimulatorNode(parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()],
                         context=context)
    if record:
        node.recorder = TopicRecorder(node, record, scenario=parameters.get("scenario") or None,
                                      start_time_ns=lambda: node.start_stamp_ns)
    return node


def _ros_value(value: object) -> str:
    """A parameter value as ``-p name:=value`` needs it (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def node_command(program: str = NODE_NAME, **parameters: object) -> list[str]:
    """The command line that runs ``program`` (``inssim_node``, ``inssim_filter_node``) with these parameters (this
    interpreter, no PATH needed)."""
    command = [sys.executable, "-m", "inssim_ros.process", program]
    if parameters:
        command.append("--ros-args")
        for name, value in parameters.items():
            command += ["-p", f"{name}:={_ros_value(value)}"]
    return command


RECORD_DEPTH = 100_000  # deep reliable queues: a recording loses nothing while it keeps up on average


def _message_type_name(message_type: type) -> str:
    """``pkg/msg/Name`` of a generated message class."""
    package = message_type.__module__.split(".")[0]
    return f"{package}/msg/{message_type.__name__}"


class TopicRecorder:
    """Records a filter's output topics and the simulator's truth and fixes on ``node``, and evaluates them.

    ``topics``: topic -> message class (nav_msgs/Odometry, geometry_msgs/PoseWithCovarianceStamped,
    PoseStamped or sensor_msgs/NavSatFix). ``scenario`` is the simulator's scenario file (its initial position
    is the ``map`` origin; its receiver gives the lever arm); ``start_time_ns`` the stamp of t = 0 (or a
    function giving it once the simulation has started).
    """

    def __init__(self, node: Node, topics: Mapping[str, type], *, scenario: str | Path | None,
                 start_time_ns: int | Callable[[], int],
                 truth_topic: str = DEFAULT_TOPICS[Topic.TRUTH],
                 fix_topic: str = DEFAULT_TOPICS[Topic.GNSS_FIX]) -> None:
        from inssim_ros.ros.estimates import ESTIMATE_TYPES

        self.node, self.scenario, self.start_time_ns = node, scenario, start_time_ns
        self.types = {topic: _message_type_name(kind) for topic, kind in topics.items()}
        for topic, name in self.types.items():
            if name not in ESTIMATE_TYPES:
                raise ValueError(f"record: {topic}: {name} is not a type the evaluation reads "
                                 f"({', '.join(ESTIMATE_TYPES)})")
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                         reliability=QoSReliabilityPolicy.RELIABLE)
        self.messages: dict[str, list] = {topic: [] for topic in (*topics, truth_topic, fix_topic)}
        self.truth_topic, self.fix_topic = truth_topic, fix_topic
        for topic, kind in {**topics, truth_topic: Odometry, fix_topic: NavSatFix}.items():
            node.create_subscription(kind, topic, self.messages[topic].append, qos)

    def evaluation(self, topic: str, *, lever_arm_v_m=None, point: str = "imu") -> Evaluation:
        """The recorded ``topic`` against the recorded truth (:func:`~inssim_ros.analysis.evaluation.evaluate`)."""
        from inssim_ros.core.run_record import run_description
        from inssim_ros.core.sample_stream import SampleStream
        from inssim_ros.core.scenario.scenario import load_scenario
        from inssim_ros.paths import default_scenario
        from inssim_ros.ros.estimates import estimate_from_messages, truth_from_messages

        stream = SampleStream(load_scenario(self.scenario or default_scenario()))
        start = stream.truth.initial
        start_ns = self.start_time_ns() if callable(self.start_time_ns) else self.start_time_ns
        origin = (start.lat_rad, start.lon_rad, start.height_m)  # the map frame's origin: the scenario's start
        truth = truth_from_messages(self.messages[self.truth_topic], self.messages[self.fix_topic],
                                    source=f"recorded {self.truth_topic}", run=run_description(stream),
                                    start_ns=start_ns, map_origin=origin)
        if not self.messages[topic]:
            raise ValueError(f"nothing was recorded on {topic}")
        estimate = estimate_from_messages(self.types[topic], self.messages[topic], truth).track
        return evaluate(truth, estimate, lever_arm_v_m=lever_arm_v_m, point=point)


class _RecordingThread:
    """A :class:`TopicRecorder` on its own node, context and spinning thread (domain from the environment)."""

    def __init__(self, topics: Mapping[str, type], *, env: Mapping[str, str], scenario, start_time_ns: int) -> None:
        self.context = Context()
        domain = env.get("ROS_DOMAIN_ID")
        provide_log_folder()  # rclpy.init needs one: without HOME (cron, systemd, env -i), inssim_ros.environment
        rclpy.init(context=self.context, **({} if domain is None else {"domain_id": int(domain)}))
        self.node = Node("inssim_recorder", context=self.context)
        self.recorder = TopicRecorder(self.node, topics, scenario=scenario, start_time_ns=start_time_ns)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self.closed = False
        self._thread = threading.Thread(target=self._spin, name="inssim-recorder", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def drain(self, quiet_s: float = 1.0, timeout_s: float = 30.0) -> None:
        """Take everything that has arrived: stop the spinning thread, then spin here until a wait of ``quiet_s``
        brings nothing (a sample already delivered is taken however busy the machine; ``timeout_s`` bounds a
        publisher that never stops)."""
        if self.closed:
            return
        self._stop.set()
        self._thread.join()
        messages = self.recorder.messages
        begun = time.monotonic()
        while time.monotonic() - begun < timeout_s:
            count = sum(map(len, messages.values()))
            self.executor.spin_once(timeout_sec=quiet_s)
            if sum(map(len, messages.values())) == count:
                return

    def close(self) -> None:
        """Stop spinning; destroy the node and the context (the recorded messages stay)."""
        if self.closed:
            return
        self.closed = True
        self._stop.set()
        self._thread.join()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class SimulatorProcess:
    """``inssim_node`` in a child process for the duration of a ``with`` block (:class:`ReferenceFilterProcess`:
    ``inssim_filter_node`` likewise).

    Entering starts it and waits until it says where it publishes; leaving stops it with SIGINT (then
    SIGKILL if it does not exit within :data:`STOP_TIMEOUT_S`). ``env`` adds environment variables
    (``ROS_DOMAIN_ID``, ...). ``output`` collects the lines it says (its logger's console lines, on stderr, and
    anything on stdout, in order; :attr:`stderr` is the same text); ``ready_time_ns`` is the wall time
    (``time.time_ns()``) at which its "publishing" line was read.

    ``record``: topics to record beside the simulation for :meth:`evaluation` (module docstring); the node is
    then given a ``start_time`` (now, unless one is given) so that the recording is dated.
    """

    PROGRAM = NODE_NAME
    READY_LINE = READY_LINE
    STOP_TIMEOUT_S = STOP_TIMEOUT_S

    def __init__(self, *, env: dict[str, str] | None = None, cwd: str | Path | None = None,
                 record: Mapping[str, type] | None = None, **parameters: object) -> None:
        self.record = dict(record or {})
        if self.record and float(parameters.get("start_time", -1.0)) < 0.0:
            parameters["start_time"] = float(math.floor(time.time()))
        self.start_time_ns = round(float(parameters.get("start_time", -1.0)) * 1e9)
        self.scenario = parameters.get("scenario") or None
        self._recording: _RecordingThread | None = None
        self.command = node_command(self.PROGRAM, **parameters)
        # Its lines are read here (the ready line, the summary): in the programs' own format, whatever the caller's.
        self.env = {**os.environ, **(env or {}), CONSOLE_FORMAT_VARIABLE: CONSOLE_FORMAT}
        self.cwd = cwd
        self.process: subprocess.Popen | None = None
        self.output: list[str] = []
        self._ready = threading.Event()
        self.ready_time_ns: int | None = None

    def __enter__(self) -> SimulatorProcess:
        if self.record:  # subscribed before the node exists, so the first messages are not missed
            self._recording = _RecordingThread(self.record, env=self.env, scenario=self.scenario,
                                               start_time_ns=self.start_time_ns)
        self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                        env=self.env, cwd=self.cwd)
        self._reader = threading.Thread(target=self._read_output, daemon=True)
        self._reader.start()
        started = time.monotonic()
        while not self._ready.wait(0.05):
            if self.process.poll() is not None:
                self.process.wait()
                self._reader.join()
                raise RuntimeError(f"{self.PROGRAM} exited with status {self.process.returncode} before it was ready: "
                                   f"{self.stderr.strip()}")
            if time.monotonic() - started > STARTUP_TIMEOUT_S:
                self.stop()
                raise TimeoutError(f"{self.PROGRAM} did not start within {STARTUP_TIMEOUT_S:g} s")
        return self

    @property
    def stderr(self) -> str:
        """What it has said so far (the lines of :attr:`output`)."""
        return "".join(f"{line}\n" for line in self.output)

    def _read_output(self) -> None:
        for line in self.process.stdout:
            self.output.append(line.rstrip("\n"))
            message = logged_line(line, self.PROGRAM)
            if not self._ready.is_set() and message is not None and message.startswith(self.READY_LINE):
                self.ready_time_ns = time.time_ns()
                self._ready.set()

    def wait(self, timeout_s: float | None = None) -> int:
        """Wait for the scenario to end (and for its last line to be read); the exit status."""
        status = self.process.wait(timeout_s)
        self._reader.join()
        return status

    def stop(self) -> int:
        """SIGINT, then SIGKILL after :data:`STOP_TIMEOUT_S`; the exit status."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(self.STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join()
        return self.process.returncode

    def evaluation(self, topic: str, *, lever_arm_v_m=None, point: str = "imu") -> Evaluation:
        """The recorded ``topic`` against the truth (after the run: waits until the recording is quiet)."""
        if self._recording is None or topic not in self.record:
            raise ValueError(f"{topic} was not recorded (give it in record=)")
        self._recording.drain()
        return self._recording.recorder.evaluation(topic, lever_arm_v_m=lever_arm_v_m, point=point)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()
        if self._recording is not None:
            self._recording.drain(quiet_s=0.5)
            self._recording.close()


class ReferenceFilterProcess(SimulatorProcess):
    """``inssim_filter_node`` (the reference filter, :mod:`inssim_ros.ros.filter_node`) in a child process for the
    duration of a ``with`` block; started before the simulator, it is the subscriber the simulator waits for."""

    PROGRAM = FILTER_NODE_NAME
    READY_LINE = FILTER_READY_LINE
    # Stopping, it filters what it holds and waits (up to the pacing's acknowledgement timeout) for its
    # subscribers to have every estimate: allow for that before SIGKILL.
    STOP_TIMEOUT_S = STOP_TIMEOUT_S + ACK_TIMEOUT_S
