"""What every emulated driver shares: frame filtering and counting, the command timeout, the
over-temperature fault, and the final torque limit (protocol range, then the envelope at the
measured speed, derated by the measured temperature)."""

from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass

from motor_models.envelope import TorqueEnvelope
from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.spec import MotorSpec

FAULT_CLEAR_HYSTERESIS_K = 10.0
"""An over-temperature fault clears once the winding is this far below the maximum."""
_CLIP_TOLERANCE_NM = 1e-9


@dataclass(frozen=True, slots=True)
class JointMeasurement:
    """What the driver's own sensors read: joint angle and speed, winding temperature."""

    position_rad: float
    velocity_rad_s: float
    temperature_c: float = 25.0


@dataclass(slots=True)
class DriverCounters:
    frames_received: int = 0
    """Frames addressed to this driver (valid or not)."""
    frames_ignored: int = 0
    """Frames for other nodes, which a driver on a shared bus sees and drops."""
    malformed: int = 0
    """Frames addressed here that break the protocol (length, id type, RTR, FD, NaN...)."""
    rejected: int = 0
    """Well-formed requests the driver refuses (unsupported mode, closed loop while in error)."""
    commands: int = 0
    clipped: int = 0
    """Steps whose law torque had to be limited (protocol range or envelope); the sum of:"""
    clipped_speed_changed: int = 0
    """... a torque inside the bounds at the speed the last reply carried (what the controller
    measured, to the field's resolution), outside them at the speed now."""
    clipped_over_envelope: int = 0
    """... a torque outside the bounds already at the speed of the last reply (or the winding's
    derating, which the controller does not see)."""
    timeouts: int = 0
    faults: int = 0
    replies: int = 0
    last_error: str = ""


@dataclass(frozen=True, slots=True)
class DriverStep:
    torque_nm: float
    """Torque to apply at the joint until the next step (zero-order hold)."""
    replies: tuple[CanFrame, ...]
    fault: str | None = None


class DriverFirmware(ABC):
    """One emulated driver. Subclasses implement one protocol's frames and control law."""

    def __init__(self, spec: MotorSpec, node_id: int) -> None:
        self.spec = spec
        self.node_id = node_id
        self.counters = DriverCounters()
        self.torque_nm = 0.0
        self.fault: str | None = None
        self.timed_out = False
        self._envelope = TorqueEnvelope([spec.envelope])
        self._timeout_s = spec.protocol.command_timeout_ms / 1000.0
        self._last_command_s = 0.0
        self._reply_velocity_rad_s: float | None = None
        """The measured speed the last reply encoded (a reply's encoder sets it)."""

    # --- the interface -------------------------------------------------------------------
    def step(
        self, now_s: float, measured: JointMeasurement, frames: Iterable[FrameLike] = ()
    ) -> DriverStep:
        """Handle the frames received since the last step, then compute this step's torque."""
        due: list[str] = []
        for frame in frames:
            if not self.addressed_to_me(frame.arbitration_id):
                self.counters.frames_ignored += 1
                continue
            self.counters.frames_received += 1
            try:
                due.extend(self._handle(frame, now_s, measured))
            except ProtocolError as exc:
                self.counters.malformed += 1
                self.counters.last_error = f"malformed frame {frame.arbitration_id:#x}: {exc}"
        self._check_temperature(measured)
        self._check_timeout(now_s)
        law_nm = self._law_torque_nm(measured) if self.active and self.fault is None else 0.0
        self.torque_nm = self._limit(law_nm, measured)
        replies = tuple(self._replies(due, now_s, measured))
        self.counters.replies += len(replies)
        return DriverStep(self.torque_nm, replies, self.fault)

    @property
    @abstractmethod
    def active(self) -> bool:
        """Whether the driver is in the state that drives the motor (motor mode, closed loop)."""

    def torque_bounds_nm(self, measured: JointMeasurement) -> tuple[float, float]:
        """The envelope at the measured speed and temperature, intersected with the protocol."""
        thermal = self.spec.thermal
        scale = 1.0 if thermal is None else thermal.derating(measured.temperature_c)
        lower, upper = self._envelope.joint_bounds(measured.velocity_rad_s, scale)
        limit = self._protocol_torque_limit_nm()
        return max(lower, -limit), min(upper, limit)

    # --- protocol hooks --------------------------------------------------------------------
    @abstractmethod
    def addressed_to_me(self, arbitration_id: int) -> bool: ...

    @abstractmethod
    def _handle(self, frame: FrameLike, now_s: float, measured: JointMeasurement) -> list[str]:
        """Apply one frame; return the replies it asks for (by kind). Raise ProtocolError."""

    @abstractmethod
    def _law_torque_nm(self, measured: JointMeasurement) -> float: ...

    @abstractmethod
    def _replies(
        self, due: list[str], now_s: float, measured: JointMeasurement
    ) -> list[CanFrame]: ...

    @abstractmethod
    def _on_timeout(self) -> None:
        """What the firmware does when commands stop coming (zero the command, go idle)."""

    @abstractmethod
    def _on_fault(self) -> None:
        """What the firmware does on a fault besides zeroing the torque (ODrive goes idle)."""

    def _protocol_torque_limit_nm(self) -> float:
        return float("inf")

    # --- shared mechanics ------------------------------------------------------------------
    def _fed(self, now_s: float) -> None:
        """A command arrived: restart the timeout."""
        self._last_command_s = now_s
        self.timed_out = False

    def _check_timeout(self, now_s: float) -> None:
        if self.active and not self.timed_out and now_s - self._last_command_s > self._timeout_s:
            self.timed_out = True
            self.counters.timeouts += 1
            self.counters.last_error = (
                f"no command for {self.spec.protocol.command_timeout_ms:g} ms: torque zeroed"
            )
            self._on_timeout()

    def _check_temperature(self, measured: JointMeasurement) -> None:
        if self.spec.thermal is None:
            return
        t_max = self.spec.thermal.max_temperature_c
        if self.fault is None and measured.temperature_c >= t_max:
            self.fault = "over_temperature"
            self.counters.faults += 1
            self.counters.last_error = (
                f"over-temperature: winding {measured.temperature_c:.1f} °C >= {t_max:g} °C"
            )
            self._on_fault()
        elif self.fault and measured.temperature_c < t_max - FAULT_CLEAR_HYSTERESIS_K:
            self.fault = None

    def _limit(self, law_nm: float, measured: JointMeasurement) -> float:
        lower, upper = self.torque_bounds_nm(measured)
        limited = min(max(law_nm, lower), upper)
        if abs(limited - law_nm) > _CLIP_TOLERANCE_NM:
            self.counters.clipped += 1
            if self._inside_at_reported_speed(law_nm, measured):
                self.counters.clipped_speed_changed += 1
            else:
                self.counters.clipped_over_envelope += 1
        return limited

    @property
    def reported_velocity_rad_s(self) -> float | None:
        """The speed the last reply carried, as its field decodes (None before any reply);
        quantized only when asked, i.e. on a clip, not on every reply."""
        velocity = self._reply_velocity_rad_s
        return None if velocity is None else self._as_reported(velocity)

    def _as_reported(self, velocity_rad_s: float) -> float:
        """A speed as the protocol's reply field carries it (the default: exactly)."""
        return velocity_rad_s

    def _inside_at_reported_speed(self, law_nm: float, measured: JointMeasurement) -> bool:
        reported = self.reported_velocity_rad_s
        if reported is None:
            return False
        then = JointMeasurement(measured.position_rad, reported, measured.temperature_c)
        lower, upper = self.torque_bounds_nm(then)
        return lower - _CLIP_TOLERANCE_NM <= law_nm <= upper + _CLIP_TOLERANCE_NM
