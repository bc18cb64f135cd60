"""The report's builder: block by block it keeps what a whole-array computation would show."""

from __future__ import annotations

import numpy as np

from inssim_ros.analysis.report_data import ReportBuilder
from inssim_ros.analysis.static import longest, still_stretches_from_truth

RUN = {"imu_rate_hz": 100.0}


def drive(count: int, seed: int) -> dict[str, np.ndarray]:
    """A made-up run: rests (exactly zero velocity, fixed attitude) between drives, noisy IMU."""
    rng = np.random.default_rng(seed)
    time_s = np.arange(count) / 100.0
    moving = (time_s % 200.0) > 90.0
    velocity = np.where(moving[:, None], rng.normal(3.0, 0.5, (count, 3)), 0.0)
    position = np.cumsum(velocity, axis=0) * 0.01
    euler = np.where(moving[:, None], rng.normal(0.0, 5.0, (count, 3)), 10.0)
    return {"time_s": time_s, "position": position, "velocity": velocity, "euler": euler,
            "rate": rng.standard_normal((count, 3)), "accel": rng.standard_normal((count, 3)) + 9.8}


def build(data: dict[str, np.ndarray], cuts: list[int], target: int):
    """The builder fed in blocks ending at ``cuts``."""
    builder = ReportBuilder(source="test", run=RUN, truth_count=len(data["time_s"]), imu_count=len(data["time_s"]),
                            imu_label="x", target_points=target)
    for a, b in zip([0, *cuts], [*cuts, len(data["time_s"])], strict=True):
        builder.add_truth(data["time_s"][a:b], data["position"][a:b], data["velocity"][a:b], data["euler"][a:b])
        builder.add_imu(data["time_s"][a:b], data["rate"][a:b], data["accel"][a:b])
    return builder.finish(static_increments=None, imu_interval_s=0.01)


def test_blocks_of_any_size_give_what_the_whole_run_gives():
    """Random block boundaries (runs of rest cut anywhere) change nothing: plotted series, sums, maxima, the
    longest still stretch."""
    data = drive(100_000, seed=1)
    whole = build(data, [], target=700)
    cuts = sorted(np.random.default_rng(2).choice(np.arange(1, 100_000), 60, replace=False).tolist())
    blocks = build(data, cuts, target=700)
    for name in ("plot_time_s", "plot_position_enu", "plot_speed_mps", "plot_euler_deg", "imu_plot_time_s",
                 "imu_plot_rate_b", "imu_plot_accel_b"):
        np.testing.assert_array_equal(getattr(blocks, name), getattr(whole, name), err_msg=name)
    assert blocks.static == whole.static
    assert abs(blocks.distance_m - whole.distance_m) < 1e-9 * whole.distance_m
    assert (blocks.max_speed_mps, blocks.max_accel_mps2) == (whole.max_speed_mps, whole.max_accel_mps2)


def test_summary_and_still_stretch_equal_the_whole_array_formulas():
    """Distance, maxima and the still stretch are the whole-array results (still_stretches_from_truth, longest)."""
    data = drive(60_000, seed=3)
    result = build(data, [12_345, 40_000], target=500)
    steps = np.linalg.norm(np.diff(data["position"], axis=0), axis=1)
    accel = np.linalg.norm(np.diff(data["velocity"], axis=0), axis=1) / np.diff(data["time_s"])
    assert abs(result.distance_m - steps.sum()) < 1e-9 * steps.sum()
    assert result.max_speed_mps == np.linalg.norm(data["velocity"], axis=1).max()
    assert result.max_accel_mps2 == accel.max()
    assert result.max_rate_rad_s == np.linalg.norm(data["rate"], axis=1).max()
    expected = longest(still_stretches_from_truth(data["time_s"], data["velocity"], np.radians(data["euler"])),
                       min_duration_s=60.0)
    assert result.static == expected and expected[1] - expected[0] > 80


def test_the_imu_envelope_holds_each_bins_extremes_and_its_size_is_bounded():
    """Bins of k samples (k from the total): each bin's minimum and maximum, about ``target`` bins; the plotted
    truth is every k-th epoch."""
    data = drive(100_000, seed=4)
    result = build(data, [333, 50_001], target=1_000)
    k = 100
    rate = data["rate"].reshape(-1, k, 3)
    np.testing.assert_array_equal(result.imu_plot_rate_b[0::2], rate.min(axis=1))
    np.testing.assert_array_equal(result.imu_plot_rate_b[1::2], rate.max(axis=1))
    np.testing.assert_array_equal(result.imu_plot_time_s[0::2], data["time_s"][::k])
    np.testing.assert_array_equal(result.plot_time_s, data["time_s"][::k])
    assert len(result.plot_time_s) == 1_000 and len(result.imu_plot_time_s) == 2_000


def test_gnss_statistics_use_every_fix_while_the_plot_keeps_every_kth():
    """Fixes fed in uneven blocks: mean, std (ddof 1) and RMS of fix minus truth over all fixes with a fix (an
    outage's left out) equal numpy's over the whole set to 1e-12; the plotted fixes are every k-th."""
    rng = np.random.default_rng(5)
    count = 50_000
    time_s = np.arange(count) * 0.1
    truth = rng.normal(0.0, 100.0, (count, 3))
    fixes = truth + rng.normal([0.1, -0.2, 0.3], [0.3, 0.3, 0.6], (count, 3))
    status = np.where((time_s > 100.0) & (time_s < 130.0), -1.0, 0.0)
    builder = ReportBuilder(source="test", run=RUN, truth_count=1, imu_count=1, imu_label="x", gnss_count=count,
                            target_points=1_000)
    builder.add_truth(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    for a, b in zip([0, 7, 9_999, 31_000], [7, 9_999, 31_000, count], strict=True):
        sigma = np.ones((b - a, 3))
        builder.add_gnss(time_s[a:b], fixes[a:b], fixes[a:b] * 0.01, sigma, sigma, status[a:b], truth[a:b],
                         truth[a:b] * 0.01)
    result = builder.finish(static_increments=None, imu_interval_s=0.01)
    errors = (fixes - truth)[status != -1]
    expected = {"position_mean": errors.mean(axis=0), "position_std": errors.std(axis=0, ddof=1),
                "position_rms": np.sqrt((errors**2).mean(axis=0)), "velocity_mean": 0.01 * errors.mean(axis=0)}
    for name, values in expected.items():
        np.testing.assert_allclose(result.gnss_statistics[name], values, rtol=1e-12, err_msg=name)
    np.testing.assert_array_equal(result.gnss_time_s, time_s[::50])
