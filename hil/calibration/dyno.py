"""The emulated calibration bench: one motor's driver (the same firmware as in the walking rig)
with its output shaft coupled to a dynamometer that holds a commanded speed.

One-joint model, one 1 ms step per motor command frame (lock-step in frame time):

    ω_r ← ω_r + clip(ω_set − ω_r, ±a_max dt)  the dyno is a stiff speed source with an
    ω = ω_r + ripple(t);  θ ← θ + ω dt         acceleration limit a_max and a speed ripple;
    T ← thermal(τ_em, dt)                      it absorbs or supplies whatever torque
    τ_shaft = τ_em − f(ω) − τ_cog(θ) − J dω/dt  the motor makes

The driver sees (θ, ω, T) and limits its winding torque τ_em with its own (the unit's true)
envelope, derated by its own firmware; the tool is never told that envelope. Friction, cogging,
ripple and the transducer are `bench_physics` with `BenchSettings`. The dyno speaks two frames
(little-endian float32, packed with cantools from `motor_models.protocols.dyno`, which `hil can
dbc` writes out):

    DYNO_SET_SPEED  0x0C0  4 bytes  speed setpoint, rad/s (at the joint)
    DYNO_STATUS     0x0C1  8 bytes  measured speed, rad/s | transducer reading, N·m
                                    (sent in answer to each DYNO_SET_SPEED)

Faults for tests: the driver stops answering after n commands, or raises a fault after n.
"""

import random
from dataclasses import dataclass

import numpy as np

from hil.bus.ports import BusPort
from hil.calibration.bench_physics import ActuatorLosses, SpeedRipple, Transducer
from hil.calibration.bench_settings import BenchSettings
from hil.errors import HilError
from motor_models.envelope import DirectionParams, EnvelopeParams
from motor_models.firmware import JointMeasurement, make_firmware
from motor_models.firmware.base import DriverFirmware
from motor_models.frames import FrameLike
from motor_models.protocols import dyno as dyno_frames
from motor_models.spec import MitProtocol, MotorSpec
from motor_models.thermal import ThermalModel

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
        settings: BenchSettings,
        faults: BenchFaults = BenchFaults(),
    ) -> None:
        """`unit`: the true spec, its MIT range set as the driver is for calibration."""
        self.unit = unit
        self.port = port
        self.settings = settings
        self.faults = faults
        self.driver: DriverFirmware = make_firmware(unit, can_id)
        self.thermal = ThermalModel([unit.thermal]) if unit.thermal is not None else None
        if self.thermal is not None and settings.start_temperature_c is not None:
            self.thermal.temperature_c[:] = settings.start_temperature_c
        rng = np.random.default_rng(settings.seed)
        self.losses = ActuatorLosses(unit, settings, rng)
        self.ripple = SpeedRipple(settings)
        if not isinstance(unit.protocol, MitProtocol):
            raise HilError(f"{unit.name}: the dyno bench drives MIT-mode motors only")
        full_scale_nm = settings.full_scale_nm(unit.protocol.torque_max_nm)
        self.transducer = Transducer(settings, full_scale_nm, rng)
        self._inertia_kg_m2 = unit.reflected_inertia_kg_m2
        self.time_s = 0.0
        self.position_rad = 0.0
        self.ramp_speed_rad_s = 0.0
        self.speed_rad_s = 0.0
        self.speed_set_rad_s = 0.0
        self.shaft_torque_nm = 0.0
        self.commands = 0

    @property
    def temperature_c(self) -> float:
        return float(self.thermal.temperature_c[0]) if self.thermal is not None else 25.0

    def serve(self) -> None:
        """Answer every frame that has arrived (the tool's client calls this after each send)."""
        while (message := self.port.recv(0.0)) is not None:
            self.handle(message)

    def handle(self, message: FrameLike) -> None:
        """One frame from the bus: a dyno setpoint (answered with its status) or a motor frame."""
        if message.arbitration_id == dyno_frames.SET_SPEED_ID and len(message.data) == 4:
            self.speed_set_rad_s = dyno_frames.decode_set_speed(message)
            reading_nm = self.transducer.read_nm(self.shaft_torque_nm)
            self.port.send(dyno_frames.status_frame(self.speed_rad_s, reading_nm))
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
        """One step with the driver's winding torque `torque_nm` held."""
        limit = ACCELERATION_RAD_S2 * STEP_S
        self.time_s += STEP_S
        self.ramp_speed_rad_s += min(
            max(self.speed_set_rad_s - self.ramp_speed_rad_s, -limit), limit
        )
        before_rad_s = self.speed_rad_s
        ripple = self.ripple.speed_rad_s(self.speed_set_rad_s, self.time_s)
        self.speed_rad_s = self.ramp_speed_rad_s + ripple
        self.position_rad += self.speed_rad_s * STEP_S
        acceleration_rad_s2 = (self.speed_rad_s - before_rad_s) / STEP_S
        losses = self.losses
        self.shaft_torque_nm = (
            torque_nm
            - losses.friction.torque_nm(self.speed_rad_s)
            - losses.cogging_torque_nm(self.position_rad)
            - self._inertia_kg_m2 * acceleration_rad_s2
        )
        if self.thermal is not None and self.settings.heating:
            self.thermal.step([torque_nm], STEP_S)
