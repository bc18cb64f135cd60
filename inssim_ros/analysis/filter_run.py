"""The reference filter around the project's data: its settings from a run's error model, its estimate as an
evaluation :class:`~inssim_ros.analysis.evaluation.Track`, and the closed loop scenario -> sample stream ->
filter -> evaluation in memory (no files), as ``inssim_validate`` and the tests run it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from inssim_ros.analysis.evaluation import Evaluation, Track, Truth, evaluate
from inssim_ros.core.filter.reference_filter import (
    FilterOutput,
    FilterSettings,
    GnssFixes,
    HeadingAiding,
    Measurements,
    ReferenceFilter,
    VehicleAiding,
    sensor_noise,
)
from inssim_ros.core.nav.attitude import (
    dcm_from_euler_array,
    dcm_from_quat_array,
    euler_covariance_from_rotation_n,
    euler_from_dcm_array,
    quat_from_dcm_array,
)
from inssim_ros.core.nav.earth import DEFAULT_GRAVITY, GravityModel, geodetic_to_ecef
from inssim_ros.core.nav.mechanization import NavSolution, NavState
from inssim_ros.core.sample_stream import SampleStream
from inssim_ros.core.sensors.gnss import FixStatus
from inssim_ros.core.sensors.imu_errors import ImuErrorModel


def settings_for(model: ImuErrorModel, lever_arm_b_m: np.ndarray | None, *, use_velocity: bool,
                 gravity: GravityModel = DEFAULT_GRAVITY) -> FilterSettings:
    """The filter's settings for a run with IMU error ``model``, antenna lever arm ``lever_arm_b_m`` and normal
    gravity ``gravity`` (the run's)."""
    lever = np.zeros(3) if lever_arm_b_m is None else np.asarray(lever_arm_b_m, dtype=np.float64)
    return FilterSettings(gyro=sensor_noise(model.gyro), accel=sensor_noise(model.accel), lever_arm_b_m=lever,
                          use_velocity=use_velocity, gravity=gravity)


NHC_RATE_HZ = 10.0  # how often the constraint is applied when there is no odometer to pace it
DEFAULT_NHC_STD_MPS = 0.1  # lateral and vertical velocity of a car on a road: some cm/s of tyre slip and bounce


@dataclass(frozen=True)
class AidingChoice:
    """Which vehicle aiding the reference filter uses (each only where the run has the sensor)."""

    odometer: bool = False
    nhc: bool = False
    heading: bool = False
    nhc_std_mps: float = DEFAULT_NHC_STD_MPS


def aiding_settings(settings: FilterSettings, choice: AidingChoice, *, mounting_rad: np.ndarray,
                    odometer: tuple[np.ndarray, float] | None, heading: tuple[np.ndarray, float] | None
                    ) -> FilterSettings:
    """``settings`` with the odometer, NHC and heading updates ``choice`` asks for: ``odometer`` its contact point
    ``l^v`` (m) and speed 1-sigma (m/s), ``heading`` the baseline ``b^v`` (m) and its 1-sigma (rad), each None when
    the run has no such sensor (then that update is off); the mounting turns both into the IMU frame b."""
    from dataclasses import replace

    mat_bv = dcm_from_euler_array(np.asarray(mounting_rad, dtype=np.float64))  # C_b^v
    odometer = odometer if choice.odometer else None
    vehicle = None
    if odometer is not None or choice.nhc:
        vehicle = VehicleAiding(mat_bv=mat_bv,
                                lever_arm_b_m=np.zeros(3) if odometer is None else mat_bv.T @ odometer[0],
                                speed_std_mps=0.0 if odometer is None else float(odometer[1]),
                                use_odometer=odometer is not None,
                                nhc_std_mps=choice.nhc_std_mps if choice.nhc else 0.0)
    heading_aiding = None
    if choice.heading and heading is not None:
        heading_aiding = HeadingAiding(baseline_b_m=mat_bv.T @ heading[0], heading_std_rad=float(heading[1]))
    return replace(settings, vehicle=vehicle, heading=heading_aiding)


def aiding_models(scenario) -> tuple[tuple[np.ndarray, float] | None, tuple[np.ndarray, float] | None]:
    """A scenario's odometer (contact point, speed 1-sigma) and heading (baseline, 1-sigma) as
    :func:`aiding_settings` takes them (None where it has no such sensor)."""
    odometer, gnss = scenario.odometer, scenario.gnss
    return (None if odometer is None else (odometer.lever_arm_v_m, float(np.sqrt(odometer.speed_variance()))),
            None if gnss is None or gnss.heading is None else (gnss.heading.baseline_v_m,
                                                                gnss.heading.heading_std_rad))


def with_aiding(settings: FilterSettings, stream: SampleStream, choice: AidingChoice) -> FilterSettings:
    """:func:`aiding_settings` from a stream's models."""
    odometer, heading = aiding_models(stream.scenario)
    return aiding_settings(settings, choice, mounting_rad=stream.imu_errors.mounting_rad, odometer=odometer,
                           heading=heading)


def vehicle_measurements(epochs: np.ndarray, chunk, settings: FilterSettings, imu_rate_hz: float) -> Measurements:
    """The chunk's odometer epochs (their speeds), or with the constraint alone every ``NHC_RATE_HZ`` epoch."""
    if settings.vehicle is None:
        return Measurements.none()
    if settings.vehicle.use_odometer and chunk.odometer is not None:
        return Measurements(np.searchsorted(epochs, chunk.odometer.epoch), chunk.odometer.speed_mps)
    return constraint_measurements(epochs, imu_rate_hz)


def constraint_measurements(epochs: np.ndarray, imu_rate_hz: float) -> Measurements:
    """The constraint alone (NaN speeds) at the rows of ``epochs`` (counted from 1 at the filter's first interval)
    that fall every ``NHC_RATE_HZ``."""
    step = max(1, round(imu_rate_hz / NHC_RATE_HZ))
    rows = np.flatnonzero(np.asarray(epochs) % step == 0)
    return Measurements(rows, np.full(rows.shape, np.nan))


def heading_measurements(epochs: np.ndarray, gnss) -> Measurements:
    """The chunk's headings (those with a fix)."""
    if gnss is None or gnss.heading is None:
        return Measurements.none()
    known = ~np.isnan(gnss.heading.heading_rad)
    return Measurements(np.searchsorted(epochs, gnss.epoch[known]), gnss.heading.heading_rad[known])


def initial_imu_state(vehicle: NavState, mounting_rad: np.ndarray) -> NavState:
    """A vehicle state with the attitude of the IMU frame instead (``C_b^n = C_v^n C_b^v``)."""
    mat_nv = dcm_from_quat_array(np.asarray(vehicle.quat_nb, dtype=np.float64))
    mat_nb = mat_nv @ dcm_from_euler_array(np.asarray(mounting_rad, dtype=np.float64))
    return NavState(lat_rad=vehicle.lat_rad, lon_rad=vehicle.lon_rad, height_m=vehicle.height_m,
                    velocity_n=np.asarray(vehicle.velocity_n, dtype=np.float64).copy(),
                    quat_nb=quat_from_dcm_array(mat_nb))


def perturbed_state(state: NavState, settings: FilterSettings, rng: np.random.Generator) -> NavState:
    """``state`` with an error drawn from the filter's initial sigmas: a NED position offset, a velocity offset and
    an attitude error ``phi`` (``C_b^n,est = (I - [phi x]) C_b^n``, about n)."""
    from inssim_ros.core.nav.attitude import quat_from_rotvec, quat_mul
    from inssim_ros.core.nav.earth import radii_of_curvature

    offset = rng.standard_normal(3) * settings.initial_position_std_m
    meridian, prime = radii_of_curvature(np.sin(state.lat_rad))
    lat = state.lat_rad + offset[0] / (meridian + state.height_m)
    lon = state.lon_rad + offset[1] / ((prime + state.height_m) * np.cos(state.lat_rad))
    velocity = state.velocity_n + rng.standard_normal(3) * settings.initial_velocity_std_mps
    phi = rng.standard_normal(3) * settings.initial_attitude_std_rad
    quat = np.array(quat_mul(quat_from_rotvec(tuple(-phi)), tuple(state.quat_nb)))
    return NavState(lat_rad=float(lat), lon_rad=float(lon), height_m=float(state.height_m - offset[2]),
                    velocity_n=velocity, quat_nb=quat / np.linalg.norm(quat))


def initial_output(engine: ReferenceFilter, state: NavState) -> FilterOutput:
    """The filter's state before the first interval as a one-row :class:`FilterOutput`."""
    p0 = engine.covariance
    return FilterOutput(nav=NavSolution(lat_rad=np.array([state.lat_rad]), lon_rad=np.array([state.lon_rad]),
                                        height_m=np.array([state.height_m]), velocity_n=state.velocity_n[None, :],
                                        quat_nb=state.quat_nb[None, :]),
                        std=np.sqrt(np.diag(p0))[None, :], attitude_covariance_n=p0[None, 6:9, 6:9].copy(),
                        sensor_errors=engine.errors[None, :].copy())


def vehicle_euler(output: FilterOutput, mounting_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ZYX Euler angles of the vehicle (``C_v^n = C_b^n C_v^b``) and their 1-sigma, rad ``(n, 3)``."""
    mat_vb = dcm_from_euler_array(np.asarray(mounting_rad, dtype=np.float64))  # C_b^v
    euler = euler_from_dcm_array(dcm_from_quat_array(output.nav.quat_nb) @ mat_vb.T)
    covariance = euler_covariance_from_rotation_n(euler, output.attitude_covariance_n)
    return euler, np.sqrt(np.diagonal(covariance, axis1=1, axis2=2))


def estimate_track(time_s: np.ndarray, output: FilterOutput, mounting_rad: np.ndarray) -> Track:
    """The estimate of one block as an evaluation track."""
    euler, euler_std = vehicle_euler(output, mounting_rad)
    return Track.of(time_s, output.nav.lat_rad, output.nav.lon_rad, output.nav.height_m,
                    velocity_n=output.nav.velocity_n, euler_rad=euler, position_std_n_m=output.std[:, 0:3],
                    velocity_std_n_mps=output.std[:, 3:6], euler_std_rad=euler_std)


def fixes_in_chunk(epochs: np.ndarray, gnss) -> GnssFixes:
    """The chunk's fixes (GnssChunk) for the filter: after the IMU row of their epoch."""
    if gnss is None or not len(gnss):
        return GnssFixes.none()
    fixed = gnss.status != FixStatus.NO_FIX
    return GnssFixes(rows=np.searchsorted(epochs, gnss.epoch[fixed]),
                     position_e=geodetic_to_ecef(gnss.lat_rad[fixed], gnss.lon_rad[fixed], gnss.height_m[fixed]),
                     position_std_m=gnss.position_std_m[fixed], velocity_n=gnss.velocity_n[fixed],
                     velocity_std_mps=gnss.velocity_std_mps[fixed])


def _concatenate(blocks: list):
    """Blocks of one dataclass of arrays (Track, NavSolution) as one, field by field."""
    kind = type(blocks[0])
    return kind(*(np.concatenate([getattr(b, name) for b in blocks]) for name in kind.__dataclass_fields__))


class TruthRecorder:
    """A stream's truth as its chunks pass (vehicle attitude, IMU point, the fix times), for the evaluation;
    GPS week and seconds of week of t = 0 as the run's gins files give them."""

    def __init__(self, stream: SampleStream, *, start_time_unix_ns: int = 0, gps_week: int = 0,
                 gps_start_sow: float = 0.0) -> None:
        self.stream = stream
        self.start = (start_time_unix_ns, gps_week, gps_start_sow)
        start = stream.truth.initial
        self.navs = [NavSolution(lat_rad=np.array([start.lat_rad]), lon_rad=np.array([start.lon_rad]),
                                 height_m=np.array([start.height_m]), velocity_n=start.velocity_n[None, :],
                                 quat_nb=start.quat_nb[None, :])]
        self.times = [np.zeros(1)]
        self.fix_times: list[np.ndarray] = []
        self.fix_states: list[np.ndarray] = []

    def add(self, chunk) -> None:
        """Record one :class:`~inssim_ros.core.sample_stream.SampleChunk`."""
        self.navs.append(chunk.truth.nav)
        self.times.append(chunk.truth.time_s)
        if chunk.gnss is not None and len(chunk.gnss):
            fixed = chunk.gnss.status != FixStatus.NO_FIX
            self.fix_times.append(chunk.gnss.time_s[fixed])
            self.fix_states.append(chunk.gnss.fix_state[fixed].astype(np.int64))

    def truth(self) -> Truth:
        """The truth of every chunk recorded."""
        nav = _concatenate(self.navs)
        model, gnss_model = self.stream.imu_errors, self.stream.gnss_model
        lever_b = None if gnss_model is None else gnss_model.lever_arm_b_m
        lever_v = np.zeros(3) if lever_b is None else dcm_from_euler_array(model.mounting_rad) @ lever_b
        start = self.stream.truth.initial
        start_ns, week, sow = self.start
        return Truth(source="in memory", time_s=np.concatenate(self.times), nav=nav, lever_arm_v_m=lever_v,
                     fix_time_s=np.concatenate(self.fix_times) if self.fix_times else np.zeros(0),
                     gnss_rate_hz=None if gnss_model is None else float(gnss_model.rate_hz),
                     map_origin=(start.lat_rad, start.lon_rad, start.height_m), start_time_unix_ns=start_ns,
                     gps_week=week, gps_start_sow=sow,
                     fix_state=np.concatenate(self.fix_states) if self.fix_states else None)


@dataclass(frozen=True)
class ClosedLoop:
    """One run of the reference filter on a stream: the truth, the estimate, its evaluation, and the sensor
    errors per epoch ``(n, 12)`` (gyro bias, accel bias, gyro scale, accel scale), true and estimated, with
    the estimate's 1-sigma."""

    truth: Truth
    estimate: Track
    evaluation: Evaluation
    true_sensor_errors: np.ndarray
    estimated_sensor_errors: np.ndarray
    sensor_error_std: np.ndarray


def run_closed_loop(stream: SampleStream, *, use_velocity: bool = True,
                    settings: FilterSettings | None = None, aiding: AidingChoice | None = None,
                    progress: Callable[[float], None] | None = None) -> ClosedLoop:
    """scenario -> sample stream -> reference filter -> evaluation, in memory (``aiding``: the vehicle updates to
    add to the settings)."""
    model = stream.imu_errors
    gnss_model = stream.gnss_model
    lever_b = None if gnss_model is None else gnss_model.lever_arm_b_m
    settings = settings or settings_for(model, lever_b, use_velocity=use_velocity, gravity=stream.scenario.gravity)
    if aiding is not None:
        settings = with_aiding(settings, stream, aiding)
    start = stream.truth.initial
    state = initial_imu_state(start, model.mounting_rad)
    engine = ReferenceFilter(state, settings, imu_interval_s=1.0 / stream.imu_rate_hz)
    first = initial_output(engine, state)
    tracks = [estimate_track(np.zeros(1), first, model.mounting_rad)]
    recorder = TruthRecorder(stream)
    true_errors, estimated, sigma = [], [], []
    total = stream.truth.last_epoch
    for chunk in stream.chunks():
        epochs = chunk.truth.epoch
        output = engine.run(chunk.gyro.measured, chunk.accel.measured, fixes_in_chunk(epochs, chunk.gnss),
                            vehicle=vehicle_measurements(epochs, chunk, settings, stream.imu_rate_hz),
                            headings=heading_measurements(epochs, chunk.gnss))
        tracks.append(estimate_track(chunk.truth.time_s, output, model.mounting_rad))
        recorder.add(chunk)
        true_errors.append(np.column_stack([chunk.gyro.bias, chunk.accel.bias, chunk.gyro.scale_factor,
                                            chunk.accel.scale_factor]))
        estimated.append(output.sensor_errors)
        sigma.append(output.std[:, 9:21])
        if progress is not None:
            progress(float(epochs[-1]) / total)
    truth = recorder.truth()
    estimate = _concatenate(tracks)
    return ClosedLoop(truth=truth, estimate=estimate, evaluation=evaluate(truth, estimate),
                      true_sensor_errors=np.concatenate(true_errors), estimated_sensor_errors=np.concatenate(estimated),
                      sensor_error_std=np.concatenate(sigma))

