"""The telemetry wire format (version 1): one compact little-endian binary message per Zenoh
sample, decodable from this table by a client in any language (`docs/telemetry.md`).

    header  magic "HT" (2 bytes) | version u8 | type id u8 | sequence u64 | time_ns i64
            | sim_time_s f64                                                      (28 bytes)
    body    the type's fields in table order:
              f8        float64
              u1, u4    uint8, uint32
              f8[], u1[], u4[]   count u16, then count values
              str       length u16, then UTF-8 bytes

`sequence` counts the messages of one key from 0 (a receiver sees a gap as a jump);
`time_ns` is the publisher's wall clock (Unix ns) at publishing, for latency; `sim_time_s` is
the run's clock. Keys: `<prefix>/<robot>/<subsystem>/<signal>`; a type that both nodes publish
(events) gets the node's role appended, `<prefix>/<robot>/events/log/<role>`, so that each key
has one publisher and one sequence.
"""

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from motor_models.errors import ProtocolError

MAGIC = b"HT"
VERSION = 1
HEADER = struct.Struct("<2sBBQqd")
_COUNT = struct.Struct("<H")
_SCALARS: dict[str, struct.Struct] = {
    "f8": struct.Struct("<d"),
    "u1": struct.Struct("<B"),
    "u4": struct.Struct("<I"),
}
_ARRAYS: dict[str, np.dtype[Any]] = {
    "f8[]": np.dtype("<f8"),
    "u1[]": np.dtype("u1"),
    "u4[]": np.dtype("<u4"),
}
Kind = Literal["f8", "u1", "u4", "f8[]", "u1[]", "u4[]", "str"]


class TelemetryError(ProtocolError):
    """A payload that is not a telemetry message of a known version and type."""


@dataclass(frozen=True, slots=True)
class Field:
    name: str
    kind: Kind
    unit: str = ""
    doc: str = ""


@dataclass(frozen=True, slots=True)
class MessageType:
    type_id: int
    subsystem: str
    signal: str
    fields: tuple[Field, ...]
    doc: str
    per_node: bool = False
    """Published by both nodes: one key per node (its role appended), each its own sequence."""

    @property
    def name(self) -> str:
        return f"{self.subsystem}/{self.signal}"

    @property
    def encoding_schema(self) -> str:
        """What a sample's Zenoh encoding names: `application/octet-stream;hil-telemetry/v1/
        joints/command` (the wire format's version and this type)."""
        return f"hil-telemetry/v{VERSION}/{self.name}"

    def key(self, prefix: str, robot: str, role: str) -> str:
        """The key the node `role` publishes this type on."""
        key = f"{prefix}/{robot}/{self.subsystem}/{self.signal}"
        return f"{key}/{role}" if self.per_node else key


F = Field
JOINTS = MessageType(
    1,
    "joints",
    "command",
    (
        F("position_rad", "f8[]", "rad", "measured joint angles (motor replies), actuated order"),
        F("velocity_rad_s", "f8[]", "rad/s", "measured joint speeds"),
        F("torque_command_nm", "f8[]", "N·m", "commanded joint torques"),
        F("torque_lower_nm", "f8[]", "N·m", "envelope lower bound at the measured speed"),
        F("torque_upper_nm", "f8[]", "N·m", "envelope upper bound at the measured speed"),
    ),
    "controller: what it measured and commanded this tick",
)
CONTROLLER = MessageType(
    2,
    "controller",
    "qp",
    (
        F("outputs", "f8[]", "m, rad", "actual outputs (com height, pitch, swing x, swing z)"),
        F("desired", "f8[]", "m, rad", "desired outputs"),
        F("clf_value", "f8", "", "V of the CLF-QP (NaN for the TSC-QP or while standing)"),
        F("relaxation", "f8", "", "δ of the relaxed CLF-QP (NaN otherwise)"),
        F("qp_ok", "u1", "", "1: solved, 0: fallback torque"),
        F("qp_iterations", "u4", "", "solver iterations"),
        F("qp_solve_s", "f8", "s", "QP build + solve time"),
        F("tick_s", "f8", "s", "estimation + planning + QP time"),
    ),
    "controller: the QP of this tick (standing ticks carry NaN outputs and qp_ok 1)",
)
GAIT = MessageType(
    3,
    "gait",
    "state",
    (
        F("phase", "f8", "", "step phase s in [0, 1+] (0 while standing)"),
        F("stance", "u1", "", "0 left, 1 right, 255 standing (held)"),
        F("step_target_m", "f8", "m", "H-LIP step length target"),
        F("speed_command_m_s", "f8", "m/s", "ramped commanded speed"),
    ),
    "controller: the gait planner",
)
DRIVERS = MessageType(
    4,
    "drivers",
    "state",
    (
        F("torque_applied_nm", "f8[]", "N·m", "joint torques the drivers applied (limited)"),
        F("temperature_c", "f8[]", "°C", "winding temperatures"),
        F("active", "u1[]", "", "1: in motor mode / closed loop"),
        F("clipped", "u4[]", "", "steps whose torque the driver limited, since start"),
        F("timeouts", "u4[]", "", "command timeouts since start"),
        F("faults", "u4[]", "", "faults since start"),
    ),
    "rig: the emulated drivers",
)
GROUND_TRUTH = MessageType(
    5,
    "ground_truth",
    "state",
    (
        F("base_position_m", "f8[]", "m", "base origin in world"),
        F("com_position_m", "f8[]", "m", "centre of mass in world"),
        F("pitch_rad", "f8", "rad", "torso (IMU frame) pitch"),
        F("foot_contact", "u1[]", "", "1: contact point i touches the ground"),
    ),
    "rig: simulator ground truth, for evaluation only",
)
BUSES = MessageType(
    6,
    "buses",
    "stats",
    (
        F("sent", "u4[]", "", "frames sent per bus, since start (bus order as in the run info)"),
        F("received", "u4[]", "", "frames received per bus, since start"),
        F("malformed", "u4", "", "frames that did not decode, since start"),
        F("unknown", "u4", "", "frames from no known node, since start"),
    ),
    "controller: its buses, 10 Hz",
)
EVENTS = MessageType(
    7,
    "events",
    "log",
    (
        F("kind", "str", "", "release | touchdown | fall | fault | qp_fallback | timeout"),
        F("detail", "str", "", "human-readable detail"),
    ),
    "rig and controller: discrete events, as they happen (one key per node)",
    per_node=True,
)
_Q_DOC = "the base, then the joints, in the robot model's (Pinocchio's) coordinates"
TRUE_CONFIGURATION = MessageType(
    8,
    "ground_truth",
    "configuration",
    (F("q", "f8[]", "m, rad", f"the plant's configuration: {_Q_DOC}"),),
    "rig: the simulator's configuration, for evaluation only (the 3D view's truth frames)",
)
ESTIMATE = MessageType(
    9,
    "estimate",
    "configuration",
    (F("q", "f8[]", "m, rad", f"the estimated configuration (leg odometry): {_Q_DOC}"),),
    "controller: its state estimate (the 3D view's estimate frames)",
)
MESSAGE_TYPES = {
    t.type_id: t
    for t in (
        JOINTS,
        CONTROLLER,
        GAIT,
        DRIVERS,
        GROUND_TRUTH,
        BUSES,
        EVENTS,
        TRUE_CONFIGURATION,
        ESTIMATE,
    )
}


@dataclass(frozen=True, slots=True)
class Telemetry:
    """A decoded message."""

    type: MessageType
    sequence: int
    time_ns: int
    sim_time_s: float
    values: dict[str, Any]


def encode(
    message_type: MessageType,
    sequence: int,
    time_ns: int,
    sim_time_s: float,
    values: Mapping[str, Any],
) -> bytes:
    parts = [HEADER.pack(MAGIC, VERSION, message_type.type_id, sequence, time_ns, sim_time_s)]
    for f in message_type.fields:
        value = values[f.name]
        if f.kind in _SCALARS:
            parts.append(_SCALARS[f.kind].pack(value))
        elif f.kind == "str":
            text = str(value).encode()
            parts += [_COUNT.pack(len(text)), text]
        else:
            array = np.asarray(value, dtype=_ARRAYS[f.kind])
            parts += [_COUNT.pack(array.size), array.tobytes()]
    return b"".join(parts)


def decode(payload: bytes) -> Telemetry:
    """Raises TelemetryError naming the problem: short, bad magic, unknown version or type,
    truncated field, trailing bytes."""
    if len(payload) < HEADER.size:
        raise TelemetryError(f"{len(payload)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, type_id, sequence, time_ns, sim_time_s = HEADER.unpack_from(payload)
    if magic != MAGIC:
        raise TelemetryError(f"magic {magic!r}, not {MAGIC!r}: not a telemetry message")
    if version != VERSION:
        raise TelemetryError(f"schema version {version}; this decoder reads version {VERSION}")
    message_type = MESSAGE_TYPES.get(type_id)
    if message_type is None:
        raise TelemetryError(f"unknown message type {type_id}")
    offset, values = HEADER.size, {}
    try:
        for f in message_type.fields:
            if f.kind in _SCALARS:
                scalar = _SCALARS[f.kind]
                values[f.name] = scalar.unpack_from(payload, offset)[0]
                offset += scalar.size
                continue
            (count,) = _COUNT.unpack_from(payload, offset)
            offset += _COUNT.size
            if f.kind == "str":
                end = offset + count
                if end > len(payload):
                    raise struct.error("string runs past the end")
                values[f.name] = payload[offset:end].decode()
            else:
                dtype = _ARRAYS[f.kind]
                end = offset + count * dtype.itemsize
                if end > len(payload):
                    raise struct.error("array runs past the end")
                values[f.name] = np.frombuffer(payload, dtype, count, offset)
            offset = end
    except (struct.error, UnicodeDecodeError) as exc:
        raise TelemetryError(f"{message_type.name}: truncated at field {f.name!r}: {exc}") from exc
    if offset != len(payload):
        raise TelemetryError(f"{message_type.name}: {len(payload) - offset} trailing bytes")
    return Telemetry(message_type, sequence, time_ns, sim_time_s, values)


def json_schema(message_type: MessageType) -> dict[str, Any]:
    """The JSON Schema of a message as the recorder writes it (MCAP `jsonschema` channels). A
    float may be null: NaN and ±inf, which JSON cannot write (`to_json_values`)."""
    number: dict[str, Any] = {"type": ["number", "null"]}
    kinds: dict[str, dict[str, Any]] = {
        "f8": number,
        "u1": {"type": "integer"},
        "u4": {"type": "integer"},
        "f8[]": {"type": "array", "items": number},
        "u1[]": {"type": "array", "items": {"type": "integer"}},
        "u4[]": {"type": "array", "items": {"type": "integer"}},
        "str": {"type": "string"},
    }
    properties: dict[str, Any] = {
        "sequence": {"type": "integer"},
        "time_ns": {"type": "integer"},
        "sim_time_s": number,
    }
    for f in message_type.fields:
        properties[f.name] = {**kinds[f.kind], "description": f"{f.doc} [{f.unit}]".strip()}
    return {
        "title": message_type.name,
        "description": message_type.doc,
        "type": "object",
        "properties": properties,
    }


def to_json_values(message: Telemetry) -> dict[str, Any]:
    """The message as plain JSON values (NaN becomes null, as JSON has no NaN)."""
    out: dict[str, Any] = {
        "sequence": message.sequence,
        "time_ns": message.time_ns,
        "sim_time_s": message.sim_time_s,
    }
    for name, value in message.values.items():
        if isinstance(value, np.ndarray):
            out[name] = [_json_number(v) for v in value.tolist()]
        else:
            out[name] = _json_number(value)
    return out


def _json_number(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
