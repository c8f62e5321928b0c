"""Float <-> unsigned-integer quantization exactly as the Katz motor-controller firmware does it.

The firmware (bgkatz/motorcontrol, math_ops.c) computes in IEEE float32 and truncates:

    u = (int)((x - x_min) * (float)((1 << bits) - 1) / (x_max - x_min))      x clamped first
    x = (float)u * (x_max - x_min) / (float)((1 << bits) - 1) + x_min

Here each operation is done in double and rounded to float32 (`_f32`), which gives the float32
result bit for bit (a double holds more than 2·24 + 2 bits, so the double rounding is exact for
+, −, ×, ÷), and the codes match the firmware's, including at the truncation boundaries.
"""

import math
import struct
from dataclasses import dataclass, field

_F32 = struct.Struct("<f")


def _f32(x: float) -> float:
    """Round a double to the nearest float32 (ties to even), as a C float assignment does."""
    value: float = _F32.unpack(_F32.pack(x))[0]
    return value


@dataclass(frozen=True, slots=True)
class Quantizer:
    """One field of `bits` bits covering [x_min, x_max]."""

    x_min: float
    x_max: float
    bits: int
    _lo: float = field(init=False, repr=False, compare=False)
    _hi: float = field(init=False, repr=False, compare=False)
    _span: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lo, hi = _f32(self.x_min), _f32(self.x_max)
        object.__setattr__(self, "_lo", lo)
        object.__setattr__(self, "_hi", hi)
        object.__setattr__(self, "_span", _f32(hi - lo))

    @property
    def max_code(self) -> int:
        return (1 << self.bits) - 1

    @property
    def step(self) -> float:
        """Resolution: one code's worth of x."""
        return (self.x_max - self.x_min) / self.max_code

    def encode(self, x: float) -> int:
        """Clamp x to the range (NaN clamps to x_min, as fmaxf does) and truncate to a code."""
        lo, hi = self._lo, self._hi
        clamped = lo if math.isnan(x) else _f32(min(max(x, lo), hi))
        scaled = _f32(_f32(_f32(clamped - lo) * self.max_code) / self._span)
        return min(int(scaled), self.max_code)

    def decode(self, code: int) -> float:
        return _f32(_f32(_f32(float(code) * self._span) / self.max_code) + self._lo)
