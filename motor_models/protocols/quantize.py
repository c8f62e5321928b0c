"""Float <-> unsigned-integer quantization exactly as the Katz motor-controller firmware does it.

The firmware (bgkatz/motorcontrol, math_ops.c) computes in IEEE float32 and truncates:

    u = (int)((x - x_min) * (float)((1 << bits) - 1) / (x_max - x_min))      x clamped first
    x = (float)u * (x_max - x_min) / (float)((1 << bits) - 1) + x_min

Those operations run once per field range, on numpy float32 arrays over every code (each
rounded to float32 as C's float arithmetic rounds it), into two tables: each code's decoded
value, and the least double that encodes to each code. A decode is then a lookup and an encode a
bisection (0.10 and 0.38-0.45 µs, where the float32 scalar operations took 0.58 and 1.32 µs,
70 of them a lock-step tick). The codes match the firmware's bit for bit, the truncation
boundaries included: the tests check every boundary against an independent reference that
computes in double and rounds each step to float32.
"""

from __future__ import annotations

import math
from array import array
from bisect import bisect_right
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

_F32 = np.float32


def _ordered(values: NDArray[np.float32]) -> NDArray[np.int64]:
    """float32 values as integers in the same order (negative floats count down from −0)."""
    bits = values.view(np.int32).astype(np.int64)
    return np.where(bits >= 0, bits, -(bits & 0x7FFFFFFF))


def _unordered(keys: NDArray[np.int64]) -> NDArray[np.float32]:
    bits = np.where(keys >= 0, keys, (-keys) | 0x80000000)
    return (bits & 0xFFFFFFFF).astype(np.uint32).view(_F32)


@lru_cache(maxsize=64)
def _tables(x_min: float, x_max: float, bits: int) -> tuple[array[float], array[float]]:
    """(the value of each code, the least double whose code is c for c = 1 .. the top code).

    The least float32 y of each code is found by bisection over the float32s between x_min and
    x_max (in their integer order); a double x encodes from it on once it rounds to y or above,
    i.e. from the midpoint between y and the float32 below it (a tie rounds to the even one)."""
    lo, hi = _F32(x_min), _F32(x_max)
    span, top = hi - lo, _F32((1 << bits) - 1)
    decoded = np.arange(1 << bits, dtype=_F32) * span / top + lo

    def code(y: NDArray[np.float32]) -> NDArray[np.int64]:
        return ((y - lo) * top / span).astype(np.int64)

    highest = min(int(code(np.array([hi], _F32))[0]), (1 << bits) - 1)
    wanted = np.arange(1, highest + 1)
    first = np.full(highest, int(_ordered(np.array([lo], _F32))[0]))
    last = np.full(highest, int(_ordered(np.array([hi], _F32))[0]))
    while (first < last).any():
        middle = (first + last) // 2
        reached = code(_unordered(middle)) >= wanted
        last = np.where(reached, middle, last)
        first = np.where(reached, first, middle + 1)
    least = _unordered(first)
    below = np.nextafter(least, _F32(-np.inf)).astype(np.float64)
    midpoint = (below + least.astype(np.float64)) / 2.0
    even = (least.view(np.uint32) & 1) == 0
    thresholds = np.where(even, midpoint, np.nextafter(midpoint, np.inf))
    return array("d", decoded.astype(np.float64).tolist()), array("d", thresholds.tolist())


@dataclass(frozen=True, slots=True)
class Quantizer:
    """One field of `bits` bits covering [x_min, x_max]."""

    x_min: float
    x_max: float
    bits: int
    _decoded: array[float] = field(init=False, repr=False, compare=False)
    _thresholds: array[float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        decoded, thresholds = _tables(float(self.x_min), float(self.x_max), self.bits)
        object.__setattr__(self, "_decoded", decoded)
        object.__setattr__(self, "_thresholds", thresholds)

    @property
    def max_code(self) -> int:
        return (1 << self.bits) - 1

    @property
    def step(self) -> float:
        """Resolution: one code's worth of x."""
        return (self.x_max - self.x_min) / self.max_code

    def encode(self, x: float) -> int:
        """Clamp x to the range (NaN clamps to x_min, as fmaxf does) and truncate to a code."""
        if math.isnan(x):
            return 0
        return bisect_right(self._thresholds, x)

    def decode(self, code: int) -> float:
        """The value of a code in 0 .. max_code."""
        return self._decoded[code]

    def encode_within(self, x: float, lower: float, upper: float) -> int:
        """The code of x, moved by one code where its value falls outside [lower, upper]:
        truncation puts a negative x at the bound one step below it (−90 N·m is sent as
        −90.04), which the receiver would then clip. Bounds closer than one step keep x's code."""
        code = self.encode(x)
        if self.decode(code) < lower and code < self.max_code:
            if self.decode(code + 1) <= upper:
                return code + 1
        elif self.decode(code) > upper and code > 0 and self.decode(code - 1) >= lower:
            return code - 1
        return code
