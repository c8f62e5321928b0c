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


def _bernstein_to_monomial(degree: int) -> FloatArray:
    """M with b(s) = Σ_j (M α)_j s^j, from
    C(n,k) s^k (1-s)^(n-k) = Σ_j C(n,k) C(n-k,j-k) (-1)^(j-k) s^j."""
    m = np.zeros((degree + 1, degree + 1))
    for k in range(degree + 1):
        for j in range(k, degree + 1):
            m[j, k] = comb(degree, k) * comb(degree - k, j - k) * (-1.0) ** (j - k)
    return m


class Bezier:
    """A vector Bézier polynomial; coefficients shape (degree + 1, dim). Evaluated through its
    power-basis coefficients (one power vector per call): exact conversion, and a third of the
    cost of three Bernstein bases in Python at the degrees used here (≤ 7)."""

    def __init__(self, coefficients: ArrayLike) -> None:
        alpha = np.asarray(coefficients, dtype=np.float64)
        if alpha.ndim == 1:
            alpha = alpha[:, None]
        if alpha.shape[0] < 3:
            raise ValueError("a Bézier trajectory needs degree >= 2 (3 or more coefficients)")
        self.alpha = alpha
        n = self.degree = alpha.shape[0] - 1
        j = np.arange(n + 1, dtype=np.float64)[:, None]
        self._c0 = _bernstein_to_monomial(n) @ alpha
        self._c1 = (j[1:] * self._c0[1:]).copy()
        self._c2 = (j[2:] * (j[2:] - 1.0) * self._c0[2:]).copy()
        self._exponents = np.arange(n + 1, dtype=np.float64)

    def __call__(self, s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """b(s), b'(s), b''(s) for s clipped to [0, 1]."""
        s = min(max(s, 0.0), 1.0)
        n = self.degree
        powers = s**self._exponents
        return powers @ self._c0, powers[:n] @ self._c1, powers[: n - 1] @ self._c2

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
