"""The calibration bench's dynamometer frames (classic CAN, little-endian float32), as cantools
messages: the bench encodes and decodes them with these, and `hil can dbc` writes them out.

    Dyno_Set_Speed  0x0C0  4 bytes  Speed_Setpoint, rad/s (at the joint)
    Dyno_Status     0x0C1  8 bytes  Speed_Measured, rad/s | Shaft_Torque, N·m
                                    (sent in answer to each Dyno_Set_Speed)
"""

from functools import cache
from typing import Any

from cantools.database.can import Message, Signal
from cantools.database.conversion import BaseConversion

from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols.dbc_database import database_of

SET_SPEED_ID = 0x0C0
STATUS_ID = 0x0C1
BENCH, DYNO = "Bench", "Dyno"


def _float32(name: str, start: int, unit: str, receiver: str) -> Signal:
    return Signal(
        name,
        start,
        32,
        is_signed=True,
        conversion=BaseConversion.factory(is_float=True),
        unit=unit,
        receivers=[receiver],
    )


def messages() -> list[Message]:
    return [
        Message(
            SET_SPEED_ID,
            "Dyno_Set_Speed",
            4,
            [_float32("Speed_Setpoint", 0, "rad/s", DYNO)],
            senders=[BENCH],
        ),
        Message(
            STATUS_ID,
            "Dyno_Status",
            8,
            [
                _float32("Speed_Measured", 0, "rad/s", BENCH),
                _float32("Shaft_Torque", 32, "Nm", BENCH),
            ],
            senders=[DYNO],
        ),
    ]


@cache
def database() -> Any:
    return database_of(messages())


def set_speed_frame(speed_rad_s: float) -> CanFrame:
    data = (
        database()
        .get_message_by_frame_id(SET_SPEED_ID)
        .encode({"Speed_Setpoint": speed_rad_s}, scaling=False)
    )
    return CanFrame(SET_SPEED_ID, bytes(data))


def status_frame(speed_rad_s: float, torque_nm: float) -> CanFrame:
    data = (
        database()
        .get_message_by_frame_id(STATUS_ID)
        .encode({"Speed_Measured": speed_rad_s, "Shaft_Torque": torque_nm}, scaling=False)
    )
    return CanFrame(STATUS_ID, bytes(data))


def _decode(frame: FrameLike, frame_id: int) -> dict[str, float]:
    message = database().get_message_by_frame_id(frame_id)
    if frame.arbitration_id != frame_id or len(frame.data) != message.length:
        raise ProtocolError(
            f"not a {message.name} frame: id 0x{frame.arbitration_id:03X}, "
            f"{len(frame.data)} bytes (want 0x{frame_id:03X}, {message.length})"
        )
    values = message.decode(bytes(frame.data), decode_choices=False, scaling=False)
    return {name: float(value) for name, value in values.items()}


def decode_set_speed(frame: FrameLike) -> float:
    """The speed setpoint (rad/s) of a Dyno_Set_Speed frame."""
    return _decode(frame, SET_SPEED_ID)["Speed_Setpoint"]


def decode_status(frame: FrameLike) -> tuple[float, float]:
    """(measured speed rad/s, shaft torque N·m) of a Dyno_Status frame."""
    values = _decode(frame, STATUS_ID)
    return values["Speed_Measured"], values["Shaft_Torque"]
