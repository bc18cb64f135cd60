"""The truth stream of any scenario: motion segments or a trajectory file (one interface)."""

from __future__ import annotations

from inssim_ros.core.inverse import TrajectoryTruthStream
from inssim_ros.core.scenario import Scenario
from inssim_ros.core.truth import TruthStream

TruthSource = TruthStream | TrajectoryTruthStream


def open_truth_stream(scenario: Scenario, *, imu_rate_hz: float | None = None) -> TruthSource:
    """The stream for ``scenario``; both kinds yield the same :class:`~inssim_ros.core.truth.TruthChunk`."""
    if scenario.trajectory is not None:
        return TrajectoryTruthStream(scenario, imu_rate_hz=imu_rate_hz)
    return TruthStream(scenario, imu_rate_hz=imu_rate_hz)
