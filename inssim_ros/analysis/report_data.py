"""What the report shows, from an ``inssim_export`` folder (numpy only; bags are read by the ROS edge).

Everything is in the local ENU frame at the initial position (exact through ECEF), seconds from t = 0:
the truth of the IMU point, the IMU increments, the GNSS fixes and the true antenna at their epochs
(``r + C_b^n l`` exactly through ECEF, and ``v + C_b^n (w x l)`` with the mean rate of the interval ending
there: the SPEC's ``w_ie x l`` term, below 1e-4 m/s, is left out of the plotted velocity error). Velocities
are NED components turned into E, N, U (as the fixes' are). An export's aiding sensors are shown against the
truth beside them (their files' ``true_*`` columns; the heading against the baseline's angles from truth.csv's
attitude) and the fix states from gnss.csv's ``fix_state``.

An export's tables are read through the one reader of users' files (:mod:`inssim_ros.core.number_table`, one
layout per file kind, :mod:`inssim_ros.analysis.table_layouts`, shared with the filter and the evaluation): the exact
header, each line its width, every number finite (NaN only where a file means "no value": a no-fix row's
position and velocity, a heading without a fix), within its range, the rows in time order; a problem is one
:class:`ReportInputError` naming the file, the line and the column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from inssim_ros.analysis import table_layouts
from inssim_ros.analysis.errors import ReportInputError
from inssim_ros.analysis.static import runs, still_intervals
from inssim_ros.core.nav.attitude import dcm_from_euler_array, quat_from_dcm_array
from inssim_ros.core.nav.earth import geodetic_to_enu
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.number_table import TableError, TableLayout, read_table
from inssim_ros.core.scenario.fields import Fields, ScenarioError, check_bound, describe, number, read_yaml_file
from inssim_ros.core.scenario.limits import Bound
from inssim_ros.core.scenario.sensor_config import vector_of_three
from inssim_ros.core.sensors.gnss import antenna_position
from inssim_ros.core.sensors.gnss_heading import baseline_angles
from inssim_ros.outputs.csv_files import (
    gnss_table_width,
)
from inssim_ros.outputs.tables import parse_csv_with_polars, polars_interrupts

C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


TARGET_POINTS = 4_000  # samples (or min/max bins) per plotted series: over 3 per pixel of a 1200-pixel-wide plot
ALLAN_MIN_DURATION_S = 60.0


@dataclass(frozen=True)
class AidingSeries:
    """One aiding sensor's error against its truth (an export's ``true_*`` columns): every sample's statistics
    per column (mean, standard deviation, RMS) and every k-th sample for plotting."""

    name: str  # the file's stem: odometer, gnss_heading, barometer, magnetometer
    label: str  # what the error is, with its unit
    columns: tuple[str, ...]
    statistics: dict[str, list[float]]
    plot_time_s: np.ndarray  # (p,)
    plot_error: np.ndarray  # (p, c)
    reported_std: np.ndarray  # (c,) the file's 1-sigma column(s), first row

    @staticmethod
    def of(name: str, label: str, columns: tuple[str, ...], time_s: np.ndarray, error: np.ndarray,
           std: np.ndarray) -> AidingSeries:
        """Statistics over every finite row; at most TARGET_POINTS rows kept for plotting."""
        error = error.reshape(len(error), -1)
        finite = error[np.all(np.isfinite(error), axis=1)]
        statistics = {"mean": finite.mean(axis=0).tolist(), "std": finite.std(axis=0, ddof=1).tolist(),
                      "rms": np.sqrt(np.mean(finite**2, axis=0)).tolist()} if len(finite) > 1 else {}
        stride = _stride(len(error), TARGET_POINTS)
        return AidingSeries(name=name, label=label, columns=columns, statistics=statistics,
                            plot_time_s=time_s[::stride], plot_error=error[::stride],
                            reported_std=np.asarray(std, dtype=np.float64).reshape(-1)[:error.shape[1]])


@dataclass(frozen=True)
class ReportData:
    """One run as the report shows it, ENU about the initial position: series decimated for plotting, the GNSS
    fixes in full, the run's summary figures, and the measured IMU of the longest still stretch."""

    source: str
    run: dict
    imu_label: str
    plot_time_s: np.ndarray  # (p,) every k-th truth epoch
    plot_position_enu: np.ndarray  # (p, 3)
    plot_speed_mps: np.ndarray  # (p,)
    plot_euler_deg: np.ndarray  # (p, 3) roll, pitch, yaw (NED heading)
    imu_plot_time_s: np.ndarray  # (q,) per bin of k IMU samples its first time, twice (min, then max)
    imu_plot_rate_b: np.ndarray  # (q, 3) rad/s, FRD, the bins' minima and maxima in turn
    imu_plot_accel_b: np.ndarray  # (q, 3) m/s^2
    gnss_statistics: dict[str, list[float]]  # over every fix (:class:`Moments`)
    gnss_time_s: np.ndarray  # (k,) every k-th GNSS epoch (for plotting)
    gnss_enu: np.ndarray  # (k, 3) NaN without a fix
    gnss_velocity_enu: np.ndarray
    gnss_std_enu: np.ndarray  # (k, 3) position 1-sigma
    gnss_velocity_std_enu: np.ndarray
    gnss_status: np.ndarray
    antenna_enu: np.ndarray  # (k, 3) truth at the fixes
    antenna_velocity_enu: np.ndarray
    duration_s: float  # the last truth epoch's time (from t = 0)
    distance_m: float
    max_speed_mps: float
    max_accel_mps2: float
    max_rate_rad_s: float
    static: tuple[float, float] | None  # the longest stretch at rest, if >= ALLAN_MIN_DURATION_S
    static_increments: np.ndarray  # (m, 6) measured gyro and accel increments inside it
    imu_interval_s: float
    joins_s: tuple[float, ...] = ()
    aiding: tuple[AidingSeries, ...] = ()  # an export's aiding sensors against their truth
    fix_states: tuple[np.ndarray, np.ndarray] | None = None  # gnss.csv's times and GGA quality codes, if written
    notes: tuple[str, ...] = ()  # what the page should say about the input (shown under the title)

    @property
    def position_error_enu(self) -> np.ndarray:
        """Fix minus true antenna position (m)."""
        return self.gnss_enu - self.antenna_enu

    @property
    def velocity_error_enu(self) -> np.ndarray:
        """Fix minus true antenna velocity (m/s)."""
        return self.gnss_velocity_enu - self.antenna_velocity_enu


def _stride(total: int, target: int) -> int:
    return max(1, -(-total // target))


class _Envelope:
    """Per bin of ``stride`` consecutive samples, the first time and each column's minimum and maximum."""

    def __init__(self, stride: int) -> None:
        self.stride = stride
        self._times: list[np.ndarray] = []
        self._low: list[np.ndarray] = []
        self._high: list[np.ndarray] = []
        self._rest_t = np.zeros(0)
        self._rest = np.zeros((0, 0))

    def add(self, time_s: np.ndarray, values: np.ndarray) -> None:
        time_s = np.concatenate([self._rest_t, time_s])
        values = values if not len(self._rest) else np.concatenate([self._rest, values])
        bins = len(time_s) // self.stride
        used = bins * self.stride
        self._bins(time_s[:used], values[:used], bins)
        self._rest_t, self._rest = time_s[used:], values[used:]

    def _bins(self, time_s: np.ndarray, values: np.ndarray, bins: int) -> None:
        if bins:
            shaped = values.reshape(bins, len(values) // bins, values.shape[1])
            self._times.append(time_s[::len(values) // bins])
            self._low.append(shaped.min(axis=1))
            self._high.append(shaped.max(axis=1))

    def result(self, columns: int) -> tuple[np.ndarray, np.ndarray]:
        """Times and values, each bin as its minimum then its maximum (the samples themselves at stride 1)."""
        if len(self._rest_t):
            self._bins(self._rest_t, self._rest, 1)
            self._rest_t = np.zeros(0)
        if not self._times:
            return np.zeros(0), np.zeros((0, columns))
        times, low, high = (np.concatenate(parts) for parts in (self._times, self._low, self._high))
        if self.stride == 1:
            return times, low
        return np.repeat(times, 2), np.stack([low, high], axis=1).reshape(-1, columns)


class Moments:
    """Count, mean, sum of squared deviations and sum of squares of 3-vectors, merged block by block (Chan et
    al.'s pairwise update), for the mean, standard deviation (ddof 1) and RMS of the whole set."""

    def __init__(self) -> None:
        self.count = 0
        self.mean = np.zeros(3)
        self.deviations = np.zeros(3)
        self.squares = np.zeros(3)

    def add(self, values: np.ndarray) -> None:
        """Merge ``(n, 3)`` more values."""
        count = len(values)
        if not count:
            return
        mean = values.mean(axis=0)
        delta = mean - self.mean
        total = self.count + count
        self.deviations = self.deviations + ((values - mean) ** 2).sum(axis=0) + delta**2 * self.count * count / total
        self.mean = self.mean + delta * count / total
        self.squares = self.squares + (values**2).sum(axis=0)
        self.count = total

    def statistics(self, name: str) -> dict[str, list[float]]:
        """``{name}_mean``, ``{name}_std``, ``{name}_rms`` per axis (NaN where undefined)."""
        nan = [math.nan] * 3
        if not self.count:
            return {f"{name}_mean": nan, f"{name}_std": nan, f"{name}_rms": nan}
        return {f"{name}_mean": self.mean.tolist(),
                f"{name}_std": np.sqrt(self.deviations / (self.count - 1)).tolist() if self.count > 1 else nan,
                f"{name}_rms": np.sqrt(self.squares / self.count).tolist()}


class ReportBuilder:
    """Builds :class:`ReportData` from blocks of the run in time order, keeping only what the report shows:
    every k-th truth epoch and min/max bins of the IMU (k from the totals, about :data:`TARGET_POINTS` each),
    all GNSS fixes, running sums and maxima, and the still stretches (from the truth at every epoch, as
    :func:`~inssim_ros.analysis.static.still_stretches_from_truth` finds them)."""

    def __init__(self, *, source: str, run: dict, truth_count: int, imu_count: int, imu_label: str,
                 gnss_count: int = 0, target_points: int = TARGET_POINTS) -> None:
        self.source, self.run, self.imu_label = source, run, imu_label
        self._truth_stride = _stride(truth_count, target_points)
        self._gnss_stride = _stride(gnss_count, target_points)
        self._gnss_seen = 0
        self._position_errors, self._velocity_errors = Moments(), Moments()
        self._imu = _Envelope(_stride(imu_count, target_points))  # rate (3 columns), then specific force
        self._truth_seen = 0
        self._plot: list[tuple[np.ndarray, ...]] = []
        self._gnss: list[tuple[np.ndarray, ...]] = []
        self._last: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None  # t, position, velocity, euler
        self._open_since: float | None = None
        self.still: tuple[float, float] | None = None
        self.last_time_s = math.nan
        self.distance_m = 0.0
        self.max_speed_mps = self.max_accel_mps2 = self.max_rate_rad_s = 0.0

    def add_truth(self, time_s: np.ndarray, position_enu: np.ndarray, velocity_enu: np.ndarray,
                  euler_deg: np.ndarray) -> None:
        """The next truth epochs ``(n,)``, ``(n, 3)`` x 3."""
        if not len(time_s):
            return
        keep = (self._truth_seen + np.arange(len(time_s))) % self._truth_stride == 0
        self._plot.append((time_s[keep], position_enu[keep], np.linalg.norm(velocity_enu[keep], axis=1),
                           euler_deg[keep]))
        self._truth_seen += len(time_s)
        if self._last is not None:
            t0, p0, v0, e0 = self._last
            time_s = np.concatenate([[t0], time_s])
            position_enu, velocity_enu = np.vstack([p0, position_enu]), np.vstack([v0, velocity_enu])
            euler_deg = np.vstack([e0, euler_deg])
        self.distance_m += float(np.linalg.norm(np.diff(position_enu, axis=0), axis=1).sum())
        speed = np.linalg.norm(velocity_enu, axis=1)
        self.max_speed_mps = max(self.max_speed_mps, float(speed.max()))
        if len(time_s) > 1:
            accel = np.linalg.norm(np.diff(velocity_enu, axis=0), axis=1) / np.diff(time_s)
            self.max_accel_mps2 = max(self.max_accel_mps2, float(accel.max()))
        self._still(time_s, speed, np.radians(euler_deg))
        self._last = (float(time_s[-1]), position_enu[-1], velocity_enu[-1], euler_deg[-1])
        self.last_time_s = float(time_s[-1])

    def _still(self, time_s: np.ndarray, speed: np.ndarray, euler_rad: np.ndarray) -> None:
        """Continue the runs of still intervals (an interval still when both ends are below 1 mm/s with the same
        attitude) across blocks; keep the longest closed one."""
        flags = still_intervals(speed, euler_rad)
        if self._open_since is not None and (not len(flags) or not flags[0]):
            self._close(self._open_since, float(time_s[0]))
            self._open_since = None
        for first, last in runs(flags):
            start = self._open_since if first == 0 and self._open_since is not None else float(time_s[first])
            self._open_since = None
            if last == len(flags) - 1:
                self._open_since = start
            else:
                self._close(start, float(time_s[last + 1]))

    def _close(self, start: float, end: float) -> None:
        if self.still is None or end - start > self.still[1] - self.still[0]:
            self.still = (start, end)

    def add_imu(self, time_s: np.ndarray, rate_b: np.ndarray, accel_b: np.ndarray) -> None:
        """The next plotted IMU samples (rad/s, m/s^2, FRD) at the ends of their intervals."""
        if len(time_s):
            self._imu.add(time_s, np.hstack([rate_b, accel_b]))
            self.max_rate_rad_s = max(self.max_rate_rad_s, float(np.linalg.norm(rate_b, axis=1).max()))

    def add_gnss(self, time_s: np.ndarray, enu: np.ndarray, velocity_enu: np.ndarray, std_enu: np.ndarray,
                 velocity_std_enu: np.ndarray, status: np.ndarray, antenna_enu: np.ndarray,
                 antenna_velocity_enu: np.ndarray) -> None:
        """The next GNSS epochs and the true antenna at each: every one into the error statistics (fixes only),
        every k-th kept for plotting."""
        fixed = status != -1
        self._position_errors.add((enu - antenna_enu)[fixed])
        self._velocity_errors.add((velocity_enu - antenna_velocity_enu)[fixed])
        keep = (self._gnss_seen + np.arange(len(time_s))) % self._gnss_stride == 0
        self._gnss_seen += len(time_s)
        self._gnss.append(tuple(values[keep] for values in (time_s, enu, velocity_enu, std_enu, velocity_std_enu,
                                                            status, antenna_enu, antenna_velocity_enu)))

    def static_stretch(self, *, min_duration_s: float = ALLAN_MIN_DURATION_S) -> tuple[float, float] | None:
        """The longest still stretch so far (the open one included), if it lasts ``min_duration_s``."""
        best = self.still
        if self._open_since is not None and (best is None or self.last_time_s - self._open_since > best[1] - best[0]):
            best = (self._open_since, self.last_time_s)
        return best if best is not None and best[1] - best[0] >= min_duration_s else None

    def finish(self, *, static_increments: np.ndarray | None, imu_interval_s: float) -> ReportData:
        """The report's data; ``static_increments``: the measured increments inside :meth:`static_stretch`."""
        if self._last is None:
            raise ValueError("no truth epochs")
        plot = [np.concatenate(parts) for parts in zip(*self._plot, strict=True)]
        imu_time, imu = self._imu.result(6)
        rate, accel = imu[:, :3], imu[:, 3:]
        empty = (np.zeros(0), *(np.zeros((0, 3)),) * 4, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
        gnss = [np.concatenate(parts) for parts in zip(*self._gnss, strict=True)] if self._gnss else list(empty)
        return ReportData(
            source=self.source, run=self.run, imu_label=self.imu_label, plot_time_s=plot[0],
            plot_position_enu=plot[1], plot_speed_mps=plot[2], plot_euler_deg=plot[3], imu_plot_time_s=imu_time,
            imu_plot_rate_b=rate, imu_plot_accel_b=accel,
            gnss_statistics={**self._position_errors.statistics("position"),
                             **self._velocity_errors.statistics("velocity")},
            gnss_time_s=gnss[0], gnss_enu=gnss[1],
            gnss_velocity_enu=gnss[2], gnss_std_enu=gnss[3], gnss_velocity_std_enu=gnss[4], gnss_status=gnss[5],
            antenna_enu=gnss[6], antenna_velocity_enu=gnss[7], duration_s=self.last_time_s,
            distance_m=self.distance_m, max_speed_mps=self.max_speed_mps, max_accel_mps2=self.max_accel_mps2,
            max_rate_rad_s=self.max_rate_rad_s, static=self.static_stretch(),
            static_increments=np.zeros((0, 6)) if static_increments is None else static_increments,
            imu_interval_s=imu_interval_s, joins_s=segment_starts(self.run))


def _read_table(path: Path, layout: TableLayout) -> np.ndarray:
    """An export's table through the shared reader (:func:`~inssim_ros.core.number_table.read_table`; polars parses
    it when installed), its numbers ``(rows, columns)``; ReportInputError with the reader's message otherwise."""
    try:
        with polars_interrupts():
            return read_table(path, layout, fast_csv=parse_csv_with_polars).values
    except TableError as exc:
        raise ReportInputError(str(exc)) from None


def read_run_description(path: Path) -> dict:
    """A ``run.yaml`` (or a bag's copy of it): a mapping with a positive ``imu_rate_hz``; ReportInputError
    naming the file otherwise."""
    try:
        run = read_yaml_file(path, what="run description")
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    return checked_run(run, str(path))


# The run description's vectors the readers use, and their limits (what inssim_export wrote: within the scenario's).
RUN_VECTORS = {"gnss_lever_arm_b_m": Bound.LEVER_ARM, "imu_mounting_rad": Bound.ATTITUDE_ANGLE}


def checked_run(run: object, source: str) -> dict:
    """``run`` if it is a run description the report (and the filter's and the evaluation's readers) can use: a
    positive ``imu_rate_hz`` within the IMU rate limit, and each number they read of it, where present, of the form
    and within the limits the export wrote it (the lever arm, the mounting, the heading baseline, the segment
    starts, the gyro and accel noise terms); ReportInputError naming the file and the field otherwise."""
    rate = run.get("imu_rate_hz") if isinstance(run, dict) else None
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate < math.inf:
        raise ReportInputError(f"{source}: not an inssim run description (imu_rate_hz is {rate!r})")
    try:
        check_bound(source, "imu_rate_hz", float(rate), Bound.IMU_RATE)
        for key, bound in RUN_VECTORS.items():
            if run.get(key) is not None:
                vector_of_three(source, key, run[key], bound=bound)
        gnss = Fields(source, "gnss", run.get("gnss") or {})
        heading = gnss.data.get("heading")
        if heading is not None and Fields(source, gnss.sub("heading"), heading).data.get("baseline_v_m") is not None:
            vector_of_three(source, f"{gnss.sub('heading')}.baseline_v_m", heading["baseline_v_m"],
                            bound=Bound.ANTENNA_BASELINE)
        _check_starts(source, run.get("segment_starts_s"))
        for triad in ("gyro", "accel"):
            if run.get(triad):
                _check_terms(source, run, triad)
    except ScenarioError as exc:
        raise ReportInputError(str(exc)) from None
    return run


def _check_starts(source: str, starts: object) -> None:
    """``segment_starts_s``: a list of times (at most the duration limit), in order."""
    if starts is None:
        return
    if not isinstance(starts, list):
        raise ScenarioError(source, "segment_starts_s", f"expected a list of times, got {describe(starts)}")
    times = [number(source, f"segment_starts_s[{i}]", t, non_negative=True, bound=Bound.DURATION)
             for i, t in enumerate(starts)]
    for index in range(1, len(times)):
        if times[index] < times[index - 1]:
            raise ScenarioError(source, f"segment_starts_s[{index}]", f"{times[index]:g} s comes before the "
                                f"previous segment's start ({times[index - 1]:g} s)")


def _check_terms(source: str, run: dict, triad: str) -> None:
    """A triad's noise terms as the Allan panel reads them (:meth:`NoiseTerms.checked_from_run`)."""
    from inssim_ros.analysis.allan import NoiseTerms

    try:
        NoiseTerms.checked_from_run(run, triad)
    except ValueError as exc:
        raise ScenarioError(source, "", str(exc)) from None


def load_export(folder: Path) -> ReportData:
    """An ``inssim_export`` folder (csv format), read whole and then shown as a bag is."""
    for name in ("truth.csv", "imu_true.csv", "imu.csv", "run.yaml"):
        if not (folder / name).is_file():
            raise ReportInputError(f"{folder}: not an inssim_export folder ({name} is missing)")
    run = read_run_description(folder / "run.yaml")
    rate_hz = run["imu_rate_hz"]
    truth = _read_table(folder / "truth.csv", table_layouts.truth_csv(min_rows=2))
    imu_true, imu = (_read_table(folder / name, table_layouts.imu_csv(rate_hz)) for name in ("imu_true.csv", "imu.csv"))
    if not (len(imu_true) == len(imu) == len(truth) - 1):
        raise ReportInputError(f"{folder}: the tables do not match: {len(truth)} truth rows, {len(imu_true)} "
                               f"imu_true rows and {len(imu)} imu rows (expected one IMU row per truth row after "
                               "the first)")
    lat, lon, height = np.radians(truth[:, 1]), np.radians(truth[:, 2]), truth[:, 3]
    position = geodetic_to_enu(lat, lon, height, origin_lat_rad=lat[0], origin_lon_rad=lon[0],
                               origin_height_m=height[0])
    path = folder / "gnss.csv"
    gnss_table = (_read_table(path, table_layouts.gnss_csv(gnss_table_width(path))) if path.is_file()
                  else np.zeros((0, 14)))
    gnss = gnss_table[:, :14]
    builder = ReportBuilder(source=str(folder), run=run, truth_count=len(truth), imu_count=len(imu_true),
                            imu_label="true IMU", gnss_count=len(gnss))
    builder.add_truth(truth[:, 0], position, truth[:, 4:7] @ C_ENU_NED.T, truth[:, 7:10])
    rate_b = imu_true[:, 1:4] * rate_hz
    builder.add_imu(imu_true[:, 0], rate_b, imu_true[:, 4:7] * rate_hz)
    if len(gnss):
        rows = np.rint(gnss[:, 0] * rate_hz)
        if not np.all((rows >= 1) & (rows < len(truth))):
            raise ReportInputError(f"{folder / 'gnss.csv'}: t_s: fixes outside the truth's time (0 .. "
                                   f"{truth[-1, 0]:g} s)")
        builder.add_gnss(*_export_gnss(run, gnss, truth, rate_b, lat[0], lon[0], height[0]))
    static = builder.static_stretch()
    inside = np.zeros(len(imu), dtype=bool) if static is None else (imu[:, 0] > static[0]) & (imu[:, 0] <= static[1])
    data = builder.finish(static_increments=imu[inside, 1:7], imu_interval_s=1.0 / rate_hz)
    fix_states = None  # shown for a receiver with fix states (a one-state receiver's would be a flat line)
    if gnss_table.shape[1] == 15 and (run.get("gnss") or {}).get("fix_states"):
        fix_states = (gnss_table[:, 0], gnss_table[:, 14].astype(np.int64))
    return replace(data, aiding=tuple(_export_aiding(folder, run, truth)), fix_states=fix_states)


def _export_aiding(folder: Path, run: dict, truth: np.ndarray) -> list[AidingSeries]:
    """The aiding sensors' files of an export, each against its truth."""
    out = []
    if (folder / "odometer.csv").is_file():
        table = _read_table(folder / "odometer.csv", table_layouts.aiding_csv("odometer"))
        out.append(AidingSeries.of("odometer", "speed - truth (m/s)", ("speed",), table[:, 0],
                                   table[:, 1] - table[:, 3], table[:1, 2]))
    if (folder / "gnss_heading.csv").is_file():
        table = _read_table(folder / "gnss_heading.csv", table_layouts.aiding_csv("gnss_heading"))
        baseline = np.asarray(((run.get("gnss") or {}).get("heading") or {}).get("baseline_v_m", [1.0, 0, 0]))
        rows = np.rint(table[:, 0] * run["imu_rate_hz"]).astype(np.int64)
        outside = np.flatnonzero((rows < 0) | (rows >= len(truth)))
        if outside.size:
            raise ReportInputError(f"{folder / 'gnss_heading.csv'}: line {int(outside[0]) + 2}: t_s = "
                                   f"{float(table[outside[0], 0])!r}: outside the truth's time (0 .. "
                                   f"{truth[-1, 0]:g} s)")
        mat_nv = dcm_from_euler_array(np.radians(truth[rows, 7:10]))
        true_heading, true_pitch = baseline_angles(mat_nv, baseline)
        error = np.column_stack([np.degrees(np.angle(np.exp(1j * (np.radians(table[:, 1]) - true_heading)))),
                                 table[:, 2] - np.degrees(true_pitch)])
        out.append(AidingSeries.of("gnss_heading", "baseline angle - truth (deg)", ("heading", "pitch"),
                                   table[:, 0], error, table[:1, 3:5]))
    if (folder / "barometer.csv").is_file():
        table = _read_table(folder / "barometer.csv", table_layouts.aiding_csv("barometer"))
        out.append(AidingSeries.of("barometer", "pressure - truth (Pa)", ("pressure",), table[:, 0],
                                   table[:, 1] - table[:, 4], table[:1, 3]))
    if (folder / "magnetometer.csv").is_file():
        table = _read_table(folder / "magnetometer.csv", table_layouts.aiding_csv("magnetometer"))
        out.append(AidingSeries.of("magnetometer", "field - truth (uT, IMU axes)", ("x", "y", "z"), table[:, 0],
                                   (table[:, 1:4] - table[:, 7:10]) * 1e6, table[:1, 4:7] * 1e6))
    return out


def _export_gnss(run: dict, gnss: np.ndarray, truth: np.ndarray, rate_b: np.ndarray, lat0: float, lon0: float,
                 h0: float) -> tuple[np.ndarray, ...]:
    """The arguments of :meth:`ReportBuilder.add_gnss` from gnss.csv's rows and the truth tables."""
    rate_hz = float(run["imu_rate_hz"])
    rows = np.rint(gnss[:, 0] * rate_hz).astype(np.int64)  # truth row = epoch (row 0 is t = 0)
    gnss_enu = geodetic_to_enu(np.radians(gnss[:, 1]), np.radians(gnss[:, 2]), gnss[:, 3], origin_lat_rad=lat0,
                               origin_lon_rad=lon0, origin_height_m=h0)
    lever_b = np.array(run.get("gnss_lever_arm_b_m") or [0.0, 0.0, 0.0])
    mat_vb = dcm_from_euler_array(np.array(run.get("imu_mounting_rad") or [0.0, 0.0, 0.0])).T
    lever_v = mat_vb.T @ lever_b
    mat_nv = dcm_from_euler_array(np.radians(truth[rows, 7:10]))
    nav = NavSolution(lat_rad=np.radians(truth[rows, 1]), lon_rad=np.radians(truth[rows, 2]), height_m=truth[rows, 3],
                      velocity_n=truth[rows, 4:7], quat_nb=quat_from_dcm_array(mat_nv))
    # Exactly through ECEF, as the simulator does (core.gnss), then into the map ENU frame.
    antenna = geodetic_to_enu(*antenna_position(nav, mat_nv, lever_v), origin_lat_rad=lat0, origin_lon_rad=lon0,
                              origin_height_m=h0)
    rate_v = rate_b[np.clip(rows - 1, 0, len(rate_b) - 1)] @ mat_vb  # w^v = C_b^v w^b
    # v_ant = v + C_b^n (w x l), in the NED axes at the point, shown as ENU components (as gnss.csv's are).
    antenna_velocity = (nav.velocity_n + np.einsum("nij,nj->ni", mat_nv, np.cross(rate_v, lever_v))) @ C_ENU_NED.T
    return (gnss[:, 0], gnss_enu, gnss[:, 4:7] @ C_ENU_NED.T, gnss[:, 7:10][:, [1, 0, 2]],
            gnss[:, 10:13][:, [1, 0, 2]], gnss[:, 13], antenna, antenna_velocity)  # NaN rows (no fix) stay NaN


def segment_starts(run: dict) -> tuple[float, ...]:
    """Segment start times after t = 0, as the run description records them (none for a trajectory file)."""
    starts = run.get("segment_starts_s") or []
    return tuple(float(t) for t in starts[1:])
