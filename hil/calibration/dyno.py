"""The emulated calibration bench: one motor's driver (the same firmware as in the walking rig)
with its output shaft coupled to a dynamometer that holds a commanded speed.

One-joint model, one 1 ms step per motor command frame (lock-step in frame time):

    ω ← ω + clip(ω_set − ω, ±a_max dt)      the dyno is a stiff speed source with an
    θ ← θ + ω dt                              acceleration limit a_max; it absorbs or
    T ← thermal(τ_applied, dt)                supplies whatever torque the motor makes

The driver sees (θ, ω, T) and limits its torque with its own (the unit's true) envelope; the
tool is never told that envelope. The dyno speaks two frames (little-endian float32, packed
with cantools from `motor_models.protocols.dyno`, which `hil can dbc` writes out):

    DYNO_SET_SPEED  0x0C0  4 bytes  speed setpoint, rad/s (at the joint)
    DYNO_STATUS     0x0C1  8 bytes  measured speed, rad/s | shaft torque, N·m
                                    (sent in answer to each DYNO_SET_SPEED)

Faults for tests: the driver stops answering after n commands, or raises a fault after n.
"""

import random
from dataclasses import dataclass

from hil.bus.ports import BusPort
from hil.errors import HilError
from motor_models.envelope import DirectionParams, EnvelopeParams
from motor_models.firmware import JointMeasurement, make_firmware
from motor_models.firmware.base import DriverFirmware
from motor_models.frames import FrameLike
from motor_models.protocols import dyno as dyno_frames
from motor_models.protocols.dyno import decode_status, set_speed_frame
from motor_models.spec import MotorSpec
from motor_models.thermal import ThermalModel

__all__ = ["DYNO_SET_SPEED_ID", "DYNO_STATUS_ID", "decode_status", "set_speed_frame"]
DYNO_SET_SPEED_ID = dyno_frames.SET_SPEED_ID
DYNO_STATUS_ID = dyno_frames.STATUS_ID
STEP_S = 0.001
ACCELERATION_RAD_S2 = 200.0


def spread_unit(spec: MotorSpec, seed: int, spread: float = 0.2) -> MotorSpec:
    """A unit of this model whose envelope differs from the datasheet: each of peak torque,
    knee and no-load speed, per direction, scaled by a factor drawn uniformly in 1 ± spread."""
    rng = random.Random(seed)

    def scaled(d: DirectionParams) -> DirectionParams:
        """Drawn again while the knee would not stay below the no-load speed (a motor whose
        datasheet knee sits near its no-load speed)."""
        for _ in range(1000):
            peak, knee, no_load = (1.0 + rng.uniform(-spread, spread) for _ in range(3))
            if d.knee_speed_rad_s * knee < 0.95 * d.no_load_speed_rad_s * no_load:
                braking = None if d.braking_torque_nm is None else d.braking_torque_nm * peak
                return DirectionParams(
                    peak_torque_nm=d.peak_torque_nm * peak,
                    knee_speed_rad_s=d.knee_speed_rad_s * knee,
                    no_load_speed_rad_s=d.no_load_speed_rad_s * no_load,
                    braking_torque_nm=braking,
                )
        raise HilError(f"{spec.name}: no ±{spread:.0%} spread keeps its knee below no-load")

    envelope = spec.envelope
    positive, negative = scaled(envelope.positive), scaled(envelope.negative_or_mirror)
    continuous = min(
        envelope.continuous_torque_nm, positive.peak_torque_nm, negative.peak_torque_nm
    )
    hidden = EnvelopeParams(positive=positive, negative=negative, continuous_torque_nm=continuous)
    return spec.model_copy(update={"envelope": hidden})


@dataclass(frozen=True)
class BenchFaults:
    stop_answering_after: int | None = None
    """The driver goes silent after this many command frames (a dead driver)."""
    fault_after: int | None = None
    """After this many command frames the winding reads above its maximum: the firmware faults
    (over-temperature) by its own logic."""


class DynoBench:
    """The bench's side of the bus: call `serve()` to handle what has arrived on its port."""

    def __init__(
        self,
        unit: MotorSpec,
        can_id: int,
        port: BusPort,
        faults: BenchFaults = BenchFaults(),
        start_temperature_c: float | None = None,
    ) -> None:
        self.unit = unit
        self.port = port
        self.faults = faults
        self.driver: DriverFirmware = make_firmware(unit, can_id)
        self.thermal = ThermalModel([unit.thermal]) if unit.thermal is not None else None
        if self.thermal is not None and start_temperature_c is not None:
            self.thermal.temperature_c[:] = start_temperature_c
        self.time_s = 0.0
        self.position_rad = 0.0
        self.speed_rad_s = 0.0
        self.speed_set_rad_s = 0.0
        self.commands = 0

    @property
    def temperature_c(self) -> float:
        return float(self.thermal.temperature_c[0]) if self.thermal is not None else 25.0

    def serve(self) -> None:
        while (message := self.port.recv(0.0)) is not None:
            if message.arbitration_id == DYNO_SET_SPEED_ID and len(message.data) == 4:
                self.speed_set_rad_s = dyno_frames.decode_set_speed(message)
                status = dyno_frames.status_frame(self.speed_rad_s, self.driver.torque_nm)
                self.port.send(status)
            elif self.driver.addressed_to_me(message.arbitration_id):
                self._motor_frame(message)

    def _motor_frame(self, frame: FrameLike) -> None:
        self.commands += 1
        faults = self.faults
        if faults.stop_answering_after is not None and self.commands > faults.stop_answering_after:
            return
        temperature = self.temperature_c
        if faults.fault_after is not None and self.commands > faults.fault_after:
            assert self.unit.thermal is not None
            temperature = self.unit.thermal.max_temperature_c + 1.0  # the firmware's own fault
        measured = JointMeasurement(self.position_rad, self.speed_rad_s, temperature)
        step = self.driver.step(self.time_s, measured, [frame])
        for reply in step.replies:
            self.port.send(reply)
        self._advance(step.torque_nm)

    def _advance(self, torque_nm: float) -> None:
        limit = ACCELERATION_RAD_S2 * STEP_S
        self.speed_rad_s += min(max(self.speed_set_rad_s - self.speed_rad_s, -limit), limit)
        self.position_rad += self.speed_rad_s * STEP_S
        if self.thermal is not None:
            self.thermal.step([torque_nm], STEP_S)
        self.time_s += STEP_S
