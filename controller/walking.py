"""The walking controller: the gait planner feeding one QP controller per stance domain.

Each domain (left or right stance) has its own outputs (COM height, torso pitch, swing foot
relative to stance foot), its own QP workspace and its stance contact; the planner picks the
domain and the desired outputs, the QP the torques.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from controller.clf_qp import ClfQp
from controller.gait import GaitParams, GaitPlanner
from controller.outputs import ComHeight, FramePitch, Output, RelativePosition
from controller.robot_model import ModelTerms, RobotModel
from controller.task import ControlResult, OutputQpController
from controller.trajectories import Desired
from controller.tsc_qp import TscQp
from motor_models.envelope import TorqueEnvelope

ControllerKind = Literal["clf", "tsc"]
OUTPUT_NAMES = ("com_height", "torso_pitch", "swing_foot_x", "swing_foot_z")
WALKING_DEFAULTS: dict[str, dict[str, Any]] = {
    # TSC: ω = 10 rad/s on COM height and pitch, 20 rad/s on the swing foot, critically damped
    "tsc": {
        "kp2": np.array([100.0, 100.0, 400.0, 400.0]),
        "kd2": np.array([20.0, 20.0, 40.0, 40.0]),
    },
    # CLF: without a torque-rate cost the relaxed CLF chattered ±90 N·m tick to tick in
    # transients and limped (alternating 0.34 / 0.04 m steps); w = 0.03 removed both at 0.5 m/s
    "clf": {"epsilon": 0.1, "torque_rate_weight": 0.03},
}


def walking_outputs(stance_foot: str, swing_foot: str, torso_frame: str) -> list[Output]:
    return [
        ComHeight(),
        FramePitch(torso_frame),
        RelativePosition(swing_foot, stance_foot, "xz", name="swing_foot"),
    ]


@dataclass(frozen=True, slots=True)
class WalkingTick:
    torque_nm: np.ndarray
    result: ControlResult
    desired: dict[str, Desired]
    stance: str
    phase: float


class WalkingController:
    def __init__(
        self,
        robot: RobotModel,
        kind: ControllerKind,
        envelope: TorqueEnvelope,
        gait: GaitParams,
        feet: Mapping[str, str],
        torso_frame: str,
        **controller_options: Any,
    ) -> None:
        self.robot = robot
        self.kind = kind
        self.feet = dict(feet)
        self.planner = GaitPlanner(gait, feet, torso_frame)
        cls: type[OutputQpController] = ClfQp if kind == "clf" else TscQp
        options = {**WALKING_DEFAULTS[kind], **controller_options}
        self.controllers: dict[str, OutputQpController] = {}
        for stance, other in (("left", "right"), ("right", "left")):
            outputs = walking_outputs(self.feet[stance], self.feet[other], torso_frame)
            self.controllers[stance] = cls(robot, [], outputs, envelope, **options)

    def start(self, time_s: float, terms: ModelTerms, stance: str = "left") -> None:
        self.planner.start(time_s, stance, terms)

    def step(
        self,
        time_s: float,
        dt_s: float,
        target_speed_m_s: float,
        terms: ModelTerms,
        contact: Mapping[str, bool],
    ) -> WalkingTick:
        swing = self.planner.swing
        desired = self.planner.update(time_s, dt_s, target_speed_m_s, terms, contact[swing])
        stance = self.planner.stance
        controller = self.controllers[stance]
        result = controller.compute(terms, desired, [self.feet[stance]])
        # both domains fall back from the torque applied last, not from a stale one of their own
        self.controllers[self.planner.swing].fallback.last_good = result.torque_nm.copy()
        return WalkingTick(result.torque_nm, result, desired, stance, self.planner.phase(time_s))
