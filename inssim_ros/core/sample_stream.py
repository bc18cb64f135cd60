"""The sample stream every output consumes: truth -> IMU errors -> GNSS (SPEC section 6).

:class:`SampleStream` wraps a scenario's truth stream; each :class:`SampleChunk` holds the truth
(IMU point, vehicle frame v), the true and measured increments in the IMU frame b
(``x_b = C_v^b x_v``, from the mounting angles) with the realized error states, and the epochs of the GNSS
receiver (with its heading) and of the aiding sensors (odometer, barometer, magnetometer) that fall in the
chunk. The CSV export, the live node and the bag writer all iterate this one stream; for a given seed it is
bit-identical whatever the chunk size.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from inssim_ros.core.nav.attitude import dcm_from_euler_array
from inssim_ros.core.prefetch import prefetch
from inssim_ros.core.scenario.scenario import AIDING_PARSERS, Scenario
from inssim_ros.core.sensors.barometer import BarometerChunk, BarometerGenerator
from inssim_ros.core.sensors.gnss import GnssChunk, GnssGenerator, epoch_timing, run_notes
from inssim_ros.core.sensors.imu_errors import Sensor, SensorErrorGenerator, SensorOutput
from inssim_ros.core.sensors.magnetometer import MagnetometerChunk, MagnetometerGenerator
from inssim_ros.core.sensors.odometer import OdometerChunk, OdometerGenerator
from inssim_ros.core.sensors.sampling import epoch_step
from inssim_ros.core.truth.motion import DEFAULT_CHUNK_SIZE, EpochStream, TruthChunk
from inssim_ros.core.truth.recorded import RecordedTruth, open_truth_stream


@dataclass(frozen=True)
class SampleChunk:
    """One block of epochs: truth, true and measured IMU increments ``(n, 3)`` in b, GNSS and aiding epochs (None:
    the sensor is not configured)."""

    truth: TruthChunk
    dtheta_true_b: np.ndarray
    dvel_true_b: np.ndarray
    gyro: SensorOutput
    accel: SensorOutput
    gnss: GnssChunk | None
    odometer: OdometerChunk | None = None
    barometer: BarometerChunk | None = None
    magnetometer: MagnetometerChunk | None = None

    def __len__(self) -> int:
        return len(self.truth)


class SampleStream:
    """A scenario's sensor outputs as a stream of :class:`SampleChunk`.

    Parameters
    ----------
    scenario : Scenario
        A validated scenario.
    seed : int, optional
        Overrides the scenario's ``seed``.
    imu_rate_hz : float, optional
        Overrides the scenario's IMU rate.
    prefetch_truth : bool
        Compute the next chunk's truth in a second thread (:mod:`prefetch`; the values are the same either way).
        Off where every core already has work, as in a campaign's worker processes.
    truth : EpochStream or RecordedTruth, optional
        The scenario's truth stream, if one is at hand already (a recorded one, replayed); ``imu_rate_hz`` is
        then its rate.
    """

    def __init__(self, scenario: Scenario, *, seed: int | None = None, imu_rate_hz: float | None = None,
                 prefetch_truth: bool = True, truth: EpochStream | RecordedTruth | None = None) -> None:
        self.scenario = scenario
        self.prefetch_truth = prefetch_truth
        self.truth = truth if truth is not None else open_truth_stream(scenario, imu_rate_hz=imu_rate_hz)
        self.seed = scenario.seed if seed is None else int(seed)
        if self.seed < 0:
            raise ValueError(f"the seed must be a whole number >= 0, got {seed}")
        self.imu_errors = scenario.imu_errors
        self.gnss_model = scenario.gnss
        self.mat_vb = dcm_from_euler_array(self.imu_errors.mounting_rad).T  # C_v^b
        if self.gnss_model is not None:  # GnssTimingError unless the GNSS epochs fall on this IMU's epochs
            epoch_timing(self.gnss_model, self.truth.imu_rate_hz,
                         duration_s=self.truth.last_epoch / self.truth.imu_rate_hz)
        for name in AIDING_PARSERS:  # SensorTimingError unless each samples on this IMU's epochs
            model = getattr(scenario, name)
            if model is not None:
                epoch_step(model.rate_hz, self.truth.imu_rate_hz, field=f"{name}.rate_hz")

    def notes(self) -> list[str]:
        """What the user should know about this run: the truth's notes (joins, unsampled time) and the GNSS's
        (outages or fixes the run never reaches)."""
        notes = self.truth.notes()
        if self.gnss_model is not None:
            notes += run_notes(self.gnss_model, self.truth.last_epoch / self.truth.imu_rate_hz)
        return notes

    @property
    def imu_rate_hz(self) -> float:
        """The IMU rate of the stream."""
        return self.truth.imu_rate_hz

    def chunks(self, *, chunk_size: int = DEFAULT_CHUNK_SIZE) -> Iterator[SampleChunk]:
        """The whole run from the start (each call starts the random streams afresh); the truth of the next
        chunk is computed in a worker thread while this one gets its errors (:mod:`prefetch`), unless
        ``prefetch_truth`` is off."""
        rate = self.truth.imu_rate_hz
        gyro = SensorErrorGenerator(self.imu_errors.gyro, Sensor.GYRO, seed=self.seed, rate_hz=rate)
        accel = SensorErrorGenerator(self.imu_errors.accel, Sensor.ACCEL, seed=self.seed, rate_hz=rate)
        gnss = None
        if self.gnss_model is not None:
            gnss = GnssGenerator(self.gnss_model, seed=self.seed, imu_rate_hz=rate, mat_vb=self.mat_vb)
        scenario = self.scenario
        odometer = None if scenario.odometer is None else OdometerGenerator(scenario.odometer, seed=self.seed,
                                                                            imu_rate_hz=rate)
        barometer = None if scenario.barometer is None else BarometerGenerator(scenario.barometer, seed=self.seed,
                                                                               imu_rate_hz=rate)
        magnetometer = None if scenario.magnetometer is None else MagnetometerGenerator(
            scenario.magnetometer, seed=self.seed, imu_rate_hz=rate, mat_vb=self.mat_vb)
        rotate = not np.array_equal(self.mat_vb, np.eye(3))
        truths = self.truth.chunks(chunk_size=chunk_size)
        for truth in prefetch(truths) if self.prefetch_truth else truths:
            dtheta_b = truth.dtheta_v @ self.mat_vb.T if rotate else truth.dtheta_v
            dvel_b = truth.dvel_v @ self.mat_vb.T if rotate else truth.dvel_v
            yield SampleChunk(
                truth=truth, dtheta_true_b=dtheta_b, dvel_true_b=dvel_b,
                gyro=gyro.apply(truth.epoch, dtheta_b, dvel_b),
                accel=accel.apply(truth.epoch, dvel_b, dvel_b),
                gnss=None if gnss is None else gnss.process(truth.epoch, truth.nav, truth.dtheta_v,
                                                            self.truth.angular_rate_v),
                odometer=None if odometer is None else odometer.process(truth.epoch, truth.nav, truth.dtheta_v,
                                                                        self.truth.angular_rate_v),
                barometer=None if barometer is None else barometer.process(truth.epoch, truth.nav),
                magnetometer=None if magnetometer is None else magnetometer.process(truth.epoch, truth.nav),
            )

    def turn_on_states(self) -> dict[str, np.ndarray]:
        """The random constants this seed draws (turn-on bias and scale factor per triad, SI)."""
        rate = self.truth.imu_rate_hz
        out = {}
        for sensor in Sensor:
            generator = SensorErrorGenerator(self.imu_errors.sensor(sensor), sensor, seed=self.seed, rate_hz=rate)
            out[f"{sensor.value}_turn_on_bias"] = generator.turn_on_bias
            out[f"{sensor.value}_turn_on_scale_factor"] = generator.turn_on_scale_factor
        return out
