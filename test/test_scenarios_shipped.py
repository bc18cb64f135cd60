"""Every shipped scenario loads and runs, and shows the physics it is there to show."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS, SPEC_A, SPEC_OMEGA_IE, run_whole

from inssim_ros.core.nav.attitude import euler_from_quat_array
from inssim_ros.core.scenario.scenario import load_scenario
from inssim_ros.core.summary import TrajectorySummary
from inssim_ros.core.truth.motion import TruthStream
from inssim_ros.paths import default_scenario

EXPECTED = {"static", "circle", "s_curve", "l_turn", "cross", "figure8", "vehicle", "ship", "aircraft", "projectile",
            "validation"}


def test_the_issue_list_of_scenarios_ships():
    """static, circle, S, L, cross, figure-8, vehicle, ship, aircraft, projectile and the validation drive are
    all there."""
    assert {p.stem for p in SCENARIOS.glob("*.yaml")} == EXPECTED
    assert default_scenario() == SCENARIOS / "vehicle.yaml"


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_scenario_runs_to_the_end(name):
    """Loads, runs every epoch, stays finite; only the projectile's rail exit is a reported jump."""
    stream = TruthStream(load_scenario(SCENARIOS / f"{name}.yaml"))
    chunk = run_whole(stream)
    assert len(chunk) == stream.last_epoch
    assert stream.unsampled_tail_s == 0.0
    for array in (chunk.dtheta_v, chunk.dvel_v, chunk.nav.velocity_n, chunk.nav.quat_nb, chunk.nav.height_m):
        assert np.isfinite(array).all()
    expected_jumps = 1 if name == "projectile" else 0
    assert len(stream.scenario.profile.joins) == expected_jumps


def test_circle_distance_is_the_integral_of_its_speed_profile():
    """30 s rest, 20 s to 10 m/s (symmetric trapezoid: mean 5 m/s), 10 + 4 + 60 + 4 + 10 s at 10 m/s, 20 s
    to rest, 10 s rest: 100 + 880 + 100 = 1080 m.

    Tolerance: in a turn the mechanized velocity leads the heading by e(t) = w (w dt)^2 t / 6 (the
    velocity update drops w x (w x f) dt^3 / 6), so the centripetal force v w gains an along-track part
    v w e: the speed rises by v w^2 (w dt)^2 t^2 / 12 and the distance by v w^2 (w dt)^2 T^3 / 36 over a
    turn of T = 68 s at w = 6 deg/s (2.2e-4 m); the trapezoidal sum adds (dt^2 / 12) |speed'| ~ 1e-6 m."""
    stream = TruthStream(load_scenario(SCENARIOS / "circle.yaml"))
    summary = TrajectorySummary(stream.initial)
    for chunk in stream.chunks():
        summary.add(chunk)
    omega, dt, turn_s = math.radians(6.0), stream.imu_interval_s, 68.0
    tolerance = 10.0 * omega**2 * (omega * dt) ** 2 * turn_s**3 / 36 + 1e-6
    assert summary.distance_m == pytest.approx(1080.0, abs=tolerance)
    assert summary.max_speed_mps == pytest.approx(10.0, abs=10.0 * omega**2 * (omega * dt) ** 2 * turn_s**2 / 12)


def test_projectile_is_in_free_fall_after_the_rail():
    """In ballistic flight the accelerometers read only what uniform gravity leaves out: Coriolis
    (<= 2 W v) plus the change of gravity with height (3.1e-6 /s^2 per m) and the transport term v^2 / R."""
    stream = TruthStream(load_scenario(SCENARIOS / "projectile.yaml"))
    chunk = run_whole(stream)
    in_flight = chunk.time_s > 2.5 + 0.01
    specific_force = chunk.dvel_v[in_flight] * stream.imu_rate_hz
    climb = chunk.nav.height_m[in_flight].max() - chunk.nav.height_m[in_flight].min()
    speed = 100.0
    bound = 2 * SPEC_OMEGA_IE * speed + 3.1e-6 * climb + speed**2 / SPEC_A
    assert np.linalg.norm(specific_force, axis=1).max() < bound
    pitch = euler_from_quat_array(chunk.nav.quat_nb[in_flight])[:, 1]
    velocity = chunk.nav.velocity_n[in_flight]
    flight_path = np.arctan2(-velocity[:, 2], np.hypot(velocity[:, 0], velocity[:, 1]))
    np.testing.assert_allclose(pitch, flight_path, atol=1e-9)  # no side-slip, no angle of attack


def test_aircraft_turn_is_coordinated():
    """At 25 deg bank and yaw rate g tan(bank) / v the lateral specific force is near zero: what is left is
    the Earth terms and the 0.05 % of g tan(bank) the rounded 2.179 deg/s leaves."""
    stream = TruthStream(load_scenario(SCENARIOS / "aircraft.yaml"))
    chunk = run_whole(stream)
    roll = euler_from_quat_array(chunk.nav.quat_nb)[:, 0]
    turning = np.abs(np.degrees(roll) - 25.0) < 1e-9
    assert turning.sum() > 30 * stream.imu_rate_hz
    lateral = chunk.dvel_v[turning, 1] * stream.imu_rate_hz
    bound = 2 * SPEC_OMEGA_IE * 120.0 + 120.0**2 / SPEC_A + 5e-4 * 9.8 * math.tan(math.radians(25.0))
    assert np.abs(lateral).max() < bound


def test_ship_sways_as_configured():
    """The ship's sway is motion: the truth rolls by 4 deg, pitches by 1.5 deg (its course changes are level)
    and heaves by 0.6 m around sea level (judged over the first minute: the mechanized height then walks
    away from the analytic heave by the two-sample algorithm's dt^2 residual under sway, 0.18 m after
    20 min at 100 Hz, see docs/design.md), and the IMU x gyro sees the roll rate to 3.1e-4 rad/s: the Earth rate
    (7.3e-5) plus the turns' peak yaw rate (8.7e-3 rad/s) times sin(1.5 deg) of pitch sway."""
    stream = TruthStream(load_scenario(SCENARIOS / "ship.yaml"))
    (chunk,) = stream.chunks(chunk_size=stream.last_epoch)
    euler = np.degrees(euler_from_quat_array(chunk.nav.quat_nb))
    assert np.max(np.abs(euler[:, 0])) == pytest.approx(4.0, rel=1e-3)
    assert np.max(np.abs(euler[:, 1])) == pytest.approx(1.5, rel=1e-3)
    first_minute = chunk.time_s <= 60.0
    assert np.max(np.abs(chunk.nav.height_m[first_minute])) == pytest.approx(0.6, rel=1e-3)
    roll_rate_amplitude = math.radians(4.0) * 2 * math.pi / 9.0
    assert np.max(np.abs(chunk.dtheta_v[:, 0])) * stream.imu_rate_hz == pytest.approx(roll_rate_amplitude, abs=3.1e-4)
