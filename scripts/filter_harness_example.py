#!/usr/bin/env python3
"""A filter test harness in a plain Python script: start the simulator, feed a (toy) filter, stop.

    .venv/bin/python scripts/filter_harness_example.py [--in-process | --reference-filter] [--scenario FILE]

The "filter" here just integrates the IMU's z rate into a heading and compares it with the truth at the
end; put yours in its place. It reports its progress (every 20th IMU sample it took: ``report_progress``, one call)
on the topic the simulator follows (``pace_topic``), so the simulator runs exactly as fast as the filter takes the
data.
By default the simulator runs in a child process that the ``with`` block starts and stops; ``--in-process``
runs it in this process, in the same executor as the filter.

``--reference-filter`` puts a real filter under test instead: ``inssim_filter_node`` (the project's reference
GNSS/INS filter) in its own process, fed over DDS; the simulator records its ``filter/odom`` beside the truth
and the script prints the evaluation (the thesis-form RMS table and the normalized errors).
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import Imu

from inssim_ros.ros.api import PROGRESS_TOPIC, SimulatorProcess, create_simulator_node, report_progress

SCENARIO = Path(__file__).resolve().parents[1] / "config" / "scenarios" / "l_turn.yaml"
VEHICLE_SCENARIO = SCENARIO.with_name("vehicle.yaml")
QUEUE_DEPTH = 10_000
PROGRESS_EVERY = 20  # IMU samples between progress reports


class ToyFilter(Node):
    """Integrates the z (up) gyro into a yaw change; keeps the last truth."""

    def __init__(self) -> None:
        super().__init__("toy_filter")
        qos = QoSProfile(depth=QUEUE_DEPTH, reliability=QoSReliabilityPolicy.RELIABLE)
        self.create_subscription(Imu, "/imu/data_raw", self.on_imu, qos)
        self.create_subscription(Odometry, "/ground_truth/odom", self.on_truth, qos)
        self.yaw_change_rad, self.samples, self.last_stamp, self.first_truth, self.last_truth = 0.0, 0, None, None, None

    def on_imu(self, msg: Imu) -> None:
        """Integrate the up rate over the sample interval (Earth rate included: a toy)."""
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.last_stamp is not None:
            self.yaw_change_rad += msg.angular_velocity.z * (stamp - self.last_stamp)
        self.last_stamp = stamp
        self.samples += 1
        if self.samples % PROGRESS_EVERY == 0:  # "I have taken everything up to this stamp"
            report_progress(self, msg)

    def on_truth(self, msg: Odometry) -> None:
        """Keep the first and last truth orientation."""
        self.first_truth = self.first_truth or msg
        self.last_truth = msg


def yaw_of(msg: Odometry) -> float:
    """ROS yaw of an odometry orientation."""
    q = msg.pose.pose.orientation
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


def report(filter_node: ToyFilter) -> None:
    """Filter against truth."""
    change = yaw_of(filter_node.last_truth) - yaw_of(filter_node.first_truth)
    truth = math.degrees(math.atan2(math.sin(change), math.cos(change)))
    print(f"{filter_node.samples} IMU samples; integrated yaw change {math.degrees(filter_node.yaw_change_rad):.3f} "
          f"deg, truth {truth:.3f} deg")


def reference_filter(scenario: Path) -> None:
    """The reference filter node as the filter under test, evaluated against the truth at the end."""
    from inssim_ros.analysis.evaluation import metrics
    from inssim_ros.ros.api import ReferenceFilterProcess

    env = {"ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "0")}
    with SimulatorProcess(env=env, scenario=str(scenario), realtime_factor=0.0, wait_for_subscribers=1,
                          pace_topic="filter/progress", ack_window=200, record={"filter/odom": Odometry}) as sim:
        with ReferenceFilterProcess(env=env, scenario=str(scenario), progress_topic="filter/progress",
                                    wait_for_subscribers=1) as node:  # the recorder has its output first
            sim.wait(timeout_s=600)
        print(node.output[-1])
    figures = metrics(sim.evaluation("filter/odom"))
    for group in ("all", "with_gnss", "in_outages"):
        g = figures[group]
        if g["epochs"]:
            print(f"{group}: {g['epochs']} epochs, horizontal {g['horizontal_rms_m']:.3g} m, vertical "
                  f"{g['vertical_rms_m']:.3g} m, roll {g['roll_rms_deg']:.3g}, pitch {g['pitch_rms_deg']:.3g}, "
                  f"yaw {g['yaw_rms_deg']:.3g} deg RMS")
    normalized = ", ".join(f"{k} {v:.2f}" for k, v in figures["normalized_error_rms"].items() if v is not None)
    print(f"error / sigma RMS: {normalized}")


def main() -> None:
    """Run the harness."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--in-process", action="store_true", help="run the simulator in this process")
    parser.add_argument("--reference-filter", action="store_true",
                        help="the reference filter node as the filter under test, evaluated at the end")
    parser.add_argument("--scenario", type=Path, default=SCENARIO, help=f"default: {SCENARIO.name}")
    args = parser.parse_args()
    if args.reference_filter:  # a drive with IMU errors and GNSS, unless another is given
        reference_filter(args.scenario if args.scenario != SCENARIO else VEHICLE_SCENARIO)
        return
    # As fast as the filter takes the data: the simulator stays at most ack_window epochs ahead of the progress
    # the filter reports (the stamp of the last IMU sample it took), well inside its queue depth.
    parameters = {"scenario": str(args.scenario), "realtime_factor": 0.0, "wait_for_subscribers": 1,
                  "pace_topic": PROGRESS_TOPIC, "ack_window": QUEUE_DEPTH // 10}
    rclpy.init()
    filter_node = ToyFilter()
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(filter_node)
    if args.in_process:
        simulator = create_simulator_node(**parameters)
        executor.add_node(simulator)
        simulator.start()
        while not simulator.finished.is_set():
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(simulator)
        simulator.destroy_node()
    else:
        with SimulatorProcess(env={"ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "0")}, **parameters) as sim:
            while sim.process.poll() is None:
                executor.spin_once(timeout_sec=0.05)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:  # what is still in flight
        executor.spin_once(timeout_sec=0.05)
    report(filter_node)
    filter_node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
