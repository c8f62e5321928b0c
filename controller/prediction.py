"""The state one command latency ahead: what the robot will be doing when a command lands.

On hardware, and on the HIL path, a torque computed from the state measured at t is applied at
t + L (one tick: the command frame reaches the driver at its next step), while the torque of
the tick before keeps acting. Computing the command for the predicted state x̂(t + L) instead
of x(t) is the usual remedy (a model-based Smith predictor). Over L the torque τ_prev is held
and the stance foot stays put, so the stance-constrained dynamics (`controller.contact`) give

    v̇ = Ā τ_prev + b̄,    v̂ = v + L v̇,    q̂ = q ⊕ L (v + v̂) / 2

(one explicit step: M, h and the Jacobians are those at t; over one 1 ms tick their change is
second order in L).
"""

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from controller.contact import constrained_dynamics
from controller.robot_model import ModelTerms, RobotModel

FloatArray = NDArray[np.float64]


def predict_state(
    robot: RobotModel,
    terms: ModelTerms,
    contacts: Sequence[str],
    torque_nm: FloatArray,
    horizon_s: float,
    contact_axes: str = "xz",
) -> tuple[FloatArray, FloatArray]:
    """(q̂, v̂) `horizon_s` after `terms`' state with `torque_nm` (actuated order) held and the
    `contacts` frames fixed to the ground."""
    dynamics = constrained_dynamics(terms, contacts, contact_axes)
    acceleration = dynamics.accel_matrix @ torque_nm + dynamics.accel_offset
    v = terms.v + horizon_s * acceleration
    q = pin.integrate(robot.model, terms.q, 0.5 * horizon_s * (terms.v + v))
    return np.asarray(q, dtype=np.float64), v
