"""The controller's side of the motor protocol: one client per wired joint, in joint
coordinates (the wiring's direction and zero are applied here and nowhere else on this side).

A client builds the frames that enter and leave motor mode and that command a torque, and
decodes its motor's replies into the latest `MotorState`. The layering follows moteus: the pure
protocol (`motor_models.protocols`) → this client → the node's per-tick cycle. `make_client`
picks the client for the joint's protocol (MIT mode or ODrive CANSimple).
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from hil.config.wiring import WiredJoint
from motor_models.errors import ConfigError, HilError, ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.joint_frame import (
    joint_position_rad,
    joint_torque_nm,
    joint_velocity_rad_s,
    motor_torque_bounds_nm,
    motor_torque_nm,
)
from motor_models.protocols import odrive
from motor_models.protocols.mit import MitCodec, MitCommand, MitErrorCode, MitSpecial
from motor_models.protocols.odrive import AxisError, AxisState, Cmd, ControlMode, InputMode
from motor_models.spec import MitProtocol, OdriveProtocol


@dataclass(frozen=True, slots=True)
class MotorState:
    """A motor's last reply, at the joint."""

    position_rad: float
    velocity_rad_s: float
    torque_nm: float
    temperature_c: float | None
    error: str | None
    """The driver's fault, None when it reports none."""


REPORTED_TEMPERATURE_MARGIN_C = 0.5
"""A reply's temperature is a whole °C (rounded): the winding may be up to 0.5 °C hotter."""


def reported_derating(joint: WiredJoint, state: MotorState | None) -> float:
    """The fraction of its current limit the joint's driver allows at the temperature its last
    reply reported (at the hottest the rounded figure allows), the driver's own derating law
    (`motor_models.thermal`); 1 where the motor has no thermal model or reports no temperature."""
    thermal = joint.motor.thermal
    if thermal is None or state is None or state.temperature_c is None:
        return 1.0
    return thermal.derating(state.temperature_c + REPORTED_TEMPERATURE_MARGIN_C)


def _finite(joint: WiredJoint, tau_joint_nm: float) -> float:
    if not math.isfinite(tau_joint_nm):
        raise HilError(f"joint {joint.joint!r}: torque command {tau_joint_nm} not finite")
    return tau_joint_nm


class MitClient:
    """MIT mode: commands on the motor's id, replies on the master id with the id in byte 0."""

    def __init__(self, joint: WiredJoint, master_id: int = 0) -> None:
        if not isinstance(joint.motor.protocol, MitProtocol):
            raise ConfigError(f"joint {joint.joint!r}: {joint.motor.name} does not speak MIT mode")
        self.joint = joint
        self.master_id = master_id
        self.codec = MitCodec(joint.motor.protocol)
        self.state: MotorState | None = None
        self.replies = 0

    def enable_frames(self) -> list[CanFrame]:
        return [CanFrame(self.joint.can_id, MitSpecial.ENTER_MOTOR_MODE.frame_data)]

    def disable_frames(self) -> list[CanFrame]:
        return [CanFrame(self.joint.can_id, MitSpecial.EXIT_MOTOR_MODE.frame_data)]

    def torque_frames(
        self, tau_joint_nm: float, bounds_nm: tuple[float, float] | None = None
    ) -> list[CanFrame]:
        """A pure feed-forward torque command (kp = kd = 0), answered by one state reply.
        `bounds_nm`: the joint torque bounds the command was solved under; a command at one is
        sent as the torque field's code inside it, so the driver has nothing to clip."""
        tau_motor = motor_torque_nm(self.joint, _finite(self.joint, tau_joint_nm))
        bounds = None if bounds_nm is None else motor_torque_bounds_nm(self.joint, bounds_nm)
        command = MitCommand(torque_nm=tau_motor)
        return [CanFrame(self.joint.can_id, self.codec.encode_command(command, bounds))]

    def answers_tick(self, frame: FrameLike) -> bool:
        """Every reply answers the command that asked for it."""
        return True

    def accepts(self, frame: FrameLike) -> bool:
        data = frame.data
        return (
            frame.arbitration_id == self.master_id
            and len(data) > 0
            and data[0] == self.joint.can_id
        )

    def handle(self, frame: FrameLike) -> MotorState:
        """Decode one reply (raises ProtocolError naming the problem)."""
        if frame.is_extended_id or frame.is_remote_frame or frame.is_fd:
            raise ProtocolError(
                f"joint {self.joint.joint!r}: reply is not a classic 11-bit data frame"
            )
        reply = self.codec.decode_reply(frame.data)
        error = None
        if reply.error_code not in (None, MitErrorCode.NONE):
            assert reply.error_code is not None
            error = reply.error_code.name.lower()
        self.state = MotorState(
            position_rad=joint_position_rad(self.joint, reply.position_rad),
            velocity_rad_s=joint_velocity_rad_s(self.joint, reply.velocity_rad_s),
            torque_nm=joint_torque_nm(self.joint, reply.torque_nm),
            temperature_c=reply.temperature_c,
            error=error,
        )
        self.replies += 1
        return self.state


class OdriveClient:
    """ODrive CANSimple: torque control with passthrough input, closed loop to enable, idle to
    disable. Each tick sends Set_Input_Torque (motor side: τ_joint / gear) and an RTR
    Get_Encoder_Estimates, which the driver answers at once; heartbeats carry its axis error.
    The encoder reports no torque or temperature: those fields are NaN / None."""

    def __init__(self, joint: WiredJoint) -> None:
        if not isinstance(joint.motor.protocol, OdriveProtocol):
            raise ConfigError(f"joint {joint.joint!r}: {joint.motor.name} does not speak ODrive")
        self.joint = joint
        self._gear = joint.motor.gear_ratio
        self.state: MotorState | None = None
        self.replies = 0
        self._error: str | None = None

    def _request(self) -> CanFrame:
        return odrive.encode(self.joint.can_id, Cmd.GET_ENCODER_ESTIMATES)

    def enable_frames(self) -> list[CanFrame]:
        node = self.joint.can_id
        return [
            odrive.encode(
                node,
                Cmd.SET_CONTROLLER_MODE,
                Control_Mode=int(ControlMode.TORQUE_CONTROL),
                Input_Mode=int(InputMode.PASSTHROUGH),
            ),
            odrive.encode(
                node, Cmd.SET_AXIS_STATE, Axis_Requested_State=int(AxisState.CLOSED_LOOP_CONTROL)
            ),
            self._request(),
        ]

    def disable_frames(self) -> list[CanFrame]:
        return [
            odrive.encode(
                self.joint.can_id, Cmd.SET_AXIS_STATE, Axis_Requested_State=int(AxisState.IDLE)
            )
        ]

    def torque_frames(
        self, tau_joint_nm: float, bounds_nm: tuple[float, float] | None = None
    ) -> list[CanFrame]:
        """Set_Input_Torque and this tick's encoder request. `bounds_nm`: as for MIT mode; the
        float32 field can round a command at a bound past it by ~1e-7 of its value."""
        tau_shaft = motor_torque_nm(self.joint, _finite(self.joint, tau_joint_nm))
        tau_motor = tau_shaft / self._gear
        if bounds_nm is not None:
            bounds = motor_torque_bounds_nm(self.joint, bounds_nm)
            tau_motor = self._float32_within(tau_motor, bounds)
        return [
            odrive.encode(self.joint.can_id, Cmd.SET_INPUT_TORQUE, Input_Torque=tau_motor),
            self._request(),
        ]

    def _float32_within(self, tau_motor_nm: float, shaft_bounds_nm: tuple[float, float]) -> float:
        """The float32 nearest τ whose output-shaft torque (× gear, as the driver computes it)
        lies in the bounds, where one does within one float32 step."""
        lower, upper = shaft_bounds_nm
        value = np.float32(tau_motor_nm)
        if self._gear * float(value) < lower:
            value = np.nextafter(value, np.float32(np.inf))
        elif self._gear * float(value) > upper:
            value = np.nextafter(value, np.float32(-np.inf))
        return float(value)

    def accepts(self, frame: FrameLike) -> bool:
        node, cmd = odrive.split_id(frame.arbitration_id)
        return node == self.joint.can_id and cmd in (Cmd.HEARTBEAT, Cmd.GET_ENCODER_ESTIMATES)

    def answers_tick(self, frame: FrameLike) -> bool:
        """An encoder estimate is the answer to this tick's request; heartbeats are not."""
        return odrive.split_id(frame.arbitration_id)[1] == Cmd.GET_ENCODER_ESTIMATES

    def handle(self, frame: FrameLike) -> MotorState | None:
        """Decode one reply; None for a heartbeat before any estimate (no state yet)."""
        message = odrive.decode(frame)
        if message.is_request:
            raise ProtocolError(f"joint {self.joint.joint!r}: a request where a reply belongs")
        if message.cmd is Cmd.HEARTBEAT:
            error = int(message.signals["Axis_Error"])
            self._error = None if error == 0 else f"axis error {AxisError(error)!r}"
            if self.state is not None:
                self.state = dataclasses.replace(self.state, error=self._error)
            return self.state
        turn = 2.0 * math.pi / self._gear
        position = joint_position_rad(self.joint, message.signals["Pos_Estimate"] * turn)
        self.state = MotorState(
            position_rad=position,
            velocity_rad_s=joint_velocity_rad_s(self.joint, message.signals["Vel_Estimate"] * turn),
            torque_nm=math.nan,
            temperature_c=None,
            error=self._error,
        )
        self.replies += 1
        return self.state


MotorClient = MitClient | OdriveClient


def make_client(joint: WiredJoint) -> MotorClient:
    """The client for the joint's motor protocol."""
    if isinstance(joint.motor.protocol, OdriveProtocol):
        return OdriveClient(joint)
    return MitClient(joint)
