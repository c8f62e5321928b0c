"""QP backends behind one interface, each keeping what it can between ticks.

- `daqp` (default): DAQP, a dual active-set solver for small dense QPs. Exact (it finds the
  active set; solutions agree with qpOASES to ~1e-12) and the fastest here: 12 µs median per
  walker CLF-QP/TSC-QP against OSQP's 50-270 µs (`bench/bench_controllers.py`). Cold-started each
  tick; at 5 variables a warm start has nothing left to save.
- `osqp`: one OSQP workspace per controller, set up on the first solve with the problem's dense
  pattern (every entry stored, so the sparsity never changes); afterwards only values are updated
  (`update(Px=, Ax=, q=, l=, u=)`) and the previous solution warm-starts the next. The cost is
  normalized (median nonzero |H_ii| = 1), in the setup and in every update alike. Tolerances eps_abs
  = eps_rel = 1e-8 (`OsqpSettings`' defaults), no polishing: OSQP's default 1e-3 leaves ~2e-3 errors
  in x, too loose for torques, and OSQP 1.1 prints "Polishing not needed" on every solve without
  active constraints, verbose or not. On the walker's TSC-QP it matches DAQP to 2e-5 N·m; on CLF-QPs
  with a large relaxation penalty ADMM is badly conditioned (errors up to ~1e-4 N·m on the bench's
  recorded walk; ~0.2 N·m with the former scaling, by max |H_ii| and not in the setup), which is why
  it is not the default.
- `proxqp` (proxsuite, dense) and `qpoases` (the source's solver, via casadi): optional, from the
  `solvers` extra, for comparison.
"""

import copy
import importlib.util
import time
from abc import ABC, abstractmethod
from typing import Any

import numpy as np
import scipy.sparse as sp

from controller.qp.problem import FloatArray, QpError, QpProblem, QpResult
from controller.settings import OsqpSettings, ProxqpSettings
from motor_models.errors import ConfigError

OSQP_FIXED_SETTINGS: dict[str, Any] = {"polishing": False, "verbose": False, "warm_starting": True}
"""Besides `OsqpSettings` (tolerances, iteration limit)."""


class QpBackend(ABC):
    """Solves problems of one fixed shape, tick after tick."""

    name: str

    def solve(self, problem: QpProblem) -> QpResult:
        """The solution, or `QpError` when the backend did not solve the problem (infeasible,
        iteration limit, ...) or returned a non-finite x; the error carries a copy of the
        problem as it was (a controller refills its problem every tick) and the result."""
        start = time.perf_counter()
        x, status, success, iterations = self._solve(problem)
        elapsed = time.perf_counter() - start
        if success and not np.all(np.isfinite(x)):
            success, status = False, f"{status} (non-finite solution)"
        result = QpResult(x, status, success, iterations, elapsed, self.name)
        if not success:
            raise QpError(
                f"{self.name}: QP did not solve ({status})", copy.deepcopy(problem), result
            )
        return result

    @abstractmethod
    def _solve(self, problem: QpProblem) -> tuple[FloatArray, str, bool, int]: ...


def _stacked(problem: QpProblem) -> tuple[FloatArray, FloatArray, FloatArray]:
    """[C; I] with its bounds: OSQP-style one-sided form l ≤ A x ≤ u."""
    a = np.vstack([problem.constraint_matrix, np.eye(problem.n_variables)])
    lower = np.concatenate([problem.lower, problem.x_lower])
    upper = np.concatenate([problem.upper, problem.x_upper])
    return a, lower, upper


class OsqpBackend(QpBackend):
    name = "osqp"

    def __init__(self, settings: OsqpSettings | None = None) -> None:
        settings = OsqpSettings() if settings is None else settings
        self.settings = {**settings.model_dump(), **OSQP_FIXED_SETTINGS}
        self._solver: Any = None
        self._p_index: tuple[np.ndarray, np.ndarray] | None = None
        self._a_index: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _dense_csc(shape: tuple[int, int], upper: bool) -> sp.csc_matrix:
        """A CSC pattern holding every entry (upper triangle only for the Hessian)."""
        mask = np.triu(np.ones(shape)) if upper else np.ones(shape)
        pattern = sp.csc_matrix(mask)
        pattern.sort_indices()
        return pattern

    @staticmethod
    def _normalized_cost(problem: QpProblem) -> tuple[FloatArray, FloatArray]:
        """The cost scaled so that the median nonzero |H_ii| is 1: the same minimizer, and
        OSQP's absolute tolerances mean the same thing whatever the units of the outputs. (The
        median, not the max: a large relaxation penalty must not shrink the torque block.)"""
        diagonal = np.abs(np.diag(problem.hessian))
        diagonal = diagonal[diagonal > 0.0]
        if diagonal.size == 0:
            return problem.hessian, problem.gradient
        scale = float(np.median(diagonal))
        return problem.hessian / scale, problem.gradient / scale

    @staticmethod
    def _values(matrix: FloatArray, index: tuple[np.ndarray, np.ndarray]) -> FloatArray:
        return np.ascontiguousarray(matrix[index])

    def _solve(self, problem: QpProblem) -> tuple[FloatArray, str, bool, int]:
        import osqp

        a, lower, upper = _stacked(problem)
        hessian, gradient = self._normalized_cost(problem)
        if self._solver is None:
            p_pattern = self._dense_csc(problem.hessian.shape, upper=True)
            a_pattern = self._dense_csc(a.shape, upper=False)
            self._p_index = _csc_index(p_pattern)
            self._a_index = _csc_index(a_pattern)
            p_pattern.data = self._values(hessian, self._p_index)
            a_pattern.data = self._values(a, self._a_index)
            self._solver = osqp.OSQP()
            self._solver.setup(
                P=p_pattern, q=gradient, A=a_pattern, l=lower, u=upper, **self.settings
            )
        else:
            assert self._p_index is not None and self._a_index is not None
            self._solver.update(
                Px=self._values(hessian, self._p_index),
                Ax=self._values(a, self._a_index),
                q=gradient,
                l=lower,
                u=upper,
            )
        result = self._solver.solve(raise_error=False)
        status = str(result.info.status)
        success = status == "solved"
        return np.array(result.x, dtype=np.float64), status, success, int(result.info.iter)


def _csc_index(pattern: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of every stored entry, in CSC order."""
    cols = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr))
    return pattern.indices.copy(), cols


_DAQP_EXITFLAGS = {
    1: "solved",
    2: "solved (soft constraints)",
    -1: "primal infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
    -5: "nonconvex",
    -6: "initial working set overdetermined",
}


class DaqpBackend(QpBackend):
    name = "daqp"

    def _solve(self, problem: QpProblem) -> tuple[FloatArray, str, bool, int]:
        import daqp

        x, _, exitflag, info = daqp.solve(  # the first n bounds are simple bounds on x
            problem.hessian,
            problem.gradient,
            problem.constraint_matrix,
            problem.bound_upper,
            problem.bound_lower,
            np.zeros(problem.bound_upper.shape[0], dtype=np.int32),  # all constraints inequalities
        )
        success = exitflag >= 1
        return (
            np.asarray(x, dtype=np.float64),
            f"exitflag {exitflag}",
            success,
            int(info["iterations"]),
        )


class ProxqpBackend(QpBackend):
    name = "proxqp"

    def __init__(self, settings: ProxqpSettings | None = None) -> None:
        settings = ProxqpSettings() if settings is None else settings
        self.eps_abs = settings.eps_abs
        self.max_iter = settings.max_iter
        self._qp: Any = None

    def _solve(self, problem: QpProblem) -> tuple[FloatArray, str, bool, int]:
        import proxsuite

        a, lower, upper = _stacked(problem)
        if self._qp is None:
            self._qp = proxsuite.proxqp.dense.QP(problem.n_variables, 0, a.shape[0])
            self._qp.settings.eps_abs = self.eps_abs
            self._qp.settings.eps_rel = 0.0
            self._qp.settings.max_iter = self.max_iter
            self._qp.init(problem.hessian, problem.gradient, None, None, a, lower, upper)
        else:
            self._qp.update(problem.hessian, problem.gradient, None, None, a, lower, upper)
        self._qp.solve()
        info = self._qp.results.info
        status = str(info.status).rsplit(".", 1)[-1]
        success = status == "PROXQP_SOLVED"
        return np.array(self._qp.results.x), status, success, int(info.iter)


class QpoasesBackend(QpBackend):
    """qpOASES through casadi's conic interface, hot-started by casadi between calls."""

    name = "qpoases"

    def __init__(self) -> None:
        self._solver: Any = None

    def _solve(self, problem: QpProblem) -> tuple[FloatArray, str, bool, int]:
        import casadi

        if self._solver is None:
            n, m = problem.n_variables, problem.n_rows
            self._solver = casadi.conic(
                "qp",
                "qpoases",
                {"h": casadi.Sparsity.dense(n, n), "a": casadi.Sparsity.dense(m, n)},
                {"printLevel": "none", "error_on_fail": False},
            )
        result = self._solver(
            h=problem.hessian,
            g=problem.gradient,
            a=problem.constraint_matrix,
            lba=problem.lower,
            uba=problem.upper,
            lbx=problem.x_lower,
            ubx=problem.x_upper,
        )
        stats = self._solver.stats()
        success = bool(stats.get("success", False))
        x = np.array(result["x"]).reshape(-1)
        return x, str(stats.get("return_status", "")), success, int(stats.get("iter_count", -1))


_BACKENDS: dict[str, tuple[type[QpBackend], str]] = {
    "daqp": (DaqpBackend, "daqp"),
    "osqp": (OsqpBackend, "osqp"),
    "proxqp": (ProxqpBackend, "proxsuite"),
    "qpoases": (QpoasesBackend, "casadi"),
}


def available_backends() -> list[str]:
    """Backends whose package is installed."""
    return [name for name, (_, module) in _BACKENDS.items() if importlib.util.find_spec(module)]


def make_backend(
    name: str, osqp: OsqpSettings | None = None, proxqp: ProxqpSettings | None = None
) -> QpBackend:
    """The backend `name`; OSQP and ProxQP with their settings (None: the defaults)."""
    if name not in _BACKENDS:
        raise ConfigError(f"unknown QP backend {name!r} (known: {', '.join(_BACKENDS)})")
    cls, module = _BACKENDS[name]
    if importlib.util.find_spec(module) is None:
        raise ConfigError(
            f"QP backend {name!r} needs the {module} package: pip install 'qp-hil[solvers]'"
        )
    if cls is OsqpBackend:
        return OsqpBackend(osqp)
    if cls is ProxqpBackend:
        return ProxqpBackend(proxqp)
    return cls()
