"""The controller's side of the motor protocol: one client per wired joint, in joint
coordinates (the wiring's direction and zero are applied here and nowhere else on this side).

A client builds the frames that enter and leave motor mode and that command a torque, and
decodes its motor's replies into the latest `MotorState`. The layering follows moteus: the pure
protocol (`motor_models.protocols`) → this client → the node's per-tick cycle.
"""

import math
from dataclasses import dataclass

from hil.wiring import WiredJoint, joint_to_motor_torque, motor_to_joint_position
from motor_models.errors import ConfigError, HilError, ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols.mit import MitCodec, MitCommand, MitErrorCode, MitSpecial
from motor_models.spec import MitProtocol


@dataclass(frozen=True, slots=True)
class MotorState:
    """A motor's last reply, at the joint."""

    position_rad: float
    velocity_rad_s: float
    torque_nm: float
    temperature_c: float | None
    error: str | None
    """The driver's fault, None when it reports none."""


class MitClient:
    """MIT mode: commands on the motor's id, replies on the master id with the id in byte 0."""

    def __init__(self, joint: WiredJoint, master_id: int = 0) -> None:
        if not isinstance(joint.motor.protocol, MitProtocol):
            raise ConfigError(
                f"joint {joint.joint!r}: motor {joint.motor.name} speaks "
                f"{joint.motor.protocol.kind}; the HIL controller's motor client speaks MIT mode"
            )
        self.joint = joint
        self.master_id = master_id
        self.codec = MitCodec(joint.motor.protocol)
        self.state: MotorState | None = None
        self.replies = 0

    def enable_frame(self) -> CanFrame:
        return CanFrame(self.joint.can_id, MitSpecial.ENTER_MOTOR_MODE.frame_data)

    def disable_frame(self) -> CanFrame:
        return CanFrame(self.joint.can_id, MitSpecial.EXIT_MOTOR_MODE.frame_data)

    def torque_frame(self, tau_joint_nm: float) -> CanFrame:
        """A pure feed-forward torque command (kp = kd = 0); refuses a non-finite torque."""
        if not math.isfinite(tau_joint_nm):
            raise HilError(f"joint {self.joint.joint!r}: torque command {tau_joint_nm} not finite")
        tau_motor = joint_to_motor_torque(self.joint, tau_joint_nm)
        return CanFrame(
            self.joint.can_id, self.codec.encode_command(MitCommand(torque_nm=tau_motor))
        )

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
        d = self.joint.direction
        error = None
        if reply.error_code not in (None, MitErrorCode.NONE):
            assert reply.error_code is not None
            error = reply.error_code.name.lower()
        self.state = MotorState(
            position_rad=motor_to_joint_position(self.joint, reply.position_rad),
            velocity_rad_s=d * reply.velocity_rad_s,
            torque_nm=d * reply.torque_nm,
            temperature_c=reply.temperature_c,
            error=error,
        )
        self.replies += 1
        return self.state
