"""Recording telemetry to MCAP, and reading it back.

One channel per key, JSON messages with a JSON Schema per message type (`jsonschema` channels,
which Foxglove decodes; NaN is written as null, which the schema allows), log time = the run's
clock (`sim_time_s`: simulated time in lock-step), publish time = the publisher's wall clock
(also `time_ns` in the payload), sequence = the telemetry sequence number. Beside them, the
Foxglove channels (`foxglove_channels`, protobuf, foxglove-sdk's schemas): each event as a
`foxglove.Log`, and the robot's frames and shapes for the 3D panel; the robot's model file (and
its scene) attached, as the nodes' info names them.

A chunk ends when 100 ms of wall time have passed since its first message (or at 256 KiB,
whichever comes first) and is written out at once, so a recorder killed hard (SIGKILL) loses at
most the last 100 ms: every complete chunk stays readable (`read_recording` tolerates the torn
tail, `hil telemetry repair` rewrites the file with its index); Ctrl-C, SIGTERM or the run's
end finishes the file with its index. The nodes' run info is written as metadata as soon as it
is known (a cut file keeps it); the per-key accounts (gaps by sequence number) at the end.
"""

import json
import logging
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from hil.errors import HilError
from hil.telemetry.foxglove_channels import FoxgloveChannels, FoxgloveMessage
from hil.telemetry.foxglove_log import run_time_ns
from hil.telemetry.schema import MESSAGE_TYPES, Telemetry, json_schema, to_json_values
from hil.telemetry.subscribe import Arrival, Subscription

logger = logging.getLogger(__name__)

CHUNK_S = 0.1
"""A chunk ends this long (wall time) after its first message: what a hard kill can lose."""
CHUNK_BYTES = 256 * 1024
"""... or when its messages reach this size (a burst after a stall)."""
_MESSAGE_OVERHEAD_BYTES = 31
"""An MCAP message record's header: opcode, length, channel, sequence, two times."""


class McapRecorder:
    def __init__(self, path: Path) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[bytes] = path.open("wb")
        except OSError as exc:
            raise HilError(f"cannot write the recording {path}: {exc}") from exc
        self.path = path
        # chunks are ended here (`_end_chunk`), by time or size: the writer's own size limit
        # is set out of the way
        self._writer = Writer(self._file, chunk_size=1 << 40, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="qp-hil")
        self._schemas = {
            type_id: self._writer.register_schema(
                t.name, "jsonschema", json.dumps(json_schema(t)).encode()
            )
            for type_id, t in MESSAGE_TYPES.items()
        }
        self._foxglove_schemas: dict[type, int] = {}
        self.foxglove = FoxgloveChannels()
        self._channels: dict[str, int] = {}
        self.messages = 0
        self.chunks = 0
        self._chunk_started: float | None = None
        """`time.monotonic()` of the current chunk's first message; None: no open chunk."""
        self._chunk_bytes = 0
        self.run_info: dict[str, str] = {}
        """Each node's info queryable's answer, written as metadata `run_info`."""
        self._run_info_written = False

    def write(self, arrival: Arrival) -> None:
        message = arrival.message
        self._add(arrival.key, "json", self._schemas[message.type.type_id], message, _json(message))
        for topic, derived in self.foxglove.messages(arrival.key, message):
            self._add(topic, "protobuf", self._foxglove_schema(derived), message, derived.encode())
        self.messages += 1

    def _foxglove_schema(self, message: FoxgloveMessage) -> int:
        """The schema id of a Foxglove message type, registered at its first message."""
        schema_id = self._foxglove_schemas.get(type(message))
        if schema_id is None:
            schema = message.get_schema()
            schema_id = self._writer.register_schema(schema.name, schema.encoding, schema.data)
            self._foxglove_schemas[type(message)] = schema_id
        return schema_id

    def _add(self, topic: str, encoding: str, schema: int, message: Telemetry, data: bytes) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            channel = self._writer.register_channel(topic, encoding, schema)
            self._channels[topic] = channel
        self._writer.add_message(
            channel,
            log_time=run_time_ns(message),
            data=data,
            publish_time=message.time_ns,
            sequence=message.sequence,
        )
        if self._chunk_started is None:
            self._chunk_started = time.monotonic()
        self._chunk_bytes += len(data) + _MESSAGE_OVERHEAD_BYTES
        if self._chunk_bytes >= CHUNK_BYTES:
            self._end_chunk()

    def write_run_info(self, run_info: dict[str, str]) -> None:
        """The nodes' info, as metadata `run_info`, at once (so that a cut file keeps it); the
        robot it describes gives the 3D channels, and its files are attached."""
        self.run_info = run_info
        if run_info and not self._run_info_written:
            self._writer.add_metadata("run_info", run_info)
            self._run_info_written = True
            self.foxglove.use_run_info(run_info)
            description = self.foxglove.description
            if description is not None:
                for model_file in (description.model, description.scene):
                    if model_file is not None:
                        self._attach(model_file)

    def _attach(self, path: Path) -> None:
        """A file as an MCAP attachment (its name, as XML), e.g. the robot's MJCF or URDF;
        log time: when it was attached (wall clock)."""
        try:
            data, modified_ns = path.read_bytes(), path.stat().st_mtime_ns
        except OSError as exc:  # the 3D channels have compiled it: a race, not worth a run
            logger.warning("cannot attach the robot's model %s: %s", path, exc)
            return
        self._writer.add_attachment(
            create_time=modified_ns,
            log_time=time.time_ns(),
            name=path.name,
            media_type="application/xml",
            data=data,
        )

    def _end_chunk(self) -> None:
        """Compress the open chunk, write it and its message index, flush the file."""
        self._writer.flush()  # type: ignore[no-untyped-call]
        self._chunk_started = None
        self._chunk_bytes = 0
        self.chunks += 1

    def flush(self) -> None:
        """Call often (after each batch, and when idle): ends the open chunk once it is
        `CHUNK_S` old, and writes out what is buffered."""
        if self._chunk_started is not None and time.monotonic() - self._chunk_started >= CHUNK_S:
            self._end_chunk()
        else:
            self._file.flush()

    def finish(self, accounts: dict[str, Any]) -> None:
        """Write the per-key accounts (count, gaps, lost) as metadata, then the index."""
        if self.run_info and not self._run_info_written:
            self._writer.add_metadata("run_info", self.run_info)
        self._writer.add_metadata(
            "telemetry_accounts",
            {
                key: json.dumps({"count": a.count, "gaps": a.gaps, "lost": a.lost, "bad": a.bad})
                for key, a in accounts.items()
            },
        )
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._file.close()


def _json(message: Telemetry) -> bytes:
    return json.dumps(to_json_values(message)).encode()


def record(
    path: Path,
    subscription: Subscription,
    should_stop: Callable[[], bool],
    on_batch: Callable[[int], None] | None = None,
) -> McapRecorder:
    """Write everything the subscription delivers until `should_stop()`; then drain what is
    still queued and finish the file. Ctrl-C finishes the file too."""
    recorder = McapRecorder(path)
    try:
        while not should_stop():
            arrival = subscription.receive(0.05)
            if arrival is None:
                recorder.flush()  # the open chunk ends on time even when nothing arrives
                continue
            if not recorder.run_info:  # before the first message: its 3D channels need it
                recorder.write_run_info(subscription.run_info())
            recorder.write(arrival)
            for more in subscription.drain():
                recorder.write(more)
            recorder.flush()
            if on_batch is not None:
                on_batch(recorder.messages)
        time.sleep(0.2)  # what is still in flight
        for arrival in subscription.drain():
            recorder.write(arrival)
    finally:
        recorder.finish(subscription.accounts)
    return recorder


@dataclass
class Recording:
    """A read-back recording: per key, the JSON messages in log order; schemas by name (the
    Foxglove channels, protobuf, are left out)."""

    messages: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    schemas: dict[str, dict[str, Any]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = True
    """False when the file ended early (recorder killed): the complete chunks were read."""

    def column(self, key: str, name: str) -> np.ndarray:
        return np.asarray([m[name] for m in self.messages.get(key, [])], dtype=np.float64)


def read_recording(path: Path) -> Recording:
    """Every message of an MCAP recording, also of one cut short by a hard kill."""
    recording = Recording()
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    try:
        with path.open("rb") as stream:
            for record_ in StreamReader(stream, skip_magic=False).records:
                if isinstance(record_, Schema):
                    schemas[record_.id] = record_
                    if record_.encoding == "jsonschema":
                        recording.schemas[record_.name] = json.loads(record_.data)
                elif isinstance(record_, Channel):
                    channels[record_.id] = record_
                elif isinstance(record_, Message):
                    channel = channels[record_.channel_id]
                    if channel.message_encoding == "json":  # not the Foxglove channels
                        messages = recording.messages.setdefault(channel.topic, [])
                        messages.append(json.loads(record_.data))
                elif type(record_).__name__ == "Metadata":
                    recording.metadata[record_.name] = dict(record_.metadata)  # type: ignore[attr-defined]
    except (McapError, EOFError, ValueError, struct.error) as exc:  # a torn tail
        recording.complete = False
        if not recording.messages:
            raise HilError(f"{path}: not a readable MCAP recording: {exc}") from exc
    return recording
