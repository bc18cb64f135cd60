"""The truth stream of any scenario: motion segments or a trajectory file (one interface), and a stream's
chunks recorded once and replayed (for many runs of one motion, as a campaign's seeds are)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import fields

import numpy as np

from inssim_ros.core.scenario.scenario import Scenario
from inssim_ros.core.truth.inverse import TrajectoryTruthStream
from inssim_ros.core.truth.motion import DEFAULT_CHUNK_SIZE, TruthChunk, TruthStream

TruthSource = TruthStream | TrajectoryTruthStream


def open_truth_stream(scenario: Scenario, *, imu_rate_hz: float | None = None) -> TruthSource:
    """The stream for ``scenario``; both kinds yield the same :class:`~inssim_ros.core.truth.motion.TruthChunk`."""
    if scenario.trajectory is not None:
        return TrajectoryTruthStream(scenario, imu_rate_hz=imu_rate_hz)
    return TruthStream(scenario, imu_rate_hz=imu_rate_hz)


def _arrays(chunk: TruthChunk) -> list[np.ndarray]:
    nav = chunk.nav
    return [chunk.epoch, chunk.time_s, chunk.dtheta_v, chunk.dvel_v,
            *(getattr(nav, f.name) for f in fields(nav))]


class RecordedTruth:
    """A truth stream whose chunks are kept after the first whole pass and replayed after (the same arrays,
    made read-only from the first pass on, so no consumer can change what the next one gets); everything
    else is the wrapped stream's (``initial``, ``last_epoch``, ``angular_rate_v``, ...)."""

    def __init__(self, stream: TruthSource) -> None:
        self._stream = stream
        self._chunks: list[TruthChunk] | None = None
        self._chunk_size = 0

    def __getattr__(self, name: str):
        return getattr(self._stream, name)

    @property
    def nbytes(self) -> int:
        """Bytes the recorded chunks hold (0 before a whole pass)."""
        return sum(a.nbytes for chunk in self._chunks or () for a in _arrays(chunk))

    def chunks(self, *, chunk_size: int = DEFAULT_CHUNK_SIZE) -> Iterator[TruthChunk]:
        """The wrapped stream's chunks: replayed if a whole pass in ``chunk_size`` was recorded, else computed
        (and recorded when this pass is whole)."""
        if self._chunks is not None and chunk_size == self._chunk_size:
            yield from self._chunks
            return
        recorded = []
        for chunk in self._stream.chunks(chunk_size=chunk_size):
            for array in _arrays(chunk):
                array.flags.writeable = False
            recorded.append(chunk)
            yield chunk
        self._chunks, self._chunk_size = recorded, chunk_size
