"""Fitting the envelope's parameters to saturated samples, per direction of rotation.

Motoring samples (torque along the motion) follow min(τ_peak, b (ω_0 − |ω|)):
- τ_peak: the median of the samples on the plateau (within 1.5% of the largest);
- the voltage line: least squares τ = a − b|ω| over the samples clearly below the plateau and
  above zero (3% .. 97% of τ_peak), giving ω_0 = a / b and the knee ω_k = (a − τ_peak) / b.
Braking samples (torque against the motion) are flat at the current limit: their median.
The continuous torque is thermal, not measured by this sweep: it is kept from the datasheet.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hil.errors import HilError
from motor_models.envelope import DirectionParams, EnvelopeParams, TorqueEnvelope

if TYPE_CHECKING:  # the sweep imports the fit's criteria (it refines until they are met)
    from hil.calibration.sweep import Sample

PLATEAU = 0.985
LINE_RANGE = (0.03, 0.97)
MIN_LINE_POINTS = 4


PEAK = "the peak torque"
VOLTAGE_LINE = "the voltage line (knee and no-load speed)"


class FitError(HilError):
    """The samples do not determine the envelope (too few saturated points); `limit` names the
    part of the envelope that the sweep could not see."""

    def __init__(self, message: str, limit: str) -> None:
        super().__init__(message)
        self.limit = limit


def plateau_peak(torque: np.ndarray) -> float:
    """The peak from motoring limits: the median of those within 1.5% of the largest."""
    return float(np.median(torque[torque >= PLATEAU * torque.max()]))


def on_voltage_line(torque: np.ndarray, peak: float) -> np.ndarray:
    """Which motoring limits the line is fitted to: clearly below the plateau, above zero."""
    return (torque > LINE_RANGE[0] * peak) & (torque < LINE_RANGE[1] * peak)


def motoring_limits(samples: "Sequence[Sample]", sign: float) -> tuple[np.ndarray, np.ndarray]:
    """(|ω|, |τ|) of the saturated motoring samples of one direction of rotation."""
    points = [
        (abs(s.speed_rad_s), abs(s.achieved_nm))
        for s in samples
        if s.saturated and np.sign(s.speed_rad_s) == sign and np.sign(s.commanded_nm) == sign
    ]
    speed, torque = np.array(points, dtype=np.float64).reshape(-1, 2).T
    return speed, torque


@dataclass(frozen=True)
class Fit:
    envelope: EnvelopeParams
    rms_error_nm: float
    """RMS of achieved − fitted torque over every saturated sample."""
    samples_used: int


def _direction(samples: "Sequence[Sample]", sign: float, torque_range_nm: float) -> DirectionParams:
    name = "positive" if sign > 0 else "negative"
    censored = [
        s
        for s in samples
        if not s.saturated
        and np.sign(s.speed_rad_s) == np.sign(s.commanded_nm) == sign
        and abs(s.commanded_nm) >= PLATEAU * torque_range_nm
    ]
    if censored:
        raise FitError(
            f"{name} speeds: {PEAK} is not seen: at {len(censored)} speeds the motor delivered "
            f"the whole command range ({torque_range_nm:g} N·m): its peak is above what can be "
            "commanded; calibrate with a larger driver torque range (--torque-range)",
            PEAK,
        )
    braking = [
        abs(s.achieved_nm)
        for s in samples
        if s.saturated and np.sign(s.speed_rad_s) == sign and np.sign(s.commanded_nm) == -sign
    ]
    speed, torque = motoring_limits(samples, sign)
    if not torque.size:
        raise FitError(f"{name} speeds: {PEAK} is not seen: no saturated motoring sample", PEAK)
    peak = plateau_peak(torque)
    if peak >= PLATEAU * torque_range_nm:
        raise FitError(
            f"{name} speeds: {PEAK} is not seen: the plateau ({peak:.1f} N·m) is the protocol's "
            f"torque range ({torque_range_nm:g} N·m): the motor may deliver more than can be "
            "commanded; calibrate with a larger driver torque range (--torque-range)",
            PEAK,
        )
    line = on_voltage_line(torque, peak)
    if line.sum() < MIN_LINE_POINTS:
        raise FitError(
            f"{name} speeds: {VOLTAGE_LINE} is not seen: {int(line.sum())} samples on it, need "
            f"{MIN_LINE_POINTS} (swept up to {speed.max():.2f} rad/s): sweep more speeds "
            "(--speeds) or higher ones (the ceiling, --max-speed, may be too low)",
            VOLTAGE_LINE,
        )
    slope, intercept = np.polyfit(speed[line], torque[line], 1)  # τ = intercept + slope |ω|
    if slope >= 0:
        raise FitError(
            f"{name} speeds: {VOLTAGE_LINE} is not seen: the torque does not fall with speed",
            VOLTAGE_LINE,
        )
    no_load = -intercept / slope
    knee = (peak - intercept) / slope
    return DirectionParams(
        peak_torque_nm=peak,
        knee_speed_rad_s=float(knee),
        no_load_speed_rad_s=float(no_load),
        braking_torque_nm=float(np.median(braking)) if braking else None,
    )


def fit_envelope(
    samples: "Sequence[Sample]", continuous_torque_nm: float, torque_range_nm: float
) -> Fit:
    """`torque_range_nm`: the MIT command range; a plateau there is not the motor's peak."""
    positive = _direction(samples, 1.0, torque_range_nm)
    negative = _direction(samples, -1.0, torque_range_nm)
    continuous = min(continuous_torque_nm, positive.peak_torque_nm, negative.peak_torque_nm)
    envelope = EnvelopeParams(positive=positive, negative=negative, continuous_torque_nm=continuous)
    used = [s for s in samples if s.saturated]
    model = TorqueEnvelope([envelope])
    errors = []
    for s in used:
        lower, upper = model.bounds([s.speed_rad_s])
        errors.append(s.achieved_nm - (upper[0] if s.commanded_nm > 0 else lower[0]))
    rms = float(np.sqrt(np.mean(np.square(errors)))) if errors else 0.0
    return Fit(envelope, rms, len(used))
