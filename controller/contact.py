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


def _spd_solve(matrix: FloatArray, rhs: FloatArray) -> FloatArray:
    """X with matrix X = rhs for a symmetric positive-definite matrix (M, or Λ)."""
    _, solution, info = lapack.dposv(matrix, rhs)
    if info != 0:
        raise HilError(
            f"matrix not positive definite (LAPACK dposv info {info}): "
            "singular mass matrix or redundant contacts"
        )
    result: FloatArray = solution
    return result


def constrained_dynamics(
    terms: ModelTerms, contacts: Sequence[str], axes: str = "xz"
) -> ConstrainedDynamics:
    """Ā, b̄, A_h, b_h for the given stance contacts (none: free dynamics, F empty).

    One Cholesky solve (LAPACK dposv) of M against [B | h | J_hᵀ] and one of Λ: at nv = 7 a
    direct LAPACK call costs ~1.5 µs where numpy.linalg.solve costs ~5 and scipy's wrappers tens.
    """
    nu = terms.actuation.shape[1]
    rows = _AXIS_ROWS[axes]
    jac = (
        np.vstack([terms.frames[c].linear_jacobian[rows] for c in contacts])
        if contacts
        else np.zeros((0, terms.mass_matrix.shape[0]))
    )
    solved = _spd_solve(terms.mass_matrix, np.column_stack([terms.actuation, terms.bias, jac.T]))
    minv_b, minv_h, minv_jt = solved[:, :nu], solved[:, nu], solved[:, nu + 1 :]
    if not contacts:
        return ConstrainedDynamics(minv_b, -minv_h, np.zeros((0, nu)), np.zeros(0))
    drift = np.concatenate([terms.frames[c].linear_drift[rows] for c in contacts])
    lam_solved = _spd_solve(jac @ minv_jt, np.column_stack([jac @ minv_b, jac @ minv_h - drift]))
    force_matrix, force_offset = -lam_solved[:, :nu], lam_solved[:, nu]
    return ConstrainedDynamics(
        minv_b + minv_jt @ force_matrix,
        minv_jt @ force_offset - minv_h,
        force_matrix,
        force_offset,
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
