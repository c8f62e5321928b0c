"""ODrive CANSimple (firmware 0.6): the messages this project speaks, encoded and decoded with
cantools from the message set of `motor_models.protocols.odrive_dbc` (ODrive's official DBC),
which `motor_models/data/odrive_cansimple.dbc` (node 0) and `hil can dbc` (every node of a
wiring) write out, so SavvyCAN, Wireshark or `cantools monitor` decode the same frames.

Arbitration id = node_id << 5 | cmd_id (11-bit standard ids, node_id <= 0x3F). Payloads are
little-endian; positions in motor turns, velocities in turns/s, torque in motor-side N·m.
Get_Encoder_Estimates is requested with a remote (RTR) frame or sent cyclically.
"""

import math
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from functools import cache
from typing import Any

import cantools

from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols.dbc_database import database_of
from motor_models.protocols.odrive_dbc import node_messages

NODE_ID_MAX = 0x3F


class Cmd(IntEnum):
    HEARTBEAT = 0x001
    SET_AXIS_STATE = 0x007
    GET_ENCODER_ESTIMATES = 0x009
    SET_CONTROLLER_MODE = 0x00B
    SET_INPUT_TORQUE = 0x00E
    CLEAR_ERRORS = 0x018


class AxisState(IntEnum):
    UNDEFINED = 0
    IDLE = 1
    CLOSED_LOOP_CONTROL = 8


class ControlMode(IntEnum):
    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(IntEnum):
    INACTIVE = 0
    PASSTHROUGH = 1


class AxisError(IntFlag):
    """The ODrive 0.6 error bits this emulation raises."""

    NONE = 0
    MOTOR_OVER_TEMP = 0x0000_2000
    WATCHDOG_TIMER_EXPIRED = 0x0100_0000


@cache
def database() -> Any:
    """Node 0's CANSimple messages (frame id = cmd id), built once."""
    return database_of(node_messages(0))


def arbitration_id(node_id: int, cmd: Cmd) -> int:
    if not 0 <= node_id <= NODE_ID_MAX:
        raise ProtocolError(f"ODrive node id {node_id} outside 0..{NODE_ID_MAX}")
    return node_id << 5 | int(cmd)


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of a standard 11-bit id."""
    return arbitration_id >> 5, arbitration_id & 0x1F


@dataclass(frozen=True, slots=True)
class OdriveMessage:
    """A decoded CANSimple frame. `signals` is empty for a remote (RTR) request."""

    node_id: int
    cmd: Cmd
    signals: dict[str, float]
    is_request: bool = False


def encode(node_id: int, cmd: Cmd, **signals: float) -> CanFrame:
    """Encode one message; a remote request when no signals are given for a Get_* command."""
    frame_id = arbitration_id(node_id, cmd)
    message = database().get_message_by_frame_id(int(cmd))
    if not signals and cmd is Cmd.GET_ENCODER_ESTIMATES:
        return CanFrame(frame_id, b"", is_remote_frame=True, dlc=message.length)
    try:
        data = message.encode(signals, scaling=False, strict=True)
    except (KeyError, ValueError, cantools.database.errors.EncodeError) as exc:
        raise ProtocolError(f"cannot encode ODrive {cmd.name}: {exc}") from exc
    return CanFrame(frame_id, bytes(data))


def decode(frame: FrameLike) -> OdriveMessage:
    """Decode a frame; raises ProtocolError naming the problem (never anything else)."""
    if frame.is_extended_id:
        raise ProtocolError("ODrive CANSimple uses 11-bit ids; got an extended id")
    if frame.is_fd:
        raise ProtocolError("ODrive CANSimple is classic CAN; got a CAN-FD frame")
    node_id, cmd_id = split_id(frame.arbitration_id)
    if cmd_id not in Cmd._value2member_map_:
        raise ProtocolError(f"ODrive cmd id 0x{cmd_id:03X} is not one this emulation speaks")
    cmd = Cmd(cmd_id)
    message = database().get_message_by_frame_id(cmd_id)
    if frame.is_remote_frame:
        if cmd is not Cmd.GET_ENCODER_ESTIMATES:
            raise ProtocolError(f"remote frame for ODrive {cmd.name}, which is not a request")
        return OdriveMessage(node_id, cmd, {}, is_request=True)
    if len(frame.data) != message.length:
        raise ProtocolError(
            f"ODrive {cmd.name} must carry {message.length} bytes, got {len(frame.data)}"
        )
    values = message.decode(bytes(frame.data), decode_choices=False, scaling=False)
    signals = {name: float(value) for name, value in values.items()}
    for name, value in signals.items():
        if not math.isfinite(value):
            raise ProtocolError(f"ODrive {cmd.name}.{name} is not finite ({value})")
    return OdriveMessage(node_id, cmd, signals)
