"""Four-quadrant torque-speed envelopes, for one joint or many.

Motoring quadrants (torque in the direction of motion, I and III): the current limit holds the
torque flat at the peak up to the knee speed; above it the phase-voltage limit takes over and the
torque falls on the back-EMF line to zero at the no-load speed:

    tau_motoring(|w|) = clip(min(tau_cap, tau_peak * (w_0 - |w|) / (w_0 - w_k)), 0)

with w_k the knee and w_0 the no-load speed.

Braking quadrants (torque opposing motion, II and IV): back-EMF adds to the drive voltage
instead of fighting it, so the voltage line does not bind and only the current limit does: the
available braking torque is flat at `braking_torque_nm` at every speed (by default the peak).

Thermal derating scales the current-limited cap tau_cap (never the voltage line, which does not
depend on temperature): tau_cap = tau_peak * derating(T), see `motor_models.thermal`.

At omega = 0 both directions get the motoring limit of the positive-speed parameters upward and of
the negative-speed parameters downward (the motor is at rest, no quadrant is braking).
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, Field, model_validator

from motor_models.config_io import STRICT

FloatArray = NDArray[np.float64]


class DirectionParams(BaseModel):
    """The envelope for one direction of rotation: its motoring and its braking quadrant."""

    model_config = STRICT

    peak_torque_nm: float = Field(gt=0, description="current-limited torque below the knee")
    knee_speed_rad_s: float = Field(gt=0, description="speed where the voltage line meets the peak")
    no_load_speed_rad_s: float = Field(
        gt=0, description="speed where the voltage line reaches zero"
    )
    braking_torque_nm: float | None = Field(
        default=None, gt=0, description="flat braking limit; None means the peak torque"
    )

    @model_validator(mode="after")
    def _knee_below_no_load(self) -> "DirectionParams":
        if self.knee_speed_rad_s >= self.no_load_speed_rad_s:
            raise ValueError(
                f"knee_speed_rad_s ({self.knee_speed_rad_s}) must be below "
                f"no_load_speed_rad_s ({self.no_load_speed_rad_s})"
            )
        return self

    @property
    def braking_limit_nm(self) -> float:
        return self.peak_torque_nm if self.braking_torque_nm is None else self.braking_torque_nm


class EnvelopeParams(BaseModel):
    """A motor's torque-speed envelope at the joint (after the gearbox), in SI units.

    `negative` describes rotation at negative speed (quadrants III and II); when absent the
    envelope is symmetric and `positive` is mirrored. A calibration writes the same schema.
    """

    model_config = STRICT

    positive: DirectionParams
    negative: DirectionParams | None = None
    continuous_torque_nm: float = Field(gt=0, description="thermally sustainable torque (rated)")

    @model_validator(mode="after")
    def _continuous_below_peak(self) -> "EnvelopeParams":
        for name, direction in (("positive", self.positive), ("negative", self.negative)):
            if direction is not None and self.continuous_torque_nm > direction.peak_torque_nm:
                raise ValueError(
                    f"continuous_torque_nm ({self.continuous_torque_nm}) exceeds "
                    f"{name}.peak_torque_nm ({direction.peak_torque_nm})"
                )
        return self

    @property
    def negative_or_mirror(self) -> DirectionParams:
        return self.positive if self.negative is None else self.negative

    def speed_grid(self, n_points: int) -> FloatArray:
        """Speeds spanning both directions to 10% past the larger no-load speed."""
        top = 1.1 * max(
            self.positive.no_load_speed_rad_s, self.negative_or_mirror.no_load_speed_rad_s
        )
        return np.linspace(-top, top, n_points)


class TorqueEnvelope:
    """Torque bounds for n joints at once: `bounds(omega)` -> (tau_lb, tau_ub), each shape (n,).

    The same object serves the emulated drivers (clamping at the measured speed) and the
    controller's QP bounds, so the two can never disagree.
    """

    def __init__(self, params: Sequence[EnvelopeParams]) -> None:
        if not params:
            raise ValueError("TorqueEnvelope needs at least one joint")
        self.params = tuple(params)
        self._joints = [_JointEnvelope.of(p) for p in params]
        self.continuous_torque_nm = np.array([p.continuous_torque_nm for p in params])

    @property
    def n_joints(self) -> int:
        return len(self.params)

    def bounds(
        self, omega_rad_s: ArrayLike, derating: ArrayLike | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Lower and upper torque bounds (N·m) at joint speeds omega, optionally derated.

        `derating` in [0, 1] per joint scales the current-limited part (peak and braking torque).
        """
        omega = self._speeds(omega_rad_s)
        scale = [1.0] * len(omega) if derating is None else self._per_joint(derating, "derating")
        pairs = [j.bounds(w, s) for j, w, s in zip(self._joints, omega, scale, strict=True)]
        return self._arrays(pairs)

    def joint_bounds(self, omega_rad_s: float, derating: float = 1.0) -> tuple[float, float]:
        """(lower, upper) of a one-joint envelope, in floats: the drivers' path, where numpy's
        per-call cost would be most of the work."""
        if self.n_joints != 1:
            raise ValueError(f"joint_bounds needs a one-joint envelope, this has {self.n_joints}")
        return self._joints[0].bounds(float(omega_rad_s), float(derating))

    def continuous_bounds(self, omega_rad_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The same envelope with the current limit at the continuous (rated) torque."""
        omega = self._speeds(omega_rad_s)
        continuous = self.continuous_torque_nm.tolist()
        pairs = [
            j.capped(c).bounds(w, 1.0)
            for j, w, c in zip(self._joints, omega, continuous, strict=True)
        ]
        return self._arrays(pairs)

    def clamp(
        self, tau_nm: ArrayLike, omega_rad_s: ArrayLike, derating: ArrayLike | None = None
    ) -> FloatArray:
        """Torques limited to the envelope at the given speeds."""
        lower, upper = self.bounds(omega_rad_s, derating)
        return np.clip(np.asarray(tau_nm, dtype=np.float64), lower, upper)

    def _per_joint(self, values: ArrayLike, name: str) -> list[float]:
        array = np.asarray(values, dtype=np.float64)
        if array.size != self.n_joints:
            raise ValueError(f"{name} has {array.size} values for {self.n_joints} joints")
        result: list[float] = array.reshape(-1).tolist()
        return result

    def _speeds(self, omega_rad_s: ArrayLike) -> list[float]:
        return self._per_joint(omega_rad_s, "omega_rad_s")

    @staticmethod
    def _arrays(pairs: list[tuple[float, float]]) -> tuple[FloatArray, FloatArray]:
        lower, upper = zip(*pairs, strict=True)
        return np.array(lower), np.array(upper)


@dataclass(frozen=True, slots=True)
class _JointEnvelope:
    """One joint's envelope as plain floats, (positive, negative) direction pairs. In floats,
    not numpy: for one to a dozen joints a Python loop is as fast, and a driver's one joint
    several times faster."""

    cap: tuple[float, float]
    """Current-limited motoring torque: the peak, or less (`capped`)."""
    brake: tuple[float, float]
    slope: tuple[float, float]
    """Torque lost per rad/s above the knee: peak / (no-load − knee)."""
    no_load: tuple[float, float]

    @classmethod
    def of(cls, params: EnvelopeParams) -> "_JointEnvelope":
        pos, neg = params.positive, params.negative_or_mirror
        return cls(
            (pos.peak_torque_nm, neg.peak_torque_nm),
            (pos.braking_limit_nm, neg.braking_limit_nm),
            tuple(  # type: ignore[arg-type]
                d.peak_torque_nm / (d.no_load_speed_rad_s - d.knee_speed_rad_s) for d in (pos, neg)
            ),
            (pos.no_load_speed_rad_s, neg.no_load_speed_rad_s),
        )

    def capped(self, limit_nm: float) -> "_JointEnvelope":
        """The current limit lowered to `limit_nm` (the voltage line stays)."""
        cap = (min(self.cap[0], limit_nm), min(self.cap[1], limit_nm))
        return replace(
            self, cap=cap, brake=(min(self.brake[0], limit_nm), min(self.brake[1], limit_nm))
        )

    def bounds(self, omega: float, scale: float) -> tuple[float, float]:
        """(lower, upper) at speed omega, the current-limited parts scaled by `scale` (thermal
        derating): motoring where the torque's sign matches the motion (or at rest), else
        braking against the reverse motion. A NaN speed gets the braking limits."""
        (cap_pos, cap_neg), (brake_pos, brake_neg) = self.cap, self.brake
        speed = abs(omega)
        if omega >= 0.0:
            voltage_line = self.slope[0] * (self.no_load[0] - speed)
            upper = max(min(cap_pos * scale, voltage_line), 0.0)
        else:
            upper = brake_neg * scale
        if omega <= 0.0:
            voltage_line = self.slope[1] * (self.no_load[1] - speed)
            lower = -max(min(cap_neg * scale, voltage_line), 0.0)
        else:
            lower = -brake_pos * scale
        return lower, upper
