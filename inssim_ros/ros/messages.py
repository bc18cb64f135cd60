"""ROS 2 messages from the sample stream: what the live node publishes and the bag writer records.

One :class:`MessageFactory` turns each :class:`~inssim_ros.core.sample_stream.SampleChunk` into the
serialized messages (CDR bytes, vectorized per chunk: :mod:`inssim_ros.ros.cdr`) of its epochs, in
publishing order (per epoch: Imu, then NavSatFix and GNSS velocity on
GNSS epochs, then the truth Odometry on truth epochs), each with its topic key and stamp. Frames
(SPEC section 7, REP-103/105/145), all conversions through :mod:`inssim_ros.ros.frames`:

- ``Imu`` (frame ``imu_link``): ``angular_velocity = dtheta~/dt``, ``linear_acceleration = dvel~/dt`` in FLU;
  covariances diagonal, the white-noise variance of one sample (``N^2 / dt``); orientation unknown
  (``orientation_covariance[0] = -1``) unless published, then the true attitude of the IMU frame, its covariance
  diagonal at :data:`TRUE_ORIENTATION_VARIANCE_RAD2` (exact: the rounding of a double, machine epsilon squared).
- ``NavSatFix`` (frame ``gnss_link``): degrees, ellipsoidal height, ENU diagonal covariance
  ``COVARIANCE_TYPE_DIAGONAL_KNOWN``; during an outage status ``NO_FIX``, NaN values, covariance unknown.
- GNSS velocity, ``TwistWithCovarianceStamped``, only with a fix (drivers publish none in an outage), by
  :class:`VelocityFrame`: ``enu``, the antenna velocity's ENU components in a world-fixed frame (``enu``) so that a
  filter such as robot_localization does not rotate it, or ``body``, the same velocity in ``base_link`` (FLU) with
  its covariance rotated there; angular part not measured (variance 1e6 on its diagonal).
- ``Odometry``: pose of the IMU point in ``map`` (ENU tangent plane at the initial position, exact through
  ECEF) with the vehicle attitude, twist in ``base_link`` (FLU), covariance zero (truth).
- Wheel odometer, ``nav_msgs/Odometry`` as ros2_control's diff_drive_controller publishes it (header ``odom``,
  twist in the child frame): child ``wheel_link`` (the measured wheel's contact point, placed by ``/tf_static``),
  ``twist.linear.x`` the measured speed with its variance; the rest of the twist and the pose are not measured
  (zero, variance 1e6: a filter fuses only the forward speed, or adds its own non-holonomic constraint).
- Dual-antenna heading, ``sensor_msgs/Imu`` with orientation only, as GNSS drivers publish it for
  robot_localization: frame ``gnss_heading_link`` (x along the baseline, placed by ``/tf_static``), orientation =
  that frame's in ENU from the measured heading and pitch with roll 0 (roll variance 1e6, pitch and yaw variances
  from the configured 1-sigma), angular velocity and acceleration unknown (covariance[0] = -1); only with a fix.
- Barometer, ``sensor_msgs/FluidPressure`` (frame ``base_link``, the IMU point): Pa, variance the white noise and
  drift's. Magnetometer, ``sensor_msgs/MagneticField`` (frame ``imu_link``, FLU), tesla, diagonal covariance.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from enum import Enum
from fractions import Fraction

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import FluidPressure, Imu, MagneticField, NavSatFix, NavSatStatus

from inssim_ros.core.nav.attitude import quat_from_dcm_array, quat_from_euler_array, quat_mul_array
from inssim_ros.core.nav.earth import geodetic_to_enu
from inssim_ros.core.sample_stream import SampleChunk, SampleStream
from inssim_ros.core.scenario.scenario import Scenario
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.ros.cdr import ENCAPSULATION_LE, Layout, raw_rows, set_stamps, split_raw
from inssim_ros.ros.frames import (
    frd_covariance_to_flu,
    frd_to_flu,
    ned_to_enu,
    ned_variances_to_enu,
    quat_nb_to_ros,
)
from inssim_ros.ros.transforms import pose_tf_block

NANOSECONDS = 1_000_000_000
_NO_ORIENTATION = [0.0, 0.0, 0.0, 1.0]
_UNKNOWN_COVARIANCE = np.array([-1.0] + [0.0] * 8)  # REP-145: the quantity is not given
# publish_orientation gives the true attitude: exact up to its rounding to double precision, so its variance is that
# rounding's, a known covariance (all zeros would say "unknown" to a sensor_msgs/Imu reader).
TRUE_ORIENTATION_VARIANCE_RAD2 = float(np.finfo(np.float64).eps) ** 2
UNMEASURED_VARIANCE = 1e6


class Topic(Enum):
    """The data topics (their names and frames are node parameters)."""

    IMU = "imu"
    GNSS_FIX = "gnss_fix"
    GNSS_VELOCITY = "gnss_velocity"
    GNSS_HEADING = "gnss_heading"
    ODOMETER = "odometer"
    BAROMETER = "barometer"
    MAGNETOMETER = "magnetometer"
    TRUTH = "truth"
    TF = "tf"  # the truth's map -> base_link on /tf (tf2_msgs/TFMessage), when asked for


MESSAGE_TYPES = {Topic.IMU: Imu, Topic.GNSS_FIX: NavSatFix, Topic.GNSS_VELOCITY: TwistWithCovarianceStamped,
                 Topic.GNSS_HEADING: Imu, Topic.ODOMETER: Odometry, Topic.BAROMETER: FluidPressure,
                 Topic.MAGNETOMETER: MagneticField, Topic.TRUTH: Odometry}
# Default topic names, declared once (the node, the filter node and the Python API take them from here). The IMU
# topic follows the imu_tools convention: data_raw without orientation, data with it (and imu/mag).
DEFAULT_TOPICS = {Topic.GNSS_FIX: "gnss/fix", Topic.GNSS_VELOCITY: "gnss/vel", Topic.GNSS_HEADING: "gnss/heading",
                  Topic.ODOMETER: "odom/wheel", Topic.BAROMETER: "barometer/pressure", Topic.MAGNETOMETER: "imu/mag",
                  Topic.TRUTH: "ground_truth/odom"}
# Per epoch, the messages go out in this order (the IMU first, the truth last).
PUBLISHING_ORDER = (Topic.IMU, Topic.GNSS_FIX, Topic.GNSS_VELOCITY, Topic.GNSS_HEADING, Topic.ODOMETER,
                    Topic.BAROMETER, Topic.MAGNETOMETER, Topic.TRUTH, Topic.TF)
AIDING_TOPICS = {Topic.GNSS_HEADING, Topic.ODOMETER, Topic.BAROMETER, Topic.MAGNETOMETER}
AIDING_ORDER = tuple(topic for topic in PUBLISHING_ORDER if topic in AIDING_TOPICS)
# The aiding sensors sampling at their own rate (Topic.value: the Scenario attribute and the SampleChunk field).
AIDING_RATE_TOPICS = (Topic.ODOMETER, Topic.BAROMETER, Topic.MAGNETOMETER)


def scenario_topics(scenario: Scenario) -> list[Topic]:
    """The data topics a scenario has messages on (in :data:`PUBLISHING_ORDER`; the truth's /tf aside)."""
    gnss = scenario.gnss
    present = {Topic.IMU: True, Topic.GNSS_FIX: gnss is not None, Topic.GNSS_VELOCITY: gnss is not None,
               Topic.GNSS_HEADING: gnss is not None and gnss.heading is not None, Topic.TRUTH: True,
               **{topic: getattr(scenario, topic.value) is not None for topic in AIDING_RATE_TOPICS}}
    return [topic for topic in PUBLISHING_ORDER if present.get(topic, False)]
IMU_TOPIC_RAW, IMU_TOPIC_ORIENTED = "imu/data_raw", "imu/data"


class VelocityFrame(Enum):
    """The frame the GNSS velocity is given in."""

    ENU = "enu"  # world-fixed ENU axes at the antenna (frame id FrameIds.enu)
    BODY = "body"  # the vehicle's axes, FLU (frame id FrameIds.base)


@dataclass(frozen=True)
class FrameIds:
    """Frame ids of the messages."""

    imu: str = "imu_link"
    gnss: str = "gnss_link"
    map: str = "map"
    base: str = "base_link"
    enu: str = "enu"
    odom: str = "odom"
    wheel: str = "wheel_link"
    heading: str = "gnss_heading_link"

    def velocity(self, convention: VelocityFrame) -> str:
        """The frame id of the GNSS velocity in ``convention``."""
        return {VelocityFrame.ENU: self.enu, VelocityFrame.BODY: self.base}[convention]


class StampGrid:
    """``stamp_k = start + k / rate`` in integer nanoseconds, exact (the rate as a binary fraction)."""

    def __init__(self, start_ns: int, rate_hz: float) -> None:
        self.start_ns = int(start_ns)
        self._period = Fraction(NANOSECONDS) / Fraction(rate_hz)

    def __call__(self, epoch: int) -> int:
        """The stamp of epoch ``epoch``."""
        return self.start_ns + round(epoch * self._period)

    def stamps(self, epochs: np.ndarray) -> np.ndarray:
        """Stamps of many epochs (int64 ns); exact integer arithmetic when the period is whole nanoseconds."""
        if self._period.denominator == 1:
            return self.start_ns + np.asarray(epochs, dtype=np.int64) * int(self._period)
        return np.array([self(int(epoch)) for epoch in epochs], dtype=np.int64)


@dataclass(frozen=True)
class EpochMessages:
    """The messages of one IMU epoch, in publishing order."""

    epoch: int
    stamp_ns: int
    messages: tuple[tuple[Topic, bytes], ...]  # serialized (CDR) payloads


@dataclass(frozen=True)
class TopicBlock:
    """One topic's messages in a chunk: the chunk rows they belong to and their bytes, one row each."""

    rows: np.ndarray  # (k,) sorted rows of the chunk
    raw: np.ndarray  # (k, message size) uint8


@dataclass
class ChunkBlocks:
    """A chunk's messages as byte blocks: the epochs, their stamps and each topic's :class:`TopicBlock`."""

    epochs: np.ndarray  # (n,)
    stamps_ns: np.ndarray  # (n,) int64
    topics: dict[Topic, TopicBlock]


@dataclass
class ChunkPayloads:
    """A chunk's payloads: one IMU message per row; GNSS (fix, velocity) and truth by row where they occur."""

    epochs: list[int]
    stamps_ns: list[int]
    imu: list[bytes]
    gnss: dict[int, tuple[bytes, bytes | None]]  # (fix, velocity; None without a fix)
    truth: dict[int, bytes]
    tf: dict[int, bytes]
    aiding: dict[Topic, dict[int, bytes]]  # the aiding sensors' messages (AIDING_TOPICS) by row


def truth_step(imu_rate_hz: float, truth_rate_hz: float) -> int:
    """IMU epochs per truth message (``truth_rate_hz`` 0: every epoch); ValueError if the rate does not divide."""
    truth_rate = imu_rate_hz if truth_rate_hz == 0.0 else truth_rate_hz
    ratio = imu_rate_hz / truth_rate
    step = round(ratio)
    if step < 1 or abs(ratio - step) > 1e-9 * ratio:
        raise ValueError(f"truth_rate_hz {truth_rate_hz:g} must divide the IMU rate {imu_rate_hz:g} Hz")
    return step


class MessageFactory:
    """Messages for a :class:`SampleStream`'s chunks.

    Parameters
    ----------
    stream : SampleStream
        The stream the chunks come from (its models give the covariances).
    start_ns : int
        Stamp of epoch 0 (the scenario's t = 0), nanoseconds since the epoch.
    truth_rate_hz : float
        Odometry rate; must divide the IMU rate (0: the IMU rate).
    publish_orientation : bool
        Fill the Imu orientation with the true attitude.
    frames : FrameIds
        Frame ids.
    velocity_frame : VelocityFrame
        The GNSS velocity's frame convention.
    tf_rate_hz : float, optional
        Rate of the truth's ``map -> base_link`` transform (:data:`Topic.TF`); must divide the IMU rate (0: the
        IMU rate); None: no transform.
    """

    def __init__(self, stream: SampleStream, *, start_ns: int, truth_rate_hz: float = 0.0,
                 publish_orientation: bool = False, frames: FrameIds | None = None,
                 velocity_frame: VelocityFrame = VelocityFrame.ENU, tf_rate_hz: float | None = None) -> None:
        self.stream = stream
        self.frames = frames or FrameIds()
        self.publish_orientation = publish_orientation
        self.velocity_frame = velocity_frame
        rate = stream.imu_rate_hz
        self.dt = 1.0 / rate
        self.grid = StampGrid(start_ns, rate)
        self.truth_step = truth_step(rate, truth_rate_hz)
        self.tf_step = None if tf_rate_hz is None else truth_step(rate, tf_rate_hz)
        errors = stream.imu_errors
        self._gyro_covariance = _diagonal(errors.gyro.white_noise_density**2 / self.dt)
        self._accel_covariance = _diagonal(errors.accel.white_noise_density**2 / self.dt)
        self._orientation_covariance = (_diagonal(np.full(3, TRUE_ORIENTATION_VARIANCE_RAD2)) if publish_orientation
                                        else np.array([-1.0] + [0.0] * 8))
        self._layouts = message_layouts(self.frames, velocity_frame)
        self._quat_bv = quat_from_dcm_array(stream.mat_vb.T)  # q_b^v
        initial = stream.truth.initial
        self._origin = (initial.lat_rad, initial.lon_rad, initial.height_m)
        gnss = stream.gnss_model
        scenario = stream.scenario
        if gnss is not None and gnss.heading is not None:
            self._heading_covariance = _diagonal([UNMEASURED_VARIANCE, gnss.heading.pitch_std_rad**2,
                                                  gnss.heading.heading_std_rad**2])
        if scenario.odometer is not None:
            self._wheel_twist_covariance = _diagonal([scenario.odometer.speed_variance(), *[UNMEASURED_VARIANCE] * 5])
        if scenario.magnetometer is not None:
            self._field_covariance = _diagonal(scenario.magnetometer.noise_t**2)  # FRD and FLU variances alike

    def blocks(self, chunk: SampleChunk) -> ChunkBlocks:
        """The serialized messages of ``chunk`` as byte blocks (one row of bytes per message), by topic."""
        epochs = chunk.truth.epoch
        stamps = self.grid.stamps(epochs)
        first = int(epochs[0])
        topics = {Topic.IMU: TopicBlock(np.arange(len(epochs)), raw_rows(self._imu_block(chunk, stamps)))}
        if chunk.gnss is not None and len(chunk.gnss):
            rows = chunk.gnss.epoch - first
            fixes, velocities, known = self._gnss_blocks(chunk, stamps[rows])
            topics[Topic.GNSS_FIX] = TopicBlock(rows, raw_rows(fixes))
            topics[Topic.GNSS_VELOCITY] = TopicBlock(rows[known], raw_rows(velocities)[known])  # only with a fix
            if chunk.gnss.heading is not None:
                heading_rows = np.flatnonzero(~np.isnan(chunk.gnss.heading.heading_rad))
                topics[Topic.GNSS_HEADING] = TopicBlock(rows[heading_rows], raw_rows(
                    self._heading_block(chunk, heading_rows, stamps[rows[heading_rows]])))
        makers = {Topic.ODOMETER: self._wheel_block, Topic.BAROMETER: self._pressure_block,
                  Topic.MAGNETOMETER: self._field_block}
        for topic in AIDING_RATE_TOPICS:
            samples = getattr(chunk, topic.value)
            if samples is not None and len(samples):
                sensor_rows = samples.epoch - first
                topics[topic] = TopicBlock(sensor_rows, raw_rows(makers[topic](samples, stamps[sensor_rows])))
        truth_rows = np.flatnonzero(epochs % self.truth_step == 0)
        topics[Topic.TRUTH] = TopicBlock(truth_rows, raw_rows(self._odometry_block(chunk, truth_rows,
                                                                                 stamps[truth_rows])))
        if self.tf_step is not None:
            tf_rows = np.flatnonzero(epochs % self.tf_step == 0)
            position, orientation = self._truth_pose(chunk, tf_rows)
            topics[Topic.TF] = TopicBlock(tf_rows, raw_rows(pose_tf_block(self.frames.map, self.frames.base,
                                                                          stamps[tf_rows], position, orientation)))
        return ChunkBlocks(epochs=epochs, stamps_ns=stamps, topics=topics)

    def payloads(self, chunk: SampleChunk) -> ChunkPayloads:
        """The serialized messages (CDR bytes, :mod:`inssim_ros.ros.cdr`) of ``chunk``, by topic and row."""
        blocks = self.blocks(chunk)

        def by_row(topic: Topic) -> dict[int, bytes]:
            block = blocks.topics.get(topic)
            return {} if block is None else dict(zip(block.rows.tolist(), split_raw(block.raw), strict=True))

        velocities = by_row(Topic.GNSS_VELOCITY)
        gnss = {row: (fix, velocities.get(row)) for row, fix in by_row(Topic.GNSS_FIX).items()}
        return ChunkPayloads(epochs=blocks.epochs.tolist(), stamps_ns=blocks.stamps_ns.tolist(),
                             imu=split_raw(blocks.topics[Topic.IMU].raw), gnss=gnss, truth=by_row(Topic.TRUTH),
                             tf=by_row(Topic.TF), aiding={topic: by_row(topic) for topic in AIDING_TOPICS})

    def epochs(self, chunk: SampleChunk) -> Iterator[EpochMessages]:
        """The serialized messages of every epoch of ``chunk``, in publishing order."""
        block = self.payloads(chunk)
        for row, (epoch, stamp_ns) in enumerate(zip(block.epochs, block.stamps_ns, strict=True)):
            messages = [(Topic.IMU, block.imu[row])]
            if row in block.gnss:
                fix, velocity = block.gnss[row]
                messages.append((Topic.GNSS_FIX, fix))
                if velocity is not None:
                    messages.append((Topic.GNSS_VELOCITY, velocity))
            for topic in AIDING_ORDER:
                if row in block.aiding[topic]:
                    messages.append((topic, block.aiding[topic][row]))
            if row in block.truth:
                messages.append((Topic.TRUTH, block.truth[row]))
            if row in block.tf:
                messages.append((Topic.TF, block.tf[row]))
            yield EpochMessages(epoch, stamp_ns, tuple(messages))

    def _imu_block(self, chunk: SampleChunk, stamps: np.ndarray) -> np.ndarray:
        block = self._layouts[Topic.IMU].block(len(chunk))
        set_stamps(block, stamps)
        rate = 1.0 / self.dt
        block["angular_velocity"] = frd_to_flu(chunk.gyro.measured * rate)
        block["linear_acceleration"] = frd_to_flu(chunk.accel.measured * rate)
        block["angular_velocity_covariance"] = self._gyro_covariance
        block["linear_acceleration_covariance"] = self._accel_covariance
        block["orientation_covariance"] = self._orientation_covariance
        if self.publish_orientation:
            block["orientation"] = quat_nb_to_ros(quat_mul_array(chunk.truth.nav.quat_nb, self._quat_bv))
        else:
            block["orientation"] = _NO_ORIENTATION
        return block

    def _gnss_blocks(self, chunk: SampleChunk, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fix and velocity blocks of every GNSS epoch, and which epochs have a fix."""
        gnss = chunk.gnss
        count = len(gnss)
        fix = self._layouts[Topic.GNSS_FIX].block(count)
        set_stamps(fix, stamps)
        fix["status"] = gnss.status
        fix["service"] = NavSatStatus.SERVICE_GPS
        fix["position"] = np.column_stack([np.degrees(gnss.lat_rad), np.degrees(gnss.lon_rad), gnss.height_m])
        known = gnss.status != FixStatus.NO_FIX
        # Each epoch's own 1-sigma (that of its fix state).
        fix["position_covariance"][:, ::4][known] = ned_variances_to_enu(gnss.position_std_m[known] ** 2)
        fix["position_covariance_type"] = np.where(known, NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN,
                                                   NavSatFix.COVARIANCE_TYPE_UNKNOWN)
        velocity = self._layouts[Topic.GNSS_VELOCITY].block(count)
        set_stamps(velocity, stamps)
        covariance = np.zeros((count, 6, 6))
        covariance[:, 3:, 3:] = np.eye(3) * UNMEASURED_VARIANCE
        if self.velocity_frame is VelocityFrame.ENU:
            velocity["twist"][:, :3] = ned_to_enu(gnss.velocity_n)
            covariance[:, :3, :3] = np.einsum("ni,ij->nij", ned_variances_to_enu(gnss.velocity_std_mps**2), np.eye(3))
        else:
            velocity["twist"][:, :3] = frd_to_flu(gnss.velocity_v)
            covariance[:, :3, :3] = frd_covariance_to_flu(gnss.velocity_covariance_v)
        velocity["covariance"] = covariance.reshape(count, 36)
        return fix, velocity, known

    def _heading_block(self, chunk: SampleChunk, rows: np.ndarray, stamps: np.ndarray) -> np.ndarray:
        """Orientation-only Imu messages of the baseline frame (x along the baseline), roll 0."""
        heading = chunk.gnss.heading
        block = self._layouts[Topic.GNSS_HEADING].block(rows.shape[0])
        set_stamps(block, stamps)
        euler = np.column_stack([np.zeros(rows.shape[0]), heading.pitch_rad[rows], heading.heading_rad[rows]])
        block["orientation"] = quat_nb_to_ros(quat_from_euler_array(euler))
        block["orientation_covariance"] = self._heading_covariance
        block["angular_velocity_covariance"] = _UNKNOWN_COVARIANCE
        block["linear_acceleration_covariance"] = _UNKNOWN_COVARIANCE
        return block

    def _wheel_block(self, odometer, stamps: np.ndarray) -> np.ndarray:
        """Odometry messages with the forward speed of the wheel's contact point (FLU: x forward as in FRD)."""
        block = self._layouts[Topic.ODOMETER].block(len(odometer))
        set_stamps(block, stamps)
        block["pose"][:, 6] = 1.0  # the identity orientation, not measured
        block["pose_covariance"] = _diagonal([UNMEASURED_VARIANCE] * 6)
        block["twist"][:, 0] = odometer.speed_mps
        block["twist_covariance"] = self._wheel_twist_covariance
        return block

    def _pressure_block(self, barometer, stamps: np.ndarray) -> np.ndarray:
        block = self._layouts[Topic.BAROMETER].block(len(barometer))
        set_stamps(block, stamps)
        block["fluid_pressure"] = barometer.pressure_pa
        block["variance"] = self.stream.scenario.barometer.pressure_std_pa**2
        return block

    def _field_block(self, magnetometer, stamps: np.ndarray) -> np.ndarray:
        block = self._layouts[Topic.MAGNETOMETER].block(len(magnetometer))
        set_stamps(block, stamps)
        block["magnetic_field"] = frd_to_flu(magnetometer.field_b)
        block["magnetic_field_covariance"] = self._field_covariance
        return block

    def _truth_pose(self, chunk: SampleChunk, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The truth's position in map (ENU at the start, exact through ECEF) and orientation (ROS order)."""
        nav = chunk.truth.nav
        position = geodetic_to_enu(nav.lat_rad[rows], nav.lon_rad[rows], nav.height_m[rows],
                                   origin_lat_rad=self._origin[0], origin_lon_rad=self._origin[1],
                                   origin_height_m=self._origin[2])
        return position, quat_nb_to_ros(nav.quat_nb[rows])

    def _odometry_block(self, chunk: SampleChunk, rows: np.ndarray, stamps: np.ndarray) -> np.ndarray:
        truth = chunk.truth
        nav = truth.nav
        block = self._layouts[Topic.TRUTH].block(rows.shape[0])
        set_stamps(block, stamps)
        block["pose"][:, :3], block["pose"][:, 3:] = self._truth_pose(chunk, rows)
        velocity_v, rate_nv_v = self.stream.truth.twist_v(truth.epoch[rows], nav.rows(rows), truth.dtheta_v[rows])
        block["twist"][:, :3] = frd_to_flu(velocity_v)
        block["twist"][:, 3:] = frd_to_flu(rate_nv_v)
        return block


def message_layouts(frames: FrameIds, velocity_frame: VelocityFrame = VelocityFrame.ENU) -> dict[Topic, Layout]:
    """The CDR layout of each data message with these frame ids (field order of the .msg definitions)."""
    def header(frame_id: str) -> Layout:
        return Layout().stamp().string(frame_id)

    def imu(frame_id: str) -> Layout:
        return (header(frame_id).field("orientation", "<f8", 4).field("orientation_covariance", "<f8", 9)
                .field("angular_velocity", "<f8", 3).field("angular_velocity_covariance", "<f8", 9)
                .field("linear_acceleration", "<f8", 3).field("linear_acceleration_covariance", "<f8", 9))

    def odometry(frame_id: str, child_frame_id: str) -> Layout:
        return (header(frame_id).string(child_frame_id).field("pose", "<f8", 7).field("pose_covariance", "<f8", 36)
                .field("twist", "<f8", 6).field("twist_covariance", "<f8", 36))

    return {
        Topic.IMU: imu(frames.imu),
        Topic.GNSS_HEADING: imu(frames.heading),
        Topic.ODOMETER: odometry(frames.odom, frames.wheel),
        Topic.BAROMETER: header(frames.base).field("fluid_pressure", "<f8").field("variance", "<f8"),
        Topic.MAGNETOMETER: header(frames.imu).field("magnetic_field", "<f8", 3)
        .field("magnetic_field_covariance", "<f8", 9),
        Topic.GNSS_FIX: header(frames.gnss).field("status", "<i1").field("service", "<u2")
        .field("position", "<f8", 3).field("position_covariance", "<f8", 9).field("position_covariance_type", "<u1"),
        Topic.GNSS_VELOCITY: header(frames.velocity(velocity_frame)).field("twist", "<f8", 6)
        .field("covariance", "<f8", 36),
        Topic.TRUTH: odometry(frames.map, frames.base),
    }


def time_fields(stamp_ns: int) -> tuple[int, int]:
    """``(sec, nanosec)`` of an integer nanosecond stamp (``builtin_interfaces/Time``)."""
    return divmod(int(stamp_ns), NANOSECONDS)


def clock_payload(stamp_ns: int) -> bytes:
    """A serialized ``rosgraph_msgs/Clock``."""
    seconds, nanoseconds = time_fields(stamp_ns)
    return ENCAPSULATION_LE + seconds.to_bytes(4, "little", signed=True) + nanoseconds.to_bytes(4, "little")


def _diagonal(values) -> np.ndarray:
    """A diagonal covariance, row-major, from its diagonal."""
    return np.diag(np.asarray(values, dtype=np.float64)).ravel()


