"""`SharedMemoryBus`: a python-can bus (interface name `shm`) between the processes of one host,
in shared memory: the rig and the controller in their own processes, on their own cores.

    can.Bus(interface="shm", channel="run1-can0")

Why: in lock-step the rig's plant step and the controller's computation of the next command
can run at once (the controller needs the replies, not the step), but only in two processes,
and python-can's udp_multicast costs ~27 µs a send and ~26 µs a receive (msgpack, a syscall,
its own frames echoed back), more than the overlap gains. Here a send is one `pack_into` and a
counter (p50 1.2-1.3 µs through python-can's `send`) and a frame to another process and back
p50 8.7-9.6 µs (`bench_hil`, 2026-12-24).

Layout of the file `/dev/shm/hil-can-<channel>` (tmpfs; created by the first node to open it,
removed by the last to close it, or by `remove_if_unused` / `remove_abandoned` after a crash):

    header   magic u32, version u32, slots u32, ring_frames u32
    slot i   owner pid u32, pad u32, written u64, then ring_frames × FRAME

Each node owns one slot and writes only there: its frames go into its ring, then its `written`
count is raised. A receiver reads every other slot from where it left off (a node hears the
frames sent after it opened, as on a real bus, and never its own), slot by slot. A ring that
laps a slow receiver is an error that names the frames lost, not a silent drop. Each frame
carries its own sequence number, and a frame whose number is not yet the expected one is read
on the next look, so a receiver never takes a half-written frame.

Waits poll: they spin (yielding the core to this process's other threads) for `SPIN_S`, then
sleep in steps of `NAP_S`: a lock-step tick's wait is a few hundred µs, a start-up wait seconds.
A real-time thread never spins (`PollWait`).
"""

import fcntl
import mmap
import os
import re
import struct
import time
from pathlib import Path
from typing import Any

import can
from can.typechecking import AutoDetectedConfig

SEGMENT_DIR = Path("/dev/shm")
SEGMENT_PREFIX = "hil-can-"
MAGIC = 0x4843414E  # "HCAN"
VERSION = 1
SLOTS = 8
"""Nodes on one channel at once (the rig, the controller, listeners)."""
RING_FRAMES = 8192
"""Frames a receiver may fall behind one sender: 1.6 s of the rig's five frames a tick on its
sensor bus at 1 kHz (the file is sparse: only the rings written take memory, ~0.7 MB each)."""
HEADER = struct.Struct("<IIII")
SLOT_HEADER = struct.Struct("<IIQ")
FRAME = struct.Struct("<QdIBBBx64s")
"""sequence, timestamp s, arbitration id, flags, dlc, data length, data."""
WRITTEN = struct.Struct("<Q")
"""A slot's `written` count, at `WRITTEN_AT` in its header."""
WRITTEN_AT = 8
SLOT_BYTES = SLOT_HEADER.size + RING_FRAMES * FRAME.size
SLOT_OFFSETS = tuple(HEADER.size + i * SLOT_BYTES for i in range(SLOTS))
SEGMENT_BYTES = HEADER.size + SLOTS * SLOT_BYTES
EXTENDED, REMOTE, ERROR, FD, BRS, ESI = (1 << i for i in range(6))
CHANNEL_NAME = re.compile(r"[A-Za-z0-9._-]{1,200}")
SPIN_S = 0.002
"""A wait spins this long before it sleeps."""
NAP_S = 0.0001


def segment_path(channel: str) -> Path:
    if not CHANNEL_NAME.fullmatch(channel):
        raise ValueError(
            f"shm channel {channel!r}: use 1-200 letters, digits, '.', '_' or '-' "
            "(it names a file in /dev/shm)"
        )
    return SEGMENT_DIR / f"{SEGMENT_PREFIX}{channel}"


def remove_if_unused(channel: str) -> bool:
    """Remove a channel's file if no live process holds a slot in it: a launcher's cleanup
    after its nodes, which may have been killed before they could close. True if removed."""
    path = segment_path(channel)
    try:
        fd = os.open(path, os.O_RDWR)
    except FileNotFoundError:
        return False
    try:
        with _FileLock(fd):
            if os.fstat(fd).st_size >= SEGMENT_BYTES:
                with mmap.mmap(fd, SEGMENT_BYTES) as segment:
                    if _owners(segment):
                        return False
            path.unlink(missing_ok=True)
            return True
    finally:
        os.close(fd)


def remove_abandoned() -> list[str]:
    """Remove every channel's file that no live process holds (runs killed with their
    launcher); the channels removed."""
    return [c for c in _channels() if CHANNEL_NAME.fullmatch(c) and remove_if_unused(c)]


def _channels() -> list[str]:
    """The channels whose files are on this host now."""
    return [
        path.name[len(SEGMENT_PREFIX) :] for path in sorted(SEGMENT_DIR.glob(f"{SEGMENT_PREFIX}*"))
    ]


def _frame_offset(slot_offset: int, sequence: int) -> int:
    """Where frame `sequence` of the slot at `slot_offset` sits in its ring."""
    return slot_offset + SLOT_HEADER.size + (sequence % RING_FRAMES) * FRAME.size


def _owners(segment: mmap.mmap) -> list[int]:
    """The live processes holding slots."""
    pids = (SLOT_HEADER.unpack_from(segment, offset)[0] for offset in SLOT_OFFSETS)
    return [pid for pid in pids if pid and _alive(pid)]


REALTIME_POLICIES = (os.SCHED_FIFO, os.SCHED_RR)


class PollWait:
    """Spin, then nap, until a deadline (None: no deadline). A real-time thread (SCHED_FIFO,
    SCHED_RR) only naps: real-time threads that keep a CPU busy past the kernel's share
    (`sched_rt_runtime_us`, 95%) are all stopped for the rest of each second, and spinning
    ones did: 42 ms stalls and 13% missed deadlines (measured, `docs/performance.md`)."""

    def __init__(self, timeout_s: float | None) -> None:
        self.started = time.perf_counter()
        self.deadline = None if timeout_s is None else self.started + timeout_s
        self.spin_s = 0.0 if os.sched_getscheduler(0) in REALTIME_POLICIES else SPIN_S

    def pause(self) -> bool:
        """Wait a little; False once the deadline has passed."""
        now = time.perf_counter()
        if self.deadline is not None and now >= self.deadline:
            return False
        if now - self.started < self.spin_s:
            os.sched_yield()
        elif self.deadline is None:
            time.sleep(NAP_S)
        else:
            time.sleep(min(NAP_S, self.deadline - now))
        return True


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


class SharedMemoryBus(can.BusABC):
    def __init__(self, channel: str, receive_own_messages: bool = False, **kwargs: Any) -> None:
        """`channel`: any name of letters, digits, '.', '_', '-'; nodes that open the same one
        hear each other. `receive_own_messages` is not supported (a CAN controller does not
        hear itself)."""
        if receive_own_messages:
            raise can.CanInterfaceNotImplementedError("shm: receive_own_messages is not supported")
        path = segment_path(channel)
        self.channel_info = f"shared memory {path}"
        self._channel = channel
        self._path = path
        self._fd, self._map, self._slot = self._attach()
        self._mine = SLOT_OFFSETS[self._slot]
        self._read = [self._count(offset) for offset in SLOT_OFFSETS]
        self._written = self._read[self._slot]
        self._closed = False
        super().__init__(channel=channel, **kwargs)

    # --- the segment ----------------------------------------------------------------------
    def _attach(self) -> tuple[int, mmap.mmap, int]:
        """Open (or create) the file and claim a slot under its lock; if the last node removed
        the file meanwhile, open the new one instead."""
        while True:
            try:
                fd = os.open(self._path, os.O_RDWR | os.O_CREAT, 0o600)
            except OSError as exc:
                raise can.CanInitializationError(f"shm: cannot open {self._path}: {exc}") from exc
            try:
                with _FileLock(fd):
                    try:
                        current = os.stat(self._path).st_ino == os.fstat(fd).st_ino
                    except FileNotFoundError:
                        current = False
                    if current:
                        if os.fstat(fd).st_size < SEGMENT_BYTES:
                            os.ftruncate(fd, SEGMENT_BYTES)
                        segment = mmap.mmap(fd, SEGMENT_BYTES)
                        try:
                            return fd, segment, self._claim(segment)
                        except BaseException:
                            segment.close()
                            raise
            except BaseException:
                os.close(fd)
                raise
            os.close(fd)

    def _claim(self, segment: mmap.mmap) -> int:
        """Initialise a new segment, then take a free slot (one whose owner has died is free)."""
        magic, version, slots, ring = HEADER.unpack_from(segment, 0)
        if magic == 0:
            HEADER.pack_into(segment, 0, MAGIC, VERSION, SLOTS, RING_FRAMES)
        elif (magic, version, slots, ring) != (MAGIC, VERSION, SLOTS, RING_FRAMES):
            raise can.CanInitializationError(
                f"shm: {self._path} has another layout (magic {magic:#x}, version {version}): "
                "a different version of this package uses the channel"
            )
        for i, offset in enumerate(SLOT_OFFSETS):
            pid, _, written = SLOT_HEADER.unpack_from(segment, offset)
            if pid == 0 or not _alive(pid):
                SLOT_HEADER.pack_into(segment, offset, os.getpid(), 0, written)
                return i
        raise can.CanInitializationError(f"shm: all {SLOTS} slots of {self._path} are in use")

    def _count(self, offset: int) -> int:
        """The `written` count of the slot at `offset`."""
        return int(WRITTEN.unpack_from(self._map, offset + WRITTEN_AT)[0])

    # --- python-can -----------------------------------------------------------------------
    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Into this node's ring (never blocks: a lapped receiver finds out when it reads)."""
        if self._closed:
            raise can.CanOperationError("shm: the bus is shut down")
        flags = (
            (EXTENDED if msg.is_extended_id else 0)
            | (REMOTE if msg.is_remote_frame else 0)
            | (ERROR if msg.is_error_frame else 0)
            | (FD if msg.is_fd else 0)
            | (BRS if msg.bitrate_switch else 0)
            | (ESI if msg.error_state_indicator else 0)
        )
        sequence = self._written
        offset = _frame_offset(self._mine, sequence)
        data = bytes(msg.data)
        FRAME.pack_into(
            self._map, offset, sequence, time.time(), msg.arbitration_id, flags, msg.dlc,
            len(data), data,
        )  # fmt: skip
        self._written = sequence + 1
        WRITTEN.pack_into(self._map, self._mine + WRITTEN_AT, self._written)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        message = self.take()
        if message is not None or timeout == 0:  # a poll: no wait set up (a lock-step hot path)
            return message, False
        wait = PollWait(timeout)
        while message is None and wait.pause():
            message = self.take()
        return message, False

    def take(self) -> can.Message | None:
        """The next frame waiting from another node, or None."""
        if self._closed:
            raise can.CanOperationError("shm: the bus is shut down")
        for i, base in enumerate(SLOT_OFFSETS):
            if i == self._slot:
                continue
            expected = self._read[i]
            written = self._count(base)
            if written == expected:
                continue
            if written - expected > RING_FRAMES:
                self._read[i] = written
                raise can.CanOperationError(
                    f"shm {self._channel}: {written - expected - RING_FRAMES} frames lost, "
                    f"a sender lapped this receiver's ring of {RING_FRAMES}"
                )
            offset = _frame_offset(base, expected)
            sequence, stamp, arbitration_id, flags, dlc, length, data = FRAME.unpack_from(
                self._map, offset
            )
            if sequence != expected:  # still being written
                continue
            self._read[i] = expected + 1
            return can.Message(
                timestamp=stamp,
                arbitration_id=arbitration_id,
                is_extended_id=bool(flags & EXTENDED),
                is_remote_frame=bool(flags & REMOTE),
                is_error_frame=bool(flags & ERROR),
                is_fd=bool(flags & FD),
                bitrate_switch=bool(flags & BRS),
                error_state_indicator=bool(flags & ESI),
                channel=self._channel,
                dlc=dlc,
                data=data[:length],
                is_rx=True,
                check=False,
            )
        return None

    def shutdown(self) -> None:
        """Give the slot back; the last node on the channel removes its file."""
        if self._closed:
            return
        self._closed = True
        super().shutdown()
        try:
            with _FileLock(self._fd):
                SLOT_HEADER.pack_into(self._map, self._mine, 0, 0, self._written)
                if not _owners(self._map):
                    self._path.unlink(missing_ok=True)
        finally:
            self._map.close()
            os.close(self._fd)

    @staticmethod
    def _detect_available_configs() -> list[AutoDetectedConfig]:
        """The channels open on this host now."""
        return [{"interface": "shm", "channel": channel} for channel in _channels()]


class _FileLock:
    """`flock` on the segment: opening and closing nodes take turns on the slot table."""

    def __init__(self, fd: int) -> None:
        self.fd = fd

    def __enter__(self) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_EX)

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_UN)
