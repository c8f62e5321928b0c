"""The run's frame log in candump's log format (python-can's `CanutilsLogWriter`), one line per
frame the controller sent (T) or received (R), channel = the logical bus:

    (0.012000) can0 001#7FFF7FF000000800 T

Timestamps are the run's clock: simulated time in lock-step (so a rerun of the same experiment
writes the same file, byte for byte) and time since start in real time. Read back with
`can.LogReader` or `canplayer`.

A killed run leaves a usable log: the file is written out whole lines at a time, at least every
100 ms of wall time (`FLUSH_S`; its buffer holds far more than 100 ms of frames, so it never
spills a part line), so it holds every frame up to ~100 ms before a SIGKILL. Should its last
line still be cut (the machine died mid-write), `hil telemetry repair run.log` drops it
(`trim_cut_line`): `can.LogReader` would read a cut line as a wrong frame or fail on it.
"""

import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import can

from hil.bus.timing.medium import to_message
from hil.errors import HilError

FLUSH_S = 0.1
"""The log is written out when a frame is logged this long (wall time) after the last write."""
BUFFER_BYTES = 1 << 20
"""~3 s of a 1 kHz run's frames: only `flush` writes, whole lines."""
_LINE = re.compile(rb"^\((\d+\.\d+)\) \S+ [0-9A-Fa-f]+#")


class CanLog:
    def __init__(self, path: Path) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] = path.open("w", encoding="ascii", buffering=BUFFER_BYTES)
        except OSError as exc:
            raise HilError(f"cannot write the CAN log {path}: {exc}") from exc
        self._writer = can.CanutilsLogWriter(self._file)
        self.path = path
        self.frames = 0
        self._flushed = time.monotonic()

    def record(self, bus: str, message: can.Message, time_s: float, received: bool) -> None:
        entry = to_message(message, timestamp=time_s, channel=bus, is_rx=received)
        self._writer.on_message_received(entry)
        self.frames += 1
        now = time.monotonic()
        if now - self._flushed >= FLUSH_S:
            self._file.flush()
            self._flushed = now

    def close(self) -> None:
        self._writer.stop()


@dataclass(frozen=True)
class TrimmedLog:
    frames: int
    """Complete lines kept."""
    last_s: float | None
    """The last kept frame's timestamp."""
    dropped_bytes: int
    """0: the log was complete, nothing was written."""


def trim_cut_line(path: Path, output: Path | None = None) -> TrimmedLog:
    """Drop a candump log's cut last line (one that does not end in a newline): in place (a
    temporary file renamed over it) or into `output`. A complete log is left as it is."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise HilError(f"cannot read {path}: {exc}") from exc
    if not data:  # killed before its first write
        return TrimmedLog(0, None, 0)
    if not _LINE.match(data):
        raise HilError(f"{path}: neither an MCAP recording nor a candump log")
    end = data.rfind(b"\n") + 1
    lines = data[:end].splitlines()
    last = _LINE.match(lines[-1]) if lines else None
    trimmed = TrimmedLog(len(lines), float(last.group(1)) if last else None, len(data) - end)
    if trimmed.dropped_bytes == 0:
        return trimmed
    target = output or path
    temporary = target.with_name(f".{target.name}.partial")
    try:
        temporary.write_bytes(data[:end])
        os.replace(temporary, target)
    except OSError as exc:
        raise HilError(f"cannot write {target}: {exc}") from exc
    finally:
        temporary.unlink(missing_ok=True)
    return trimmed
