"""The direct loop: walking controller ↔ MuJoCo plant, no bus, simulated time.

It is the reference the HIL path is compared against: the controller reads the plant's ground
truth (q, v) and contact switches directly. The run: the robot stands held by the gantry under
a joint PD ("standby", as on a real robot) for `hold_s`, is released and walks; the commanded
speed ramps with the gait's acceleration limit.
"""

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from controller.gait import GaitParams, StepEvent
from controller.robot_description import RobotDescription
from controller.robot_model import RobotModel
from controller.walking import OUTPUT_NAMES, WalkingController
from hil.plant import Plant
from hil.walk_setup import FEET, TORSO_FRAME, fallen, joint_envelope, standing_pose
from hil.wiring import Wiring

FloatArray = NDArray[np.float64]


class Push(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    time_s: float = Field(ge=0)
    force_n: float
    """Horizontal, +x forward."""
    duration_s: float = Field(0.1, gt=0)
    body: str = "torso"


class WalkConfig(BaseModel):
    """One walking run (the part of an experiment file the direct loop needs)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    controller: Literal["clf", "tsc"] = "tsc"
    speed_m_s: float = Field(0.5, ge=-1.5, le=1.5)
    duration_s: float = Field(10.0, gt=0)
    hold_s: float = Field(0.3, ge=0)
    dt_s: float = Field(0.001, gt=0, le=0.005)
    gait: GaitParams = GaitParams()
    pushes: list[Push] = Field(default_factory=list)
    standby_kp_nm_per_rad: float = 400.0
    standby_kd_nm_s_per_rad: float = 40.0


@dataclass
class WalkLog:
    """Per-tick arrays and step events of one run."""

    config: WalkConfig
    time_s: FloatArray
    stance: NDArray[np.int8]
    """0 left, 1 right, −1 held."""
    speed_command_m_s: FloatArray
    com_x_m: FloatArray
    com_velocity_x_m_s: FloatArray
    stance_foot_x_m: FloatArray
    joint_velocity_rad_s: FloatArray
    torque_nm: FloatArray
    torque_lower_nm: FloatArray
    torque_upper_nm: FloatArray
    outputs: FloatArray
    desired: FloatArray
    clf_value: FloatArray
    relaxation: FloatArray
    qp_success: NDArray[np.bool_]
    controller_time_s: FloatArray
    events: list[StepEvent] = field(default_factory=list)
    fall_reason: str | None = None
    fall_time_s: float | None = None

    @property
    def walking(self) -> NDArray[np.bool_]:
        return self.stance >= 0

    def mean_speed_m_s(self, settle_s: float = 2.0) -> float:
        """Average forward speed after the commanded speed has ramped up and `settle_s` more."""
        ramp = abs(self.config.speed_m_s) / self.config.gait.acceleration_m_s2
        start = self.config.hold_s + ramp + settle_s
        mask = self.time_s >= start
        if mask.sum() < 2:
            return float("nan")
        t, x = self.time_s[mask], self.com_x_m[mask]
        return float((x[-1] - x[0]) / (t[-1] - t[0]))

    def tracking_rms(self) -> dict[str, float]:
        error = (self.outputs - self.desired)[self.walking]
        return {
            name: float(np.sqrt(np.mean(error[:, i] ** 2))) for i, name in enumerate(OUTPUT_NAMES)
        }

    def envelope_binding_fraction(self, tolerance_nm: float = 1e-6) -> float:
        """Fraction of walking ticks where some joint's torque sits on its speed-dependent bound."""
        w = self.walking
        at_bound = (np.abs(self.torque_nm - self.torque_upper_nm) < tolerance_nm) | (
            np.abs(self.torque_nm - self.torque_lower_nm) < tolerance_nm
        )
        return float(np.mean(np.any(at_bound[w], axis=1))) if w.any() else 0.0

    def torque_violation_nm(self) -> float:
        """Largest excursion of any torque beyond its bound (0 when always inside)."""
        over = np.maximum(
            self.torque_nm - self.torque_upper_nm, self.torque_lower_nm - self.torque_nm
        )
        return float(max(0.0, over.max(initial=0.0)))


class _Recorder:
    def __init__(self) -> None:
        self.rows: dict[str, list[object]] = {}

    def add(self, **values: object) -> None:
        for key, value in values.items():
            self.rows.setdefault(key, []).append(value)

    def array(self, key: str, dtype: type = np.float64) -> NDArray:  # type: ignore[type-arg]
        return np.asarray(self.rows[key], dtype=dtype)


def run_direct(
    description: RobotDescription,
    wiring: Wiring,
    config: WalkConfig,
    progress: Callable[[float], None] | None = None,
    **controller_options: object,
) -> WalkLog:
    """Simulate one run; `progress(fraction)` is called about every simulated second."""
    plant = Plant(description, timestep_s=config.dt_s)
    plant.set_state(standing_pose(plant, pitch_rad=config.gait.torso_pitch_rad))
    plant.hold()
    robot = RobotModel(description)
    walker = WalkingController(
        robot,
        config.controller,
        joint_envelope(wiring),
        config.gait,
        FEET,
        TORSO_FRAME,
        **controller_options,
    )
    contact_index = {side: description.contact_points.index(frame) for side, frame in FEET.items()}
    standby_q = plant.measure().joint_position_rad
    pushes = sorted(config.pushes, key=lambda p: p.time_s)
    n_ticks = round(config.duration_s / config.dt_s)
    record = _Recorder()
    fall_reason: str | None = None
    fall_time: float | None = None
    nan4 = np.full(4, np.nan)
    for k in range(n_ticks):
        t = k * config.dt_s
        truth = plant.ground_truth()
        measured = plant.measure()
        terms = robot.compute(truth.q, truth.v)
        while pushes and pushes[0].time_s <= t:
            push = pushes.pop(0)
            plant.push(push.body, [push.force_n, 0.0, 0.0], push.duration_s)
        started = time.perf_counter()
        if plant.held and t >= config.hold_s:
            plant.release()
            walker.start(t, terms, stance="left")
        if plant.held:
            lower, upper = walker.controllers["left"].envelope.bounds(measured.joint_velocity_rad_s)
            pd = config.standby_kp_nm_per_rad * (standby_q - measured.joint_position_rad) - (
                config.standby_kd_nm_s_per_rad * measured.joint_velocity_rad_s
            )
            tau = np.clip(pd, lower, upper)
            record.add(
                stance=-1,
                outputs=nan4,
                desired=nan4,
                clf=np.nan,
                delta=np.nan,
                ok=True,
                lower=lower,
                upper=upper,
            )
        else:
            contact = {side: bool(measured.foot_contact[i]) for side, i in contact_index.items()}
            tick = walker.step(t, config.dt_s, config.speed_m_s, terms, contact)
            tau = tick.torque_nm
            task, diag = tick.result.task, tick.result.diagnostics
            desired = np.concatenate(
                [tick.desired[n].value for n in ("com_height", "torso_pitch", "swing_foot")]
            )
            record.add(
                stance=0 if tick.stance == "left" else 1,
                outputs=desired + task.y2_error,
                desired=desired,
                clf=diag.V,
                delta=diag.delta,
                ok=diag.success,
                lower=task.tau_lower_nm,
                upper=task.tau_upper_nm,
            )
        record.add(
            t=t,
            elapsed=time.perf_counter() - started,
            speed=walker.planner.state.speed_m_s if walker.planner.state else 0.0,
            com_x=terms.com_position[0],
            com_vx=float((terms.com_jacobian @ terms.v)[0]),
            stance_x=terms.frames[
                FEET[walker.planner.stance if walker.planner.state else "left"]
            ].position[0],
            qd=measured.joint_velocity_rad_s,
            tau=tau,
        )
        plant.apply_torques(tau)
        plant.step()
        if k % 10 == 0:
            f = terms.frames[TORSO_FRAME].rotation
            fall_reason = fallen(
                plant, float(terms.com_position[2]), float(np.arctan2(f[0, 2], f[2, 2]))
            )
            if fall_reason:
                fall_time = t
                break
        if progress is not None and k % 1000 == 0:
            progress(k / n_ticks)
    return WalkLog(
        config=config,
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
        events=list(walker.planner.state.events) if walker.planner.state else [],
        fall_reason=fall_reason,
        fall_time_s=fall_time,
    )
