"""What the runtime runs: a node (the rig, the controller node, a user's own) is a bus-free
state machine with one interface. The loop hands it the frames it receives and sends the frames
it returns; a clock (`hil.runtime.clocks`) decides when each call happens.

One tick of a node, in the calls a clock makes:

    receive(bus, frame)*   every frame that arrived (routed, decoded, counted; never raises)
    respond()              frames answering them at once (the rig's drivers; the controller: none)
    publish()              the tick's own frames before it computes (the rig's sensor nodes)
    cycle(time_s)          the tick's work: the rig steps its plant, the controller computes
                           its commands (returned)

and, around the run, `begin()` (enter motor mode), `finish()` (exit it: sent on every exit
path), `ready` (the peer has been heard: real time starts ticking), `gated` (lock-step: every
input of this tick is in) and `finished(time_s)` (the node's own reason to end the run).
"""

import math
import os
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import can

from hil.histogram import Histogram
from motor_models.frames import CanFrame, FrameLike

NODE_RECORDS = 1 << 15
"""The tick records a node keeps for its report: every tick of a run up to 32.8 s at 1 kHz,
a longer run's spread evenly over it (`controller.records.TickRecords`), in fixed memory; the
full record of a long run is its telemetry (`--record`)."""

Outgoing = list[tuple[str, CanFrame]]
"""(logical bus, frame) pairs to send, in order."""
Received = list[tuple[str, can.Message]]
"""(logical bus, message) pairs as they arrived."""


class StopFlag(Protocol):
    """Shared by the nodes of a run and their launcher (a threading or multiprocessing Event)."""

    def is_set(self) -> bool: ...
    def set(self) -> None: ...


class Node(Protocol):
    role: str
    """"rig" or "controller": names its bus tag, its faults, its telemetry and its report."""
    dt_s: float
    serves: bool
    """Answers frames as they arrive (the rig's drivers) rather than only at its ticks."""

    def begin(self) -> Outgoing: ...
    def receive(self, bus: str, frame: FrameLike) -> None: ...
    def respond(self) -> Outgoing: ...
    def publish(self) -> Outgoing: ...
    def cycle(self, time_s: float) -> Outgoing: ...
    def finish(self) -> Outgoing: ...
    def finished(self, time_s: float) -> bool: ...
    def after_closing(self) -> None:
        """Lock-step: the closing exchange is over (the rig notes whether it is quiet)."""
        ...

    @property
    def ready(self) -> bool: ...
    @property
    def gated(self) -> bool: ...
    @property
    def waiting_for(self) -> str:
        """Lock-step: what the gate still waits for, as a sentence start ("no command for")."""
        ...

    @property
    def quiescent(self) -> bool:
        """Nothing left to serve: real time ends once the peer has stopped (rig: no driver in
        motor mode any more; controller: never)."""
        ...


@dataclass(frozen=True)
class NodeError:
    """What ended a node's run early, kept as the exception's type, message and place (not a
    string made of them): a summary prints it, a test matches on its type."""

    type: str
    message: str
    where: str = ""
    """The innermost frame of the traceback, `file:line in function` ('' for an expected
    outcome such as a lost peer)."""

    @classmethod
    def of(cls, exc: BaseException, expected: bool = False) -> "NodeError":
        where = ""
        if not expected and exc.__traceback__ is not None:
            last = traceback.extract_tb(exc.__traceback__)[-1]
            where = f"{last.filename}:{last.lineno} in {last.name}"
        return cls(type(exc).__name__, str(exc), where)

    def __str__(self) -> str:
        return self.message if not self.where else f"{self.type}: {self.message} ({self.where})"


@dataclass
class LoopStats:
    """Timing of one node's loop (real time), seconds, as histograms (fixed memory)."""

    lateness_s: Histogram = field(default_factory=Histogram)
    """How late each tick started against its absolute deadline (tick jitter)."""
    busy_s: Histogram = field(default_factory=Histogram)
    """Time from tick start to all frames sent."""
    io_s: Histogram = field(default_factory=Histogram)
    """Receive, decode and send within the tick."""
    deadline_misses: int = 0
    """Ticks that ended after the next tick's deadline."""
    skipped_ticks: int = 0
    """Ticks dropped to catch up after a long stall."""
    telemetry_s: Histogram = field(default_factory=Histogram)
    """Publishing this tick's telemetry."""
    rss_start_mb: float = math.nan
    """The process's resident memory after the first `RSS_AFTER_TICKS` ticks (set up, records
    allocated, caches warm)."""
    rss_end_mb: float = math.nan
    """... and after the last tick."""
    rss_minutes: float = math.nan
    """Wall time between the two measurements, minutes."""
    ticking_s: float = math.nan
    """Wall time from the first tick's start to the last tick's end (start-up and standby
    left out): the run's own speed, e.g. lock-step's real-time factor."""
    scheduling: str = ""
    """Real time: the loop thread's scheduling as the kernel reported it when the loop began
    (`hil.runtime.scheduling.in_effect`)."""


RSS_AFTER_TICKS = 100


def rss_mb() -> float:
    """This process's resident set size now, MB (Linux: /proc/self/statm; else the peak)."""
    try:
        resident_pages = int(Path("/proc/self/statm").read_text().split()[1])
    except OSError:
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return resident_pages * os.sysconf("SC_PAGE_SIZE") / 1e6
