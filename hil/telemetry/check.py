"""A recording checked the way an outside tool reads it (`hil telemetry check`): opened with
the `mcap` package's seeking reader (summary and index), every message decoded by its channel's
encoding: JSON validated against the channel's JSON Schema (`jsonschema`), protobuf (the Foxglove
channels: Log, FrameTransforms, SceneUpdate) parsed with the message type of the schema's
FileDescriptorSet (`protobuf`, as Foxglove does).
"""

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Schema

from hil.errors import HilError

Decoder = Callable[[bytes], Any]


@dataclass
class ChannelCheck:
    topic: str
    schema: str
    encoding: str
    messages: int = 0
    failed: int = 0
    first_failure: str = ""


def check_recording(path: Path) -> list[ChannelCheck]:
    """Every channel of the recording at `path`, with how many of its messages decoded."""
    checks: dict[int, ChannelCheck] = {}
    decoders: dict[int, Decoder] = {}
    try:
        with path.open("rb") as stream:
            reader = make_reader(stream)
            for schema, channel, message in reader.iter_messages():
                check = checks.get(channel.id)
                if check is None:
                    name = schema.name if schema is not None else ""
                    check = checks[channel.id] = ChannelCheck(
                        channel.topic, name, channel.message_encoding
                    )
                    decoders[channel.id] = _decoder(schema, channel.message_encoding)
                check.messages += 1
                try:
                    decoders[channel.id](message.data)
                except (ValueError, jsonschema.ValidationError, DecodeError) as exc:
                    check.failed += 1
                    check.first_failure = check.first_failure or str(exc).splitlines()[0]
    except OSError as exc:
        raise HilError(f"cannot read {path}: {exc}") from exc
    except (McapError, EOFError, ValueError) as exc:
        raise HilError(
            f"{path}: not a complete MCAP file ({exc}); `hil telemetry repair` completes a cut one"
        ) from exc
    return list(checks.values())


def _decoder(schema: Schema | None, encoding: str) -> Decoder:
    if schema is not None and encoding == "json" and schema.encoding == "jsonschema":
        validator = jsonschema.Draft202012Validator(json.loads(schema.data))

        def validate(data: bytes) -> None:
            validator.validate(json.loads(data))

        return validate
    if schema is not None and encoding == "protobuf" and schema.encoding == "protobuf":
        return protobuf_class(schema.name, schema.data).FromString  # type: ignore[no-any-return]
    raise HilError(f"no decoder here for {encoding} messages with schema {schema}")


def protobuf_class(name: str, file_descriptor_set: bytes) -> Any:
    """The message class `name` of a protobuf schema (MCAP's: a serialized FileDescriptorSet)."""
    files = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set).file
    pool = descriptor_pool.DescriptorPool()
    pending = list(files)
    while pending:  # a file after the files it imports
        added = [f for f in pending if all(_has(pool, d) for d in f.dependency)]
        if not added:
            raise HilError(f"schema {name}: unresolvable imports")
        for file in added:
            pool.Add(file)
            pending.remove(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _has(pool: descriptor_pool.DescriptorPool, name: str) -> bool:
    try:
        pool.FindFileByName(name)
    except KeyError:
        return False
    return True
