"""A walking run's settings (part of an experiment file) and its per-tick log, shared by the
direct loop and the HIL path."""

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field, model_validator

from controller.gait import GaitParams, StepEvent
from controller.records import TickRecords
from controller.settings import ControllerSettings
from motor_models.config_io import STRICT

FloatArray = NDArray[np.float64]


MAX_DURATION_S = 86_400.0
"""The longest run an experiment may ask for (a day): every tick's record is kept in memory."""


class Push(BaseModel):
    model_config = STRICT
    time_s: float = Field(ge=0)
    force_n: float
    """Horizontal, +x forward (finite, like every number of a settings file)."""
    lateral_force_n: float = 0.0
    """Horizontal, +y (the robot's left at the start), added to `force_n`'s."""
    duration_s: float = Field(0.1, gt=0)
    body: str | None = None
    """The MuJoCo body pushed at its centre of mass; None: the robot's base (its root joint's
    body: the walker's torso, Bolt's base_link)."""
    phase: float | None = Field(None, ge=0, lt=1)
    """None: the push starts at `time_s`. A fraction of a step: it starts that fraction of the
    gait's `step_duration_s` (the slow cadence's) after the first touchdown (a contact switch
    closing) at or after `time_s`, so it meets every controller at the same phase of its step,
    however each times its steps."""


class SpeedStep(BaseModel):
    model_config = STRICT
    time_s: float = Field(ge=0)
    speed_m_s: float = Field(ge=-1.5, le=1.5)
    lateral_speed_m_s: float = Field(0.0, ge=-0.5, le=0.5)
    """+y (to the robot's left); a 3D gait's only (`gait.lateral`)."""


class WalkConfig(BaseModel):
    """One walking run (the part of an experiment file the direct loop needs)."""

    model_config = STRICT

    controller: Literal["clf", "tsc"] = "tsc"
    speed_m_s: float = Field(0.5, ge=-1.5, le=1.5)
    lateral_speed_m_s: float = Field(0.0, ge=-0.5, le=0.5)
    """Sideways, +y to the left: a 3D gait's (`gait.lateral`) lateral orbit's velocity."""
    duration_s: float = Field(10.0, gt=0, le=MAX_DURATION_S)
    hold_s: float = Field(0.3, ge=0)
    dt_s: float = Field(0.001, gt=0, le=0.005)
    gait: GaitParams = GaitParams()
    qp: ControllerSettings = ControllerSettings()
    """The QP: backend and solver settings, the `clf` and `tsc` blocks (controller/settings.py)."""
    pushes: list[Push] = Field(default_factory=list)
    speed_profile: list[SpeedStep] = Field(default_factory=list)
    """Target-speed changes after the start; before the first, `speed_m_s`."""
    standby_kp_nm_per_rad: float = Field(400.0, ge=0)
    """The standby PD's stiffness (≥ 0: a negative gain is positive feedback)."""
    standby_kd_nm_s_per_rad: float = Field(40.0, ge=0)
    predict_latency: bool = True
    """Compute each walking command for the state predicted at the moment it is applied
    (`controller/prediction.py`). Only the HIL path has a command latency (one tick) to predict
    over; the direct loop applies each command at once."""

    @model_validator(mode="after")
    def _gains_fit_the_gait(self) -> "WalkConfig":
        names = self.gait.output_names
        try:
            self.qp.check_gain_rows(len(names))
        except ValueError as exc:
            raise ValueError(f"qp.{exc} ({', '.join(names)})") from None
        return self

    @model_validator(mode="after")
    def _sideways_needs_a_lateral_gait(self) -> "WalkConfig":
        sideways = [self.lateral_speed_m_s] + [s.lateral_speed_m_s for s in self.speed_profile]
        if self.gait.lateral is None and any(sideways):
            raise ValueError(
                "lateral_speed_m_s needs a 3D gait (gait.lateral): a planar robot steps in x only"
            )
        return self

    @model_validator(mode="after")
    def _profile_in_time_order(self) -> "WalkConfig":
        times = [p.time_s for p in self.speed_profile]
        if times != sorted(times):
            raise ValueError(f"speed_profile times must increase, got {times}")
        return self

    def target_speed_m_s(self, time_s: float) -> float:
        """The target at `time_s`: the last profile step at or before it, else `speed_m_s`."""
        return self.target_velocity_m_s(time_s)[0]

    def target_velocity_m_s(self, time_s: float) -> tuple[float, float]:
        """(forward, lateral) targets at `time_s`: the last profile step's at or before it,
        else `speed_m_s` and `lateral_speed_m_s`."""
        velocity = self.speed_m_s, self.lateral_speed_m_s
        for step in self.speed_profile:
            if step.time_s > time_s:
                break
            velocity = step.speed_m_s, step.lateral_speed_m_s
        return velocity


def _speed_ramp_s(config: WalkConfig) -> float:
    return abs(config.speed_m_s) / config.gait.acceleration_m_s2


def mean_speed_start_s(config: WalkConfig, settle_s: float = 2.0) -> float:
    """When `mean_speed_m_s` starts averaging: after the hold, the ramp up to the commanded
    speed and `settle_s` more."""
    return config.hold_s + _speed_ramp_s(config) + settle_s


def mean_speed_m_s(
    config: WalkConfig, time_s: FloatArray, com_x_m: FloatArray, settle_s: float = 2.0
) -> float:
    """Average forward COM speed after the commanded speed has ramped up and `settle_s` more
    (NaN when the run is shorter; `mean_speed_text` says so)."""
    return _speed_m_s(time_s, com_x_m, mean_speed_start_s(config, settle_s))


def _speed_m_s(
    time_s: FloatArray, com_x_m: FloatArray, start_s: float, end_s: float = math.inf
) -> float:
    """Mean forward COM speed over the ticks in [start_s, end_s) (NaN for fewer than two)."""
    mask = (time_s >= start_s) & (time_s < end_s)
    if mask.sum() < 2:
        return float("nan")
    t, x = time_s[mask], com_x_m[mask]
    return float((x[-1] - x[0]) / (t[-1] - t[0]))


def segment_speeds(
    config: WalkConfig, time_s: FloatArray, com_x_m: FloatArray, settle_s: float = 2.0
) -> list[tuple[float, float, float, float]]:
    """(start s, end s, command m/s, mean speed m/s) for each stretch of the speed profile (the
    first from t = 0), the mean from `settle_s` after its start (NaN where the run ended
    before)."""
    edges = [0.0, *(step.time_s for step in config.speed_profile), config.duration_s]
    segments = []
    for start_s, end_s in itertools.pairwise(edges):
        speed = _speed_m_s(time_s, com_x_m, start_s + settle_s, end_s)
        segments.append((start_s, end_s, config.target_speed_m_s(start_s), speed))
    return segments


OFF_COMMAND_WINDOW_S = 2.0
"""`off_command` judges a run by its speed over its last 2 s (about five steps)."""
OFF_COMMAND_SETTLE_S = 1.0
"""... and only if that window starts this long after the last ramp or push has ended."""
OFF_COMMAND_TOLERANCE_M_S = 0.3
OFF_COMMAND_FRACTION = 0.5
"""It is off its command when it misses it by more than max(0.3 m/s, half the command)."""


def steady_since_s(config: WalkConfig) -> float:
    """When the last change the robot had to follow ended: the first ramp, each speed-profile
    step's ramp, each push (a phase push can start up to one step and its phase after its
    time)."""
    accel, step_s = config.gait.acceleration_m_s2, config.gait.step_duration_s
    ends = [mean_speed_start_s(config, 0.0)]
    previous = config.speed_m_s
    for step in config.speed_profile:
        ends.append(step.time_s + abs(step.speed_m_s - previous) / accel)
        previous = step.speed_m_s
    for push in config.pushes:
        wait_s = 0.0 if push.phase is None else (1.0 + push.phase) * step_s
        ends.append(push.time_s + wait_s + push.duration_s)
    return max(ends)


def off_command(
    config: WalkConfig, time_s: FloatArray, com_x_m: FloatArray
) -> tuple[float, float] | None:
    """(mean speed over the run's last `OFF_COMMAND_WINDOW_S`, the command then) when the robot
    walked there at a speed far from its command (`OFF_COMMAND_TOLERANCE_M_S`,
    `OFF_COMMAND_FRACTION`): stuck stepping backward, say, when sent forward. None when it
    followed, or when the window is too soon after a ramp or push to judge."""
    if time_s.size < 2:
        return None
    end_s = float(time_s[-1])
    start_s = end_s - OFF_COMMAND_WINDOW_S
    if start_s < steady_since_s(config) + OFF_COMMAND_SETTLE_S:
        return None
    speed = _speed_m_s(time_s, com_x_m, start_s)
    command = config.target_speed_m_s(end_s)
    tolerance = max(OFF_COMMAND_TOLERANCE_M_S, OFF_COMMAND_FRACTION * abs(command))
    return (speed, command) if abs(speed - command) > tolerance else None


def mean_speed_text(
    config: WalkConfig, time_s: FloatArray, com_x_m: FloatArray, settle_s: float = 2.0
) -> str:
    """`mean_speed_m_s` as the summaries print it: "0.497 m/s", or, for a run too short to
    average over, "n/a (...)" with the time it would have needed."""
    speed = mean_speed_m_s(config, time_s, com_x_m, settle_s)
    if np.isfinite(speed):
        return f"{speed:.3f} m/s"
    return (
        f"n/a (run shorter than the {config.hold_s:g} s hold + {_speed_ramp_s(config):g} s "
        f"speed ramp + {settle_s:g} s settling: {mean_speed_start_s(config, settle_s):g} s needed)"
    )


TICK_DTYPES: dict[str, type] = {
    "stance": np.int8,
    "qp_success": np.bool_,
    "qp_fallback": np.bool_,
    "qp_iterations": np.int64,
}
"""Columns that are not float64."""


@dataclass(frozen=True, slots=True)
class WalkTick:
    """One tick of the walking controller, the record every consumer reads (the run's log,
    telemetry, summaries, plots): a new signal is one field here. Units in the names; joint
    arrays in the description's actuated order."""

    time_s: float
    stance: int
    """0 left, 1 right, −1 standing (held by the gantry)."""
    speed_command_m_s: float
    com_x_m: float
    com_velocity_x_m_s: float
    stance_foot_x_m: float
    com_y_m: float
    com_velocity_y_m_s: float
    stance_foot_y_m: float
    heading_rad: float
    """The torso's yaw, atan2(R_yx, R_xx) (a planar robot's is 0)."""
    joint_velocity_rad_s: FloatArray
    torque_nm: FloatArray
    torque_lower_nm: FloatArray
    torque_upper_nm: FloatArray
    outputs: FloatArray
    """y, the rows of the gait's `output_names` (planar: COM height, torso pitch, swing foot x,
    z); NaN while standing."""
    desired: FloatArray
    clf_value: float
    relaxation: float
    qp_success: bool
    qp_iterations: int
    qp_fallback: bool
    qp_time_s: float
    """QP build and solve (0 while standing)."""
    controller_time_s: float
    """The whole walking tick: gait, outputs, QP."""
    phase: float
    step_target_m: float


@dataclass
class WalkLog:
    """Per-tick arrays (one per `WalkTick` field) and step events of one run."""

    config: WalkConfig
    time_s: FloatArray
    stance: NDArray[np.int8]
    """0 left, 1 right, −1 held."""
    speed_command_m_s: FloatArray
    com_x_m: FloatArray
    com_velocity_x_m_s: FloatArray
    stance_foot_x_m: FloatArray
    com_y_m: FloatArray
    com_velocity_y_m_s: FloatArray
    stance_foot_y_m: FloatArray
    heading_rad: FloatArray
    joint_velocity_rad_s: FloatArray
    torque_nm: FloatArray
    torque_lower_nm: FloatArray
    torque_upper_nm: FloatArray
    outputs: FloatArray
    desired: FloatArray
    clf_value: FloatArray
    relaxation: FloatArray
    qp_success: NDArray[np.bool_]
    qp_iterations: NDArray[np.int64]
    qp_fallback: NDArray[np.bool_]
    qp_time_s: FloatArray
    controller_time_s: FloatArray
    phase: FloatArray
    step_target_m: FloatArray
    events: list[StepEvent] = field(default_factory=list)
    fall_reason: str | None = None
    fall_time_s: float | None = None

    @classmethod
    def of(
        cls,
        config: WalkConfig,
        ticks: Sequence[WalkTick],
        events: list[StepEvent],
        fall_reason: str | None = None,
        fall_time_s: float | None = None,
    ) -> "WalkLog":
        """The ticks' records as columns (empty when no tick ran)."""
        records = TickRecords(WalkTick, dtypes=TICK_DTYPES)
        for tick in ticks:
            records.append(tick)
        return cls.of_records(config, records, events, fall_reason, fall_time_s)

    @classmethod
    def of_records(
        cls,
        config: WalkConfig,
        records: TickRecords[WalkTick],
        events: list[StepEvent],
        fall_reason: str | None = None,
        fall_time_s: float | None = None,
    ) -> "WalkLog":
        """The kept records' columns (every `records.stride`-th tick)."""
        return cls(
            config,
            **records.columns(),
            events=events,
            fall_reason=fall_reason,
            fall_time_s=fall_time_s,
        )

    @property
    def walking(self) -> NDArray[np.bool_]:
        return self.stance >= 0

    def mean_speed_m_s(self, settle_s: float = 2.0) -> float:
        return mean_speed_m_s(self.config, self.time_s, self.com_x_m, settle_s)

    def mean_speed_text(self, settle_s: float = 2.0) -> str:
        return mean_speed_text(self.config, self.time_s, self.com_x_m, settle_s)

    def mean_lateral_speed_m_s(self, settle_s: float = 2.0) -> float:
        """`mean_speed_m_s` along world y (sideways, +y left), over the same window."""
        return _speed_m_s(self.time_s, self.com_y_m, mean_speed_start_s(self.config, settle_s))

    def heading_deg(self) -> tuple[float, float]:
        """(at the end, largest) heading change from the release, in degrees (unwrapped; NaN
        when nothing walked)."""
        walking = self.heading_rad[self.walking]
        if walking.size == 0:
            return float("nan"), float("nan")
        change = np.degrees(np.unwrap(walking) - walking[0])
        return float(change[-1]), float(np.abs(change).max())

    def tracking_rms(self) -> dict[str, float]:
        """Per output, the RMS tracking error over the walking ticks (nan: none walked)."""
        names = self.config.gait.output_names
        if not self.walking.any():
            return dict.fromkeys(names, float("nan"))
        error = (self.outputs - self.desired)[self.walking]
        return {name: float(np.sqrt(np.mean(error[:, i] ** 2))) for i, name in enumerate(names)}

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
