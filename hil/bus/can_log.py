"""The run's frame log in candump's log format (python-can's `CanutilsLogWriter`), one line per
frame the controller sent (T) or received (R), channel = the logical bus:

    (0.012000) can0 001#7FFF7FF000000800 T

Timestamps are the run's clock: simulated time in lock-step (so a rerun of the same experiment
writes the same file, byte for byte) and time since start in real time. Read back with
`can.LogReader` or `canplayer`.
"""

from pathlib import Path

import can

from hil.bus.timing.medium import to_message
from hil.errors import HilError


class CanLog:
    def __init__(self, path: Path) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._writer = can.CanutilsLogWriter(str(path))
        except OSError as exc:
            raise HilError(f"cannot write the CAN log {path}: {exc}") from exc
        self.path = path
        self.frames = 0

    def record(self, bus: str, message: can.Message, time_s: float, received: bool) -> None:
        entry = to_message(message, timestamp=time_s, channel=bus, is_rx=received)
        self._writer.on_message_received(entry)
        self.frames += 1

    def close(self) -> None:
        self._writer.stop()
