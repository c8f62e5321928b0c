"""When a node's tick runs, and what it waits for: one strategy per kind of time.

Lock-step (`LockstepClock`): a tick runs once every input of it is in (`node.gated`): the rig
when every driver has its command of tick k, the controller when every reply and sensor frame
of tick k is. Simulated time, so the same experiment gives the same frames, bit for bit.

Simulated time on a timed bus (`SimulatedClock`, `hil.bus.timing`, one thread): the rig
publishes its sensors at the tick's start, answers each command the instant its last bit
arrives and steps; the controller then takes what the bus delivered by the next tick, whatever
is missing (late, dropped, a dead driver), and sends. Nothing waits: missing frames age.

Real time (`RealtimeClock`): each node paces itself on absolute deadlines of its own clock
(period = dt). The rig answers every frame the moment it arrives and steps at each deadline;
the controller reads what has arrived, computes and sends at each deadline. Deadline misses,
tick lateness and frame → tick latency are recorded, not hidden.
"""

import gc
import time
from abc import ABC, abstractmethod

from hil.bus.timing.clock import SimClock
from hil.bus.timing.timed_bus import TimedBus
from hil.errors import PeerLost
from hil.runtime.loop import NodeLoop

SPIN_S = 0.0002
"""The last part of a wait is spun, not slept: Linux oversleeps by 50-100 µs."""
CLOSING_WAIT_S = 0.5
"""Lock-step: how long a serving node listens for its peer's closing (exit motor mode) frames."""
SIMULATED_CLOSING_S = 0.05
"""Simulated bus: how long the rig steps on after the stop frames (they cross, are answered)."""
RIG_MAX_LAG_S = 0.01
"""Real time: how far a serving node may fall behind its schedule before its plant's time
slips (the skipped steps are counted). Catching up step by step from a long stall would go on
for seconds on a machine where a step and its frames take most of a period (seen here)."""
REALTIME_MARGIN_TICKS = 500
"""Real time: ticks a serving node runs past the run's last, for its peer's closing frames."""


def freeze_garbage() -> None:
    """Collect once, then move every live object out of the collector's reach: a full
    collection over the models and solvers built at setup takes tens of ms, a tick's budget
    many times over. Later garbage is still collected (and young collections stay short)."""
    gc.collect()
    gc.freeze()


def sleep_until(deadline_s: float) -> None:
    """Sleep, then spin, until `time.perf_counter()` reaches the deadline."""
    remaining = deadline_s - time.perf_counter()
    if remaining > SPIN_S:
        time.sleep(remaining - SPIN_S)
    while time.perf_counter() < deadline_s:
        pass


class Clock(ABC):
    def standby(self, loop: NodeLoop) -> bool:
        """Before the first tick; False when told to stop meanwhile."""
        return True

    def ticks_for(self, loops: list[NodeLoop], n_ticks: int) -> int:
        return n_ticks

    @abstractmethod
    def tick(self, loop: NodeLoop) -> bool:
        """One tick of the node; False once the run is over."""

    def close(self, loops: list[NodeLoop]) -> None:
        """Every node's stop frames, then the closing exchange (what serving nodes answer)."""
        for loop in loops:
            loop.send(loop.node.finish(), loop.ticks * loop.node.dt_s)


class LockstepClock(Clock):
    def __init__(
        self,
        startup_timeout_s: float,
        peer_timeout_s: float,
        closing_wait_s: float = CLOSING_WAIT_S,
    ) -> None:
        """`startup_timeout_s`: the first tick's wait (process start, imports, setup)."""
        self.startup_timeout_s = startup_timeout_s
        self.peer_timeout_s = peer_timeout_s
        self.closing_wait_s = closing_wait_s

    def tick(self, loop: NodeLoop) -> bool:
        node = loop.node
        timeout = self.startup_timeout_s if loop.ticks == 0 else self.peer_timeout_s
        time_s = loop.ticks * node.dt_s
        what = f"lock-step: {node.waiting_for} at tick {loop.ticks}"
        if not loop.gather(lambda: node.gated, timeout, what):
            return False
        loop.flush(time_s)
        loop.send(node.respond(), time_s)
        loop.send(node.publish(), time_s)
        loop.send(node.cycle(time_s), time_s)
        return loop.after_cycle(time_s) and not loop.stop.is_set()

    def close(self, loops: list[NodeLoop]) -> None:
        super().close(loops)
        for loop in (loop for loop in loops if loop.node.serves):
            deadline = time.perf_counter() + self.closing_wait_s
            while not loop.node.quiescent and time.perf_counter() < deadline:
                loop.serve(deadline - time.perf_counter())
            loop.node.after_closing()


class SimulatedClock(Clock):
    """The nodes of one thread on one simulated bus clock: the rig's tick over [t, t + dt],
    then the controller's at t + dt."""

    def __init__(self, clock: SimClock, buses: list[TimedBus]) -> None:
        self.clock = clock
        self.buses = buses

    def tick(self, loop: NodeLoop) -> bool:
        node = loop.node
        if node.serves:
            self._serve_tick(loop)
        else:
            time_s = self.clock.now_s()
            loop.take(loop.rx.drain())
            loop.flush(time_s)
            loop.send(node.cycle(time_s), time_s)
            if not loop.after_cycle(time_s):
                return False
        return not loop.stop.is_set()

    def _serve_tick(self, loop: NodeLoop) -> None:
        """Sensors at the tick's start, each command answered when its last bit has arrived,
        then the step (the clock ends at the tick's end)."""
        node = loop.node
        time_s = loop.ticks * node.dt_s
        end_s = time_s + node.dt_s
        loop.send(node.publish(), time_s)
        while True:
            loop.serve(0.0)
            events = [e for bus in self.buses if (e := bus.next_event_s()) is not None]
            if not events or min(events) > end_s:
                break
            self.clock.set(max(min(events), self.clock.now_s()))
        self.clock.set(end_s)
        loop.send(node.cycle(time_s), time_s)
        loop.after_cycle(time_s)

    def close(self, loops: list[NodeLoop]) -> None:
        """The stop frames cross the bus and are answered; the peer's log holds them too."""
        for loop in loops:
            loop.send(loop.node.finish(), self.clock.now_s())
        serving = [loop for loop in loops if loop.node.serves]
        dt = loops[0].node.dt_s if loops else 0.0
        for _ in range(round(SIMULATED_CLOSING_S / dt) if serving else 0):
            for loop in serving:
                self._serve_tick(loop)
        for loop in (loop for loop in loops if not loop.node.serves):
            loop.take(loop.rx.drain())
            loop.flush(self.clock.now_s())


class RealtimeClock(Clock):
    def __init__(self, startup_timeout_s: float) -> None:
        self.startup_timeout_s = startup_timeout_s
        self._start: dict[int, float] = {}
        self._k: dict[int, int] = {}
        self._n_ticks = 0

    def standby(self, loop: NodeLoop) -> bool:
        """Wait until the peer is heard (the rig: every driver in motor mode, answering all
        along; the controller: every motor and sensor), then start the schedule."""
        node = loop.node
        if node.serves:
            freeze_garbage()  # before the drivers answer: a collection then would silence them
            deadline = time.perf_counter() + self.startup_timeout_s
            while not node.ready:
                if loop.stop.is_set():
                    return False
                if time.perf_counter() > deadline:
                    raise PeerLost(f"no motor-mode command within {self.startup_timeout_s:g} s")
                loop.serve(0.01)
        else:
            if not loop.gather(lambda: node.ready, self.startup_timeout_s, "no first reply"):
                return False
            loop.flush(0.0)
            freeze_garbage()
        self._start[id(loop)] = time.perf_counter()
        self._k[id(loop)] = 0
        return True

    def ticks_for(self, loops: list[NodeLoop], n_ticks: int) -> int:
        self._n_ticks = n_ticks
        serving = any(loop.node.serves for loop in loops)
        return n_ticks + REALTIME_MARGIN_TICKS if serving else n_ticks

    def tick(self, loop: NodeLoop) -> bool:
        if loop.node.serves:
            return self._serve_tick(loop)
        return self._compute_tick(loop)

    def _serve_tick(self, loop: NodeLoop) -> bool:
        node, stats, dt = loop.node, loop.stats, loop.node.dt_s
        key = id(loop)
        tick_deadline = self._start[key] + (loop.ticks + 1) * dt
        pending: list[float] = []
        while True:  # answer as frames come; at least once, however late the step is
            remaining = tick_deadline - time.perf_counter()
            pending.extend(m.timestamp for _, m in loop.serve(max(0.0, remaining)))
            if remaining <= 0.0 or time.perf_counter() >= tick_deadline:
                break
        began = time.perf_counter()
        stats.lateness_s.add(began - tick_deadline)
        if began - tick_deadline > RIG_MAX_LAG_S:  # a stall: the plant's time slips instead
            behind = int((began - tick_deadline) / dt)
            self._start[key] += behind * dt
            stats.skipped_ticks += behind
        applied = time.time()
        loop.latency_s.extend(applied - t for t in pending)
        time_s = loop.ticks * dt
        loop.send(node.cycle(time_s), time_s)
        loop.send(node.publish(), time_s)
        busy = time.perf_counter() - began
        stats.busy_s.add(busy)
        if began + busy > tick_deadline + dt:
            stats.deadline_misses += 1
        carry_on = loop.after_cycle(time_s)
        return carry_on and not loop.stop.is_set() and not node.quiescent

    def _compute_tick(self, loop: NodeLoop) -> bool:
        node, stats, dt = loop.node, loop.stats, loop.node.dt_s
        key = id(loop)
        start, k = self._start[key], self._k[key]
        if k >= self._n_ticks or loop.stop.is_set():  # ticks skipped after a stall count
            return False
        scheduled = start + k * dt
        sleep_until(scheduled)
        began = time.perf_counter()
        stats.lateness_s.add(began - scheduled)
        loop.take(loop.rx.drain())
        loop.flush(k * dt)
        received = time.perf_counter()
        outgoing = node.cycle(k * dt)
        computed = time.perf_counter()
        loop.send(outgoing, k * dt)
        sent = time.perf_counter()
        carry_on = loop.after_cycle(k * dt)
        ended = time.perf_counter()
        stats.io_s.add((received - began) + (sent - computed))
        stats.busy_s.add(ended - began)
        if ended > scheduled + dt:
            stats.deadline_misses += 1
        k += 1
        behind = int((time.perf_counter() - start) / dt) - k
        if behind > 0:
            stats.skipped_ticks += behind
            k += behind
        self._k[key] = k
        return carry_on
