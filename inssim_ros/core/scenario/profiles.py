"""Motion profiles: what each segment does to speed and Euler angles (SPEC section 4).

A scenario's motion is four channels of time, each piecewise closed-form:

==========================  ================================  ==================
channel                     value (rate)                      integral
==========================  ================================  ==================
``Channel.ACCELERATION``    longitudinal acceleration a_x     speed v along x_v
``Channel.ROLL_RATE``       roll rate                         roll
``Channel.PITCH_RATE``      pitch rate                        pitch
``Channel.YAW_RATE``        yaw rate                          yaw
==========================  ================================  ==================

Each segment gives every channel a :class:`Shape`; a shape turns into
:class:`Piece` objects (one formula each, a :class:`PieceKind`). All pieces of
all channels are laid on one time partition, the :class:`ProfileTable`, that
the compiled generator walks. Integrals (speed, angles) are evaluated in closed
form, so the profile is exact at any time; the built-in shapes keep every
channel continuous, and :func:`build_profile_table` reports every join where a
channel value (hence specific force or angular rate) jumps.
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import NamedTuple, Protocol

import numpy as np

from inssim_ros.core._jit import jit


class Oscillation(IntEnum):
    """What a kinematic oscillation row moves: an Euler angle, the speed (surge) or the height (heave)."""

    ROLL = 0
    PITCH = 1
    YAW = 2
    SURGE = 3
    HEAVE = 4  # displacement along n-frame down


class Channel(IntEnum):
    """The four motion channels, in table column order."""

    ACCELERATION = 0
    ROLL_RATE = 1
    PITCH_RATE = 2
    YAW_RATE = 3


CHANNEL_COUNT = len(Channel)
COEFFICIENT_COUNT = 6


class PieceKind(IntEnum):
    """Closed-form formulas a piece can follow (``tau`` = time since the piece origin).

    POLY_SINE
        ``c0 + c1 tau + c2 tau^2 + A sin(w tau + phase)``; coefficients ``(c0, c1, c2, A, w, phase)``.
    BALLISTIC_PITCH, BALLISTIC_SPEED
        Drag-free flight in a uniform gravity ``g``: with horizontal speed ``vx`` and
        vertical (up) speed ``vz = vz0 - g tau``, pitch ``= atan2(vz, vx)`` and speed
        ``= hypot(vx, vz)``; coefficients ``(vx, vz0, g, 0, 0, 0)``.
    """

    POLY_SINE = 0
    BALLISTIC_PITCH = 1
    BALLISTIC_SPEED = 2


_POLY_SINE = int(PieceKind.POLY_SINE)
_BALLISTIC_PITCH = int(PieceKind.BALLISTIC_PITCH)


@jit
def piece_value(kind, base, coef, tau):
    """``(value, integral)`` of one piece at ``tau``; ``base`` is the integral at ``tau = 0``."""
    if kind == _POLY_SINE:
        c0, c1, c2, amplitude, omega, phase = coef[0], coef[1], coef[2], coef[3], coef[4], coef[5]
        value = c0 + tau * (c1 + tau * c2)
        integral = base + tau * (c0 + tau * (0.5 * c1 + tau * c2 / 3.0))
        if amplitude != 0.0:
            value += amplitude * math.sin(omega * tau + phase)
            integral += amplitude * (math.cos(phase) - math.cos(omega * tau + phase)) / omega
        return value, integral
    vx, vz0, gravity = coef[0], coef[1], coef[2]
    vz = vz0 - gravity * tau
    if kind == _BALLISTIC_PITCH:
        return -gravity * vx / (vx * vx + vz * vz), base + math.atan2(vz, vx) - math.atan2(vz0, vx)
    speed = math.sqrt(vx * vx + vz * vz)
    return -gravity * vz / speed, base + speed - math.sqrt(vx * vx + vz0 * vz0)


class ProfileKernelTables(NamedTuple):
    """The profile as the compiled kernels read it (:meth:`ProfileTable.kernel_tables`); per piece and channel."""

    boundaries_s: np.ndarray  # (pieces + 1,) piece start times; the last boundary is open (+inf)
    kinds: np.ndarray  # (pieces, CHANNEL_COUNT) PieceKind
    origins_s: np.ndarray  # (pieces, CHANNEL_COUNT) time the piece's formula counts from
    bases: np.ndarray  # (pieces, CHANNEL_COUNT) the channel's integral at the origin
    coefficients: np.ndarray  # (pieces, CHANNEL_COUNT, COEFFICIENT_COUNT)


@jit
def motion_at(profile, piece, t):
    """Motion at time ``t`` in table piece ``piece`` of ``profile`` (:class:`ProfileKernelTables`).

    Returns ``(accel, speed, roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate)`` in SI units.
    """
    kinds, origins, bases, coefs = profile.kinds, profile.origins_s, profile.bases, profile.coefficients
    accel, speed = piece_value(kinds[piece, 0], bases[piece, 0], coefs[piece, 0], t - origins[piece, 0])
    roll_rate, roll = piece_value(kinds[piece, 1], bases[piece, 1], coefs[piece, 1], t - origins[piece, 1])
    pitch_rate, pitch = piece_value(kinds[piece, 2], bases[piece, 2], coefs[piece, 2], t - origins[piece, 2])
    yaw_rate, yaw = piece_value(kinds[piece, 3], bases[piece, 3], coefs[piece, 3], t - origins[piece, 3])
    return accel, speed, roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate


class Extreme(IntEnum):
    """Rows of :meth:`ProfileTable.envelope`: ``(value, time, piece)`` of each extreme of the motion."""

    SPEED = 0  # max |speed| (m/s)
    ACCELERATION = 1  # max |[a_x, w_z v, -w_y v]| (m/s^2): the path's acceleration in the vehicle frame
    ANGULAR_RATE = 2  # max |w_nb^b| (rad/s)
    HEIGHT_MIN = 3  # lowest height change from the start (m), speed * sin(pitch) integrated
    HEIGHT_MAX = 4  # highest


def _piece_values(kind: np.ndarray, base: np.ndarray, coef: np.ndarray,
                  tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`piece_value` on arrays (one piece per sample): ``(value, integral)``."""
    c0, c1, c2, amplitude, omega, phase = (coef[:, i] for i in range(COEFFICIENT_COUNT))
    value = c0 + tau * (c1 + tau * c2)
    integral = base + tau * (c0 + tau * (0.5 * c1 + tau * c2 / 3.0))
    waving = amplitude != 0.0
    safe_omega = np.where(waving, omega, 1.0)
    value = value + np.where(waving, amplitude * np.sin(omega * tau + phase), 0.0)
    integral = integral + np.where(waving, amplitude * (np.cos(phase) - np.cos(omega * tau + phase)) / safe_omega, 0.0)
    ballistic = kind != _POLY_SINE
    if np.any(ballistic):
        vx, vz0, gravity = c0, c1, c2
        vz = vz0 - gravity * tau
        speed_sq = np.where(ballistic, vx * vx + vz * vz, 1.0)
        pitch = kind == _BALLISTIC_PITCH
        value = np.where(pitch, -gravity * vx / speed_sq, np.where(ballistic, -gravity * vz / np.sqrt(speed_sq),
                                                                    value))
        integral = np.where(pitch, base + np.arctan2(vz, vx) - np.arctan2(vz0, vx),
                            np.where(ballistic, base + np.sqrt(speed_sq) - np.hypot(vx, vz0), integral))
    return value, integral


# ----------------------------------------------------------------------------- shapes
# ----------------------------------------------------------------------------- shapes
@dataclass(frozen=True)
class Piece:
    """One formula of a channel, valid from ``start_s`` (since segment start) to the next piece."""

    start_s: float
    kind: PieceKind
    coef: tuple[float, float, float, float, float, float]


def _poly_sine(c0: float = 0.0, c1: float = 0.0, c2: float = 0.0, amplitude: float = 0.0, omega: float = 0.0,
               phase: float = 0.0) -> tuple[float, float, float, float, float, float]:
    return (c0, c1, c2, amplitude, omega, phase)


@dataclass(frozen=True)
class SegmentStart:
    """What a shape may depend on: the channel integrals where its segment starts."""

    speed_mps: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    gravity_mps2: float

    def integral(self, channel: Channel) -> float:
        """Integral (speed or angle) of ``channel`` at the segment start."""
        return (self.speed_mps, self.roll_rad, self.pitch_rad, self.yaw_rad)[channel]


class ShapeError(ValueError):
    """A shape cannot be realized from where its segment starts."""


class Shape(Protocol):
    """A channel's behaviour over one segment."""

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        """The pieces, in order, the first at ``start_s = 0``."""


@dataclass(frozen=True)
class Hold:
    """Zero rate: the integral (speed or angle) stays as it is (thesis type 1)."""

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        return [Piece(0.0, PieceKind.POLY_SINE, _poly_sine())]


@dataclass(frozen=True)
class Constant:
    """Constant value (thesis types 4 and 8)."""

    value: float

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        return [Piece(0.0, PieceKind.POLY_SINE, _poly_sine(self.value))]


@dataclass(frozen=True)
class Linear:
    """Value linear from ``first`` to ``last`` (thesis types 6 and 10)."""

    first: float
    last: float

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        return [Piece(0.0, PieceKind.POLY_SINE, _poly_sine(self.first, (self.last - self.first) / duration_s))]


@dataclass(frozen=True)
class Sinusoid:
    """``amplitude sin(2 pi t / period + phase)`` (thesis types 5, 9; 91 with phase pi/2)."""

    amplitude: float
    period_s: float
    phase_rad: float = 0.0

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        omega = 2.0 * math.pi / self.period_s
        coef = _poly_sine(amplitude=self.amplitude, omega=omega, phase=self.phase_rad)
        return [Piece(0.0, PieceKind.POLY_SINE, coef)]


@dataclass(frozen=True)
class Trapezoid:
    """Integral changes by ``change``: value ramps linearly 0 -> peak over ``ramp_fraction * T``,
    holds, ramps back to 0 (thesis types 2 and 3, fig. 3.4). Peak = change / (T (1 - ramp_fraction))."""

    change: float
    ramp_fraction: float

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        ramp_s = self.ramp_fraction * duration_s
        peak = self.change / (duration_s - ramp_s)
        slope = peak / ramp_s
        return _drop_empty([
            Piece(0.0, PieceKind.POLY_SINE, _poly_sine(0.0, slope)),
            Piece(ramp_s, PieceKind.POLY_SINE, _poly_sine(peak)),
            Piece(duration_s - ramp_s, PieceKind.POLY_SINE, _poly_sine(peak, -slope)),
        ], duration_s)


@dataclass(frozen=True)
class SmoothStep:
    """Integral changes by ``change`` with a piecewise-linear (triangular) second derivative:
    thesis type 7, eqs. 3-9..3-13, with ``t1 = ramp_fraction * T`` and ``k = 4 change / (t1^2 (T - t1))``.
    Value and first derivative are continuous everywhere, so joins are smooth."""

    change: float
    ramp_fraction: float

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        t1 = self.ramp_fraction * duration_s
        k = 4.0 * self.change / (t1 * t1 * (duration_s - t1))
        peak = 0.25 * k * t1 * t1
        eighth = 0.125 * k * t1 * t1
        return _drop_empty([
            Piece(0.0, PieceKind.POLY_SINE, _poly_sine(0.0, 0.0, 0.5 * k)),
            Piece(0.5 * t1, PieceKind.POLY_SINE, _poly_sine(eighth, 0.5 * k * t1, -0.5 * k)),
            Piece(t1, PieceKind.POLY_SINE, _poly_sine(peak)),
            Piece(duration_s - t1, PieceKind.POLY_SINE, _poly_sine(peak, 0.0, -0.5 * k)),
            Piece(duration_s - 0.5 * t1, PieceKind.POLY_SINE, _poly_sine(eighth, -0.5 * k * t1, 0.5 * k)),
        ], duration_s)


@dataclass(frozen=True)
class ChangeTo:
    """Bring the integral to ``target`` (speed or angle) with ``step`` (Trapezoid or SmoothStep)."""

    target: float
    step: type[Trapezoid] | type[SmoothStep]
    ramp_fraction: float

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        change = self.target - start.integral(channel)
        return self.step(change, self.ramp_fraction).pieces(duration_s, channel, start)


@dataclass(frozen=True)
class Ballistic:
    """Drag-free flight from the segment's start speed and pitch under the scenario's
    initial normal gravity; drives both the acceleration and pitch-rate channels."""

    def pieces(self, duration_s: float, channel: Channel, start: SegmentStart) -> list[Piece]:
        if not start.speed_mps > 0.0:
            raise ShapeError(f"ballistic flight needs a positive speed at its start, got {start.speed_mps} m/s")
        coef = (start.speed_mps * math.cos(start.pitch_rad), start.speed_mps * math.sin(start.pitch_rad),
                start.gravity_mps2, 0.0, 0.0, 0.0)
        kind = PieceKind.BALLISTIC_SPEED if channel is Channel.ACCELERATION else PieceKind.BALLISTIC_PITCH
        return [Piece(0.0, kind, coef)]


def _drop_empty(pieces: list[Piece], duration_s: float) -> list[Piece]:
    """Remove zero-length pieces (e.g. no constant part when ramp_fraction = 0.5)."""
    ends = [p.start_s for p in pieces[1:]] + [duration_s]
    return [p for p, end in zip(pieces, ends, strict=True) if end > p.start_s]


# ----------------------------------------------------------------------------- table
@dataclass(frozen=True)
class Segment:
    """A stretch of motion: a duration and a shape per channel (absent channels hold)."""

    duration_s: float
    shapes: dict[Channel, Shape]
    label: str  # where it came from, for messages: "motion[3] (type 7)"


@dataclass(frozen=True)
class JoinReport:
    """A time where specific force or angular rate jumps (a channel value is discontinuous)."""

    time_s: float
    where: str  # "start of motion[3] (type 4)"
    specific_force_jump_mps2: float  # |delta f^v|
    angular_rate_jump_radps: float  # |delta w_nv^v|

    def describe(self) -> str:
        """One line for the user."""
        return (f"t = {self.time_s:.6f} s, {self.where}: specific force jumps by "
                f"{self.specific_force_jump_mps2:.6g} m/s^2, angular rate by "
                f"{math.degrees(self.angular_rate_jump_radps):.6g} deg/s")


@dataclass(frozen=True)
class ProfileTable:
    """All pieces on one time partition: piece ``p`` covers ``[boundaries_s[p], boundaries_s[p+1])``.

    ``kind``/``origin_s``/``base``/``coef`` are ``(P, 4)`` / ``(P, 4)`` / ``(P, 4)`` /
    ``(P, 4, 6)``, one column per :class:`Channel`.
    """

    boundaries_s: np.ndarray  # (P + 1,), last = duration
    kind: np.ndarray
    origin_s: np.ndarray
    base: np.ndarray
    coef: np.ndarray
    segment_starts_s: tuple[float, ...]
    joins: tuple[JoinReport, ...] = field(default=())

    @property
    def duration_s(self) -> float:
        """Total duration of the motion."""
        return float(self.boundaries_s[-1])

    def kernel_tables(self) -> ProfileKernelTables:
        """The arrays the compiled kernels take; the last boundary is open (+inf)."""
        boundaries = self.boundaries_s.copy()
        boundaries[-1] = np.inf
        return ProfileKernelTables(boundaries_s=boundaries, kinds=self.kind, origins_s=self.origin_s, bases=self.base,
                                   coefficients=self.coef)

    def motion_rows(self, pieces: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, ...]:
        """:func:`motion_at` on arrays (numpy, no compiled kernel): ``(accel, speed, roll, pitch, yaw, roll_rate,
        pitch_rate, yaw_rate)`` at ``times`` in table pieces ``pieces``."""
        (accel, speed), (roll_rate, roll), (pitch_rate, pitch), (yaw_rate, yaw) = (
            _piece_values(self.kind[pieces, c], self.base[pieces, c], self.coef[pieces, c],
                          times - self.origin_s[pieces, c]) for c in Channel)
        return accel, speed, roll, pitch, yaw, roll_rate, pitch_rate, yaw_rate

    def envelope(self) -> np.ndarray:
        """The extremes of the motion, ``(len(Extreme), 3)`` rows of ``(value, time, piece)``: every piece sampled at
        its ends and at least every 0.25 s (or 1/16 of the shortest sinusoid's period, and 8 times a piece; at
        most :data:`ENVELOPE_MAX_SAMPLES` samples in all), the height change by the trapezoid rule over the same
        samples. A plausibility check of the motion, not an exact bound."""
        omega = np.abs(self.coef[..., 4][self.kind == PieceKind.POLY_SINE])
        shortest_period = 2.0 * math.pi / float(omega.max()) if omega.size and omega.max() > 0.0 else math.inf
        step = max(min(ENVELOPE_STEP_S, shortest_period / 16.0), self.duration_s / ENVELOPE_MAX_SAMPLES)
        lengths = np.diff(self.boundaries_s)
        intervals = np.maximum(8, np.ceil(lengths / step)).astype(np.int64)
        piece = np.repeat(np.arange(lengths.shape[0]), intervals + 1)
        first_sample = np.concatenate([[0], np.cumsum(intervals + 1)[:-1]])
        fraction = (np.arange(piece.shape[0]) - first_sample[piece]) / intervals[piece]
        out = np.zeros((len(Extreme), 3))
        height = previous_climb = previous_t = 0.0
        for chunk in range(0, piece.shape[0], ENVELOPE_CHUNK):
            p = piece[chunk: chunk + ENVELOPE_CHUNK]
            t = self.boundaries_s[p] + lengths[p] * fraction[chunk: chunk + ENVELOPE_CHUNK]
            accel, speed, roll, pitch, _, roll_rate, pitch_rate, yaw_rate = self.motion_rows(p, t)
            w_x, w_y, w_z = _body_rates(roll, pitch, roll_rate, pitch_rate, yaw_rate)
            climb = speed * np.sin(pitch)
            # Trapezoid steps within each piece (the first sample of a piece adds nothing: it repeats the last).
            steps = np.zeros_like(t)
            same_piece = p[1:] == p[:-1]
            steps[1:] = np.where(same_piece, 0.5 * (climb[1:] + climb[:-1]) * np.diff(t), 0.0)
            heights = height + np.cumsum(steps)
            if chunk > 0 and p[0] == piece[chunk - 1]:  # the trapezoid across the chunk boundary
                heights += 0.5 * (climb[0] + previous_climb) * (t[0] - previous_t)
            height, previous_climb, previous_t = float(heights[-1]), float(climb[-1]), float(t[-1])
            values = {Extreme.SPEED: np.abs(speed), Extreme.ACCELERATION: np.sqrt(accel**2 + (w_z * speed) ** 2
                                                                                  + (w_y * speed) ** 2),
                      Extreme.ANGULAR_RATE: np.sqrt(w_x**2 + w_y**2 + w_z**2), Extreme.HEIGHT_MIN: -heights,
                      Extreme.HEIGHT_MAX: heights}
            for extreme, value in values.items():
                best = int(np.argmax(value))
                if value[best] > out[extreme, 0]:
                    out[extreme] = (value[best], t[best], p[best])
        out[Extreme.HEIGHT_MIN, 0] = -out[Extreme.HEIGHT_MIN, 0]
        return out


@dataclass
class _ChannelRun:
    """Pieces of one channel in one segment, with their absolute origins and bases."""

    pieces: list[Piece]
    origins_s: list[float]
    bases: list[float]


class ProfileError(ValueError):
    """A segment cannot be realized; ``label`` says which."""

    def __init__(self, label: str, message: str) -> None:
        super().__init__(message)
        self.label = label
        self.message = message


# Angle beyond which ZYX Euler angles (and Euler kinematics) break down.
_PITCH_LIMIT_RAD = math.radians(89.999)


def build_profile_table(
    segments: list[Segment],
    *,
    speed_mps: float,
    roll_rad: float,
    pitch_rad: float,
    yaw_rad: float,
    gravity_mps2: float,
) -> ProfileTable:
    """Lay the segments end to end from the initial speed and attitude.

    ``gravity_mps2`` is the uniform gravity ballistic segments fly in.
    Raises :class:`ProfileError` for a segment that cannot be realized.
    """
    integrals = [speed_mps, roll_rad, pitch_rad, yaw_rad]  # each channel's integral, by Channel, at a segment start
    boundaries: list[float] = []
    rows: list[tuple[list[int], list[float], list[float], list[tuple[float, ...]]]] = []
    segment_starts: list[float] = []
    t0 = 0.0
    for segment in segments:
        start = SegmentStart(*integrals, gravity_mps2=gravity_mps2)
        runs = []
        for channel in Channel:
            shape = segment.shapes.get(channel, Hold())
            try:
                pieces = shape.pieces(segment.duration_s, channel, start)
            except ShapeError as exc:
                raise ProfileError(segment.label, str(exc)) from None
            runs.append(_channel_run(pieces, t0, integrals[channel]))
        segment_starts.append(t0)
        local_breaks = sorted({p.start_s for run in runs for p in run.pieces})
        for local in local_breaks:
            boundaries.append(t0 + local)
            row_kind, row_origin, row_base, row_coef = [], [], [], []
            for run in runs:
                j = max(i for i, p in enumerate(run.pieces) if p.start_s <= local)
                row_kind.append(int(run.pieces[j].kind))
                row_origin.append(run.origins_s[j])
                row_base.append(run.bases[j])
                row_coef.append(run.pieces[j].coef)
            rows.append((row_kind, row_origin, row_base, row_coef))
        for channel, run in zip(Channel, runs, strict=True):
            last = run.pieces[-1]
            _, integrals[channel] = piece_value.py_func(int(last.kind), run.bases[-1], np.array(last.coef),
                                                segment.duration_s - last.start_s)
        pitch_at_end_rad = integrals[Channel.PITCH_RATE]  # the pitch-rate channel integrates to the pitch
        if abs(pitch_at_end_rad) > _PITCH_LIMIT_RAD:
            raise ProfileError(segment.label, f"pitch reaches {math.degrees(pitch_at_end_rad):.6g} deg "
                                              "at the segment end; it must stay within +-90 deg (ZYX Euler angles)")
        t0 += segment.duration_s
    boundaries.append(t0)
    table = ProfileTable(
        boundaries_s=np.array(boundaries),
        kind=np.array([r[0] for r in rows], dtype=np.int64),
        origin_s=np.array([r[1] for r in rows]),
        base=np.array([r[2] for r in rows]),
        coef=np.array([r[3] for r in rows]),
        segment_starts_s=tuple(segment_starts),
    )
    return dataclasses.replace(table, joins=tuple(_find_jumps(table, segments)))


def _channel_run(pieces: list[Piece], t0: float, integral_at_start: float) -> _ChannelRun:
    """Absolute origins and closed-form bases (integral continuity) of one channel's pieces."""
    bases = [integral_at_start]
    for previous, current in itertools.pairwise(pieces):
        _, end_value = piece_value.py_func(int(previous.kind), bases[-1], np.array(previous.coef),
                                   current.start_s - previous.start_s)
        bases.append(end_value)
    return _ChannelRun(pieces=pieces, origins_s=[t0 + p.start_s for p in pieces], bases=bases)


ENVELOPE_STEP_S = 0.25
ENVELOPE_MAX_SAMPLES = 500_000
ENVELOPE_CHUNK = 50_000

# A channel value change below these is rounding, not a jump.
_FORCE_JUMP_THRESHOLD_MPS2 = 1e-9
_RATE_JUMP_THRESHOLD_RADPS = 1e-12


def _find_jumps(table: ProfileTable, segments: list[Segment]) -> list[JoinReport]:
    """Every interior boundary where specific force or angular rate jumps."""
    if len(table.boundaries_s) < 3:
        return []
    inner = np.arange(1, len(table.boundaries_s) - 1)
    t = table.boundaries_s[inner]
    before, after = table.motion_rows(inner - 1, t), table.motion_rows(inner, t)
    accel_jump = after[0] - before[0]
    speed, roll, pitch = after[1], after[2], after[3]
    rate_jump = _body_rates(roll, pitch, after[5] - before[5], after[6] - before[6], after[7] - before[7])
    # delta f^v = [delta a_x, 0, 0] + delta w_nv^v x [v, 0, 0]
    force_jump = np.sqrt(accel_jump**2 + (rate_jump[2] * speed) ** 2 + (rate_jump[1] * speed) ** 2)
    angular_jump = np.sqrt(rate_jump[0] ** 2 + rate_jump[1] ** 2 + rate_jump[2] ** 2)
    reports = []
    for k in np.flatnonzero((force_jump > _FORCE_JUMP_THRESHOLD_MPS2) | (angular_jump > _RATE_JUMP_THRESHOLD_RADPS)):
        time_s = float(t[k])
        index = bisect.bisect_right(table.segment_starts_s, time_s) - 1
        offset_s = time_s - table.segment_starts_s[index]
        where = f"start of {segments[index].label}" if offset_s == 0.0 else (
            f"{segments[index].label}, {offset_s:.6g} s in")
        reports.append(JoinReport(time_s, where, float(force_jump[k]), float(angular_jump[k])))
    return reports


def _body_rates(roll: np.ndarray, pitch: np.ndarray, roll_rate: np.ndarray, pitch_rate: np.ndarray,
                yaw_rate: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~inssim_ros.core.nav.attitude.euler_rates_to_body_rate` on arrays: ``w_nb^b`` components."""
    sr, cr, sp, cp = np.sin(roll), np.cos(roll), np.sin(pitch), np.cos(pitch)
    return roll_rate - yaw_rate * sp, pitch_rate * cr + yaw_rate * sr * cp, -pitch_rate * sr + yaw_rate * cr * cp
