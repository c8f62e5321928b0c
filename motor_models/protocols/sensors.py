"""CAN frames of the rig's sensor nodes (IMU, foot contact), as the DBC shipped in
`motor_models/data/sensors.dbc` lays them out, so SavvyCAN, Wireshark or `cantools monitor`
decode the same frames. The DBC is the layout's definition; the frames are packed here with
`struct` (cantools took 6-16 µs a frame, three of them a tick), and the tests hold both to the
bytes cantools gives from the DBC.

Classic CAN, 11-bit ids, little-endian signals:

    0x0A1 IMU_Orientation  8 B  q_w, q_x, q_y, q_z   int16 · 2^-15     world-from-IMU
    0x0A2 IMU_Rate         8 B  ω_x, ω_y, ω_z        int16 · 2^-9 rad/s in the IMU frame
                                B6 sequence (uint8, 255 -> 0), B7 status (bit 0 orientation valid)
    0x0B0 Foot_Contact     2 B  B0 bit i = contact point i in contact, B1 sequence (uint8)

Four int16 fill IMU_Orientation, so the sample counter lives in IMU_Rate only: each sample is
sent orientation then rate, back to back (0x0A1 also wins arbitration over 0x0A2).
`decode_sensor` decodes one frame; `ImuAssembler` pairs an orientation with the rate that
follows it into one `ImuSample`.

Encoding is pure: values outside a signal's range saturate to it (q_w = 1.0 sends 32767, i.e.
1 − 2^-15), nothing is counted. A decoded quaternion is renormalized: rounding each component
to 2^-15 leaves | |q| − 1 | up to 2^-15 ≈ 3e-5, and R(q) is a rotation only for |q| = 1 (a
non-unit q scales or skews every vector it rotates).
"""

import math
import struct
from dataclasses import dataclass
from functools import cache
from importlib import resources
from typing import Any

import cantools
import numpy as np
from numpy.typing import ArrayLike, NDArray

from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame, FrameLike

FloatArray = NDArray[np.float64]

IMU_ORIENTATION_ID = 0x0A1
IMU_RATE_ID = 0x0A2
FOOT_CONTACT_ID = 0x0B0
SENSOR_FRAME_IDS = frozenset({IMU_ORIENTATION_ID, IMU_RATE_ID, FOOT_CONTACT_ID})
"""Standard ids the sensor nodes send on; motor ids on the same bus must avoid them."""

FRAME_LENGTHS = {IMU_ORIENTATION_ID: 8, IMU_RATE_ID: 8, FOOT_CONTACT_ID: 2}
FRAME_NAMES = {
    IMU_ORIENTATION_ID: "IMU_Orientation",
    IMU_RATE_ID: "IMU_Rate",
    FOOT_CONTACT_ID: "Foot_Contact",
}

QUATERNION_SCALE = 2.0**-15
"""One code of a quaternion component."""
RATE_SCALE_RAD_S = 2.0**-9
"""One code of an angular-velocity component, rad/s (int16 covers −64 .. 64 − 2^-9 rad/s)."""
QUATERNION_NORM_TOLERANCE = 0.01
"""| |q| − 1 | allowed in a sample to encode and in a frame to decode; beyond it, not a rotation."""
SEQUENCE_MODULUS = 256
CONTACT_BITS = 8
ORIENTATION_VALID_BIT = 0x01

_ORIENTATION = struct.Struct("<4h")
"""IMU_Orientation: q_w, q_x, q_y, q_z codes."""
_RATE = struct.Struct("<3hBB")
"""IMU_Rate: ω codes, sequence, status."""
_CONTACT = struct.Struct("<BB")
"""Foot_Contact: mask, sequence."""


@cache
def database() -> Any:
    """The sensor-node DBC, parsed once."""
    with resources.as_file(resources.files("motor_models") / "data" / "sensors.dbc") as path:
        return cantools.database.load_file(str(path))


def _read_only(values: ArrayLike, shape: tuple[int], field: str) -> FloatArray:
    array = np.array(values, dtype=np.float64)
    if array.shape != shape:
        raise ProtocolError(f"{field} must have shape {shape}, got {array.shape}")
    array.flags.writeable = False
    return array


@dataclass(frozen=True, slots=True, eq=False)
class ImuSample:
    """One IMU sample: world-from-IMU orientation and angular velocity in the IMU frame."""

    orientation_wxyz: FloatArray
    """Unit quaternion (w, x, y, z), world-from-IMU; shape (4,), stored read-only. Sent even
    when `orientation_valid` is False (identity if the filter has none)."""
    angular_velocity_rad_s: FloatArray
    """ω of the IMU in the IMU frame, rad/s; shape (3,), stored read-only."""
    sequence: int
    """Sample counter 0..255; the sender adds 1 per sample (`next_sequence`)."""
    orientation_valid: bool = True

    def __post_init__(self) -> None:
        q = _read_only(self.orientation_wxyz, (4,), "ImuSample.orientation_wxyz")
        w = _read_only(self.angular_velocity_rad_s, (3,), "ImuSample.angular_velocity_rad_s")
        object.__setattr__(self, "orientation_wxyz", q)
        object.__setattr__(self, "angular_velocity_rad_s", w)


@dataclass(frozen=True, slots=True, eq=False)
class ImuOrientation:
    """A decoded IMU_Orientation frame: the first half of an `ImuSample`, with no counter."""

    orientation_wxyz: FloatArray
    """Renormalized unit quaternion (w, x, y, z), world-from-IMU; read-only."""


@dataclass(frozen=True, slots=True, eq=False)
class ImuRate:
    """A decoded IMU_Rate frame: the second half of an `ImuSample`."""

    angular_velocity_rad_s: FloatArray
    """ω in the IMU frame, rad/s; read-only."""
    sequence: int
    orientation_valid: bool


@dataclass(frozen=True, slots=True)
class ContactSample:
    """Foot contact: `contact[i]` is contact point i of the robot description."""

    contact: tuple[bool, ...]
    sequence: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "contact", tuple(bool(c) for c in self.contact))


SensorMessage = ImuOrientation | ImuRate | ContactSample


def next_sequence(sequence: int) -> int:
    """The counter of the next sample: sequence + 1 mod 256."""
    return (sequence + 1) % SEQUENCE_MODULUS


def _check_sequence(sequence: int, field: str) -> None:
    if not 0 <= sequence < SEQUENCE_MODULUS:
        raise ProtocolError(f"{field} {sequence} outside 0..{SEQUENCE_MODULUS - 1}")


def _finite(values: list[float], field: str) -> None:
    for i, value in enumerate(values):
        if not math.isfinite(value):
            raise ProtocolError(f"{field}[{i}] is not finite ({value})")


def _code(value: float, scale: float) -> int:
    """The int16 code of `value` (saturated), rounded half to even as cantools rounds it."""
    return round(min(max(value / scale, -32768.0), 32767.0))


def _check_norm(norm: float, what: str) -> None:
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise ProtocolError(
            f"{what} has norm {norm:.6g}, not a unit quaternion "
            f"(tolerance {QUATERNION_NORM_TOLERANCE})"
        )


def encode_imu(sample: ImuSample) -> tuple[CanFrame, CanFrame]:
    """(IMU_Orientation, IMU_Rate) of one sample, to be sent in that order.

    Components saturate to the int16 range; NaN/inf, a non-unit quaternion or a counter outside
    0..255 raise ProtocolError naming the field.
    """
    q = sample.orientation_wxyz.tolist()
    w = sample.angular_velocity_rad_s.tolist()
    _finite(q, "ImuSample.orientation_wxyz")
    _finite(w, "ImuSample.angular_velocity_rad_s")
    _check_norm(math.sqrt(sum(c * c for c in q)), "ImuSample.orientation_wxyz")
    _check_sequence(sample.sequence, "ImuSample.sequence")
    status = ORIENTATION_VALID_BIT if sample.orientation_valid else 0
    return (
        CanFrame(IMU_ORIENTATION_ID, _ORIENTATION.pack(*(_code(c, QUATERNION_SCALE) for c in q))),
        CanFrame(
            IMU_RATE_ID,
            _RATE.pack(*(_code(c, RATE_SCALE_RAD_S) for c in w), sample.sequence, status),
        ),
    )


def encode_contact(sample: ContactSample) -> CanFrame:
    """The Foot_Contact frame; at most 8 contact points."""
    if len(sample.contact) > CONTACT_BITS:
        raise ProtocolError(
            f"ContactSample.contact has {len(sample.contact)} points; Foot_Contact carries "
            f"at most {CONTACT_BITS}"
        )
    _check_sequence(sample.sequence, "ContactSample.sequence")
    mask = sum(1 << i for i, in_contact in enumerate(sample.contact) if in_contact)
    return CanFrame(FOOT_CONTACT_ID, _CONTACT.pack(mask, sample.sequence))


def decode_sensor(frame: FrameLike, n_contacts: int) -> SensorMessage:
    """Decode one sensor-node frame; `n_contacts` is the robot's number of contact points.

    Raises ProtocolError naming the problem (never anything else): extended id, CAN-FD, remote
    frame, an id not in SENSOR_FRAME_IDS, wrong length, reserved status bits set, a quaternion
    far from unit norm, contact bits set at or beyond `n_contacts`.
    """
    if not 0 <= n_contacts <= CONTACT_BITS:
        raise ProtocolError(f"n_contacts {n_contacts} outside 0..{CONTACT_BITS}")
    if frame.is_extended_id:
        raise ProtocolError("sensor frames use 11-bit ids; got an extended id")
    if frame.is_fd:
        raise ProtocolError("sensor frames are classic CAN; got a CAN-FD frame")
    frame_id = frame.arbitration_id
    name = FRAME_NAMES.get(frame_id)
    if name is None:
        raise ProtocolError(f"id 0x{frame_id:03X} is not a sensor frame")
    if frame.is_remote_frame:
        raise ProtocolError(f"remote frame for {name}, which the sensor nodes only send")
    data = bytes(frame.data)
    if len(data) != FRAME_LENGTHS[frame_id]:
        raise ProtocolError(f"{name} must carry {FRAME_LENGTHS[frame_id]} bytes, got {len(data)}")
    if frame_id == IMU_ORIENTATION_ID:
        q = [code * QUATERNION_SCALE for code in _ORIENTATION.unpack(data)]
        norm = math.sqrt(sum(c * c for c in q))
        _check_norm(norm, "IMU_Orientation quaternion")
        q_unit = np.array(q) / norm
        q_unit.flags.writeable = False
        return ImuOrientation(q_unit)
    if frame_id == IMU_RATE_ID:
        *w, sequence, status = _RATE.unpack(data)
        if status & ~ORIENTATION_VALID_BIT:
            raise ProtocolError(
                f"IMU_Rate status 0x{data[7]:02X} sets reserved bits (only bit 0 is defined)"
            )
        omega = np.array(w, dtype=np.float64) * RATE_SCALE_RAD_S
        omega.flags.writeable = False
        return ImuRate(omega, sequence, bool(status & ORIENTATION_VALID_BIT))
    mask, sequence = _CONTACT.unpack(data)
    if mask >> n_contacts:
        raise ProtocolError(
            f"Foot_Contact mask 0x{data[0]:02X} sets bits at or beyond n_contacts={n_contacts}"
        )
    return ContactSample(tuple(bool(mask >> i & 1) for i in range(n_contacts)), sequence)


class ImuAssembler:
    """Pairs each IMU_Orientation with the IMU_Rate that follows it into one `ImuSample`.

    `push` returns the sample when a rate completes a pair, else None. Anomalies are counted,
    not raised: an orientation replaced before its rate came (`unpaired_orientations`), a rate
    with no orientation before it (`unpaired_rates`, dropped), and a counter that did not
    advance by exactly 1 since the previous rate (`sequence_jumps`).
    """

    def __init__(self) -> None:
        self._pending: ImuOrientation | None = None
        self._last_sequence: int | None = None
        self.unpaired_orientations = 0
        self.unpaired_rates = 0
        self.sequence_jumps = 0

    def push(self, message: ImuOrientation | ImuRate) -> ImuSample | None:
        if isinstance(message, ImuOrientation):
            if self._pending is not None:
                self.unpaired_orientations += 1
            self._pending = message
            return None
        last, self._last_sequence = self._last_sequence, message.sequence
        if last is not None and message.sequence != next_sequence(last):
            self.sequence_jumps += 1
        pending, self._pending = self._pending, None
        if pending is None:
            self.unpaired_rates += 1
            return None
        return ImuSample(
            pending.orientation_wxyz,
            message.angular_velocity_rad_s,
            message.sequence,
            message.orientation_valid,
        )
