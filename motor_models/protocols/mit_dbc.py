"""MIT mode as DBC messages, for outside tools (cantools, SavvyCAN, Wireshark): decode-only.

The frames are the ones `motor_models.protocols.mit` packs by hand; here each field is a
big-endian signal with the linear scale of that motor's range,

    x = u · (x_max − x_min) / (2^b − 1) + x_min,

which a DBC tool evaluates in double precision: it agrees with `MitCodec` (float32) to float32
rounding. Not for encoding: the firmware truncates in float32 where a DBC encoder rounds.

- command: one message per motor id (B0-B1 position, B2-B3 velocity, B3-B4 kp, B5-B6 kd,
  B6-B7 torque). The special frames (FF FF FF FF FF FF FF FC/FD/FE) decode as commands at the
  top of every range; the message comment names them.
- reply: one message on the master id, multiplexed on B0 (the driver id), so each motor's
  fields carry that motor's scales. 8 bytes when any motor sends the CubeMars reply (its
  temperature and error code are signals of its mux id only); a Katz reply is 6 bytes.
"""

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass

from cantools.database.can import Message, Signal
from cantools.database.conversion import BaseConversion

from motor_models.protocols.mit import (
    CUBEMARS_REPLY_LENGTH,
    KATZ_REPLY_LENGTH,
    MitErrorCode,
    MitSpecial,
)
from motor_models.spec import MitProtocol

MASTER_ID = 0
"""The id the drivers answer on (`motor_models.firmware.make_firmware`'s default)."""
HOST, DRIVER = "Host", "MIT_Driver"


@dataclass(frozen=True)
class _Field:
    """One bit field: its DBC start bit (big-endian: the field's most significant bit, in
    the DBC's byte-wise numbering 8·byte + bit) and width."""

    start: int
    bits: int


_POSITION, _VELOCITY = _Field(7, 16), _Field(23, 12)
_KP, _KD, _TORQUE = _Field(27, 12), _Field(47, 12), _Field(51, 12)
_REPLY_POSITION, _REPLY_VELOCITY, _REPLY_TORQUE = _Field(15, 16), _Field(31, 12), _Field(35, 12)
_REPLY_TEMPERATURE, _REPLY_ERROR = _Field(55, 8), _Field(63, 8)


def _scaled(
    name: str,
    field: _Field,
    x_min: float,
    x_max: float,
    unit: str,
    receiver: str,
    mux_id: int | None = None,
) -> Signal:
    """A field covering [x_min, x_max] in 2^b − 1 steps."""
    scale = (x_max - x_min) / ((1 << field.bits) - 1)
    return Signal(
        name,
        field.start,
        field.bits,
        byte_order="big_endian",
        conversion=BaseConversion.factory(scale=scale, offset=x_min),
        minimum=x_min,
        maximum=x_max,
        unit=unit,
        receivers=[receiver],
        multiplexer_ids=None if mux_id is None else [mux_id],
        multiplexer_signal=None if mux_id is None else "Driver_Id",
    )


def command_message(can_id: int, ranges: MitProtocol) -> Message:
    """The command frame of the motor listening on `can_id`."""
    p, v, t = ranges.position_max_rad, ranges.velocity_max_rad_s, ranges.torque_max_nm
    signals = [
        _scaled("P_des", _POSITION, -p, p, "rad", DRIVER),
        _scaled("V_des", _VELOCITY, -v, v, "rad/s", DRIVER),
        _scaled("Kp", _KP, 0.0, ranges.kp_max_nm_per_rad, "Nm/rad", DRIVER),
        _scaled("Kd", _KD, 0.0, ranges.kd_max_nm_s_per_rad, "Nm.s/rad", DRIVER),
        _scaled("T_ff", _TORQUE, -t, t, "Nm", DRIVER),
    ]
    specials = ", ".join(f"...{s.value:02X} {s.name.lower()}" for s in MitSpecial)
    return Message(
        can_id,
        f"MIT_Command_{can_id}",
        8,
        signals,
        comment=f"MIT-mode command to driver {can_id}. Special frames FF FF FF FF FF FF FF "
        f"then {specials}.",
        senders=[HOST],
    )


def reply_message(motors: Mapping[int, MitProtocol]) -> Message:
    """The replies of the drivers `motors` (id → ranges) on the master id, keyed on B0."""
    cubemars = any(r.reply_format == "cubemars8" for r in motors.values())
    signals = [
        Signal(
            "Driver_Id",
            7,
            8,
            byte_order="big_endian",
            is_multiplexer=True,
            receivers=[HOST],
        )
    ]
    errors = BaseConversion.factory(choices=OrderedDict((int(c), c.name) for c in MitErrorCode))
    for can_id, ranges in sorted(motors.items()):
        p, v, t = ranges.position_max_rad, ranges.velocity_max_rad_s, ranges.torque_max_nm
        signals += [
            _scaled(f"Position_{can_id}", _REPLY_POSITION, -p, p, "rad", HOST, can_id),
            _scaled(f"Velocity_{can_id}", _REPLY_VELOCITY, -v, v, "rad/s", HOST, can_id),
            _scaled(f"Torque_{can_id}", _REPLY_TORQUE, -t, t, "Nm", HOST, can_id),
        ]
        if ranges.reply_format == "cubemars8":
            signals += [
                Signal(
                    f"Temperature_{can_id}",
                    _REPLY_TEMPERATURE.start,
                    _REPLY_TEMPERATURE.bits,
                    byte_order="big_endian",
                    unit="degC",
                    receivers=[HOST],
                    multiplexer_ids=[can_id],
                    multiplexer_signal="Driver_Id",
                ),
                Signal(
                    f"Error_{can_id}",
                    _REPLY_ERROR.start,
                    _REPLY_ERROR.bits,
                    byte_order="big_endian",
                    conversion=errors,
                    receivers=[HOST],
                    multiplexer_ids=[can_id],
                    multiplexer_signal="Driver_Id",
                ),
            ]
    return Message(
        MASTER_ID,
        "MIT_Reply",
        CUBEMARS_REPLY_LENGTH if cubemars else KATZ_REPLY_LENGTH,
        signals,
        comment="MIT-mode replies of all drivers, keyed on B0 (the driver id). A Katz reply "
        "is 6 bytes (decode it with truncated frames allowed when the message is 8).",
        senders=[DRIVER],
    )
