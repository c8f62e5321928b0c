"""A bus's load over a run, from what its medium counted."""

from dataclasses import dataclass

import numpy as np

from hil.bus.timing.medium import WINDOW_S, BusStats

__all__ = ["WINDOW_S", "BusLoad", "BusTrace", "bus_load"]


@dataclass(frozen=True)
class BusTrace:
    """The load over time, per `WINDOW_S` window, and the delivered frames' latencies as a
    histogram (`hil.histogram.Histogram`'s 0.2 % bins, lowest to highest occupied)."""

    window_start_s: np.ndarray
    load: np.ndarray
    """Bits ended in the window / (bitrate · window)."""
    latency_edges_s: np.ndarray
    """(n + 1,) bin edges."""
    latency_counts: np.ndarray
    """(n,) frames per bin."""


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
    latency = stats.latency
    scale = bitrate * elapsed if elapsed > 0 else float("inf")
    return BusLoad(
        bitrate=bitrate,
        frames=stats.frames,
        bits=stats.bits,
        elapsed_s=elapsed,
        load=min(1.0, stats.busy_s * bitrate / scale),
        offered=stats.queued_bits / scale,
        latency_p50_s=latency.percentile_s(50),
        latency_p99_s=latency.percentile_s(99),
        latency_max_s=latency.max_s if latency.count else 0.0,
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
    bits = stats.window_bits.bits
    first = stats.first_s if stats.first_s is not None else 0.0
    edges, counts = stats.latency.bins()
    return BusTrace(
        first + WINDOW_S * np.arange(bits.size), bits / (bitrate * WINDOW_S), edges, counts
    )
