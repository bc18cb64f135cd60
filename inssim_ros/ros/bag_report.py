"""Read an inssim_bag rosbag2 back into the report's :class:`~inssim_ros.analysis.report_data.ReportData`.

The bag carries everything needed: the truth (``/ground_truth/odom``, ENU in ``map``), the measured IMU,
the fixes, ``/tf_static`` (the lever arm), and in its metadata the run description and the map origin.
Converting back from ENU/FLU uses the same frame functions as writing (each is its own inverse).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from inssim_ros.analysis.report_data import ReportData, ReportInputError, checked_run, segment_starts
from inssim_ros.core.attitude import dcm_from_quat_array, euler_from_dcm_array
from inssim_ros.core.earth import geodetic_to_enu
from inssim_ros.core.fields import parse_yaml_text, read_yaml_file
from inssim_ros.core.scenario_error import ScenarioError
from inssim_ros.ros.bag import ORIGIN_KEY, RUN_KEY
from inssim_ros.ros.frames import frd_to_flu, mat_nb_from_ros


def _stamp(message) -> float:
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def read_run_metadata(path: Path) -> tuple[dict, int, tuple[float, float, float]]:
    """What inssim_bag put in a bag's metadata: the run description, the stamp of t = 0 (ns) and the map
    origin (lat_deg, lon_deg, h_m); ReportInputError naming the metadata file otherwise."""
    metadata_path = path / "metadata.yaml"
    try:
        metadata = read_yaml_file(metadata_path, what="bag metadata")
        custom = metadata["rosbag2_bagfile_information"].get("custom_data") or {}
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    except (KeyError, TypeError, AttributeError) as exc:
        raise ReportInputError(f"{metadata_path}: not rosbag2 metadata (no {exc})") from None
    if not isinstance(custom, dict) or RUN_KEY not in custom or ORIGIN_KEY not in custom:
        raise ReportInputError(f"{metadata_path}: not written by inssim_bag (no {RUN_KEY} in its custom_data)")
    try:
        run = checked_run(parse_yaml_text(custom[RUN_KEY], source=str(metadata_path)), str(metadata_path))
        lat0, lon0, h0 = (float(v) for v in custom[ORIGIN_KEY].split())
    except (ScenarioError, ValueError, AttributeError) as exc:
        raise ReportInputError(f"{metadata_path}: custom_data: {exc}") from None
    start_ns = run.get("start_time_unix_ns")
    if isinstance(start_ns, bool) or not isinstance(start_ns, int):
        raise ReportInputError(f"{metadata_path}: custom_data: {RUN_KEY} has no start_time_unix_ns")
    return run, start_ns, (lat0, lon0, h0)


def load_bag(path: Path) -> ReportData:
    """An inssim_bag directory."""
    run, start_ns, origin = read_run_metadata(path)
    by_topic: dict[str, list] = {}
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            for connection, _, raw in reader.messages():
                by_topic.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    except Exception as exc:  # whatever the storage reader makes of a damaged file: one line naming the bag
        raise ReportInputError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from None
    odometry = by_topic.get("/ground_truth/odom", [])
    imu = by_topic.get("/imu/data_raw", [])
    if not odometry or not imu:
        raise ReportInputError(f"{path}: the bag has no /ground_truth/odom or /imu/data_raw messages")
    try:
        return _report_data(path, run, start_ns * 1e-9, origin, by_topic)
    except (ValueError, IndexError) as exc:  # a bag whose topics do not fit together
        raise ReportInputError(f"{path}: its topics do not fit together ({exc})") from None


def _report_data(path: Path, run: dict, start_s: float, origin: tuple[float, float, float],
                 by_topic: dict[str, list]) -> ReportData:
    lat0, lon0, h0 = origin
    odometry = by_topic["/ground_truth/odom"]
    imu = by_topic["/imu/data_raw"]
    time_s = np.array([_stamp(m) for m in odometry]) - start_s
    position = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for m in odometry])
    quat_ros = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
                          m.pose.pose.orientation.w] for m in odometry])
    mat_nb = mat_nb_from_ros(quat_ros)
    mat_enu_flu = dcm_from_quat_array(quat_ros[:, [3, 0, 1, 2]])  # the orientation itself: FLU into ENU
    body_velocity = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                              for m in odometry])
    body_rate = np.array([[m.twist.twist.angular.x, m.twist.twist.angular.y, m.twist.twist.angular.z]
                          for m in odometry])
    velocity_enu = np.einsum("nij,nj->ni", mat_enu_flu, body_velocity)
    imu_time = np.array([_stamp(m) for m in imu]) - start_s
    # FLU back to FRD: the flip is its own inverse.
    rate = frd_to_flu(np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z] for m in imu]))
    accel = frd_to_flu(np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                                 for m in imu]))
    data = ReportData(
        source=str(path), time_s=time_s, position_enu=position, velocity_enu=velocity_enu,
        euler_deg=np.degrees(euler_from_dcm_array(mat_nb)), imu_time_s=imu_time, rate_b=rate, accel_b=accel,
        imu_label="measured IMU (the bag has no true IMU)", measured_rate_b=rate, measured_accel_b=accel,
        gnss_time_s=np.zeros(0), gnss_enu=np.zeros((0, 3)), gnss_velocity_enu=np.zeros((0, 3)),
        gnss_std_enu=np.zeros((0, 3)), gnss_velocity_std_enu=np.zeros((0, 3)), gnss_status=np.zeros(0),
        antenna_enu=np.zeros((0, 3)), antenna_velocity_enu=np.zeros((0, 3)), run=run)
    fixes, velocities = by_topic.get("/gnss/fix", []), by_topic.get("/gnss/vel", [])
    if fixes:
        lever_flu = np.zeros(3)
        for message in by_topic.get("/tf_static", []):
            for transform in message.transforms:
                if transform.child_frame_id == "gnss_link":
                    t = transform.transform.translation
                    lever_flu = np.array([t.x, t.y, t.z])
        gnss_time = np.array([_stamp(m) for m in fixes]) - start_s
        rows = np.searchsorted(time_s, gnss_time - 1e-9)
        data.gnss_time_s = gnss_time
        data.gnss_status = np.array([m.status.status for m in fixes], dtype=float)
        data.gnss_enu = geodetic_to_enu(np.radians([m.latitude for m in fixes]),
                                        np.radians([m.longitude for m in fixes]),
                                        np.array([m.altitude for m in fixes]), origin_lat_rad=np.radians(lat0),
                                        origin_lon_rad=np.radians(lon0), origin_height_m=h0)
        # A velocity exists only with a fix: matched to its fix by stamp, NaN where there is none.
        if any(m.header.frame_id != "enu" for m in velocities):
            raise ValueError("the GNSS velocity is not in the enu frame")
        by_stamp = {_stamp(m): m for m in velocities}
        matched = [by_stamp.get(_stamp(m)) for m in fixes]
        nan6 = [math.nan] * 6
        data.gnss_velocity_enu = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z]
                                           if m is not None else nan6[:3] for m in matched])
        data.gnss_std_enu = np.sqrt(np.array([[m.position_covariance[0], m.position_covariance[4],
                                               m.position_covariance[8]] for m in fixes]))
        data.gnss_velocity_std_enu = np.sqrt(np.array([[m.twist.covariance[0], m.twist.covariance[7],
                                                        m.twist.covariance[14]] if m is not None else nan6[:3]
                                                       for m in matched]))
        data.antenna_enu = position[rows] + mat_enu_flu[rows] @ lever_flu
        data.antenna_velocity_enu = velocity_enu[rows] + np.einsum("nij,nj->ni", mat_enu_flu[rows],
                                                                   np.cross(body_rate[rows], lever_flu))
    data.joins_s = segment_starts(run)
    return data
