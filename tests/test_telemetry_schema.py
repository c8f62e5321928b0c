"""The telemetry wire format: every message type round-trips; bad payloads are named."""

import json

import numpy as np
import pytest

from hil.telemetry.schema import (
    HEADER,
    MESSAGE_TYPES,
    TelemetryError,
    decode,
    encode,
    json_schema,
    to_json_values,
)


def _values(message_type: object) -> dict[str, object]:
    values: dict[str, object] = {}
    for f in message_type.fields:  # type: ignore[attr-defined]
        values[f.name] = {
            "f8": 1.25,
            "u1": 7,
            "u4": 70000,
            "f8[]": [0.5, -2.0, np.nan],
            "u1[]": [1, 0, 255],
            "u4[]": [1, 2, 4_000_000_000],
            "str": "touchdown ✓",
        }[f.kind]
    return values


@pytest.mark.parametrize("type_id", sorted(MESSAGE_TYPES))
def test_every_type_round_trips(type_id: int) -> None:
    message_type = MESSAGE_TYPES[type_id]
    values = _values(message_type)
    payload = encode(message_type, 41, 1_700_000_000_123_456_789, 3.25, values)
    message = decode(payload)
    assert message.type is message_type
    assert (message.sequence, message.time_ns, message.sim_time_s) == (
        41,
        1_700_000_000_123_456_789,
        3.25,
    )
    for name, value in values.items():
        np.testing.assert_array_equal(message.values[name], value)
    as_json = to_json_values(message)
    json.dumps(as_json, allow_nan=False)  # NaN went to null
    schema = json_schema(message_type)
    assert set(schema["properties"]) == {"sequence", "time_ns", "sim_time_s", *values}


def test_a_joint_state_message_is_compact() -> None:
    message_type = MESSAGE_TYPES[1]
    payload = encode(message_type, 0, 0, 0.0, {f.name: np.zeros(4) for f in message_type.fields})
    assert len(payload) == HEADER.size + 5 * (2 + 4 * 8) == 198


def test_bad_payloads_are_named() -> None:
    message_type = MESSAGE_TYPES[3]
    good = encode(message_type, 1, 2, 3.0, _values(message_type))
    with pytest.raises(TelemetryError, match="shorter than the 28-byte header"):
        decode(good[:10])
    with pytest.raises(TelemetryError, match="magic"):
        decode(b"XX" + good[2:])
    with pytest.raises(TelemetryError, match="schema version 9; this decoder reads version 1"):
        decode(good[:2] + bytes([9]) + good[3:])
    with pytest.raises(TelemetryError, match="unknown message type 99"):
        decode(good[:3] + bytes([99]) + good[4:])
    with pytest.raises(TelemetryError, match="truncated at field"):
        decode(good[:-3])
    with pytest.raises(TelemetryError, match="2 trailing bytes"):
        decode(good + b"\x00\x00")


def test_the_written_schema_lists_every_field() -> None:
    """docs/telemetry.md is the schema a non-Python client reads: it must match the code (keys,
    descriptions, fields)."""
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "telemetry.md").read_text()
    for message_type in MESSAGE_TYPES.values():
        key = message_type.key("<prefix>", "<robot>", "<role>")
        heading = f"### {message_type.type_id}: `{key}` — {message_type.doc}"
        assert heading in text, heading
        section = text.split(heading, 1)[1].split("###", 1)[0]
        for f in message_type.fields:
            assert f"| `{f.name}` | {f.kind} |" in section, (message_type.name, f.name)
