"""CLF-QP, Eq. 2.27 and its relaxed form 2.32.

    τ*, δ* = argmin  ‖A τ + L_f − μ_ref‖² + p δ²
             s.t.    A_CLF τ ≤ b_CLF + δ,   A_CLF = L_G V · A,
                     b_CLF = −(γ/ε) V − L_F V − L_G V · L_f
                     A_GRF τ ≤ b_GRF,   τ_lb(q̇) ≤ τ ≤ τ_ub(q̇)

δ is free, as in the source: a negative δ only tightens the CLF row and costs p δ², so δ* ≥ 0
at the optimum without a bound (a bound δ ≥ 0 would be degenerate whenever the CLF row is
inactive). `relaxed: false` drops δ (the hard CLF constraint of 2.27).

μ_ref = [0; −K_P Y2 − K_D Ẏ2] (`reference_kp2`, `reference_kd2`) is not in the source, where the
cost is ‖μ‖² = τᵀAᵀAτ + 2 L_fᵀ A τ + const (all gains 0). The minimum-norm μ drives each output
only as hard as the one CLF row demands of V; the reference asks the outputs it names to track
at their own rate where the bounds allow, and the CLF row still bounds V̇.
"""

from collections.abc import Sequence

import numpy as np

from controller.clf import ResClf
from controller.outputs import Output
from controller.qp import QpBackend, QpProblem
from controller.robot_model import RobotModel
from controller.settings import ClfSettings
from controller.task import OutputQpController, TaskTerms, gain_vector, output_feedback_gain
from motor_models.envelope import TorqueEnvelope


class ClfQp(OutputQpController):
    def __init__(
        self,
        robot: RobotModel,
        rd1_outputs: Sequence[Output],
        rd2_outputs: Sequence[Output],
        envelope: TorqueEnvelope,
        settings: ClfSettings | None = None,
        backend: QpBackend | None = None,
        command_latency_s: float = 0.0,
        heading: Output | None = None,
    ) -> None:
        """`settings`: None for the defaults (the walking controller's); `backend`: None for
        DAQP."""
        settings = ClfSettings() if settings is None else settings
        super().__init__(
            robot,
            rd1_outputs,
            rd2_outputs,
            envelope,
            settings,
            backend,
            command_latency_s,
            heading,
        )
        self._reference_gain = output_feedback_gain(
            np.zeros(self.n_rd1),
            gain_vector(settings.reference_kp2, self.n_rd2, "reference_kp2"),
            gain_vector(settings.reference_kd2, self.n_rd2, "reference_kd2"),
        )
        self.clf = ResClf(self.n_rd1, self.n_rd2, settings.epsilon, method=settings.clf_method)
        self.relaxation_penalty = settings.relaxation_penalty
        self.relaxed = settings.relaxed
        self._relaxation_weight = np.array([[2.0 * settings.relaxation_penalty]])
        self._delta_column = -np.ones((1, 1))  # A_CLF τ − δ ≤ b_CLF
        variables = {"tau": robot.nu, **({"delta": 1} if self.relaxed else {})}
        self.problem = QpProblem.empty(variables, {"clf": 1, "grf": self.grf_row_count})

    def _add_objective(self, problem: QpProblem, task: TaskTerms) -> float:
        """‖μ − μ_ref‖² = ‖A τ + L_f + K η‖², the relaxation p δ², and the CLF row; returns V."""
        clf = self.clf.evaluate(task.eta)
        a_clf = (clf.LgV @ task.decoupling)[None, :]
        b_clf = -self.clf.rate * clf.V - clf.LfV - clf.LgV @ task.drift
        residual = task.drift + self._reference_gain @ task.eta
        self._add_output_cost(problem, "output_tracking", task, residual)
        if self.relaxed:
            problem.add_cost("relaxation", "delta", self._relaxation_weight, 0.0)
            problem.set_rows("clf", {"tau": a_clf, "delta": self._delta_column}, upper=b_clf)
        else:
            problem.set_rows("clf", {"tau": a_clf}, upper=b_clf)
        return clf.V
