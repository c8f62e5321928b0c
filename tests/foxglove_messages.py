"""Test helper: a Foxglove message (foxglove-sdk's types are write-only) read back the way
Foxglove reads it, parsed with its protobuf schema."""

from typing import Any

from hil.telemetry.check import protobuf_class


def parsed(message_type: Any, data: bytes) -> Any:
    """`data` (e.g. an MCAP message's) parsed as `message_type` (e.g. `fm.FrameTransforms`)."""
    schema = message_type.get_schema()
    return protobuf_class(schema.name, schema.data).FromString(data)
