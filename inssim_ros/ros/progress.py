"""The consumer's side of ``pace_topic``: one call in a filter's callback lets the simulator follow it.

    from inssim_ros.ros.api import report_progress

    def imu_callback(self, message):
        ...                                  # the filter's own work on the sample
        report_progress(self, message)       # "taken up to this stamp": the simulator may go on

Run the simulator with ``realtime_factor: 0`` and ``pace_topic: /inssim/progress`` (:data:`PROGRESS_TOPIC`). It
then stays ``ack_window`` epochs ahead of the latest stamp reported, so a consumer that reports what it has taken
never falls behind, however slow its own work: the pace is the consumer's. This module needs only rclpy and
std_msgs (no simulator import).
"""

from __future__ import annotations

import weakref

from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import Header

PROGRESS_TOPIC = "/inssim/progress"
# Only the latest report matters; transient local, so that the simulator, subscribing when it first sees this
# publisher (created on the first report), is handed the latest report at once.
PROGRESS_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                          durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)

_publishers: weakref.WeakKeyDictionary[Node, dict[str, Publisher]] = weakref.WeakKeyDictionary()


def report_progress(node: Node, message: object, *, topic: str = PROGRESS_TOPIC) -> None:
    """Report that ``node`` has taken ``message`` (any message with a ``std_msgs/Header``, e.g. the simulator's
    Imu) and every sample before it: publishes its header on ``topic`` (the publisher is created on the first
    call for that node and topic). Call it after the sample's work, from the callback that took it."""
    by_topic = _publishers.setdefault(node, {})
    publisher = by_topic.get(topic)
    if publisher is None:
        publisher = by_topic[topic] = node.create_publisher(Header, topic, PROGRESS_QOS)
    publisher.publish(message.header)  # type: ignore[attr-defined]
