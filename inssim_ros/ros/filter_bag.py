"""An inssim_bag bag as the reference filter's input (``inssim_filter BAG``).

The IMU messages become increments again (``dtheta = w dt``, ``dvel = f dt``, FLU -> FRD), the fixes with a
position and their ENU velocities (``gnss/vel`` in the ``enu`` convention; a body-frame velocity is left out,
said in a note) become the updates, and the filter starts at the first ground-truth message (a bag holds no
t = 0 row: the truth there is that of the first IMU epoch, without the previous interval's increments, so
the first step's two-sample terms start from zero). The wheel odometer's speeds (``odom/wheel``,
``twist.linear.x``) and the dual-antenna headings (``gnss/heading``: the baseline frame's orientation, turned back
into NED heading) are read too when the bag has them, for ``--odometer`` and ``--heading``.

The messages are checked as the text readers check rows (:func:`~inssim_ros.core.number_table.check_columns`,
``message n`` counted from 1 on its topic): the IMU's rates and forces within the plausibility limits, one message
per epoch for the duration the run record says; each fix finite and in range, on an IMU epoch, stamps
increasing; a bag without fix messages (or a run without a receiver) is refused unless ``use_gnss`` is False.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from inssim_ros.analysis import table_layouts
from inssim_ros.analysis.filter_inputs import (
    FilterInput,
    check_imu,
    checked,
    expected_imu_rows,
    fixes_on_rows,
    model_for,
    no_gnss_refusal,
)
from inssim_ros.analysis.report_data import ReportInputError
from inssim_ros.core.filter.reference_filter import GnssFixes, Measurements
from inssim_ros.core.nav.mechanization import NavState
from inssim_ros.core.number_table import Column, TableError, TableLayout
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
FIX_COLUMNS = ("t_s", "latitude", "longitude", "altitude", "std_n_m", "std_e_m", "std_d_m", "vn_mps", "ve_mps",
               "vd_mps", "std_vn_mps", "std_ve_mps", "std_vd_mps")
FIX_LAYOUT = TableLayout(columns=(Column("t_s"), *table_layouts.position_columns(names=FIX_COLUMNS[1:4]),
                                  *table_layouts.std_columns(FIX_COLUMNS[4:7]),
                                  *table_layouts.velocity_columns(FIX_COLUMNS[7:10], may_be_absent=True),
                                  *table_layouts.std_columns(FIX_COLUMNS[10:13], may_be_absent=True)),
                         what="fixes")


def _row_error(source: str, numbers: list[int]):
    """The error at a data row, naming the message by its number on the topic (1 = the first)."""
    return lambda row, message: TableError(source, f"message {numbers[row]}", message)


def bag_input(path: Path, scenario: Path | None, *, use_gnss: bool = True) -> FilterInput:
    """The filter's input from an inssim_bag directory (module docstring); ``use_gnss`` False: its fixes not read
    (INS only)."""
    truth = load_truth_bag(path)
    run = truth.run
    rate_hz = float(run["imu_rate_hz"])
    imu_topic, fix_topic, velocity_topic = (BAG_TOPICS[t] for t in (Topic.IMU, Topic.GNSS_FIX, Topic.GNSS_VELOCITY))
    wheel_topic, heading_topic = BAG_TOPICS[Topic.ODOMETER], BAG_TOPICS[Topic.GNSS_HEADING]
    wanted = {imu_topic, wheel_topic, heading_topic} | ({fix_topic, velocity_topic} if use_gnss else set())
    topics = read_topics(path, wanted)
    imu_messages = topics.get(imu_topic, ("", []))[1]
    start_ns = truth.start_time_unix_ns
    first_s = float(truth.time_s[0])
    first_epoch = round(first_s * rate_hz) + 1  # the first interval after the first truth epoch
    dt = 1.0 / rate_hz
    raw, rows, numbers = [], [], []
    for number, message in enumerate(imu_messages, start=1):
        t = (stamp_ns(message) - start_ns) * 1e-9
        if t > first_s + 0.5 * dt:
            w, f = message.angular_velocity, message.linear_acceleration
            raw.append([t, w.x, w.y, w.z, f.x, f.y, f.z])
            dtheta_b, dvel_b = imu_increments(message, dt)
            rows.append([t, *dtheta_b, *dvel_b])
            numbers.append(number)
    imu = np.array(rows).reshape(-1, 7)
    if not len(imu):
        raise ReportInputError(f"{path}: {imu_topic}: no IMU message after the first ground-truth message")
    source = f"{path}: {imu_topic}"
    checked(source, table_layouts.IMU_MESSAGE_COLUMNS, np.array(raw, dtype=np.float64), table_layouts.imu_messages(),
            line_of=lambda row: numbers[row], row_word="message")
    metadata = str(path / "metadata.yaml")
    expected = None if run.get("duration_s") is None else (
        expected_imu_rows(run, metadata, lambda: 0) - (first_epoch - 1))
    check_imu(source, imu[:, 0], rate_hz, _row_error(source, numbers), first_epoch=first_epoch,
              expected_rows=expected, what="IMU messages after the first ground-truth message", run_source=metadata)
    notes = []
    if not use_gnss:
        gnss_fixes = GnssFixes.none()
        notes.append(f"{path}: --no-gnss: an INS-only estimate ({fix_topic} not read)")
    elif fix_topic not in topics:
        raise no_gnss_refusal(path, run, fix_topic)
    else:
        gnss_fixes, note = _fixes(path, topics, truth, rate_hz=rate_hz, first_epoch=first_epoch)
        notes += note
    nav = truth.nav
    initial = NavState(lat_rad=float(nav.lat_rad[0]), lon_rad=float(nav.lon_rad[0]), height_m=float(nav.height_m[0]),
                       velocity_n=nav.velocity_n[0].copy(), quat_nb=nav.quat_nb[0].copy())

    def measurements(topic: str, value, column: Column) -> Measurements | None:
        """A topic's samples after the first epoch on their IMU rows (None: not in the bag)."""
        if topic not in topics:
            return None
        messages = topics[topic][1]
        times = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in messages])
        kept = np.flatnonzero(times > first_s + 0.5 * dt)
        values = np.array([value(messages[i]) for i in kept], dtype=np.float64)
        where = f"{path}: {topic}"
        checked(where, ("t_s", column.name), np.column_stack([times[kept], values]).reshape(-1, 2),
                TableLayout(columns=(Column("t_s"), column), min_rows=0), line_of=lambda row: int(kept[row]) + 1,
                row_word="message")
        epochs = np.rint(times[kept] * rate_hz).astype(np.int64)
        return Measurements(epochs - first_epoch, values)

    speed = table_layouts.velocity_columns(("twist.linear.x",))[0]
    heading = Column("heading_rad", -2.0 * np.pi, 2.0 * np.pi)
    return FilterInput(source=str(path), rate_hz=rate_hz, model=model_for(run, metadata, scenario),
                       run=run, initial_vehicle=initial, start_s=first_s, imu=imu, fixes=gnss_fixes, notes=notes,
                       odometer=measurements(wheel_topic, lambda m: m.twist.twist.linear.x, speed),
                       headings=measurements(heading_topic, heading_from_orientation, heading))


def _fixes(path: Path, topics: dict, truth, *, rate_hz: float, first_epoch: int) -> tuple[GnssFixes, list[str]]:
    """The fix messages after the first epoch (with their velocity when ``gnss/vel`` is in the enu convention) as
    the filter's fixes; each checked as a table row (``message n`` of the fix topic)."""
    fix_topic, velocity_topic = BAG_TOPICS[Topic.GNSS_FIX], BAG_TOPICS[Topic.GNSS_VELOCITY]
    start_ns, first_s, dt = truth.start_time_unix_ns, float(truth.time_s[0]), 1.0 / rate_hz
    messages = topics[fix_topic][1]
    numbers = [n for n, m in enumerate(messages, start=1) if int(m.status.status) != NAV_SAT_STATUS_NO_FIX]
    fixes = [messages[n - 1] for n in numbers]
    velocities = {stamp_ns(m): m for m in topics.get(velocity_topic, ("", []))[1]}
    notes = []
    frames = {m.header.frame_id for m in velocities.values()}
    if frames - {"enu"}:
        notes.append(f"{path}: {velocity_topic} is in {', '.join(sorted(frames))}, not enu: GNSS position updates only")
        velocities = {}
    time_s = np.array([(stamp_ns(m) - start_ns) * 1e-9 for m in fixes])
    keep = time_s > first_s + 0.5 * dt
    fixes = [m for m, k in zip(fixes, keep, strict=True) if k]
    numbers = [n for n, k in zip(numbers, keep, strict=True) if k]
    with np.errstate(invalid="ignore"):  # a negative variance: NaN here, refused by the layout below
        matched = [enu_velocity_n(velocities.get(stamp_ns(m))) for m in fixes]
        position_std = np.array([fix_position_std_n(m) for m in fixes]).reshape(-1, 3)
    velocity_n = np.array([velocity for velocity, _ in matched]).reshape(-1, 3)
    velocity_std = np.array([std for _, std in matched]).reshape(-1, 3)
    position = np.array([[m.latitude, m.longitude, m.altitude] for m in fixes], dtype=np.float64).reshape(-1, 3)
    source = f"{path}: {fix_topic}"
    checked(source, FIX_COLUMNS, np.column_stack([time_s[keep], position, position_std, velocity_n, velocity_std]),
            FIX_LAYOUT, line_of=lambda row: numbers[row], row_word="message")
    unusable = np.flatnonzero(np.any(np.isfinite(velocity_n) & ~np.isfinite(velocity_std), axis=1))
    if unusable.size:
        raise ReportInputError(f"{path}: {velocity_topic}: the velocity of fix message {numbers[int(unusable[0])]} "
                               "has a covariance with a negative or non-finite variance: expected variances >= 0")
    return fixes_on_rows(time_s[keep], position[:, 0], position[:, 1], position[:, 2], position_std, velocity_n,
                         velocity_std, rate_hz=rate_hz, error=_row_error(source, numbers),
                         first_epoch=first_epoch), notes
