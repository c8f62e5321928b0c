"""The walking gait: H-LIP step placement, swing-foot trajectories, speed ramp, domain switching.

Each step lasts T (single support only). With s = (t − t_step)/T:

- COM height → z0, torso pitch → a constant.
- Swing foot relative to the stance foot, horizontal: from where it was at the start of the
  step to the H-LIP target u, x_d(s) = x0 + (u − x0) b(s), b the degree-5 Bézier
  [0, 0, e, 1 − e, 1, 1] (e = `swing_x_ease`): zero slope at both ends, curvature 20 e. e = 0 is
  the smooth step, whose peak acceleration is 5.77 (u − x0)/T²; e = 0.14 lowers it to 4.83 (the
  least a rest-to-rest move can have is 4, bang-bang), and that peak is what the swing hip pays
  for at speed. u is recomputed every tick from the LIP prediction of the pre-impact COM state;
  its own rate of change is not fed forward.
- Swing foot height: a degree-5 Bézier lift and strike, zero with zero velocity at s = 0,
  about `swing_height_m` at mid-step, and zero again at s = 1 while still descending at
  `touchdown_velocity_m_s`, so the foot strikes the ground at the planned end of the step (the
  H-LIP prediction's horizon) rather than early. Past s = 1 the foot keeps descending at that
  velocity until it touches.
- Touchdown: the swing foot's contact switch closes after `touchdown_guard` of the step, or the
  step reaches `max_step_fraction` of T; the legs swap roles and the phase restarts.
- The LIP's state is the torso's (the hip's) horizontal position and velocity relative to the
  stance foot, not the whole-body COM's (`lip_point`). The five-link walker's legs carry 60% of
  its mass, so its COM swings with the legs within a step: at 0.5 m/s the H-LIP target computed
  from the COM went from −0.06 to +0.25 m and back to +0.10 m within one step, and the swing
  foot, sent chasing it, landed 9 cm past its final target (its tracking was fine: the target
  moved). The torso carries the LIP's point mass; on it the target holds still, and both
  controllers walk 0-0.75 m/s and backward at their commanded speed.
- Commanded speed follows the target with an acceleration limit (stepping in place at 0).
- Cadence scheduled on the commanded speed: each step's duration T is chosen at its start,
  `step_duration_s` up to `cadence_schedule_m_s[0]`, `fast_step_duration_s` from
  `cadence_schedule_m_s[1]`, linear in between (rounded to 1 ms). The H-LIP orbit's step is
  u* = v T, so at 1.2 m/s 0.42 s asks for 0.50 m steps and the law's corrections reach the
  0.62 m limit: over the HIL path the CLF-QP's steps then alternated 0.11 / 0.62 m until it
  fell into walking backward. With 0.40 s (u* = 0.48 m) both controllers walk 1.2 m/s for
  60 s within 10% on a 120 N·m actuator (0.37 s held the TSC-QP but not the CLF-QP).
- Step-to-step gain scheduled on the commanded speed |v_cmd|: K is the slow poles' gain up to
  `pole_schedule_m_s[0]`, the fast poles' from `pole_schedule_m_s[1]`, and linear in between.
  The walker's step-to-step map departs from the H-LIP's most at speed: over the HIL path, at
  1.0 m/s with poles 0.12 the CLF-QP's steps alternated 0.56 / 0.19 m (a loop pole near −1)
  until one saturated at 0.62 m and the gait fell into stepping backward in place; with poles
  0.4 they were 0.34-0.45 m and it walked 0.98 m/s. At low speed the weaker gain lets the
  gait's forward bias win (poles 0.4: 0.37 m/s when asked to step in place), so the slow poles
  stay 0.12.
- Speed correction: the five-link walker's legs carry 60% of its mass, so its step-to-step
  dynamics differ from the H-LIP's by far more than on Cassie, and the deadbeat law alone
  settles at the wrong speed (seen: 0.97 m/s for 0.5 commanded). The H-LIP is therefore given
  v_ref = v_cmd + v_i, with v_i += k_i (v_cmd − v_step) after each step (v_step: the COM's
  average speed over that step), clamped to ±`speed_correction_limit_m_s`.
- 3D (`lateral`, a `LateralGait`): the lateral H-LIP's period-2 orbit of step width w beside
  the sagittal law, the torso's roll and the swing foot's y as outputs, x and y in the gait's
  frame (the torso's heading, steered against its error, fixed per step); docs/controllers.md.
- Step-time adaptation, per axis (`clamped_step_remaining_s`, of the gait for x and of
  `lateral` for y): a swing foot whose law's target lies past what it may reach (the longest
  step, the widths) finishes its step sooner, so that the next foot swings sooner.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, Field, model_validator

from controller.hlip import Hlip, stepping_law
from controller.robot_model import ModelTerms
from controller.trajectories import Bezier, Desired, constant
from motor_models.config_io import STRICT

Pole = Annotated[float, Field(gt=-1.0, lt=1.0)]
"""A discrete-time pole of the step-to-step loop, |z| < 1."""


class LateralGait(BaseModel):
    """The lateral half of a 3D gait (Xiong and Ames' 3D H-LIP): a period-2 orbit along y, the
    feet `step_width_m` apart, stabilized by its own stepping law. Without it the gait is
    sagittal only (the planar walker)."""

    model_config = STRICT

    step_width_m: float = Field(gt=0.0, lt=1.0)
    """w: where the swing foot lands across from the stance foot on the orbit (|u_y| = w at
    zero lateral speed)."""
    min_step_width_m: float = Field(0.0, ge=0.0)
    """The swing foot never lands nearer the stance foot's side than this (legs uncrossed)."""
    max_step_width_m: float = Field(gt=0.0)
    step_to_step_poles: tuple[Pole, Pole] = (0.0, 0.0)
    """Eigenvalues of the lateral step-to-step closed loop (0, 0: deadbeat)."""
    torso_roll_rad: float = Field(0.0, ge=-0.5, le=0.5)
    steering_gains: tuple[float, float] = (0.0, 0.0)
    """(k_x, k_y) of the steering by the gait's frame: the steps are placed in a frame turned
    from the torso's heading ψ against its error, ψ_g = ψ − (k_x sat(v_x/v_s) + k_y sat(|v_y|/v_s))
    · ψ (the reference heading is the world's x, where the robot stood; v the commanded
    velocity, sat clips to ±1). k = 0: the torso's own frame. A robot without a yaw joint
    steers this way: stepping in the world's axes (k_x = 1) turned Bolt back toward its
    heading walking forward and away from it walking backward; k_x = 3 turns it back both
    ways."""
    steering_speed_m_s: float = Field(0.1, gt=0.0)
    """v_s, the commanded speed from which the steering acts in full."""
    steering_rate_gains: tuple[float, float] = (0.0, 0.0)
    """(k_dx, k_dy) in s: the frame also turns against the heading's rate, ψ_g −= (k_dx
    sat(v_x/v_s) + k_dy sat(|v_y|/v_s)) ψ̇, ψ̇ over the last two steps (one period of the
    lateral orbit: each single step's yaw swings one way). Bolt: sideways its heading swung
    0-50° over ~17 s with k_dy = 0, within 16° with 4; walking backward over HIL the CLF-QP's
    heading swung ±10° (the frame ±40°) and it walked 12% short with k_dx = 0, within 8° and
    1.5% with 1 (2 overshot: 15° walking forward; docs/robots.md)."""
    clamped_step_remaining_s: float | None = Field(None, gt=0.0)
    """Step-time adaptation: when the lateral law's target lies more than `clamp_margin_m`
    outside the widths (across to the stance foot's side: a push toward it, which this foot
    cannot catch; or past `max_step_width_m`), the rest of the step is hurried to last this
    long, so that the foot lands and the next one swings sooner: over a step the LIP's
    divergence grows e^(λT), 4.2× over Bolt's 0.25 s. None: never. Bolt, 0.1 s: side pushes
    of a quarter of its weight for 0.1 s recovered over HIL (none without), half of it by the
    TSC-QP (docs/robots.md)."""
    clamp_margin_m: float = Field(0.04, ge=0.0)
    """At 0.02 m the hurry also fired in plain sideways walking (its narrow steps' targets) and
    felled the CLF-QP over HIL; at 0.04 it did not."""
    heading_feedforward_rad_s2_per_m_s: float = 0.0
    """k_ψ: the heading task's desired yaw acceleration is ψ̈ᵈ = −k_ψ v_y (v_y the commanded
    lateral speed, ramped), so its PD acts on what is left. Walking sideways Bolt turns toward
    where it walks (~4°/s at 0.15 m/s, with the steering on), a steady yaw moment the heading
    PD alone met at an error of 8-12° (its k_p 40: 0.15-0.2 rad for the ~7 rad/s² it needs);
    k_ψ = 50 gives that moment at zero error (docs/robots.md)."""
    speed_integral_gain: float = Field(0.0, ge=0.0, le=2.0)
    """k_i of the lateral speed correction, as the sagittal one's but on the average over the
    last two steps (one period of the orbit: a single step's sways to one side); 0: none."""

    @model_validator(mode="after")
    def _widths_ordered(self) -> "LateralGait":
        if not self.min_step_width_m <= self.step_width_m <= self.max_step_width_m:
            raise ValueError(
                "lateral widths must be min_step_width_m <= step_width_m <= max_step_width_m, "
                f"got {self.min_step_width_m}, {self.step_width_m}, {self.max_step_width_m}"
            )
        return self


PLANAR_OUTPUT_NAMES = ("com_height", "torso_pitch", "swing_foot_x", "swing_foot_z")
"""The sagittal gait's output rows, all relative degree 2, in the order of the QP's gains."""
SPATIAL_OUTPUT_NAMES = (
    "com_height",
    "torso_roll",
    "torso_pitch",
    "swing_foot_x",
    "swing_foot_y",
    "swing_foot_z",
)
"""The 3D gait's (with `lateral`)."""


class GaitParams(BaseModel):
    """Gait settings (validated; part of an experiment file)."""

    model_config = STRICT

    com_height_m: float = Field(0.64, gt=0.2, lt=1.5)
    torso_pitch_rad: float = Field(0.22, ge=-0.5, le=0.5)
    step_duration_s: float = Field(0.42, gt=0.1, lt=2.0)
    fast_step_duration_s: float = Field(0.40, gt=0.1, lt=2.0)
    """The step duration from the upper end of `cadence_schedule_m_s`."""
    cadence_schedule_m_s: tuple[float, float] = (1.0, 1.2)
    """|Commanded speed| over which T moves linearly from `step_duration_s` to the fast one."""
    swing_height_m: float = Field(0.08, gt=0.0, lt=0.3)
    swing_x_ease: float = Field(0.14, ge=0.0, le=0.5)
    """Inner coefficient e of the swing foot's horizontal Bézier [0, 0, e, 1 − e, 1, 1]."""
    touchdown_velocity_m_s: float = Field(0.28, ge=0.0, lt=2.0)
    max_step_length_m: float = Field(0.62, gt=0.0)
    clamped_step_remaining_s: float | None = Field(None, gt=0.0)
    """Step-time adaptation along x, as `LateralGait.clamped_step_remaining_s` across: when the
    sagittal law's target lies more than `clamp_margin_m` past ±`max_step_length_m` (a push
    this step cannot catch), the rest of the step is hurried to last this long. None: never.
    Bolt, 0.1 s: in the direct loop both QPs recover 0.1 s pushes of 0.55-0.9 of its weight
    from behind and in front, on a ragged edge (at its former heading k_d 12 the CLF-QP fell to
    0.75 and 0.85 from behind); without it the TSC-QP fell from 8 N (0.65), the CLF-QP from 7 N
    (docs/robots.md). The walker's
    30 N·s forward push is not helped: over HIL the TSC-QP fell at 4.1-4.2 s with 0.15-0.25 s,
    5.0 s without."""
    clamp_margin_m: float = Field(0.0, ge=0.0)
    acceleration_m_s2: float = Field(0.5, gt=0.0, description="limit on the commanded speed")
    touchdown_guard: float = Field(0.7, gt=0.0, lt=1.0)
    max_step_fraction: float = Field(1.2, ge=1.0, le=2.0)
    step_to_step_poles: tuple[Pole, Pole] = (0.12, 0.12)
    """Eigenvalues of the H-LIP step-to-step closed loop at low speed: inside the unit circle."""
    fast_step_to_step_poles: tuple[Pole, Pole] = (0.4, 0.4)
    """The same, from the upper end of `pole_schedule_m_s`."""
    pole_schedule_m_s: tuple[float, float] = (0.5, 1.0)
    """|Commanded speed| over which the gain moves linearly from the slow poles' to the fast."""
    speed_integral_gain: float = Field(0.4, ge=0.0, le=2.0)
    speed_correction_limit_m_s: float = Field(0.7, ge=0.0)
    lip_point: Literal["torso", "com"] = "torso"
    """Whose horizontal state the H-LIP law reads: the torso frame's or the whole-body COM's."""
    lateral: LateralGait | None = None
    """The lateral stepping of a 3D robot; None: sagittal only (a planar robot)."""

    @property
    def output_names(self) -> tuple[str, ...]:
        """The output rows this gait drives, in the order of the QP's gains."""
        return PLANAR_OUTPUT_NAMES if self.lateral is None else SPATIAL_OUTPUT_NAMES

    @model_validator(mode="after")
    def _schedules_ordered(self) -> "GaitParams":
        for name in ("pole_schedule_m_s", "cadence_schedule_m_s"):
            low, high = getattr(self, name)
            if not 0.0 <= low < high:
                raise ValueError(f"{name} must be 0 <= low < high, got [{low}, {high}]")
        return self

    def step_duration_at(self, speed_m_s: float) -> float:
        """T for a step begun at commanded speed `speed_m_s` (the cadence schedule), in s to
        1 ms."""
        weight = _schedule_weight(self.cadence_schedule_m_s, speed_m_s)
        slow, fast = self.step_duration_s, self.fast_step_duration_s
        return round(slow + weight * (fast - slow), 3)


def _schedule_weight(schedule_m_s: tuple[float, float], speed_m_s: float) -> float:
    """0 up to the schedule's lower |speed|, 1 from its upper, linear in between."""
    low, high = schedule_m_s
    return min(max((abs(speed_m_s) - low) / (high - low), 0.0), 1.0)


@dataclass(frozen=True)
class StepShape:
    """What depends on a step's duration T: its H-LIP (orbit, prediction, the slow and fast
    poles' gains) and the swing foot's lift, whose strike velocity scales with 1/T."""

    hlip: Hlip
    gains: tuple[tuple[float, float], tuple[float, float]]
    lift: Bezier
    lateral_gain: tuple[float, float] | None
    """K of the lateral stepping law (None: no lateral gait)."""

    @classmethod
    def build(cls, params: GaitParams, step_duration_s: float) -> "StepShape":
        slow = Hlip(params.com_height_m, step_duration_s, poles=params.step_to_step_poles)
        fast = Hlip(params.com_height_m, step_duration_s, poles=params.fast_step_to_step_poles)
        # b'(1) = 5 (α5 − α4) = −v_td T   =>   α4 = v_td T / 5
        strike = params.touchdown_velocity_m_s * step_duration_s / 5.0
        peak = 1.6 * params.swing_height_m  # the mid-step value of [0, 0, a, a, ~0, 0] is a·0.625
        lateral = params.lateral
        lateral_gain = None
        if lateral is not None:
            poles = lateral.step_to_step_poles
            lateral_gain = Hlip(params.com_height_m, step_duration_s, poles=poles).gain
        lift = Bezier([0.0, 0.0, peak, peak, strike, 0.0])
        return cls(slow, (slow.gain, fast.gain), lift, lateral_gain)


@dataclass(frozen=True, slots=True)
class StepEvent:
    """One completed step (for logs and plots)."""

    time_s: float
    stance: str
    """The stance foot that just ended."""
    step_length_m: float
    """Where the swing foot landed, relative to the old stance foot."""
    target_m: float
    """The H-LIP target at touchdown."""
    com_pre_impact: tuple[float, float]
    by_contact: bool
    average_speed_m_s: float
    """COM displacement over the step divided by its duration."""


@dataclass
class GaitState:
    stance: str
    step_start_s: float
    swing_start_x_m: float
    step_duration_s: float
    swing_start_y_m: float = 0.0
    """The swing foot's lateral offset from the stance foot at the step's start (3D gait)."""
    target_y_m: float = 0.0
    lateral_excess_m: float = 0.0
    """How far outside the widths the lateral law's target lay, last tick (0: within)."""
    sagittal_excess_m: float = 0.0
    """How far past the longest step the sagittal law's target lay, last tick (0: within)."""
    hurry: tuple[float, float, float] | None = None
    """(t_c s, s_c, rate 1/s) of a hurried step (`clamped_step_remaining_s`): from
    t_c its phase runs from s_c at this rate."""
    speed_m_s: float = 0.0
    lateral_speed_m_s: float = 0.0
    """The commanded lateral speed, ramped as the forward one (3D gait)."""
    lateral_correction_m_s: float = 0.0
    """v_i along y: the lateral orbit's velocity is the command plus this (3D gait)."""
    last_step_y: tuple[float, float] = (0.0, 0.0)
    """The previous step's lateral COM travel (m) and duration (s), for the two-step average."""
    speed_correction_m_s: float = 0.0
    step_start_com_x_m: float = 0.0
    step_start_com_y_m: float = 0.0
    heading: tuple[float, float] = (1.0, 0.0)
    """(cos ψ_g, sin ψ_g) of the gait's frame for this step, fixed at its start (the torso's
    heading, steered: `GaitPlanner._heading`): a 3D gait's x and y are this frame's axes
    (forward, left); a planar gait's are the world's."""
    step_headings: tuple[tuple[float, float], ...] = ()
    """(time s, torso heading ψ rad) at the starts of the last three steps (3D gait)."""
    target_m: float = 0.0
    events: list[StepEvent] = field(default_factory=list)


class GaitPlanner:
    """Desired outputs for the current domain, and when to switch domains."""

    def __init__(self, params: GaitParams, feet: Mapping[str, str], torso_frame: str) -> None:
        """`feet` maps a stance name ('left', 'right') to its contact-point frame."""
        self.params = params
        self.feet = dict(feet)
        self.torso_frame = torso_frame
        self._shapes: dict[float, StepShape] = {}
        """StepShape by step duration (the cadence schedule's 1 ms grid)."""
        ease = params.swing_x_ease
        self._advance = Bezier([0.0, 0.0, ease, 1.0 - ease, 1.0, 1.0])
        self._held = {  # constant set points, built once (read-only arrays)
            "com_height": constant([params.com_height_m]),
            "torso_pitch": constant([params.torso_pitch_rad]),
        }
        if params.lateral is not None:
            self._held["torso_roll"] = constant([params.lateral.torso_roll_rad])
            self._held["heading"] = constant([0.0])  # the QP's heading task (world x)
        for desired in self._held.values():
            for array in (desired.value, desired.velocity, desired.acceleration):
                array.flags.writeable = False
        self.state: GaitState | None = None

    @property
    def stance(self) -> str:
        assert self.state is not None
        return self.state.stance

    @property
    def hlip(self) -> Hlip:
        """The current step's H-LIP (before walking: the slowest cadence's)."""
        return self._shape().hlip

    def _shape(self) -> StepShape:
        duration = self.params.step_duration_s if self.state is None else self.state.step_duration_s
        shape = self._shapes.get(duration)
        if shape is None:
            shape = self._shapes[duration] = StepShape.build(self.params, duration)
        return shape

    @property
    def swing(self) -> str:
        return "right" if self.stance == "left" else "left"

    def start(self, time_s: float, stance: str, terms: ModelTerms) -> None:
        """Begin walking (at release) with `stance` on the ground."""
        self.state = GaitState(
            stance,
            time_s,
            0.0,
            self.params.step_duration_s,
            step_start_com_x_m=float(terms.com_position[0]),
            step_start_com_y_m=float(terms.com_position[1]),
        )
        self.state.heading = self._heading(time_s, terms)
        self.state.swing_start_x_m = self._swing_x(terms, stance)
        self.state.swing_start_y_m = self._swing_x(terms, stance, axis=1)

    def _heading(self, time_s: float, terms: ModelTerms) -> tuple[float, float]:
        """(cos ψ_g, sin ψ_g) of the gait's frame for the step beginning now: the torso's
        heading ψ steered back toward the world's x (`LateralGait.steering_gains`, and
        `steering_rate_gains` on its rate); a planar gait's is the world's."""
        state, lateral = self.state, self.params.lateral
        assert state is not None
        if lateral is None:
            return 1.0, 0.0
        rotation = terms.frames[self.torso_frame].pose
        heading = math.atan2(rotation[1, 0], rotation[0, 0])
        state.step_headings = (*state.step_headings[-2:], (time_s, heading))
        then_s, then = state.step_headings[0]
        turned = math.remainder(heading - then, math.tau)  # across ±π too
        rate = turned / (time_s - then_s) if time_s > then_s else 0.0
        forward, sideways = state.speed_m_s, state.lateral_speed_m_s
        v_s, (k_x, k_y) = lateral.steering_speed_m_s, lateral.steering_gains
        k_dx, k_dy = lateral.steering_rate_gains
        along, across = min(max(forward / v_s, -1.0), 1.0), min(abs(sideways) / v_s, 1.0)
        angle = heading - (k_x * along + k_y * across) * heading
        angle -= (k_dx * along + k_dy * across) * rate
        return math.cos(angle), math.sin(angle)

    def _along(self, world: np.ndarray, axis: int) -> float:
        """A world vector's component along the gait's x (axis 0) or y (1): the world's for a
        planar gait, the step's heading frame's for a 3D one."""
        if self.params.lateral is None:
            return float(world[axis])
        assert self.state is not None
        c, s = self.state.heading
        x, y = float(world[0]), float(world[1])
        return c * x + s * y if axis == 0 else c * y - s * x

    def _swing_x(self, terms: ModelTerms, stance: str, axis: int = 0) -> float:
        """The swing foot's offset from the stance foot along the gait's x (or y, `axis`)."""
        swing = "right" if stance == "left" else "left"
        offset = terms.frames[self.feet[swing]].position - terms.frames[self.feet[stance]].position
        return self._along(offset, axis)

    def gain(self, speed_m_s: float) -> tuple[float, float]:
        """K at commanded speed `speed_m_s` for the current step's T: the slow and fast poles'
        gains blended."""
        weight = _schedule_weight(self.params.pole_schedule_m_s, speed_m_s)
        (slow_p, slow_v), (fast_p, fast_v) = self._shape().gains
        return slow_p + weight * (fast_p - slow_p), slow_v + weight * (fast_v - slow_v)

    def phase(self, time_s: float) -> float:
        state = self.state
        assert state is not None
        if state.hurry is not None:
            since_s, phase, rate = state.hurry
            return phase + (time_s - since_s) * rate
        return (time_s - state.step_start_s) / state.step_duration_s

    def _phase_rate(self) -> float:
        """ds/dt of the current step (1/T, or a hurried step's rate)."""
        state = self.state
        assert state is not None
        return 1.0 / state.step_duration_s if state.hurry is None else state.hurry[2]

    def _hurry_if_clamped(self, time_s: float, s: float) -> None:
        """Hurry the rest of the step when this foot cannot land where the sagittal or the
        lateral law wants it; the phase stays continuous, its rate rises."""
        state, params, lateral = self.state, self.params, self.params.lateral
        assert state is not None
        if state.hurry:
            return
        clamped = [
            (params.clamped_step_remaining_s, state.sagittal_excess_m > params.clamp_margin_m)
        ]
        if lateral is not None:
            excess = state.lateral_excess_m > lateral.clamp_margin_m
            clamped.append((lateral.clamped_step_remaining_s, excess))
        for remaining_s, outside in clamped:
            if remaining_s is None or not outside:
                continue
            rate = (1.0 - s) / remaining_s
            if rate > self._phase_rate():
                state.hurry = time_s, s, rate
                return

    def update(
        self,
        time_s: float,
        dt_s: float,
        target_m_s: tuple[float, float],
        terms: ModelTerms,
        swing_contact: bool,
    ) -> dict[str, Desired]:
        """Advance the speed ramps toward the (forward, lateral) target, switch domains on
        touchdown, and return the desired outputs."""
        state = self.state
        assert state is not None
        limit = self.params.acceleration_m_s2 * dt_s
        forward, lateral = target_m_s
        state.speed_m_s += min(max(forward - state.speed_m_s, -limit), limit)
        if lateral or state.lateral_speed_m_s:
            step = min(max(lateral - state.lateral_speed_m_s, -limit), limit)
            state.lateral_speed_m_s += step
        s = self.phase(time_s)
        touchdown = swing_contact and s >= self.params.touchdown_guard
        if touchdown or s >= self.params.max_step_fraction:
            self._switch(time_s, terms, by_contact=touchdown)
            s = 0.0
        else:  # a hurry starts at this phase, s, so s stands
            self._hurry_if_clamped(time_s, s)
        return self._desired(time_s, s, terms)

    def _lip_vectors(self, terms: ModelTerms) -> tuple[np.ndarray, np.ndarray]:
        """`lip_point`'s position from the stance foot and its velocity, world vectors."""
        stance = terms.frames[self.feet[self.stance]]
        if self.params.lip_point == "torso":
            torso = terms.frames[self.torso_frame]
            position, velocity = torso.position, torso.linear_jacobian @ terms.v
        else:
            position, velocity = terms.com_position, terms.com_jacobian @ terms.v
        return position - stance.position, velocity

    def _com_relative(self, terms: ModelTerms) -> tuple[float, float]:
        """The LIP state along the gait's x: `lip_point`'s position and velocity from the
        stance foot."""
        offset, velocity = self._lip_vectors(terms)
        return self._along(offset, 0), self._along(velocity, 0)

    def _switch(self, time_s: float, terms: ModelTerms, by_contact: bool) -> None:
        state = self.state
        assert state is not None
        landed = self._swing_x(terms, state.stance)
        com_x, com_y = float(terms.com_position[0]), float(terms.com_position[1])
        duration = max(time_s - state.step_start_s, 1e-6)
        moved = np.array([com_x - state.step_start_com_x_m, com_y - state.step_start_com_y_m])
        step_speed = self._along(moved, 0) / duration
        if self.params.lateral is not None:
            self._correct_lateral_speed(self._along(moved, 1), duration)
        limit = self.params.speed_correction_limit_m_s
        state.speed_correction_m_s = float(
            np.clip(
                state.speed_correction_m_s
                + self.params.speed_integral_gain * (state.speed_m_s - step_speed),
                -limit,
                limit,
            )
        )
        state.events.append(
            StepEvent(
                time_s,
                state.stance,
                landed,
                state.target_m,
                self._com_relative(terms),
                by_contact,
                step_speed,
            )
        )
        state.step_start_com_x_m, state.step_start_com_y_m = com_x, com_y
        state.heading = self._heading(time_s, terms)
        new_stance = self.swing
        state.stance = new_stance
        state.step_start_s = time_s
        state.step_duration_s = self.params.step_duration_at(state.speed_m_s)
        state.hurry, state.lateral_excess_m, state.sagittal_excess_m = None, 0.0, 0.0
        state.swing_start_x_m = self._swing_x(terms, new_stance)
        state.swing_start_y_m = self._swing_x(terms, new_stance, axis=1)

    def _correct_lateral_speed(self, travel_m: float, duration_s: float) -> None:
        """v_i,y += k_i (v_cmd,y − v_stride,y), v_stride,y over this step and the one before,
        clamped to ±`speed_correction_limit_m_s`."""
        state, lateral = self.state, self.params.lateral
        assert state is not None and lateral is not None
        last_travel_m, last_duration_s = state.last_step_y
        state.last_step_y = travel_m, duration_s
        if last_duration_s == 0.0 or lateral.speed_integral_gain == 0.0:
            return
        stride_m_s = (travel_m + last_travel_m) / (duration_s + last_duration_s)
        limit = self.params.speed_correction_limit_m_s
        error = state.lateral_speed_m_s - stride_m_s
        correction = state.lateral_correction_m_s + lateral.speed_integral_gain * error
        state.lateral_correction_m_s = min(max(correction, -limit), limit)

    def _desired(self, time_s: float, s: float, terms: ModelTerms) -> dict[str, Desired]:
        state, params = self.state, self.params
        assert state is not None
        shape, rate = self._shape(), self._phase_rate()
        hlip = shape.hlip
        offset, velocity = self._lip_vectors(terms)
        p, v = self._along(offset, 0), self._along(velocity, 0)
        remaining = max((1.0 - s) / rate, 0.0)
        p_pre, v_pre = hlip.predict(p, v, remaining)
        reference = state.speed_m_s + state.speed_correction_m_s
        target = hlip.step_length(p_pre, v_pre, reference, self.gain(state.speed_m_s))
        longest = params.max_step_length_m
        state.sagittal_excess_m = max(abs(target) - longest, 0.0)
        state.target_m = min(max(target, -longest), longest)
        b, db, ddb = self._advance(s)
        span = state.target_m - state.swing_start_x_m
        if s <= 1.0:
            lift, dlift, ddlift = shape.lift(s)
            z, dz, ddz = lift[0], dlift[0] * rate, ddlift[0] * rate**2
        else:  # late: keep striking down until the contact switch closes
            dz = -params.touchdown_velocity_m_s
            z, ddz = dz * (s - 1.0) / rate, 0.0
        x = (state.swing_start_x_m + span * b[0], span * db[0] * rate, span * ddb[0] * rate**2)
        if params.lateral is None:
            swing = Desired(np.array([x[0], z]), np.array([x[1], dz]), np.array([x[2], ddz]))
        else:
            lip_y = self._along(offset, 1), self._along(velocity, 1)
            y = self._lateral(lip_y, shape, remaining, b[0], db[0] * rate, ddb[0] * rate**2)
            c, s_ = state.heading  # the step's heading frame to the world's (constant in a step)
            swing = Desired(
                np.array([c * x[0] - s_ * y[0], s_ * x[0] + c * y[0], z]),
                np.array([c * x[1] - s_ * y[1], s_ * x[1] + c * y[1], dz]),
                np.array([c * x[2] - s_ * y[2], s_ * x[2] + c * y[2], ddz]),
            )
        return {**self._held, **self._heading_desired(), "swing_foot": swing}

    def _heading_desired(self) -> dict[str, Desired]:
        """The heading task's reference when the lateral command asks for a yaw acceleration
        (`LateralGait.heading_feedforward_rad_s2_per_m_s`); otherwise the held one."""
        state, lateral = self.state, self.params.lateral
        assert state is not None
        if lateral is None or not (
            lateral.heading_feedforward_rad_s2_per_m_s and state.lateral_speed_m_s
        ):
            return {}
        acceleration = -lateral.heading_feedforward_rad_s2_per_m_s * state.lateral_speed_m_s
        return {"heading": Desired(np.zeros(1), np.zeros(1), np.array([acceleration]))}

    def _lateral(
        self,
        lip_y: tuple[float, float],
        shape: StepShape,
        remaining_s: float,
        b: float,
        db: float,
        ddb: float,
    ) -> tuple[float, float, float]:
        """The swing foot's lateral offset, rate and acceleration: from where it started to the
        lateral stepping law's target on the period-2 orbit at the commanded lateral speed,
        kept on the swing foot's own side between the widths' limits; `b` the advance of the
        step; `lip_y` the LIP state along the gait's y."""
        state, lateral = self.state, self.params.lateral
        assert state is not None and lateral is not None
        p_pre, v_pre = shape.hlip.predict(*lip_y, remaining_s)
        left = state.stance == "left"
        velocity = state.lateral_speed_m_s + state.lateral_correction_m_s
        orbit = shape.hlip.orbit_p2(velocity, lateral.step_width_m, left_stance=left)
        assert shape.lateral_gain is not None
        target = stepping_law(orbit, p_pre, v_pre, shape.lateral_gain)
        side = -1.0 if left else 1.0  # the swing foot lands on its own side of the stance foot
        wanted = side * target
        narrowest, widest = lateral.min_step_width_m, lateral.max_step_width_m
        state.lateral_excess_m = max(narrowest - wanted, wanted - widest, 0.0)
        width = min(max(wanted, narrowest), widest)
        state.target_y_m = side * width
        span = state.target_y_m - state.swing_start_y_m
        return state.swing_start_y_m + span * b, span * db, span * ddb
