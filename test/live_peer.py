"""A subscriber of the live node in its own process, as a user's filter or recorder would be.

    python test/live_peer.py --depth 10 [--keep-all] [--work-us 300] [--events] [--pace-topic /inssim/progress]

It subscribes (reliable) to the simulator's topics, prints ``ready`` once its subscriptions exist, and runs until
the simulator's IMU publisher has come and gone (the simulator's run ended) and nothing more arrives; then it
prints one JSON line: per topic the count, whether the stamps were strictly increasing, the first stamp, and
for the IMU the lateness of each sample at this process (wall time of the callback minus the header stamp:
meaningful when the stamps are the wall clock, ``start_time`` unset) as p50 / p99 / max and the first one's.
Used by the tests (counts and order) and by ``scripts/benchmark_live.py`` (the same figures, printed).
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import os
import time

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix

from inssim_ros.ros.api import report_progress

TOPICS = {"imu": ("/imu/data_raw", Imu), "fix": ("/gnss/fix", NavSatFix),
          "vel": ("/gnss/vel", TwistWithCovarianceStamped), "truth": ("/ground_truth/odom", Odometry)}
CHECK_PERIOD_S = 0.1
QUIET_S = 0.5  # after the simulator's publishers are gone: nothing more for this long ends the run


def stamp_ns(message) -> int:
    """The header stamp in nanoseconds."""
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def quantile(values: list[float], q: float) -> float:
    """The q-quantile (nearest rank) of a non-empty list."""
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


class Peer:
    """The subscriptions and what they received."""

    def __init__(self, context: Context, arguments: argparse.Namespace) -> None:
        self.node = Node(arguments.name, context=context)
        history = QoSHistoryPolicy.KEEP_ALL if arguments.keep_all else QoSHistoryPolicy.KEEP_LAST
        self.arguments = arguments
        self.stamps: dict[str, list[int]] = {}
        self.lateness_ms: list[float] = []
        for name in arguments.topics:
            topic, kind = TOPICS[name]
            depth = arguments.imu_depth if name == "imu" and arguments.imu_depth else arguments.depth
            qos = QoSProfile(history=history, depth=depth, reliability=QoSReliabilityPolicy.RELIABLE)
            self.stamps[name] = []
            self.node.create_subscription(kind, topic, self._callback(name), qos)

    def _callback(self, name: str):
        stamps, work_s = self.stamps[name], self.arguments.work_us * 1e-6
        working = name in self.arguments.work_topics
        is_imu, pace_topic, every = name == "imu", self.arguments.pace_topic, self.arguments.report_every

        def take(message) -> None:
            received_ns = time.time_ns()
            stamp = stamp_ns(message)
            stamps.append(stamp)
            if working and work_s > 0.0:
                end = time.perf_counter() + work_s
                while time.perf_counter() < end:
                    pass
            if is_imu:
                self.lateness_ms.append((received_ns - stamp) * 1e-6)
                if pace_topic and len(stamps) % every == 0:
                    report_progress(self.node, message, topic=pace_topic)
        return take

    def simulator_present(self) -> bool:
        """Whether any node publishes on the IMU topic."""
        return self.node.count_publishers(TOPICS["imu"][0]) > 0

    def summary(self) -> dict:
        """What was received (module docstring)."""
        out: dict = {}
        for name, stamps in self.stamps.items():
            out[name] = {"count": len(stamps), "increasing": all(b > a for a, b in itertools.pairwise(stamps)),
                         "first_stamp_ns": stamps[0] if stamps else None}
        out["cpu_s"] = time.process_time()  # the whole process's CPU time so far (what the peer cost)
        late = self.lateness_ms
        if late:
            out["imu"].update(lateness_first_ms=late[0], lateness_p50_ms=quantile(late, 0.5),
                              lateness_p99_ms=quantile(late, 0.99), lateness_max_ms=max(late))
        return out


def main() -> None:
    """Subscribe, report ready, take everything until the simulator has gone, print the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", default="live_peer")
    parser.add_argument("--topics", nargs="+", default=list(TOPICS), choices=list(TOPICS))
    parser.add_argument("--depth", type=int, default=10, help="queue depth of every subscription")
    parser.add_argument("--imu-depth", type=int, default=0, help="the IMU subscription's depth (0: --depth)")
    parser.add_argument("--keep-all", action="store_true", help="KEEP_ALL history instead of keep-last")
    parser.add_argument("--work-us", type=float, default=0.0, help="busy work per message, in microseconds")
    parser.add_argument("--work-topics", nargs="+", default=list(TOPICS), choices=list(TOPICS))
    parser.add_argument("--events", action="store_true", help="rclpy's EventsExecutor (else SingleThreadedExecutor)")
    parser.add_argument("--pace-topic", default="", help="report progress there (inssim_ros.ros.api.report_progress)")
    parser.add_argument("--report-every", type=int, default=1, help="report every n-th IMU sample")
    parser.add_argument("--no-drain", action="store_true",
                        help="end as soon as the simulator has gone, without taking what is still queued")
    parser.add_argument("--timeout-s", type=float, default=600.0)
    arguments = parser.parse_args()
    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "0")))
    peer = Peer(context, arguments)
    executor = EventsExecutor(context=context) if arguments.events else SingleThreadedExecutor(context=context)
    executor.add_node(peer.node)
    print("ready", flush=True)
    ready_cpu_s = time.process_time()
    gc.freeze()  # what exists now is never collected again: a full collection cannot pause the callbacks
    deadline = time.monotonic() + arguments.timeout_s
    seen, last_count, quiet_since, checked = False, -1, time.monotonic(), 0.0
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.02)
        now = time.monotonic()
        if now - checked < CHECK_PERIOD_S:  # the graph is asked ten times a second, not after every message
            continue
        checked = now
        present = peer.simulator_present()
        seen = seen or present
        count = sum(map(len, peer.stamps.values()))
        if seen and not present and arguments.no_drain:
            break
        if count != last_count or present or not seen:
            last_count, quiet_since = count, now
        elif now - quiet_since >= QUIET_S:
            break
    print(json.dumps({**peer.summary(), "cpu_taking_s": time.process_time() - ready_cpu_s}), flush=True)
    peer.node.destroy_node()
    rclpy.shutdown(context=context)


if __name__ == "__main__":
    main()
