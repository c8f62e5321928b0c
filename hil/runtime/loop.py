"""The one loop: any node, on any clock, through one lifecycle.

    START    the node's `begin()` frames (enter motor mode)
    STANDBY  the clock waits for the peer (real time: until it is heard)
    RUN      the clock runs the ticks; a node's `finished()` or the shared stop flag ends them
    STOP     the node's `finish()` frames (exit motor mode), on every exit path, then the
             clock's closing exchange

Several nodes in one thread (python-can's virtual bus, or the simulated time of a timed bus)
run their ticks in turn; a node alone (its own process or thread) is a list of one.
"""

import time
from collections.abc import Callable
from dataclasses import asdict
from typing import TYPE_CHECKING, Protocol

from hil.bus.can_log import CanLog
from hil.bus.ports import BusPort
from hil.bus.receiver import Receiver
from hil.errors import HilError, PeerLost
from hil.histogram import Histogram
from hil.runtime.node import (
    RSS_AFTER_TICKS,
    LoopStats,
    Node,
    NodeError,
    Outgoing,
    Received,
    StopFlag,
    rss_mb,
)

if TYPE_CHECKING:
    from hil.runtime.clocks import Clock

BEAT_EVERY_TICKS = 100
STOP_POLL_S = 0.05
"""A wait for frames looks at the stop flag this often (a stop during a long wait is prompt)."""
FREE_RUN_AFTER_LOSS_S = 0.1
"""A serving node (the rig) whose peer is lost steps on this long without commands, so that
the drivers' command timeouts act."""


class Observer(Protocol):
    """A node's telemetry (`hil.telemetry`): never blocks the tick."""

    def wait_for_subscribers(self, timeout_s: float) -> None: ...
    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None: ...
    def close(self) -> None: ...


class NodeLoop:
    """One node with its ports: sends, receives, logs (candump, controller side), observes."""

    def __init__(
        self,
        node: Node,
        ports: dict[str, BusPort],
        stop: StopFlag,
        can_log: CanLog | None = None,
        beat: Callable[[int], None] | None = None,
        telemetry: Observer | None = None,
    ) -> None:
        self.node = node
        self.ports = ports
        self.stop = stop
        self.rx = Receiver(ports)
        self.log = can_log
        self.beat = beat
        self.telemetry = telemetry
        self.stats = LoopStats()
        self.ticks = 0
        self.error: NodeError | None = None
        self.latency_s = Histogram()
        """Real time: a received frame's bus timestamp → the tick that acts on it."""
        self._order = {bus: i for i, bus in enumerate(ports)}
        self._unlogged: Received = []
        self._rss_since = time.monotonic()

    # --- frames ------------------------------------------------------------------------------
    def send(self, outgoing: Outgoing, time_s: float) -> None:
        for bus, frame in outgoing:
            message = self.ports[bus].send(frame)
            if self.log is not None:
                self.log.record(bus, message, time_s, received=False)

    def take(self, frames: Received) -> None:
        """Hand received frames to the node; they are logged at the next `flush`."""
        for bus, message in frames:
            self.node.receive(bus, message)
        if self.log is not None:
            self._unlogged.extend(frames)

    def flush(self, time_s: float) -> None:
        """Log what was received since the last flush: bus order, then arrival (the same file
        from any transport)."""
        if self.log is not None:
            for bus, message in sorted(self._unlogged, key=lambda f: self._order[f[0]]):
                self.log.record(bus, message, time_s, received=True)
        self._unlogged.clear()

    def serve(self, timeout_s: float) -> Received:
        """Take what arrives within `timeout_s` (returned) and send the node's answers."""
        frames = self.rx.poll(timeout_s)
        self.take(frames)
        self.send(self.node.respond(), self.node.dt_s * self.ticks)
        return frames

    def gather(self, done: Callable[[], bool], timeout_s: float, what: str) -> bool:
        """Take frames until `done()`; False if told to stop; PeerLost after `timeout_s`."""
        deadline = time.perf_counter() + timeout_s
        while not done():
            if self.stop.is_set():
                return False
            remaining = max(0.0, deadline - time.perf_counter())
            self.take(self.rx.poll(min(remaining, STOP_POLL_S)))
            if not done() and time.perf_counter() >= deadline and not self.stop.is_set():
                raise PeerLost(f"{what} within {timeout_s:g} s: the {self._peer} is gone")
        return True

    @property
    def _peer(self) -> str:
        return "controller" if self.node.role == "rig" else "rig"

    # --- ticks -------------------------------------------------------------------------------
    def after_cycle(self, time_s: float) -> bool:
        """Telemetry, heartbeat and the node's own end; False once the run should stop."""
        if self.telemetry is not None:
            started = time.perf_counter()
            self.telemetry.after_tick(time_s, self.ports)
            self.stats.telemetry_s.add(time.perf_counter() - started)
        self.ticks += 1
        if self.ticks == RSS_AFTER_TICKS:
            self.stats.rss_start_mb, self._rss_since = rss_mb(), time.monotonic()
        if self.beat is not None and self.ticks % BEAT_EVERY_TICKS == 0:
            self.beat(self.ticks)
        if self.node.finished(time_s):
            self.stop.set()
            return False
        return True

    def free_run(self, duration_s: float) -> None:
        """Step on without waiting for anything (a lost peer): the drivers' timeouts act."""
        for _ in range(round(duration_s / self.node.dt_s)):
            time_s = self.ticks * self.node.dt_s
            self.serve(0.0)
            self.send(self.node.cycle(time_s), time_s)
            self.after_cycle(time_s)

    def port_counters(self) -> dict[str, dict[str, int]]:
        return {name: asdict(p.counters) for name, p in self.ports.items()}

    def close(self) -> None:
        """Release telemetry and ports (after the report has been taken; `run_loops` has
        closed the CAN log)."""
        if self.telemetry is not None:
            self.telemetry.close()
        for port in self.ports.values():
            port.close()


def run_loops(loops: list[NodeLoop], clock: "Clock", n_ticks: int) -> None:
    """Run the nodes of this thread through the lifecycle; a node's error is kept in its loop
    (`loop.error`), and sets the shared stop flag so that its peer ends too."""
    current = loops[0]
    ticking_since: float | None = None
    try:
        for current in loops:
            current.send(current.node.begin(), 0.0)
        for current in loops:
            if not clock.standby(current):
                return
        ticking_since = time.perf_counter()
        for _ in range(clock.ticks_for(loops, n_ticks)):
            for current in loops:
                if not clock.tick(current):
                    return
    except PeerLost as exc:
        current.error = NodeError.of(exc, expected=True)
        current.stop.set()
    except HilError as exc:
        current.error = NodeError.of(exc)
        current.stop.set()
    finally:
        if ticking_since is not None:
            for loop in loops:
                loop.stats.ticking_s = time.perf_counter() - ticking_since
        stopping = [loop for loop in loops if not _lost_peer(loop)]
        try:
            clock.close(stopping)
        except HilError as exc:
            for loop in stopping:
                loop.error = loop.error or NodeError.of(exc)
        for loop in loops:
            if _lost_peer(loop):
                loop.free_run(FREE_RUN_AFTER_LOSS_S)
            if loop.log is not None:
                loop.log.close()
            loop.stats.rss_end_mb = rss_mb()
            loop.stats.rss_minutes = (time.monotonic() - loop._rss_since) / 60.0


def _lost_peer(loop: NodeLoop) -> bool:
    return loop.error is not None and loop.error.type == PeerLost.__name__ and loop.node.serves
