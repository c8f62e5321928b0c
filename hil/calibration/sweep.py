"""The calibration sweep, over CAN only: for each speed the dyno holds, in both directions,
a tare (zero torque: the transducer reads its zero and the friction), then rising torques in the
motoring and the braking quadrant, reading the driver's reply and the dyno's torque transducer.
A level the driver could not reach is a saturated sample: the envelope at that speed is what it
delivered (the transducer's reading, friction added back by the fit).

Noise: the sweep first holds zero torque at its first speed for `noise_readings` readings; their
spread σ sets how many readings each sample averages, n = (σ / reading_target_nm)², within
[min_readings, max_readings] (an ideal transducer: the minimum).

The plan comes from the datasheet (`default_plan`): a driver torque range above any unit's
peak (`calibration_torque_range`), a quarter of the speeds on the plateau and the rest across
where a unit's voltage line can be (its knee and no-load speed ±20% off the datasheet's).
Should a direction's sweep still put fewer than `MIN_LINE_POINTS` + 2 samples on the line (a
knee close to the no-load speed), `refine_speeds` more are swept between the last speed on
the plateau and the first at zero torque, where every one is on the line.

Safety: a speed ceiling; abort on a driver fault or silence (zero torque and exit motor mode
are sent first; nothing is written); a cool-down at zero torque and speed when the reported
winding temperature comes within `cool_margin_k` of the derating start (then the sample is
taken again).
"""

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hil.bus.ports import BusPort
from hil.calibration.fit import MIN_LINE_POINTS
from hil.calibration.limits import LINE_RANGE, motoring_limits, on_voltage_line, plateau_peak
from hil.calibration.sample import Sample
from hil.config.wiring import WiredJoint
from hil.errors import HilError
from hil.robot.motor_client import MitClient, MotorState
from motor_models.frames import CanFrame
from motor_models.protocols.dyno import STATUS_ID, decode_status, set_speed_frame
from motor_models.spec import MitProtocol, MotorSpec

REPLY_TIMEOUT_S = 0.2
SETTLE_TOLERANCE_RAD_S = 0.02
SETTLE_FRACTION = 0.02
"""The dyno is at speed within 0.02 rad/s + 2% of the setpoint (its ripple is inside that) ..."""
SETTLE_READINGS = 10
"""... for this many readings in a row (1 ms each: its ramp has ended)."""
UNIT_SPREAD = 0.2
"""How far a unit's envelope may be off its datasheet, per parameter (the plan covers it)."""
RANGE_MARGIN = 1.5
"""The calibration torque range over the datasheet's largest limit: above a +20% unit's."""
READING_TARGET = 0.003
"""Spread wanted of one sample's mean, as a fraction of the datasheet peak."""


def _require_mit(spec: MotorSpec) -> None:
    if not isinstance(spec.protocol, MitProtocol):
        raise HilError(
            f"{spec.name} speaks {spec.protocol.kind}: hil calibrate drives MIT-mode motors only "
            "(torque commands and replies in MIT frames); it cannot calibrate this motor"
        )


def calibration_torque_range(spec: MotorSpec) -> float:
    """The MIT torque range the driver is set to for calibration: the protocol's, or 1.5x the
    datasheet's largest peak or braking limit (rounded up to a whole N·m) where that is more;
    a range at or below a unit's peak would hide its peak."""
    _require_mit(spec)
    assert isinstance(spec.protocol, MitProtocol)
    envelope = spec.envelope
    largest = max(d.braking_limit_nm for d in (envelope.positive, envelope.negative_or_mirror))
    return max(spec.protocol.torque_max_nm, float(math.ceil(RANGE_MARGIN * largest)))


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


@dataclass
class SweepResult:
    samples: list[Sample] = field(default_factory=list)
    """Torque levels held, in the sweep's order."""
    tares: list[Sample] = field(default_factory=list)
    """Zero torque at each speed: the transducer's zero and the friction."""
    noise_nm: float = 0.0
    """The spread of one transducer reading, measured at the start."""
    readings: int = 0
    """Readings each sample averages (from `noise_nm`)."""
    cool_downs: int = 0
    commands: int = 0
    """Motor commands sent (1 ms each on the bench: the sweep's duration, cool-downs included)."""
    refined: int = 0
    """Speeds added where too few samples fell on the voltage line (both directions)."""
    max_temperature_c: float = 0.0


@dataclass(frozen=True)
class SweepPlan:
    speeds_rad_s: tuple[float, ...]
    """Magnitudes; each is run in both directions."""
    torque_levels: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    """Fractions of the protocol's torque range."""
    ceiling_rad_s: float = math.inf
    cool_margin_k: float = 5.0
    cool_to_margin_k: float = 15.0
    refine_speeds: int = 8
    """Speeds added per direction where too few samples fell on the voltage line (0: none)."""
    reading_target_nm: float = 0.0
    """The spread wanted of one sample's mean; 0: `min_readings` whatever the noise."""
    min_readings: int = 4
    max_readings: int = 48
    noise_readings: int = 64

    def readings_for(self, noise_nm: float) -> int:
        """n = (σ / target)², within [min_readings, max_readings]."""
        if self.reading_target_nm <= 0:
            return self.min_readings
        wanted = math.ceil((noise_nm / self.reading_target_nm) ** 2)
        return min(max(wanted, self.min_readings), self.max_readings)


def default_plan(
    spec: MotorSpec, n_speeds: int = 40, max_speed_rad_s: float | None = None
) -> SweepPlan:
    """Speeds from the datasheet: a quarter (at least 2) up to 0.8x the knee, the plateau; the
    rest from there to 1.2x the no-load speed, where a unit's voltage line can be. Under a
    ceiling of 1.5x the no-load speed, the protocol's velocity range and `max_speed_rad_s`.
    Each sample's mean is wanted within `READING_TARGET` of the datasheet's lower peak."""
    _require_mit(spec)
    assert isinstance(spec.protocol, MitProtocol)
    if n_speeds < 4:
        raise HilError(f"--speeds {n_speeds}: at least 4 speeds per direction")
    directions = (spec.envelope.positive, spec.envelope.negative_or_mirror)
    no_load = max(d.no_load_speed_rad_s for d in directions)
    knee = min(d.knee_speed_rad_s for d in directions)
    ceiling = min(1.5 * no_load, 0.95 * spec.protocol.velocity_max_rad_s)
    if max_speed_rad_s is not None:
        ceiling = min(ceiling, max_speed_rad_s)
    top = min((1.0 + UNIT_SPREAD) * no_load, ceiling)
    line_from = min((1.0 - UNIT_SPREAD) * knee, 0.5 * top)
    n_plateau = max(2, n_speeds // 4)
    plateau = np.linspace(0.0, line_from, n_plateau + 1)[1:]
    line = np.linspace(line_from, top, n_speeds - n_plateau + 1)[1:]
    speeds = tuple(float(s) for s in np.concatenate([plateau, line]))
    target_nm = READING_TARGET * min(d.peak_torque_nm for d in directions)
    return SweepPlan(speeds, ceiling_rad_s=ceiling, reading_target_nm=target_nm)


def refinement(samples: list[Sample], sign: float, plan: SweepPlan) -> tuple[float, ...]:
    """Speeds to add to one direction's sweep: none if its samples already put
    `MIN_LINE_POINTS` + 2 on the voltage line (or the plateau is not seen yet); else
    `plan.refine_speeds` evenly between the last speed on the plateau and the first at zero
    torque (the top speed swept if none), all of them on the line. Judged on the driver's
    replies (exact where it saturates; the transducer's noise would blur the plateau's edge)."""
    speed, torque = motoring_limits(samples, sign, lambda s: s.reply_nm)
    if plan.refine_speeds == 0 or not torque.size:
        return ()
    peak = plateau_peak(torque)
    if on_voltage_line(torque, peak).sum() > MIN_LINE_POINTS + 1:
        return ()
    on_plateau = speed[torque >= LINE_RANGE[1] * peak]
    low = float(on_plateau.max()) if on_plateau.size else 0.0
    at_zero = speed[(speed > low) & (torque <= LINE_RANGE[0] * peak)]
    high = float(at_zero.min()) if at_zero.size else float(speed.max())
    if high <= low:
        return ()
    inside = np.linspace(low, high, plan.refine_speeds + 2)[1:-1]
    return tuple(float(s) for s in inside if s <= plan.ceiling_rad_s)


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
        self.speed_set_rad_s = 0.0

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
        """Command the dyno and hold zero torque until it reports the speed, `SETTLE_READINGS`
        readings in a row."""
        self.speed_set_rad_s = speed_rad_s
        tolerance = SETTLE_TOLERANCE_RAD_S + SETTLE_FRACTION * abs(speed_rad_s)
        in_band = 0
        for _ in range(max_steps):
            self.command(0.0)
            speed, _ = self.read_dyno()
            in_band = in_band + 1 if abs(speed - speed_rad_s) < tolerance else 0
            if in_band >= SETTLE_READINGS:
                return
        raise CalibrationAborted(f"the dyno did not reach {speed_rad_s:.2f} rad/s")

    def read_dyno(self) -> tuple[float, float]:
        """(measured speed rad/s, transducer torque N·m): the dyno's status, asked for by
        repeating its setpoint."""
        self._send(set_speed_frame(self.speed_set_rad_s))
        while True:
            message = self.port.recv(REPLY_TIMEOUT_S)
            if message is None:
                raise CalibrationAborted("the dynamometer stopped answering")
            if message.arbitration_id == STATUS_ID:
                return decode_status(message)


def run_sweep(
    client: BenchClient, plan: SweepPlan, progress: Callable[[int, int], None] | None = None
) -> SweepResult:
    """The whole sweep; on any abort the motor is left at zero torque, out of motor mode."""
    result = SweepResult()
    total, done = plan_length(plan), 0
    try:
        client.enter()
        result.noise_nm = _measure_noise(client, plan)
        result.readings = plan.readings_for(result.noise_nm)
        for direction in (1.0, -1.0):
            for speed in plan.speeds_rad_s:
                _sweep_speed(client, plan, direction * speed, result)
                done += 1
                if progress is not None:
                    progress(done, total)
            extra = refinement(result.samples, direction, plan)
            for speed in extra:
                _sweep_speed(client, plan, direction * speed, result)
                done += 1
                if progress is not None:
                    progress(done, total)
            result.refined += len(extra)
            done += plan.refine_speeds - len(extra)
            if progress is not None:
                progress(done, total)
        client.set_speed(0.0)
    finally:
        client.safe_stop()
        result.commands = client.commands
    return result


def plan_length(plan: SweepPlan) -> int:
    """Speeds a sweep runs at most, both directions, refinement included (for progress)."""
    return 2 * (len(plan.speeds_rad_s) + plan.refine_speeds)


def _measure_noise(client: BenchClient, plan: SweepPlan) -> float:
    """σ of the transducer at zero torque, at the first speed (at rest a cogging torque would
    read as a constant)."""
    client.set_speed(plan.speeds_rad_s[0])
    readings = []
    for _ in range(plan.noise_readings):
        client.command(0.0)
        readings.append(client.read_dyno()[1])
    return float(np.std(readings, ddof=1))


def _sweep_speed(client: BenchClient, plan: SweepPlan, omega: float, result: SweepResult) -> None:
    """At one speed: a tare, then rising torques in the motoring quadrant, then the braking
    one, each up to the first saturated level."""
    if abs(omega) > plan.ceiling_rad_s:
        raise CalibrationAborted(f"speed {abs(omega):.2f} rad/s above the ceiling")
    torque_range = client.codec.ranges.torque_max_nm
    direction = math.copysign(1.0, omega)
    client.set_speed(omega)
    result.tares.append(_cool_sample(client, plan, omega, 0.0, result))
    for quadrant in (direction, -direction):  # motoring, then braking
        for level in plan.torque_levels:
            sample = _cool_sample(client, plan, omega, quadrant * level * torque_range, result)
            result.samples.append(sample)
            if sample.saturated:
                break


def _cool_sample(
    client: BenchClient, plan: SweepPlan, omega: float, torque_nm: float, result: SweepResult
) -> Sample:
    """A sample; taken again after a cool-down if the winding came near the derating start."""
    sample = _sample(client, torque_nm, result.readings)
    thermal = client.spec.thermal
    if (
        thermal is not None
        and sample.temperature_c >= thermal.derating_start_c - plan.cool_margin_k
    ):
        _cool_down(client, thermal.derating_start_c - plan.cool_to_margin_k)
        result.cool_downs += 1
        client.set_speed(omega)
        sample = _sample(client, torque_nm, result.readings)
    result.max_temperature_c = max(result.max_temperature_c, sample.temperature_c)
    return sample


def _sample(client: BenchClient, torque_nm: float, readings: int) -> Sample:
    """`readings` commands of `torque_nm`, each followed by a dyno reading; then zero torque."""
    replies, speeds, shafts = [], [], []
    for _ in range(readings):
        replies.append(client.command(torque_nm))
        speed, shaft = client.read_dyno()
        speeds.append(speed)
        shafts.append(shaft)
    reply_nm = float(np.mean([r.torque_nm for r in replies]))
    sent_nm = client.codec.torque.decode(client.codec.torque.encode(torque_nm))
    saturated = abs(reply_nm) < abs(sent_nm) - 2 * client.codec.torque.step
    temperature = max(r.temperature_c or 25.0 for r in replies)
    client.command(0.0)
    return Sample(
        float(np.mean(speeds)),
        sent_nm,
        float(np.mean(shafts)),
        reply_nm,
        saturated,
        float(temperature),
        readings,
    )


def _cool_down(client: BenchClient, target_c: float, max_commands: int = 2_000_000) -> None:
    client.set_speed(0.0)
    for _ in range(max_commands):
        reply = client.command(0.0)
        if reply.temperature_c is None or reply.temperature_c <= target_c:
            return
    raise CalibrationAborted(f"the winding did not cool below {target_c:.0f} °C")
