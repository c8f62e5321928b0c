"""Telemetry events as Foxglove's standard `foxglove.Log` (foxglove-sdk's protobuf schema), so
a recording's or the live view's events show in Foxglove's Log panel; and the run's clock as
MCAP log time.

An event `kind` maps to a log level: fall, fault → ERROR; timeout, qp_fallback → WARNING;
release, touchdown (and anything else) → INFO. The message is `kind: detail`, the name is the
publishing node's role, the timestamp the run's clock (simulated time in lock-step).
"""

import foxglove.messages as fm

from hil.telemetry.schema import Telemetry

LOG_TOPIC_SUFFIX = "/foxglove.Log"
"""An events key's `foxglove.Log` topic: `<prefix>/<robot>/events/log/<role>/foxglove.Log`."""
_LEVELS = {
    "fall": fm.LogLevel.Error,
    "fault": fm.LogLevel.Error,
    "timeout": fm.LogLevel.Warning,
    "qp_fallback": fm.LogLevel.Warning,
}


def run_time_ns(message: Telemetry) -> int:
    """The message's time on the run's clock (`sim_time_s`), in ns: MCAP's log time."""
    return max(0, round(message.sim_time_s * 1e9))


def foxglove_time(time_ns: int) -> fm.Timestamp:
    """A time in ns (the run's clock) as a Foxglove timestamp."""
    return fm.Timestamp(sec=time_ns // 1_000_000_000, nsec=time_ns % 1_000_000_000)


def event_log(message: Telemetry, key: str) -> fm.Log:
    """An events message as a `foxglove.Log`; `key` is its telemetry key (the role is last)."""
    kind, detail = str(message.values["kind"]), str(message.values["detail"])
    return fm.Log(
        timestamp=foxglove_time(run_time_ns(message)),
        level=_LEVELS.get(kind, fm.LogLevel.Info),
        message=f"{kind}: {detail}" if detail else kind,
        name=key.rsplit("/", 1)[-1],
    )
