"""GNSS receiver output: the antenna's position and velocity with errors (SPEC section 6; thesis 3.4).

At every GNSS epoch (every ``imu_rate_hz / rate_hz``-th IMU epoch, from ``t = 1 / rate_hz``):

- antenna position exactly through ECEF: ``r_ant^e = r^e + C_n^e C_b^n l^b``;
- antenna velocity (Earth-referenced, NED axes of the IMU point):
  ``v_ant = v^n + C_b^n (w_ib^b x l^b) - w_ie^n x (C_b^n l^b)`` (the ``w_ie^n`` form of the SPEC);
- errors per N/E/D axis: white noise plus an optional Gauss-Markov term advanced at the GNSS rate,
  position errors applied as small NED offsets (``dlat = dN/(M+h)``, ``dlon = dE/((N+h) cos lat)``,
  ``dh = -dD``);
- outages (listed intervals and/or a periodic pattern): the epoch reports no fix (NaN values,
  status ``NO_FIX``) or is left out, as configured; the error processes keep running through them;
- latency: the fix output at ``t`` is the antenna state at ``t - latency_s`` (a receiver whose
  solution arrives late and is stamped on arrival);
- fix states (:mod:`~inssim_ros.core.sensors.fix_states`): with a chain or a script of solution types, each epoch's
  errors, 1-sigma and status are those of its state (``none``: no fix, as in an outage); without one, the
  receiver is one state with the figures above;
- dual-antenna heading (:mod:`~inssim_ros.core.sensors.gnss_heading`): at the epochs with a fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum, IntEnum

import numpy as np

from inssim_ros.core.nav.attitude import dcm_from_quat_array
from inssim_ros.core.nav.earth import (
    ecef_to_geodetic,
    geodetic_to_ecef,
    radii_of_curvature,
    rotation_rates_n_array,
)
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.sensors.fix_states import (
    FIX_STATE_CODES,
    FixState,
    FixStateChain,
    FixStateModel,
    FixStateProcess,
    ReportedStd,
)
from inssim_ros.core.sensors.gnss_heading import HeadingChunk, HeadingGenerator, HeadingModel
from inssim_ros.core.sensors.imu_errors import GaussMarkov, NoiseSource, noise_generator
from inssim_ros.core.sensors.sampling import GaussMarkovSequence, SensorTimingError


class GnssTimingError(SensorTimingError):
    """A GNSS rate or latency that does not fall on IMU epochs; ``field`` is the scenario key at fault."""


class FixStatus(IntEnum):
    """Fix status per epoch; the values are ``sensor_msgs/NavSatStatus``'s."""

    NO_FIX = -1
    FIX = 0
    SBAS_FIX = 1
    GBAS_FIX = 2


class GnssGrade(Enum):
    """Receiver classes of the thesis (section 3.4)."""

    HIGH = "high"
    MID = "mid"
    LOW = "low"


@dataclass(frozen=True)
class GradeFigures:
    """White-noise 1-sigma per N/E/D axis and the fix status a receiver of that class reports."""

    position_sigma_m: float
    velocity_sigma_mps: float
    status: FixStatus


# Thesis section 3.4: position 0.03 / 0.3 / 3 m, velocity 0.05 / 0.5 / 5 m/s (RTK, differential, single point).
GNSS_GRADES: dict[GnssGrade, GradeFigures] = {
    GnssGrade.HIGH: GradeFigures(0.03, 0.05, FixStatus.GBAS_FIX),
    GnssGrade.MID: GradeFigures(0.3, 0.5, FixStatus.SBAS_FIX),
    GnssGrade.LOW: GradeFigures(3.0, 5.0, FixStatus.FIX),
}


# The solution type a receiver of one fixed status reports (no fix-state chain): its GGA quality code.
STATUS_FIX_STATES = {FixStatus.GBAS_FIX: FixState.RTK_FIXED, FixStatus.SBAS_FIX: FixState.DGNSS,
                     FixStatus.FIX: FixState.SINGLE}


class OutageOutput(Enum):
    """What an epoch inside an outage produces."""

    NO_FIX = "no_fix"  # a row / message with status NO_FIX and NaN values
    SILENT = "silent"  # nothing


@dataclass(frozen=True)
class OutagePattern:
    """``duration_s`` of outage every ``period_s``, the first starting at ``first_start_s``."""

    period_s: float
    duration_s: float
    first_start_s: float = 0.0

    def contains(self, time_s: np.ndarray) -> np.ndarray:
        """Whether each time is inside an outage of the pattern (start included, end excluded)."""
        since = time_s - self.first_start_s
        return (since >= 0.0) & (np.mod(since, self.period_s) < self.duration_s)


@dataclass(frozen=True)
class GnssModel(ReportedStd):
    """A receiver: rate, lever arm ``l^b`` (FRD, m), errors per N/E/D axis, outages, latency."""

    grade: str = "mid"
    rate_hz: float = 1.0
    lever_arm_b_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    position_sigma_m: np.ndarray = field(default_factory=lambda: np.full(3, 0.3))
    velocity_sigma_mps: np.ndarray = field(default_factory=lambda: np.full(3, 0.5))
    position_gm: GaussMarkov = field(default_factory=GaussMarkov)
    velocity_gm: GaussMarkov = field(default_factory=GaussMarkov)
    outages_s: tuple[tuple[float, float], ...] = ()
    outage_pattern: OutagePattern | None = None
    outage_output: OutageOutput = OutageOutput.NO_FIX
    latency_s: float = 0.0
    status: FixStatus = FixStatus.SBAS_FIX
    fix_chain: FixStateChain | None = None  # solution types over time (None: always the one above)
    heading: HeadingModel | None = None  # a second antenna's baseline (None: no heading output)

    def chain(self) -> FixStateChain:
        """The fix states of the receiver: its chain, or the one state of the figures above."""
        if self.fix_chain is not None:
            return self.fix_chain
        return FixStateChain((FixStateModel(STATUS_FIX_STATES[self.status], self.position_sigma_m,
                                            self.velocity_sigma_mps, self.position_gm, self.velocity_gm),))

    def in_outage(self, time_s: np.ndarray) -> np.ndarray:
        """Whether each time falls in an outage (intervals: start included, end excluded)."""
        inside = np.zeros(time_s.shape, dtype=bool)
        for start, end in self.outages_s:
            inside |= (time_s >= start) & (time_s < end)
        if self.outage_pattern is not None:
            inside |= self.outage_pattern.contains(time_s)
        return inside


@dataclass(frozen=True)
class GnssChunk:
    """GNSS epochs ``(m,)``: output time, antenna position (rad, m), NED velocity, 1-sigma, status; and the same
    velocity and its covariance in the vehicle frame at the measured epoch (``velocity_v``, ``(m, 3)``,
    ``velocity_covariance_v``, ``(m, 3, 3)``: ``C_n^v v^n`` and ``C_n^v diag(sigma^2) C_v^n``)."""

    epoch: np.ndarray
    time_s: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    height_m: np.ndarray
    velocity_n: np.ndarray
    position_std_m: np.ndarray
    velocity_std_mps: np.ndarray
    status: np.ndarray
    velocity_v: np.ndarray
    velocity_covariance_v: np.ndarray
    fix_state: np.ndarray  # (m,) the GGA quality code of each epoch's solution (0: none)
    heading: HeadingChunk | None = None

    def __len__(self) -> int:
        return self.epoch.shape[0]


def antenna_position(nav: NavSolution, mat_nb: np.ndarray, lever_arm_b: np.ndarray) -> tuple[np.ndarray, ...]:
    """Geodetic antenna position ``r^e + C_n^e C_b^n l^b``, exactly through ECEF."""
    lever_n = mat_nb @ lever_arm_b
    sin_lat, cos_lat = np.sin(nav.lat_rad), np.cos(nav.lat_rad)
    sin_lon, cos_lon = np.sin(nav.lon_rad), np.cos(nav.lon_rad)
    north, east, down = lever_n[:, 0], lever_n[:, 1], lever_n[:, 2]
    # C_n^e [N, E, D]: the NED axes expressed in ECEF.
    offset_e = np.column_stack([
        -sin_lat * cos_lon * north - sin_lon * east - cos_lat * cos_lon * down,
        -sin_lat * sin_lon * north + cos_lon * east - cos_lat * sin_lon * down,
        cos_lat * north - sin_lat * down,
    ])
    return ecef_to_geodetic(geodetic_to_ecef(nav.lat_rad, nav.lon_rad, nav.height_m) + offset_e)


def antenna_velocity(nav: NavSolution, mat_nb: np.ndarray, rate_ib_b: np.ndarray,
                     lever_arm_b: np.ndarray) -> np.ndarray:
    """``v^n + C_b^n (w_ib^b x l^b) - w_ie^n x (C_b^n l^b)``, ``(n, 3)``."""
    lever = np.broadcast_to(lever_arm_b, rate_ib_b.shape)
    lever_n = mat_nb @ lever_arm_b
    w_ie, _ = rotation_rates_n_array(nav.lat_rad, nav.height_m, nav.velocity_n)
    return (nav.velocity_n + np.einsum("nij,nj->ni", mat_nb, np.cross(rate_ib_b, lever))
            - np.cross(w_ie, lever_n))


def epoch_timing(model: GnssModel, imu_rate_hz: float, *, duration_s: float | None = None) -> tuple[int, int]:
    """IMU epochs per GNSS epoch and the latency in IMU epochs; :class:`GnssTimingError` if either is not a whole
    number, or (given the run's ``duration_s``) if the latency leaves no fix in the run."""
    ratio = imu_rate_hz / model.rate_hz
    epoch_step = round(ratio)
    if abs(ratio - epoch_step) > 1e-9 * ratio or epoch_step < 1:
        raise GnssTimingError("gnss.rate_hz", f"the GNSS rate {model.rate_hz:g} Hz must divide the IMU rate "
                              f"{imu_rate_hz:g} Hz (GNSS epochs are IMU epochs)")
    delay = model.latency_s * imu_rate_hz
    delay_epochs = round(delay)
    if abs(delay - delay_epochs) > 1e-9 * max(delay, 1.0):
        raise GnssTimingError("gnss.latency_s", f"the latency {model.latency_s:g} s must be a whole number of IMU "
                              f"intervals ({1.0 / imu_rate_hz:g} s)")
    if duration_s is not None and model.latency_s >= duration_s:
        raise GnssTimingError("gnss.latency_s", f"the latency {model.latency_s:g} s is not shorter than the run "
                              f"({duration_s:g} s): no fix would be output")
    return epoch_step, delay_epochs


def run_notes(model: GnssModel, duration_s: float) -> list[str]:
    """What of the receiver's configuration this run never reaches (told, not silently dropped)."""
    notes = []
    first_fix_s = 1.0 / model.rate_hz + model.latency_s
    if first_fix_s > duration_s:
        notes.append(f"gnss: the first fix would be output at {first_fix_s:g} s, after the end of the run "
                     f"({duration_s:g} s): there are no GNSS epochs")
    for index, (start, _) in enumerate(model.outages_s):
        if start >= duration_s:
            notes.append(f"gnss.outages[{index}] starts at {start:g} s, after the end of the run ({duration_s:g} s): "
                         "it has no effect")
    pattern = model.outage_pattern
    if pattern is not None and pattern.first_start_s >= duration_s:
        notes.append(f"gnss.outage_pattern.first_start_s is {pattern.first_start_s:g} s, after the end of the run "
                     f"({duration_s:g} s): it has no effect")
    return notes


class GnssGenerator:
    """Produces the :class:`GnssChunk` of each block of truth epochs (consecutive blocks)."""

    def __init__(self, model: GnssModel, *, seed: int, imu_rate_hz: float, mat_vb: np.ndarray | None = None) -> None:
        self.epoch_step, self.delay_epochs = epoch_timing(model, imu_rate_hz)
        self.model = model
        self.imu_rate_hz = imu_rate_hz
        # The truth is of the vehicle frame v; the lever arm is given in b: l^v = C_b^v l^b.
        self._lever_v = model.lever_arm_b_m if mat_vb is None else mat_vb.T @ model.lever_arm_b_m
        dt = 1.0 / model.rate_hz
        self.chain = model.chain()
        # Per state (the first with the receiver's original generators): white and Gauss-Markov position, velocity.
        self._noise = []
        for index, state in enumerate(self.chain.states):
            instance = () if index == 0 else (index,)
            self._noise.append((
                noise_generator(seed, NoiseSource.GNSS_POSITION_WHITE, *instance),
                noise_generator(seed, NoiseSource.GNSS_VELOCITY_WHITE, *instance),
                GaussMarkovSequence(state.position_gm, dt, noise_generator(seed, NoiseSource.GNSS_POSITION_GM,
                                                                           *instance), (3,)),
                GaussMarkovSequence(state.velocity_gm, dt, noise_generator(seed, NoiseSource.GNSS_VELOCITY_GM,
                                                                           *instance), (3,))))
        self.states = FixStateProcess(self.chain, noise_generator(seed, NoiseSource.GNSS_FIX_STATE_CHAIN))
        # Per state: NavSatStatus (a receiver without a chain: its configured status), GGA quality, whether it fixes.
        codes = [FIX_STATE_CODES[s.state] for s in self.chain.states]
        self._status_of = np.array([int(model.status) if model.fix_chain is None else c.status for c in codes],
                                   dtype=np.int8)
        self._quality_of = np.array([c.gga_quality for c in codes], dtype=np.int8)
        self._has_fix = np.array([s.has_fix for s in self.chain.states])
        self._heading = None if model.heading is None else HeadingGenerator(model.heading, seed=seed)
        # Truth and increments of the last delay_epochs epochs (for the latency).
        self._history: tuple[NavSolution, np.ndarray] | None = None
        self._history_first_epoch = 1

    def process(self, epochs: np.ndarray, nav: NavSolution, dtheta_v: np.ndarray, rate_source) -> GnssChunk:
        """The GNSS epochs among ``epochs`` (truth ``nav`` and true increments ``dtheta_v``, vehicle frame);
        ``rate_source(epochs, nav, dtheta_v)`` gives ``w_iv^v`` there."""
        nav_all, dtheta_all, first = self._with_history(epochs, nav, dtheta_v)
        output = epochs[epochs % self.epoch_step == 0]
        source = output - self.delay_epochs
        valid = source >= 1
        output, source = output[valid], source[valid]
        rows = source - first
        truth = nav_all.rows(rows)
        m = output.shape[0]
        mat_nb = dcm_from_quat_array(truth.quat_nb)
        lat, lon, height = antenna_position(truth, mat_nb, self._lever_v)
        velocity = antenna_velocity(truth, mat_nb, rate_source(source, truth, dtheta_all[rows]),
                                    self._lever_v)
        time_s = output / self.imu_rate_hz
        state = self.states.states_at(time_s)
        position_error, velocity_error = np.zeros((m, 3)), np.zeros((m, 3))
        position_std, velocity_std = np.empty((m, 3)), np.empty((m, 3))
        for index, (fix_model, (white_position, white_velocity, gm_position, gm_velocity)) in enumerate(
                zip(self.chain.states, self._noise, strict=True)):
            mine = state == index  # every state's errors are drawn and advanced; this state's rows take its own
            drawn_position = (fix_model.position_sigma_m * white_position.standard_normal((m, 3))
                              + gm_position.advance(m))
            drawn_velocity = (fix_model.velocity_sigma_mps * white_velocity.standard_normal((m, 3))
                              + gm_velocity.advance(m))
            position_error[mine], velocity_error[mine] = drawn_position[mine], drawn_velocity[mine]
            position_std[mine], velocity_std[mine] = fix_model.position_std_m, fix_model.velocity_std_mps
        meridian, prime_vertical = radii_of_curvature(np.sin(lat))
        lat, lon, height = (lat + position_error[:, 0] / (meridian + height),
                            lon + position_error[:, 1] / ((prime_vertical + height) * np.cos(lat)),
                            height - position_error[:, 2])
        velocity = velocity + velocity_error
        status, fix_state = self._status_of[state], self._quality_of[state]
        # The vehicle-frame velocity and covariance at the measured epoch (the attitude of the source epoch).
        velocity_v = np.einsum("nji,nj->ni", mat_nb, velocity)
        covariance_v = np.einsum("nji,nj,njk->nik", mat_nb, velocity_std**2, mat_nb)
        no_fix = self.model.in_outage(time_s) | ~self._has_fix[state]
        heading = None if self._heading is None else self._heading.process(mat_nb, ~no_fix)
        if self.model.outage_output is OutageOutput.SILENT:
            keep = ~no_fix
            output, time_s, lat, lon, height, velocity, status, velocity_v, covariance_v, fix_state = (
                a[keep] for a in (output, time_s, lat, lon, height, velocity, status, velocity_v, covariance_v,
                                  fix_state))
            position_std, velocity_std = position_std[keep], velocity_std[keep]
            if heading is not None:
                heading = HeadingChunk(heading.heading_rad[keep], heading.pitch_rad[keep])
        else:
            status[no_fix] = FixStatus.NO_FIX
            fix_state[no_fix] = FIX_STATE_CODES[FixState.NONE].gga_quality
            for values in (lat, lon, height):
                values[no_fix] = math.nan
            velocity[no_fix] = math.nan
            velocity_v[no_fix] = math.nan
        return GnssChunk(epoch=output, time_s=time_s, lat_rad=lat, lon_rad=lon, height_m=height,
                         velocity_n=velocity, position_std_m=position_std, velocity_std_mps=velocity_std,
                         status=status, velocity_v=velocity_v, velocity_covariance_v=covariance_v,
                         fix_state=fix_state, heading=heading)

    def _with_history(self, epochs: np.ndarray, nav: NavSolution,
                      dtheta_v: np.ndarray) -> tuple[NavSolution, np.ndarray, int]:
        """This block's truth preceded by the last ``delay_epochs`` epochs of the previous blocks."""
        if self.delay_epochs == 0:
            return nav, dtheta_v, int(epochs[0])
        if self._history is None:
            combined, dtheta, first = nav, dtheta_v, int(epochs[0])
        else:
            history, history_dtheta = self._history
            combined = history.then(nav)
            dtheta = np.concatenate([history_dtheta, dtheta_v])
            first = self._history_first_epoch
        keep = min(self.delay_epochs, len(combined))
        self._history = (combined.rows(slice(-keep, None)), dtheta[-keep:])
        self._history_first_epoch = int(epochs[-1]) - keep + 1
        return combined, dtheta, first
