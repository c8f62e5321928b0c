"""A bus's load over a run, from what its medium counted."""

from dataclasses import dataclass

import numpy as np

from hil.bus.timing.medium import BusStats

WINDOW_S = 0.01
"""The window of the load-over-time trace."""


@dataclass(frozen=True)
class BusTrace:
    """The load over time, per `WINDOW_S` window, and each delivered frame's latency."""

    window_start_s: np.ndarray
    load: np.ndarray
    """Bits ended in the window / (bitrate · window)."""
    latency_s: np.ndarray


@dataclass(frozen=True)
class BusLoad:
    bitrate: int
    frames: int
    bits: int
    elapsed_s: float
    """From the first frame queued to the last one's last bit."""
    load: float
    """Bus time used / elapsed (error frames included): at most 1."""
    offered: float
    """Bits queued / (bitrate · elapsed): above 1 the bus cannot carry what is asked of it."""
    latency_p50_s: float
    latency_p99_s: float
    latency_max_s: float
    max_queue: int
    dropped: int
    error_frames: int
    lost_bus_off: int
    tx_overflow: int
    undelivered: int
    """Frames still queued at the end (an overloaded bus's backlog)."""
    trace: BusTrace
    transport_errors: int = 0

    @property
    def overloaded(self) -> bool:
        return self.offered > 1.0 or self.tx_overflow > 0


def bus_load(stats: BusStats, bitrate: int, pending: int) -> BusLoad:
    elapsed = stats.last_s - stats.first_s if stats.first_s is not None else 0.0
    latency = np.asarray(stats.latency_s) if stats.latency_s else np.zeros(1)
    scale = bitrate * elapsed if elapsed > 0 else float("inf")
    return BusLoad(
        bitrate=bitrate,
        frames=stats.frames,
        bits=stats.bits,
        elapsed_s=elapsed,
        load=min(1.0, stats.busy_s * bitrate / scale),
        offered=stats.queued_bits / scale,
        latency_p50_s=float(np.median(latency)),
        latency_p99_s=float(np.percentile(latency, 99)),
        latency_max_s=float(latency.max()),
        max_queue=stats.max_queue,
        dropped=stats.dropped,
        error_frames=stats.error_frames,
        lost_bus_off=stats.lost_bus_off,
        tx_overflow=stats.tx_overflow,
        undelivered=pending,
        trace=_trace(stats, bitrate),
        transport_errors=stats.transport_errors,
    )


def _trace(stats: BusStats, bitrate: int) -> BusTrace:
    ends = np.asarray(stats.end_s)
    if ends.size == 0:
        return BusTrace(np.zeros(0), np.zeros(0), np.asarray(stats.latency_s))
    first = stats.first_s if stats.first_s is not None else float(ends.min())
    edges = np.arange(first, float(ends.max()) + WINDOW_S, WINDOW_S)
    bits, _ = np.histogram(ends, bins=edges, weights=np.asarray(stats.frame_bits, dtype=float))
    return BusTrace(edges[:-1], bits / (bitrate * WINDOW_S), np.asarray(stats.latency_s))
