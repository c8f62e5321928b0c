"""Rapidly exponentially stabilizing control Lyapunov function (RES-CLF), Eq. 2.16-2.24.

Output coordinates η = [Y1; Y2; Ẏ2] with η̇ = F η + G μ,

    F = [[0, 0, 0], [0, 0, I2], [0, 0, 0]]        G = [[I1, 0], [0, 0], [0, I2]]

P = Pᵀ > 0 from the CARE  FᵀP + PF − PGGᵀP + Q = 0,  or from the CTLE  AᵀP + PA + Q = 0 on the
closed loop A = F + G K of the feedback-linearizing law (2.19) at unit rate (K: μ1 = −Y1,
μ2 = −2Ẏ2 − Y2), which is Hurwitz as a CTLE needs.

ε is the RES-CLF time scale (small ε, fast convergence), as in the source's I_ε and γ/ε:

    I_ε = diag(I1, (1/ε) I2, I2),   P_ε = I_ε P I_ε,   V = ηᵀ P_ε η
    L_F V = ηᵀ (FᵀP_ε + P_ε F) η,   L_G V = 2 ηᵀ P_ε G,   condition V̇ ≤ −(γ/ε) V

In z = I_ε η the law μ = [−Y1/ε; −2Ẏ2/ε − Y2/ε²] gives ż = (1/ε) A z, so with the CTLE's P,
V̇ = −(1/ε) zᵀQz ≤ −(γ/ε) V for γ = λ_min(Q)/λ_max(P), the default γ. (The restatement in
controllers.md writes 2.19 with ε as a rate, μ = [−εY1; −2εẎ2 − ε²Y2]; it is the same law with
ε replaced by 1/ε. This module uses the RES-CLF convention throughout.)
"""

from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ClfValue:
    V: float
    LfV: float
    LgV: FloatArray
    """(o1 + o2,): row multiplying μ."""


class ResClf:
    def __init__(
        self,
        n_rd1: int,
        n_rd2: int,
        epsilon: float,
        method: Literal["care", "ctle"] = "ctle",
        Q: FloatArray | None = None,
        gamma: float | None = None,
    ) -> None:
        if epsilon <= 0:
            raise ValueError(f"epsilon must be positive, got {epsilon}")
        self.n_rd1, self.n_rd2, self.epsilon = n_rd1, n_rd2, epsilon
        n = n_rd1 + 2 * n_rd2
        i1, i2 = np.eye(n_rd1), np.eye(n_rd2)
        z12, z21 = np.zeros((n_rd1, n_rd2)), np.zeros((n_rd2, n_rd1))
        z22 = np.zeros((n_rd2, n_rd2))
        self.F = np.block([[np.zeros((n_rd1, n_rd1)), z12, z12], [z21, z22, i2], [z21, z22, z22]])
        self.G = np.block([[i1, z12], [z21, z22], [z21, i2]])
        self.Q = np.eye(n) if Q is None else np.asarray(Q, dtype=np.float64)
        if method == "care":
            self.P = scipy.linalg.solve_continuous_are(
                self.F, self.G, self.Q, np.eye(n_rd1 + n_rd2)
            )
        else:
            gain = np.block([[-i1, z12, z12], [z21, -i2, -2.0 * i2]])
            closed = self.F + self.G @ gain
            self.P = scipy.linalg.solve_continuous_lyapunov(closed.T, -self.Q)
        self.P = 0.5 * (self.P + self.P.T)
        eig_p = np.linalg.eigvalsh(self.P)
        if eig_p[0] <= 0:
            raise ValueError(f"P is not positive definite (smallest eigenvalue {eig_p[0]:g})")
        self.gamma = (
            float(np.linalg.eigvalsh(self.Q)[0] / eig_p[-1]) if gamma is None else float(gamma)
        )
        scale = np.concatenate([np.ones(n_rd1), np.full(n_rd2, 1.0 / epsilon), np.ones(n_rd2)])
        self.P_eps = scale[:, None] * self.P * scale[None, :]
        self._lf_matrix = self.F.T @ self.P_eps + self.P_eps @ self.F
        self._lg_matrix = 2.0 * self.P_eps @ self.G

    @property
    def rate(self) -> float:
        """γ/ε: the exponential rate the CLF condition enforces on V."""
        return self.gamma / self.epsilon

    def evaluate(self, eta: FloatArray) -> ClfValue:
        return ClfValue(
            float(eta @ self.P_eps @ eta),
            float(eta @ self._lf_matrix @ eta),
            eta @ self._lg_matrix,
        )
