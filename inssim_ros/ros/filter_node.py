"""``inssim_filter_node``: the reference filter live, as a user's filter under test would run.

    inssim_filter_node [--ros-args -p scenario:=FILE -p progress_topic:=filter/progress ... --params-file FILE ...]

Subscribes ``imu/data_raw`` (sensor_msgs/Imu), ``gnss/fix`` (NavSatFix) and ``gnss/vel``
(TwistWithCovarianceStamped, ENU components, or the antenna velocity in ``base_frame``), with ``use_odometer``
``odom/wheel`` (Odometry) and with ``use_heading`` ``gnss/heading`` (Imu, orientation only), and publishes
``filter/odom`` (nav_msgs/Odometry: the pose of the IMU point in the ENU ``map`` frame with its covariance,
the velocity and rate in ``base_frame``, FLU) for every IMU epoch.

Like ``inssim_filter`` it starts from the truth at t = 0: the scenario's initial state (the same file the
simulator runs), the first IMU message being the interval that ends at the first epoch (start the simulator
with ``wait_for_subscribers``). Its noise settings are the scenario's IMU model, its lever arm the scenario's.

Messages of one epoch on different topics may arrive in any order. An IMU epoch that is not a GNSS epoch (of
the scenario's receiver) is filtered at once; a GNSS epoch waits for its fix (and velocity), or for a later
fix, or for IMU messages :data:`FALLBACK_LAG_S` newer (a silent outage); a fix later than that is counted and
not used. An odometer epoch waits for its speed and a GNSS epoch for its heading in the same way, when they are
used; ``nhc_std_mps`` > 0 adds the non-holonomic constraint (at the odometer's epochs, or 10 Hz).
It ends by itself when the simulator's run has ended: once the IMU topic's publisher has gone and nothing has
arrived for :data:`INPUT_QUIET_S` (or at SIGINT / SIGTERM), every buffered epoch is filtered and published, and
it exits once its subscribers have acknowledged them. With ``progress_topic`` it publishes
the stamp of the last epoch it filtered (a std_msgs/Header), for the simulator's ``pace_topic``: the
simulator then runs exactly as fast as the filter. Both modes give the same estimates for the same data.

The command line is read before the node starts (:mod:`inssim_ros.ros.parameters`): an argument outside
``--ros-args``, a parameter it does not have, or a value of the wrong type, not finite (``nhc_std_mps:=nan``), out
of range, or not a valid topic or frame name is refused with one line (exit 2), before anything is subscribed or
waited for, as is a parameter file that is not a ROS 2 one; so is a scenario it cannot run with.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rclpy
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import Header

from inssim_ros.analysis.filter_run import (
    AidingChoice,
    aiding_models,
    aiding_settings,
    constraint_measurements,
    initial_imu_state,
    settings_for,
    vehicle_euler,
)
from inssim_ros.core.filter.reference_filter import GnssFixes, Measurements, ReferenceFilter
from inssim_ros.core.nav.attitude import (
    dcm_from_euler_array,
    dcm_from_quat_array,
    euler_from_quat_array,
    quat_from_euler_array,
)
from inssim_ros.core.nav.earth import geodetic_to_ecef, geodetic_to_enu
from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.core.sensors.gnss import epoch_timing
from inssim_ros.core.sensors.sampling import epoch_step
from inssim_ros.core.truth.motion import TruthStream
from inssim_ros.paths import default_scenario
from inssim_ros.process import ExitStatus, received_signal, signal_name, signal_status, working
from inssim_ros.ros.estimates import (
    enu_velocity_n,
    fix_position_std_n,
    heading_from_orientation,
    imu_increments,
    stamp_ns,
)
from inssim_ros.ros.frames import enu_covariance_to_ned, frd_covariance_to_flu, frd_to_flu, quat_nb_to_ros
from inssim_ros.ros.node_parameters import (
    ParameterError,
    check_overrides,
    declare_parameters,
    start_ros,
)
from inssim_ros.ros.pacing import ACK_TIMEOUT_S
from inssim_ros.ros.parameters import FILTER, ParameterSpec

NODE_NAME = "inssim_filter_node"
READY_LINE = "filtering"
FALLBACK_LAG_S = 1.0
INPUT_QUIET_S = 0.5  # the simulator's IMU publisher gone and nothing new for this long: the input has ended
GRAPH_CHECK_PERIOD_S = 0.1  # how often the graph is asked whether the simulator still publishes
NAV_SAT_STATUS_NO_FIX = -1
PARAMETERS: dict[str, ParameterSpec] = dict(FILTER.parameters)  # the table: inssim_ros.ros.parameters


def _ros_vector(message_vector) -> np.ndarray:
    return np.array([message_vector.x, message_vector.y, message_vector.z])


class FilterNode(Node):
    """The reference filter on the simulator's topics (module docstring)."""

    def __init__(self, *, parameter_overrides: list | None = None, shared_parameters: Mapping[str, str] | None = None,
                 **kwargs) -> None:
        super().__init__(NODE_NAME, parameter_overrides=parameter_overrides, **kwargs)
        # ParameterError for a bad value or an unknown parameter (checked as the command line's): said by main().
        values = declare_parameters(self, FILTER)
        check_overrides(self, FILTER, shared_parameters or {}, self.get_logger().info)
        path = Path(values["scenario"]) if values["scenario"] else default_scenario()
        self.scenario = load_scenario(path)  # ScenarioError: said by main()
        self.scenario_path = path
        choice = self._aiding_choice(values)
        odometer, heading = aiding_models(self.scenario)
        if choice.odometer and odometer is None:
            raise ScenarioError(str(path), "odometer", "use_odometer needs an odometer block")
        if choice.heading and heading is None:
            raise ScenarioError(str(path), "gnss.heading", "use_heading needs a gnss.heading block")
        truth = TruthStream(self.scenario)
        self.rate_hz = truth.imu_rate_hz
        self.dt = 1.0 / self.rate_hz
        errors = self.scenario.imu_errors
        self.mounting = errors.mounting_rad
        self._mat_vb = dcm_from_euler_array(self.mounting)  # C_b^v
        self._last_euler = np.array(euler_from_quat_array(truth.initial.quat_nb[None, :])[0])
        lever = None if self.scenario.gnss is None else self.scenario.gnss.lever_arm_b_m
        self.settings = aiding_settings(
            settings_for(errors, lever, use_velocity=bool(values["use_gnss_velocity"]), gravity=self.scenario.gravity),
            choice, mounting_rad=self.mounting, odometer=odometer, heading=heading)
        start = truth.initial
        self.origin = (start.lat_rad, start.lon_rad, start.height_m)
        self.filter = ReferenceFilter(initial_imu_state(start, self.mounting), self.settings, imu_interval_s=self.dt)
        self.map_frame, self.base_frame = str(values["map_frame"]), str(values["base_frame"])
        self.fallback_ns = round(FALLBACK_LAG_S * 1e9)
        self._imu: deque[tuple[int, np.ndarray, np.ndarray]] = deque()
        self._fixes: dict[int, NavSatFix] = {}
        self._no_fix: set[int] = set()
        self._velocities: dict[int, TwistWithCovarianceStamped] = {}
        self.processed_ns = -1
        self._first_imu_ns: int | None = None
        self._latest_imu_ns = self._fix_watermark_ns = self._velocity_watermark_ns = -1
        receiver = self.scenario.gnss
        self.gnss_step, self.gnss_delay = (0, 0) if receiver is None else epoch_timing(receiver, self.rate_hz)
        self.counts = {"imu": 0, "fixes_used": 0, "late_fixes": 0, "published": 0}
        vehicle = self.settings.vehicle
        self.use_speeds = vehicle is not None and vehicle.use_odometer
        self.odometer_step = (epoch_step(self.scenario.odometer.rate_hz, self.rate_hz, field="odometer.rate_hz")
                              if self.use_speeds else 0)
        self.use_headings = self.settings.heading is not None
        self._speeds: dict[int, float] = {}
        self._headings: dict[int, float] = {}
        self._speed_watermark_ns = self._heading_watermark_ns = -1
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=int(values["qos_depth"]),
                         reliability=QoSReliabilityPolicy.RELIABLE)
        self.imu_topic = str(values["imu_topic"])
        self._inputs = [(Imu, values["imu_topic"], self._on_imu), (NavSatFix, values["gnss_fix_topic"], self._on_fix),
                        (TwistWithCovarianceStamped, values["gnss_velocity_topic"], self._on_velocity)]
        if self.use_speeds:
            self._inputs.append((Odometry, values["odometer_topic"], self._on_speed))
        if self.use_headings:
            self._inputs.append((Imu, values["gnss_heading_topic"], self._on_heading))
        self._qos = qos
        self.wait_for_subscribers = int(values["wait_for_subscribers"])
        if self.wait_for_subscribers == 0:
            self.subscribe_inputs()
        self.publisher = self.create_publisher(Odometry, values["output_topic"], qos)
        self.progress = (self.create_publisher(Header, values["progress_topic"], qos) if values["progress_topic"]
                         else None)
        self.output_topic = values["output_topic"]
        self._angular_variance = self.settings.gyro.white_density**2 * self.rate_hz
        self.filter.run(np.zeros((0, 3)), np.zeros((0, 3)))  # load the compiled kernels before any message

    def subscribe_inputs(self) -> None:
        """Subscribe to the IMU and GNSS topics (at once, or once ``wait_for_subscribers`` are there: :func:`main`)."""
        for message_type, topic, callback in self._inputs:
            self.create_subscription(message_type, topic, callback, self._qos)

    def _aiding_choice(self, values: dict) -> AidingChoice:
        nhc_std = float(values["nhc_std_mps"])
        if nhc_std < 0.0:
            raise ValueError(f"nhc_std_mps must be >= 0, got {nhc_std:g}")
        return AidingChoice(odometer=bool(values["use_odometer"]), nhc=nhc_std > 0.0,
                            heading=bool(values["use_heading"]), nhc_std_mps=nhc_std or 1.0)

    def describe(self) -> str:
        """The ready line."""
        return (f"{READY_LINE} {self.scenario.name} ({self.scenario_path}), IMU {self.rate_hz:g} Hz, "
                f"from the truth at t = 0: {self.resolve_topic_name(self.output_topic)}")

    def _on_imu(self, message: Imu) -> None:
        stamp = stamp_ns(message)
        self._imu.append((stamp, *imu_increments(message, self.dt)))
        if self._first_imu_ns is None:
            self._first_imu_ns = stamp
        self._latest_imu_ns = max(self._latest_imu_ns, stamp)
        self.counts["imu"] += 1
        self.process()

    def _on_fix(self, message: NavSatFix) -> None:
        stamp = stamp_ns(message)
        self._fix_watermark_ns = max(self._fix_watermark_ns, stamp)
        if stamp <= self.processed_ns:
            if int(message.status.status) != NAV_SAT_STATUS_NO_FIX:
                self.counts["late_fixes"] += 1
        elif int(message.status.status) == NAV_SAT_STATUS_NO_FIX:
            self._no_fix.add(stamp)
        else:
            self._fixes[stamp] = message
        self.process()

    def _on_velocity(self, message: TwistWithCovarianceStamped) -> None:
        stamp = stamp_ns(message)
        self._velocity_watermark_ns = max(self._velocity_watermark_ns, stamp)
        if stamp > self.processed_ns:
            self._velocities[stamp] = message
        self.process()

    def _on_speed(self, message: Odometry) -> None:
        stamp = stamp_ns(message)
        self._speed_watermark_ns = max(self._speed_watermark_ns, stamp)
        if stamp > self.processed_ns:
            self._speeds[stamp] = float(message.twist.twist.linear.x)
        self.process()

    def _on_heading(self, message: Imu) -> None:
        stamp = stamp_ns(message)
        self._heading_watermark_ns = max(self._heading_watermark_ns, stamp)
        if stamp > self.processed_ns:
            self._headings[stamp] = heading_from_orientation(message)
        self.process()

    def _epoch(self, stamp: int) -> int:
        """The IMU epoch of a stamp (the first IMU message is epoch 1)."""
        return round((stamp - self._first_imu_ns) * 1e-9 * self.rate_hz) + 1

    def _is_gnss_epoch(self, stamp: int) -> bool:
        if self.gnss_step == 0 or self._first_imu_ns is None:
            return False
        epoch = self._epoch(stamp)
        return epoch >= self.gnss_step + self.gnss_delay and (epoch - self.gnss_delay) % self.gnss_step == 0

    def _ready(self, stamp: int) -> bool:
        """Whether everything of this epoch that will come has come (module docstring)."""
        if self._latest_imu_ns - stamp >= self.fallback_ns:
            return True
        if self.use_speeds and self._epoch(stamp) % self.odometer_step == 0 and stamp not in self._speeds \
                and self._speed_watermark_ns <= stamp:
            return False
        if not self._is_gnss_epoch(stamp) or stamp in self._no_fix:
            return True
        if stamp not in self._fixes:
            return self._fix_watermark_ns > stamp
        if self.use_headings and stamp not in self._headings and self._heading_watermark_ns <= stamp:
            return False
        return (not self.settings.use_velocity or stamp in self._velocities
                or self._velocity_watermark_ns > stamp)

    def _aiding_arrays(self, stamps: list[int]) -> tuple[Measurements | None, Measurements | None]:
        """The vehicle updates (speeds, or the constraint alone) and headings of these epochs, by row."""
        vehicle = None
        if self.settings.vehicle is not None:
            if self.use_speeds:
                rows = [(row, self._speeds.pop(stamp)) for row, stamp in enumerate(stamps) if stamp in self._speeds]
                vehicle = Measurements(np.array([r for r, _ in rows], dtype=np.int64), np.array([v for _, v in rows]))
            else:
                vehicle = constraint_measurements(np.array([self._epoch(stamp) for stamp in stamps]), self.rate_hz)
        headings = None
        if self.use_headings:
            rows = [(row, self._headings.pop(stamp)) for row, stamp in enumerate(stamps) if stamp in self._headings]
            headings = Measurements(np.array([r for r, _ in rows], dtype=np.int64), np.array([v for _, v in rows]))
        return vehicle, headings

    def _fix_arrays(self, stamps: list[int]) -> GnssFixes:
        rows, position, std, velocity, velocity_std = [], [], [], [], []
        for row, stamp in enumerate(stamps):
            fix = self._fixes.pop(stamp, None)
            twist = self._velocities.pop(stamp, None)
            if fix is None:
                continue
            rows.append(row)
            position.append(geodetic_to_ecef(np.radians(fix.latitude), np.radians(fix.longitude), fix.altitude))
            std.append(fix_position_std_n(fix))
            twist_velocity, twist_std = enu_velocity_n(twist)
            velocity.append(self._body_velocity_n(twist) if self._in_body_frame(twist) else twist_velocity)
            velocity_std.append(twist_std)
        self.counts["fixes_used"] += len(rows)
        if not rows:
            return GnssFixes.none()
        return GnssFixes(rows=np.array(rows, dtype=np.int64), position_e=np.array(position),
                         position_std_m=np.array(std), velocity_n=np.array(velocity),
                         velocity_std_mps=np.array(velocity_std))

    def _in_body_frame(self, twist: TwistWithCovarianceStamped | None) -> bool:
        """Whether a GNSS velocity message holds the antenna velocity in the vehicle frame (not ENU components)."""
        return twist is not None and twist.header.frame_id == self.base_frame

    def _body_velocity_n(self, twist: TwistWithCovarianceStamped) -> np.ndarray:
        """NED antenna velocity of a vehicle-frame (FLU) GNSS velocity, through the latest attitude estimate."""
        mat_nv = dcm_from_quat_array(quat_from_euler_array(self._last_euler))
        return mat_nv @ frd_to_flu(_ros_vector(twist.twist.twist.linear))

    def process(self, *, everything: bool = False) -> None:
        """Filter the buffered IMU epochs that are ready (all of them with ``everything``) and publish them."""
        ready = []
        while self._imu and (everything or self._ready(self._imu[0][0])):
            ready.append(self._imu.popleft())
        if not ready:
            return
        stamps = [stamp for stamp, _, _ in ready]
        fixes = self._fix_arrays(stamps)
        vehicle, headings = self._aiding_arrays(stamps)
        output = self.filter.run(np.array([r[1] for r in ready]), np.array([r[2] for r in ready]), fixes,
                                 vehicle=vehicle, headings=headings)
        self.processed_ns = stamps[-1]
        for late in (self._speeds, self._headings):
            for stamp in [s for s in late if s <= self.processed_ns]:
                del late[stamp]
        for stamp in [s for s in self._fixes if s <= self.processed_ns]:
            del self._fixes[stamp]
            self.counts["late_fixes"] += 1
        for stamp in [s for s in self._velocities if s <= self.processed_ns]:
            del self._velocities[stamp]
        self._no_fix = {s for s in self._no_fix if s > self.processed_ns}
        self._publish(stamps, output, np.array([r[1] for r in ready]))
        if self.progress is not None:
            header = Header()
            header.stamp.sec, header.stamp.nanosec = divmod(self.processed_ns, 1_000_000_000)
            self.progress.publish(header)

    def _publish(self, stamps: list[int], output, dtheta_b: np.ndarray) -> None:
        euler, _ = vehicle_euler(output, self.mounting)
        self._last_euler = euler[-1]
        mat_nv = dcm_from_quat_array(quat_from_euler_array(euler))
        position = geodetic_to_enu(output.nav.lat_rad, output.nav.lon_rad, output.nav.height_m,
                                   origin_lat_rad=self.origin[0], origin_lon_rad=self.origin[1],
                                   origin_height_m=self.origin[2])
        orientation = quat_nb_to_ros(quat_from_euler_array(euler))
        velocity_v = np.einsum("nji,nj->ni", mat_nv, output.nav.velocity_n)  # C_n^v v^n
        velocity_flu = frd_to_flu(velocity_v)
        gyro_bias, gyro_scale = output.sensor_errors[:, 0:3], output.sensor_errors[:, 6:9]
        rate_b = (dtheta_b / self.dt - gyro_bias) / (1.0 + gyro_scale)  # compensated, as the filter used it
        rate_flu = frd_to_flu(rate_b @ self._mat_vb.T)  # w^v = C_b^v w^b
        n = len(stamps)
        pose_covariance = np.zeros((n, 6, 6))
        pose_covariance[:, :3, :3] = enu_covariance_to_ned(
            output.std[:, 0:3, None] ** 2 * np.eye(3))  # NED -> ENU: the flip is its own inverse
        pose_covariance[:, 3:, 3:] = enu_covariance_to_ned(output.attitude_covariance_n)
        twist_covariance = np.zeros((n, 6, 6))
        velocity_cov_n = output.std[:, 3:6, None] ** 2 * np.eye(3)
        twist_covariance[:, :3, :3] = frd_covariance_to_flu(np.swapaxes(mat_nv, 1, 2) @ velocity_cov_n @ mat_nv)
        twist_covariance[:, 3:, 3:] = np.diag(self._angular_variance)
        rows = zip(stamps, position.tolist(), orientation.tolist(), velocity_flu.tolist(), rate_flu.tolist(),
                   pose_covariance.reshape(n, 36).tolist(), twist_covariance.reshape(n, 36).tolist(), strict=True)
        for stamp, xyz, quat, linear, angular, pose_cov, twist_cov in rows:
            message = Odometry()
            message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            message.header.frame_id = self.map_frame
            message.child_frame_id = self.base_frame
            pose = message.pose.pose
            pose.position.x, pose.position.y, pose.position.z = xyz
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = quat
            message.pose.covariance = pose_cov
            twist = message.twist.twist
            twist.linear.x, twist.linear.y, twist.linear.z = linear
            twist.angular.x, twist.angular.y, twist.angular.z = angular
            message.twist.covariance = twist_cov
            self.publisher.publish(message)
        self.counts["published"] += len(stamps)

    def flush(self) -> None:
        """Filter and publish every buffered epoch, and wait until the subscribers have them (at shutdown; an
        acknowledgement can wait for the writer's next periodic heartbeat, up to 3 s: :mod:`inssim_ros.ros.pacing`)."""
        self.process(everything=True)
        self.publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))

    def spin_until_input_ends(self, executor: EventsExecutor) -> None:
        """Take the input until the simulator's run has ended (its IMU publisher has come and gone, and nothing new
        has arrived for :data:`INPUT_QUIET_S`), a signal, or shutdown."""
        seen, last_count, quiet_since, checked = False, -1, time.monotonic(), -math.inf
        while rclpy.ok() and received_signal() is None:
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            if now - checked < GRAPH_CHECK_PERIOD_S:
                continue
            checked = now
            present = self.count_publishers(self.imu_topic) > 0
            seen = seen or present
            if present or not seen or self.counts["imu"] != last_count:
                last_count, quiet_since = self.counts["imu"], now
            elif now - quiet_since >= INPUT_QUIET_S:
                return

    def summary(self) -> str:
        """The last line."""
        c = self.counts
        return (f"done: {c['imu']} IMU messages, {c['published']} estimates published, "
                f"{c['fixes_used']} fixes used, {c['late_fixes']} late fixes not used")


def main(args: list[str] | None = None) -> int:
    """Entry point (``inssim_filter_node``); returns the exit status."""
    command = start_ros(FILTER, NODE_NAME, sys.argv if args is None else args)
    if isinstance(command, int):
        return command
    logger = rclpy.logging.get_logger(NODE_NAME)  # until the node exists (then the node's, which reaches /rosout)
    node = None
    status = ExitStatus.OK
    try:
        try:
            node = FilterNode(shared_parameters=command.shared_parameters())
        except ParameterError as exc:
            logger.error(f"error: {exc}{command.set_in(exc.parameter)}")
            return ExitStatus.BAD_INPUT
        except (ScenarioError, ValueError) as exc:  # the scenario, or its GNSS timing
            logger.error(f"error: parameter scenario: {exc}")
            return ExitStatus.BAD_INPUT
        logger = node.get_logger()
        executor = EventsExecutor()  # a C++ event loop: a fraction of the SingleThreadedExecutor's cost per message
        executor.add_node(node)
        with working():
            while (node.publisher.get_subscription_count() < node.wait_for_subscribers and rclpy.ok()
                   and received_signal() is None):
                executor.spin_once(timeout_sec=0.05)
            if node.wait_for_subscribers:
                node.subscribe_inputs()
            logger.info(node.describe())
            node.spin_until_input_ends(executor)
            node.flush()
            signum = received_signal()
            if signum is not None:
                status = signal_status(signum)
                logger.info(f"interrupted by {signal_name(signum)}; {node.summary().removeprefix('done: ')}")
            else:
                logger.info(node.summary())
    except ExternalShutdownException:
        status = ExitStatus.INTERRUPTED
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
