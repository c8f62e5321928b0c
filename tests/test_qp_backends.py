"""The QP backends on small problems built by hand (real OSQP, DAQP, ...; no controller)."""

import numpy as np
import pytest

from controller.qp import QpError, QpProblem, available_backends, make_backend
from controller.qp.backends import OsqpBackend

RELAXATION_PENALTY = 1e6


def clf_like(seed: int) -> QpProblem:
    """A CLF-QP's shape: a torque block, a relaxation with a large penalty, a CLF row that
    binds (τ-row − δ ≤ −1) and two more rows."""
    rng = np.random.default_rng(seed)
    problem = QpProblem.empty({"tau": 4, "delta": 1}, {"clf": 1, "grf": 2})
    a = rng.normal(size=(4, 4))
    problem.add_cost("output", "tau", a.T @ a + 0.1 * np.eye(4), rng.normal(size=4))
    problem.add_cost("relaxation", "delta", np.array([[RELAXATION_PENALTY]]), 0.0)
    problem.set_rows("clf", {"tau": rng.normal(size=(1, 4)), "delta": -np.ones((1, 1))}, upper=-1.0)
    problem.set_rows("grf", {"tau": rng.normal(size=(2, 4))}, upper=np.array([0.5, 0.5]))
    problem.set_bounds("tau", -5.0, 5.0)
    return problem


def test_osqp_cost_is_scaled_by_the_median_diagonal_not_the_penalty() -> None:
    problem = clf_like(0)
    diagonal = np.diag(problem.hessian)
    median = float(np.median(diagonal))
    assert median < 1e3 < RELAXATION_PENALTY  # the penalty is the max, far from the median
    hessian, gradient = OsqpBackend._normalized_cost(problem)
    np.testing.assert_allclose(hessian * median, problem.hessian, rtol=1e-15)
    np.testing.assert_allclose(gradient * median, problem.gradient, rtol=1e-15)
    assert np.median(np.diag(hessian)) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(5))
def test_osqp_setup_and_update_solve_the_same_scaled_problem(seed: int) -> None:
    """The first solve sets the workspace up, the second updates it with the same problem and is
    warm-started at the first's solution (primal and dual): if setup and update see the same
    cost, that start already meets the tolerances at OSQP's first termination check."""
    problem = clf_like(seed)
    backend = OsqpBackend()
    first = backend.solve(problem)
    workspace = backend._solver
    second = backend.solve(problem)
    assert backend._solver is workspace  # the second solve went through update()
    exact = make_backend("daqp").solve(problem)
    assert first.success and second.success and exact.success
    assert second.iterations <= workspace.settings.check_termination, (
        f"warm-started at its own solution, the update took {second.iterations} iterations"
    )
    np.testing.assert_allclose(second.x, first.x, atol=1e-7)
    np.testing.assert_allclose(second.x, exact.x, atol=1e-7)


def infeasible() -> QpProblem:
    """x0 + x1 ≥ 3 with both in [−1, 1]."""
    problem = QpProblem.empty({"x": 2}, {"row": 1})
    problem.add_cost("quad", "x", np.eye(2), np.zeros(2))
    problem.set_rows("row", {"x": np.array([[1.0, 1.0]])}, lower=3.0)
    problem.set_bounds("x", -1.0, 1.0)
    return problem


@pytest.mark.parametrize("name", ["daqp", "osqp", "proxqp", "qpoases"])
def test_a_failed_solve_raises_qp_error_with_the_problem(name: str) -> None:
    if name not in available_backends():
        pytest.fail(f"{name} should be installed by the dev extra")
    problem = infeasible()
    backend = make_backend(name)
    with pytest.raises(QpError, match=rf"{name}: QP did not solve") as caught:
        backend.solve(problem)
    error = caught.value
    assert isinstance(error.problem, QpProblem)
    np.testing.assert_array_equal(error.problem.constraint_matrix, problem.constraint_matrix)
    np.testing.assert_array_equal(error.problem.bound_lower, problem.bound_lower)
    assert error.problem.cost_terms == ["quad"]
    assert error.result is not None and not error.result.success
    assert error.result.backend == name and error.result.status in str(error)
    problem.reset()  # the controller reuses its problem next tick; the error keeps this one
    assert error.problem.cost_terms == ["quad"] and error.problem.hessian[0, 0] == 1.0
    # the same backend still solves a feasible problem afterwards
    problem.add_cost("quad", "x", np.eye(2), -0.5 * np.ones(2))
    problem.set_rows("row", {"x": np.array([[1.0, 1.0]])}, lower=1.0)
    np.testing.assert_allclose(backend.solve(problem).x, [0.5, 0.5], atol=1e-6)
