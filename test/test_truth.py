"""Truth stream (SPEC section 4): analytic cases, an independent ODE integration, exactness, chunking."""

from __future__ import annotations

import math
import tracemalloc

import numpy as np
import pytest
from conftest import (
    EPS,
    INDEPENDENT_GRAVITY,
    SPEC_A,
    SPEC_F,
    SPEC_OMEGA_IE,
    rotation_zyx,
    run_whole,
    scenario,
    spec_gravity,
)
from scipy.integrate import quad, solve_ivp

from inssim_ros.core.nav import earth
from inssim_ros.core.nav.attitude import dcm_from_quat_array, euler_from_quat_array
from inssim_ros.core.truth.motion import DEFAULT_CHUNK_SIZE, TruthStream

RATE_HZ = 200.0
DT = 1.0 / RATE_HZ
SPEC_E2 = SPEC_F * (2.0 - SPEC_F)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angle wrapped to (-pi, pi]."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize(("lat_deg", "euler_deg"), [(30.5, (0, 0, 0)), (-62.0, (5.0, -3.0, 120.0)),
                                                    (0.0, (-20.0, 45.0, -170.0))])
def test_static_imu_reads_earth_rate_and_normal_gravity(lat_deg, euler_deg):
    """At rest, dtheta/dt = C_n^b w_ie^n and dv/dt = -C_n^b g^n, to 1e-12 relative, for every sample."""
    stream = TruthStream(scenario([[1, 60, 0, 0]], lat_deg=lat_deg, h_m=350.0, roll_deg=euler_deg[0],
                                  pitch_deg=euler_deg[1], yaw_deg=euler_deg[2]))
    chunk = run_whole(stream)
    lat = math.radians(lat_deg)
    mat_nb = rotation_zyx(*np.radians(euler_deg))
    w_ie_n = SPEC_OMEGA_IE * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    g_n = np.array([0.0, 0.0, spec_gravity(lat, 350.0)])
    np.testing.assert_allclose(chunk.dtheta_v / DT, np.tile(mat_nb.T @ w_ie_n, (len(chunk), 1)), rtol=0,
                               atol=1e-12 * SPEC_OMEGA_IE)
    np.testing.assert_allclose(chunk.dvel_v / DT, np.tile(-mat_nb.T @ g_n, (len(chunk), 1)), rtol=0,
                               atol=1e-12 * g_n[2])


@pytest.mark.parametrize("gravity", sorted(INDEPENDENT_GRAVITY))
@pytest.mark.parametrize(("lat_deg", "h_m"), [(0.0, -50.0), (45.0, 3000.0), (-78.5, 12000.0)])
def test_static_imu_reads_the_selected_gravity_model(gravity, lat_deg, h_m):
    """earth.gravity chooses what a static IMU reads: dv/dt = -C_n^b g^n with the model's own formula (written
    out in the test from its source) to 1e-12 relative, and the mechanized truth stays at rest in it."""
    stream = TruthStream(scenario([[1, 20, 0, 0]], lat_deg=lat_deg, h_m=h_m, pitch_deg=4.0, yaw_deg=30.0,
                                  earth={"gravity": gravity}))
    chunk = run_whole(stream)
    mat_nb = rotation_zyx(0.0, math.radians(4.0), math.radians(30.0))
    g_n = np.array([0.0, 0.0, INDEPENDENT_GRAVITY[gravity](math.radians(lat_deg), h_m)])
    np.testing.assert_allclose(chunk.dvel_v / DT, np.tile(-mat_nb.T @ g_n, (len(chunk), 1)), rtol=0,
                               atol=1e-12 * g_n[2])
    assert np.abs(chunk.nav.height_m - h_m).max() < 1e-6 and np.abs(chunk.nav.velocity_n).max() < 1e-7


def test_custom_gravity_is_the_series_with_the_users_coefficients():
    """gravity: custom with KF-GINS' numbers written as coefficients reads what kf_gins reads, bit for bit; a
    constant 9.8 m/s^2 (every other term 0) is read as 9.8 at every height."""
    coefficients = {"equator_mps2": 9.7803267715, "sin2": 0.0052790414, "sin4": 0.0000232718,
                    "height_per_s2": -0.0000030876910891, "height_sin2_per_s2": 0.0000000043977311,
                    "height2_per_m_s2": 0.0000000000007211}
    custom = run_whole(TruthStream(scenario([[1, 2, 0, 0]], h_m=800.0, earth={
        "gravity": "custom", "custom_gravity": coefficients})))
    named = run_whole(TruthStream(scenario([[1, 2, 0, 0]], h_m=800.0, earth={"gravity": "kf_gins"})))
    assert np.array_equal(custom.dvel_v, named.dvel_v)
    flat = run_whole(TruthStream(scenario([[1, 2, 0, 0]], h_m=800.0, earth={"gravity": "custom", "custom_gravity": {
        "equator_mps2": 9.8, "sin2": 0.0, "sin4": 0.0, "height_per_s2": 0.0}})))
    np.testing.assert_allclose(flat.dvel_v[:, 2] / DT, -9.8, rtol=1e-12)


def test_static_truth_does_not_move():
    """At rest for 10 min the truth moves only by the two-sample algorithm's own second-order term.

    (I - zeta x / 2)(dv + dtheta x dv / 2) leaves d = -0.25 g dt^3 W^2 cos(L) [sin L, 0, cos L] of
    velocity per step, so after N steps v = N d (turned by Coriolis by at most W T) and the position
    has moved by N^2 |d| dt / 2 (4e-8 m). Rounding adds nothing that accumulates: the attitude stays
    within 8 eps of its start. (Rounding that did accumulate, 1.7e-16 rad a step, moved it 1e-4 m.)
    """
    stream = TruthStream(scenario([[1, 600, 0, 0]], roll_deg=2.0, pitch_deg=-1.0, yaw_deg=75.0))
    chunk = run_whole(stream)
    n, duration, lat = len(chunk), 600.0, math.radians(30.5)
    gravity = spec_gravity(lat, 20.0)
    per_step = -0.25 * gravity * DT**3 * SPEC_OMEGA_IE**2 * math.cos(lat) * np.array([math.sin(lat), 0.0,
                                                                                    math.cos(lat)])
    expected_velocity = n * per_step
    coriolis_turn = SPEC_OMEGA_IE * duration * np.linalg.norm(expected_velocity)
    assert np.abs(chunk.nav.velocity_n[-1] - expected_velocity).max() <= coriolis_turn
    offset = earth.geodetic_to_enu(chunk.nav.lat_rad, chunk.nav.lon_rad, chunk.nav.height_m,
                                   origin_lat_rad=stream.initial.lat_rad, origin_lon_rad=stream.initial.lon_rad,
                                   origin_height_m=stream.initial.height_m)
    initial_conversion = 8 * EPS * SPEC_A  # lat/lon -> q_ne -> lat/lon at t = 0
    assert np.linalg.norm(offset, axis=1).max() <= 1.5 * n**2 * np.linalg.norm(per_step) * DT / 2 + initial_conversion
    np.testing.assert_allclose(dcm_from_quat_array(chunk.nav.quat_nb),
                               np.broadcast_to(rotation_zyx(*np.radians([2.0, -1.0, 75.0])), (n, 3, 3)),
                               rtol=0, atol=8 * EPS)


def kinematic_reference(speed_mps: float, yaw0_rad: float, yaw_rate_radps: float, lat0: float, lon0: float,
                        h0: float, duration_s: float):
    """Independent truth: integrate lat/lon of v^n = v [cos yaw, sin yaw, 0] with DOP853 (dense output)."""

    def rates(t, y):
        yaw = yaw0_rad + yaw_rate_radps * t
        s = math.sin(y[0])
        w = 1.0 - earth.ECCENTRICITY_SQ * s * s
        prime_vertical = SPEC_A / math.sqrt(w)
        meridian = SPEC_A * (1.0 - earth.ECCENTRICITY_SQ) / w**1.5
        return [speed_mps * math.cos(yaw) / (meridian + y[2]),
                speed_mps * math.sin(yaw) / ((prime_vertical + y[2]) * math.cos(y[0])), 0.0]

    return solve_ivp(rates, (0.0, duration_s), [lat0, lon0, h0], method="DOP853", rtol=1e-13, atol=1e-15,
                     dense_output=True)


@pytest.mark.parametrize("yaw_rate_dps", [0.0, 3.0, -3.0])
def test_straight_run_and_circle_match_an_independent_ode_integration(yaw_rate_dps):
    """10 min at 10 m/s, straight or circling at 3 deg/s: IMU -> mechanization stays within 1 mm and
    1e-6 deg of a DOP853 integration of the same motion at every second. Velocity within the
    algorithm's own bound: the velocity update drops w x (w x f) dt^3/6, turning the velocity faster
    than the heading by w (w dt)^2 / 6, i.e. v w^3 dt^2 T / 6 after T (plus 1e-7 m/s of slack)."""
    speed, yaw0, duration = 10.0, math.radians(30.0), 600.0
    lat0, lon0, h0 = math.radians(30.5), math.radians(114.3), 20.0
    stream = TruthStream(scenario([{"yaw_rate": {"duration_s": duration, "rate_dps": yaw_rate_dps}}],
                                  speed_mps=speed, yaw_deg=30.0))
    chunk = run_whole(stream)
    every_second = slice(int(RATE_HZ) - 1, None, int(RATE_HZ))
    t = chunk.time_s[every_second]
    omega = math.radians(yaw_rate_dps)
    reference = kinematic_reference(speed, yaw0, omega, lat0, lon0, h0, duration).sol(t)
    simulated_e = earth.geodetic_to_ecef(chunk.nav.lat_rad[every_second], chunk.nav.lon_rad[every_second],
                                         chunk.nav.height_m[every_second])
    position_error = np.linalg.norm(simulated_e - earth.geodetic_to_ecef(*reference), axis=1)
    assert position_error.max() <= 1e-3

    yaw = yaw0 + omega * t
    euler = euler_from_quat_array(chunk.nav.quat_nb[every_second])
    attitude_error_deg = np.degrees(np.abs(np.column_stack([euler[:, 0], euler[:, 1], wrap(euler[:, 2] - yaw)])))
    assert attitude_error_deg.max() <= 1e-6

    velocity_expected = speed * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)])
    velocity_bound = speed * abs(omega) ** 3 * DT**2 * duration / 6 + 1e-7
    assert np.abs(chunk.nav.velocity_n[every_second] - velocity_expected).max() <= velocity_bound


def test_circle_gives_centripetal_acceleration_and_its_yaw_rate():
    """Level circle at v, w: f^b = [0, v w, -g] and w_ib^b = [0, 0, w] up to the Earth terms, whose size
    is bounded by |2 w_ie + w_en| v and |w_ie| + v / R."""
    speed, omega = 15.0, math.radians(8.0)
    chunk = run_whole(TruthStream(scenario([{"yaw_rate": {"duration_s": 60, "rate_dps": 8.0}}], speed_mps=speed)))
    gravity = spec_gravity(math.radians(30.5), 20.0)
    earth_force_bound = (2 * SPEC_OMEGA_IE + speed / SPEC_A) * speed + 1e-9
    earth_rate_bound = SPEC_OMEGA_IE + speed / SPEC_A
    np.testing.assert_allclose(chunk.dvel_v / DT, np.tile([0.0, speed * omega, -gravity], (len(chunk), 1)), rtol=0,
                               atol=earth_force_bound)
    np.testing.assert_allclose(chunk.dtheta_v / DT, np.tile([0.0, 0.0, omega], (len(chunk), 1)), rtol=0,
                               atol=earth_rate_bound)


def test_the_truth_twist_is_the_body_velocity_and_the_rate_relative_to_the_navigation_frame():
    """Level circle at v, w (exact truth): twist_v gives C_n^v v^n = [v, 0, 0] and w_nv^v = [0, 0, w], the IMU's
    w_iv^v less the Earth and transport rates (7e-5 and 2e-6 rad/s here: a sign or frame slip would show at once)."""
    speed, omega = 15.0, math.radians(8.0)
    stream = TruthStream(scenario([{"yaw_rate": {"duration_s": 30, "rate_dps": 8.0}}], speed_mps=speed, yaw_deg=40.0,
                                  truth={"method": "exact"}))
    chunk = run_whole(stream)
    velocity_v, rate_nv_v = stream.twist_v(chunk.epoch, chunk.nav, chunk.dtheta_v)
    np.testing.assert_allclose(velocity_v, np.tile([speed, 0.0, 0.0], (len(chunk), 1)), rtol=0, atol=1e-10)
    np.testing.assert_allclose(rate_nv_v, np.tile([0.0, 0.0, omega], (len(chunk), 1)), rtol=0, atol=1e-15)
    sensed = stream.angular_rate_v(chunk.epoch, chunk.nav, chunk.dtheta_v)
    assert np.abs(sensed - rate_nv_v).max() > 1e-5  # the Earth's rate is in what the IMU senses, not in the twist


@pytest.mark.parametrize(("angle_deg", "ramp_fraction"), [(90.0, 0.25), (-45.0, 0.1), (180.0, 0.5), (720.0, 0.3)])
def test_type7_turn_turns_by_exactly_its_angle(angle_deg, ramp_fraction):
    """A type-7 turn changes the mechanized yaw by its angle and leaves roll and pitch alone.

    Budget: rounding (N x 16 eps) plus the algorithm's transport-rate term: the mean velocity
    (v_k-1 + v_k) / 2 of a velocity turning at w is short by (w dt)^2 / 8, so w_en = v / R is off by
    that fraction for the whole turn (yaw sees it through tan(lat)); a factor 2 covers the constant.
    """
    duration, speed, lat = 20.0, 12.0, math.radians(30.5)
    stream = TruthStream(scenario([{"turn": {"duration_s": duration, "angle_deg": angle_deg,
                                             "ramp_fraction": ramp_fraction}}], speed_mps=speed, yaw_deg=10.0))
    chunk = run_whole(stream)
    roll, pitch, yaw = euler_from_quat_array(chunk.nav.quat_nb[-1])
    peak_rate = abs(math.radians(angle_deg)) / (duration * (1.0 - ramp_fraction))  # thesis eq. 3-12
    transport_term = 2.0 * speed / SPEC_A * (peak_rate * DT) ** 2 / 8.0 * duration
    rounding = len(chunk) * 16 * EPS
    assert abs(wrap(yaw - math.radians(10.0 + angle_deg))) <= rounding + transport_term * math.tan(lat)
    assert abs(roll) <= rounding + transport_term
    assert abs(pitch) <= rounding + transport_term


def test_increments_are_interval_integrals_not_point_samples():
    """Spinning in place with a sinusoidal yaw rate at 10 Hz: dtheta_z = integral of the yaw rate minus
    W sin(L) dt, and dtheta_x, dtheta_y = W cos(L) integral of (cos, -sin)(yaw): to 1e-14 rad. A point
    sample times dt would be off by ~yaw_acc dt^2 / 2 = 8e-3 rad here."""
    rate_hz, amplitude, period = 10.0, math.radians(30.0), 2.0
    chunk = run_whole(TruthStream(scenario([[9, 20, period, 30.0]], rate_hz=rate_hz)))
    lat = math.radians(30.5)
    omega = 2 * math.pi / period

    def yaw(t: float) -> float:
        return amplitude / omega * (1.0 - math.cos(omega * t))

    t_end = chunk.time_s
    t_start = t_end - 1.0 / rate_hz
    yaw_change = np.array([yaw(b) - yaw(a) for a, b in zip(t_start, t_end, strict=True)])
    np.testing.assert_allclose(chunk.dtheta_v[:, 2], yaw_change - SPEC_OMEGA_IE * math.sin(lat) / rate_hz, rtol=0,
                               atol=1e-14)
    horizontal = SPEC_OMEGA_IE * math.cos(lat) * np.array(
        [[quad(lambda t: math.cos(yaw(t)), a, b, epsabs=1e-16)[0],
          quad(lambda t: -math.sin(yaw(t)), a, b, epsabs=1e-16)[0]] for a, b in zip(t_start, t_end, strict=True)])
    np.testing.assert_allclose(chunk.dtheta_v[:, :2], horizontal, rtol=0, atol=1e-14)
    point_sample_error = np.abs(amplitude * np.sin(omega * t_end) / rate_hz - yaw_change).max()
    assert point_sample_error > 1e-3


def test_chunk_size_does_not_change_a_bit():
    """Consuming the stream in chunks of 1, 7, 4096 or all at once gives identical arrays."""
    stream = TruthStream(scenario([[1, 2, 0, 0], [3, 3, 8, 0], [7, 3, 0, 60], [9, 2, 2, 5]]))
    whole = run_whole(stream)
    for chunk_size in (1, 7, 4096):
        parts = list(stream.chunks(chunk_size=chunk_size))
        assert max(len(p) for p in parts) <= chunk_size
        for name in ("dtheta_v", "dvel_v"):
            np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts]), getattr(whole, name))
        for name in ("lat_rad", "lon_rad", "height_m", "velocity_n", "quat_nb"):
            np.testing.assert_array_equal(np.concatenate([getattr(p.nav, name) for p in parts]),
                                          getattr(whole.nav, name))
        np.testing.assert_array_equal(np.concatenate([p.epoch for p in parts]), np.arange(1, stream.last_epoch + 1))


SMOOTH_JOINS = [
    [1, 5, 0, 0], [2, 6, 8, 0], [3, 6, 4, 0], [7, 8, 0, 75], [9, 6, 6, 20], [10, 3, 0, 5], [10, 3, 5, 0],
    [5, 4, 4, 0.5], [1, 2, 0, 0],
    {"pitch_change": {"duration_s": 4, "angle_deg": 5}}, {"roll_change": {"duration_s": 4, "angle_deg": 10}},
    {"combined": {"duration_s": 5, "parts": [{"pitch_to": {"angle_deg": 0}}, {"roll_to": {"angle_deg": 0}},
                                             {"speed_to": {"speed_mps": 3}}]}},
    [1, 2, 0, 0],
]


def join_steps(stream: TruthStream) -> list[tuple[float, float, float]]:
    """At every segment join: (largest sample-to-sample change of f and w there, same in the +-0.5 s around)."""
    chunk = run_whole(stream)
    signal = np.column_stack([chunk.dvel_v, chunk.dtheta_v]) / DT
    steps = np.linalg.norm(np.diff(signal[:, :3], axis=0), axis=1), np.linalg.norm(np.diff(signal[:, 3:], axis=0),
                                                                                   axis=1)
    result = []
    for t_join in stream.scenario.profile.segment_starts_s[1:]:
        k = round(t_join * RATE_HZ)  # diff index k-1 compares the samples just before/after t_join
        near = np.r_[k - 100:k - 2, k + 1:k + 100]
        result.append((t_join, *(max(s[k - 2:k + 1].max() / max(s[near].max(), 1e-300), 0.0) for s in steps)))
    return result


def test_builtin_profiles_keep_specific_force_and_angular_rate_continuous_across_joins():
    """Across every join of the built-in smooth profiles, the sample-to-sample change of f and w is no
    larger than the changes around it (mean-value theorem: |x_k - x_k-1| <= sup|x'| dt), and no jump is
    reported; a type-4 start after uniform motion, by contrast, shows a step far larger than the
    changes around it and is reported with its time and size."""
    smooth = TruthStream(scenario(SMOOTH_JOINS))
    assert smooth.scenario.profile.joins == ()
    for t_join, force_ratio, rate_ratio in join_steps(smooth):
        assert force_ratio <= 2.0, f"specific force steps at t = {t_join}"
        assert rate_ratio <= 2.0, f"angular rate steps at t = {t_join}"

    jumping = TruthStream(scenario([[1, 5, 0, 0], [2, 6, 8, 0], [1, 2, 0, 0], [4, 5, 0.5, 0]]))
    (report,) = jumping.scenario.profile.joins
    assert report.time_s == 13.0
    assert report.specific_force_jump_mps2 == pytest.approx(0.5, rel=1e-12)
    assert report.angular_rate_jump_radps == 0.0
    assert "motion[3] (type 4)" in report.where
    *_, (t_join, force_ratio, _) = join_steps(jumping)
    assert t_join == 13.0 and force_ratio > 1e3


def test_duration_not_a_whole_number_of_intervals_is_reported():
    """A 10.0025 s motion at 200 Hz has epochs up to 10.0 s and reports the 2.5 ms it does not sample."""
    stream = TruthStream(scenario([[1, 10.0025, 0, 0]]))
    assert stream.last_epoch == 2000
    assert stream.unsampled_tail_s == pytest.approx(0.0025, abs=1e-12)
    assert TruthStream(scenario([[1, 0.1, 0, 0], [1, 0.2, 0, 0]])).unsampled_tail_s == 0.0


def test_imu_rate_override_and_invalid_rates():
    """The rate can be overridden; zero, negative and sub-interval durations are refused."""
    base = scenario([[1, 1, 0, 0]])
    assert TruthStream(base, imu_rate_hz=1000).last_epoch == 1000
    for bad in (0.0, -5.0, math.inf):
        with pytest.raises(ValueError, match="IMU rate"):
            TruthStream(base, imu_rate_hz=bad)
    with pytest.raises(ValueError, match="shorter than one IMU interval"):
        TruthStream(base, imu_rate_hz=0.5)


def test_a_day_long_scenario_streams_in_bounded_memory():
    """A 24 h, 200 Hz scenario (17.28 M epochs, 2.6 GB as whole arrays) streams chunk by chunk: drawing
    chunks allocates about one chunk (4096 epochs x 21 doubles = 0.7 MB), not the day."""
    stream = TruthStream(scenario([{"repeat": {"count": 24, "motion": [[3, 600, 10, 0], [7, 2400, 0, 360],
                                                                       [3, 600, 0, 0]]}}]))
    assert stream.last_epoch == 24 * 3600 * 200
    one_chunk_bytes = DEFAULT_CHUNK_SIZE * 21 * 8
    tracemalloc.start()
    try:
        chunks = stream.chunks()
        for _ in range(5):
            next(chunks)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 4 * one_chunk_bytes


def exact(scenario_):
    """The same scenario with truth.method exact."""
    from dataclasses import replace

    from inssim_ros.core.scenario.scenario import TruthMethod

    return replace(scenario_, truth_method=TruthMethod.EXACT)


def test_exact_truth_follows_the_ships_designed_heave():
    """The shipped ship (100 Hz, 20 min, heave 0.6 m over 8 s, roll and pitch sway): the exact truth's height is
    the designed heave -0.6 sin(2 pi t / 8) to 1 mm (it is to 1e-9 m); the mechanized truth has walked away from
    it by the two-sample algorithm's residual under sway (0.18 m here, docs/design.md)."""
    from conftest import SCENARIOS

    from inssim_ros.core.scenario.scenario import load_scenario

    ship = load_scenario(SCENARIOS / "ship.yaml")
    assert ship.initial.height_m == 0.0
    exact_chunk = run_whole(TruthStream(exact(ship)))
    designed = -0.6 * np.sin(2 * math.pi / 8.0 * exact_chunk.time_s)
    assert np.abs(exact_chunk.nav.height_m - designed).max() <= 1e-9
    mechanized = run_whole(TruthStream(ship))
    assert np.abs(mechanized.nav.height_m - designed).max() > 0.1


def dop853_positions(stream: TruthStream, times: np.ndarray) -> np.ndarray:
    """lat, lon, h ``(n, 3)`` at ``times`` from DOP853 (scipy, rtol 1e-12) of dlat/dt = v_N / (M + h),
    dlon/dt = v_E / ((N + h) cos lat), dh/dt = -v_D, the radii written out here, the velocity the profile's,
    restarted at every profile piece (where the motion's derivatives may jump)."""
    def rates(t, y):
        v = stream.profile_velocity_n(np.array([t]))[0]
        w = 1.0 - SPEC_E2 * math.sin(y[0]) ** 2
        prime_vertical, meridian = SPEC_A / math.sqrt(w), SPEC_A * (1.0 - SPEC_E2) / w**1.5
        return [v[0] / (meridian + y[2]), v[1] / ((prime_vertical + y[2]) * math.cos(y[0])), -v[2]]

    boundaries = np.asarray(stream.scenario.profile.boundaries_s)
    y = [stream.initial.lat_rad, stream.initial.lon_rad, stream.initial.height_m]
    rows, start = [], 0.0
    for end in [*boundaries[(boundaries > 0.0) & (boundaries < times[-1])], times[-1]]:
        inside = times[(times > start) & (times <= end)]
        solution = solve_ivp(rates, (start, end), y, method="DOP853", dense_output=True, rtol=1e-12,
                             atol=[1e-14, 1e-14, 1e-8])
        rows.append(solution.sol(inside).T)
        y, start = solution.y[:, -1], end
    return np.concatenate(rows)


@pytest.mark.parametrize("name", ["aircraft", "circle", "cross", "figure8", "l_turn", "projectile", "s_curve",
                                  "ship", "static", "validation", "vehicle"])
def test_exact_truth_of_every_shipped_scenario_agrees_with_dop853(name):
    """Every shipped motion scenario: the exact truth's position is an independent DOP853 integration of the
    same profile's velocity to 1 mm (the worst is 5e-6 m, DOP853's own tolerance); its velocity and attitude are
    the profile's at every epoch."""
    from conftest import SCENARIOS

    from inssim_ros.core.scenario.scenario import load_scenario

    stream = TruthStream(exact(load_scenario(SCENARIOS / f"{name}.yaml")))
    chunk = run_whole(stream)
    reference = dop853_positions(stream, chunk.time_s)
    assert len(reference) == len(chunk)
    offset = earth.ned_offset(chunk.nav.lat_rad, chunk.nav.lon_rad, chunk.nav.height_m,
                              reference_lat_rad=reference[:, 0], reference_lon_rad=reference[:, 1],
                              reference_height_m=reference[:, 2])
    assert np.abs(offset).max() <= 1e-3
    assert np.array_equal(chunk.nav.velocity_n, stream.profile_velocity_n(chunk.time_s))


@pytest.mark.parametrize("rate_hz", [100.0, 400.0])
def test_mechanized_minus_exact_in_a_circle_is_the_dropped_sculling_term(rate_hz):
    """A 120 s circle at 20 deg/s and 10 m/s. With w and f^b constant in b, the two-sample velocity update
    computes dv + dtheta x dv / 2 (its sculling terms cancel) of the exact int C(tau) f dtau, and drops
    w x (w x f) dt^3 / 6: a lateral a_e = w^3 v dt^2 / 6 toward the centre (docs/design.md). Fixed in b, it
    turns with the vehicle, so mechanized minus exact velocity is (a_e / w) [cos(psi0 + w t) - cos psi0,
    sin(psi0 + w t) - sin psi0, 0]; it holds to the Coriolis force on that difference, at most
    2 W_ie (2 a_e / w) t, and 1e-3 of it for the higher-order terms (w dt / 4 = 1e-3 at 100 Hz)."""
    psi0, w, v, duration = math.radians(30.0), math.radians(20.0), 10.0, 120.0
    runs = {method: run_whole(TruthStream(scenario([[8, duration, 20, 0]], rate_hz=rate_hz, speed_mps=v,
                                                    yaw_deg=30.0, truth={"method": method})))
            for method in ("mechanized", "exact")}
    t = runs["exact"].time_s
    a_e = w**3 * v / rate_hz**2 / 6.0
    predicted = (a_e / w) * np.column_stack([np.cos(psi0 + w * t) - math.cos(psi0),
                                             np.sin(psi0 + w * t) - math.sin(psi0), np.zeros_like(t)])
    difference = runs["mechanized"].nav.velocity_n - runs["exact"].nav.velocity_n
    bound = 2 * SPEC_OMEGA_IE * (2 * a_e / w) * t + 1e-3 * (2 * a_e / w)
    assert np.all(np.linalg.norm(difference - predicted, axis=1) <= bound)
    assert np.abs(difference).max() > 0.5 * a_e / w  # the term is there to be seen


def test_exact_truth_does_not_depend_on_the_chunk_size():
    """The exact truth in chunks of 1, 777 and all epochs: the same bits (position sums carry their rounding)."""
    stream = TruthStream(exact(scenario([[2, 10, 5, 0], [7, 12, 0, 90], [5, 8, 1.5, 4]], speed_mps=3.0,
                                        sway={"roll": {"amplitude_deg": 2.0, "period_s": 3.0}})))
    whole = run_whole(stream)
    for size in (1, 777):
        parts = list(stream.chunks(chunk_size=size))
        assert np.array_equal(np.concatenate([p.nav.lat_rad for p in parts]), whole.nav.lat_rad)
        assert np.array_equal(np.concatenate([p.nav.height_m for p in parts]), whole.nav.height_m)
        assert np.array_equal(np.concatenate([p.dvel_v for p in parts]), whole.dvel_v)
