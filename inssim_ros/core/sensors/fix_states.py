"""GNSS fix states: RTK fixed, RTK float, DGNSS, single point and no fix, as a continuous-time Markov chain or a
script.

Each state has its own white noise and Gauss-Markov error (per N/E/D axis), the status a driver puts in
``sensor_msgs/NavSatStatus`` and the NMEA GGA quality code (``gnss.csv``'s ``fix_state``). In a chain, the time in
a state is exponential with the state's ``mean_dwell_s``; on leaving, the next state is drawn with the state's
``next`` weights (by default the other states alike). The chain runs in continuous time (exact: exponential draws
at each jump, from its own generator) and is read at every GNSS epoch; a script gives the state from listed times.
Every state's error processes run at every epoch whatever the state, so the output only selects among them
and no value depends on the chunking.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from inssim_ros.core.sensors.imu_errors import GaussMarkov


class FixState(Enum):
    """Solution types, by their scenario names."""

    RTK_FIXED = "rtk_fixed"
    RTK_FLOAT = "rtk_float"
    DGNSS = "dgnss"
    SINGLE = "single"
    NONE = "none"


@dataclass(frozen=True)
class FixStateCodes:
    """What a state is reported as: ``NavSatStatus.status`` and the GGA quality code."""

    status: int
    gga_quality: int


# NavSatStatus: -1 no fix, 0 fix, 1 SBAS (satellite-based augmentation), 2 GBAS (ground-based: RTK), as u-blox and
# Septentrio drivers map their solutions; GGA quality: 0 invalid, 1 single, 2 differential, 4 RTK fixed, 5 float.
FIX_STATE_CODES: dict[FixState, FixStateCodes] = {
    FixState.RTK_FIXED: FixStateCodes(2, 4),
    FixState.RTK_FLOAT: FixStateCodes(2, 5),
    FixState.DGNSS: FixStateCodes(1, 2),
    FixState.SINGLE: FixStateCodes(0, 1),
    FixState.NONE: FixStateCodes(-1, 0),
}
# Typical 1-sigma per axis of each solution (position m, velocity m/s): the defaults of a state's block.
FIX_STATE_FIGURES: dict[FixState, tuple[float, float]] = {
    FixState.RTK_FIXED: (0.02, 0.02),
    FixState.RTK_FLOAT: (0.3, 0.05),
    FixState.DGNSS: (0.5, 0.1),
    FixState.SINGLE: (2.5, 0.2),
    FixState.NONE: (0.0, 0.0),
}


class ReportedStd:
    """The 1-sigma a receiver reports for errors ``position_sigma_m`` / ``velocity_sigma_mps`` (white) plus
    ``position_gm`` / ``velocity_gm`` (Gauss-Markov), per N/E/D axis."""

    @property
    def position_std_m(self) -> np.ndarray:
        """The reported 1-sigma per N/E/D axis: white and Gauss-Markov together."""
        return np.sqrt(self.position_sigma_m**2 + self.position_gm.sigma**2)

    @property
    def velocity_std_mps(self) -> np.ndarray:
        """The reported velocity 1-sigma per N/E/D axis."""
        return np.sqrt(self.velocity_sigma_mps**2 + self.velocity_gm.sigma**2)


@dataclass(frozen=True)
class FixStateModel(ReportedStd):
    """One state: its white 1-sigma (N/E/D), Gauss-Markov errors, mean dwell time (s) and exit weights."""

    state: FixState
    position_sigma_m: np.ndarray
    velocity_sigma_mps: np.ndarray
    position_gm: GaussMarkov = field(default_factory=GaussMarkov)
    velocity_gm: GaussMarkov = field(default_factory=GaussMarkov)
    mean_dwell_s: float = math.inf
    next_weights: tuple[tuple[FixState, float], ...] = ()

    @property
    def codes(self) -> FixStateCodes:
        """Status and GGA quality."""
        return FIX_STATE_CODES[self.state]

    @property
    def has_fix(self) -> bool:
        """Whether the receiver outputs a solution in this state."""
        return self.state is not FixState.NONE



@dataclass(frozen=True)
class FixStateChain:
    """The states (the first is the initial one) and either a script ``((start_s, state index), ...)`` or, when it
    is empty, the Markov chain of their dwell times."""

    states: tuple[FixStateModel, ...]
    schedule: tuple[tuple[float, int], ...] = ()

    def index_of(self, state: FixState) -> int:
        """The position of ``state`` among :attr:`states`."""
        return [s.state for s in self.states].index(state)

    def exit_probabilities(self, index: int) -> np.ndarray:
        """Where the chain goes on leaving state ``index``: probabilities over :attr:`states`."""
        weights = np.zeros(len(self.states))
        given = self.states[index].next_weights
        if given:
            for state, weight in given:
                weights[self.index_of(state)] = weight
        else:
            weights[:] = 1.0
            weights[index] = 0.0
        return weights / weights.sum()

    def generator_matrix(self) -> np.ndarray:
        """The chain's rate matrix ``Q`` (``Q_ij`` = rate from i to j, rows summing to 0)."""
        count = len(self.states)
        rates = np.zeros((count, count))
        for index, state in enumerate(self.states):
            exit_rate = 0.0 if not math.isfinite(state.mean_dwell_s) else 1.0 / state.mean_dwell_s
            rates[index] = exit_rate * self.exit_probabilities(index)
            rates[index, index] = -exit_rate
        return rates

    def stationary_distribution(self) -> np.ndarray:
        """``pi`` with ``pi Q = 0``, summing to 1 (for an irreducible chain)."""
        q = self.generator_matrix()
        system = np.vstack([q.T, np.ones(len(self.states))])
        target = np.zeros(len(self.states) + 1)
        target[-1] = 1.0
        return np.linalg.lstsq(system, target, rcond=None)[0]


class FixStateProcess:
    """The state at increasing times, from the chain (its jumps drawn from ``generator``) or the script."""

    def __init__(self, chain: FixStateChain, generator: np.random.Generator) -> None:
        self.chain = chain
        self.generator = generator
        self.current = 0
        self.leave_at_s = self._dwell(0)
        self.jumps: list[tuple[float, int]] = [(0.0, 0)]  # (time, state entered), for the record and the tests

    def _dwell(self, index: int) -> float:
        mean = self.chain.states[index].mean_dwell_s
        return math.inf if not math.isfinite(mean) else self.generator.exponential(mean)

    def states_at(self, times_s: np.ndarray) -> np.ndarray:
        """The state index at each time (times increasing, and later than those asked before)."""
        out = np.empty(times_s.shape[0], dtype=np.int64)
        if self.chain.schedule:
            starts = np.array([start for start, _ in self.chain.schedule])
            indices = np.array([index for _, index in self.chain.schedule])
            entry = np.searchsorted(starts, times_s, side="right") - 1
            out[:] = np.where(entry >= 0, indices[np.maximum(entry, 0)], 0)
            return out
        for row, time_s in enumerate(times_s.tolist()):
            while time_s >= self.leave_at_s:
                probabilities = self.chain.exit_probabilities(self.current)
                self.current = int(self.generator.choice(len(probabilities), p=probabilities))
                self.jumps.append((self.leave_at_s, self.current))
                self.leave_at_s += self._dwell(self.current)
            out[row] = self.current
        return out
