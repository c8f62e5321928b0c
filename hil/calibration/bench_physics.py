"""The emulated bench's imperfect parts (settings and equations: `bench_settings`): the
actuator's friction and cogging, the dynamometer's speed ripple, the torque transducer."""

import math

import numpy as np

from hil.calibration.bench_settings import BenchSettings
from motor_models.spec import FrictionParams, MotorSpec


class ActuatorLosses:
    """Torque the actuator loses between its winding and its output shaft, N·m at the joint:
    f(ω) + τ_cog(θ) = sgn(ω) (τ_c + b |ω|) + A sin(n N θ + φ)."""

    def __init__(self, unit: MotorSpec, settings: BenchSettings, rng: np.random.Generator) -> None:
        direction = unit.envelope.positive
        peak_nm = direction.peak_torque_nm
        self.friction = FrictionParams(
            coulomb_nm=settings.coulomb_friction_fraction * peak_nm,
            viscous_nm_s_per_rad=settings.viscous_friction_fraction
            * peak_nm
            / direction.no_load_speed_rad_s,
        )
        self.cogging_nm = settings.cogging_fraction * peak_nm
        self._cogging_per_rad = settings.cogging_cycles_per_motor_rev * unit.gear_ratio
        self._cogging_phase_rad = float(rng.uniform(0.0, 2.0 * math.pi))

    def cogging_torque_nm(self, position_rad: float) -> float:
        return self.cogging_nm * math.sin(
            self._cogging_per_rad * position_rad + self._cogging_phase_rad
        )


class SpeedRipple:
    """The dyno's speed-loop ripple: a ω_set sin(2π f t), rad/s."""

    def __init__(self, settings: BenchSettings) -> None:
        self.fraction = settings.speed_ripple_fraction
        self._rad_per_s = 2.0 * math.pi * settings.speed_ripple_hz

    def speed_rad_s(self, setpoint_rad_s: float, time_s: float) -> float:
        return self.fraction * setpoint_rad_s * math.sin(self._rad_per_s * time_s)


class Transducer:
    """reading = clip(τ_shaft + offset + N(0, σ²), ±range), N·m."""

    def __init__(
        self, settings: BenchSettings, full_scale_nm: float, rng: np.random.Generator
    ) -> None:
        self.full_scale_nm = full_scale_nm
        self.offset_nm = settings.transducer_offset_fs * full_scale_nm
        self.noise_nm = settings.transducer_noise_fs * full_scale_nm
        self._rng = rng

    def read_nm(self, shaft_torque_nm: float) -> float:
        noise = float(self._rng.normal(0.0, self.noise_nm)) if self.noise_nm else 0.0
        value = shaft_torque_nm + self.offset_nm + noise
        return min(max(value, -self.full_scale_nm), self.full_scale_nm)
