"""Float <-> unsigned-integer quantization exactly as the Katz motor-controller firmware does it.

The firmware (bgkatz/motorcontrol, math_ops.c) computes in IEEE float32 and truncates:

    u = (int)((x - x_min) * (float)((1 << bits) - 1) / (x_max - x_min))      x clamped first
    x = (float)u * (x_max - x_min) / (float)((1 << bits) - 1) + x_min

Each operation is rounded to float32 here too (numpy float32 scalars), so the codes match the
firmware's bit for bit, including at the truncation boundaries.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Quantizer:
    """One field of `bits` bits covering [x_min, x_max]."""

    x_min: float
    x_max: float
    bits: int

    @property
    def max_code(self) -> int:
        return (1 << self.bits) - 1

    @property
    def step(self) -> float:
        """Resolution: one code's worth of x."""
        return (self.x_max - self.x_min) / self.max_code

    def encode(self, x: float) -> int:
        """Clamp x to the range (NaN clamps to x_min, as fmaxf does) and truncate to a code."""
        lo, hi = np.float32(self.x_min), np.float32(self.x_max)
        xf = np.float32(x) if not math.isnan(x) else lo
        xf = min(max(xf, lo), hi)
        span = hi - lo
        scaled = (xf - lo) * np.float32(self.max_code) / span
        return min(int(scaled), self.max_code)

    def decode(self, code: int) -> float:
        lo, hi = np.float32(self.x_min), np.float32(self.x_max)
        return float(np.float32(code) * (hi - lo) / np.float32(self.max_code) + lo)
