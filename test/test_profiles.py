"""Motion profiles: closed-form pieces, the thesis turn and speed-change shapes, and join reports."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import EPS, scenario
from scipy.integrate import quad

from inssim_ros.core.scenario.fields import ScenarioError
from inssim_ros.core.scenario.profiles import (
    Ballistic,
    Channel,
    Linear,
    Piece,
    PieceKind,
    SegmentStart,
    Sinusoid,
    SmoothStep,
    Trapezoid,
    piece_value,
)

START = SegmentStart(speed_mps=20.0, roll_rad=0.0, pitch_rad=math.radians(30.0), yaw_rad=0.0, gravity_mps2=9.8)


def evaluate(pieces: list[Piece], t: float, *, base: float = 0.0, side: str = "right") -> tuple[float, float]:
    """(value, integral) of a piece list at segment time ``t``; at a boundary, ``side`` picks the piece."""
    integral = base
    current = 0
    for i in range(1, len(pieces)):
        boundary = pieces[i].start_s
        if boundary < t or (boundary == t and side == "right"):
            _, integral = piece_value(int(pieces[current].kind), integral, np.array(pieces[current].coef),
                                      boundary - pieces[current].start_s)
            current = i
    piece = pieces[current]
    return piece_value(int(piece.kind), integral, np.array(piece.coef), t - piece.start_s)


def derivative(pieces: list[Piece], t: float, side: str) -> float:
    """One-sided derivative of the value of the piece active on ``side`` of ``t``, from its coefficients."""
    index = max(i for i, p in enumerate(pieces) if p.start_s < t or (side == "right" and p.start_s == t))
    c = pieces[index].coef
    tau = t - pieces[index].start_s
    return c[1] + 2 * c[2] * tau + c[3] * c[4] * math.cos(c[4] * tau + c[5])


@pytest.mark.parametrize("ramp_fraction", [0.05, 0.25, 0.4, 0.5])
@pytest.mark.parametrize("change", [math.radians(90.0), -2.0, 12.5])
def test_smooth_step_is_the_thesis_turn_profile(change, ramp_fraction):
    """Type 7 (eqs. 3-9..3-13): total change exact, rate and its slope continuous, peak rate
    change / (T - t1), rate zero at both ends."""
    duration = 8.0
    pieces = SmoothStep(change, ramp_fraction).pieces(duration, Channel.YAW_RATE, START)
    value_end, integral_end = evaluate(pieces, duration)
    assert integral_end == pytest.approx(change, rel=8 * EPS)
    assert evaluate(pieces, 0.0)[0] == 0.0 and value_end == pytest.approx(0.0, abs=16 * EPS * abs(change))
    t1 = ramp_fraction * duration
    assert evaluate(pieces, duration / 2)[0] == pytest.approx(change / (duration - t1), rel=8 * EPS)
    for piece in pieces[1:]:
        t = piece.start_s
        left, right = evaluate(pieces, t, side="left")[0], evaluate(pieces, t)[0]
        assert left == pytest.approx(right, abs=16 * EPS * abs(change))
        slope_left, slope_right = derivative(pieces, t, "left"), derivative(pieces, t, "right")
        assert slope_left == pytest.approx(slope_right, abs=64 * EPS * abs(change))


@pytest.mark.parametrize("ramp_fraction", [0.1, 0.25, 0.5])
def test_trapezoid_is_the_thesis_speed_change_profile(ramp_fraction):
    """Types 2/3 (fig. 3.4): the speed changes by exactly dv, acceleration continuous, peak dv / (T (1 - r))."""
    duration, change = 6.0, 8.0
    pieces = Trapezoid(change, ramp_fraction).pieces(duration, Channel.ACCELERATION, START)
    assert evaluate(pieces, duration)[1] == pytest.approx(change, rel=8 * EPS)
    assert evaluate(pieces, duration / 2)[0] == pytest.approx(change / (duration * (1 - ramp_fraction)), rel=8 * EPS)
    for piece in pieces[1:]:
        left, right = evaluate(pieces, piece.start_s, side="left")[0], evaluate(pieces, piece.start_s)[0]
        assert left == pytest.approx(right, abs=16 * EPS * change)


@pytest.mark.parametrize("shape", [Linear(-0.3, 1.7), Sinusoid(0.8, 2.5), Sinusoid(0.8, 2.5, math.pi / 2)])
def test_closed_form_integrals_equal_numerical_quadrature(shape):
    """The integral each piece reports equals scipy.quad of its value (1e-12)."""
    (piece,) = shape.pieces(7.0, Channel.ACCELERATION, START)
    for t in (0.3, 2.0, 6.9):
        numeric, _ = quad(lambda x: piece_value(int(piece.kind), 0.0, np.array(piece.coef), x)[0], 0.0, t,
                          epsabs=1e-14)
        assert piece_value(int(piece.kind), 0.0, np.array(piece.coef), t)[1] == pytest.approx(numeric, abs=1e-12)


def test_ballistic_pieces_fly_a_parabola():
    """Ballistic speed and pitch are those of v0 [cos p, sin p] - g t [0, 1]; their rates are the derivatives."""
    speed_piece, = Ballistic().pieces(10.0, Channel.ACCELERATION, START)
    pitch_piece, = Ballistic().pieces(10.0, Channel.PITCH_RATE, START)
    assert speed_piece.kind is PieceKind.BALLISTIC_SPEED and pitch_piece.kind is PieceKind.BALLISTIC_PITCH
    vx, vz0, g = 20.0 * math.cos(START.pitch_rad), 20.0 * math.sin(START.pitch_rad), 9.8
    for t in (0.0, 1.0, 2.04, 3.5):
        vz = vz0 - g * t
        accel, speed = piece_value(int(speed_piece.kind), 20.0, np.array(speed_piece.coef), t)
        pitch_rate, pitch = piece_value(int(pitch_piece.kind), START.pitch_rad, np.array(pitch_piece.coef), t)
        assert speed == pytest.approx(math.hypot(vx, vz), rel=8 * EPS)
        assert pitch == pytest.approx(math.atan2(vz, vx), abs=8 * EPS)
        h = 1e-5  # central differences: error ~ h^2 |v'''| ~ 1e-9
        speed_rate = (piece_value(int(speed_piece.kind), 20.0, np.array(speed_piece.coef), t + h)[1]
                      - piece_value(int(speed_piece.kind), 20.0, np.array(speed_piece.coef), t - h)[1]) / (2 * h)
        angle_rate = (piece_value(int(pitch_piece.kind), 0.0, np.array(pitch_piece.coef), t + h)[1]
                      - piece_value(int(pitch_piece.kind), 0.0, np.array(pitch_piece.coef), t - h)[1]) / (2 * h)
        assert accel == pytest.approx(speed_rate, abs=1e-8)
        assert pitch_rate == pytest.approx(angle_rate, abs=1e-8)


@pytest.mark.parametrize(("row", "force_jump", "rate_jump_dps"), [
    ([4, 5, 0.7, 0], 0.7, 0.0),                    # constant acceleration from rest of acceleration
    ([6, 5, 1.5, 0], 1.5, 0.0),                    # linear acceleration starting at 1.5
    ([8, 5, 6.0, 0], 10.0 * math.radians(6.0), 6.0),  # circle: yaw rate and centripetal force appear at once
    ([91, 5, 10.0, 3.0], 10.0 * math.radians(3.0), 3.0),  # cosine yaw rate starts at its amplitude
])
def test_jumps_are_reported_with_time_and_size(row, force_jump, rate_jump_dps):
    """A segment whose first value differs from the previous segment's last is reported at its start:
    |delta f| = |[delta a, 0, 0] + delta w x [v, 0, 0]|, |delta w|."""
    profile = scenario([[1, 3, 0, 0], row], speed_mps=10.0).profile
    (report,) = profile.joins
    assert report.time_s == 3.0
    assert report.specific_force_jump_mps2 == pytest.approx(force_jump, rel=1e-12)
    assert math.degrees(report.angular_rate_jump_radps) == pytest.approx(rate_jump_dps, rel=1e-12)
    assert f"start of motion[1] (type {row[0]})" in report.describe()


@pytest.mark.parametrize("rows", [[[2, 5, 3, 0]], [[3, 5, 4, 0]], [[5, 4, 0.5, 2.0]], [[7, 5, 0, 30]], [[9, 5, 5, 6]],
                                  [[10, 5, 0, 4], [10, 5, 4, 0]]])
def test_smooth_segments_are_not_reported(rows):
    """Segments that start and end at zero rate (whole periods for sinusoids) join smoothly: nothing reported."""
    assert scenario([[1, 3, 0, 0], *rows, [1, 3, 0, 0]], speed_mps=10.0).profile.joins == ()


def test_a_ramp_that_ends_at_a_nonzero_rate_is_reported_where_it_stops():
    """Type 10 from 0 to 4 deg/s followed by uniform motion: the rate drops back to 0 at the join."""
    (report,) = scenario([[1, 3, 0, 0], [10, 5, 0, 4], [1, 3, 0, 0]], speed_mps=10.0).profile.joins
    assert report.time_s == 8.0
    assert math.degrees(report.angular_rate_jump_radps) == pytest.approx(4.0, rel=1e-12)


def test_unrealizable_segments_are_refused_with_their_place():
    """Ballistic flight from rest and a pitch past 90 deg name the segment that cannot be realized."""
    with pytest.raises(ScenarioError, match=r"motion\[1\] \(ballistic\): ballistic flight needs a positive speed"):
        scenario([[1, 1, 0, 0], {"ballistic": {"duration_s": 2}}])
    with pytest.raises(ScenarioError, match=r"motion\[0\] \(pitch_change\): pitch reaches 100 deg"):
        scenario([{"pitch_change": {"duration_s": 2, "angle_deg": 90}}], pitch_deg=10.0)
