"""CAN bus adapters: one `BusPort` per logical bus (`can0`, `can1`, … of the wiring file) over
one of python-can's interfaces, chosen by config, never imported by the nodes directly.

    virtual        python-can's in-process bus: both nodes in one process (threads); opened as
                   `LeanVirtualBus`, its cheaper copy per receiver
    udp_multicast  one IPv4 multicast group per logical bus: separate processes, no root
    socketcan      a Linux CAN interface (vcan0, or a real can0): separate processes
    shm            shared memory between the processes of one host (`hil.bus.shm`): separate
                   processes, no root, ~1.3 µs a send; lock-step's fastest

python-can's udp_multicast bus hands a node its own frames back (multicast loopback, which it
needs so that two processes on one host hear each other). A real CAN controller does not, so
the port tags what it sends (the frame's `channel` field travels in the packet) and drops its
own tags on receipt.
"""

import errno
import os
import time
from dataclasses import dataclass
from typing import Any, Literal

import can
from pydantic import BaseModel, Field

from hil.bus.shm import SharedMemoryBus
from hil.bus.timing.clock import Clock
from hil.bus.timing.faults import Faults
from hil.bus.timing.medium import to_message
from hil.bus.timing.timed_bus import DEFAULT_TX_QUEUE_FRAMES, TimedBus
from hil.bus.virtual import LeanVirtualBus
from hil.errors import BusError
from hil.ports import free_udp_port
from motor_models.config_io import STRICT
from motor_models.frames import CanFrame

BusKind = Literal["virtual", "udp_multicast", "socketcan", "shm"]
UDP_GROUP_PREFIX = "239.74.163."
"""Administratively scoped IPv4 multicast (python-can's default group is 239.74.163.2)."""
UDP_FIRST_GROUP = 2
ENOBUFS_RETRY_S = 0.005
"""How long a send refused with ENOBUFS is retried before it is an error."""
ENOBUFS_BACKOFF_S = 0.0001


class BusTiming(BaseModel):
    """A real bus's timing over the chosen transport (`hil.bus.timing`): frames take their
    exact length at this bitrate, queue, and meet in arbitration."""

    model_config = STRICT

    bitrate: int = Field(1_000_000, gt=0, le=1_000_000)
    """Nominal bitrate, bit/s (classical CAN tops out at 1 Mbit/s)."""
    data_bitrate: int | None = Field(None, gt=0, le=8_000_000)
    """CAN FD data-phase bitrate for frames with BRS."""
    tx_queue_frames: int = Field(DEFAULT_TX_QUEUE_FRAMES, ge=1)
    """Each node's transmit queue; frames beyond it are dropped and counted."""


class BusConfig(BaseModel):
    """Which python-can interface carries the logical buses, and on which channels."""

    model_config = STRICT

    kind: BusKind = "virtual"
    channels: dict[str, str] = Field(default_factory=dict)
    """Logical bus → interface channel. Defaults: virtual and shm `<run>-<bus>`; udp_multicast
    one group 239.74.163.(2+i) per bus; socketcan the logical name itself (`can0`)."""
    udp_port: int | None = Field(None, ge=1024, le=65000)
    """udp_multicast: the first bus's port, the i-th bus uses udp_port + i (a socket bound to a
    port hears every group joined on it by any socket of the host, so buses on one port would
    cross-talk). None: a free port picked per run, so parallel runs stay apart."""
    timing: BusTiming | None = None
    """None: frames arrive as fast as the transport carries them (vcan and python-can's
    buses have no bitrate)."""

    def resolved(self, buses: tuple[str, ...], run_id: str) -> "BusConfig":
        """Every logical bus given a channel (and a port for udp_multicast)."""
        unknown = set(self.channels) - set(buses)
        if unknown:
            raise BusError(
                f"bus channels given for {sorted(unknown)}, which the wiring does not use "
                f"(its buses: {', '.join(buses)})"
            )
        channels = {}
        for i, bus in enumerate(buses):
            default = {
                "virtual": f"{run_id}-{bus}",
                "udp_multicast": f"{UDP_GROUP_PREFIX}{UDP_FIRST_GROUP + i}",
                "socketcan": bus,
                "shm": f"{run_id}-{bus}",
            }[self.kind]
            channels[bus] = self.channels.get(bus, default)
        port = self.udp_port
        if self.kind == "udp_multicast" and port is None:
            port = free_udp_port(len(buses))
        return self.model_copy(update={"channels": channels, "udp_port": port})

    def arguments(self) -> dict[str, dict[str, Any]]:
        """Per logical bus (resolved), what another program passes to
        `can.Bus(interface=..., channel=..., **kwargs)` to reach it."""
        described = {}
        for i, (name, channel) in enumerate(self.channels.items()):
            kwargs = transport_options(self, i)
            entry: dict[str, Any] = {"interface": self.kind, "channel": channel}
            if "port" in kwargs:
                entry["port"] = kwargs["port"]
            described[name] = {**entry, "kwargs": kwargs}
        return described


UNDECODABLE_DATAGRAM = "could not unpack received message"
"""python-can's udp_multicast error for a datagram that is no packet of its (it has been read:
the next one can be)."""


@dataclass(slots=True)
class PortCounters:
    sent: int = 0
    received: int = 0
    echoes_dropped: int = 0
    """Own frames handed back by udp_multicast's loopback and dropped."""
    enobufs: int = 0
    """SocketCAN sends refused with ENOBUFS (transmit queue full) and retried."""
    undecodable: int = 0
    """udp_multicast datagrams on the group that are no python-can packet (another program
    on the same group and port): dropped, as a CAN controller drops a frame it cannot
    receive."""


class BusPort:
    """One node's connection to one logical bus."""

    def __init__(self, name: str, bus: can.BusABC, tag: str | None = None) -> None:
        """`tag`: udp_multicast only, the sender mark of this node's frames (see module doc)."""
        self.name = name
        self.bus = bus
        self._tag = tag
        self.counters = PortCounters()
        self.enobufs_retry_s = ENOBUFS_RETRY_S

    def send(self, frame: CanFrame) -> can.Message:
        """Send one frame; returns the message as sent (for logs)."""
        message = to_message(frame, channel=self._tag, check=True)
        deadline: float | None = None
        while True:
            try:
                self.bus.send(message)
                break
            except can.CanOperationError as exc:
                if getattr(exc, "error_code", None) != errno.ENOBUFS:
                    raise BusError(f"{self.name}: send {frame} failed: {exc}") from exc
                self.counters.enobufs += 1
                now = time.perf_counter()
                deadline = now + self.enobufs_retry_s if deadline is None else deadline
                if now >= deadline:
                    raise BusError(
                        f"{self.name}: send {frame}: ENOBUFS (the interface's transmit queue "
                        f"stayed full for {self.enobufs_retry_s * 1e3:g} ms): raise its "
                        "txqueuelen, e.g. `hil vcan up`"
                    ) from exc
                time.sleep(ENOBUFS_BACKOFF_S)
            except can.CanError as exc:
                raise BusError(f"{self.name}: send {frame} failed: {exc}") from exc
        self.counters.sent += 1
        return message

    @property
    def timed(self) -> TimedBus | None:
        """The timed bus under this port (None on an untimed transport)."""
        return self.bus if isinstance(self.bus, TimedBus) else None

    def recv(self, timeout_s: float | None) -> can.Message | None:
        """The next frame from another node, or None when `timeout_s` passes (0: poll)."""
        while True:
            try:
                message = self.bus.recv(timeout_s)
            except can.CanOperationError as exc:
                if str(exc) != UNDECODABLE_DATAGRAM:
                    raise BusError(f"{self.name}: receive failed: {exc}") from exc
                self.counters.undecodable += 1
                continue
            except can.CanError as exc:
                raise BusError(f"{self.name}: receive failed: {exc}") from exc
            if message is None:
                return None
            if self._tag is not None and message.channel == self._tag:
                self.counters.echoes_dropped += 1
                continue
            self.counters.received += 1
            message.channel = self.name
            return message

    def close(self) -> None:
        self.bus.shutdown()


def open_ports(
    config: BusConfig, node: str, faults: Faults | None = None, clock: Clock | None = None
) -> dict[str, BusPort]:
    """Open every logical bus of a resolved config for one node (`node` names its tag and its
    node faults). With `config.timing`, each bus is a `TimedBus` over the transport, on
    `clock` (None: the wall clock)."""
    ports: dict[str, BusPort] = {}
    try:
        for i, (name, channel) in enumerate(config.channels.items()):
            if config.timing is None:
                ports[name] = _open(config, name, channel, node, i)
            else:
                ports[name] = _open_timed(config, name, channel, node, i, faults or Faults(), clock)
    except BaseException:
        for port in ports.values():
            port.close()
        raise
    return ports


def transport_options(config: BusConfig, index: int) -> dict[str, Any]:
    """The keyword arguments `can.Bus(interface=config.kind, channel=...)` needs for the
    `index`-th bus, beyond interface and channel."""
    if config.kind == "udp_multicast":
        return {"port": (config.udp_port or 0) + index, "fd": False}
    return {}


def _open_timed(
    config: BusConfig,
    name: str,
    channel: str,
    node: str,
    index: int,
    faults: Faults,
    clock: Clock | None,
) -> BusPort:
    """A timed bus wrapping the transport (it drops its own frames' echoes itself)."""
    timing = config.timing
    assert timing is not None
    try:
        bus = TimedBus(
            channel,
            bitrate=timing.bitrate,
            data_bitrate=timing.data_bitrate,
            inner_interface=config.kind,
            clock=clock,
            node=node,
            faults=faults.for_bus(name),
            node_faults=faults.nodes.get(node),
            seed=faults.bus_seed(name),
            tx_queue_frames=timing.tx_queue_frames,
            **transport_options(config, index),
        )
    except (can.CanError, OSError, ValueError) as exc:
        raise _open_error(config, name, channel, exc) from exc
    return BusPort(name, bus)


def _open(config: BusConfig, name: str, channel: str, node: str, index: int) -> BusPort:
    try:
        if config.kind == "virtual":
            bus: can.BusABC = LeanVirtualBus(channel=channel)
        elif config.kind == "shm":
            bus = SharedMemoryBus(channel=channel)
        else:
            options = transport_options(config, index)
            bus = can.Bus(interface=config.kind, channel=channel, **options)
    except (can.CanError, OSError, ValueError) as exc:
        raise _open_error(config, name, channel, exc) from exc
    tag = f"{node}:{os.getpid()}" if config.kind == "udp_multicast" else None
    return BusPort(name, bus, tag=tag)


def _open_error(config: BusConfig, name: str, channel: str, exc: Exception) -> BusError:
    hint = ""
    if config.kind == "socketcan":
        hint = (
            " (is the interface up? `ip link show`; this kernel may lack CAN support: "
            "try --bus virtual or udp_multicast)"
        )
    return BusError(f"cannot open {config.kind} bus {name!r} on {channel!r}: {exc}{hint}")
