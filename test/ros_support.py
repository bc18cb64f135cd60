"""Real rclpy over DDS for the tests: an isolated domain per test and a subscriber that keeps everything."""

from __future__ import annotations

import contextlib
import gc
import itertools
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import Header

# Each pytest-xdist worker (gw0 .. gw3) draws from its own block of domains, so two workers never share one.
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)
_WORKER_BLOCK = 50
_DOMAINS = itertools.count((os.getpid() * 7) % _WORKER_BLOCK)
TOPICS = {"imu": ("/imu/data_raw", Imu), "fix": ("/gnss/fix", NavSatFix),
          "vel": ("/gnss/vel", TwistWithCovarianceStamped), "truth": ("/ground_truth/odom", Odometry)}


@contextlib.contextmanager
def _collector_paused():
    """The cyclic garbage collector off (and what exists frozen) for the duration."""
    was_enabled = gc.isenabled()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def ros_environment() -> dict[str, str]:
    """A domain id no other test uses (1..100: a block of 50 per test worker) and discovery on this machine only."""
    domain = 1 + (_WORKER % 4) * _WORKER_BLOCK + next(_DOMAINS) % _WORKER_BLOCK  # domains 1 .. 200
    return {"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def stamp_ns(msg) -> int:
    """A message's header stamp in nanoseconds (a message, or its CDR bytes: the stamp opens the header)."""
    if isinstance(msg, bytes):
        return int.from_bytes(msg[4:8], "little", signed=True) * 1_000_000_000 + int.from_bytes(msg[8:12], "little")
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class Collector:
    """A node in its own context on the given domain, subscribed (reliable) to the simulator's topics;
    ``received[name]`` lists ``(receive_time_ns, message)`` (``raw``: the serialized bytes, not deserialized).

    ``depth``: the subscriptions' queue depth (deep by default: nothing can be overwritten). ``events``: rclpy's
    EventsExecutor (a C++ event loop, several times faster than the SingleThreadedExecutor). ``progress_topic``:
    after every ``progress_every``-th IMU message taken, publish its header there (what a filter does to let the
    simulator follow it: ``pace_topic``)."""

    def __init__(self, env: dict[str, str], *, topics: dict | None = None, clock: bool = False,
                 use_sim_time: bool = False, raw: bool = False, depth: int = 100_000, events: bool = False,
                 progress_topic: str | None = None, progress_every: int = 5) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
        self.context = Context()
        rclpy.init(context=self.context, domain_id=int(env["ROS_DOMAIN_ID"]))
        self.node = Node("collector", context=self.context,
                         parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=use_sim_time)])
        self.executor = (EventsExecutor(context=self.context) if events
                         else SingleThreadedExecutor(context=self.context))
        self.executor.add_node(self.node)
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth, reliability=QoSReliabilityPolicy.RELIABLE)
        self.received: dict[str, list] = {}
        self.sim_times: list[int] = []
        self.raw = raw
        self.progress = None if progress_topic is None else self.node.create_publisher(Header, progress_topic, qos)
        self.progress_every = progress_every
        for name, (topic, kind) in (topics or TOPICS).items():
            self.received[name] = []
            self.node.create_subscription(kind, topic, self._keeper(name), qos, raw=raw)
        if clock:
            self.received["clock"] = []
            self.node.create_subscription(Clock, "/clock", self._keeper("clock"), qos)

    def _keeper(self, name: str):
        def keep(msg) -> None:
            self.received[name].append((time.time_ns(), msg))
            if name == "imu":
                self.sim_times.append(self.node.get_clock().now().nanoseconds)
                if self.progress is not None and len(self.received["imu"]) % self.progress_every == 0:
                    stamp = stamp_ns(msg)
                    header = Header()
                    header.stamp.sec, header.stamp.nanosec = divmod(stamp, 1_000_000_000)
                    self.progress.publish(header)
        return keep

    def spin_until(self, done, timeout_s: float) -> None:
        """Spin until ``done()`` or the timeout (without the cyclic garbage collector: a full collection over the
        messages kept pauses a keep-last subscriber long enough to overrun its queue, which is the subscriber's
        failing, not the publisher's)."""
        deadline = time.monotonic() + timeout_s
        with _collector_paused():
            while not done() and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.02)

    def drain(self, quiet_s: float = 0.5) -> None:
        """Spin until nothing has arrived for ``quiet_s``."""
        last = sum(map(len, self.received.values()))
        quiet_since = time.monotonic()
        with _collector_paused():
            while time.monotonic() - quiet_since < quiet_s:
                self.executor.spin_once(timeout_sec=0.02)
                count = sum(map(len, self.received.values()))
                if count != last:
                    last, quiet_since = count, time.monotonic()

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


PEER_SCRIPT = Path(__file__).with_name("live_peer.py")


def drive_scenario(seconds: int) -> str:
    """``seconds`` of straight driving at 5 m/s: a 200 Hz STIM300 and a 10 Hz mid-grade receiver without outage (a
    fix and a velocity every 20 epochs): the live delivery tests' and benchmark's run."""
    return f"""\
seed: 4
initial: {{lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 5.0, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}}
imu: {{rate_hz: 200, grade: stim300}}
gnss: {{grade: mid, rate_hz: 10, lever_arm_m: [0.8, 0.0, -1.2]}}
motion:
  - [1, {seconds}, 0, 0]
"""


class PeerProcess:
    """``test/live_peer.py`` in its own process (a user's subscriber): entering starts it and waits for its
    ``ready`` line; :meth:`result` waits for it to end (the simulator's run over) and returns its summary."""

    def __init__(self, env: dict[str, str], *arguments: str) -> None:
        self.env = {**os.environ, **env}
        self.command = [sys.executable, str(PEER_SCRIPT), *arguments]
        self.process: subprocess.Popen | None = None

    def __enter__(self) -> PeerProcess:
        self.process = subprocess.Popen(self.command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                        env=self.env)
        line = self.process.stdout.readline()
        if line.strip() != "ready":
            self.process.kill()
            raise RuntimeError(f"live_peer did not start: {line}{self.process.communicate()[1]}")
        return self

    def result(self, timeout_s: float = 120.0) -> dict:
        """The peer's summary (:mod:`live_peer`), once it has ended."""
        stdout, stderr = self.process.communicate(timeout=timeout_s)
        assert self.process.returncode == 0, stderr
        return json.loads(stdout.strip().splitlines()[-1])

    def __exit__(self, *exc_info: object) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()
