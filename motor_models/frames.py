"""A CAN frame as the pure layers see it, with no bus attached.

`FrameLike` is structural, so `can.Message` from python-can satisfies it and the drivers can be
fed bus messages directly; the drivers themselves answer with `CanFrame`.
"""

from dataclasses import dataclass
from typing import Protocol

CLASSIC_MAX_DLC = 8
STANDARD_ID_MAX = 0x7FF


class FrameLike(Protocol):
    """What the drivers read from a frame (a subset of `can.Message`)."""

    @property
    def arbitration_id(self) -> int: ...
    @property
    def data(self) -> bytes | bytearray: ...
    @property
    def is_extended_id(self) -> bool: ...
    @property
    def is_remote_frame(self) -> bool: ...
    @property
    def is_fd(self) -> bool: ...


@dataclass(frozen=True, slots=True)
class CanFrame:
    """An immutable classic or FD CAN frame."""

    arbitration_id: int
    data: bytes = b""
    is_extended_id: bool = False
    is_remote_frame: bool = False
    is_fd: bool = False
    dlc: int | None = None
    """Data length code for remote frames (which carry no data); `len(data)` otherwise."""

    def __str__(self) -> str:
        ident = (
            f"{self.arbitration_id:08X}" if self.is_extended_id else f"{self.arbitration_id:03X}"
        )
        body = "R" if self.is_remote_frame else self.data.hex().upper()
        return f"{ident}#{body}"
