"""Bad frames for every decoder: a seeded generator of random and edge-case CAN frames, and the
harness that feeds them to each component and tallies what it raised. The fuzz test
(`tests/test_fuzz.py`, ~20k frames) and the benchmark (`bench/bench_fuzz.py`, 10^6) share it.

The frames: random ids (11- and 29-bit) and the ones the stack listens on (MIT master and motor
ids, ODrive node << 5 | cmd, the sensor ids), payloads of 0 to 64 bytes, FD and remote flags,
all-0x00 and all-0xFF payloads, float32 NaN / inf / huge encodings, MIT special frames, valid
encodings of every message with random values, and those with a bit flipped or a byte cut or
added.

The components: `frame_bits`; the MIT codec (`decode_reply` in both reply formats,
`decode_command`); ODrive `decode`; `decode_sensor` with the IMU assembler; the MIT and ODrive
driver firmware (`step`, with random measurements); and the controller node's MIT and ODrive
clients (`ControllerNode.receive`). A component may raise only the project's errors
(`HilError`); the firmware and the node raise nothing (they count bad frames). Besides, the
values must stay finite: decoded fields, a driver's torque, the clients' motor states, the IMU
sample; a driver's replies must be frames a bus carries and its client decodes. A broken
invariant counts as an "other" exception, like a non-project one.
"""

import math
import struct
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np

from controller.walk_run import WalkConfig
from hil.bus.timing.frame_bits import frame_bits
from hil.config.experiment import Experiment
from hil.config.wiring import Wiring
from hil.robot.node import ControllerNode
from motor_models.catalog import default_catalog
from motor_models.errors import HilError
from motor_models.firmware import DriverFirmware, JointMeasurement, make_firmware
from motor_models.frames import CanFrame
from motor_models.protocols import odrive
from motor_models.protocols.mit import MitCodec, MitCommand, MitErrorCode, MitReply, MitSpecial
from motor_models.protocols.sensors import (
    FOOT_CONTACT_ID,
    IMU_ORIENTATION_ID,
    IMU_RATE_ID,
    ContactSample,
    ImuAssembler,
    ImuOrientation,
    ImuRate,
    ImuSample,
    decode_sensor,
    encode_contact,
    encode_imu,
)
from motor_models.spec import MitProtocol, MotorSpec, OdriveProtocol

MIT_MOTOR = "RABBIT-HD50"
ODRIVE_MOTOR = "ODrive-D6374"
N_CONTACTS = 2
"""The rabbit's contact points (the sensor decoder's `n_contacts`)."""
MOTOR_IDS = (1, 2, 3, 4)
FLOAT_EDGES = (
    math.nan,
    -math.nan,
    math.inf,
    -math.inf,
    3.4028234e38,
    -3.4028234e38,
    1e-45,
    0.0,
    -0.0,
)
SIGNALLING_NAN = b"\x01\x00\xa0\x7f"
"""A float32 signalling NaN, little-endian (struct cannot make one from a Python float)."""


class FuzzViolation(Exception):
    """An invariant broken by a component that raised nothing (a NaN torque, a bad reply)."""


@dataclass
class Tally:
    """What one component did with its frames."""

    component: str
    frames: int = 0
    project_errors: int = 0
    """HilError raised (decoders), or bad frames counted (firmware, controller node)."""
    other: int = 0
    """Any other exception, or a broken invariant: must be 0."""
    seconds: float = 0.0
    first_other: str = ""

    @property
    def frames_per_s(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")


class FrameSource:
    """Random and edge-case frames from one seeded generator (the same seed, the same frames)."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)
        catalog = default_catalog()
        mit = catalog[MIT_MOTOR].protocol
        assert isinstance(mit, MitProtocol)
        self.mit = MitCodec(mit)
        self._interesting = (
            [0, *MOTOR_IDS, IMU_ORIENTATION_ID, IMU_RATE_ID, FOOT_CONTACT_ID, 0x7FF]
            + [node << 5 | cmd for node in (1, 2) for cmd in range(32)]
            + [node << 5 | int(cmd) for node in (0, 3, 0x3F) for cmd in odrive.Cmd]
        )
        self._imu_sequence = 0

    # --- pieces ------------------------------------------------------------------------------
    def _float(self) -> float:
        rng = self.rng
        if rng.random() < 0.6:
            return float(FLOAT_EDGES[rng.integers(len(FLOAT_EDGES))])
        return float(rng.normal(0.0, 10.0 ** rng.integers(-3, 6)))

    def _float_bytes(self, length: int) -> bytes:
        out = bytearray()
        while len(out) + 4 <= length:
            if self.rng.random() < 0.1:
                out += SIGNALLING_NAN
            else:
                out += struct.pack("<f", self._float())
        return bytes(out) + self._random_bytes(length - len(out))

    def _random_bytes(self, length: int) -> bytes:
        return self.rng.integers(0, 256, length, dtype=np.uint8).tobytes()

    def _length(self) -> int:
        rng = self.rng
        r = rng.random()
        if r < 0.5:
            return int((2, 6, 8, 8)[rng.integers(4)])
        if r < 0.9:
            return int(rng.integers(0, 9))
        return int(rng.integers(9, 65))

    def _fd_length(self) -> int:
        """0 to 64 bytes, and now and then more than an FD frame carries."""
        rng = self.rng
        return int(rng.integers(65, 100)) if rng.random() < 0.05 else int(rng.integers(0, 65))

    def _payload(self, length: int) -> bytes:
        kind = self.rng.integers(6)
        if kind == 0:
            return bytes(length)
        if kind == 1:
            return b"\xff" * length
        if kind == 2:
            return self._float_bytes(length)
        if kind == 3 and length > 0:  # a reply byte 0 an MIT client takes as its motor's
            motor = MOTOR_IDS[self.rng.integers(len(MOTOR_IDS))]
            return bytes([motor]) + self._random_bytes(length - 1)
        return self._random_bytes(length)

    def _valid(self) -> CanFrame:
        """A well-formed frame of some protocol, with random (sometimes edge) values."""
        rng = self.rng
        kind = rng.integers(7)
        motor = MOTOR_IDS[rng.integers(len(MOTOR_IDS))]
        if kind == 0:
            special = list(MitSpecial)[rng.integers(3)]
            return CanFrame(motor, special.frame_data)
        if kind == 1:
            values = [float(rng.normal(0, 20)) for _ in range(5)]
            return CanFrame(motor, self.mit.encode_command(MitCommand(*values)))
        if kind == 2:
            error = MitErrorCode(int(rng.integers(len(MitErrorCode))))
            reply = MitReply(
                motor,
                float(rng.normal(0, 5)),
                float(rng.normal(0, 20)),
                float(rng.normal(0, 50)),
                float(rng.uniform(0, 300)),
                error,
            )
            return CanFrame(0, self.mit.encode_reply(reply))
        if kind == 3:
            return self._odrive()
        if kind == 4:
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            self._imu_sequence = (self._imu_sequence + int(rng.integers(1, 3))) % 256
            sample = ImuSample(
                q, rng.normal(0, 30, 3), self._imu_sequence, bool(rng.random() < 0.9)
            )
            return encode_imu(sample)[int(rng.integers(2))]
        if kind == 5:
            contact = tuple(bool(b) for b in rng.integers(0, 2, N_CONTACTS))
            return encode_contact(ContactSample(contact, int(rng.integers(256))))
        return CanFrame(motor, MitSpecial.ENTER_MOTOR_MODE.frame_data)

    def _odrive(self) -> CanFrame:
        rng = self.rng
        node = int((1, 2, 0, 0x3F)[rng.integers(4)])
        cmd = list(odrive.Cmd)[rng.integers(len(odrive.Cmd))]
        if cmd is odrive.Cmd.GET_ENCODER_ESTIMATES and rng.random() < 0.5:
            return odrive.encode(node, cmd)
        message = odrive.database().get_message_by_frame_id(int(cmd))
        signals: dict[str, float] = {}
        for signal in message.signals:
            if signal.is_float:
                signals[signal.name] = float(rng.normal(0, 10.0 ** rng.integers(-2, 4)))
            else:
                bits = signal.length
                low = -(1 << (bits - 1)) if signal.is_signed else 0
                high = (1 << (bits - 1)) - 1 if signal.is_signed else (1 << bits) - 1
                low = low if signal.minimum is None else max(low, int(signal.minimum))
                high = high if signal.maximum is None else min(high, int(signal.maximum))
                if rng.random() < 0.5 and signal.name == "Axis_Requested_State":
                    signals[signal.name] = 8  # closed loop: gets the driver driving
                elif rng.random() < 0.5 and signal.name in ("Control_Mode", "Input_Mode"):
                    signals[signal.name] = 1  # torque control, passthrough
                else:
                    signals[signal.name] = int(rng.integers(low, high, endpoint=True))
        return odrive.encode(node, cmd, **signals)

    def _mutated(self, frame: CanFrame) -> CanFrame:
        rng, data = self.rng, bytearray(frame.data)
        r = rng.random()
        if r < 0.5 and data:
            i = int(rng.integers(len(data)))
            data[i] ^= 1 << int(rng.integers(8))
        elif r < 0.75 and data:
            del data[int(rng.integers(len(data))) :]
        else:
            data += self._random_bytes(int(rng.integers(1, 4)))
        return replace(frame, data=bytes(data))

    # --- frames ------------------------------------------------------------------------------
    def frame(self) -> CanFrame:
        rng = self.rng
        r = rng.random()
        if r < 0.3:
            return self._valid()
        if r < 0.45:
            return self._mutated(self._valid())
        extended = rng.random() < 0.1
        if r < 0.75:
            can_id = int(self._interesting[rng.integers(len(self._interesting))])
        else:
            can_id = int(rng.integers(0, 1 << 29 if extended else 1 << 11))
        if rng.random() < 0.01:  # beyond the id's bits: only frame_bits cares
            can_id = int(rng.integers(1 << 29, 1 << 32))
        if rng.random() < 0.1:
            return CanFrame(
                can_id, b"", extended, is_remote_frame=True, dlc=int(rng.integers(0, 16))
            )
        fd = rng.random() < 0.1
        length = self._fd_length() if fd else self._length()
        return CanFrame(can_id, self._payload(length), extended, is_fd=fd)

    def frames(self, n: int) -> Iterator[CanFrame]:
        for _ in range(n):
            yield self.frame()

    def measurement(self) -> JointMeasurement:
        rng = self.rng
        return JointMeasurement(
            float(rng.uniform(-10, 10)), float(rng.normal(0, 30)), float(rng.uniform(20, 140))
        )


# --- the components -------------------------------------------------------------------------
def _finite(values: Iterator[float] | tuple[float, ...] | list[float], what: str) -> None:
    for value in values:
        if not math.isfinite(value):
            raise FuzzViolation(f"{what} is not finite ({value})")


Check = Callable[[CanFrame], int]
"""Feeds one frame to a component; returns the project errors it counted (raises otherwise)."""


def _frame_bits() -> Check:
    def check(frame: CanFrame) -> int:
        if frame_bits(frame).total_bits <= 0:
            raise FuzzViolation(f"{frame}: no bits")
        return 0

    return check


def _mit_codecs() -> list[MitCodec]:
    protocol = default_catalog()[MIT_MOTOR].protocol
    assert isinstance(protocol, MitProtocol)
    katz = protocol.model_copy(update={"reply_format": "katz6"})
    cubemars = protocol.model_copy(update={"reply_format": "cubemars8"})
    return [MitCodec(cubemars), MitCodec(katz)]


def _mit_reply() -> Check:
    codecs = _mit_codecs()

    def check(frame: CanFrame) -> int:
        errors = 0
        for codec in codecs:
            try:
                reply = codec.decode_reply(frame.data)
            except HilError:
                errors += 1
                continue
            _finite((reply.position_rad, reply.velocity_rad_s, reply.torque_nm), "MIT reply")
        return errors

    return check


def _mit_command() -> Check:
    codec = _mit_codecs()[0]

    def check(frame: CanFrame) -> int:
        command = codec.decode_command(frame.data)
        _finite(
            (
                command.position_rad,
                command.velocity_rad_s,
                command.kp_nm_per_rad,
                command.kd_nm_s_per_rad,
                command.torque_nm,
            ),
            "MIT command",
        )
        return 0

    return check


def _odrive_decode() -> Check:
    def check(frame: CanFrame) -> int:
        message = odrive.decode(frame)
        _finite(list(message.signals.values()), f"ODrive {message.cmd.name}")
        return 0

    return check


def _sensor_decode() -> Check:
    assembler = ImuAssembler()

    def check(frame: CanFrame) -> int:
        message = decode_sensor(frame, N_CONTACTS)
        if isinstance(message, ImuOrientation | ImuRate):
            sample = assembler.push(message)
            if sample is not None:
                _finite(sample.orientation_wxyz.tolist(), "IMU orientation")
                _finite(sample.angular_velocity_rad_s.tolist(), "IMU rate")
        return 0

    return check


def _firmware(spec: MotorSpec, node_id: int, source: FrameSource) -> Check:
    """One driver stepped once per frame (1 ms apart), at random measurements; every so often
    a valid enable, so that the frames also meet a driver that drives."""
    driver = make_firmware(spec, node_id)
    clock = iter(range(1 << 62))
    enable = (
        [CanFrame(node_id, MitSpecial.ENTER_MOTOR_MODE.frame_data)]
        if isinstance(spec.protocol, MitProtocol)
        else [
            odrive.encode(node_id, odrive.Cmd.SET_CONTROLLER_MODE, Control_Mode=1, Input_Mode=1),
            odrive.encode(node_id, odrive.Cmd.SET_AXIS_STATE, Axis_Requested_State=8),
        ]
    )
    mit = _mit_codecs()[0] if isinstance(spec.protocol, MitProtocol) else None

    def check(frame: CanFrame) -> int:
        k = next(clock)
        frames = [*enable, frame] if k % 200 == 0 else [frame]
        malformed = driver.counters.malformed
        step = driver.step(k * 1e-3, source.measurement(), frames)
        _check_driver(driver, step.torque_nm, step.replies, mit)
        return driver.counters.malformed - malformed

    return check


def _check_driver(
    driver: DriverFirmware, torque_nm: float, replies: tuple[CanFrame, ...], mit: MitCodec | None
) -> None:
    if not math.isfinite(torque_nm):
        raise FuzzViolation(f"{driver.spec.name}: torque {torque_nm} not finite")
    for reply in replies:
        frame_bits(reply)  # a bus carries it
        if mit is not None:
            mit.decode_reply(reply.data)
        else:
            odrive.decode(reply)


def odrive_wiring(wiring: Wiring) -> Wiring:
    """The wiring with every actuator behind an ODrive (the same envelope, CANSimple)."""
    joints = tuple(
        replace(j, motor=j.motor.model_copy(update={"protocol": OdriveProtocol()}))
        for j in wiring.joints
    )
    return replace(wiring, joints=joints)


def _controller(wiring: Wiring, source: FrameSource) -> Check:
    node = ControllerNode(wiring, WalkConfig(), wiring.buses[0])
    buses = wiring.buses
    odrive_motors = all(isinstance(j.motor.protocol, OdriveProtocol) for j in wiring.joints)

    def check(frame: CanFrame) -> int:
        malformed = node.counters.malformed
        node.receive(buses[int(source.rng.integers(len(buses)))], frame)
        for client in node.clients:
            state = client.state
            if state is None:
                continue
            _finite((state.position_rad, state.velocity_rad_s), f"{client.joint.joint} state")
            if not odrive_motors:  # an ODrive reports no torque (NaN by design)
                _finite((state.torque_nm,), f"{client.joint.joint} torque")
        if node.imu is not None:
            _finite(node.imu.orientation_wxyz.tolist(), "IMU orientation")
            _finite(node.imu.angular_velocity_rad_s.tolist(), "IMU rate")
        return node.counters.malformed - malformed

    return check


def components(source: FrameSource) -> dict[str, Check]:
    """Every component, by name, ready to take frames."""
    catalog = default_catalog()
    wiring = Experiment().load_wiring()
    return {
        "frame_bits": _frame_bits(),
        "MIT decode_reply": _mit_reply(),
        "MIT decode_command": _mit_command(),
        "ODrive decode": _odrive_decode(),
        "sensor decode": _sensor_decode(),
        "MIT firmware": _firmware(catalog[MIT_MOTOR], 1, source),
        "ODrive firmware": _firmware(catalog[ODRIVE_MOTOR], 1, source),
        "MIT client (node)": _controller(wiring, source),
        "ODrive client (node)": _controller(odrive_wiring(wiring), source),
    }


def fuzz(frames: int, seed: int = 0) -> list[Tally]:
    """`frames` in all, split evenly between the components, each its own seeded stream
    (generated first: `seconds` is the component's time alone)."""
    checks = components(FrameSource(seed))
    each = max(1, frames // len(checks))
    tallies = []
    for i, (name, check) in enumerate(checks.items()):
        batch = list(FrameSource(seed * 1000 + i + 1).frames(each))
        tally = Tally(name, frames=len(batch))
        started = time.perf_counter()
        for frame in batch:
            try:
                tally.project_errors += check(frame)
            except HilError:
                tally.project_errors += 1
            except Exception as exc:  # what the fuzzing looks for: counted, the first kept
                tally.other += 1
                if not tally.first_other:
                    where = traceback.extract_tb(exc.__traceback__)[-1]
                    tally.first_other = (
                        f"{frame}: {type(exc).__name__}: {exc} ({where.filename}:{where.lineno})"
                    )
        tally.seconds = time.perf_counter() - started
        tallies.append(tally)
    return tallies


def table(tallies: list[Tally]) -> str:
    """component, frames, frames/s, project errors, other exceptions; then the first of each
    component's other exceptions."""
    lines = [f"{'component':<24}{'frames':>9}{'frames/s':>11}{'project errors':>16}{'other':>7}"]
    for t in tallies:
        lines.append(
            f"{t.component:<24}{t.frames:>9}{t.frames_per_s:>11.0f}{t.project_errors:>16}"
            f"{t.other:>7}"
        )
    total = sum(t.frames for t in tallies)
    lines.append(
        f"{'all':<24}{total:>9}{'':>11}{sum(t.project_errors for t in tallies):>16}"
        f"{sum(t.other for t in tallies):>7}"
    )
    lines += [f"{t.component}: first other: {t.first_other}" for t in tallies if t.other]
    return "\n".join(lines)
