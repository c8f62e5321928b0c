"""One walking tick, the same in the direct loop and in the HIL controller: standby under a
joint PD while the harness holds the robot ("standby", as on a real robot) until `hold_s`, then
the walking controller; the target speed follows the run's profile. Only the source of the
state differs: the plant's ground truth (direct) or the estimator over CAN (HIL).
"""

import time
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from controller.robot_model import ModelTerms, RobotModel
from controller.task import Diagnostics
from controller.walking import WalkingController
from hil.walk_run import WalkConfig, WalkLog
from hil.walk_setup import FEET, TORSO_FRAME, joint_envelope
from hil.wiring import Wiring

FloatArray = NDArray[np.float64]
_NAN4 = np.full(4, np.nan)


class _Recorder:
    def __init__(self) -> None:
        self.rows: dict[str, list[object]] = {}

    def add(self, **values: object) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(value)

    def array(self, key: str, dtype: type = np.float64) -> NDArray:  # type: ignore[type-arg]
        """The column as an array (empty when no tick was recorded)."""
        return np.asarray(self.rows.get(key, []), dtype=dtype)


class WalkBrain:
    """Standby, release, walk: torques for one tick from the state the caller trusts."""

    def __init__(self, wiring: Wiring, config: WalkConfig) -> None:
        self.config = config
        self.robot = RobotModel(wiring.description)
        self.walker = WalkingController(
            self.robot,
            config.controller,
            joint_envelope(wiring),
            config.gait,
            FEET,
            TORSO_FRAME,
            config.qp,
        )
        self.standing = True
        self._standby_q: FloatArray | None = None
        self._record = _Recorder()
        self.last_qp_time_s = 0.0
        self.last_diagnostics: Diagnostics | None = None
        """The QP's diagnostics of the last tick (None while standing)."""

    def latest(self, key: str) -> object:
        """The last recorded value of one column (t, stance, outputs, desired, clf, delta, ok,
        lower, upper, speed, com_x, com_vx, stance_x, qd, tau, elapsed)."""
        return self._record.rows[key][-1]

    @property
    def stance(self) -> str:
        """The foot the robot stands on (left while standing)."""
        return self.walker.planner.stance if self.walker.planner.state else "left"

    def tick(
        self,
        time_s: float,
        terms: ModelTerms,
        joint_velocity_rad_s: FloatArray,
        contact: Mapping[str, bool],
    ) -> FloatArray:
        """Torques (N·m, actuated order) for this tick; the tick is recorded."""
        config, walker, record = self.config, self.walker, self._record
        started = time.perf_counter()
        joint_q = terms.q[self.robot.actuated_q_index]
        if self._standby_q is None:
            self._standby_q = joint_q.copy()
        if self.standing and time_s >= config.hold_s:
            self.standing = False
            walker.start(time_s, terms, stance="left")
        self.last_qp_time_s = 0.0
        self.last_diagnostics = None
        if self.standing:
            lower, upper = walker.controllers["left"].envelope.bounds(joint_velocity_rad_s)
            pd = config.standby_kp_nm_per_rad * (self._standby_q - joint_q) - (
                config.standby_kd_nm_s_per_rad * joint_velocity_rad_s
            )
            tau = np.clip(pd, lower, upper)
            record.add(stance=-1, outputs=_NAN4, desired=_NAN4, clf=np.nan, delta=np.nan, ok=True)
            record.add(lower=lower, upper=upper)
        else:
            step = walker.step(time_s, config.dt_s, config.target_speed_m_s(time_s), terms, contact)
            tau = step.torque_nm
            task, diag = step.result.task, step.result.diagnostics
            self.last_qp_time_s = diag.solve_time_s + diag.build_time_s
            self.last_diagnostics = diag
            desired = np.concatenate(
                [step.desired[n].value for n in ("com_height", "torso_pitch", "swing_foot")]
            )
            record.add(
                stance=0 if step.stance == "left" else 1,
                outputs=desired + task.y2_error,
                desired=desired,
                clf=diag.V,
                delta=diag.delta,
                ok=diag.success,
                lower=task.tau_lower_nm,
                upper=task.tau_upper_nm,
            )
        record.add(
            t=time_s,
            elapsed=time.perf_counter() - started,
            speed=walker.planner.state.speed_m_s if walker.planner.state else 0.0,
            com_x=terms.com_position[0],
            com_vx=float((terms.com_jacobian @ terms.v)[0]),
            stance_x=terms.frames[FEET[self.stance]].position[0],
            qd=joint_velocity_rad_s,
            tau=tau,
        )
        torque: FloatArray = tau
        return torque

    def log(self, fall_reason: str | None = None, fall_time_s: float | None = None) -> WalkLog:
        record, planner = self._record, self.walker.planner
        return WalkLog(
            config=self.config,
            time_s=record.array("t"),
            stance=record.array("stance", np.int8),
            speed_command_m_s=record.array("speed"),
            com_x_m=record.array("com_x"),
            com_velocity_x_m_s=record.array("com_vx"),
            stance_foot_x_m=record.array("stance_x"),
            joint_velocity_rad_s=record.array("qd"),
            torque_nm=record.array("tau"),
            torque_lower_nm=record.array("lower"),
            torque_upper_nm=record.array("upper"),
            outputs=record.array("outputs"),
            desired=record.array("desired"),
            clf_value=record.array("clf"),
            relaxation=record.array("delta"),
            qp_success=record.array("ok", np.bool_),
            controller_time_s=record.array("elapsed"),
            events=list(planner.state.events) if planner.state else [],
            fall_reason=fall_reason,
            fall_time_s=fall_time_s,
        )
