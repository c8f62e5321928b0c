"""`hil telemetry repair`: a recording cut short (the recorder killed hard, the machine lost)
rewritten into a complete MCAP file, with its summary and index.

A cut file has no footer: a seeking reader (`mcap.reader.make_reader`) cannot open it. Read as
a stream, every record before the cut is whole: the header, the schemas and channels, every
complete chunk's messages, the metadata. Those are written again, in file order, by a new
writer (same ids, same times and sequence numbers, zstd chunks) that then writes the summary,
and the file is renamed over the cut one (or written to `-o`). Lost: the incomplete chunk at
the cut (at most `hil.telemetry.record.CHUNK_S` of messages), and what the recorder would have
written at its end (the per-key accounts). A metadata record `repair` says what was dropped.
"""

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from hil.errors import HilError
from hil.telemetry.record import CHUNK_BYTES

MAGIC = b"\x89MCAP0\r\n"


class _Strict:
    """A file read exactly: a short read is the end of the file (a cut record), which the
    stream reader would otherwise take as a record's partial content."""

    def __init__(self, file: IO[bytes]) -> None:
        self.file = file
        self.offset = 0

    def read(self, size: int) -> bytes:
        data = self.file.read(size)
        self.offset += len(data)
        if len(data) < size:
            raise EndOfFile()
        return data


@dataclass(frozen=True)
class Repair:
    complete: bool
    """The file was complete already: nothing was written."""
    messages: int
    channels: int
    first_ns: int | None
    last_ns: int | None
    """Log time of the first and last message kept."""
    dropped_bytes: int
    """The cut tail: bytes after the last complete record."""
    output: Path

    @property
    def last_s(self) -> float:
        """The last message kept, seconds after the first."""
        if self.first_ns is None or self.last_ns is None:
            return 0.0
        return (self.last_ns - self.first_ns) / 1e9


class _Copy:
    """The records of the original, written again by a new writer."""

    def __init__(self, stream: IO[bytes]) -> None:
        self.writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD)
        self.started = False
        self.schemas: dict[int, int] = {}
        self.channels: dict[int, int] = {}
        self.messages = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None

    def add(self, record: Any) -> None:
        if isinstance(record, Header):
            self.writer.start(profile=record.profile, library=record.library)
            self.started = True
        elif isinstance(record, Schema) and record.id not in self.schemas:
            self.schemas[record.id] = self.writer.register_schema(
                record.name, record.encoding, record.data
            )
        elif isinstance(record, Channel) and record.id not in self.channels:
            self.channels[record.id] = self.writer.register_channel(
                record.topic,
                record.message_encoding,
                self.schemas.get(record.schema_id, 0),
                dict(record.metadata),
            )
        elif isinstance(record, Message):
            self.writer.add_message(
                self.channels[record.channel_id],
                log_time=record.log_time,
                data=record.data,
                publish_time=record.publish_time,
                sequence=record.sequence,
            )
            self.messages += 1
            self.first_ns = record.log_time if self.first_ns is None else self.first_ns
            self.last_ns = record.log_time
        elif isinstance(record, Metadata):
            self.writer.add_metadata(record.name, dict(record.metadata))
        elif isinstance(record, Attachment):
            self.writer.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )


def repair_recording(path: Path, output: Path | None = None) -> Repair:
    """Rewrite a cut MCAP recording complete, in place (a temporary file renamed over it) or into
    `output`; a complete one is left as it is. HilError if `path` is not an MCAP file."""
    target = output or path
    try:
        size = path.stat().st_size
        with path.open("rb") as source:
            if source.read(len(MAGIC)) != MAGIC:
                raise HilError(f"{path}: not an MCAP recording (no MCAP magic at its start)")
            finished = _finished(source, path)
            if finished is not None:
                return finished
            source.seek(0)
            temporary = target.with_name(f".{target.name}.repair")
            try:
                with temporary.open("wb") as stream:
                    repair = _rewrite(source, stream, size, target)
                os.replace(temporary, target)
            finally:
                temporary.unlink(missing_ok=True)
    except OSError as exc:
        raise HilError(f"cannot repair {path}: {exc}") from exc
    return repair


def _finished(source: IO[bytes], path: Path) -> Repair | None:
    """The file's own account if it is complete (its footer and summary read), else None."""
    source.seek(0)
    try:
        summary = make_reader(source).get_summary()
    except (McapError, struct.error, ValueError, EOFError):
        return None
    if summary is None or summary.statistics is None:
        return None
    statistics = summary.statistics
    first = statistics.message_start_time if statistics.message_count else None
    last = statistics.message_end_time if statistics.message_count else None
    return Repair(True, statistics.message_count, len(summary.channels), first, last, 0, path)


def _rewrite(source: IO[bytes], stream: IO[bytes], size: int, target: Path) -> Repair:
    strict = _Strict(source)
    copy = _Copy(stream)
    kept_end = 0
    try:
        for record in StreamReader(strict, skip_magic=False).records:  # type: ignore[arg-type]
            copy.add(record)
            kept_end = strict.offset
    except (McapError, ValueError, struct.error, zstandard.ZstdError):
        pass  # the cut (a short read is EndOfFile), or garbage after it
    else:  # complete after all (the seeking reader failed on its summary)
        kept_end = strict.offset
    if not copy.started:
        raise HilError(f"{target}: an MCAP file cut before its header: nothing to keep")
    dropped = size - kept_end
    copy.writer.add_metadata(
        "repair",
        {
            "by": "hil telemetry repair",
            "dropped_tail_bytes": str(dropped),
            "messages_kept": str(copy.messages),
        },
    )
    copy.writer.finish()  # type: ignore[no-untyped-call]
    return Repair(
        False, copy.messages, len(copy.channels), copy.first_ns, copy.last_ns, dropped, target
    )
