"""The subscribers' side: a Zenoh session that connects to the nodes' endpoints and hands out
decoded messages in arrival order, keeping per-key accounts (count, sequence gaps, latency).

Zenoh's thread only stamps each sample's arrival and queues it (the callback does nothing
else, as Zenoh asks); decoding and accounting happen in the consumer, so a slow consumer only
grows the queue. A payload that does not decode is counted per key and reported once per key,
then skipped.
"""

import queue
import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import zenoh

from hil.histogram import Histogram
from hil.telemetry.config import SessionMode, open_session
from hil.telemetry.schema import Telemetry, TelemetryError, decode


@dataclass
class KeyAccount:
    count: int = 0
    gaps: int = 0
    """Jumps in the sequence number (a jump of k counts k − 1 lost messages in `lost`)."""
    lost: int = 0
    bad: int = 0
    """Payloads that did not decode."""
    last_sequence: int | None = None
    first_arrival_s: float = 0.0
    last_arrival_s: float = 0.0
    latency_s: Histogram = field(default_factory=Histogram)
    """Publisher's wall clock → arrival here (same host: one clock)."""

    def rate_hz(self) -> float:
        span = self.last_arrival_s - self.first_arrival_s
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass(frozen=True, slots=True)
class Arrival:
    key: str
    message: Telemetry
    arrival_ns: int


class Subscription:
    def __init__(
        self,
        connect: list[str],
        key: str = "hil/**",
        count_missed_start: bool = True,
        mode: SessionMode = "peer",
        run_id: str | None = None,
    ) -> None:
        """`count_missed_start`: messages before a key's first one seen count as lost (a
        recording that should start with the run); off for a subscriber joining mid-run.
        `mode`: peer (connect to the nodes) or client (connect to a router). `run_id`: only
        that run's samples (their attachment); the others are counted in `other_runs`."""
        self._count_missed_start = count_missed_start
        self._run_id = None if run_id is None else run_id.encode()
        self.other_runs = 0
        self.session = open_session([], connect, mode)
        self._queue: queue.SimpleQueue[tuple[int, zenoh.Sample]] = queue.SimpleQueue()
        put = self._queue.put
        self._subscriber = self.session.declare_subscriber(
            key, lambda sample: put((time.time_ns(), sample))
        )
        self.accounts: dict[str, KeyAccount] = {}
        self.problems: list[str] = []
        """One line per key whose payloads failed to decode (the first failure)."""

    def nodes_alive(self, prefix: str = "hil") -> list[str]:
        """Keys of the liveliness tokens of the nodes currently up (`hil/<robot>/nodes/<role>`)."""
        replies = self.session.liveliness().get(f"{prefix}/*/nodes/*", timeout=1.0)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    def run_info(self, prefix: str = "hil") -> dict[str, str]:
        """Each live node's answer to its info queryable (JSON: run id, experiment, joints)."""
        replies = self.session.get(f"{prefix}/*/nodes/*/info", timeout=2.0)
        info = {}
        for reply in replies:
            if reply.ok is not None:
                role = str(reply.ok.key_expr).split("/")[-2]
                info[role] = reply.ok.payload.to_string()
        return info

    def receive(self, timeout_s: float) -> Arrival | None:
        """The next decodable message, or None when `timeout_s` passes with none."""
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0.0:
            try:
                arrival_ns, sample = self._queue.get(timeout=remaining)
            except queue.Empty:
                return None
            arrival = self._account(arrival_ns, sample)
            if arrival is not None:
                return arrival
        return None

    def queued(self) -> int:
        """Samples received and not yet handed out (decodable or not)."""
        return self._queue.qsize()

    def drain(self) -> Iterator[Arrival]:
        """Every message queued now, and none that arrives meanwhile: a reader slower than its
        publishers still gets back to its loop (and sees its stop) after each batch."""
        for _ in range(self.queued()):
            arrival_ns, sample = self._queue.get_nowait()
            arrival = self._account(arrival_ns, sample)
            if arrival is not None:
                yield arrival

    def _account(self, now_ns: int, sample: zenoh.Sample) -> Arrival | None:
        if self._run_id is not None and (
            sample.attachment is None or sample.attachment.to_bytes() != self._run_id
        ):
            self.other_runs += 1
            return None
        key = str(sample.key_expr)
        account = self.accounts.setdefault(key, KeyAccount())
        try:
            message = decode(bytes(sample.payload.to_bytes()))
        except TelemetryError as exc:
            if account.bad == 0:
                self.problems.append(f"{key}: {exc}")
            account.bad += 1
            return None
        if account.last_sequence is not None and message.sequence != account.last_sequence + 1:
            account.gaps += 1
            account.lost += max(0, message.sequence - account.last_sequence - 1)
        account.last_sequence = message.sequence
        arrival_s = now_ns * 1e-9
        if account.count == 0:
            account.first_arrival_s = arrival_s
            if self._count_missed_start:
                account.lost += message.sequence  # messages before the first one seen
        account.last_arrival_s = arrival_s
        account.count += 1
        account.latency_s.add((now_ns - message.time_ns) * 1e-9)
        return Arrival(key, message, now_ns)

    def close(self) -> None:
        self._subscriber.undeclare()  # type: ignore[no-untyped-call]
        self.session.close()  # type: ignore[no-untyped-call]
