#!/usr/bin/env python3
"""Watch what inssim_node publishes, from another shell: one line per second per topic.

    .venv/bin/python scripts/listen.py            (same ROS_DOMAIN_ID as the node)

Prints the rate, the last stamp and the last values of the IMU, GNSS and truth topics.
"""

from __future__ import annotations

import time

import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix

TOPICS = (("/imu/data_raw", Imu), ("/gnss/fix", NavSatFix), ("/gnss/vel", TwistWithCovarianceStamped),
          ("/ground_truth/odom", Odometry))


def describe(msg) -> str:
    """The interesting values of one message."""
    if isinstance(msg, Imu):
        w, a = msg.angular_velocity, msg.linear_acceleration
        return f"gyro [{w.x:+.5f} {w.y:+.5f} {w.z:+.5f}] rad/s, accel [{a.x:+.4f} {a.y:+.4f} {a.z:+.4f}] m/s^2"
    if isinstance(msg, NavSatFix):
        return f"lat {msg.latitude:.8f} lon {msg.longitude:.8f} h {msg.altitude:.3f} m, status {msg.status.status}"
    if isinstance(msg, TwistWithCovarianceStamped):
        v = msg.twist.twist.linear
        return f"ENU velocity [{v.x:+.3f} {v.y:+.3f} {v.z:+.3f}] m/s"
    p = msg.pose.pose.position
    return f"map position [{p.x:+.3f} {p.y:+.3f} {p.z:+.3f}] m"


class Listener(Node):
    """Counts and shows the simulator's topics."""

    def __init__(self) -> None:
        super().__init__("inssim_listener")
        self.counts = {topic: 0 for topic, _ in TOPICS}
        self.last = {}
        qos = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE)
        for topic, kind in TOPICS:
            self.create_subscription(kind, topic, lambda msg, topic=topic: self.keep(topic, msg), qos)
        self.create_timer(1.0, self.report)

    def keep(self, topic: str, msg) -> None:
        """Remember the message."""
        self.counts[topic] += 1
        self.last[topic] = msg

    def report(self) -> None:
        """One line per topic heard from in the last second."""
        for topic, count in self.counts.items():
            if topic in self.last:
                stamp = self.last[topic].header.stamp
                print(f"{topic}: {count} msg/s, stamp {stamp.sec}.{stamp.nanosec:09d}: {describe(self.last[topic])}")
        if not self.last:
            print(f"{time.strftime('%H:%M:%S')} waiting for inssim_node ...")
        self.counts = dict.fromkeys(self.counts, 0)
        self.last = {}


def main() -> None:
    """Spin until Ctrl-C."""
    rclpy.init()
    node = Listener()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
