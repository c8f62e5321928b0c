"""MIT-mode driver firmware (Katz motorcontrol; CubeMars AK series behaviour).

- REST mode after power-up: commands are decoded and answered but drive nothing.
- Enter / exit motor mode and set-zero special frames; set-zero takes the current angle as zero.
- Law, run every step on the latest command and the current measurement:
      tau = kp (p_des - theta) + kd (v_des - omega) + tau_ff
  then limited to ±T_max of the protocol and to the envelope at the measured speed.
- 25 ms without a command in motor mode zeroes the command (kp = kd = tau_ff = 0), as the Katz
  firmware does (1000 loops × 25 µs); the next command resumes.
- Every accepted frame, special frames included, is answered by exactly one state reply on the
  master id; malformed frames are counted and not answered.
"""

from motor_models.errors import ProtocolError
from motor_models.firmware.base import DriverFirmware, JointMeasurement
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols.mit import (
    COMMAND_LENGTH,
    MitCodec,
    MitCommand,
    MitErrorCode,
    MitReply,
    MitSpecial,
    parse_special,
)
from motor_models.spec import MitProtocol, MotorSpec

_STATE_REPLY = "state"


class MitFirmware(DriverFirmware):
    def __init__(self, spec: MotorSpec, node_id: int, master_id: int = 0) -> None:
        if not isinstance(spec.protocol, MitProtocol):
            raise TypeError(f"{spec.name} does not speak MIT mode")
        super().__init__(spec, node_id)
        self.codec = MitCodec(spec.protocol)
        self.master_id = master_id
        self.motor_mode = False
        self.zero_offset_rad = 0.0
        self.command = MitCommand()

    @property
    def active(self) -> bool:
        return self.motor_mode

    def addressed_to_me(self, arbitration_id: int) -> bool:
        return arbitration_id == self.node_id

    def _handle(self, frame: FrameLike, now_s: float, measured: JointMeasurement) -> list[str]:
        if frame.is_extended_id:
            raise ProtocolError("extended (29-bit) id; MIT mode uses 11-bit ids")
        if frame.is_remote_frame:
            raise ProtocolError("remote (RTR) frame; MIT mode has no requests")
        if frame.is_fd:
            raise ProtocolError("CAN-FD frame where classic CAN is expected")
        if len(frame.data) != COMMAND_LENGTH:
            raise ProtocolError(f"wrong length {len(frame.data)}, MIT frames carry 8 bytes")
        special = parse_special(frame.data)
        if special is MitSpecial.ENTER_MOTOR_MODE:
            self.motor_mode = True
            self.command = MitCommand()
            self._fed(now_s)
        elif special is MitSpecial.EXIT_MOTOR_MODE:
            self.motor_mode = False
            self.command = MitCommand()
        elif special is MitSpecial.SET_ZERO:
            self.zero_offset_rad = measured.position_rad
        else:
            self.command = self.codec.decode_command(frame.data)
            self.counters.commands += 1
            self._fed(now_s)
        return [_STATE_REPLY]

    def _on_timeout(self) -> None:
        self.command = MitCommand()

    def _on_fault(self) -> None:
        """The Katz firmware keeps motor mode; the torque is zero while the fault lasts."""

    def _protocol_torque_limit_nm(self) -> float:
        return self.codec.ranges.torque_max_nm

    def _law_torque_nm(self, measured: JointMeasurement) -> float:
        c = self.command
        theta = measured.position_rad - self.zero_offset_rad
        return (
            c.kp_nm_per_rad * (c.position_rad - theta)
            + c.kd_nm_s_per_rad * (c.velocity_rad_s - measured.velocity_rad_s)
            + c.torque_nm
        )

    def _replies(self, due: list[str], now_s: float, measured: JointMeasurement) -> list[CanFrame]:
        if not due:
            return []
        error = MitErrorCode.OVER_TEMPERATURE if self.fault else MitErrorCode.NONE
        reply = MitReply(
            self.node_id,
            measured.position_rad - self.zero_offset_rad,
            measured.velocity_rad_s,
            self.torque_nm,
            measured.temperature_c,
            error,
        )
        frame = CanFrame(self.master_id, self.codec.encode_reply(reply))
        self._reply_velocity_rad_s = measured.velocity_rad_s
        return [frame] * len(due)

    def _as_reported(self, velocity_rad_s: float) -> float:
        velocity = self.codec.velocity
        return velocity.decode(velocity.encode(velocity_rad_s))
