"""`TimedBus`: a python-can bus (interface name `timed`) that wraps any other python-can bus
and delivers frames as a real bus at a given bitrate would (`Medium`: exact lengths,
arbitration, queueing, load), with fault injection.

    can.Bus(interface="timed", channel="can0", bitrate=1_000_000, inner_interface="socketcan")

Every `TimedBus` of one process on one channel shares one `Medium`, so nodes in the same process
meet in arbitration exactly. Two clocks:

- simulated (`clock=SimClock()`, lock-step): the model alone carries the frames, nothing is
  sent on a wrapped bus; deterministic, delays in simulated seconds.
- wall (default): the wrapped bus is opened once per process and channel; a scheduler thread
  sends each local frame on it when its last bit has passed, and frames heard on it (nodes of
  other processes) hold this process's model of the bus until they arrived. Arbitration
  against another process's frames is therefore seen only as bus-busy time: exact within a
  process, approximate across processes.
"""

import os
import threading
import time
from dataclasses import dataclass
from typing import Any, cast

import can
import numpy as np
from can.typechecking import AutoDetectedConfig

from hil.bus.timing.clock import WALL_CLOCK, Clock, SimClock
from hil.bus.timing.faults import LinkFaults
from hil.bus.timing.load import BusLoad, bus_load
from hil.bus.timing.medium import BusStats, Endpoint, Medium, to_message
from motor_models.errors import ProtocolError

DEFAULT_TX_QUEUE_FRAMES = 64
"""Transmit queue per node; a send beyond it is dropped and counted (`tx_overflow`)."""
IDLE_WAIT_S = 0.05
WRAPPED_INTERFACES = ("virtual", "udp_multicast", "socketcan")
"""The transports this project runs the timed bus over (`hil.bus.ports`)."""

_media: dict[str, "_SharedMedium"] = {}
_media_lock = threading.Lock()


@dataclass(frozen=True)
class BusSettings:
    """What every node opening one channel in a process must agree on."""

    bitrate: int
    data_bitrate: int | None
    faults: LinkFaults
    seed: int
    clock: Clock


class _SharedMedium:
    """A process's model of one bus, and (wall clock) its wrapped bus and threads."""

    def __init__(self, channel: str, settings: BusSettings, inner: dict[str, Any] | None) -> None:
        self.settings = settings
        self.inner_interface = None if inner is None else str(inner["interface"])
        self.tag = f"timed:{os.getpid()}:{id(self)}"
        """Marks this process's frames on the wrapped bus (its echoes are dropped by it)."""
        self.inner = None if inner is None else can.Bus(**inner)
        forward = None if self.inner is None else self._forward
        rng = np.random.default_rng(settings.seed)
        self.medium = Medium(settings.bitrate, settings.data_bitrate, settings.faults, rng, forward)
        self._running = True
        self._threads: list[threading.Thread] = []
        if self.inner is not None:
            for target in (self._schedule, self._listen):
                thread = threading.Thread(target=target, name=f"timed-{channel}", daemon=True)
                thread.start()
                self._threads.append(thread)

    def _forward(self, message: can.Message) -> None:
        assert self.inner is not None
        try:
            self.inner.send(to_message(message, channel=self.tag))
        except can.CanError as exc:  # the scheduler thread must go on
            self.medium.stats.transport_errors += 1
            self.medium.stats.last_transport_error = str(exc)

    def _schedule(self) -> None:
        """Wall clock: settle the bus at each of its events."""
        medium = self.medium
        with medium.lock:
            while self._running:
                now = self.settings.clock.now_s()
                medium.advance(now)
                event = medium.next_event_s()
                medium.lock.wait(IDLE_WAIT_S if event is None else max(0.0, event - now))

    def _listen(self) -> None:
        """Wall clock: frames of other processes' nodes, from the wrapped bus."""
        assert self.inner is not None
        while self._running:
            try:
                message = self.inner.recv(IDLE_WAIT_S)
            except can.CanError as exc:  # counted; the listener must go on
                if not self._running:
                    return
                with self.medium.lock:
                    self.medium.stats.transport_errors += 1
                    self.medium.stats.last_transport_error = str(exc)
                time.sleep(IDLE_WAIT_S)
                continue
            if message is None or message.channel == self.tag:
                continue
            with self.medium.lock:
                try:
                    self.medium.foreign(message, self.settings.clock.now_s())
                except ProtocolError as exc:  # a frame no bus carries: counted, not fatal
                    self.medium.stats.transport_errors += 1
                    self.medium.stats.last_transport_error = str(exc)

    def close(self) -> None:
        self._running = False
        with self.medium.lock:
            self.medium.lock.notify_all()
        for thread in self._threads:
            thread.join(1.0)
        if self.inner is not None:
            self.inner.shutdown()


def _shared(channel: str, settings: BusSettings, inner: dict[str, Any]) -> _SharedMedium:
    with _media_lock:
        shared = _media.get(channel)
        if shared is None:
            wrapped = None if isinstance(settings.clock, SimClock) else inner
            shared = _SharedMedium(channel, settings, wrapped)
            _media[channel] = shared
        elif shared.settings != settings:
            raise ValueError(
                f"timed bus {channel!r} is already open in this process with other settings: "
                f"{shared.settings} != {settings}"
            )
        return shared


def _release(channel: str, shared: _SharedMedium) -> None:
    with _media_lock:
        if not shared.medium.endpoints and _media.get(channel) is shared:
            del _media[channel]
            shared.close()


def _config(channel: Any, inner_interface: str | None) -> AutoDetectedConfig:
    """A config `can.Bus(**config)` opens; `inner_interface` is one of TimedBus's kwargs."""
    config: dict[str, Any] = {"interface": "timed", "channel": channel}
    if inner_interface is not None:
        config["inner_interface"] = inner_interface
    return cast(AutoDetectedConfig, config)


class TimedBus(can.BusABC):
    """A python-can bus with a real bus's timing and faults (see the module doc)."""

    def __init__(
        self,
        channel: str,
        can_filters: Any = None,
        bitrate: int = 1_000_000,
        data_bitrate: int | None = None,
        inner_interface: str = "virtual",
        clock: Clock | None = None,
        node: str = "",
        faults: LinkFaults | dict[str, Any] | None = None,
        node_faults: LinkFaults | dict[str, Any] | None = None,
        seed: int = 0,
        tx_queue_frames: int = DEFAULT_TX_QUEUE_FRAMES,
        receive_own_messages: bool = False,
        **inner_kwargs: Any,
    ) -> None:
        """`faults` act on the whole bus (the first opener's count), `node_faults` on this
        node's frames; `inner_kwargs` go to the wrapped bus (`port=` for udp_multicast...)."""
        if int(bitrate) <= 0 or (data_bitrate is not None and int(data_bitrate) <= 0):
            raise ValueError(f"bitrates must be positive (got {bitrate}, {data_bitrate})")
        self._clock = clock if clock is not None else WALL_CLOCK
        self._channel = str(channel)
        inner = {"interface": inner_interface, "channel": channel, **inner_kwargs}
        settings = BusSettings(
            int(bitrate),
            None if data_bitrate is None else int(data_bitrate),
            LinkFaults.model_validate(faults or {}),
            int(seed),
            self._clock,
        )
        self._shared = _shared(self._channel, settings, inner)
        medium = self._shared.medium
        with medium.lock:
            self._endpoint: Endpoint = medium.attach(
                node or f"node{len(medium.endpoints)}",
                LinkFaults.model_validate(node_faults or {}),
                int(tx_queue_frames),
                bool(receive_own_messages),
            )
        self._simulated = isinstance(self._clock, SimClock)
        self.channel_info = f"timed {bitrate} bit/s over {inner_interface} {channel}"
        super().__init__(channel=channel, can_filters=can_filters)

    @property
    def stats(self) -> BusStats:
        return self._shared.medium.stats

    def load(self) -> BusLoad:
        medium = self._shared.medium
        with medium.lock:
            if self._simulated:
                medium.advance(self._clock.now_s())
            return bus_load(medium.stats, medium.bitrate, medium.pending)

    def next_event_s(self) -> float | None:
        """Simulated clock: when the bus next starts or ends a frame (None: idle)."""
        medium = self._shared.medium
        with medium.lock:
            medium.advance(self._clock.now_s())
            return medium.next_event_s()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        medium = self._shared.medium
        with medium.lock:
            medium.enqueue(self._endpoint, msg, self._clock.now_s())
            if not self._simulated:
                medium.lock.notify_all()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        medium, inbox = self._shared.medium, self._endpoint.inbox
        deadline = None if timeout is None else time.monotonic() + timeout
        with medium.lock:
            while True:
                if self._simulated:
                    medium.advance(self._clock.now_s())
                if inbox:
                    message = inbox.popleft()
                    message.channel = self._channel  # not the sender's tag (`_SharedMedium.tag`)
                    return message, False
                if self._simulated:
                    return None, False  # simulated time does not pass by waiting
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0.0:
                    return None, False
                medium.lock.wait(remaining)

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        """`can.detect_available_configs(interfaces=["timed"])`: the timed channels open in
        this process, then a timed bus over each channel the transports it wraps detect."""
        with _media_lock:
            configs = [_config(c, shared.inner_interface) for c, shared in _media.items()]
        open_channels = {c["channel"] for c in configs}
        for inner in can.detect_available_configs(interfaces=list(WRAPPED_INTERFACES)):
            if inner["channel"] not in open_channels:
                configs.append(_config(inner["channel"], inner["interface"]))
        return configs

    def fileno(self) -> int:
        return -1

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        super().shutdown()
        with self._shared.medium.lock:
            self._shared.medium.detach(self._endpoint)
        _release(self._channel, self._shared)
