"""A candump log decoded with a DBC (`hil can decode`): each line read by python-can's
`CanutilsLogReader`, each frame decoded by cantools; what does not parse or decode is counted,
never raised.

A frame shorter than its message (a 6-byte Katz MIT reply when the reply message is 8 bytes)
decodes the signals it holds and is counted as `short`. A remote frame (an RTR request) names
its message and carries no signals.
"""

import io
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import can
import cantools

from hil.errors import HilError

_LINE = re.compile(
    r"^\(\d+\.\d+\) \S+ ([0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})#(R\d?|(?:[0-9A-Fa-f]{2})*)( [TR])?$"
)
"""A candump log line: (time) channel id#data, optionally T/R (sent, received)."""


@dataclass(frozen=True)
class DecodedFrame:
    message: can.Message
    name: str
    signals: dict[str, Any]
    """Physical values (choices as their names); empty for a remote frame."""


@dataclass
class DecodeCounts:
    frames: int = 0
    decoded: int = 0
    short: int = 0
    """Decoded in part: fewer bytes than the message."""
    not_in_dbc: int = 0
    undecodable: int = 0
    malformed_lines: list[int] = field(default_factory=list)
    """Line numbers (from 1) that are not candump log lines."""

    def summary(self) -> str:
        text = (
            f"{self.frames} frames: {self.decoded} decoded ({self.short} in part), "
            f"{self.not_in_dbc} with an id not in the DBC, {self.undecodable} undecodable; "
            f"{len(self.malformed_lines)} malformed lines"
        )
        if self.malformed_lines:
            shown = ", ".join(str(n) for n in self.malformed_lines[:5])
            text += f" (line {shown}{', ...' if len(self.malformed_lines) > 5 else ''})"
        return text


def decode_log(path: Path, database: Any, counts: DecodeCounts) -> Iterator[DecodedFrame]:
    """The frames of the log at `path` that `database` decodes, in order; `counts` is updated."""
    try:
        lines = path.read_text(encoding="ascii", errors="replace").splitlines()
    except OSError as exc:
        raise HilError(f"cannot read the CAN log {path}: {exc}") from exc
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        message = _parse(line)
        if message is None:
            counts.malformed_lines.append(number)
            continue
        counts.frames += 1
        decoded = decode_frame(message, database, counts)
        if decoded is not None:
            yield decoded


def _parse(line: str) -> can.Message | None:
    if not _LINE.match(line):
        return None
    try:
        messages = list(can.CanutilsLogReader(io.StringIO(line + "\n")))
    except ValueError:
        return None
    return messages[0] if len(messages) == 1 else None


def decode_frame(message: can.Message, database: Any, counts: DecodeCounts) -> DecodedFrame | None:
    try:
        definition = database.get_message_by_frame_id(message.arbitration_id)
    except KeyError:
        counts.not_in_dbc += 1
        return None
    if message.is_remote_frame:
        counts.decoded += 1
        return DecodedFrame(message, definition.name, {})
    try:
        signals = definition.decode(bytes(message.data), allow_truncated=True)
    except cantools.errors.Error:  # DecodeError: too short, an unknown multiplexer id
        counts.undecodable += 1
        return None
    counts.decoded += 1
    counts.short += len(message.data) < definition.length
    return DecodedFrame(message, definition.name, dict(signals))


def format_frame(frame: DecodedFrame) -> str:
    """`time channel T|R name signal=value ...` (values to 6 significant digits)."""
    m = frame.message
    values = " ".join(
        f"{name}={value:.6g}" if isinstance(value, float) else f"{name}={value}"
        for name, value in frame.signals.items()
    )
    direction = "R" if m.is_rx else "T"
    request = " (remote request)" if m.is_remote_frame else ""
    return f"({m.timestamp:.6f}) {m.channel} {direction} {frame.name}{request} {values}".rstrip()
