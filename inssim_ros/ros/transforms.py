"""The transforms the node and the bag give tf2 (REP-105 frames, FLU), serialized as ``tf2_msgs/TFMessage``.

- static (``/tf_static``, transient local): ``base_link -> imu_link``, the IMU mounting (``C_b^v`` turned into
  FLU), and ``base_link -> gnss_link``, the lever arm ``C_b^v l^b`` in FLU; ``map -> enu`` (identity) where the
  GNSS velocity is in ENU components: ``enu`` has the axes of ``map``, east-north-up at the start (the local ENU
  axes at a point d away differ from them by about d / 6400 km rad); with a heading, ``base_link ->
  gnss_heading_link`` at the primary antenna, its x axis along the baseline (the frame the heading's orientation
  is of); with an odometer, ``base_link -> wheel_link`` at the wheel's contact point (axes of base_link);
- dynamic (``/tf``, with ``publish_tf``): ``map -> base_link``, the truth's pose (the odometry's pose).

TFMessage is a sequence of ``geometry_msgs/TransformStamped``; the payloads are laid out with
:class:`~inssim_ros.ros.cdr.Layout` like every other message (the tests compare them with rclpy's and rosbags'
serializations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from inssim_ros.core.nav.attitude import dcm_from_euler_array, quat_from_dcm_array
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.ros.cdr import Layout, set_stamps, split_rows
from inssim_ros.ros.frames import frd_rotation_to_flu, frd_to_flu

if TYPE_CHECKING:
    from inssim_ros.ros.messages import FrameIds

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
TF_MESSAGE_TYPE = "tf2_msgs/msg/TFMessage"


@dataclass(frozen=True)
class Transform:
    """``child`` in ``parent``: translation (m) and rotation ``[x, y, z, w]`` (ROS order)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation_xyzw: tuple[float, float, float, float]


def _frd_rotation(mat_frd: np.ndarray) -> tuple[float, float, float, float]:
    """The ROS ``[x, y, z, w]`` of a rotation between FRD frames (``C_child^parent``), once turned into FLU."""
    w, x, y, z = (float(v) for v in quat_from_dcm_array(frd_rotation_to_flu(mat_frd)))
    return x, y, z, w


def static_transforms(stream: SampleStream, frames: FrameIds, *, enu_velocity: bool = True) -> list[Transform]:
    """The static transforms of the module docstring that the stream's sensors need (``enu_velocity``: the GNSS
    velocity is published in the ``enu`` frame, which then gets its place in the tree)."""
    mat_vb = stream.mat_vb  # C_v^b
    out = [Transform(frames.base, frames.imu, (0.0, 0.0, 0.0), _frd_rotation(mat_vb.T))]  # imu_link in base_link
    gnss = stream.gnss_model
    if gnss is not None and enu_velocity:
        out.append(Transform(frames.map, frames.enu, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
    if gnss is not None:
        lever_flu = tuple(float(v) for v in frd_to_flu(mat_vb.T @ gnss.lever_arm_b_m))  # l^v = C_b^v l^b
        out.append(Transform(frames.base, frames.gnss, lever_flu, (0.0, 0.0, 0.0, 1.0)))
        if gnss.heading is not None:
            baseline = gnss.heading.baseline_v_m
            euler = np.array([0.0, math.atan2(-baseline[2], math.hypot(baseline[0], baseline[1])),
                              gnss.heading.mounting_yaw_rad])
            out.append(Transform(frames.base, frames.heading, lever_flu, _frd_rotation(dcm_from_euler_array(euler))))
    odometer = stream.scenario.odometer
    if odometer is not None:
        contact = tuple(float(v) for v in frd_to_flu(odometer.lever_arm_v_m))
        out.append(Transform(frames.base, frames.wheel, contact, (0.0, 0.0, 0.0, 1.0)))
    return out


def _layout(pairs: list[tuple[str, str]]) -> Layout:
    layout = Layout().count(len(pairs))
    for index, (parent, child) in enumerate(pairs):
        layout.stamp(f"t{index}_").string(parent).string(child)
        layout.field(f"t{index}_translation", "<f8", 3).field(f"t{index}_rotation", "<f8", 4)
    return layout


def tf_message_payload(transforms: list[Transform], stamp_ns: int) -> bytes:
    """One TFMessage holding ``transforms``, all stamped ``stamp_ns``."""
    block = _layout([(t.parent, t.child) for t in transforms]).block(1)
    for index, transform in enumerate(transforms):
        set_stamps(block, np.array([stamp_ns]), prefix=f"t{index}_")
        block[f"t{index}_translation"] = transform.translation
        block[f"t{index}_rotation"] = transform.rotation_xyzw
    return split_rows(block)[0]


def pose_tf_block(parent: str, child: str, stamps_ns: np.ndarray, position: np.ndarray,
                  quat_xyzw: np.ndarray) -> np.ndarray:
    """TFMessages of one transform each, ``child`` in ``parent`` at each stamp (``(n, 3)``, ``(n, 4)`` ROS order),
    as a CDR block (:mod:`inssim_ros.ros.cdr`)."""
    block = _layout([(parent, child)]).block(len(stamps_ns))
    set_stamps(block, stamps_ns, prefix="t0_")
    block["t0_translation"] = position
    block["t0_rotation"] = quat_xyzw
    return block
