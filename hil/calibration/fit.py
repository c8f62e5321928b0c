"""Fitting the envelope, the friction and the transducer's zero to one sweep, with intervals.

Model of a transducer reading r at speed ω (sgn s), winding torque τ_em from the driver:

    r = z − f(ω) + τ_em,      f(ω) = sgn(ω) (τ_c + b |ω|)        (z: the transducer's zero)
    τ_em = τ_sent                             at zero command (a tare sample: the command as the
                                              frame carries it, −range/4095 in 12-bit MIT)
    τ_em = s · min(τ_peak, τ_peak (ω_0 − |ω|)/(ω_0 − ω_k))⁺    saturated, motoring
    τ_em = −s · τ_brake                       saturated, braking (current limit only)

per direction of rotation (τ_peak, ω_k, ω_0, τ_brake), z, τ_c and b shared. First a start
(`start_guess`): z, τ_c, b by linear least squares on the tares; then per direction the plateau's
median and a line through the motoring limits between 3% and 97% of it (this is where a sweep
that cannot see a limit is refused). Then all at once by `scipy.optimize.least_squares`; the
intervals are Student-t on its covariance s² (JᵀJ)⁻¹ (s² the residual variance): cheap and
deterministic, unlike a bootstrap (a cluster-robust covariance, clustered by speed, covered no
better on 40 of the benchmark's units, CyberGear and AK70-10). They assume independent
residuals: the benchmark's coverage is 96% over all parameters, 91-100% by family, where
cogging and speed ripple make neighbouring samples' errors alike (docs/calibration.md).
Samples taken above the derating start (thermal derating) are not fitted. The continuous torque
is thermal, not measured: it is kept from the datasheet.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hil.calibration.limits import (
    CURRENT_LIMIT,
    NOT_BOUND,
    PEAK,
    PLATEAU_BAND,
    THERMAL,
    VOLTAGE_LINE,
    VOLTAGE_LINE_BOUND,
    FitError,
    motoring_limits,
    on_voltage_line,
    plateau_peak,
)
from hil.calibration.sample import Sample
from motor_models.envelope import DirectionParams, EnvelopeParams
from motor_models.spec import FrictionParams, ParameterInterval

CONFIDENCE = 0.95
MIN_LINE_POINTS = 6
DIRECTION_FIELDS = ("peak_torque_nm", "knee_speed_rad_s", "no_load_speed_rad_s")


@dataclass(frozen=True)
class Fit:
    envelope: EnvelopeParams
    friction: FrictionParams
    intervals: dict[str, ParameterInterval]
    """Keyed `positive.peak_torque_nm`, `friction.coulomb_nm`, ...: value and bounds."""
    confidence: float
    rms_error_nm: float
    """RMS residual over every fitted sample (saturated and tare)."""
    samples_used: int
    bound_by: tuple[str, ...]
    """Per loaded sample (the sweep's order): the limit that bound it, or `NOT_BOUND`."""


@dataclass(frozen=True)
class _Direction:
    sign: float
    speed: np.ndarray
    """|ω| of the fitted motoring samples; `reading` their transducer readings."""
    reading: np.ndarray
    braking_speed: np.ndarray
    braking_reading: np.ndarray


def _friction_nm(speed: np.ndarray, coulomb_nm: float, viscous: float) -> np.ndarray:
    result: np.ndarray = np.sign(speed) * (coulomb_nm + viscous * np.abs(speed))
    return result


def motoring_torque_nm(speed: np.ndarray, peak: float, knee: float, no_load: float) -> np.ndarray:
    """min(τ_peak, τ_peak (ω_0 − |ω|)/(ω_0 − ω_k))⁺ at |ω| = `speed`."""
    line = peak * (no_load - speed) / (no_load - knee)
    result: np.ndarray = np.clip(np.minimum(peak, line), 0.0, None)
    return result


def start_guess(
    tares: Sequence[Sample], directions: Sequence[_Direction], torque_range_nm: float
) -> tuple[np.ndarray, list[DirectionParams]]:
    """(z, τ_c, b) from the tares, then each direction's parameters from its limits."""
    speed = np.array([s.speed_rad_s for s in tares])
    if len(speed) < 3 or not (speed > 0).any() or not (speed < 0).any():
        raise FitError("the friction is not seen: too few zero-torque samples", "the friction")
    design = np.column_stack([np.ones_like(speed), -np.sign(speed), -speed])
    reading = np.array([s.shaft_nm - s.commanded_nm for s in tares])
    zero_friction = np.linalg.lstsq(design, reading, rcond=None)[0]
    zero, coulomb, viscous = (float(v) for v in zero_friction)
    return zero_friction, [
        _direction_guess(d, zero, coulomb, viscous, torque_range_nm) for d in directions
    ]


def _direction_guess(
    d: _Direction, zero: float, coulomb: float, viscous: float, torque_range_nm: float
) -> DirectionParams:
    name = "positive" if d.sign > 0 else "negative"
    torque = d.sign * (d.reading - zero) + coulomb + viscous * d.speed
    if not torque.size:
        raise FitError(f"{name} speeds: {PEAK} is not seen: no saturated motoring sample", PEAK)
    peak = plateau_peak(torque)
    if peak >= PLATEAU_BAND * torque_range_nm:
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
            f"{MIN_LINE_POINTS} (swept up to {d.speed.max():.2f} rad/s): sweep more speeds "
            "(--speeds) or higher ones (the ceiling, --max-speed, may be too low)",
            VOLTAGE_LINE,
        )
    slope, intercept = np.polyfit(d.speed[line], torque[line], 1)  # τ = intercept + slope |ω|
    knee, no_load = (peak - intercept) / slope, -intercept / slope
    if slope >= 0 or not 0 < knee < no_load:
        raise FitError(
            f"{name} speeds: {VOLTAGE_LINE} is not seen: the torque does not fall with speed",
            VOLTAGE_LINE,
        )
    braking = -d.sign * (d.braking_reading - zero) - coulomb - viscous * d.braking_speed
    return DirectionParams(
        peak_torque_nm=peak,
        knee_speed_rad_s=float(knee),
        no_load_speed_rad_s=float(no_load),
        braking_torque_nm=float(np.median(braking)) if braking.size else None,
    )


def _censored(samples: Sequence[Sample], sign: float, torque_range_nm: float) -> None:
    name = "positive" if sign > 0 else "negative"
    censored = [
        s
        for s in samples
        if not s.saturated
        and np.sign(s.speed_rad_s) == np.sign(s.commanded_nm) == sign
        and abs(s.commanded_nm) >= PLATEAU_BAND * torque_range_nm
    ]
    if censored:
        raise FitError(
            f"{name} speeds: {PEAK} is not seen: at {len(censored)} speeds the motor delivered "
            f"the whole command range ({torque_range_nm:g} N·m): its peak is above what can be "
            "commanded; calibrate with a larger driver torque range (--torque-range)",
            PEAK,
        )


class _Model:
    """The joint model over a parameter vector [z, τ_c, b, then per direction τ_peak, ω_k, ω_0
    and τ_brake where that direction has braking samples]."""

    def __init__(self, tares: Sequence[Sample], directions: Sequence[_Direction]) -> None:
        self.directions = directions
        self.tare_speed = np.array([s.speed_rad_s for s in tares])
        self.tare_sent_nm = np.array([s.commanded_nm for s in tares])
        parts = [np.array([s.shaft_nm for s in tares])]
        for d in directions:
            parts += [d.reading, d.braking_reading]
        self.reading = np.concatenate(parts)
        self.names = ["friction.zero_nm", "friction.coulomb_nm", "friction.viscous_nm_s_per_rad"]
        for d in directions:
            side = "positive" if d.sign > 0 else "negative"
            fields = [*DIRECTION_FIELDS, *(["braking_torque_nm"] if d.braking_speed.size else [])]
            self.names += [f"{side}.{field}" for field in fields]

    def predicted(self, x: np.ndarray) -> np.ndarray:
        zero, coulomb, viscous = x[:3]
        parts = [zero - _friction_nm(self.tare_speed, coulomb, viscous) + self.tare_sent_nm]
        at = 3
        for d in self.directions:
            peak, knee, no_load = x[at : at + 3]
            at += 3
            signed = d.sign * d.speed
            em = d.sign * motoring_torque_nm(d.speed, peak, knee, no_load)
            parts.append(zero - _friction_nm(signed, coulomb, viscous) + em)
            if d.braking_speed.size:
                signed = d.sign * d.braking_speed
                braking = -d.sign * x[at]
                at += 1
                parts.append(zero - _friction_nm(signed, coulomb, viscous) + braking)
        return np.concatenate(parts)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        result: np.ndarray = self.reading - self.predicted(x)
        return result


def _split(samples: Sequence[Sample], derating_start_c: float | None) -> list[_Direction]:
    fitted = [s for s in samples if s.saturated and not _too_hot(s, derating_start_c)]
    directions = []
    for sign in (1.0, -1.0):
        speed, reading = motoring_limits(fitted, sign, lambda s: s.shaft_nm)
        braking = [
            s for s in fitted if np.sign(s.speed_rad_s) == sign and np.sign(s.commanded_nm) == -sign
        ]
        directions.append(
            _Direction(
                sign,
                speed,
                sign * reading,
                np.array([abs(s.speed_rad_s) for s in braking]),
                np.array([s.shaft_nm for s in braking]),
            )
        )
    return directions


def _too_hot(sample: Sample, derating_start_c: float | None) -> bool:
    return derating_start_c is not None and sample.temperature_c >= derating_start_c


def fit_envelope(
    samples: Sequence[Sample],
    tares: Sequence[Sample],
    continuous_torque_nm: float,
    torque_range_nm: float,
    derating_start_c: float | None = None,
    confidence: float = CONFIDENCE,
) -> Fit:
    """`torque_range_nm`: the MIT command range (a plateau there is not the motor's peak);
    `derating_start_c`: samples at or above it are thermal-derated and not fitted."""
    for sign in (1.0, -1.0):
        _censored(samples, sign, torque_range_nm)
    directions = _split(samples, derating_start_c)
    friction0, guesses = start_guess(tares, directions, torque_range_nm)
    model = _Model(tares, directions)
    x0 = [*friction0]
    for d, guess in zip(directions, guesses, strict=True):
        x0 += [getattr(guess, field) for field in DIRECTION_FIELDS]
        if d.braking_speed.size:
            x0.append(guess.braking_limit_nm)
    # imported here: scipy.stats and .optimize take ~1 s to import, and every `hil` command
    # imports this module through the CLI
    from scipy import optimize, stats

    solution = optimize.least_squares(model.residuals, np.array(x0), x_scale="jac")
    x, residuals = solution.x, solution.fun
    dof = max(residuals.size - x.size, 1)
    variance = float(residuals @ residuals) / dof
    covariance = np.linalg.pinv(solution.jac.T @ solution.jac) * variance
    half = stats.t.ppf(0.5 + confidence / 2.0, dof) * np.sqrt(np.clip(np.diag(covariance), 0, None))
    intervals = {
        name: ParameterInterval(value=float(v), low=float(v - h), high=float(v + h))
        for name, v, h in zip(model.names, x, half, strict=True)
    }
    fitted = {name: float(v) for name, v in zip(model.names, x, strict=True)}
    envelope = _envelope(fitted, continuous_torque_nm)
    friction = FrictionParams(
        coulomb_nm=fitted["friction.coulomb_nm"],
        viscous_nm_s_per_rad=fitted["friction.viscous_nm_s_per_rad"],
        transducer_zero_nm=fitted["friction.zero_nm"],
    )
    rms = float(np.sqrt(np.mean(np.square(residuals))))
    bound = tuple(_bound_by(s, envelope, derating_start_c) for s in samples)
    return Fit(envelope, friction, intervals, confidence, rms, residuals.size, bound)


def _envelope(fitted: dict[str, float], continuous_torque_nm: float) -> EnvelopeParams:
    def side(name: str) -> DirectionParams:
        values = {f: fitted[f"{name}.{f}"] for f in DIRECTION_FIELDS}
        if not 0 < values["knee_speed_rad_s"] < values["no_load_speed_rad_s"]:
            raise FitError(f"{name} speeds: {VOLTAGE_LINE} is not seen: the fit", VOLTAGE_LINE)
        return DirectionParams(**values, braking_torque_nm=fitted.get(f"{name}.braking_torque_nm"))

    positive, negative = side("positive"), side("negative")
    continuous = min(continuous_torque_nm, positive.peak_torque_nm, negative.peak_torque_nm)
    return EnvelopeParams(positive=positive, negative=negative, continuous_torque_nm=continuous)


def _bound_by(sample: Sample, envelope: EnvelopeParams, derating_start_c: float | None) -> str:
    if not sample.saturated:
        return NOT_BOUND
    if _too_hot(sample, derating_start_c):
        return THERMAL
    d = envelope.positive if sample.speed_rad_s > 0 else envelope.negative_or_mirror
    if np.sign(sample.commanded_nm) != np.sign(sample.speed_rad_s):
        return CURRENT_LIMIT
    speed = abs(sample.speed_rad_s)
    line = d.peak_torque_nm * (d.no_load_speed_rad_s - speed)
    line /= d.no_load_speed_rad_s - d.knee_speed_rad_s
    return VOLTAGE_LINE_BOUND if line < d.peak_torque_nm else CURRENT_LIMIT
