"""Before a program writes files: how much it will write and how long it will take, against a budget.

The estimate is a run's epochs (and GNSS epochs) times the measured bytes of each format's rows or
messages (:data:`FORMAT_COSTS`, from the shipped vehicle drive), and the time at the development
machine's throughput. A run over :data:`BUDGET_BYTES` or :data:`BUDGET_S` is refused unless the user
passes ``--allow-large``; a run that cannot fit on the target's disk is refused either way.
"""

from __future__ import annotations

import argparse
import shutil
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from inssim_ros.cli.progress import duration_text
from inssim_ros.core.scenario.scenario import Scenario
from inssim_ros.core.truth.motion import last_epoch_of

BUDGET_BYTES = 4e9  # about 7 h of 200 Hz CSV, or 3.5 h of a 200 Hz bag
BUDGET_S = 900.0


class OutputKind(Enum):
    """What a program writes."""

    CSV = "csv"
    PARQUET = "parquet"
    GINS = "gins"
    BAG = "bag"


@dataclass(frozen=True)
class FormatCost:
    """Bytes per IMU epoch and per GNSS epoch, and epochs written per second (2-core development machine)."""

    epoch_bytes: float
    gnss_epoch_bytes: float
    epochs_per_s: float


# Measured on the vehicle drive (101,000 epochs at 200 Hz, STIM300, 10 Hz GNSS): truth.csv 192, imu_true.csv 133,
# imu.csv 142, errors.csv 281 bytes a row, gnss.csv 146; imu.txt 146, truth.nav 200, gnss.txt 77; the Parquet
# tables 165 bytes an epoch (zstd), gnss.parquet 60 a fix; the MCAP bag 1,100 bytes an epoch (Imu + Odometry +
# records), a GNSS epoch 600 (NavSatFix + twist), uncompressed. Rates: the hour of scripts/benchmark.py (e2e_*)
# on a slow minute of the development machine, rounded down.
FORMAT_COSTS = {
    OutputKind.CSV: FormatCost(epoch_bytes=760.0, gnss_epoch_bytes=150.0, epochs_per_s=150_000.0),
    OutputKind.PARQUET: FormatCost(epoch_bytes=165.0, gnss_epoch_bytes=60.0, epochs_per_s=300_000.0),
    OutputKind.GINS: FormatCost(epoch_bytes=350.0, gnss_epoch_bytes=80.0, epochs_per_s=200_000.0),
    OutputKind.BAG: FormatCost(epoch_bytes=1_100.0, gnss_epoch_bytes=600.0, epochs_per_s=150_000.0),
}


@dataclass(frozen=True)
class Estimate:
    """What a run will write."""

    epochs: int
    bytes: float
    seconds: float

    def describe(self) -> str:
        """``about 12.6 GB (8,640,000 epochs), about 4.1 min``."""
        return f"about {_size(self.bytes)} ({self.epochs:,} epochs), about {duration_text(self.seconds)}"


def _size(count: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= scale:
            return f"{count / scale:.3g} {unit}"
    return f"{count:.0f} bytes"


def estimate(scenario: Scenario, kinds: set[OutputKind], *, imu_rate_hz: float | None = None,
             duration_s: float | None = None) -> Estimate:
    """The estimate for writing ``scenario`` (at ``imu_rate_hz`` if given, for at most ``duration_s``) in every one
    of ``kinds``; from the scenario alone, before anything is computed."""
    rate = scenario.imu_rate_hz if imu_rate_hz is None else imu_rate_hz
    length = scenario.duration_s if duration_s is None else min(duration_s, scenario.duration_s)
    epochs = last_epoch_of(length, rate)
    gnss_epochs = 0 if scenario.gnss is None else int(length * scenario.gnss.rate_hz)
    size = sum(FORMAT_COSTS[k].epoch_bytes * epochs + FORMAT_COSTS[k].gnss_epoch_bytes * gnss_epochs for k in kinds)
    seconds = sum(epochs / FORMAT_COSTS[k].epochs_per_s for k in kinds)
    return Estimate(epochs=epochs, bytes=size, seconds=seconds)


def _free_bytes(target: Path) -> float | None:
    for folder in (Path(target).absolute(), *Path(target).absolute().parents):
        if folder.is_dir():
            try:
                return float(shutil.disk_usage(folder).free)
            except OSError:
                return None
    return None


def add_allow_large_argument(parser: argparse.ArgumentParser, *, output: str) -> None:
    """The programs' ``--allow-large``: run beyond the budget (``output`` names what is estimated)."""
    parser.add_argument("--allow-large", action="store_true", help=f"run even if {output} is estimated over the "
                        f"budget ({_size(BUDGET_BYTES)} or {duration_text(BUDGET_S)})")


def refusal(cost: Estimate, target: Path, *, allow_large: bool) -> str | None:
    """Why the run may not start: over the budget without ``allow_large`` (said first, whatever the disk holds, so
    the same input gets the same answer on every machine), or larger than the free space."""
    if not allow_large and (cost.bytes > BUDGET_BYTES or cost.seconds > BUDGET_S):
        return (f"the run would write {cost.describe()}, over the budget of {_size(BUDGET_BYTES)} or "
                f"{duration_text(BUDGET_S)}; pass --allow-large to run it anyway")
    free = _free_bytes(target)
    if free is not None and cost.bytes > free:
        return (f"the run would write {cost.describe()}, more than the {_size(free)} free where {target} goes; "
                "shorten it (or lower the IMU rate)")
    return None
