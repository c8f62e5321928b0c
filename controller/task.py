"""What both QP controllers share: output errors, the decoupling matrix and L_f (Eq. 2.15), the
GRF rows and the speed-dependent torque bounds at one tick, and the fallback when a QP fails.

With q̈ = Ā τ + b̄ (contacts eliminated) and outputs y1 (RD1), y2 (RD2):

    [Ẏ1; Ÿ2] = L_f + A τ,   A = [J1 Ā; J2 Ā],
    L_f = [J1 b̄ + J̇1 v − ẏ1ᵈ;  J2 b̄ + J̇2 v − ÿ2ᵈ]
    η = [Y1; Y2; Ẏ2] = [y1 − y1ᵈ; y2 − y2ᵈ; J2 v − ẏ2ᵈ]
"""

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.contact import ConstrainedDynamics, constrained_dynamics, friction_pyramid, grf_rows
from controller.outputs import Output, stack
from controller.qp import QpBackend, QpError, QpProblem, QpResult, make_backend
from controller.qp.problem import INFINITY
from controller.robot_model import ModelTerms, RobotModel
from controller.settings import Gains, QpSettings, gain_rows
from controller.trajectories import Desired
from motor_models.envelope import TorqueEnvelope
from motor_models.errors import ConfigError

FloatArray = NDArray[np.float64]


def gain_vector(gains: Gains, rows: int, name: str) -> FloatArray:
    """`gains` as one value per output row (a scalar repeated); ConfigError naming `name` for a
    vector of another length."""
    try:
        return np.array(gain_rows(gains, rows, name), dtype=np.float64)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def output_feedback_gain(kp1: FloatArray, kp2: FloatArray, kd2: FloatArray) -> FloatArray:
    """K = [[K_P1, 0, 0], [0, K_P2, K_D2]] (diagonal blocks) of the output PD law
    [Ẏ1; Ÿ2] = −K η on η = [Y1; Y2; Ẏ2]."""
    n1, n2 = len(kp1), len(kp2)
    gain = np.zeros((n1 + n2, n1 + 2 * n2))
    gain[:n1, :n1] = np.diag(kp1)
    gain[n1:, n1 : n1 + n2] = np.diag(kp2)
    gain[n1:, n1 + n2 :] = np.diag(kd2)
    return gain


@dataclass(frozen=True, slots=True)
class TaskTerms:
    decoupling: FloatArray
    """A (o1 + o2, nu)."""
    drift: FloatArray
    """L_f (o1 + o2,)."""
    eta: FloatArray
    """[Y1; Y2; Ẏ2]."""
    n_rd1: int
    n_rd2: int
    dynamics: ConstrainedDynamics
    grf_matrix: FloatArray
    grf_bound: FloatArray
    tau_lower_nm: FloatArray
    tau_upper_nm: FloatArray

    @property
    def y1_error(self) -> FloatArray:
        return self.eta[: self.n_rd1]

    @property
    def y2_error(self) -> FloatArray:
        return self.eta[self.n_rd1 : self.n_rd1 + self.n_rd2]

    @property
    def y2_rate_error(self) -> FloatArray:
        return self.eta[self.n_rd1 + self.n_rd2 :]

    def contact_forces(self, tau_nm: FloatArray) -> FloatArray:
        """F = A_h τ + b_h for a torque."""
        return self.dynamics.force_matrix @ tau_nm + self.dynamics.force_offset


@dataclass(frozen=True, slots=True)
class Diagnostics:
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    backend: str
    fallback: bool
    V: float = float("nan")
    delta: float = float("nan")


@dataclass(frozen=True, slots=True)
class ControlResult:
    torque_nm: FloatArray
    task: TaskTerms
    diagnostics: Diagnostics
    problem: QpProblem


class TorqueFallback:
    """When a QP fails: the last good torque, decayed by `decay` per failed tick, inside the
    current bounds (zero before any good torque). The next good solve takes over at once."""

    def __init__(self, n_joints: int, decay: float = 0.9) -> None:
        if not 0.0 <= decay < 1.0:
            raise ConfigError(f"fallback decay must be in [0, 1), got {decay}")
        self.decay = decay
        self.last_good = np.zeros(n_joints)
        self.failed_ticks = 0

    def good(self, tau_nm: FloatArray) -> FloatArray:
        self.last_good = tau_nm.copy()
        self.failed_ticks = 0
        return tau_nm

    def failed(self, lower: FloatArray, upper: FloatArray) -> FloatArray:
        self.failed_ticks += 1
        self.last_good = np.clip(self.last_good * self.decay, lower, upper)
        return self.last_good.copy()


class OutputQpController:
    """Base of CLF-QP and TSC-QP: builds TaskTerms, owns the QP shape, backend and fallback.

    One tick is the same for both (`compute`); a subclass sets `problem` (its fixed QP shape) and
    adds its own costs and rows in `_add_objective`.
    """

    problem: QpProblem

    def __init__(
        self,
        robot: RobotModel,
        rd1_outputs: Sequence[Output],
        rd2_outputs: Sequence[Output],
        envelope: TorqueEnvelope,
        settings: QpSettings,
        backend: QpBackend | None = None,
        command_latency_s: float = 0.0,
        heading: Output | None = None,
    ) -> None:
        """`backend`: None for DAQP. `command_latency_s`: how long after the state's
        measurement the I/O path applies the torque (0: at once, as the direct loop does).
        `heading`: the torso's yaw, a task of low priority (`QpSettings.heading_weight`), its
        desired trajectory named as it is; None: none."""
        if envelope.n_joints != robot.nu:
            raise ConfigError(f"envelope covers {envelope.n_joints} joints, robot has {robot.nu}")
        for output in rd1_outputs:
            if output.relative_degree != 1:
                raise ConfigError(f"output {output.name} is not relative degree 1")
        for output in rd2_outputs:
            if output.relative_degree != 2:
                raise ConfigError(f"output {output.name} is not relative degree 2")
        self.robot = robot
        self.rd1, self.rd2 = list(rd1_outputs), list(rd2_outputs)
        self.outputs = self.rd1 + self.rd2
        if not self.outputs:
            raise ConfigError("a controller needs at least one output")
        self.envelope = envelope
        self.settings = settings
        self.contact_axes = settings.contact_axes
        self.friction_coefficient = settings.friction_coefficient
        self.backend = make_backend("daqp") if backend is None else backend
        self.torque_regularization = settings.torque_regularization
        self._regularization = settings.torque_regularization * np.eye(robot.nu)
        self.torque_rate_weight = settings.torque_rate_weight
        self.fallback = TorqueFallback(robot.nu, settings.fallback_decay)
        self.command_latency_s = command_latency_s
        self.heading = heading
        self.n_rd1 = sum(o.dim for o in self.rd1)
        self.n_rd2 = sum(o.dim for o in self.rd2)
        self._pyramid_rows = friction_pyramid(self.contact_axes, self.friction_coefficient).shape[0]
        self.grf_row_count = self._pyramid_rows * len(robot.description.contact_points)

    def compute(
        self,
        terms: ModelTerms,
        desired: Mapping[str, Desired],
        contacts: Sequence[str],
        derating: FloatArray | None = None,
    ) -> ControlResult:
        """Torques for one tick: task terms, the controller's objective, the shared torque-rate
        cost, GRF rows and torque bounds, then the solve (or the fallback). `derating`: the
        fraction of each joint's current limit its driver allows now (thermal; None: all)."""
        start = time.perf_counter()
        task = self.task_terms(terms, desired, contacts, derating)
        problem = self.problem
        problem.reset()
        clf_value = self._add_objective(problem, task)
        self._add_torque_rate(problem)
        self._add_heading(problem, terms, task, desired)
        self._fill_grf(problem, task)
        problem.set_bounds("tau", task.tau_lower_nm, task.tau_upper_nm)
        build_time = time.perf_counter() - start
        try:
            result = self.backend.solve(problem)
        except QpError as error:  # the fallback torque this tick; Diagnostics keep the status
            if error.result is not None:
                result = error.result
            else:  # every backend here attaches its result; a foreign one may not
                nan = np.full(problem.n_variables, np.nan)
                result = QpResult(nan, str(error), False, 0, 0.0, self.backend.name)
        return self._finish(problem, task, result, build_time, V=clf_value)

    def _add_objective(self, problem: QpProblem, task: TaskTerms) -> float:
        """Add this controller's costs and rows; return V (NaN where there is no CLF)."""
        raise NotImplementedError

    def _add_output_cost(
        self,
        problem: QpProblem,
        name: str,
        task: TaskTerms,
        residual: FloatArray,
        row_scale: FloatArray | None = None,
    ) -> None:
        """‖S (A τ + r)‖² (up to a constant): H = 2 (SA)ᵀ SA (+ regularization), g = 2 (SA)ᵀ S r;
        `row_scale` is S's diagonal (None: S = I)."""
        a = task.decoupling
        if row_scale is not None:
            a, residual = row_scale[:, None] * a, row_scale * residual
        problem.add_cost(
            name, "tau", 2.0 * (a.T @ a) + self._regularization, 2.0 * (a.T @ residual)
        )

    def task_terms(
        self,
        terms: ModelTerms,
        desired: Mapping[str, Desired],
        contacts: Sequence[str],
        derating: FloatArray | None = None,
    ) -> TaskTerms:
        """All outputs stacked once (RD1 rows, then RD2), so that A and L_f are one product
        each: A = J Ā, L_f = J b̄ + J̇v − [ẏ1ᵈ; ÿ2ᵈ]."""
        n1 = self.n_rd1
        dynamics = constrained_dynamics(terms, contacts, self.contact_axes)
        y = stack(self.outputs, terms)
        value, rate, target = self._stacked_desired(desired)
        eta = np.concatenate([y.value - value, y.jacobian[n1:] @ terms.v - rate])
        grf_matrix, grf_bound = grf_rows(
            dynamics, len(contacts), self.contact_axes, self.friction_coefficient
        )
        lower, upper = self._torque_bounds_nm(terms, dynamics, derating)
        return TaskTerms(
            y.jacobian @ dynamics.accel_matrix,
            y.jacobian @ dynamics.accel_offset + y.drift - target,
            eta,
            n1,
            self.n_rd2,
            dynamics,
            grf_matrix,
            grf_bound,
            lower,
            upper,
        )

    def _torque_bounds_nm(
        self, terms: ModelTerms, dynamics: ConstrainedDynamics, derating: FloatArray | None
    ) -> tuple[FloatArray, FloatArray]:
        """The envelope, thermally derated, at the joint speeds the command will meet. With a
        command latency L (the I/O path applies this tick's torque L later, at its driver's
        speed then), the speeds are predicted with the torque being applied now:
        ω + L·(Ā τ_prev + b̄), and the bounds hold at both the measured and the predicted speed
        (their intersection)."""
        joints = self.robot.actuated_v_index
        omega = terms.v[joints]
        lower, upper = self.envelope.bounds(omega, derating)
        if self.command_latency_s > 0.0:
            accel = dynamics.accel_matrix @ self.fallback.last_good + dynamics.accel_offset
            later_lower, later_upper = self.envelope.bounds(
                omega + self.command_latency_s * accel[joints], derating
            )
            lower, upper = np.maximum(lower, later_lower), np.minimum(upper, later_upper)
        return lower, upper

    def _stacked_desired(
        self, desired: Mapping[str, Desired]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Stacked desired values, RD2 velocities, and the derivatives the outputs' rates track
        (ẏ1ᵈ for RD1, ÿ2ᵈ for RD2)."""
        try:
            parts = [desired[o.name] for o in self.outputs]
        except KeyError:
            missing = [o.name for o in self.outputs if o.name not in desired]
            raise ConfigError(f"no desired trajectory for outputs {missing}") from None
        k = len(self.rd1)
        return (
            np.concatenate([p.value for p in parts]),
            np.concatenate([p.velocity for p in parts[k:]] or [np.zeros(0)]),
            np.concatenate([p.velocity for p in parts[:k]] + [p.acceleration for p in parts[k:]]),
        )

    def _add_torque_rate(self, problem: QpProblem) -> None:
        """w ‖τ − τ_prev‖² (not in the source's QPs; w = `torque_rate_weight`): damps the
        tick-to-tick chatter a discrete-time CLF condition can cause, τ_prev being the torque
        applied last."""
        if self.torque_rate_weight > 0.0:
            w, previous = self.torque_rate_weight, self.fallback.last_good
            problem.add_cost(
                "torque_rate", "tau", 2.0 * w * np.eye(self.robot.nu), -2.0 * w * previous
            )

    def _add_heading(
        self,
        problem: QpProblem,
        terms: ModelTerms,
        task: TaskTerms,
        desired: Mapping[str, Desired],
    ) -> None:
        """w_ψ (a τ + l)²: the yaw acceleration error, ψ̈ = J_ψ (Ā τ + b̄) + J̇_ψ v against
        ψ̈ᵈᵉˢ (`QpSettings.heading_weight`), the yaw error wrapped to (−π, π]."""
        if self.heading is None or self.settings.heading_weight == 0.0:
            return
        settings, yaw = self.settings, self.heading.evaluate(terms)
        reference = desired[self.heading.name]
        error = math.remainder(float(yaw.value[0] - reference.value[0]), math.tau)
        rate_error = float(yaw.jacobian[0] @ terms.v - reference.velocity[0])
        target = reference.acceleration[0] - settings.heading_kp * error
        target -= settings.heading_kd * rate_error
        a = yaw.jacobian @ task.dynamics.accel_matrix
        residual = yaw.jacobian @ task.dynamics.accel_offset + yaw.drift - target
        w = settings.heading_weight
        problem.add_cost("heading", "tau", 2.0 * w * (a.T @ a), 2.0 * w * (a.T @ residual))

    def _fill_grf(self, problem: QpProblem, task: TaskTerms) -> None:
        """The stance contacts' rows; the rest of the block (contacts in the air) is 0 ≤ ∞."""
        rows = np.zeros((self.grf_row_count, self.robot.nu))
        bound = np.full(self.grf_row_count, INFINITY)
        n = task.grf_matrix.shape[0]
        rows[:n], bound[:n] = task.grf_matrix, task.grf_bound
        problem.set_rows("grf", {"tau": rows}, upper=bound)

    def _finish(
        self,
        problem: QpProblem,
        task: TaskTerms,
        result: QpResult,
        build_time_s: float,
        V: float = float("nan"),
    ) -> ControlResult:
        if result.success:
            # the solver meets bounds to its tolerance (~1e-8); the drivers' envelope is exact
            solved = np.minimum(
                np.maximum(result.x[problem.variables["tau"]], task.tau_lower_nm), task.tau_upper_nm
            )  # np.clip's dispatch costs more than the two ufuncs
            tau = self.fallback.good(solved)
        else:
            tau = self.fallback.failed(task.tau_lower_nm, task.tau_upper_nm)
        delta = float("nan")
        if "delta" in problem.variables and result.success:
            delta = float(result.x[problem.variables["delta"]][0])
        diagnostics = Diagnostics(
            result.status,
            result.success,
            result.iterations,
            result.solve_time_s,
            build_time_s,
            result.backend,
            not result.success,
            V,
            delta,
        )
        return ControlResult(tau, task, diagnostics, problem)
