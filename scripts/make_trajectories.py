#!/usr/bin/env python3
"""Write the designed trajectory files in config/trajectories/ from closed-form kinematics.

    python scripts/make_trajectories.py [--output-dir DIR]

No licensed real reference trajectory is available to ship, so these are designed (SPEC section 5,
issue 3). Each path is given in closed form in the local East-North-Up tangent plane at its origin,
with its analytic velocity; positions go to geodetic coordinates exactly through ECEF, velocities are
expressed in the NED frame at each point, and the attitude is that of a vehicle flying along its
velocity (no side-slip, no angle of attack): yaw = heading and pitch = flight-path angle, both in the
local NED frame, with the roll given below. The files use the truth.csv layout, full precision.

projectile.csv (100 Hz, 10 s)
    Launched north at 100 m/s and 30 deg elevation, drag-free in a uniform gravity g0 (the normal
    gravity at the launch point) pointing down the tangent plane's Up axis:
    E = 0, N = v0 cos(e) t, U = v0 sin(e) t - g0 t^2 / 2; roll = 0. (A parabola in a tangent plane is
    not exactly ballistic on the rotating, curved Earth, so the IMU reads a small specific force:
    that is part of the design.)

aircraft.csv (10 Hz, 600 s)
    Cruising east at V = 80 m/s while weaving north-south, N = A sin(w t) (A = 300 m, w = 2 pi / 120 s),
    and climbing smoothly, U = B (1 - cos(w2 t)) (B = 150 m, w2 = 2 pi / 600 s). The roll is the
    coordinated-turn bank: atan(a_right / g0), a_right being the horizontal acceleration to the right
    of the direction of travel.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from inssim_ros.core.nav import earth  # noqa: E402
from inssim_ros.outputs.csv_files import TRUTH_COLUMNS, write_rows  # noqa: E402

KinematicsFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class DesignedPath:
    """A closed-form path: origin, sampling, and ENU position/velocity/acceleration as functions of t."""

    file_name: str
    lat_deg: float
    lon_deg: float
    h_m: float
    rate_hz: float
    duration_s: float
    kinematics: KinematicsFn  # t -> (position_enu, velocity_enu, acceleration_enu), each (n, 3)
    coordinated_roll: bool


def projectile_kinematics(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drag-free parabola: 100 m/s at 30 deg elevation, heading north."""
    v0, elevation = 100.0, math.radians(30.0)
    g0 = float(earth.normal_gravity(math.sin(math.radians(30.5)), 20.0))
    zero = np.zeros_like(t)
    position = np.column_stack([zero, v0 * math.cos(elevation) * t, v0 * math.sin(elevation) * t - 0.5 * g0 * t**2])
    velocity = np.column_stack([zero, np.full_like(t, v0 * math.cos(elevation)), v0 * math.sin(elevation) - g0 * t])
    acceleration = np.column_stack([zero, zero, np.full_like(t, -g0)])
    return position, velocity, acceleration


def aircraft_kinematics(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cruise east at 80 m/s, weaving +-300 m north-south every 120 s, climbing 300 m and back in 600 s."""
    speed, amplitude, omega, climb, omega2 = 80.0, 300.0, 2 * math.pi / 120.0, 150.0, 2 * math.pi / 600.0
    position = np.column_stack([speed * t, amplitude * np.sin(omega * t), climb * (1 - np.cos(omega2 * t))])
    velocity = np.column_stack([np.full_like(t, speed), amplitude * omega * np.cos(omega * t),
                                climb * omega2 * np.sin(omega2 * t)])
    acceleration = np.column_stack([np.zeros_like(t), -amplitude * omega**2 * np.sin(omega * t),
                                    climb * omega2**2 * np.cos(omega2 * t)])
    return position, velocity, acceleration


PATHS = (
    DesignedPath("projectile.csv", 30.5, 114.3, 20.0, 100.0, 10.0, projectile_kinematics, coordinated_roll=False),
    DesignedPath("aircraft.csv", 30.7838, 114.2081, 1000.0, 10.0, 600.0, aircraft_kinematics, coordinated_roll=True),
)


def truth_rows(path: DesignedPath) -> np.ndarray:
    """The rows of the file, in TRUTH_COLUMNS order."""
    t = np.arange(round(path.duration_s * path.rate_hz) + 1) / path.rate_hz
    lat0, lon0 = math.radians(path.lat_deg), math.radians(path.lon_deg)
    position_enu, velocity_enu, acceleration_enu = path.kinematics(t)
    mat_e_enu = earth.mat_enu_from_ecef(lat0, lon0).T
    position_e = earth.geodetic_to_ecef(lat0, lon0, path.h_m) + position_enu @ mat_e_enu.T
    lat, lon, height = earth.ecef_to_geodetic(position_e)
    velocity_e = velocity_enu @ mat_e_enu.T
    velocity_n = np.empty_like(velocity_e)
    for i, (la, lo) in enumerate(zip(lat, lon, strict=True)):
        east, north, up = earth.mat_enu_from_ecef(la, lo) @ velocity_e[i]
        velocity_n[i] = (north, east, -up)
    yaw = np.arctan2(velocity_n[:, 1], velocity_n[:, 0])
    pitch = np.arctan2(-velocity_n[:, 2], np.hypot(velocity_n[:, 0], velocity_n[:, 1]))
    roll = np.zeros_like(t)
    if path.coordinated_roll:
        g0 = float(earth.normal_gravity(math.sin(lat0), path.h_m))
        heading = velocity_enu[:, :2] / np.linalg.norm(velocity_enu[:, :2], axis=1)[:, None]
        right = np.column_stack([heading[:, 1], -heading[:, 0]])  # heading turned 90 deg clockwise
        roll = np.arctan2(np.einsum("ij,ij->i", acceleration_enu[:, :2], right), g0)
    return np.column_stack([t, np.degrees(lat), np.degrees(lon), height, velocity_n,
                            np.degrees(np.column_stack([roll, pitch, yaw]))])


def write(path: DesignedPath, directory: Path) -> Path:
    """Write one designed file."""
    target = directory / path.file_name
    with target.open("w", encoding="utf-8", newline="\n") as handle:
        handle.write(",".join(TRUTH_COLUMNS) + "\n")
        write_rows(handle, truth_rows(path))
    return target


def main() -> None:
    """Write every designed trajectory."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=ROOT / "config" / "trajectories")
    args = parser.parse_args()
    args.output_dir.mkdir(parents=True, exist_ok=True)
    for path in PATHS:
        print(f"wrote {write(path, args.output_dir)}")


if __name__ == "__main__":
    main()
