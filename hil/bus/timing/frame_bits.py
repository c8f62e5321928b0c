"""Exact CAN frame lengths in bits, with dynamic bit stuffing (ISO 11898-1:2015).

Classical CAN: the frame is laid out bit by bit (SOF, identifier, RTR/SRR/IDE, r bits, DLC,
data, CRC-15), a stuff bit follows every five equal bits from SOF to the end of the CRC, and
13 fixed bits close it (CRC delimiter, ACK slot, ACK delimiter, 7 EOF, 3 intermission). A
remote frame carries no data field, whatever its DLC. The CRC is computed because its bits are
stuffed too: the length depends on it.

CAN FD: dynamic stuffing from SOF to the end of the data field; the CRC field (4-bit stuff count
and CRC-17 or CRC-21) has fixed stuff bits instead (one before it, one after every fourth bit),
so its length is fixed. With BRS, the bits from ESI to the CRC field's end go at the data
bitrate (the switch is placed on bit boundaries: a sub-bit approximation of the sample points).
"""

from dataclasses import dataclass
from functools import lru_cache

from motor_models.errors import ProtocolError
from motor_models.frames import CLASSIC_MAX_DLC, STANDARD_ID_MAX, FrameLike

EXTENDED_ID_MAX = 0x1FFFFFFF
CLASSIC_DLC_MAX = 15
"""A classic DLC field has 4 bits (9 to 15 mean 8 bytes, as in a remote frame's request)."""

CRC15_POLY = 0x4599
CLOSING_BITS = 13
"""CRC delimiter, ACK slot, ACK delimiter, end of frame (7), intermission (3)."""
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
"""CAN FD payload lengths by DLC."""


@dataclass(frozen=True, slots=True)
class FrameBits:
    """One frame's length on the wire."""

    nominal_bits: int
    """Bits sent at the nominal (arbitration) bitrate, stuff bits and intermission included."""
    data_bits: int = 0
    """CAN FD with BRS: bits sent at the data bitrate."""
    stuff_bits: int = 0

    @property
    def total_bits(self) -> int:
        return self.nominal_bits + self.data_bits

    def duration_s(self, bitrate: int, data_bitrate: int | None = None) -> float:
        """Time on the bus: nominal bits / bitrate + data-phase bits / data bitrate."""
        return self.nominal_bits / bitrate + self.data_bits / (data_bitrate or bitrate)


def _bits(value: int, width: int) -> list[int]:
    return [(value >> i) & 1 for i in range(width - 1, -1, -1)]


def crc15(bits: list[int]) -> int:
    """CAN's CRC-15 (x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1) over a bit sequence."""
    crc = 0
    for bit in bits:
        feedback = bit ^ (crc >> 14)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= CRC15_POLY
    return crc


def stuff_count(bits: list[int]) -> int:
    """Stuff bits a transmitter inserts: one after every run of five equal bits, the stuff
    bit (the complement) starting the next run."""
    count, run, last = 0, 0, -1
    for bit in bits:
        if bit == last:
            run += 1
        else:
            last, run = bit, 1
        if run == 5:
            count += 1
            last, run = 1 - bit, 1
    return count


def _arbitration_bits(can_id: int, extended: bool, rtr: int) -> list[int]:
    """SOF, identifier and the RTR/RRS, SRR and IDE bits."""
    if not extended:
        return [0, *_bits(can_id, 11), rtr, 0]
    return [0, *_bits(can_id >> 18, 11), 1, 1, *_bits(can_id & 0x3FFFF, 18), rtr]


def fd_dlc(length: int) -> int:
    """The CAN FD DLC of a payload length (a length between two steps is padded up)."""
    for dlc, size in enumerate(FD_LENGTHS):
        if length <= size:
            return dlc
    raise ProtocolError(f"CAN FD payload of {length} bytes: at most 64")


@lru_cache(maxsize=8192)
def _classic(can_id: int, extended: bool, remote: bool, dlc: int, data: bytes) -> FrameBits:
    head = _arbitration_bits(can_id, extended, int(remote))
    control = [0, *_bits(dlc, 4)] if not extended else [0, 0, *_bits(dlc, 4)]
    body = [] if remote else [b for byte in data for b in _bits(byte, 8)]
    stuffed = head + control + body
    stuffed += _bits(crc15(stuffed), 15)
    stuff = stuff_count(stuffed)
    return FrameBits(len(stuffed) + stuff + CLOSING_BITS, stuff_bits=stuff)


@lru_cache(maxsize=8192)
def _fd(can_id: int, extended: bool, brs: bool, data: bytes) -> FrameBits:
    dlc = fd_dlc(len(data))
    padded = data + bytes(FD_LENGTHS[dlc] - len(data))
    arbitration = _arbitration_bits(can_id, extended, 0)  # RRS is always dominant
    arbitration += [1, 0, int(brs)]  # FDF, res, BRS
    data_phase = [0, *_bits(dlc, 4)] + [b for byte in padded for b in _bits(byte, 8)]  # ESI..
    crc_field = 4 + (17 if len(padded) <= 16 else 21)
    fixed_stuff = 1 + crc_field // 4
    stuff = stuff_count(arbitration + data_phase)
    # the dynamic stuff bits fall where their runs end: split them between the phases
    stuff_arbitration = stuff_count(arbitration)
    fast = len(data_phase) + (stuff - stuff_arbitration) + crc_field + fixed_stuff
    slow = len(arbitration) + stuff_arbitration + CLOSING_BITS
    if brs:
        return FrameBits(slow, fast, stuff)
    return FrameBits(slow + fast, 0, stuff)


def frame_bits(frame: FrameLike) -> FrameBits:
    """The frame's exact length (an FD frame's `bitrate_switch`, python-can's BRS flag, puts
    its data phase at the data bitrate). A frame no bus could carry (an id beyond its 11 or 29
    bits, a classic payload over 8 bytes or DLC over 15, an FD payload over 64 bytes, an FD
    remote frame) is a ProtocolError naming what is wrong."""
    data = bytes(frame.data)
    can_id, extended = frame.arbitration_id, frame.is_extended_id
    id_max = EXTENDED_ID_MAX if extended else STANDARD_ID_MAX
    if not 0 <= can_id <= id_max:
        kind = "29-bit" if extended else "11-bit"
        raise ProtocolError(f"CAN id {can_id:#x} does not fit {kind} ({id_max:#x} at most)")
    if frame.is_fd:
        if frame.is_remote_frame:
            raise ProtocolError("a CAN FD frame cannot be a remote frame")
        brs = bool(getattr(frame, "bitrate_switch", False))
        return _fd(can_id, extended, brs, data)
    if len(data) > CLASSIC_MAX_DLC:
        raise ProtocolError(f"classic CAN payload of {len(data)} bytes: at most 8")
    dlc = getattr(frame, "dlc", None)
    dlc = len(data) if dlc is None or not frame.is_remote_frame else dlc
    if not 0 <= dlc <= CLASSIC_DLC_MAX:
        raise ProtocolError(f"classic CAN DLC {dlc}: 0 to {CLASSIC_DLC_MAX}")
    return _classic(can_id, extended, frame.is_remote_frame, dlc, data)
