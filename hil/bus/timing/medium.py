"""One physical CAN bus as a discrete-event model: frames wait in their node's transmit queue,
the bus carries one at a time, the lowest identifier among the frames ready when the bus falls
idle wins arbitration, and each frame takes its exact length in bit times
(`frame_bits`). Receivers get a frame when its last bit has passed.

Time is whatever the caller's clock says (simulated seconds in lock-step, `time.time()` in
real time); `advance(now_s)` settles every transmission that starts by `now_s`. Frames queued
before a call are arbitrated together, which is how frames queued in the same instant meet.
Not thread-safe by itself: `TimedBus` holds `lock` around every call.
"""

import threading
from array import array
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from hil.bus.timing.faults import LinkFaults
from hil.bus.timing.frame_bits import FrameBits, frame_bits
from hil.histogram import Histogram
from motor_models.frames import FrameLike

ERROR_FRAME_BITS = 17
"""Error flag (6), error delimiter (8), intermission (3): what a bit error costs on top of the
bits sent before it."""


def to_message(frame: FrameLike, **fields: Any) -> can.Message:
    """A python-can message with a frame's id, flags, DLC and data (a `CanFrame` or a
    `can.Message`), and the given other fields."""
    return can.Message(
        arbitration_id=frame.arbitration_id,
        is_extended_id=frame.is_extended_id,
        is_remote_frame=frame.is_remote_frame,
        is_fd=frame.is_fd,
        bitrate_switch=bool(getattr(frame, "bitrate_switch", False)),
        dlc=getattr(frame, "dlc", None),
        data=frame.data,
        **fields,
    )


@dataclass(slots=True)
class Queued:
    queued_s: float
    ready_s: float
    """When it may enter arbitration: queued + the sender's delay and jitter."""
    seq: int
    message: can.Message
    sender: "Endpoint"
    bits: FrameBits

    @property
    def priority(self) -> tuple[int, int, int, int]:
        """Arbitration order (lowest wins): the 11 base-id bits, then a standard frame before
        an extended one (its IDE bit is dominant), the 18 extension bits, data before remote."""
        m = self.message
        base = m.arbitration_id >> 18 if m.is_extended_id else m.arbitration_id
        extension = m.arbitration_id & 0x3FFFF if m.is_extended_id else 0
        return (base, int(m.is_extended_id), extension, int(m.is_remote_frame))


WINDOW_S = 0.01
"""The load-over-time window: `BusStats` sums the bits of the frames ending in each."""


class WindowBits:
    """Bits per `WINDOW_S` window from an origin (window k: [origin + k·W, origin + (k+1)·W)),
    in a compact array (`array('q')`, 8 bytes a window: 2.9 MB an hour) grown as time goes on:
    its size follows the duration, not the number of frames."""

    def __init__(self) -> None:
        self._bits = array("q")

    def add(self, offset_s: float, bits: int) -> None:
        """A frame's bits, ending `offset_s` after the origin (before it: the first window)."""
        index = int(offset_s // WINDOW_S) if offset_s > 0.0 else 0
        if index >= len(self._bits):
            self._bits.frombytes(bytes(8 * (index + 1 - len(self._bits))))  # zeros
        self._bits[index] += bits

    @property
    def size(self) -> int:
        return len(self._bits)

    @property
    def bits(self) -> np.ndarray:
        """Bits per window, up to the last window with a frame (a copy)."""
        return np.array(self._bits, dtype=np.int64)


@dataclass
class BusStats:
    """What the bus carried, for the run summary: counters, bits per `WINDOW_S` window and a
    latency histogram, all of a size that does not grow with the number of frames."""

    frames: int = 0
    """Frames transmitted to the end (heard or dropped)."""
    bits: int = 0
    """Their bits, stuff bits and intermission included."""
    busy_s: float = 0.0
    """Bus time used: frames, cut-off frames and error frames."""
    queued_bits: int = 0
    """Bits of every frame queued (offered load, including what never got through)."""
    error_frames: int = 0
    dropped: int = 0
    """Frames sent but heard by nobody (the drop fault)."""
    lost_bus_off: int = 0
    tx_overflow: int = 0
    """Frames refused because the sender's transmit queue was full."""
    transport_errors: int = 0
    """Wall clock: sends (the frame reached this process's nodes, not the others') and
    receives on the wrapped bus that failed; `last_transport_error` says why."""
    last_transport_error: str = ""
    max_queue: int = 0
    latency: Histogram = field(default_factory=Histogram)
    """Per delivered frame of this process's nodes: queued → last bit received."""
    window_bits: WindowBits = field(default_factory=WindowBits)
    """Per frame carried to its end (heard or dropped, any process's): its bits, in the window
    of its last bit's time, from `first_s`."""
    first_s: float | None = None
    last_s: float = 0.0


@dataclass
class Endpoint:
    """One node's connection to the bus."""

    name: str
    faults: LinkFaults
    tx_queue_frames: int
    receive_own: bool = False
    inbox: deque[can.Message] = field(default_factory=deque)
    queued: int = 0


class Medium:
    def __init__(
        self,
        bitrate: int,
        data_bitrate: int | None,
        faults: LinkFaults,
        rng: np.random.Generator,
        forward: Callable[[can.Message], None] | None = None,
    ) -> None:
        """`forward`: called with each frame of this process's nodes when it has been sent
        (real time: out to the wrapped bus, for the nodes of other processes)."""
        self.bitrate = bitrate
        self.data_bitrate = data_bitrate
        self.faults = faults
        self.rng = rng
        self.forward = forward
        self.lock = threading.Condition(threading.RLock())
        self.endpoints: list[Endpoint] = []
        self.stats = BusStats()
        self._pending: list[Queued] = []
        self._in_flight: tuple[Queued, float, bool] | None = None
        """(frame, end time, corrupted)."""
        self._free_s = float("-inf")
        self._seq = 0

    def attach(
        self, name: str, faults: LinkFaults, tx_queue_frames: int, receive_own: bool = False
    ) -> Endpoint:
        endpoint = Endpoint(name, faults, tx_queue_frames, receive_own)
        self.endpoints.append(endpoint)
        return endpoint

    def detach(self, endpoint: Endpoint) -> None:
        """The node leaves: what it has queued is dropped, a frame of its already on the wire
        finishes (and reaches the others)."""
        self.endpoints.remove(endpoint)
        on_wire = self._in_flight[0] if self._in_flight is not None else None
        self._pending = [q for q in self._pending if q.sender is not endpoint or q is on_wire]

    @property
    def pending(self) -> int:
        return len(self._pending)

    def duration_s(self, bits: FrameBits) -> float:
        return bits.duration_s(self.bitrate, self.data_bitrate)

    # --- queueing ------------------------------------------------------------------------------
    def enqueue(self, sender: Endpoint, message: can.Message, now_s: float) -> bool:
        """Queue a frame; False (counted) if the sender's transmit queue is full."""
        self.advance(now_s, before=True)  # what has left the queue by now
        stats = self.stats
        if stats.first_s is None:
            stats.first_s = now_s
        bits = frame_bits(message)
        stats.queued_bits += bits.total_bits
        if sender.queued >= sender.tx_queue_frames:
            stats.tx_overflow += 1
            return False
        delay = 0.0
        for faults in (self.faults, sender.faults):
            delay += faults.delay_s
            if faults.jitter_s:
                delay += float(self.rng.uniform(0.0, faults.jitter_s))
        self._pending.append(Queued(now_s, now_s + delay, self._seq, message, sender, bits))
        self._seq += 1
        sender.queued += 1
        stats.max_queue = max(stats.max_queue, len(self._pending))
        return True

    def foreign(self, message: can.Message, now_s: float) -> None:
        """A frame from a node of another process, heard just now: it held the bus until now,
        and every node here hears it."""
        bits = frame_bits(message)
        self._free_s = max(self._free_s, now_s)
        self._count(bits, now_s)
        self._deliver(message, None, now_s)

    # --- the bus -------------------------------------------------------------------------------
    def _contest(self) -> tuple[float, Queued] | None:
        """When the next transmission starts and which frame wins it."""
        if not self._pending:
            return None
        start = max(self._free_s, min(q.ready_s for q in self._pending))
        ready = [q for q in self._pending if q.ready_s <= start]
        return start, min(ready, key=lambda q: (q.priority, q.seq))

    def next_event_s(self) -> float | None:
        """The next instant something happens on the bus (a start or a last bit)."""
        if self._in_flight is not None:
            return self._in_flight[1]
        contest = self._contest()
        return None if contest is None else contest[0]

    def advance(self, now_s: float, before: bool = False) -> None:
        """Settle every transmission that starts, and deliver every frame that ends, by now.
        `before`: only the transmissions that start before now (a frame queued now still
        meets the others queued at this instant)."""
        while True:
            if self._in_flight is not None:
                frame, end_s, corrupted = self._in_flight
                if end_s > now_s:
                    return
                self._in_flight = None
                self._finish(frame, end_s, corrupted)
            contest = self._contest()
            if contest is None or contest[0] > now_s or (before and contest[0] == now_s):
                return
            self._start(*contest)

    def _bus_off(self, sender: Endpoint, time_s: float) -> bool:
        return any(w.covers(time_s) for w in (*self.faults.bus_off, *sender.faults.bus_off))

    def _hit(self, rate: float) -> bool:
        return rate > 0.0 and float(self.rng.random()) < rate

    def _start(self, start_s: float, frame: Queued) -> None:
        if self._bus_off(frame.sender, start_s):
            self._pending.remove(frame)
            frame.sender.queued -= 1
            self.stats.lost_bus_off += 1
            return
        full_s = self.duration_s(frame.bits)
        corrupted = self._hit(self.faults.corrupt_rate) or self._hit(
            frame.sender.faults.corrupt_rate
        )
        if corrupted:  # cut off at a random bit, then the error frame
            cut = float(self.rng.uniform(0.0, full_s))
            end_s = start_s + cut + ERROR_FRAME_BITS / self.bitrate
        else:
            end_s = start_s + full_s
        self._in_flight = (frame, end_s, corrupted)
        self.stats.busy_s += end_s - start_s
        self._free_s = end_s

    def _finish(self, frame: Queued, end_s: float, corrupted: bool) -> None:
        stats = self.stats
        if corrupted:  # automatic retransmission: back into arbitration, if its node is there
            stats.error_frames += 1
            frame.ready_s = end_s
            if frame.sender not in self.endpoints:
                self._pending.remove(frame)
            return
        self._pending.remove(frame)
        frame.sender.queued -= 1
        self._count(frame.bits, end_s, busy=False)
        if self._hit(self.faults.drop_rate) or self._hit(frame.sender.faults.drop_rate):
            stats.dropped += 1
            return
        stats.latency.add(end_s - frame.queued_s)
        self._deliver(frame.message, frame.sender, end_s)
        if self.forward is not None:
            self.forward(frame.message)

    def _count(self, bits: FrameBits, end_s: float, busy: bool = True) -> None:
        """One frame carried to its end. `busy`: add its bus time too (a frame of another
        process; this model's own transmissions count their bus time when they start)."""
        stats = self.stats
        stats.frames += 1
        stats.bits += bits.total_bits
        if stats.first_s is None:
            stats.first_s = end_s
        stats.window_bits.add(end_s - stats.first_s, bits.total_bits)
        if busy:
            stats.busy_s += self.duration_s(bits)
        stats.last_s = max(stats.last_s, end_s)

    def _deliver(self, message: can.Message, sender: Endpoint | None, end_s: float) -> None:
        for endpoint in self.endpoints:
            if endpoint is sender and not endpoint.receive_own:
                continue
            copy = to_message(
                message, timestamp=end_s, channel=message.channel, is_rx=endpoint is not sender
            )
            endpoint.inbox.append(copy)
        self.lock.notify_all()
