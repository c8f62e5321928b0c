"""Float <-> unsigned-integer quantization exactly as the Katz motor-controller firmware does it.

The firmware (bgkatz/motorcontrol, math_ops.c) computes in IEEE float32 and truncates:

    u = (int)((x - x_min) * (float)((1 << bits) - 1) / (x_max - x_min))      x clamped first
    x = (float)u * (x_max - x_min) / (float)((1 << bits) - 1) + x_min

Here the same operations run on numpy float32 scalars, each rounded to float32 as C's float
arithmetic rounds it, so the codes match the firmware's bit for bit, including at the truncation
boundaries (the tests check against an independent reference that computes in double and rounds
each step to float32).
"""

import math
from dataclasses import dataclass, field

import numpy as np

_F32 = np.float32


@dataclass(frozen=True, slots=True)
class Quantizer:
    """One field of `bits` bits covering [x_min, x_max]."""

    x_min: float
    x_max: float
    bits: int
    _lo: np.float32 = field(init=False, repr=False, compare=False)
    _clamp: tuple[float, float] = field(init=False, repr=False, compare=False)
    """The range in float32 values, as Python floats (for min/max)."""
    _span: np.float32 = field(init=False, repr=False, compare=False)
    _max_code: np.float32 = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo, hi = _F32(self.x_min), _F32(self.x_max)
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_clamp", (float(lo), float(hi)))
        object.__setattr__(self, "_span", hi - lo)
        object.__setattr__(self, "_max_code", _F32(self.max_code))

    @property
    def max_code(self) -> int:
        return (1 << self.bits) - 1

    @property
    def step(self) -> float:
        """Resolution: one code's worth of x."""
        return (self.x_max - self.x_min) / self.max_code

    def encode(self, x: float) -> int:
        """Clamp x to the range (NaN clamps to x_min, as fmaxf does) and truncate to a code."""
        lo = self._lo
        clamped = lo if math.isnan(x) else _F32(min(max(x, self._clamp[0]), self._clamp[1]))
        return min(int((clamped - lo) * self._max_code / self._span), self.max_code)

    def decode(self, code: int) -> float:
        return float(_F32(code) * self._span / self._max_code + self._lo)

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
