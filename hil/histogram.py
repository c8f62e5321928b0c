"""A streaming histogram of times (tick lateness, compute, frame latency): fixed memory however
long the run. A 1 kHz loop that kept every tick's timings in lists grew by megabytes a minute;
this keeps counts per 0.2 % bin, so a percentile read off it is within 0.1 % of the exact one.
"""

import math
from array import array
from collections.abc import Iterable

import numpy as np

FLOOR_S = 1e-6
BIN_RATIO = 1.002
"""Bins: bin i holds [floor · ratio^i, floor · ratio^(i+1)), each 0.2 %
wider than the one below (a percentile read off it is within 0.1 % of the exact one: 0.2 µs
at 200 µs), 347 bins a factor of 2."""
_LOG_RATIO = math.log(BIN_RATIO)
_CHUNK = 256
"""Bins the histogram grows by, at least, when a latency falls outside its range."""


class Histogram:
    """Times counted in geometric bins (`BIN_RATIO`), kept from the lowest bin seen to the
    highest: its size follows the values' range (8 bytes a bin, ~2.8 kB a factor of 2), not
    their number. Count, sum, minimum and maximum are exact; values at or below `FLOOR_S`
    (zero, negative) share the lowest bin."""

    def __init__(self) -> None:
        self.count = 0
        self.total_s = 0.0
        self.min_s = math.inf
        self.max_s = -math.inf
        self._low = 0
        """Bin index of `_counts[0]`."""
        self._counts = array("q")

    def add(self, value_s: float) -> None:
        index = int(math.log(max(value_s, FLOOR_S) / FLOOR_S) // _LOG_RATIO)
        at = index - self._low
        counts = self._counts
        if self.count == 0:
            self._low, at = index - _CHUNK // 2, _CHUNK // 2
            counts.frombytes(bytes(8 * _CHUNK))
        elif at < 0:  # grown by a chunk at least, so that a slow drift is not a copy a frame
            extra = max(-at, _CHUNK)
            self._counts = counts = array("q", bytes(8 * extra)) + counts
            self._low -= extra
            at += extra
        elif at >= len(counts):
            counts.frombytes(bytes(8 * max(at + 1 - len(counts), _CHUNK)))
        counts[at] += 1
        self.count += 1
        self.total_s += value_s
        if value_s < self.min_s:
            self.min_s = value_s
        if value_s > self.max_s:
            self.max_s = value_s

    def extend(self, values_s: Iterable[float]) -> None:
        for value_s in values_s:
            self.add(value_s)

    def __len__(self) -> int:
        return self.count

    @property
    def mean_s(self) -> float:
        return self.total_s / self.count if self.count else math.nan

    def bins(self) -> tuple[np.ndarray, np.ndarray]:
        """(edges (n + 1,), counts (n,)) from the lowest occupied bin to the highest."""
        if self.count == 0:
            return np.zeros(0), np.zeros(0, dtype=np.int64)
        counts = np.array(self._counts, dtype=np.int64)
        occupied = np.flatnonzero(counts)
        first, last = int(occupied[0]), int(occupied[-1])
        index = np.arange(self._low + first, self._low + last + 2)
        edges = FLOOR_S * BIN_RATIO ** index.astype(np.float64)
        return edges, counts[first : last + 1]

    def percentile_s(self, q: float) -> float:
        """As `np.percentile(values, q)` (linear between the order statistics), each order
        statistic read as its bin's geometric centre; inside [min, max]. 0 with no latency."""
        if self.count == 0:
            return 0.0
        edges, counts = self.bins()
        centres = np.sqrt(edges[:-1] * edges[1:])
        cumulative = np.cumsum(counts)
        rank = q / 100.0 * (self.count - 1)
        below = math.floor(rank)
        ranks = np.array([below, min(below + 1, self.count - 1)])
        lo, hi = centres[np.searchsorted(cumulative, ranks, side="right")]
        value = float(lo + (rank - below) * (hi - lo))
        return min(max(value, self.min_s), self.max_s)


def summary_us(values_s: "Histogram | Iterable[float]") -> tuple[float, float, float, int]:
    """(p50, p99, max, count) in µs of a histogram or of plain values (nan when empty)."""
    if not isinstance(values_s, Histogram):
        histogram = Histogram()
        histogram.extend(values_s)
        values_s = histogram
    if values_s.count == 0:
        return math.nan, math.nan, math.nan, 0
    p50, p99 = values_s.percentile_s(50), values_s.percentile_s(99)
    return p50 * 1e6, p99 * 1e6, values_s.max_s * 1e6, values_s.count
