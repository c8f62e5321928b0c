"""Four-quadrant torque-speed envelopes, vectorized over joints.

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

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

FloatArray = NDArray[np.float64]


class DirectionParams(BaseModel):
    """The envelope for one direction of rotation: its motoring and its braking quadrant."""

    model_config = ConfigDict(extra="forbid", frozen=True)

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

    model_config = ConfigDict(extra="forbid", frozen=True)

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


class TorqueEnvelope:
    """Torque bounds for n joints at once: `bounds(omega)` -> (tau_lb, tau_ub), each shape (n,).

    The same object serves the emulated drivers (clamping at the measured speed) and the
    controller's QP bounds, so the two can never disagree.
    """

    def __init__(self, params: Sequence[EnvelopeParams]) -> None:
        if not params:
            raise ValueError("TorqueEnvelope needs at least one joint")
        self.params = tuple(params)
        pos = [p.positive for p in params]
        neg = [p.negative_or_mirror for p in params]
        self._peak = np.array([[d.peak_torque_nm for d in pos], [d.peak_torque_nm for d in neg]])
        self._knee = np.array(
            [[d.knee_speed_rad_s for d in pos], [d.knee_speed_rad_s for d in neg]]
        )
        self._no_load = np.array(
            [[d.no_load_speed_rad_s for d in pos], [d.no_load_speed_rad_s for d in neg]]
        )
        self._brake = np.array(
            [[d.braking_limit_nm for d in pos], [d.braking_limit_nm for d in neg]]
        )
        self._slope = self._peak / (self._no_load - self._knee)
        self._row_sign = np.array([[1.0], [-1.0]])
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
        if derating is None:
            return self._bounds(omega_rad_s, self._peak, self._brake)
        scale = np.asarray(derating, dtype=np.float64)
        return self._bounds(omega_rad_s, self._peak * scale, self._brake * scale)

    def continuous_bounds(self, omega_rad_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The same envelope with the current limit at the continuous (rated) torque."""
        cont = self.continuous_torque_nm
        return self._bounds(
            omega_rad_s, np.minimum(self._peak, cont), np.minimum(self._brake, cont)
        )

    def clamp(
        self, tau_nm: ArrayLike, omega_rad_s: ArrayLike, derating: ArrayLike | None = None
    ) -> FloatArray:
        """Torques limited to the envelope at the given speeds."""
        lower, upper = self.bounds(omega_rad_s, derating)
        return np.clip(np.asarray(tau_nm, dtype=np.float64), lower, upper)

    def _bounds(
        self, omega_rad_s: ArrayLike, cap_nm: FloatArray, brake_nm: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Bounds with current caps per direction (rows: positive, negative speed); caps are
        at most the peak. Both directions' motoring limits are computed at once, (2, n)."""
        omega = np.asarray(omega_rad_s, dtype=np.float64).reshape(self.n_joints)
        motoring = np.minimum(cap_nm, self._slope * (self._no_load - np.abs(omega)))
        np.maximum(motoring, 0.0, out=motoring)
        # row 0 is the upper bound, row 1 minus the lower: motoring where the torque's sign
        # matches the motion (or at rest), else braking against the reverse motion
        limits = np.where(self._row_sign * omega >= 0.0, motoring, brake_nm[::-1])
        return -limits[1], limits[0]
