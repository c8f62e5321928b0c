import contextlib
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame
from motor_models.protocols import odrive
from motor_models.protocols.odrive import Cmd

finite32 = st.floats(allow_nan=False, allow_infinity=False, width=32)


def test_dbc_describes_the_documented_layout() -> None:
    frame = odrive.encode(3, Cmd.SET_INPUT_TORQUE, Input_Torque=1.5)
    assert frame.arbitration_id == 3 << 5 | 0x00E
    assert frame.data == struct.pack("<f", 1.5)
    heartbeat = odrive.encode(
        1,
        Cmd.HEARTBEAT,
        Axis_Error=0x2000,
        Axis_State=8,
        Procedure_Result=0,
        Trajectory_Done_Flag=1,
    )
    assert heartbeat.data == bytes.fromhex("0020000008000100")


@given(node=st.integers(0, 0x3F), torque=finite32)
def test_input_torque_round_trips_exactly(node: int, torque: float) -> None:
    message = odrive.decode(odrive.encode(node, Cmd.SET_INPUT_TORQUE, Input_Torque=torque))
    assert (message.node_id, message.cmd) == (node, Cmd.SET_INPUT_TORQUE)
    assert message.signals["Input_Torque"] == torque


@given(pos=finite32, vel=finite32)
def test_encoder_estimates_round_trip(pos: float, vel: float) -> None:
    frame = odrive.encode(5, Cmd.GET_ENCODER_ESTIMATES, Pos_Estimate=pos, Vel_Estimate=vel)
    signals = odrive.decode(frame).signals
    assert (signals["Pos_Estimate"], signals["Vel_Estimate"]) == (pos, vel)


@given(
    state=st.integers(0, 2**32 - 1),
    control=st.integers(0, 2**32 - 1),
    mode=st.integers(0, 2**32 - 1),
)
def test_integer_messages_round_trip(state: int, control: int, mode: int) -> None:
    message = odrive.decode(odrive.encode(0, Cmd.SET_AXIS_STATE, Axis_Requested_State=state))
    assert message.signals["Axis_Requested_State"] == state
    frame = odrive.encode(0, Cmd.SET_CONTROLLER_MODE, Control_Mode=control, Input_Mode=mode)
    assert odrive.decode(frame).signals == {"Control_Mode": control, "Input_Mode": mode}


def test_rtr_request_for_encoder_estimates() -> None:
    frame = odrive.encode(2, Cmd.GET_ENCODER_ESTIMATES)
    assert frame.is_remote_frame and frame.arbitration_id == 0x049
    assert odrive.decode(frame).is_request


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (CanFrame(0x06E, struct.pack("<f", float("nan"))), "Input_Torque is not finite"),
        (CanFrame(0x06E, struct.pack("<f", float("inf"))), "Input_Torque is not finite"),
        (CanFrame(0x06E, b"\x00\x00"), "must carry 4 bytes, got 2"),
        (CanFrame(0x06E, bytes(4), is_extended_id=True), "extended id"),
        (CanFrame(0x06E, bytes(4), is_fd=True), "CAN-FD"),
        (CanFrame(0x06E, b"", is_remote_frame=True), "not a request"),
        (CanFrame(0x07F, bytes(8)), "cmd id 0x01F"),
    ],
)
def test_malformed_frames_are_named(frame: CanFrame, reason: str) -> None:
    with pytest.raises(ProtocolError, match=reason):
        odrive.decode(frame)


@given(
    ident=st.integers(0, 0x7FF),
    data=st.binary(max_size=8),
    extended=st.booleans(),
    remote=st.booleans(),
    fd=st.booleans(),
)
def test_decode_never_raises_anything_but_protocol_error(
    ident: int, data: bytes, extended: bool, remote: bool, fd: bool
) -> None:
    with contextlib.suppress(ProtocolError):
        odrive.decode(CanFrame(ident, data, extended, remote, fd))


def test_node_id_range() -> None:
    with pytest.raises(ProtocolError, match=r"node id 64 outside 0\.\.63"):
        odrive.arbitration_id(64, Cmd.HEARTBEAT)


def test_float32_precision_is_what_travels() -> None:
    message = odrive.decode(odrive.encode(0, Cmd.SET_INPUT_TORQUE, Input_Torque=0.1))
    assert message.signals["Input_Torque"] == float(np.float32(0.1))
