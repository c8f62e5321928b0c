"""The clocks a timed bus runs on: simulated time, set by the lock-step loop, or the wall."""

import time
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float: ...


class SimClock:
    """Simulated seconds; only `set` moves it (forward)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._now_s = start_s

    def now_s(self) -> float:
        return self._now_s

    def set(self, time_s: float) -> None:
        if time_s < self._now_s:
            raise ValueError(f"simulated time cannot go back ({time_s} < {self._now_s})")
        self._now_s = time_s


class WallClock:
    """`time.time()`, python-can's timestamp clock."""

    def now_s(self) -> float:
        return time.time()


WALL_CLOCK = WallClock()
"""The one wall clock (buses sharing a medium must share a clock)."""
