"""The two nodes' loops over their bus ports, in both clocks.

Lock-step: the rig waits until every driver has its command of tick k, answers, publishes the
sensors, steps; the controller waits until every motor and sensor of that tick is in, computes,
sends tick k+1. Each side's tick is one call (`lockstep_tick`), so the same ticks run in two
processes, each blocking on its ports, or interleaved in one thread over the virtual bus.

Lock-step on a timed bus (`hil.can_timing`, simulated time, one process): the rig publishes
its sensors at the tick's start, answers each command the instant its last bit arrives, and
steps; the controller then takes what the bus delivered by the next tick, whatever is missing
(late, dropped, a dead driver), and sends. Nothing waits: missing frames age instead.

Real time: each side paces itself on absolute deadlines of its own clock (period = dt). The rig
answers every command frame the moment it arrives and steps the plant at each deadline; the
controller reads what has arrived, computes and sends at each deadline. Deadline misses, tick
start lateness and command → torque-applied latency are recorded, not hidden.
"""

import gc
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from typing import Protocol

import can
import numpy as np

from hil.bus import BusPort
from hil.can_log import CanLog
from hil.can_timing.clock import SimClock
from hil.can_timing.load import BusLoad
from hil.can_timing.timed_bus import TimedBus
from hil.controller_node import ControllerNode, Outgoing
from hil.errors import HilError, PeerLost
from hil.receiver import Receiver
from hil.rig import Rig
from hil.walk_run import WalkLog
from motor_models.firmware import DriverCounters

SPIN_S = 0.0002
"""The last part of a wait is spun, not slept: Linux oversleeps by 50-100 µs."""
CLOSING_WAIT_S = 0.5
"""How long the rig listens for the controller's closing (exit motor mode) frames."""
SIMULATED_CLOSING_S = 0.05
"""Simulated bus: how long the rig steps on after the stop frames (they cross, are answered)."""
RIG_MAX_LAG_S = 0.01
"""Real time: how far the rig may fall behind its schedule before its plant's time slips (the
skipped steps are counted). Catching up step by step from a long stall would go on for seconds
on a machine where a step and its frames take most of a period (seen here)."""
STOP_GRACE_S = 0.1
"""After a joint has failed, how long stop commands go on before the run ends."""
ENABLE_RETRY_TICKS = 10
"""Before every motor is heard: how often enter-motor-mode is re-sent to the silent ones."""


class Observer(Protocol):
    """Telemetry of a node (`hil.telemetry.nodes`)."""

    def wait_for_subscribers(self, timeout_s: float) -> None: ...
    def close(self) -> None: ...


class RigObserver(Observer, Protocol):
    def after_tick(self, time_s: float) -> None: ...


class ControllerObserver(Observer, Protocol):
    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None: ...


class StopFlag(Protocol):
    def is_set(self) -> bool: ...
    def set(self) -> None: ...


@dataclass
class LoopStats:
    """Timing of one node's loop (real time), seconds."""

    lateness_s: list[float] = field(default_factory=list)
    """How late each tick started against its absolute deadline (tick jitter)."""
    busy_s: list[float] = field(default_factory=list)
    """Time from tick start to all frames sent."""
    io_s: list[float] = field(default_factory=list)
    """Receive, decode and send within the tick."""
    deadline_misses: int = 0
    """Ticks that ended after the next tick's deadline."""
    skipped_ticks: int = 0
    """Ticks dropped to catch up after a long stall."""
    telemetry_s: list[float] = field(default_factory=list)
    """Publishing this tick's telemetry."""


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


def _timed_buses(ports: dict[str, BusPort]) -> list[TimedBus]:
    return [bus for port in ports.values() if (bus := port.timed) is not None]


def bus_loads(ports: dict[str, BusPort]) -> dict[str, BusLoad]:
    return {name: bus.load() for name, port in ports.items() if (bus := port.timed) is not None}


def _send(ports: dict[str, BusPort], outgoing: Iterable[tuple[str, object]]) -> list:  # type: ignore[type-arg]
    sent = []
    for bus, frame in outgoing:
        sent.append((bus, ports[bus].send(frame)))  # type: ignore[arg-type]
    return sent


# --- the rig -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriverEnd:
    """One driver at the end of the run."""

    joint: str
    bus: str
    can_id: int
    active: bool
    timed_out: bool
    torque_nm: float
    counters: DriverCounters

    def total(self, counter: str) -> int:
        value: int = getattr(self.counters, counter)
        return value


@dataclass
class RigReport:
    ticks: int
    time_s: np.ndarray
    com_x_m: np.ndarray
    base_x_m: np.ndarray
    torque_nm: np.ndarray
    joint_velocity_rad_s: np.ndarray
    fall_reason: str | None
    fall_time_s: float | None
    drivers: list[DriverEnd]
    unaddressed: int
    last_command_s: float | None
    """Rig time of the last command frame any driver received."""
    all_zero_s: float | None
    """First rig time after the last command frame at which every driver's torque was zero
    (timed out or out of motor mode); None while any still drives."""
    latency_s: np.ndarray
    """Real time: command frame's bus timestamp → the plant step that applies it."""
    stats: LoopStats
    ports: dict[str, dict[str, int]]
    events: list[tuple[float, str]] = field(default_factory=list)
    error: str | None = None


class RigSide:
    def __init__(
        self,
        rig: Rig,
        ports: dict[str, BusPort],
        stop: StopFlag,
        beat: Callable[[int], None] | None = None,
        telemetry: RigObserver | None = None,
    ) -> None:
        self.rig = rig
        self.beat = beat
        self.telemetry = telemetry
        self.ports = ports
        self.rx = Receiver(ports)
        self.stop = stop
        self.stats = LoopStats()
        self.latency_s: list[float] = []
        self.last_command_s: float | None = None
        self.all_zero_s: float | None = None
        self.error: str | None = None
        self._inbox: dict[str, list[can.Message]] = {bus: [] for bus in ports}
        self._waiting: set[int] = set(range(len(rig.drivers)))

    def _take(self, frames: Iterable[tuple[str, can.Message]]) -> None:
        for bus, message in frames:
            self._inbox[bus].append(message)
            i = self.rig.addressed(bus, message)
            if i is not None:
                self._waiting.discard(i)
                self.last_command_s = self.rig.time_s
                self.all_zero_s = None

    def _answer_all(self) -> list[tuple[str, can.Message]]:
        """Answer the inbox (drivers step on it), bus by bus; returns what arrived."""
        arrived: list[tuple[str, can.Message]] = []
        for bus, messages in self._inbox.items():
            _send(self.ports, ((bus, r) for r in self.rig.answer(bus, messages)))
            arrived.extend((bus, m) for m in messages)
            messages.clear()
        return arrived

    def _advance(self) -> None:
        rig = self.rig
        applied_s = rig.time_s  # the torques of this step act from here on
        rig.advance()
        quiet = all(d.torque_nm == 0.0 and (d.timed_out or not d.active) for d in rig.drivers)
        if self.last_command_s is not None and self.all_zero_s is None and quiet:
            self.all_zero_s = applied_s
        if rig.fall_reason:
            self.stop.set()
        if self.beat is not None and rig.tick % 100 == 0:
            self.beat(rig.tick)
        if self.telemetry is not None:
            started = time.perf_counter()
            self.telemetry.after_tick(applied_s)
            self.stats.telemetry_s.append(time.perf_counter() - started)

    def lockstep_tick(self, timeout_s: float) -> None:
        """Wait for every driver's command, answer, publish the sensors, step."""
        deadline = time.perf_counter() + timeout_s
        while self._waiting:
            if self.stop.is_set():
                return
            self._take(self.rx.poll(max(0.0, deadline - time.perf_counter())))
            if self._waiting and time.perf_counter() >= deadline:
                names = [self.rig.wiring.joints[i].joint for i in sorted(self._waiting)]
                raise PeerLost(
                    f"lock-step: no command for {', '.join(names)} at tick {self.rig.tick} "
                    f"within {timeout_s:g} s: the controller is gone"
                )
        self._waiting = set(range(len(self.rig.drivers)))
        self._answer_all()
        _send(self.ports, ((self.rig.sensor_bus, f) for f in self.rig.sensor_frames()))
        self._advance()

    def simulated_tick(self, clock: SimClock) -> None:
        """One tick on simulated bus time: the sensors at its start, each command answered
        when its last bit has arrived, then the step (the clock ends at the tick's end)."""
        rig = self.rig
        end_s = rig.time_s + rig.config.dt_s
        _send(self.ports, ((rig.sensor_bus, f) for f in rig.sensor_frames()))
        buses = _timed_buses(self.ports)
        while True:
            self._take(self.rx.drain())
            self._answer_all()
            events = [e for bus in buses if (e := bus.next_event_s()) is not None]
            if not events or min(events) > end_s:
                break
            clock.set(max(min(events), clock.now_s()))
        clock.set(end_s)
        self._advance()

    def free_run(self, duration_s: float) -> None:
        """Step on without commands (a dead controller): the drivers' timeouts act."""
        for _ in range(round(duration_s / self.rig.config.dt_s)):
            self._take(self.rx.drain())
            self._answer_all()
            self._advance()

    def closing(self, wait_s: float = CLOSING_WAIT_S) -> None:
        """Take the controller's exit-motor-mode frames after the last tick."""
        deadline = time.perf_counter() + wait_s
        while any(d.active for d in self.rig.drivers) and time.perf_counter() < deadline:
            self._take(self.rx.poll(deadline - time.perf_counter()))
            self._answer_all()
        if not any(d.active or d.torque_nm != 0.0 for d in self.rig.drivers):
            self.all_zero_s = self.rig.time_s  # out of motor mode since the closing frames

    def realtime(self, n_ticks: int, startup_timeout_s: float, margin_ticks: int) -> None:
        """Wait for motor mode on every driver, then run on the rig's own clock until the
        controller leaves motor mode, the robot falls, or n_ticks + margin_ticks pass."""
        rig, dt = self.rig, self.rig.config.dt_s
        freeze_garbage()  # before the drivers answer: a collection then would silence them
        deadline = time.perf_counter() + startup_timeout_s
        while not rig.all_active:
            if self.stop.is_set():
                return
            if time.perf_counter() > deadline:
                raise PeerLost(f"no motor-mode command within {startup_timeout_s:g} s")
            self._take(self.rx.poll(0.01))
            self._answer_all()
        start = time.perf_counter()
        pending: list[float] = []
        for k in range(n_ticks + margin_ticks):
            tick_deadline = start + (k + 1) * dt
            while True:  # answer as frames come; at least once, however late the step is
                remaining = tick_deadline - time.perf_counter()
                self._take(self.rx.poll(max(0.0, remaining)))
                for _, message in self._answer_all():
                    pending.append(message.timestamp)
                if remaining <= 0.0 or time.perf_counter() >= tick_deadline:
                    break
            began = time.perf_counter()
            self.stats.lateness_s.append(began - tick_deadline)
            if began - tick_deadline > RIG_MAX_LAG_S:  # a stall: the plant's time slips instead
                behind = int((began - tick_deadline) / dt)
                start += behind * dt
                self.stats.skipped_ticks += behind
            applied = time.time()
            self.latency_s.extend(applied - t for t in pending)
            pending.clear()
            self._advance()
            _send(self.ports, ((rig.sensor_bus, f) for f in rig.sensor_frames()))
            busy = time.perf_counter() - began
            self.stats.busy_s.append(busy)
            if began + busy > tick_deadline + dt:
                self.stats.deadline_misses += 1
            if self.stop.is_set() or not any(d.active for d in rig.drivers):
                return

    def report(self) -> RigReport:
        rig, log = self.rig, self.rig.log
        drivers = [
            DriverEnd(j.joint, j.bus, j.can_id, d.active, d.timed_out, d.torque_nm, d.counters)
            for j, d in zip(rig.wiring.joints, rig.drivers, strict=True)
        ]
        return RigReport(
            ticks=rig.tick,
            time_s=np.asarray(log.time_s),
            com_x_m=np.asarray(log.com_x_m),
            base_x_m=np.asarray(log.base_x_m),
            torque_nm=np.asarray(log.torque_nm),
            joint_velocity_rad_s=np.asarray(log.joint_velocity_rad_s),
            fall_reason=rig.fall_reason,
            fall_time_s=rig.time_s if rig.fall_reason else None,
            drivers=drivers,
            unaddressed=rig.unaddressed,
            last_command_s=self.last_command_s,
            all_zero_s=self.all_zero_s,
            latency_s=np.asarray(self.latency_s),
            stats=self.stats,
            ports={name: asdict(p.counters) for name, p in self.ports.items()},
            events=list(rig.events),
            error=self.error,
        )


# --- the controller ----------------------------------------------------------------------------
@dataclass
class ControllerReport:
    ticks: int
    walk: WalkLog
    estimate_s: np.ndarray
    plan_s: np.ndarray
    qp_s: np.ndarray
    counters: dict[str, object]
    stats: LoopStats
    ports: dict[str, dict[str, int]]
    can_log_frames: int
    link: dict[str, float]
    """`LinkCounters`: missed replies, oldest measurement used, re-enabled drivers."""
    failure: str | None
    failure_s: float | None
    events: list[tuple[float, str]]
    buses: dict[str, BusLoad]
    """Timed buses only: load and losses per bus, as this node's model of the bus saw them."""
    error: str | None = None


class ControllerSide:
    def __init__(
        self,
        node: ControllerNode,
        ports: dict[str, BusPort],
        stop: StopFlag,
        can_log: CanLog | None = None,
        beat: Callable[[int], None] | None = None,
        telemetry: ControllerObserver | None = None,
    ) -> None:
        self.node = node
        self.beat = beat
        self.telemetry = telemetry
        self.ports = ports
        self.rx = Receiver(ports)
        self.stop = stop
        self.log = can_log
        self.stats = LoopStats()
        self.ticks = 0
        self.error: str | None = None
        self._order = {bus: i for i, bus in enumerate(ports)}

    def _transmit(self, outgoing: Outgoing, time_s: float) -> None:
        for bus, message in _send(self.ports, outgoing):
            if self.log is not None:
                self.log.record(bus, message, time_s, received=False)

    def _take(self, frames: list[tuple[str, can.Message]], time_s: float) -> None:
        if self.log is not None:  # bus order, then arrival: the same file from any transport
            for bus, message in sorted(frames, key=lambda f: self._order[f[0]]):
                self.log.record(bus, message, time_s, received=True)
        for bus, message in frames:
            self.node.receive(bus, message)

    def start(self) -> None:
        """Enter motor mode on every motor."""
        self._transmit(self.node.enable_frames(), 0.0)

    def close(self, time_s: float, log_after: Callable[[], float] | None = None) -> None:
        """Leave motor mode on every motor (also after an error: best effort). `log_after`:
        simulated bus, steps the rig on and returns the time; the frames it brings (the
        drivers' last replies) are logged too, so the log holds everything the bus carried."""
        try:
            self._transmit(self.node.disable_frames(), time_s)
        except HilError as exc:
            self.error = self.error or f"stop frames not sent: {exc}"
        if log_after is not None:
            done_s = log_after()
            self._take(self.rx.drain(), done_s)
        if self.log is not None:
            self.log.close()

    def _gather(self, done: Callable[[], bool], timeout_s: float, time_s: float, what: str) -> bool:
        """Receive until `done()`; False if told to stop; PeerLost after `timeout_s`."""
        deadline = time.perf_counter() + timeout_s
        frames: list[tuple[str, can.Message]] = []
        while not done():
            if self.stop.is_set():
                return False
            batch = self.rx.poll(max(0.0, deadline - time.perf_counter()))
            for bus, message in batch:
                self.node.receive(bus, message)
            frames.extend(batch)
            if not done() and time.perf_counter() >= deadline:
                raise PeerLost(f"{what} within {timeout_s:g} s: the rig is gone")
        if self.log is not None:
            for bus, message in sorted(frames, key=lambda f: self._order[f[0]]):
                self.log.record(bus, message, time_s, received=True)
        return True

    def lockstep_tick(self, timeout_s: float) -> bool:
        """Wait for the replies and sensor frames of this tick, compute, send. False: stopped."""
        time_s = self.ticks * self.node.brain.config.dt_s
        if not self._gather(
            lambda: self.node.tick_complete,
            timeout_s,
            time_s,
            f"lock-step: no full reply at tick {self.ticks}",
        ):
            return False
        self._transmit(self.node.cycle(time_s), time_s)
        self._observe(time_s)
        self._count_tick()
        return not self._stopped(time_s)

    def simulated_tick(self, time_s: float) -> bool:
        """One tick on simulated bus time: whatever has arrived by `time_s`, computed and sent;
        False once the run is over (a failed joint's stop commands have had their time)."""
        self._take(self.rx.drain(), time_s)
        node = self.node
        if node.ready:
            self._transmit(node.cycle(time_s), time_s)
            self._observe(time_s)
        elif self.ticks % ENABLE_RETRY_TICKS == ENABLE_RETRY_TICKS - 1:
            self._transmit(node.enable_unheard_frames(), time_s)
        self._count_tick()
        return not self._stopped(time_s)

    def _stopped(self, time_s: float) -> bool:
        failed_s = self.node.health.failure_s
        return failed_s is not None and time_s - failed_s >= STOP_GRACE_S

    def _observe(self, time_s: float) -> None:
        if self.telemetry is not None:
            started = time.perf_counter()
            self.telemetry.after_tick(time_s, self.ports)
            self.stats.telemetry_s.append(time.perf_counter() - started)

    def _count_tick(self) -> None:
        self.ticks += 1
        if self.beat is not None and self.ticks % 100 == 0:
            self.beat(self.ticks)

    def realtime(self, n_ticks: int, startup_timeout_s: float) -> None:
        """Wait until every motor and sensor has been heard, then run n_ticks on absolute
        deadlines; a tick more than one period late skips ahead (counted)."""
        dt = self.node.brain.config.dt_s
        if not self._gather(lambda: self.node.ready, startup_timeout_s, 0.0, "no first reply"):
            return
        freeze_garbage()
        start = time.perf_counter()
        k = 0
        while k < n_ticks and not self.stop.is_set():
            scheduled = start + k * dt
            sleep_until(scheduled)
            began = time.perf_counter()
            self.stats.lateness_s.append(began - scheduled)
            frames = self.rx.drain()
            self._take(frames, k * dt)
            received = time.perf_counter()
            outgoing = self.node.cycle(k * dt)
            computed = time.perf_counter()
            self._transmit(outgoing, k * dt)
            sent = time.perf_counter()
            self._observe(k * dt)
            ended = time.perf_counter()
            self.stats.io_s.append((received - began) + (sent - computed))
            self.stats.busy_s.append(ended - began)
            if ended > scheduled + dt:
                self.stats.deadline_misses += 1
            self._count_tick()
            if self._stopped(k * dt):
                self.stop.set()
                return
            k += 1
            behind = int((time.perf_counter() - start) / dt) - k
            if behind > 0:
                self.stats.skipped_ticks += behind
                k += behind

    def report(self) -> ControllerReport:
        node = self.node
        return ControllerReport(
            ticks=self.ticks,
            walk=node.brain.log(),
            estimate_s=np.asarray(node.times.estimate_s),
            plan_s=np.asarray(node.times.plan_s),
            qp_s=np.asarray(node.times.qp_s),
            counters=asdict(node.counters),
            stats=self.stats,
            ports={name: asdict(p.counters) for name, p in self.ports.items()},
            can_log_frames=self.log.frames if self.log is not None else 0,
            link=asdict(node.health.counters),
            failure=node.health.failure,
            failure_s=node.health.failure_s,
            events=list(node.health.events),
            buses=bus_loads(self.ports),
            error=self.error,
        )


def simulated_lockstep(
    rig: RigSide, controller: ControllerSide, clock: SimClock, n_ticks: int
) -> None:
    """Both nodes on one simulated bus clock: the rig's tick over [t, t + dt], then the
    controller's at t + dt."""
    dt = rig.rig.config.dt_s
    try:
        controller.start()
        for _ in range(n_ticks):
            rig.simulated_tick(clock)
            if rig.stop.is_set() or not controller.simulated_tick(clock.now_s()):
                break
    finally:

        def closing() -> float:  # the stop frames cross the bus, the drivers answer
            for _ in range(round(SIMULATED_CLOSING_S / dt)):
                rig.simulated_tick(clock)
            return clock.now_s()

        controller.close(clock.now_s(), closing)


def in_process_lockstep(rig: RigSide, controller: ControllerSide, n_ticks: int) -> None:
    """Both nodes' lock-step ticks interleaved in one thread (the virtual bus: python-can's
    virtual send enqueues at once, so each side's frames are in when the other looks)."""
    try:
        controller.start()
        for k in range(n_ticks):
            rig.lockstep_tick(timeout_s=0.0 if k else 1.0)
            if rig.stop.is_set() or not controller.lockstep_tick(timeout_s=1.0):
                break
    finally:
        controller.close(controller.ticks * rig.rig.config.dt_s)
        rig.closing(wait_s=0.05)
