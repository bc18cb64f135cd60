"""The live node's health on ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``), once a second.

One ``DiagnosticStatus`` named ``<node's namespace and name>: simulator`` (``/inssim_node: simulator``; hardware
id: the scenario's name and the node's, so two simulators never report as one) with these values:
``state`` (starting, waiting for subscribers, publishing, finished, stopped, failed), ``pacing``,
``scenario_time_s`` (of the last epoch published), ``published.<topic>`` (counts), in real time ``lateness_p50_ms``,
``lateness_p99_ms``, ``lateness_max_ms`` (the publishes of the last second against their schedule) and ``lag_ms``
(how far the last publish is behind the schedule now), with acknowledgements ``ack_waits`` and ``ack_stalls``
(waits that lasted over 10 s), paced by a consumer ``unpaced_subscribers`` (IMU subscribers besides the consumer,
which are not waited for: each drops what it falls behind), and ``gnss`` (``fix``, ``outage``, or ``none``
without a receiver).

Levels (:data:`THRESHOLDS`): ERROR when publishing failed or the lag exceeds 1 s; WARN when the lag exceeds
50 ms (the node then also logs it), the last second's p99 lateness exceeds 5 ms, an acknowledgement wait stalled,
or subscribers besides the pace consumer are not waited for; OK otherwise. A simulated GNSS outage is not a fault
of the node: it is reported, at OK.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from inssim_ros.ros.pacing import ACK_STALL_S, PaceMode

DIAGNOSTICS_TOPIC = "/diagnostics"


@dataclass(frozen=True)
class Thresholds:
    """When the node's health turns WARN or ERROR."""

    lag_warn_s: float = 0.05
    lag_error_s: float = 1.0
    p99_warn_s: float = 0.005


THRESHOLDS = Thresholds()


@dataclass
class Health:
    """What the publishing thread reports and the diagnostics read (one writer, one reader)."""

    state: str = "starting"
    pacing: str = ""
    scenario_time_s: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    lag_s: float = 0.0
    recent_lateness_s: list[float] = field(default_factory=list)
    ack_waits: int = 0
    ack_stalls: int = 0
    unpaced_subscribers: int = 0
    gnss: str = "none"

    def take_recent(self) -> np.ndarray:
        """The lateness of the publishes since the last call (and forget them)."""
        recent, self.recent_lateness_s = self.recent_lateness_s, []
        return np.asarray(recent)


def diagnostic_array(health: Health, *, name: str, hardware_id: str, stamp, mode: PaceMode,
                     thresholds: Thresholds = THRESHOLDS) -> DiagnosticArray:
    """The ``/diagnostics`` message for ``health`` (``stamp``: a ``builtin_interfaces/Time``)."""
    values = [("state", health.state), ("pacing", health.pacing),
              ("scenario_time_s", f"{health.scenario_time_s:.3f}")]
    values += [(f"published.{topic}", str(count)) for topic, count in health.counts.items()]
    level, problems = DiagnosticStatus.OK, []
    if mode is PaceMode.REAL_TIME:
        recent = health.take_recent()
        p50, p99, worst = (*np.percentile(recent, [50, 99]).tolist(), recent.max()) if recent.size else (0, 0, 0)
        values += [("lateness_p50_ms", f"{p50 * 1e3:.3f}"), ("lateness_p99_ms", f"{p99 * 1e3:.3f}"),
                   ("lateness_max_ms", f"{worst * 1e3:.3f}"), ("lag_ms", f"{health.lag_s * 1e3:.1f}")]
        if health.lag_s > thresholds.lag_error_s:
            level, problems = DiagnosticStatus.ERROR, [f"{health.lag_s:.1f} s behind the schedule"]
        elif health.lag_s > thresholds.lag_warn_s:
            level, problems = DiagnosticStatus.WARN, [f"{health.lag_s * 1e3:.0f} ms behind the schedule"]
        elif p99 > thresholds.p99_warn_s:
            level, problems = DiagnosticStatus.WARN, [f"p99 lateness {p99 * 1e3:.1f} ms in the last second"]
    elif mode is PaceMode.ACKNOWLEDGED:
        values += [("ack_waits", str(health.ack_waits)), ("ack_stalls", str(health.ack_stalls))]
        if health.ack_stalls:
            level, problems = DiagnosticStatus.WARN, [
                f"{health.ack_stalls} acknowledgement wait(s) over {ACK_STALL_S:g} s"]
    else:
        values.append(("unpaced_subscribers", str(health.unpaced_subscribers)))
        if health.unpaced_subscribers:
            level, problems = DiagnosticStatus.WARN, [
                f"{health.unpaced_subscribers} IMU subscriber(s) besides the pace consumer: not waited for, each "
                "drops the samples it falls behind"]
    values.append(("gnss", health.gnss))
    if health.state == "failed":
        level, problems = DiagnosticStatus.ERROR, ["publishing failed"]
    message = "; ".join(problems) or (f"{health.state}, GNSS outage" if health.gnss == "outage" else health.state)
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=v) for k, v in values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
