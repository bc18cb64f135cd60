"""Shared helpers: scenario builders, the installed console scripts, constants typed from the SPEC."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from inssim_ros.core.scenario.scenario import Scenario, parse_scenario
from inssim_ros.core.truth.motion import TruthChunk, TruthStream

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = REPO / "config" / "scenarios"
EPS = np.finfo(float).eps

# SPEC section 2, typed here independently of inssim_ros.core.nav.earth.
SPEC_OMEGA_IE = 7.2921151467e-5
SPEC_A = 6378137.0
SPEC_F = 1.0 / 298.257223563

MINIMAL_SCENARIO = """\
initial: {lat_deg: 30.5, lon_deg: 114.3, h_m: 20.0, speed_mps: 0.0,
          roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0}
imu: {rate_hz: 200}
motion:
  - [1, 60, 0, 0]
  - [3, 10, 10, 0]
  - [7, 20, 0, 90]
"""


def spec_transport_rate(lat: np.ndarray, height: np.ndarray, velocity_n: np.ndarray) -> np.ndarray:
    """``w_en^n`` ``(n, 3)`` as written in SPEC section 2 (WGS84 radii of curvature)."""
    e2 = SPEC_F * (2 - SPEC_F)
    prime = SPEC_A / np.sqrt(1 - e2 * np.sin(lat) ** 2)
    meridian = SPEC_A * (1 - e2) / (1 - e2 * np.sin(lat) ** 2) ** 1.5
    return np.column_stack([velocity_n[:, 1] / (prime + height), -velocity_n[:, 0] / (meridian + height),
                            -velocity_n[:, 1] * np.tan(lat) / (prime + height)])


def spec_gravity(lat_rad: float, height_m: float) -> float:
    """Normal gravity as written in SPEC section 2."""
    s2 = np.sin(lat_rad) ** 2
    return (9.7803267715 * (1 + 0.0052790414 * s2 + 0.0000232718 * s2 * s2)
            + height_m * (0.0000000043977311 * s2 - 0.0000030876910891) + 0.0000000000007211 * height_m**2)


def tr8350_gravity(lat_rad, height_m):
    """WGS84 normal gravity as NIMA TR8350.2 writes it: eq. 4-1 (Somigliana) on the ellipsoid, eq. 4-3 above it,
    with table 3.4's gamma_e, k and m."""
    gamma_e, k, m = 9.7803253359, 0.00193185265241, 0.00344978650684
    e2 = SPEC_F * (2 - SPEC_F)
    s2 = np.sin(lat_rad) ** 2
    gamma = gamma_e * (1 + k * s2) / np.sqrt(1 - e2 * s2)
    return gamma * (1 - 2 / SPEC_A * (1 + SPEC_F + m - 2 * SPEC_F * s2) * height_m + 3 / SPEC_A**2 * height_m**2)


def kf_gins_gravity(lat_rad, height_m):
    """KF-GINS' Earth::gravity (src/common/earth.h), as written there."""
    sin2 = np.sin(lat_rad) ** 2
    return (9.7803267715 * (1 + 0.0052790414 * sin2 + 0.0000232718 * sin2 * sin2)
            + height_m * (0.0000000043977311 * sin2 - 0.0000030876910891) + 0.0000000000007211 * height_m**2)


def pyins_gravity(lat_rad, height_m):
    """pyins' earth.gravity (pyins/earth.py), which takes the latitude in degrees."""
    big_a, e2, ge, gp = 6378137.0, 6.6943799901413e-3, 9.7803253359, 9.8321849378
    f = (1 - e2) ** 0.5 * gp / ge - 1
    sin_lat = np.sin(np.deg2rad(np.degrees(lat_rad)))
    return ge * (1 + f * sin_lat**2) / (1 - e2 * sin_lat**2) ** 0.5 * (1 - 2 * height_m / big_a)


# earth.gravity value -> the formula it must reproduce, written independently of the core.
INDEPENDENT_GRAVITY = {"series": spec_gravity, "wgs84": tr8350_gravity, "kf_gins": kf_gins_gravity,
                       "pyins": pyins_gravity}


def rotation_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``C_b^n = Rz(yaw) Ry(pitch) Rx(roll)`` from elementary rotations (independent of the core)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def scenario(motion: list, *, rate_hz: float = 200.0, lat_deg: float = 30.5, lon_deg: float = 114.3,
             h_m: float = 20.0, speed_mps: float = 0.0, roll_deg: float = 0.0, pitch_deg: float = 0.0,
             yaw_deg: float = 0.0, imu: dict | None = None, **extra) -> Scenario:
    """A scenario from Python values; ``imu`` adds keys (error terms) to the imu block."""
    data = {"initial": {"lat_deg": lat_deg, "lon_deg": lon_deg, "h_m": h_m, "speed_mps": speed_mps,
                        "roll_deg": roll_deg, "pitch_deg": pitch_deg, "yaw_deg": yaw_deg},
            "imu": {"rate_hz": rate_hz, **(imu or {})}, "motion": motion, **extra}
    return parse_scenario(data, source="test")


def run_whole(stream: TruthStream) -> TruthChunk:
    """The whole stream as one chunk."""
    (chunk,) = stream.chunks(chunk_size=stream.last_epoch)
    return chunk


def console_script(name: str) -> Path:
    """An installed console script: ``<prefix>/lib/inssim_ros/<name>`` (setup.cfg, as ros2 run expects)."""
    path = Path(sys.prefix) / "lib" / "inssim_ros" / name
    if not path.exists():
        pytest.fail(f"{name} is not installed at {path}; run `make setup`")
    return path


def run_program(name: str, *args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run an installed console script, capturing its output."""
    return subprocess.run([str(console_script(name)), *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=300)


def allan_bounds(model_avar: float, dof: float, *, p_value: float = 1e-4) -> tuple[float, float]:
    """Where an overlapping-AVAR estimate of a process with AVAR ``model_avar`` falls with probability
    ``1 - p_value``: ``model * chi2(dof) / dof`` quantiles (NIST SP 1065 section 5.3)."""
    from scipy.stats import chi2

    return (model_avar * chi2.ppf(0.5 * p_value, dof) / dof, model_avar * chi2.ppf(1.0 - 0.5 * p_value, dof) / dof)


# The longest test files first (whole seconds measured on 2 workers, slowest first): pytest-xdist's loadfile hands
# files out in collection order, so a long file collected last would run alone at the end while the other worker
# idles. Files not listed keep their order, after these.
LONGEST_FIRST = ("test_cli_export.py", "test_reference_filter.py", "test_ros_live.py", "test_corpus.py",
                 "test_campaign.py", "test_evaluation.py", "test_ros_delivery.py", "test_environment.py",
                 "test_ros_bag.py", "test_package.py", "test_process.py",
                 "test_ros_node.py", "test_inverse.py", "test_ros_estimates.py", "test_cli_report.py",
                 "test_ros_filter_node.py", "test_truth.py", "test_cli_allan.py", "test_jit.py")


def pytest_collection_modifyitems(session, config, items) -> None:
    """Run the longest files first (:data:`LONGEST_FIRST`); within a file, tests keep their order."""
    rank = {name: index for index, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


@contextlib.contextmanager
def endless_fifo(path: Path, block: bytes) -> Iterator[threading.Thread]:
    """A FIFO at ``path`` that a thread feeds ``block`` after ``block`` until its reader closes it (the thread then
    ends: BrokenPipeError); yields the thread, joined (at most 60 s) on leaving."""
    os.mkfifo(path)

    def feed() -> None:
        with open(path, "wb") as handle:
            try:
                while True:
                    handle.write(block)
            except BrokenPipeError:
                pass

    writer = threading.Thread(target=feed, daemon=True)
    writer.start()
    try:
        yield writer
    finally:
        writer.join(timeout=60)
