"""A filter's estimate from ROS messages, and the simulator's truth from an inssim_bag bag, for the evaluation.

The messages may be rosbags' (read from a bag) or rclpy's (received live): only their fields are used.
Estimate types (:data:`ESTIMATE_TYPES`): nav_msgs/Odometry (pose in the ENU ``map`` frame, twist in the
child frame, FLU), geometry_msgs/PoseWithCovarianceStamped and PoseStamped (pose only), sensor_msgs/NavSatFix
(position only; epochs without a fix are left out and counted). Everything is flipped back to NED/FRD with
the named functions of :mod:`inssim_ros.ros.frames`. A covariance of all zeros means "not given"
(REP-103/105 have no other marker for Odometry and poses); a NavSatFix with ``COVARIANCE_TYPE_UNKNOWN``
likewise. Orientation covariances are about the parent frame's fixed axes (REP-103) and become ZYX Euler
1-sigma through :func:`~inssim_ros.core.nav.attitude.euler_covariance_from_rotation_n`.

The messages are checked as the text readers check a table's rows (:func:`~inssim_ros.core.number_table.
check_columns`, the layouts of :mod:`inssim_ros.analysis.table_layouts`, ``message n`` counted on the topic from
1): an orientation quaternion of finite, non-zero norm; a given covariance with finite variances >= 0; the
converted epochs finite and in range (NaN only for what the type does not carry or a covariance not given), the
stamps increasing strictly. A message that is not is a :class:`MessageError` naming it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from inssim_ros.analysis import table_layouts
from inssim_ros.analysis.evaluation import Track, Truth
from inssim_ros.analysis.evaluation_files import lever_arm_v
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.core.nav.attitude import euler_covariance_from_rotation_n, euler_from_dcm_array, quat_from_dcm_array
from inssim_ros.core.nav.earth import enu_to_geodetic
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.number_table import Column, TableError, TableLayout, check_columns
from inssim_ros.core.scenario.gps_time import gps_week_and_start_sow
from inssim_ros.ros.bag import BAG_TOPICS
from inssim_ros.ros.bag_report import read_run_metadata
from inssim_ros.ros.frames import (
    enu_covariance_to_ned,
    frd_covariance_to_flu,
    frd_to_flu,
    mat_nb_from_ros,
    ned_to_enu,
)
from inssim_ros.ros.messages import Topic

NAV_SAT_STATUS_NO_FIX = -1
COVARIANCE_TYPE_UNKNOWN = 0
MAP_EXTENT_M = 2e7  # a position in the ENU map frame: no point near the Earth is farther from its origin
TRACK_COLUMNS = ("t_s", "lat_deg", "lon_deg", "h_m", "vn_mps", "ve_mps", "vd_mps", "roll_deg", "pitch_deg", "yaw_deg",
                 *table_layouts.STD_COLUMNS)
TRUTH_LAYOUT = TableLayout(columns=(Column("t_s"), *table_layouts.position_columns(),
                                    *table_layouts.velocity_columns(), *table_layouts.euler_columns()),
                           min_rows=0, what="ground truth")


class MessageError(ValueError):
    """A message that is not what its type promises: ``message n: what``."""


def check_track(track: Track, layout: TableLayout, numbers: Sequence[int] | None = None) -> None:
    """A converted track's epochs against ``layout`` (``numbers``: each epoch's message number, default 1, 2, ...);
    MessageError naming the first message that is not."""
    values = np.column_stack([track.time_s, np.degrees(track.lat_rad), np.degrees(track.lon_rad), track.height_m,
                              track.velocity_n, np.degrees(track.euler_rad), track.position_std_n_m,
                              track.velocity_std_n_mps, np.degrees(track.euler_std_rad)])
    try:
        check_columns("", TRACK_COLUMNS, values, layout, row_word="message",
                      line_of=None if numbers is None else (lambda row: int(numbers[row])))
    except TableError as exc:
        raise MessageError(f"{exc.where}: {exc.message}" if exc.where else exc.message) from None


def stamp_ns(message) -> int:
    """The header stamp in ns."""
    return int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec)


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=np.float64)


def imu_increments(message, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """An Imu message (FLU rates) back to the increments of its interval in FRD: ``(w dt, f dt)``."""
    # FLU -> FRD: the flip is its own inverse.
    return frd_to_flu(_vector(message.angular_velocity)) * dt, frd_to_flu(_vector(message.linear_acceleration)) * dt


def heading_from_orientation(message) -> float:
    """The NED heading (rad, clockwise from north) of a dual-antenna heading's ``sensor_msgs/Imu`` orientation (the
    baseline frame's, :mod:`inssim_ros.ros.messages`)."""
    q = message.orientation
    return float(euler_from_dcm_array(mat_nb_from_ros(np.array([q.x, q.y, q.z, q.w])))[2])


def fix_position_std_n(message) -> np.ndarray:
    """A NavSatFix's position 1-sigma per NED axis (m), from its ENU covariance."""
    return np.sqrt(enu_covariance_to_ned(np.asarray(message.position_covariance).reshape(3, 3)).diagonal())


def enu_velocity_n(message) -> tuple[np.ndarray, np.ndarray]:
    """A TwistWithCovarianceStamped in ENU components as NED velocity and its 1-sigma (m/s); NaN for None."""
    if message is None:
        return np.full(3, np.nan), np.full(3, np.nan)
    covariance = np.asarray(message.twist.covariance).reshape(6, 6)[:3, :3]
    # ENU -> NED: the flip is its own inverse.
    return ned_to_enu(_vector(message.twist.twist.linear)), np.sqrt(enu_covariance_to_ned(covariance).diagonal())


@dataclass(frozen=True)
class EstimateMessages:
    """Messages of one estimate topic, converted: the track, what was left out, and the message number (from 1)
    of each epoch (None: 1, 2, ...)."""

    track: Track
    skipped_no_fix: int = 0
    numbers: np.ndarray | None = None


def _sigma(variances: np.ndarray) -> np.ndarray:
    """Square roots of variances, NaN for the epochs whose covariance is not given (all zero)."""
    return np.sqrt(np.where(variances >= 0.0, variances, np.nan))


def _covariances(messages: Sequence, get: Callable, what: str = "covariance") -> tuple[np.ndarray, np.ndarray]:
    """``(n, 6, 6)`` covariances and whether each is given (not all zero); MessageError for a given one with a
    variance that is not finite and >= 0."""
    cov = np.array([np.asarray(get(m), dtype=np.float64).reshape(6, 6) for m in messages])
    given = np.any(cov != 0.0, axis=(1, 2))
    _check_variances(np.diagonal(cov, axis1=1, axis2=2), given, what)
    return cov, given


def _check_variances(variances: np.ndarray, given: np.ndarray, what: str,
                     numbers: Sequence[int] | None = None) -> None:
    bad = np.flatnonzero(given & ~np.all(np.isfinite(variances) & (variances >= 0.0), axis=1))
    if bad.size:
        row = int(bad[0])
        number = row + 1 if numbers is None else int(numbers[row])
        raise MessageError(f"message {number}: {what}: the variances {variances[row].tolist()}: expected finite "
                           "numbers >= 0 (all zeros: not given)")


def _pose_track(messages: Sequence, start_ns: int, origin: tuple[float, float, float], *,
                pose: Callable, covariance: Callable | None, twist: Callable | None = None,
                twist_covariance: Callable | None = None) -> Track:
    time_s = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in messages])
    position_enu = np.array([[pose(m).position.x, pose(m).position.y, pose(m).position.z] for m in messages])
    quat_ros = np.array([[pose(m).orientation.x, pose(m).orientation.y, pose(m).orientation.z, pose(m).orientation.w]
                         for m in messages], dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):  # refused below
        norm = np.linalg.norm(quat_ros, axis=1, keepdims=True)
    bad = np.flatnonzero(~(np.isfinite(norm[:, 0]) & (norm[:, 0] > 0.0)))
    if bad.size:
        raise MessageError(f"message {int(bad[0]) + 1}: orientation = {quat_ros[bad[0]].tolist()} (x, y, z, w): "
                           "expected a quaternion of finite, non-zero norm")
    quat_ros /= norm
    inside = np.all(np.abs(position_enu) <= MAP_EXTENT_M, axis=1)  # False for NaN too
    if not np.all(inside):
        row = int(np.flatnonzero(~inside)[0])
        raise MessageError(f"message {row + 1}: position = {position_enu[row].tolist()}: expected numbers within "
                           f"+-{MAP_EXTENT_M:g} m of the map origin (the Earth's diameter and low Earth orbit)")
    mat_nb = mat_nb_from_ros(quat_ros)
    euler = euler_from_dcm_array(mat_nb)
    lat, lon, height = enu_to_geodetic(position_enu, origin_lat_rad=origin[0], origin_lon_rad=origin[1],
                                       origin_height_m=origin[2])
    position_std = euler_std = velocity = velocity_std = None
    if covariance is not None:
        cov, given = _covariances(messages, covariance, "pose.covariance")
        cov[~given] = np.nan
        position_cov_n = enu_covariance_to_ned(cov[:, :3, :3])
        position_std = _sigma(np.diagonal(position_cov_n, axis1=1, axis2=2))
        euler_cov = euler_covariance_from_rotation_n(euler, enu_covariance_to_ned(cov[:, 3:, 3:]))
        euler_std = _sigma(np.diagonal(euler_cov, axis1=1, axis2=2))
    if twist is not None:
        velocity_flu = np.array([[twist(m).linear.x, twist(m).linear.y, twist(m).linear.z] for m in messages])
        velocity = np.einsum("nij,nj->ni", mat_nb, frd_to_flu(velocity_flu))  # the flip is its own inverse
        if twist_covariance is not None:
            cov, given = _covariances(messages, twist_covariance, "twist.covariance")
            cov[~given] = np.nan
            velocity_cov_n = mat_nb @ frd_covariance_to_flu(cov[:, :3, :3]) @ np.swapaxes(mat_nb, 1, 2)
            velocity_std = _sigma(np.diagonal(velocity_cov_n, axis1=1, axis2=2))
    return Track.of(time_s, lat, lon, height, velocity_n=velocity, euler_rad=euler, position_std_n_m=position_std,
                    velocity_std_n_mps=velocity_std, euler_std_rad=euler_std)


def _odometry(messages, start_ns, origin) -> EstimateMessages:
    return EstimateMessages(_pose_track(messages, start_ns, origin, pose=lambda m: m.pose.pose,
                                        covariance=lambda m: m.pose.covariance, twist=lambda m: m.twist.twist,
                                        twist_covariance=lambda m: m.twist.covariance))


def _pose_with_covariance(messages, start_ns, origin) -> EstimateMessages:
    return EstimateMessages(_pose_track(messages, start_ns, origin, pose=lambda m: m.pose.pose,
                                        covariance=lambda m: m.pose.covariance))


def _pose(messages, start_ns, origin) -> EstimateMessages:
    return EstimateMessages(_pose_track(messages, start_ns, origin, pose=lambda m: m.pose, covariance=None))


def _nav_sat_fix(messages, start_ns, origin) -> EstimateMessages:
    numbers = np.array([n for n, m in enumerate(messages, start=1) if int(m.status.status) != NAV_SAT_STATUS_NO_FIX],
                       dtype=np.int64)
    fixed = [messages[n - 1] for n in numbers]
    time_s = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in fixed])
    cov = np.array([np.asarray(m.position_covariance, dtype=np.float64).reshape(3, 3) for m in fixed]).reshape(-1, 3, 3)
    unknown = np.array([int(m.position_covariance_type) == COVARIANCE_TYPE_UNKNOWN for m in fixed], dtype=bool)
    _check_variances(np.diagonal(cov, axis1=1, axis2=2), ~unknown, "position_covariance", numbers)
    cov[unknown] = np.nan
    std = _sigma(np.diagonal(enu_covariance_to_ned(cov), axis1=1, axis2=2)) if len(fixed) else None
    track = Track.of(time_s, np.radians([m.latitude for m in fixed]), np.radians([m.longitude for m in fixed]),
                     np.array([m.altitude for m in fixed], dtype=np.float64), position_std_n_m=std)
    return EstimateMessages(track, skipped_no_fix=len(messages) - len(fixed), numbers=numbers)


# Message type -> converter(messages, start_ns, map_origin).
ESTIMATE_TYPES: dict[str, Callable[[Sequence, int, tuple[float, float, float]], EstimateMessages]] = {
    "nav_msgs/msg/Odometry": _odometry,
    "geometry_msgs/msg/PoseWithCovarianceStamped": _pose_with_covariance,
    "geometry_msgs/msg/PoseStamped": _pose,
    "sensor_msgs/msg/NavSatFix": _nav_sat_fix,
}


def estimate_from_messages(message_type: str, messages: Sequence, truth: Truth) -> EstimateMessages:
    """Convert messages of one of :data:`ESTIMATE_TYPES` (``pkg/msg/Name``), stamps relative to the truth's t = 0."""
    return ESTIMATE_TYPES[message_type](messages, truth.start_time_unix_ns, truth.map_origin)


def _reader(path: Path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))


def read_topics(path: Path, topics: set[str]) -> dict[str, tuple[str, list]]:
    """Messages of ``topics`` (topic -> (type, messages)); ReportInputError naming the bag on a damaged file."""
    out: dict[str, tuple[str, list]] = {}
    try:
        with _reader(path) as reader:
            connections = [c for c in reader.connections if c.topic in topics]
            for connection, _, raw in reader.messages(connections=connections):
                out.setdefault(connection.topic, (connection.msgtype, []))[1].append(
                    reader.deserialize(raw, connection.msgtype))
    except Exception as exc:  # whatever the storage reader makes of a damaged file: one line naming the bag
        raise ReportInputError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from None
    return out


def bag_estimate_topics(path: Path) -> dict[str, str]:
    """The bag's topics of an estimate type (topic -> type)."""
    try:
        with _reader(path) as reader:
            return {c.topic: c.msgtype for c in reader.connections if c.msgtype in ESTIMATE_TYPES}
    except Exception as exc:
        raise ReportInputError(f"{path}: cannot read the bag ({type(exc).__name__}: {exc})") from None


def read_estimate_bag(path: Path, truth: Truth, *, topic: str | None) -> EstimateMessages:
    """The estimate on ``topic`` of a rosbag2 directory (the only estimate-type topic when ``topic`` is None)."""
    candidates = bag_estimate_topics(path)
    if topic is None:
        if len(candidates) != 1:
            listed = ", ".join(f"{t} ({m})" for t, m in sorted(candidates.items())) or "none"
            raise ReportInputError(f"{path}: --topic: say which topic holds the estimate (topics of a type it can "
                                   f"evaluate: {listed})")
        topic = next(iter(candidates))
    if topic not in candidates:
        listed = ", ".join(f"{t} ({m})" for t, m in sorted(candidates.items())) or "none"
        raise ReportInputError(f"{path}: --topic {topic}: no such topic of a type it can evaluate (it has: {listed}; "
                               f"types: {', '.join(ESTIMATE_TYPES)})")
    message_type, messages = read_topics(path, {topic}).get(topic, (candidates[topic], []))
    if not messages:
        raise ReportInputError(f"{path}: --topic {topic}: the topic has no messages")
    try:
        converted = estimate_from_messages(message_type, messages, truth)
        check_track(converted.track, table_layouts.estimate_rows(may_be_absent=True), converted.numbers)
    except MessageError as exc:
        raise ReportInputError(f"{path}: {topic}: {exc}") from None
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ReportInputError(f"{path}: --topic {topic}: cannot convert the messages ({exc})") from None
    return converted


def load_truth_bag(path: Path) -> Truth:
    """The truth of an inssim_bag directory: ``/ground_truth/odom``, the fixes, and the run in its metadata."""
    run, start_ns, (lat0, lon0, h0) = read_run_metadata(path)
    truth_topic, fix_topic = BAG_TOPICS[Topic.TRUTH], BAG_TOPICS[Topic.GNSS_FIX]
    topics = read_topics(path, {truth_topic, fix_topic})
    try:
        return truth_from_messages(topics.get(truth_topic, ("", []))[1], topics.get(fix_topic, ("", []))[1],
                                   source=str(path), run=run, start_ns=start_ns,
                                   map_origin=(float(np.radians(lat0)), float(np.radians(lon0)), h0))
    except ValueError as exc:
        raise ReportInputError(f"{path}: {truth_topic}: {exc}") from None


def truth_from_messages(odometry: Sequence, fixes: Sequence, *, source: str, run: dict, start_ns: int,
                        map_origin: tuple[float, float, float]) -> Truth:
    """The truth from the simulator's ground-truth Odometry messages (ENU ``map`` frame about ``map_origin``) and
    its fixes, t = 0 at ``start_ns``; ``run`` (a run description) gives the lever arm and the GNSS rate.
    ValueError if there are too few messages or their stamps do not increase."""
    if len(odometry) < 4:
        raise ValueError(f"expected at least 4 ground-truth messages, got {len(odometry)}")
    track = _odometry(odometry, start_ns, map_origin).track
    check_track(track, TRUTH_LAYOUT)
    mat_nb = mat_nb_from_ros(np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                        m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odometry]))
    nav = NavSolution(lat_rad=track.lat_rad, lon_rad=track.lon_rad, height_m=track.height_m,
                      velocity_n=track.velocity_n, quat_nb=quat_from_dcm_array(mat_nb))
    fix_time = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in fixes
                         if int(m.status.status) != NAV_SAT_STATUS_NO_FIX])
    week, sow = gps_week_and_start_sow(start_ns)
    rate = run.get("gnss_rate_hz")
    return Truth(source=source, time_s=track.time_s, nav=nav, lever_arm_v_m=lever_arm_v(run), fix_time_s=fix_time,
                 gnss_rate_hz=None if rate is None else float(rate), map_origin=map_origin, start_time_unix_ns=start_ns,
                 gps_week=week, gps_start_sow=sow, run=run)
