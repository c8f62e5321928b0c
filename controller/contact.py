"""Holonomic contacts eliminated from the dynamics, and ground-reaction-force constraints.

    M q̈ + h = B τ + J_hᵀ F,    J_h q̈ + J̇_h q̇ = 0,    Λ = J_h M⁻¹ J_hᵀ
    F  = A_h τ + b_h,          A_h = −Λ⁻¹ J_h M⁻¹ B,    b_h = Λ⁻¹ (J_h M⁻¹ h − J̇_h q̇)
    q̈  = Ā τ + b̄,              Ā = M⁻¹ (B + J_hᵀ A_h),  b̄ = M⁻¹ (J_hᵀ b_h − h)

Contacts are points with forces along `axes` ("xz" for a planar robot, "xyz" in 3D).
GRF constraints R F ≤ 0 (non-negative normal force, friction pyramid) become rows on τ:
R A_h τ ≤ −R b_h.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack

from controller.robot_model import ModelTerms
from motor_models.errors import HilError

FloatArray = NDArray[np.float64]
_AXIS_ROWS = {"xz": slice(0, 3, 2), "xyz": slice(0, 3)}
"""Rows of a 3D point Jacobian that carry contact force, as slices (cheaper than index lists)."""


@dataclass(frozen=True, slots=True)
class ConstrainedDynamics:
    accel_matrix: FloatArray
    """Ā (nv, nu)."""
    accel_offset: FloatArray
    """b̄ (nv,)."""
    force_matrix: FloatArray
    """A_h (n_contacts · d, nu); forces stacked per contact in `axes` order."""
    force_offset: FloatArray
    """b_h (n_contacts · d,)."""


def friction_pyramid(axes: str, friction_coefficient: float) -> FloatArray:
    """R with R F ≤ 0 ⇔ F_z ≥ 0 and |F_t| ≤ μ F_z for each tangential axis t."""
    if axes not in ("xz", "xyz"):
        raise ValueError(f"contact axes must be 'xz' or 'xyz', got {axes!r}")
    mu = friction_coefficient
    if axes == "xz":
        return np.array([[0.0, -1.0], [1.0, -mu], [-1.0, -mu]])
    return np.array(
        [
            [0.0, 0.0, -1.0],
            [1.0, 0.0, -mu],
            [-1.0, 0.0, -mu],
            [0.0, 1.0, -mu],
            [0.0, -1.0, -mu],
        ]
    )


def constrained_dynamics(
    terms: ModelTerms, contacts: Sequence[str], axes: str = "xz"
) -> ConstrainedDynamics:
    """Ā, b̄, A_h, b_h for the given stance contacts (none: free dynamics, F empty).

    The equations of motion and the contact constraint form one linear system in (q̈, F),

        [M   −J_hᵀ] [q̈]   [B] τ + [   −h   ]
        [J_h    0 ] [F] = [0]     [−J̇_h q̇],

    solved at once (LAPACK dgesv) for both right-hand columns: its solution's rows are [Ā | b̄] and
    [A_h | b_h], the closed forms above. At nv = 7 one direct LAPACK call costs a few µs where a
    chain of numpy solves and products costs tens.
    """
    nv, nu = terms.actuation.shape
    rows = _AXIS_ROWS[axes]
    d = len(range(3)[rows])  # force components per contact
    n = nv + d * len(contacts)
    system, rhs = np.zeros((n, n)), np.zeros((n, nu + 1))
    system[:nv, :nv] = terms.mass_matrix
    rhs[:nv, :nu], rhs[:nv, nu] = terms.actuation, -terms.bias
    for k, name in enumerate(contacts):
        frame, at = terms.frames[name], slice(nv + d * k, nv + d * (k + 1))
        system[at, :nv] = frame.linear_jacobian[rows]
        rhs[at, nu] = -frame.linear_drift[rows]
    system[:nv, nv:] = -system[nv:, :nv].T
    _, _, solution, info = lapack.dgesv(system, rhs)
    if info != 0:
        raise HilError(
            f"contact dynamics singular (LAPACK dgesv info {info}): "
            "redundant contacts or a singular mass matrix"
        )
    return ConstrainedDynamics(
        solution[:nv, :nu], solution[:nv, nu], solution[nv:, :nu], solution[nv:, nu]
    )


@cache
def _pyramid_block(axes: str, friction_coefficient: float, n_contacts: int) -> FloatArray:
    """Block diagonal of one friction pyramid per contact (cached: called every tick)."""
    pyramid = friction_pyramid(axes, friction_coefficient)
    block: FloatArray = np.kron(np.eye(n_contacts), pyramid).astype(np.float64)
    return block


def grf_rows(
    dynamics: ConstrainedDynamics, n_contacts: int, axes: str, friction_coefficient: float
) -> tuple[FloatArray, FloatArray]:
    """(A_GRF, b_GRF) with A_GRF τ ≤ b_GRF, for every stance contact."""
    if n_contacts == 0:
        return np.zeros((0, dynamics.force_matrix.shape[1])), np.zeros(0)
    block = _pyramid_block(axes, friction_coefficient, n_contacts)
    return block @ dynamics.force_matrix, -block @ dynamics.force_offset
