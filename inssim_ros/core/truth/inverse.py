"""True IMU from a trajectory file, by exact inverse mechanization (SPEC section 5; thesis fig. 3.7).

At every IMU epoch the target velocity and attitude (the file's, interpolated when its epochs are not
the IMU's) are reached by :func:`inverse_increments` starting from the *simulated* state, and the
increments are then run through the forward :func:`mechanization_step`: so the published truth is the
forward mechanization of the IMU, its velocity and attitude equal the file's at every epoch (to
rounding), and its position is the integral of those velocities (it cannot drift away from them).
Positions in the file are used for the start only; where they disagree with the velocities (real
data), the stream says by how much.
"""

from __future__ import annotations

import numpy as np

from inssim_ros.core._jit import jit
from inssim_ros.core.nav.interpolation import AttitudeSpline, CubicSpline
from inssim_ros.core.nav.mechanization import (
    NavState,
    inverse_increments,
    make_state,
    mechanization_step,
    set_previous_terms,
    store_state,
)
from inssim_ros.core.scenario.scenario import Scenario
from inssim_ros.core.scenario.trajectory_file import TrajectoryData, position_steps_ned
from inssim_ros.core.truth.motion import EpochStream

PRIMING_ITERATIONS = 4  # the fixed point for the first step's "previous" increments contracts by |dtheta| / 12
EPOCH_MATCH_TOLERANCE_S = 1e-9  # a file row this close to an IMU epoch is taken as that epoch's sample
MISMATCH_NOTE_THRESHOLD_M = 1e-3


@jit
def _prime(state, velocity_target, quat_target, dt, iterations):
    """Take the motion before t = 0 as the first interval's: iterate the first step's increments into
    the state's "previous" terms (a contraction, |dtheta| / 12 per iteration)."""
    velocity_prev = (state[8], state[9], state[10])
    for _ in range(iterations):
        dtheta, dvel = inverse_increments(state, velocity_target, quat_target, dt)
        set_previous_terms(state, velocity_prev, dtheta, dvel)


@jit
def _inverse_block(state, velocity_targets, quat_targets, dt, lat_lon_h, velocity_n, quat_nb, dtheta_b, dvel_b):
    """One epoch per row: solve the increments that reach the targets, then step forward with them."""
    for row in range(velocity_targets.shape[0]):
        dtheta, dvel = inverse_increments(
            state, (velocity_targets[row, 0], velocity_targets[row, 1], velocity_targets[row, 2]),
            (quat_targets[row, 0], quat_targets[row, 1], quat_targets[row, 2], quat_targets[row, 3]), dt)
        mechanization_step(state, dtheta, dvel, dt)
        store_state(state, row, lat_lon_h, velocity_n, quat_nb)
        for i in range(3):
            dtheta_b[row, i] = dtheta[i]
            dvel_b[row, i] = dvel[i]


class TrajectoryTruthStream(EpochStream):
    """The truth of a trajectory-file scenario as a stream of chunks (the :class:`EpochStream` interface).

    Epochs are ``t_k = k / imu_rate_hz`` from the file's first row. When every epoch is a row of the
    file the rows are used as they are; otherwise velocity and attitude are interpolated
    (:mod:`inssim_ros.core.nav.interpolation`).
    """

    def __init__(self, scenario: Scenario, *, imu_rate_hz: float | None = None) -> None:
        data: TrajectoryData = scenario.trajectory
        super().__init__(scenario, imu_rate_hz=imu_rate_hz, duration_s=data.duration_s, input_name="trajectory")
        self.data = data
        self.velocity_spline = CubicSpline(data.time_s, data.velocity_n)
        self._row_of_epoch = self._rows_at_epochs()
        self._attitude_spline = None if self._row_of_epoch is not None else AttitudeSpline(data.time_s, data.quat_nb)
        self.initial = NavState(lat_rad=float(data.lat_rad[0]), lon_rad=float(data.lon_rad[0]),
                                height_m=float(data.height_m[0]), velocity_n=data.velocity_n[0].copy(),
                                quat_nb=data.quat_nb[0].copy())
        self.position_mismatch_m, self.position_mismatch_time_s = self._position_velocity_mismatch()

    @property
    def interpolated(self) -> bool:
        """Whether velocity and attitude are interpolated to the IMU epochs."""
        return self._row_of_epoch is None

    def _rows_at_epochs(self) -> np.ndarray | None:
        """Row index for every epoch 0 .. last_epoch if each epoch is a row of the file, else None."""
        time = self.data.time_s
        nearest = np.rint(time * self.imu_rate_hz)
        on_grid = np.abs(time - nearest / self.imu_rate_hz) <= EPOCH_MATCH_TOLERANCE_S
        rows = np.full(self.last_epoch + 1, -1, dtype=np.int64)
        epochs = nearest[on_grid].astype(np.int64)
        inside = epochs <= self.last_epoch
        rows[epochs[inside]] = np.flatnonzero(on_grid)[inside]
        return rows if (rows >= 0).all() else None

    def targets(self, epochs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Velocity ``(n, 3)`` and attitude ``(n, 4)`` the truth must have at ``epochs``."""
        if self._row_of_epoch is not None:
            rows = self._row_of_epoch[epochs]
            return self.data.velocity_n[rows], self.data.quat_nb[rows]
        times = epochs / self.imu_rate_hz
        return self.velocity_spline(times), self._attitude_spline(times)

    def _position_velocity_mismatch(self) -> tuple[float, float]:
        """Largest distance between the file's positions and its velocities integrated from the start,
        and when (the integral of each interval is the velocity spline's, exact for it)."""
        steps = np.column_stack(position_steps_ned(self.data))
        gap = np.cumsum(self.velocity_spline.interval_integrals() - steps, axis=0)
        distance = np.linalg.norm(gap, axis=1)
        worst = int(np.argmax(distance))
        return float(distance[worst]), float(self.data.time_s[worst + 1])

    def notes(self) -> list[str]:
        """Positions that disagree with the velocities, and time not sampled."""
        notes = []
        if self.position_mismatch_m > MISMATCH_NOTE_THRESHOLD_M:
            notes.append(f"positions and velocities in {self.data.source} disagree: the velocities, integrated, "
                         f"are up to {self.position_mismatch_m:.6g} m from the positions (at t = "
                         f"{self.position_mismatch_time_s:.6g} s); the truth follows the velocities")
        if len(self.data) > self.epoch_count:
            notes.append(f"{self.data.source} has {len(self.data)} rows for {self.epoch_count} IMU epochs: the IMU "
                         "reaches the trajectory at its epochs only, the rows between them shape nothing but the "
                         "interpolation")
        return notes + super().notes()

    def _start(self) -> tuple[np.ndarray, None]:
        velocity, quat = self.targets(np.array([0, 1]))
        state = make_state(self.initial, gravity=self.scenario.gravity,
                           previous_velocity_n=2.0 * velocity[0] - velocity[1])
        _prime(state, tuple(velocity[1]), tuple(quat[1]), self.imu_interval_s, PRIMING_ITERATIONS)
        return state, None

    def _fill(self, state, carried, epochs, lat_lon_h, velocity_n, quat_nb, dtheta_v, dvel_v) -> None:
        velocity_targets, quat_targets = self.targets(epochs)
        _inverse_block(state, np.ascontiguousarray(velocity_targets), np.ascontiguousarray(quat_targets),
                       self.imu_interval_s, lat_lon_h, velocity_n, quat_nb, dtheta_v, dvel_v)
