"""An inssim_bag bag as the reference filter's input (``inssim_filter BAG``).

The IMU messages become increments again (``dtheta = w dt``, ``dvel = f dt``, FLU -> FRD), the fixes with a
position and their ENU velocities (``gnss/vel`` in the ``enu`` convention; a body-frame velocity is left out,
said in a note) become the updates, and the filter starts at the first ground-truth message (a bag holds no
t = 0 row: the truth there is that of the first IMU epoch, without the previous interval's increments, so
the first step's two-sample terms start from zero). The wheel odometer's speeds (``odom/wheel``,
``twist.linear.x``) and the dual-antenna headings (``gnss/heading``: the baseline frame's orientation, turned back
into NED heading) are read too when the bag has them, for ``--odometer`` and ``--heading``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inssim_ros.analysis.filter_inputs import FilterInput, fixes_on_rows, model_for
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.core.filter.reference_filter import Measurements
from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.ros.bag import BAG_TOPICS
from inssim_ros.ros.estimates import (
    enu_velocity_n,
    fix_position_std_n,
    heading_from_orientation,
    imu_increments,
    load_truth_bag,
    read_topics,
    stamp_ns,
)
from inssim_ros.ros.messages import Topic

NAV_SAT_STATUS_NO_FIX = -1


def bag_input(path: Path, scenario: Path | None) -> FilterInput:
    """The filter's input from an inssim_bag directory (module docstring)."""
    truth = load_truth_bag(path)
    run = truth.run
    rate_hz = float(run["imu_rate_hz"])
    imu_topic, fix_topic, velocity_topic = (BAG_TOPICS[t] for t in (Topic.IMU, Topic.GNSS_FIX, Topic.GNSS_VELOCITY))
    wheel_topic, heading_topic = BAG_TOPICS[Topic.ODOMETER], BAG_TOPICS[Topic.GNSS_HEADING]
    topics = read_topics(path, {imu_topic, fix_topic, velocity_topic, wheel_topic, heading_topic})
    imu_messages = topics.get(imu_topic, ("", []))[1]
    start_ns = truth.start_time_unix_ns
    first_s = float(truth.time_s[0])
    first_epoch = round(first_s * rate_hz) + 1  # the first interval after the first truth epoch
    dt = 1.0 / rate_hz
    rows = []
    for message in imu_messages:
        t = (stamp_ns(message) - start_ns) * 1e-9
        if t > first_s + 0.5 * dt:
            dtheta_b, dvel_b = imu_increments(message, dt)
            rows.append([t, *dtheta_b, *dvel_b])
    imu = np.array(rows).reshape(-1, 7)
    if not len(imu):
        raise ReportInputError(f"{path}: {imu_topic}: no IMU message after the first ground-truth message")
    epochs = np.rint(imu[:, 0] * rate_hz)
    if not np.array_equal(epochs, np.arange(first_epoch, first_epoch + len(imu))):
        raise ReportInputError(f"{path}: {imu_topic}: expected one message per IMU epoch from {first_epoch * dt:g} s")
    fixes = [m for m in topics.get(fix_topic, ("", []))[1] if int(m.status.status) != NAV_SAT_STATUS_NO_FIX]
    velocities = {stamp_ns(m): m for m in topics.get(velocity_topic, ("", []))[1]}
    notes = []
    frames = {m.header.frame_id for m in velocities.values()}
    if frames - {"enu"}:
        notes.append(f"{path}: {velocity_topic} is in {', '.join(sorted(frames))}, not enu: GNSS position updates only")
        velocities = {}
    time_s = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in fixes])
    keep = time_s > first_s + 0.5 * dt
    fixes = [m for m, k in zip(fixes, keep, strict=True) if k]
    matched = [enu_velocity_n(velocities.get(stamp_ns(m))) for m in fixes]
    velocity_n = np.array([velocity for velocity, _ in matched]).reshape(-1, 3)
    velocity_std = np.array([std for _, std in matched]).reshape(-1, 3)
    position_std = np.array([fix_position_std_n(m) for m in fixes]).reshape(-1, 3)
    gnss_fixes = fixes_on_rows(path / fix_topic.strip("/"), time_s[keep], np.array([m.latitude for m in fixes]),
                               np.array([m.longitude for m in fixes]), np.array([m.altitude for m in fixes]),
                               position_std, velocity_n, velocity_std, rate_hz=rate_hz, first_epoch=first_epoch)
    nav = truth.nav
    initial = NavState(lat_rad=float(nav.lat_rad[0]), lon_rad=float(nav.lon_rad[0]), height_m=float(nav.height_m[0]),
                       velocity_n=nav.velocity_n[0].copy(), quat_nb=nav.quat_nb[0].copy())

    def measurements(topic: str, value) -> Measurements | None:
        """A topic's samples after the first epoch on their IMU rows (None: not in the bag)."""
        if topic not in topics:
            return None
        messages = topics[topic][1]
        times = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in messages])
        kept = times > first_s + 0.5 * dt
        values = np.array([value(m) for m, k in zip(messages, kept, strict=True) if k], dtype=np.float64)
        return Measurements(np.rint(times[kept] * rate_hz).astype(np.int64) - first_epoch, values)

    return FilterInput(source=str(path), rate_hz=rate_hz, model=model_for(run, str(path / "metadata.yaml"), scenario),
                       run=run, initial_vehicle=initial, start_s=first_s, imu=imu, fixes=gnss_fixes, notes=notes,
                       odometer=measurements(wheel_topic, lambda m: m.twist.twist.linear.x),
                       headings=measurements(heading_topic, heading_from_orientation))
