"""Desired trajectories: Bézier polynomials of a phase variable, and functions of time.

Bézier of degree n with coefficients α_k (rows), s ∈ [0, 1]:

    b(s)   = Σ α_k C(n,k) s^k (1-s)^(n-k)
    b'(s)  = n Σ (α_{k+1} - α_k) C(n-1,k) s^k (1-s)^(n-1-k)
    b''(s) = n(n-1) Σ (α_{k+2} - 2α_{k+1} + α_k) C(n-2,k) s^k (1-s)^(n-2-k)

With a phase s(t) = (t - t0)/T, time derivatives are ṡ = 1/T: ḃ = b' ṡ, b̈ = b'' ṡ².
"""

from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Desired:
    """A desired output value with its first two time derivatives."""

    value: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


def _bernstein(degree: int, s: float) -> FloatArray:
    k = np.arange(degree + 1)
    binomial = np.array([comb(degree, i) for i in k], dtype=np.float64)
    weights: FloatArray = binomial * s**k * (1.0 - s) ** (degree - k)
    return weights


class Bezier:
    """A vector Bézier polynomial; coefficients shape (degree + 1, dim)."""

    def __init__(self, coefficients: ArrayLike) -> None:
        alpha = np.asarray(coefficients, dtype=np.float64)
        if alpha.ndim == 1:
            alpha = alpha[:, None]
        if alpha.shape[0] < 3:
            raise ValueError("a Bézier trajectory needs degree >= 2 (3 or more coefficients)")
        self.alpha = alpha
        self.degree = alpha.shape[0] - 1
        self._d1 = self.degree * np.diff(alpha, axis=0)
        self._d2 = self.degree * (self.degree - 1) * np.diff(alpha, n=2, axis=0)

    def __call__(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """b(s), b'(s), b''(s) for s clipped to [0, 1]."""
        s = min(max(s, 0.0), 1.0)
        n = self.degree
        return (
            _bernstein(n, s) @ self.alpha,
            _bernstein(n - 1, s) @ self._d1,
            _bernstein(n - 2, s) @ self._d2,
        )

    def in_time(self, t_s: float, t0_s: float, duration_s: float) -> Desired:
        """The trajectory run over [t0, t0 + duration] with the phase s = (t - t0)/duration."""
        rate = 1.0 / duration_s
        value, d1, d2 = self((t_s - t0_s) * rate)
        return Desired(value, d1 * rate, d2 * rate**2)


@dataclass(frozen=True, slots=True)
class Sinusoid:
    """y(t) = offset + amplitude sin(2π f t + phase), per component."""

    offset: FloatArray
    amplitude: FloatArray
    frequency_hz: float
    phase_rad: float = 0.0

    def __call__(self, t_s: float) -> Desired:
        w = 2.0 * np.pi * self.frequency_hz
        angle = w * t_s + self.phase_rad
        return Desired(
            self.offset + self.amplitude * np.sin(angle),
            self.amplitude * w * np.cos(angle),
            -self.amplitude * w**2 * np.sin(angle),
        )


def constant(value: ArrayLike) -> Desired:
    v = np.atleast_1d(np.asarray(value, dtype=np.float64))
    return Desired(v, np.zeros_like(v), np.zeros_like(v))
