"""The estimate of a filter under test against the simulator's truth (numpy only; bags are read by the ROS edge).

Conventions (docs/evaluation.md says the same for users):

- Times are seconds from the run's t = 0. The truth is taken at each estimate's stamp: the truth's own row
  when the stamp is on its grid (within :data:`GRID_TOLERANCE_S`), else the truth's own interpolation
  (SPEC section 5: cubic splines of the ECEF position and of the NED velocity, attitude on the rotation
  group). Estimates outside the truth's span are counted and left out, never extrapolated.
- The truth point is the IMU point, or a point at a lever arm ``l^v`` from it in the vehicle frame (the
  GNSS antenna), ``r + C_v^n l^v`` exactly through ECEF and ``v + C_v^n (w_nv^v x l^v)``, with ``w_nv^v``
  the attitude spline's knot rates (second-order accurate).
- Errors are estimate minus truth: position in the NED axes at the truth point (exact through ECEF),
  velocity as NED components, attitude as differences of ZYX Euler angles wrapped into [-180, 180) deg.
- GNSS outages are the gaps between the truth's fixes longer than :data:`OUTAGE_GAP_PERIODS` GNSS periods
  (a receiver's own "no fix" epochs and silent outages alike), and a leading or trailing stretch as long.
- "Horizontal" is ``sqrt(dN^2 + dE^2)``, "vertical" ``dD`` (thesis tables 4-11..4-13); RMS over epochs.
- The normalized error of an axis is error / estimated 1-sigma; its RMS is 1 for a consistent filter.
- With fix states (an export's gnss.csv ``fix_state``), ``by_fix_state`` groups the epochs outside outages by
  the state of the latest fix at or before them (what the filter last fused).
- An estimate whose median horizontal distance from the truth exceeds :data:`FAR_FROM_TRUTH_M` is not an estimate
  of this run (``inssim_evaluate`` refuses it unless ``--force``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from inssim_ros.core.nav.attitude import (
    dcm_from_euler_array,
    euler_from_quat_array,
    quat_from_euler_array,
    wrap_angle_rad,
)
from inssim_ros.core.nav.earth import ecef_to_geodetic, geodetic_to_ecef, ned_offset
from inssim_ros.core.nav.interpolation import AttitudeSpline, CubicSpline
from inssim_ros.core.nav.mechanization import NavSolution
from inssim_ros.core.sensors.fix_states import FIX_STATE_CODES
from inssim_ros.core.sensors.gnss import antenna_position

GRID_TOLERANCE_S = 1e-6  # a stamp this close to a truth epoch is that epoch (bag stamps are whole ns)
OUTAGE_GAP_PERIODS = 1.5
AXES_NED = ("n", "e", "d")
EULER_AXES = ("roll", "pitch", "yaw")
ERRORS_COLUMNS = ("t_s", "err_n_m", "err_e_m", "err_d_m", "err_vn_mps", "err_ve_mps", "err_vd_mps", "err_roll_deg",
                  "err_pitch_deg", "err_yaw_deg", "std_n_m", "std_e_m", "std_d_m", "std_vn_mps", "std_ve_mps",
                  "std_vd_mps", "std_roll_deg", "std_pitch_deg", "std_yaw_deg", "in_outage")
HORIZONTAL_PERCENTILES = (50.0, 68.0, 95.0, 99.0)
# An estimate this far from the truth (median horizontal distance over the evaluated epochs) is not this run's:
# another run's (another start), or dated or placed wrongly. A GNSS/INS filter stays within metres with its fixes
# and drifts tens to hundreds of metres in the outages of a run; only a free-inertial MEMS estimate over many
# minutes drifts kilometres, and more than half of its epochs 10 km off is no evaluation of a filter.
FAR_FROM_TRUTH_M = 10_000.0


def _nan3(n: int) -> np.ndarray:
    return np.full((n, 3), np.nan)


@dataclass(frozen=True)
class Track:
    """A navigation solution with its 1-sigma, one row per epoch; NaN where the source does not give a value.

    Arrays are ``(n,)`` or ``(n, 3)``: geodetic position (rad, m), NED velocity (m/s), ZYX Euler angles of the
    vehicle (rad), and the 1-sigma of each (NED m, NED m/s, rad).
    """

    time_s: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    height_m: np.ndarray
    velocity_n: np.ndarray
    euler_rad: np.ndarray
    position_std_n_m: np.ndarray
    velocity_std_n_mps: np.ndarray
    euler_std_rad: np.ndarray

    @staticmethod
    def of(time_s: np.ndarray, lat_rad: np.ndarray, lon_rad: np.ndarray, height_m: np.ndarray, *,
           velocity_n: np.ndarray | None = None, euler_rad: np.ndarray | None = None,
           position_std_n_m: np.ndarray | None = None, velocity_std_n_mps: np.ndarray | None = None,
           euler_std_rad: np.ndarray | None = None) -> Track:
        """A track from what a source gives (the rest NaN)."""
        n = len(time_s)

        def given(values: np.ndarray | None) -> np.ndarray:
            return _nan3(n) if values is None else np.asarray(values, dtype=np.float64).reshape(n, 3)

        return Track(time_s=np.asarray(time_s, dtype=np.float64), lat_rad=np.asarray(lat_rad, dtype=np.float64),
                     lon_rad=np.asarray(lon_rad, dtype=np.float64), height_m=np.asarray(height_m, dtype=np.float64),
                     velocity_n=given(velocity_n), euler_rad=given(euler_rad),
                     position_std_n_m=given(position_std_n_m), velocity_std_n_mps=given(velocity_std_n_mps),
                     euler_std_rad=given(euler_std_rad))

    def __len__(self) -> int:
        return self.time_s.shape[0]

    def rows(self, index: np.ndarray) -> Track:
        """The epochs at ``index``."""
        return Track(*(getattr(self, name)[index] for name in self.__dataclass_fields__))


@dataclass
class Truth:
    """The simulator's truth of one run: the IMU point at every IMU epoch, and when the GNSS had a fix.

    ``lever_arm_v_m`` is the antenna's lever arm in the vehicle frame (zero without a receiver);
    ``fix_time_s`` the epochs with a fix; ``map_origin`` the geodetic origin (rad, rad, m) of the ENU ``map``
    frame of the ROS messages; ``start_time_unix_ns``, ``gps_week`` and ``gps_start_sow`` date t = 0.
    """

    source: str
    time_s: np.ndarray
    nav: NavSolution
    lever_arm_v_m: np.ndarray
    fix_time_s: np.ndarray
    gnss_rate_hz: float | None
    map_origin: tuple[float, float, float]
    start_time_unix_ns: int
    gps_week: int
    gps_start_sow: float
    run: dict = field(default_factory=dict)
    fix_state: np.ndarray | None = None  # (len(fix_time_s),) GGA quality of each fix, when the input records it

    @cached_property
    def _splines(self) -> tuple[CubicSpline, CubicSpline, AttitudeSpline]:
        quat = self.nav.quat_nb.copy()
        # Signs continuous (q and -q are the same attitude) before interpolating on the rotation group.
        flips = np.cumsum(np.concatenate([[0], (np.sum(quat[1:] * quat[:-1], axis=1) < 0.0).astype(np.int64)])) % 2
        quat[flips == 1] *= -1.0
        position_e = geodetic_to_ecef(self.nav.lat_rad, self.nav.lon_rad, self.nav.height_m)
        return (CubicSpline(self.time_s, position_e), CubicSpline(self.time_s, self.nav.velocity_n),
                AttitudeSpline(self.time_s, quat))

    @property
    def span_s(self) -> tuple[float, float]:
        """First and last truth epoch."""
        return float(self.time_s[0]), float(self.time_s[-1])

    def outages(self) -> np.ndarray:
        """GNSS outage intervals ``(m, 2)`` (s) as the module docstring defines them; none without a receiver."""
        if self.gnss_rate_hz is None:
            return np.zeros((0, 2))
        gap = OUTAGE_GAP_PERIODS / self.gnss_rate_hz
        start, end = self.span_s
        edges = np.concatenate([[start], self.fix_time_s, [end]])
        if len(self.fix_time_s) == 0:
            return np.array([[start, end]])
        intervals = np.column_stack([edges[:-1], edges[1:]])
        return intervals[np.diff(edges) > gap]

    def at(self, time_s: np.ndarray, *, lever_arm_v_m: np.ndarray | None = None) -> Track:
        """The truth at ``time_s`` (inside :attr:`span_s`) of the point at ``lever_arm_v_m`` (default: the IMU)."""
        time_s = np.asarray(time_s, dtype=np.float64)
        index = np.clip(np.searchsorted(self.time_s, time_s), 1, len(self.time_s) - 1)
        nearest = np.where(np.abs(self.time_s[index - 1] - time_s) <= np.abs(self.time_s[index] - time_s),
                           index - 1, index)
        on_grid = np.abs(self.time_s[nearest] - time_s) <= GRID_TOLERANCE_S
        lat, lon = self.nav.lat_rad[nearest].copy(), self.nav.lon_rad[nearest].copy()
        height, velocity = self.nav.height_m[nearest].copy(), self.nav.velocity_n[nearest].copy()
        quat = self.nav.quat_nb[nearest].copy()
        off = ~on_grid
        if np.any(off):
            position_spline, velocity_spline, attitude_spline = self._splines
            lat[off], lon[off], height[off] = ecef_to_geodetic(position_spline(time_s[off]))
            velocity[off] = velocity_spline(time_s[off])
            quat[off] = attitude_spline(time_s[off])
        nav = NavSolution(lat_rad=lat, lon_rad=lon, height_m=height, velocity_n=velocity, quat_nb=quat)
        if lever_arm_v_m is not None and np.any(lever_arm_v_m != 0.0):
            mat_nv = dcm_from_euler_array(euler_from_quat_array(quat))
            lat, lon, height = antenna_position(nav, mat_nv, np.asarray(lever_arm_v_m, dtype=np.float64))
            rate_v = self._body_rates(time_s)
            velocity = velocity + np.einsum("nij,nj->ni", mat_nv, np.cross(rate_v, lever_arm_v_m))
        return Track.of(time_s, lat, lon, height, velocity_n=velocity, euler_rad=euler_from_quat_array(quat))

    def _body_rates(self, time_s: np.ndarray) -> np.ndarray:
        """``w_nv^v`` (rad/s) at ``time_s``: the attitude spline's knot rates, linear in between."""
        rates = self._splines[2].rates
        return np.column_stack([np.interp(time_s, self.time_s, rates[:, axis]) for axis in range(3)])


@dataclass(frozen=True)
class Evaluation:
    """Estimate minus truth at every estimate epoch inside the truth's span.

    ``position_error_n_m`` ``(n, 3)`` NED, ``velocity_error_n_mps`` ``(n, 3)``, ``euler_error_rad`` ``(n, 3)``;
    ``estimate`` the evaluated epochs (with their sigmas); ``in_outage`` ``(n,)`` bool; ``outages`` ``(m, 2)``.
    """

    estimate: Track
    position_error_n_m: np.ndarray
    velocity_error_n_mps: np.ndarray
    euler_error_rad: np.ndarray
    in_outage: np.ndarray
    outages: np.ndarray
    outside_span: int
    point: str
    fix_state: np.ndarray | None = None  # (n,) GGA quality of the latest fix at or before each epoch (-1: none yet)

    @property
    def time_s(self) -> np.ndarray:
        """Epochs (s from t = 0)."""
        return self.estimate.time_s

    @property
    def horizontal_error_m(self) -> np.ndarray:
        """``sqrt(dN^2 + dE^2)`` per epoch."""
        return np.hypot(self.position_error_n_m[:, 0], self.position_error_n_m[:, 1])

    def table(self) -> np.ndarray:
        """Rows in :data:`ERRORS_COLUMNS` order (angles in degrees)."""
        e = self.estimate
        return np.column_stack([e.time_s, self.position_error_n_m, self.velocity_error_n_mps,
                                np.degrees(self.euler_error_rad), e.position_std_n_m, e.velocity_std_n_mps,
                                np.degrees(e.euler_std_rad), self.in_outage.astype(np.float64)])


def evaluate(truth: Truth, estimate: Track, *, lever_arm_v_m: np.ndarray | None = None,
             point: str = "imu") -> Evaluation:
    """Errors of ``estimate`` against ``truth`` of the point at ``lever_arm_v_m`` (default: the IMU point)."""
    if len(estimate) == 0:
        raise ValueError("the estimate has no epochs")
    start, end = truth.span_s
    inside = (estimate.time_s >= start - GRID_TOLERANCE_S) & (estimate.time_s <= end + GRID_TOLERANCE_S)
    if not np.any(inside):
        raise ValueError(f"no estimate epoch lies inside the truth's time ({start:g} .. {end:g} s; the estimate "
                         f"spans {estimate.time_s[0]:g} .. {estimate.time_s[-1]:g} s)")
    kept = estimate.rows(np.flatnonzero(inside))
    reference = truth.at(np.clip(kept.time_s, start, end), lever_arm_v_m=lever_arm_v_m)
    position_error = ned_offset(kept.lat_rad, kept.lon_rad, kept.height_m, reference_lat_rad=reference.lat_rad,
                                reference_lon_rad=reference.lon_rad, reference_height_m=reference.height_m)
    outages = truth.outages()
    in_outage = np.zeros(len(kept), dtype=bool)
    for outage_start, outage_end in outages:
        in_outage |= (kept.time_s > outage_start) & (kept.time_s < outage_end)
    return Evaluation(estimate=kept, position_error_n_m=position_error,
                      velocity_error_n_mps=kept.velocity_n - reference.velocity_n,
                      euler_error_rad=wrap_angle_rad(kept.euler_rad - reference.euler_rad), in_outage=in_outage,
                      outages=outages, outside_span=int(np.count_nonzero(~inside)), point=point,
                      fix_state=_latest_fix_state(truth, kept.time_s))


def median_distance_m(evaluation: Evaluation) -> float:
    """The median horizontal distance between estimate and truth over the evaluated epochs (m)."""
    return float(np.median(evaluation.horizontal_error_m))


def _latest_fix_state(truth: Truth, time_s: np.ndarray) -> np.ndarray | None:
    """The fix state of the latest fix at or before each time (-1 before the first); None without fix states."""
    if truth.fix_state is None:
        return None
    if not truth.fix_state.size:  # no fix in the whole run (an outage over all of it)
        return np.full(time_s.shape, -1, dtype=np.int64)
    latest = np.searchsorted(truth.fix_time_s, time_s + GRID_TOLERANCE_S, side="right") - 1
    return np.where(latest >= 0, truth.fix_state[np.maximum(latest, 0)], -1)


def _rms(values: np.ndarray) -> float | None:
    """RMS over the values that are not NaN (None if there are none), scaled by the largest so that no square
    overflows; inf if one is infinite (a normalized error whose sigma underflows it)."""
    known = values[~np.isnan(values)]
    if not known.size:
        return None
    largest = float(np.max(np.abs(known)))
    if largest == 0.0 or not math.isfinite(largest):
        return largest
    return largest * float(np.sqrt(np.mean((known / largest) ** 2)))


def group_statistics(evaluation: Evaluation, mask: np.ndarray) -> dict:
    """RMS figures over the epochs in ``mask`` (the thesis' table and more); values None where undefined."""
    position, velocity = evaluation.position_error_n_m[mask], evaluation.velocity_error_n_mps[mask]
    euler_deg = np.degrees(evaluation.euler_error_rad[mask])
    horizontal = np.hypot(position[:, 0], position[:, 1])
    out: dict = {"epochs": int(np.count_nonzero(mask)), "horizontal_rms_m": _rms(horizontal),
                 "vertical_rms_m": _rms(position[:, 2])}
    for i, axis in enumerate(EULER_AXES):
        out[f"{axis}_rms_deg"] = _rms(euler_deg[:, i])
    for i, axis in enumerate(AXES_NED):
        out[f"position_{axis}_rms_m"] = _rms(position[:, i])
    for i, axis in enumerate(AXES_NED):
        out[f"velocity_{axis}_rms_mps"] = _rms(velocity[:, i])
    out["horizontal_max_m"] = float(horizontal.max()) if horizontal.size else None
    return out


def normalized_error_rms(evaluation: Evaluation) -> dict[str, float | None]:
    """RMS of error / 1-sigma per axis, over the epochs with a positive finite sigma (None where none has)."""
    e = evaluation.estimate
    pairs = [*((f"position_{a}", evaluation.position_error_n_m[:, i], e.position_std_n_m[:, i])
               for i, a in enumerate(AXES_NED)),
             *((f"velocity_{a}", evaluation.velocity_error_n_mps[:, i], e.velocity_std_n_mps[:, i])
               for i, a in enumerate(AXES_NED)),
             *((a, evaluation.euler_error_rad[:, i], e.euler_std_rad[:, i]) for i, a in enumerate(EULER_AXES))]
    out = {}
    for name, error, sigma in pairs:
        usable = np.isfinite(error) & np.isfinite(sigma) & (sigma > 0.0)
        with np.errstate(over="ignore"):  # a sigma that underflows the ratio: inf, and the RMS inf (JSON: none)
            ratio = error[usable] / sigma[usable]
        out[name] = _rms(ratio) if np.any(usable) else None
    return out


def outage_drifts(evaluation: Evaluation) -> list[dict]:
    """Per outage with estimate epochs inside: its interval and the horizontal/vertical error's max and end."""
    rows = []
    for start, end in evaluation.outages:
        inside = (evaluation.time_s > start) & (evaluation.time_s < end)
        if not np.any(inside):
            continue
        horizontal = evaluation.horizontal_error_m[inside]
        vertical = np.abs(evaluation.position_error_n_m[inside, 2])
        rows.append({"start_s": float(start), "end_s": float(end), "duration_s": float(end - start),
                     "epochs": int(np.count_nonzero(inside)), "horizontal_max_m": float(horizontal.max()),
                     "horizontal_end_m": float(horizontal[-1]), "vertical_max_m": float(vertical.max()),
                     "vertical_end_m": float(vertical[-1])})
    return rows


def metrics(evaluation: Evaluation) -> dict:
    """Everything ``metrics.json`` holds (see the module docstring for the definitions)."""
    with_gnss = ~evaluation.in_outage
    horizontal = evaluation.horizontal_error_m
    finite = horizontal[np.isfinite(horizontal)]
    return {
        "point": evaluation.point,
        "epochs": len(evaluation.estimate),
        "epochs_outside_truth": evaluation.outside_span,
        "span_s": [float(evaluation.time_s[0]), float(evaluation.time_s[-1])],
        "all": group_statistics(evaluation, np.ones(len(evaluation.estimate), dtype=bool)),
        "with_gnss": group_statistics(evaluation, with_gnss),
        "in_outages": group_statistics(evaluation, evaluation.in_outage),
        "horizontal_percentiles_m": {f"p{q:g}": (float(np.percentile(finite, q)) if finite.size else None)
                                     for q in HORIZONTAL_PERCENTILES},
        "normalized_error_rms": normalized_error_rms(evaluation),
        "outages": outage_drifts(evaluation),
        "by_fix_state": fix_state_statistics(evaluation),
    }


def fix_state_statistics(evaluation: Evaluation) -> dict[str, dict]:
    """:func:`group_statistics` per fix state (module docstring), by the state's name; empty without fix states."""
    state = evaluation.fix_state
    if state is None:
        return {}
    return {name.value: group_statistics(evaluation, (state == codes.gga_quality) & ~evaluation.in_outage)
            for name, codes in FIX_STATE_CODES.items() if np.any(state == codes.gga_quality)}


def json_safe(value: object) -> object:
    """``value`` with every non-finite float as None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def truth_from_rows(source: str, table: np.ndarray, *, run: dict, lever_arm_v_m: np.ndarray, fix_time_s: np.ndarray,
                    gnss_rate_hz: float | None, map_origin: tuple[float, float, float], start_time_unix_ns: int,
                    gps_week: int, gps_start_sow: float, fix_state: np.ndarray | None = None) -> Truth:
    """A :class:`Truth` from rows in truth.csv's column order (t_s, lat_deg, lon_deg, h_m, v NED, Euler deg)."""
    nav = NavSolution(lat_rad=np.radians(table[:, 1]), lon_rad=np.radians(table[:, 2]), height_m=table[:, 3].copy(),
                      velocity_n=np.ascontiguousarray(table[:, 4:7]),
                      quat_nb=quat_from_euler_array(np.radians(table[:, 7:10])))
    return Truth(source=source, time_s=np.ascontiguousarray(table[:, 0]), nav=nav, lever_arm_v_m=lever_arm_v_m,
                 fix_time_s=fix_time_s, gnss_rate_hz=gnss_rate_hz, map_origin=map_origin,
                 start_time_unix_ns=start_time_unix_ns, gps_week=gps_week, gps_start_sow=gps_start_sow, run=run,
                 fix_state=fix_state)
