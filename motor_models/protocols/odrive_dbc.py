"""ODrive CANSimple (firmware 0.6) as cantools messages, for any node id: the message set of
ODrive's official DBC (`odrive-cansimple-0.6.x.dbc`: 28 messages an axis, named
`Axis<n>_<Message>`), built with cantools' API.

Arbitration id = node_id << 5 | cmd_id; little-endian; floats are IEEE float32. Lengths are the
official DBC's, except Set_Axis_State and Set_Input_Torque: 4 bytes, the payload this project
sends (the official DBC declares 8; the signal ends at byte 4).
"""

from collections import OrderedDict
from dataclasses import dataclass

from cantools.database.can import Message, Signal
from cantools.database.conversion import BaseConversion

HOST = "Host"

AXIS_STATES = {
    0: "UNDEFINED",
    1: "IDLE",
    2: "STARTUP_SEQUENCE",
    3: "FULL_CALIBRATION_SEQUENCE",
    4: "MOTOR_CALIBRATION",
    5: "SENSORLESS_CONTROL",
    6: "ENCODER_INDEX_SEARCH",
    7: "ENCODER_OFFSET_CALIBRATION",
    8: "CLOSED_LOOP_CONTROL",
    9: "LOCKIN_SPIN",
    10: "ENCODER_DIR_FIND",
    11: "HOMING",
    12: "ENCODER_HALL_POLARITY_CALIBRATION",
    13: "ENCODER_HALL_PHASE_CALIBRATION",
    14: "ANTICOGGING_CALIBRATION",
}
CONTROL_MODES = {
    0: "VOLTAGE_CONTROL",
    1: "TORQUE_CONTROL",
    2: "VELOCITY_CONTROL",
    3: "POSITION_CONTROL",
}
INPUT_MODES = {
    0: "INACTIVE",
    1: "PASSTHROUGH",
    2: "VEL_RAMP",
    3: "POS_FILTER",
    4: "MIX_CHANNELS",
    5: "TRAP_TRAJ",
    6: "TORQUE_RAMP",
    7: "MIRROR",
    8: "TUNING",
}
REBOOT_ACTIONS = {
    0: "reboot",
    1: "save_configuration",
    2: "erase_configuration",
    3: "enter_dfu_mode",
}


@dataclass(frozen=True)
class _Sig:
    """A little-endian signal: `kind` u (unsigned, range 0 .. 2^bits − 1), s (signed, scaled)
    or f (float32)."""

    name: str
    start: int
    bits: int
    kind: str = "u"
    unit: str = ""
    scale: float = 1.0
    choices: dict[int, str] | None = None
    maximum: int | None = None
    """An unsigned signal's top value, when below 2^bits − 1 (a flag)."""


@dataclass(frozen=True)
class _Msg:
    cmd_id: int
    name: str
    length: int
    from_axis: bool
    """Sent by the ODrive (else by the host)."""
    signals: tuple[_Sig, ...] = ()


def _f(name: str, start: int, unit: str) -> _Sig:
    return _Sig(name, start, 32, "f", unit)


MESSAGES = (
    _Msg(
        0x000,
        "Get_Version",
        8,
        True,
        tuple(
            _Sig(n, 8 * i, 8)
            for i, n in enumerate(
                (
                    "Protocol_Version",
                    "Hw_Version_Major",
                    "Hw_Version_Minor",
                    "Hw_Version_Variant",
                    "Fw_Version_Major",
                    "Fw_Version_Minor",
                    "Fw_Version_Revision",
                    "Fw_Version_Unreleased",
                )
            )
        ),
    ),
    _Msg(
        0x001,
        "Heartbeat",
        8,
        True,
        (
            _Sig("Axis_Error", 0, 32),
            _Sig("Axis_State", 32, 8, choices=AXIS_STATES),
            _Sig("Procedure_Result", 40, 8),
            _Sig("Trajectory_Done_Flag", 48, 1),
        ),
    ),
    _Msg(0x002, "Estop", 0, False),
    _Msg(
        0x003, "Get_Error", 8, True, (_Sig("Active_Errors", 0, 32), _Sig("Disarm_Reason", 32, 32))
    ),
    _Msg(
        0x004,
        "RxSdo",
        8,
        False,
        (
            _Sig("Opcode", 0, 8, choices={0: "READ", 1: "WRITE"}),
            _Sig("Endpoint_ID", 8, 16),
            _Sig("Reserved", 24, 8),
            _Sig("Value", 32, 32),
        ),
    ),
    _Msg(
        0x005,
        "TxSdo",
        8,
        True,
        (
            _Sig("Reserved0", 0, 8),
            _Sig("Endpoint_ID", 8, 16),
            _Sig("Reserved1", 24, 8),
            _Sig("Value", 32, 32),
        ),
    ),
    _Msg(0x006, "Address", 8, False, (_Sig("Node_ID", 0, 8), _Sig("Serial_Number", 8, 48))),
    _Msg(
        0x007,
        "Set_Axis_State",
        4,
        False,
        (_Sig("Axis_Requested_State", 0, 32, choices=AXIS_STATES),),
    ),
    _Msg(
        0x009,
        "Get_Encoder_Estimates",
        8,
        True,
        (_f("Pos_Estimate", 0, "rev"), _f("Vel_Estimate", 32, "rev/s")),
    ),
    _Msg(
        0x00B,
        "Set_Controller_Mode",
        8,
        False,
        (
            _Sig("Control_Mode", 0, 32, choices=CONTROL_MODES),
            _Sig("Input_Mode", 32, 32, choices=INPUT_MODES),
        ),
    ),
    _Msg(
        0x00C,
        "Set_Input_Pos",
        8,
        False,
        (
            _f("Input_Pos", 0, "rev"),
            _Sig("Vel_FF", 32, 16, "s", "rev/s", 0.001),
            _Sig("Torque_FF", 48, 16, "s", "Nm", 0.001),
        ),
    ),
    _Msg(
        0x00D,
        "Set_Input_Vel",
        8,
        False,
        (_f("Input_Vel", 0, "rev/s"), _f("Input_Torque_FF", 32, "Nm")),
    ),
    _Msg(0x00E, "Set_Input_Torque", 4, False, (_f("Input_Torque", 0, "Nm"),)),
    _Msg(
        0x00F,
        "Set_Limits",
        8,
        False,
        (_f("Velocity_Limit", 0, "rev/s"), _f("Current_Limit", 32, "A")),
    ),
    _Msg(0x011, "Set_Traj_Vel_Limit", 8, False, (_f("Traj_Vel_Limit", 0, "rev/s"),)),
    _Msg(
        0x012,
        "Set_Traj_Accel_Limits",
        8,
        False,
        (_f("Traj_Accel_Limit", 0, "rev/s^2"), _f("Traj_Decel_Limit", 32, "rev/s^2")),
    ),
    _Msg(0x013, "Set_Traj_Inertia", 8, False, (_f("Traj_Inertia", 0, "Nm/(rev/s^2)"),)),
    _Msg(0x014, "Get_Iq", 8, True, (_f("Iq_Setpoint", 0, "A"), _f("Iq_Measured", 32, "A"))),
    _Msg(
        0x015,
        "Get_Temperature",
        8,
        True,
        (_f("FET_Temperature", 0, "degC"), _f("Motor_Temperature", 32, "degC")),
    ),
    _Msg(0x016, "Reboot", 1, False, (_Sig("Action", 0, 8, choices=REBOOT_ACTIONS),)),
    _Msg(
        0x017,
        "Get_Bus_Voltage_Current",
        8,
        True,
        (_f("Bus_Voltage", 0, "V"), _f("Bus_Current", 32, "A")),
    ),
    _Msg(0x018, "Clear_Errors", 1, False, (_Sig("Identify", 0, 8, maximum=1),)),
    _Msg(0x019, "Set_Absolute_Position", 8, False, (_f("Position", 0, "rev"),)),
    _Msg(0x01A, "Set_Pos_Gain", 8, False, (_f("Pos_Gain", 0, "(rev/s)/rev"),)),
    _Msg(
        0x01B,
        "Set_Vel_Gains",
        8,
        False,
        (_f("Vel_Gain", 0, "Nm/(rev/s)"), _f("Vel_Integrator_Gain", 32, "Nm/rev")),
    ),
    _Msg(
        0x01C,
        "Get_Torques",
        8,
        True,
        (_f("Torque_Target", 0, "Nm"), _f("Torque_Estimate", 32, "Nm")),
    ),
    _Msg(
        0x01D,
        "Get_Powers",
        8,
        True,
        (_f("Electrical_Power", 0, "W"), _f("Mechanical_Power", 32, "W")),
    ),
    _Msg(0x01F, "Enter_DFU_Mode", 0, False),
)


def _signal(sig: _Sig, receiver: str) -> Signal:
    is_float = sig.kind == "f"
    maximum = None
    if sig.kind == "u":
        maximum = sig.maximum if sig.maximum is not None else (1 << sig.bits) - 1
    return Signal(
        sig.name,
        sig.start,
        sig.bits,
        is_signed=sig.kind != "u",
        conversion=BaseConversion.factory(
            scale=sig.scale,
            choices=None if sig.choices is None else OrderedDict(sig.choices.items()),
            is_float=is_float,
        ),
        minimum=0 if sig.kind == "u" else None,
        maximum=maximum,
        unit=sig.unit or None,
        receivers=[receiver],
    )


def node_messages(node_id: int) -> list[Message]:
    """The 28 messages of one axis, on ids node_id << 5 | cmd_id."""
    axis = f"ODrive_Axis{node_id}"
    messages = []
    for m in MESSAGES:
        sender, receiver = (axis, HOST) if m.from_axis else (HOST, axis)
        messages.append(
            Message(
                node_id << 5 | m.cmd_id,
                f"Axis{node_id}_{m.name}",
                m.length,
                [_signal(s, receiver) for s in m.signals],
                senders=[sender],
            )
        )
    return messages
