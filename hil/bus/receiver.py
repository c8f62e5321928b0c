"""Waiting on several buses at once: `select` on the sockets of udp_multicast and socketcan
buses; python-can's virtual bus has no file descriptor, so its ports are polled in turn; shared
memory buses are all looked at in each pass of one spinning wait (`hil.bus.shm.PollWait`)."""

import select
import time

import can

from hil.bus.ports import BusPort
from hil.bus.shm import PollWait, SharedMemoryBus

VIRTUAL_POLL_S = 0.0002
"""How long one virtual port is waited on before the next is looked at."""


class Receiver:
    def __init__(self, ports: dict[str, BusPort]) -> None:
        self.ports = ports
        self._shared = all(isinstance(port.bus, SharedMemoryBus) for port in ports.values())
        self._fds: list[int] | None = []
        for port in ports.values():
            try:
                fd = port.bus.fileno()
            except NotImplementedError:
                fd = -1
            if fd < 0:
                self._fds = None
                break
            assert self._fds is not None
            self._fds.append(fd)

    def drain(self) -> list[tuple[str, can.Message]]:
        """Every frame waiting now, bus by bus in the ports' order."""
        frames = []
        for name, port in self.ports.items():
            while (message := port.recv(0.0)) is not None:
                frames.append((name, message))
        return frames

    def poll(self, timeout_s: float) -> list[tuple[str, can.Message]]:
        """Frames waiting now; if none, wait up to `timeout_s` for some."""
        frames = self.drain()
        if frames or timeout_s <= 0.0:
            return frames
        if self._fds is not None:
            select.select(self._fds, [], [], timeout_s)
            return self.drain()
        if self._shared:
            wait = PollWait(timeout_s)
            while wait.pause():
                if frames := self.drain():
                    return frames
            return []
        deadline = time.perf_counter() + timeout_s
        while True:
            for name, port in self.ports.items():
                remaining = deadline - time.perf_counter()
                message = port.recv(max(0.0, min(VIRTUAL_POLL_S, remaining)))
                if message is not None:
                    return [(name, message), *self.drain()]
            if time.perf_counter() >= deadline:
                return []
