"""A QP as pieces: named variable blocks, named cost terms, named constraint row blocks.

    minimize   ½ xᵀ H x + gᵀ x
    subject to lower ≤ C x ≤ upper          (row blocks, each with a name)
               x_lb  ≤ x   ≤ x_ub           (bounds)

Building and solving are separate: the built problem is plain arrays that can be printed,
saved and re-solved by another backend; a failed solve raises `QpError` with it attached.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from motor_models.errors import HilError

FloatArray = NDArray[np.float64]
INFINITY = 1e20
"""Stand-in for ±∞ in bounds (OSQP treats ≥ 1e20 as infinite)."""


@dataclass
class QpProblem:
    """Dense QP data with labels for every variable block, cost term and row block.

    The bounds are held as DAQP takes them, simple bounds first: `bound_lower` =
    [x_lower; lower] (n + m,), likewise `bound_upper`; `x_lower`, `lower`, ... are views.
    """

    variables: dict[str, slice]
    hessian: FloatArray
    gradient: FloatArray
    constraint_matrix: FloatArray
    bound_lower: FloatArray
    bound_upper: FloatArray
    row_blocks: dict[str, slice] = field(default_factory=dict)
    cost_terms: list[str] = field(default_factory=list)

    @classmethod
    def empty(cls, variables: dict[str, int], rows: dict[str, int]) -> "QpProblem":
        """A zero problem with the given variable sizes and row-block sizes (fixed shape)."""
        var_slices, start = {}, 0
        for name, size in variables.items():
            var_slices[name] = slice(start, start + size)
            start += size
        row_slices, row = {}, 0
        for name, size in rows.items():
            row_slices[name] = slice(row, row + size)
            row += size
        n = start
        return cls(
            variables=var_slices,
            hessian=np.zeros((n, n)),
            gradient=np.zeros(n),
            constraint_matrix=np.zeros((row, n)),
            bound_lower=np.full(n + row, -INFINITY),
            bound_upper=np.full(n + row, INFINITY),
            row_blocks=row_slices,
        )

    @property
    def n_variables(self) -> int:
        return int(self.hessian.shape[0])

    @property
    def n_rows(self) -> int:
        return int(self.constraint_matrix.shape[0])

    @property
    def x_lower(self) -> FloatArray:
        return self.bound_lower[: self.n_variables]

    @property
    def x_upper(self) -> FloatArray:
        return self.bound_upper[: self.n_variables]

    @property
    def lower(self) -> FloatArray:
        """Lower bounds of the rows C x."""
        return self.bound_lower[self.n_variables :]

    @property
    def upper(self) -> FloatArray:
        """Upper bounds of the rows C x."""
        return self.bound_upper[self.n_variables :]

    def add_cost(
        self, name: str, var: str, hessian: FloatArray, gradient: FloatArray | float
    ) -> None:
        """Add ½ x_vᵀ H x_v + gᵀ x_v over one variable block."""
        block = self.variables[var]
        self.hessian[block, block] += hessian
        self.gradient[block] += gradient
        self.cost_terms.append(name)

    def set_rows(
        self,
        block: str,
        coefficients: dict[str, FloatArray],
        lower: FloatArray | float = -INFINITY,
        upper: FloatArray | float = INFINITY,
    ) -> None:
        """Fill a row block: lower ≤ Σ_v C_v x_v ≤ upper."""
        rows = self.row_blocks[block]
        self.constraint_matrix[rows] = 0.0  # blocks not given are zero
        for var, matrix in coefficients.items():
            self.constraint_matrix[rows, self.variables[var]] = matrix
        n = self.n_variables
        at = slice(n + rows.start, n + rows.stop)
        self.bound_lower[at] = lower
        self.bound_upper[at] = upper

    def set_bounds(self, var: str, lower: FloatArray | float, upper: FloatArray | float) -> None:
        block = self.variables[var]  # simple bounds come first in bound_lower/upper
        self.bound_lower[block] = lower
        self.bound_upper[block] = upper

    def reset(self) -> None:
        """Zero the cost for a new tick (the shape and the row values stay until overwritten)."""
        self.hessian.fill(0.0)
        self.gradient.fill(0.0)
        self.cost_terms.clear()

    def violation(self, x: FloatArray) -> float:
        """Largest violation at x, each row scaled by its size: (C_i x − u_i) / (‖C_i‖ ‖x‖∞ + 1),
        bounds absolute. 0 when feasible; comparable with a solver's relative tolerance."""
        cx = self.constraint_matrix @ x
        scale = (
            np.linalg.norm(self.constraint_matrix, axis=1) * max(1.0, float(np.max(np.abs(x))))
            + 1.0
        )
        parts = [
            (self.lower - cx) / scale,
            (cx - self.upper) / scale,
            self.x_lower - x,
            x - self.x_upper,
        ]
        return float(max(0.0, *(float(np.max(p, initial=0.0)) for p in parts)))

    def objective(self, x: FloatArray) -> float:
        return float(0.5 * x @ self.hessian @ x + self.gradient @ x)

    def describe(self) -> str:
        """A readable summary: blocks, sizes, costs."""
        lines = [f"QP: {self.n_variables} variables, {self.n_rows} rows"]
        lines += [f"  variable {name}: {s.stop - s.start}" for name, s in self.variables.items()]
        lines += [f"  rows {name}: {s.stop - s.start}" for name, s in self.row_blocks.items()]
        lines += [f"  cost {name}" for name in self.cost_terms]
        return "\n".join(lines)


@dataclass(frozen=True, slots=True)
class QpResult:
    x: FloatArray
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    """Wall time of the backend's update + solve, as seen from Python."""
    backend: str


class QpError(HilError):
    """A QP that did not solve; carries the problem and the backend's result."""

    def __init__(self, message: str, problem: QpProblem, result: QpResult | None = None) -> None:
        super().__init__(message)
        self.problem = problem
        self.result = result
