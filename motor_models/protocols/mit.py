"""MIT mode: the CAN protocol of Ben Katz's Mini Cheetah motor controller, as spoken by the
CubeMars/T-Motor AK series.

Command (8 bytes, big-endian bit fields): position 16 bit, velocity 12, kp 12, kd 12, torque 12.

    B0-B1 = p[15:0]   B2 = v[11:4]   B3 = v[3:0]<<4 | kp[11:8]   B4 = kp[7:0]
    B5 = kd[11:4]     B6 = kd[3:0]<<4 | t[11:8]     B7 = t[7:0]

Special frames: FF FF FF FF FF FF FF FC enter motor mode, ...FD exit, ...FE set zero.
Reply: B0 = driver id, B1-B2 = position 16 bit, B3 = v[11:4], B4 = v[3:0]<<4 | i[11:8],
B5 = i[7:0] (torque, 12 bit); the CubeMars 8-byte reply adds B6 = temperature (unsigned °C) and
B7 = error code. The driver listens on its id and answers on the master id (default 0).

Hand-packed rather than encoded from a DBC: the quantization truncates in float32 (a DBC rounds
in double) and the special frames overlay valid command bit patterns. For outside tools,
`motor_models.protocols.mit_dbc` describes the same frames as a decode-only DBC.
"""

from dataclasses import dataclass
from enum import Enum, IntEnum

from motor_models.errors import ProtocolError
from motor_models.protocols.quantize import Quantizer
from motor_models.spec import MitProtocol

COMMAND_LENGTH = 8
KATZ_REPLY_LENGTH = 6
CUBEMARS_REPLY_LENGTH = 8
_SPECIAL_PREFIX = b"\xff" * 7


class MitSpecial(Enum):
    """The three special frames; their last byte."""

    ENTER_MOTOR_MODE = 0xFC
    EXIT_MOTOR_MODE = 0xFD
    SET_ZERO = 0xFE

    @property
    def frame_data(self) -> bytes:
        return _SPECIAL_PREFIX + bytes([self.value])


class MitErrorCode(IntEnum):
    """B7 of the CubeMars reply."""

    NONE = 0
    OVER_TEMPERATURE = 1
    OVER_CURRENT = 2
    OVER_VOLTAGE = 3
    UNDER_VOLTAGE = 4
    ENCODER_FAULT = 5
    PHASE_IMBALANCE = 6


@dataclass(frozen=True, slots=True)
class MitCommand:
    position_rad: float = 0.0
    velocity_rad_s: float = 0.0
    kp_nm_per_rad: float = 0.0
    kd_nm_s_per_rad: float = 0.0
    torque_nm: float = 0.0


@dataclass(frozen=True, slots=True)
class MitReply:
    driver_id: int
    position_rad: float
    velocity_rad_s: float
    torque_nm: float
    temperature_c: float | None = None
    """Only in the 8-byte CubeMars reply."""
    error_code: MitErrorCode | None = None
    """Only in the 8-byte CubeMars reply; codes outside the table decode as a ProtocolError."""


def parse_special(data: bytes | bytearray) -> MitSpecial | None:
    """The special frame these bytes are, or None."""
    if len(data) != COMMAND_LENGTH or data[:7] != _SPECIAL_PREFIX:
        return None
    special: MitSpecial | None = MitSpecial._value2member_map_.get(data[7])  # type: ignore[assignment]
    return special


class MitCodec:
    """Encoder/decoder for one motor model's MIT ranges."""

    def __init__(self, ranges: MitProtocol) -> None:
        self.ranges = ranges
        p, v, t = ranges.position_max_rad, ranges.velocity_max_rad_s, ranges.torque_max_nm
        self.position = Quantizer(-p, p, 16)
        self.velocity = Quantizer(-v, v, 12)
        self.kp = Quantizer(0.0, ranges.kp_max_nm_per_rad, 12)
        self.kd = Quantizer(0.0, ranges.kd_max_nm_s_per_rad, 12)
        self.torque = Quantizer(-t, t, 12)
        self.reply_length = (
            CUBEMARS_REPLY_LENGTH if ranges.reply_format == "cubemars8" else KATZ_REPLY_LENGTH
        )

    def encode_command(
        self, command: MitCommand, torque_bounds_nm: tuple[float, float] | None = None
    ) -> bytes:
        """`torque_bounds_nm`: where the torque's code would decode outside them, the next code
        in (`Quantizer.encode_within`), so that a command at a bound arrives inside it."""
        p = self.position.encode(command.position_rad)
        v = self.velocity.encode(command.velocity_rad_s)
        kp = self.kp.encode(command.kp_nm_per_rad)
        kd = self.kd.encode(command.kd_nm_s_per_rad)
        if torque_bounds_nm is None:
            t = self.torque.encode(command.torque_nm)
        else:
            t = self.torque.encode_within(command.torque_nm, *torque_bounds_nm)
        return bytes(
            (
                p >> 8,
                p & 0xFF,
                v >> 4,
                (v & 0xF) << 4 | kp >> 8,
                kp & 0xFF,
                kd >> 4,
                (kd & 0xF) << 4 | t >> 8,
                t & 0xFF,
            )
        )

    def decode_command(self, data: bytes | bytearray) -> MitCommand:
        """Decode 8 command bytes (any 8 bytes decode; special frames are not checked here)."""
        if len(data) != COMMAND_LENGTH:
            raise ProtocolError(f"MIT command must be {COMMAND_LENGTH} bytes, got {len(data)}")
        p = data[0] << 8 | data[1]
        v = data[2] << 4 | data[3] >> 4
        kp = (data[3] & 0xF) << 8 | data[4]
        kd = data[5] << 4 | data[6] >> 4
        t = (data[6] & 0xF) << 8 | data[7]
        return MitCommand(
            self.position.decode(p),
            self.velocity.decode(v),
            self.kp.decode(kp),
            self.kd.decode(kd),
            self.torque.decode(t),
        )

    def encode_reply(self, reply: MitReply) -> bytes:
        if not 0 <= reply.driver_id <= 0xFF:
            raise ProtocolError(f"driver id {reply.driver_id} does not fit the reply's byte 0")
        p = self.position.encode(reply.position_rad)
        v = self.velocity.encode(reply.velocity_rad_s)
        t = self.torque.encode(reply.torque_nm)
        head = bytes((reply.driver_id, p >> 8, p & 0xFF, v >> 4, (v & 0xF) << 4 | t >> 8, t & 0xFF))
        if self.reply_length == KATZ_REPLY_LENGTH:
            return head
        temperature = 0 if reply.temperature_c is None else round(reply.temperature_c)
        error = MitErrorCode.NONE if reply.error_code is None else reply.error_code
        return head + bytes((min(max(temperature, 0), 0xFF), int(error)))

    def decode_reply(self, data: bytes | bytearray) -> MitReply:
        """Decode a 6-byte (Katz) or 8-byte (CubeMars) reply, whichever this motor sends."""
        if len(data) != self.reply_length:
            raise ProtocolError(
                f"MIT reply ({self.ranges.reply_format}) must be {self.reply_length} bytes, "
                f"got {len(data)}"
            )
        p = data[1] << 8 | data[2]
        v = data[3] << 4 | data[4] >> 4
        t = (data[4] & 0xF) << 8 | data[5]
        temperature: float | None = None
        error: MitErrorCode | None = None
        if self.reply_length == CUBEMARS_REPLY_LENGTH:
            temperature = float(data[6])
            if data[7] not in MitErrorCode._value2member_map_:
                raise ProtocolError(f"MIT reply error code {data[7]} is not a known code (0-6)")
            error = MitErrorCode(data[7])
        return MitReply(
            data[0],
            self.position.decode(p),
            self.velocity.decode(v),
            self.torque.decode(t),
            temperature,
            error,
        )
