"""The QP controllers' settings, validated (`walk.qp` in an experiment file).

    walk:
      controller: clf
      qp: {backend: osqp, clf: {epsilon: 0.2}}

`ControllerSettings` holds the backend and its solver settings and one block per controller
(`clf`, `tsc`); only the block of the controller the run uses is read. The defaults are the
walking controller's. Unknown keys are errors.
"""

import math
from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, Field

from motor_models.config_io import STRICT

BackendName = Literal["daqp", "osqp", "proxqp", "qpoases"]


def _gains(value: object) -> float | tuple[float, ...]:
    """One number, or a list of them; each finite and ≥ 0 (one message, not one per union
    branch)."""
    scalar = isinstance(value, int | float) and not isinstance(value, bool)
    if not scalar and not isinstance(value, list | tuple):
        raise ValueError(f"expected a gain or a list of gains, got {value!r}")
    items = [value] if scalar else list(value)  # type: ignore[call-overload]
    gains = []
    for i, gain in enumerate(items):
        at = "" if scalar else f" (row {i})"
        if isinstance(gain, bool) or not isinstance(gain, int | float):
            raise ValueError(f"gain{at} {gain!r} is not a number")
        if not math.isfinite(gain):
            raise ValueError(f"gain{at} {gain} is not finite")
        if gain < 0:
            raise ValueError(f"gain{at} {gain} is negative: gains are ≥ 0")
        gains.append(float(gain))
    return gains[0] if scalar else tuple(gains)


Gains = Annotated[float | tuple[float, ...], BeforeValidator(_gains)]
"""One gain for every output row, or one per row; finite and ≥ 0."""


class _Settings(BaseModel):
    model_config = STRICT


class OsqpSettings(_Settings):
    """OSQP's tolerances and iteration limit (on the cost normalized to max |H_ii| = 1);
    polishing off, warm starts on. OSQP's default 1e-3 leaves ~2e-3 errors in x."""

    eps_abs: float = Field(1e-8, gt=0)
    eps_rel: float = Field(1e-8, ge=0)
    max_iter: int = Field(4000, gt=0)


class ProxqpSettings(_Settings):
    """ProxQP's absolute tolerance (relative 0) and iteration limit."""

    eps_abs: float = Field(1e-9, gt=0)
    max_iter: int = Field(1000, gt=0)
    """proxsuite's own default (10000 outer x 1500 inner) can take minutes."""


class QpSettings(_Settings):
    """What both QP controllers share (`controller/task.py` OutputQpController)."""

    contact_axes: Literal["xz", "xyz"] = "xz"
    """The contact force components: planar (x, z) or 3D."""
    friction_coefficient: float = Field(0.6, ge=0)
    """μ of the friction pyramid: F_z ≥ 0, |F_t| ≤ μ F_z per tangential axis."""
    torque_regularization: float = Field(1e-8, ge=0)
    """r in the output cost's Hessian 2 AᵀA + r I: keeps it positive definite where A is
    singular."""
    fallback_decay: float = Field(0.9, ge=0, lt=1)
    """When a QP fails: τ = clip(decay · τ_last, τ_lb, τ_ub), per failed tick."""
    torque_rate_weight: float = Field(0.0, ge=0)
    """w in the cost term w ‖τ − τ_prev‖² (τ in N·m), τ_prev the torque applied last; damps
    tick-to-tick chatter. Not in the source's QPs."""
    heading_weight: float = Field(0.0, ge=0)
    """w_ψ in the cost w_ψ (ψ̈ − ψ̈ᵈᵉˢ)², ψ̈ᵈᵉˢ = ψ̈ᵈ − k_p (ψ − ψᵈ) − k_d (ψ̇ − ψ̇ᵈ): the torso's
    yaw as a task of low priority beside the outputs, for a 3D robot whose legs have no yaw
    joint (its heading then has no actuator of its own). 0: none (a planar robot). Not in the
    source's QPs."""
    heading_kp: float = Field(25.0, ge=0)
    """k_p (1/s²) of the heading task."""
    heading_kd: float = Field(10.0, ge=0)
    """k_d (1/s) of the heading task."""


class ClfSettings(QpSettings):
    """CLF-QP (Eq. 2.27, relaxed 2.32): V̇ ≤ −(γ/ε) V, relaxed by δ at cost p δ²."""

    epsilon: float = Field(0.1, gt=0)
    """ε (s), the RES-CLF time scale: I_ε = diag(I, I/ε, I), convergence rate γ/ε."""
    relaxation_penalty: float = Field(1e6, gt=0)
    """p in the cost p δ² of the CLF row's relaxation δ."""
    relaxed: bool = True
    """False: the hard CLF constraint (no δ, Eq. 2.27)."""
    clf_method: Literal["care", "ctle"] = "ctle"
    """P from the CTLE of the unit-rate feedback-linearizing closed loop, or from the CARE."""
    torque_rate_weight: float = Field(0.03, ge=0)
    """w in w ‖τ − τ_prev‖²: without it the relaxed CLF chattered ±90 N·m tick to tick in
    transients and limped (alternating 0.34 / 0.04 m steps); 0.03 removed both at 0.5 m/s."""
    reference_kp2: Gains = (36.0, 0.0, 324.0, 324.0)
    """K_P (1/s²) of the output cost's reference, ‖A τ + L_f − μ_ref‖², μ_ref = −K_P Y2 − K_D Ẏ2
    (not in the source, whose cost is ‖μ‖²: all gains 0). The walker's: ω = 6 rad/s on the COM
    height, none on the pitch, 18 on the swing foot. The minimum-norm cost drives an output only
    as hard as the CLF row demands of V: after 100 N × 0.3 s forward at mid-step the swing foot
    landed 0.33 m out against a target of 0.62 m and the walker fell; with this reference it
    recovers that push both ways over the HIL path (`docs/controllers.md`, "The CLF-QP's output
    reference")."""
    reference_kd2: Gains = (12.0, 0.0, 36.0, 36.0)
    """K_D (1/s) of that reference: 2ω, critically damped."""


class TscSettings(QpSettings):
    """TSC-QP (Eq. 2.41): Ẏ1ᵈᵉˢ = −K_P1 Y1, Ÿ2ᵈᵉˢ = −K_P2 Y2 − K_D2 Ẏ2, diagonal gains."""

    kp1: Gains = 10.0
    """K_P1 (1/s) on the relative-degree-1 outputs (the walking controller has none)."""
    kp2: Gains = (100.0, 100.0, 400.0, 400.0)
    """K_P2 (1/s²): ω² with ω = 10 rad/s on COM height and pitch, 20 rad/s on the swing foot."""
    kd2: Gains = (20.0, 20.0, 40.0, 40.0)
    """K_D2 (1/s): 2ω, critically damped."""
    output_weights: Gains = (1.0, 1.0, 1.0, 2.0)
    """W, one weight per output row (one number: the same for all): τ* = argmin
    ‖W^½ (A τ + L_f − Ẏᵈᵉˢ)‖². Where the torque bounds leave no τ that meets every row, the
    heavier rows are met first. The swing foot's height at 2: after 100 N × 0.3 s forward at
    mid-step three joints sit at their bound, and with W = I the foot scraped the ground and the
    walker fell; weighted, the foot lifts and it recovers. 3 recovers too but slows 1.2 m/s on
    120 N·m to 11% short (`docs/controllers.md`)."""


def gain_rows(gains: Gains, rows: int, name: str) -> tuple[float, ...]:
    """`gains` as one value per row (a scalar repeated); a vector of another length is refused."""
    if isinstance(gains, float | int):
        return (float(gains),) * rows
    if len(gains) != rows:
        raise ValueError(f"{name} has {len(gains)} gains, the outputs have {rows} rows")
    return gains


class ControllerSettings(_Settings):
    """The walking controller's QP settings: the backend, its solver settings, and the CLF-QP
    and TSC-QP blocks (the gain vectors are checked against the gait's output rows where both
    are known: `WalkConfig`)."""

    backend: BackendName = "daqp"
    """daqp (exact dual active set, the fastest here), osqp, proxqp or qpoases (the source's)."""
    osqp: OsqpSettings = OsqpSettings()
    proxqp: ProxqpSettings = ProxqpSettings()
    clf: ClfSettings = ClfSettings()
    tsc: TscSettings = TscSettings()

    def check_gain_rows(self, rows: int) -> None:
        """ValueError naming the gain vector that does not fit `rows` relative-degree-2 output
        rows (and none of relative degree 1)."""
        gain_rows(self.tsc.kp1, 0, "tsc.kp1")
        gain_rows(self.tsc.kp2, rows, "tsc.kp2")
        gain_rows(self.tsc.kd2, rows, "tsc.kd2")
        gain_rows(self.tsc.output_weights, rows, "tsc.output_weights")
        gain_rows(self.clf.reference_kp2, rows, "clf.reference_kp2")
        gain_rows(self.clf.reference_kd2, rows, "clf.reference_kd2")
