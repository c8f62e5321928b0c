"""TSC-QP, Eq. 2.41: task-space control on the outputs.

Ẏ = 𝒜 τ + ℬ  (here: the output-error derivatives A τ + L_f)
desired:  Ẏ1ᵈᵉˢ = −K_P1 Y1,   Ÿ2ᵈᵉˢ = −K_P2 Y2 − K_D2 Ẏ2
τ* = argmin ‖W^½ (A τ + L_f − Ẏᵈᵉˢ)‖²   s.t.  A_GRF τ ≤ b_GRF,  τ_lb(q̇) ≤ τ ≤ τ_ub(q̇)
(W = I unless `output_weights` says otherwise)
"""

from collections.abc import Sequence

import numpy as np

from controller.outputs import Output
from controller.qp import QpBackend, QpProblem
from controller.robot_model import RobotModel
from controller.settings import TscSettings
from controller.task import OutputQpController, TaskTerms, gain_vector, output_feedback_gain
from motor_models.envelope import TorqueEnvelope


class TscQp(OutputQpController):
    def __init__(
        self,
        robot: RobotModel,
        rd1_outputs: Sequence[Output],
        rd2_outputs: Sequence[Output],
        envelope: TorqueEnvelope,
        settings: TscSettings | None = None,
        backend: QpBackend | None = None,
        command_latency_s: float = 0.0,
        heading: Output | None = None,
    ) -> None:
        """`settings`: None for the defaults (the walking controller's; a gain vector must have
        one gain per output row, a scalar is repeated); `backend`: None for DAQP."""
        settings = TscSettings() if settings is None else settings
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
        self.kp1 = gain_vector(settings.kp1, self.n_rd1, "kp1")
        self.kp2 = gain_vector(settings.kp2, self.n_rd2, "kp2")
        self.kd2 = gain_vector(settings.kd2, self.n_rd2, "kd2")
        weights = gain_vector(settings.output_weights, self.n_rd1 + self.n_rd2, "output_weights")
        self.problem = QpProblem.empty({"tau": robot.nu}, {"grf": self.grf_row_count})
        self._gain = output_feedback_gain(self.kp1, self.kp2, self.kd2)
        self._row_scale = np.sqrt(weights)
        """W^½ on A's rows and the residual's (W = I leaves the cost bit for bit: x · 1.0 = x)."""

    def desired_error_rates(self, eta: np.ndarray) -> np.ndarray:
        """[Ẏ1ᵈᵉˢ; Ÿ2ᵈᵉˢ] = −K η with K = [[K_P1, 0, 0], [0, K_P2, K_D2]] (diagonal blocks)."""
        result: np.ndarray = -(self._gain @ eta)
        return result

    def _add_objective(self, problem: QpProblem, task: TaskTerms) -> float:
        """‖W^½ (A τ + L_f − Ẏᵈᵉˢ)‖²; no CLF, so V is NaN."""
        residual = task.drift - self.desired_error_rates(task.eta)
        self._add_output_cost(problem, "task_tracking", task, residual, self._row_scale)
        return float("nan")
