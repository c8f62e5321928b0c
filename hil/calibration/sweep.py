"""The calibration sweep, over CAN only: for each speed the dyno holds, in both directions,
command rising torques in the motoring and the braking quadrant and read the torque the
driver reports achieving. A level the driver could not reach is a saturated sample: the
envelope at that speed is what it achieved.

Safety: a speed ceiling; abort on a driver fault or silence (zero torque and exit motor mode
are sent first; nothing is written); a cool-down at zero torque and speed when the reported
winding temperature comes within `cool_margin_k` of the derating start.
"""

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil.bus.ports import BusPort
from hil.calibration.dyno import DYNO_STATUS_ID, decode_status, set_speed_frame
from hil.config.wiring import WiredJoint
from hil.errors import HilError
from hil.robot.motor_client import MitClient, MotorState
from motor_models.frames import CanFrame
from motor_models.spec import MitProtocol, MotorSpec

REPLY_TIMEOUT_S = 0.2
SETTLE_TOLERANCE_RAD_S = 0.02
HOLD_STEPS = 5
"""Commands per torque level (1 ms each); the sample averages the last three replies."""


def _require_mit(spec: MotorSpec) -> None:
    if not isinstance(spec.protocol, MitProtocol):
        raise HilError(
            f"{spec.name}: calibration speaks MIT mode; this motor speaks {spec.protocol.kind}"
        )


def with_torque_range(spec: MotorSpec, torque_range_nm: float | None) -> MotorSpec:
    """The spec with its MIT torque range set as the driver is configured for calibration (a
    range at or below the peak hides the peak: the plateau is then the range)."""
    if torque_range_nm is None:
        return spec
    _require_mit(spec)
    assert isinstance(spec.protocol, MitProtocol)
    protocol = spec.protocol.model_copy(update={"torque_max_nm": torque_range_nm})
    return spec.model_copy(update={"protocol": protocol})


class CalibrationAborted(HilError):
    """The sweep stopped on a fault, a silent driver or the speed ceiling; nothing was written."""


@dataclass(frozen=True, slots=True)
class Sample:
    speed_rad_s: float
    commanded_nm: float
    achieved_nm: float
    saturated: bool
    temperature_c: float


@dataclass
class SweepResult:
    samples: list[Sample] = field(default_factory=list)
    cool_downs: int = 0
    commands: int = 0


@dataclass(frozen=True)
class SweepPlan:
    speeds_rad_s: tuple[float, ...]
    """Magnitudes; each is run in both directions."""
    torque_levels: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    """Fractions of the protocol's torque range."""
    ceiling_rad_s: float = math.inf
    cool_margin_k: float = 5.0
    cool_to_margin_k: float = 15.0


def default_plan(
    spec: MotorSpec, n_speeds: int = 40, max_speed_rad_s: float | None = None
) -> SweepPlan:
    """Speeds up to 1.5x the datasheet's no-load speed (a unit may exceed it by 20%), under the
    protocol's velocity range and any user ceiling."""
    _require_mit(spec)
    assert isinstance(spec.protocol, MitProtocol)
    no_load = max(
        spec.envelope.positive.no_load_speed_rad_s,
        spec.envelope.negative_or_mirror.no_load_speed_rad_s,
    )
    ceiling = min(1.5 * no_load, 0.95 * spec.protocol.velocity_max_rad_s)
    if max_speed_rad_s is not None:
        ceiling = min(ceiling, max_speed_rad_s)
    speeds = tuple(float(s) for s in np.linspace(0.1 * ceiling / n_speeds, ceiling, n_speeds))
    return SweepPlan(speeds, ceiling_rad_s=ceiling)


class BenchClient:
    """The tool's side: one MIT motor (the robot side's `MitClient`, motor coordinates) and the
    dyno on one bus. `pump` lets an emulated bench in the same process handle the frames just
    sent (a no-op against hardware)."""

    def __init__(
        self, spec: MotorSpec, can_id: int, port: BusPort, pump: Callable[[], None] = lambda: None
    ) -> None:
        _require_mit(spec)
        self.spec, self.can_id, self.port, self.pump = spec, can_id, port, pump
        self.motor = MitClient(WiredJoint("bench", spec, port.name, can_id, 1, 0.0))
        self.codec = self.motor.codec
        self.sent: list[CanFrame] = []
        self.commands = 0

    def _send(self, frame: CanFrame) -> None:
        self.port.send(frame)
        self.sent.append(frame)
        self.pump()

    def _reply(self) -> MotorState:
        while True:
            message = self.port.recv(REPLY_TIMEOUT_S)
            if message is None:
                raise CalibrationAborted(
                    f"motor {self.can_id} stopped answering (no reply within {REPLY_TIMEOUT_S} s)"
                )
            if self.motor.accepts(message):
                return self.motor.handle(message)

    def command(self, torque_nm: float) -> MotorState:
        self.commands += 1
        for frame in self.motor.torque_frames(torque_nm):
            self._send(frame)
        reply = self._reply()
        if reply.error is not None:
            raise CalibrationAborted(f"driver fault {reply.error}")
        return reply

    def enter(self) -> None:
        for frame in self.motor.enable_frames():
            self._send(frame)
        self._reply()

    def safe_stop(self) -> None:
        """Zero torque, dyno to rest, exit motor mode; best effort (the driver may be gone)."""
        for frame in (
            *self.motor.torque_frames(0.0),
            set_speed_frame(0.0),
            *self.motor.disable_frames(),
        ):
            with contextlib.suppress(HilError):
                self._send(frame)

    def set_speed(self, speed_rad_s: float, max_steps: int = 5000) -> None:
        """Command the dyno and hold zero torque until it reports the speed."""
        for _ in range(max_steps):
            self._send(set_speed_frame(speed_rad_s))
            status = self._dyno_status()
            if abs(status - speed_rad_s) < SETTLE_TOLERANCE_RAD_S:
                return
            self.command(0.0)
        raise CalibrationAborted(f"the dyno did not reach {speed_rad_s:.2f} rad/s")

    def _dyno_status(self) -> float:
        while True:
            message = self.port.recv(REPLY_TIMEOUT_S)
            if message is None:
                raise CalibrationAborted("the dynamometer stopped answering")
            if message.arbitration_id == DYNO_STATUS_ID:
                return decode_status(message)[0]


def run_sweep(
    client: BenchClient, plan: SweepPlan, progress: Callable[[int, int], None] | None = None
) -> SweepResult:
    """The whole sweep; on any abort the motor is left at zero torque, out of motor mode."""
    result = SweepResult()
    torque_range = client.codec.ranges.torque_max_nm
    thermal = client.spec.thermal
    total, done = 2 * len(plan.speeds_rad_s), 0
    try:
        client.enter()
        for direction in (1.0, -1.0):
            for speed in plan.speeds_rad_s:
                if speed > plan.ceiling_rad_s:
                    raise CalibrationAborted(f"speed {speed:.2f} rad/s above the ceiling")
                omega = direction * speed
                client.set_speed(omega)
                for quadrant in (direction, -direction):  # motoring, then braking
                    for level in plan.torque_levels:
                        sample = _sample(client, omega, quadrant * level * torque_range)
                        if (
                            thermal is not None
                            and sample.temperature_c
                            >= thermal.derating_start_c - plan.cool_margin_k
                        ):
                            _cool_down(client, thermal.derating_start_c - plan.cool_to_margin_k)
                            result.cool_downs += 1
                            client.set_speed(omega)
                            sample = _sample(client, omega, quadrant * level * torque_range)
                        result.samples.append(sample)
                        if sample.saturated:
                            break
                done += 1
                if progress is not None:
                    progress(done, total)
        client.set_speed(0.0)
    finally:
        client.safe_stop()
        result.commands = client.commands
    return result


def _sample(client: BenchClient, omega: float, torque_nm: float) -> Sample:
    replies = [client.command(torque_nm) for _ in range(HOLD_STEPS)]
    achieved = float(np.mean([r.torque_nm for r in replies[-3:]]))
    step = client.codec.torque.step
    saturated = abs(achieved) < abs(torque_nm) - 2 * step
    temperature = replies[-1].temperature_c
    client.command(0.0)
    return Sample(omega, torque_nm, achieved, saturated, float(temperature or 25.0))


def _cool_down(client: BenchClient, target_c: float, max_commands: int = 2_000_000) -> None:
    client.set_speed(0.0)
    for _ in range(max_commands):
        reply = client.command(0.0)
        if reply.temperature_c is None or reply.temperature_c <= target_c:
            return
    raise CalibrationAborted(f"the winding did not cool below {target_c:.0f} °C")
