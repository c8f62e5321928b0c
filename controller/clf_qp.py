"""CLF-QP, Eq. 2.27 and its relaxed form 2.32.

    τ*, δ* = argmin  τᵀAᵀAτ + 2 L_fᵀ A τ + p δ²
             s.t.    A_CLF τ ≤ b_CLF + δ,   A_CLF = L_G V · A,
                     b_CLF = −(γ/ε) V − L_F V − L_G V · L_f
                     A_GRF τ ≤ b_GRF,   τ_lb(q̇) ≤ τ ≤ τ_ub(q̇)

δ is free, as in the source: a negative δ only tightens the CLF row and costs p δ², so δ* ≥ 0
at the optimum without a bound (a bound δ ≥ 0 would be degenerate whenever the CLF row is
inactive). `relaxed=False` drops δ (the hard CLF constraint of 2.27).
"""

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from controller.clf import ResClf
from controller.outputs import Output
from controller.qp import QpProblem
from controller.robot_model import RobotModel
from controller.task import OutputQpController, TaskTerms
from motor_models.envelope import TorqueEnvelope


class ClfQp(OutputQpController):
    def __init__(
        self,
        robot: RobotModel,
        rd1_outputs: Sequence[Output],
        rd2_outputs: Sequence[Output],
        envelope: TorqueEnvelope,
        epsilon: float = 0.1,
        relaxation_penalty: float = 1e6,
        relaxed: bool = True,
        clf_method: Literal["care", "ctle"] = "ctle",
        **kwargs: Any,
    ) -> None:
        super().__init__(robot, rd1_outputs, rd2_outputs, envelope, **kwargs)
        self.clf = ResClf(self.n_rd1, self.n_rd2, epsilon, method=clf_method)
        self.relaxation_penalty = relaxation_penalty
        self.relaxed = relaxed
        self._relaxation_weight = np.array([[2.0 * relaxation_penalty]])
        self._delta_column = -np.ones((1, 1))  # A_CLF τ − δ ≤ b_CLF
        variables = {"tau": robot.nu, **({"delta": 1} if relaxed else {})}
        self.problem = QpProblem.empty(variables, {"clf": 1, "grf": self.grf_row_count})

    def _add_objective(self, problem: QpProblem, task: TaskTerms) -> float:
        """‖μ‖² = ‖A τ + L_f‖², the relaxation p δ², and the CLF row; returns V."""
        clf = self.clf.evaluate(task.eta)
        a_clf = (clf.LgV @ task.decoupling)[None, :]
        b_clf = -self.clf.rate * clf.V - clf.LfV - clf.LgV @ task.drift
        self._add_output_cost(problem, "output_tracking", task, task.drift)
        if self.relaxed:
            problem.add_cost("relaxation", "delta", self._relaxation_weight, 0.0)
            problem.set_rows("clf", {"tau": a_clf, "delta": self._delta_column}, upper=b_clf)
        else:
            problem.set_rows("clf", {"tau": a_clf}, upper=b_clf)
        return clf.V
