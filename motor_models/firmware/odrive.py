"""ODrive CANSimple driver firmware (0.6 behaviour, the subset this project uses).

- Axis states IDLE and CLOSED_LOOP_CONTROL (Set_Axis_State); closed loop is refused while an
  axis error is set (Clear_Errors first).
- Torque control with passthrough input (Set_Controller_Mode 1, 1); Set_Input_Torque sets the
  motor-side torque, applied at the joint as tau = gear_ratio * input_torque, then limited to
  the envelope at the measured speed.
- Watchdog: Set_Input_Torque feeds it; when it expires the axis goes IDLE with
  WATCHDOG_TIMER_EXPIRED (real ODrives disable it by default; the emulation enables it, 25 ms).
- Over-temperature: MOTOR_OVER_TEMP, axis IDLE.
- Heartbeat every heartbeat_period_ms, Get_Encoder_Estimates every encoder_period_ms and on an
  RTR request; both in motor turns.
"""

import math

import numpy as np

from motor_models.errors import ProtocolError
from motor_models.firmware.base import DriverFirmware, JointMeasurement
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols import odrive
from motor_models.protocols.odrive import AxisError, AxisState, Cmd, ControlMode, InputMode
from motor_models.spec import MotorSpec, OdriveProtocol

_ENCODER = "encoder"
_TURN_RAD = 2.0 * math.pi


class OdriveFirmware(DriverFirmware):
    def __init__(self, spec: MotorSpec, node_id: int) -> None:
        if not isinstance(spec.protocol, OdriveProtocol):
            raise TypeError(f"{spec.name} does not speak ODrive CANSimple")
        odrive.arbitration_id(node_id, Cmd.HEARTBEAT)  # validates the node id
        super().__init__(spec, node_id)
        self.settings = spec.protocol
        self.axis_state = AxisState.IDLE
        self.axis_error = AxisError.NONE
        self.control_mode = ControlMode.VOLTAGE_CONTROL
        self.input_mode = InputMode.INACTIVE
        self.input_torque_motor_nm = 0.0
        self._next_heartbeat_s = 0.0
        self._next_encoder_s = 0.0

    @property
    def active(self) -> bool:
        return self.axis_state is AxisState.CLOSED_LOOP_CONTROL

    def addressed_to_me(self, arbitration_id: int) -> bool:
        return odrive.split_id(arbitration_id)[0] == self.node_id

    def _reject(self, reason: str) -> list[str]:
        self.counters.rejected += 1
        self.counters.last_error = reason
        return []

    def _handle(self, frame: FrameLike, now_s: float, measured: JointMeasurement) -> list[str]:
        message = odrive.decode(frame)
        signals = message.signals
        if message.cmd is Cmd.GET_ENCODER_ESTIMATES:
            if not message.is_request:
                return self._reject("Get_Encoder_Estimates data frame from the host")
            return [_ENCODER]
        if message.cmd is Cmd.SET_AXIS_STATE:
            return self._request_state(int(signals["Axis_Requested_State"]), now_s)
        if message.cmd is Cmd.SET_CONTROLLER_MODE:
            control, inp = int(signals["Control_Mode"]), int(signals["Input_Mode"])
            if (control, inp) != (ControlMode.TORQUE_CONTROL, InputMode.PASSTHROUGH):
                return self._reject(f"controller mode ({control}, {inp}) not emulated; use (1, 1)")
            self.control_mode, self.input_mode = ControlMode(control), InputMode(inp)
            return []
        if message.cmd is Cmd.SET_INPUT_TORQUE:
            self.input_torque_motor_nm = signals["Input_Torque"]
            self.counters.commands += 1
            self._fed(now_s)
            return []
        if message.cmd is Cmd.CLEAR_ERRORS:
            self.axis_error = AxisError.NONE
            return []
        raise ProtocolError(f"{message.cmd.name} is sent by a driver, not to one")

    def _request_state(self, requested: int, now_s: float) -> list[str]:
        if requested == AxisState.IDLE:
            self.axis_state = AxisState.IDLE
            return []
        if requested != AxisState.CLOSED_LOOP_CONTROL:
            return self._reject(f"axis state {requested} not emulated (1 IDLE, 8 CLOSED_LOOP)")
        if self.axis_error:
            return self._reject(f"closed loop refused: axis error {self.axis_error!r}")
        self.axis_state = AxisState.CLOSED_LOOP_CONTROL
        self.input_torque_motor_nm = 0.0
        self._fed(now_s)
        return []

    def _on_timeout(self) -> None:
        self.axis_error |= AxisError.WATCHDOG_TIMER_EXPIRED
        self.axis_state = AxisState.IDLE

    def _on_fault(self) -> None:
        self.axis_error |= AxisError.MOTOR_OVER_TEMP
        self.axis_state = AxisState.IDLE

    def _law_torque_nm(self, measured: JointMeasurement) -> float:
        if self.control_mode is not ControlMode.TORQUE_CONTROL:
            return 0.0
        return self.spec.gear_ratio * self.input_torque_motor_nm

    def _replies(self, due: list[str], now_s: float, measured: JointMeasurement) -> list[CanFrame]:
        frames = []
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + self.settings.heartbeat_period_ms / 1000.0
            frames.append(
                odrive.encode(
                    self.node_id,
                    Cmd.HEARTBEAT,
                    Axis_Error=int(self.axis_error),
                    Axis_State=int(self.axis_state),
                    Procedure_Result=0,
                    Trajectory_Done_Flag=0,
                )
            )
        cyclic = now_s >= self._next_encoder_s
        if cyclic:
            self._next_encoder_s = now_s + self.settings.encoder_period_ms / 1000.0
        for _ in range(len(due) + int(cyclic)):
            frames.append(self._encoder_frame(measured))
        return frames

    def _as_reported(self, velocity_rad_s: float) -> float:
        """Vel_Estimate is float32 turns/s."""
        gear = self.spec.gear_ratio
        return float(np.float32(velocity_rad_s * gear / _TURN_RAD)) * _TURN_RAD / gear

    def _encoder_frame(self, measured: JointMeasurement) -> CanFrame:
        gear = self.spec.gear_ratio
        self._reply_velocity_rad_s = measured.velocity_rad_s
        return odrive.encode(
            self.node_id,
            Cmd.GET_ENCODER_ESTIMATES,
            Pos_Estimate=measured.position_rad * gear / _TURN_RAD,
            Vel_Estimate=measured.velocity_rad_s * gear / _TURN_RAD,
        )
