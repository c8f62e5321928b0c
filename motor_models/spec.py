"""The schema of one motor: envelope, thermal model, gearbox and wire protocol.

Catalog entries and calibration files are both `MotorSpec` documents; a calibration only adds
`calibration` metadata and replaces the envelope with the measured one.
"""

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, Field

from motor_models.config_io import STRICT, load_model
from motor_models.envelope import EnvelopeParams
from motor_models.thermal import ThermalParams


class _Strict(BaseModel):
    model_config = STRICT


class MitProtocol(_Strict):
    """MIT mode (Katz firmware; CubeMars/T-Motor AK series). Ranges are symmetric except kp/kd.

    Encodings: position 16 bit over ±position_max_rad, velocity 12 bit over ±velocity_max_rad_s,
    kp 12 bit over [0, kp_max], kd 12 bit over [0, kd_max], torque 12 bit over ±torque_max_nm.
    """

    kind: Literal["mit"] = "mit"
    position_max_rad: float = Field(12.5, gt=0)
    velocity_max_rad_s: float = Field(gt=0)
    torque_max_nm: float = Field(gt=0)
    kp_max_nm_per_rad: float = Field(500.0, gt=0)
    kd_max_nm_s_per_rad: float = Field(5.0, gt=0)
    reply_format: Literal["katz6", "cubemars8"] = "cubemars8"
    command_timeout_ms: float = Field(25.0, gt=0)


class OdriveProtocol(_Strict):
    """ODrive CANSimple: little-endian float32 payloads in motor turns (gear ratio applies)."""

    kind: Literal["odrive"] = "odrive"
    command_timeout_ms: float = Field(25.0, gt=0, description="watchdog; 0 in ODrive disables")
    heartbeat_period_ms: float = Field(100.0, gt=0)
    encoder_period_ms: float = Field(10.0, gt=0)


class ParameterInterval(_Strict):
    """A fitted parameter and its confidence interval [low, high]."""

    value: float
    low: float
    high: float


class FrictionParams(_Strict):
    """Friction identified at the joint, f(ω) = sgn(ω) (coulomb + viscous |ω|), and the
    bench's transducer zero it was separated from."""

    coulomb_nm: float
    viscous_nm_s_per_rad: float
    transducer_zero_nm: float = 0.0

    def torque_nm(self, speed_rad_s: float) -> float:
        """f(ω) = sgn(ω) (coulomb + viscous |ω|), opposing the motion (0 at rest)."""
        if speed_rad_s == 0.0:
            return 0.0
        magnitude = self.coulomb_nm + self.viscous_nm_s_per_rad * abs(speed_rad_s)
        return magnitude if speed_rad_s > 0 else -magnitude


class Calibration(_Strict):
    """Where a calibrated envelope came from, and how sure it is."""

    unit_serial: str
    date: str
    method: str
    fit_rms_error_nm: float = Field(ge=0)
    confidence: float | None = Field(None, gt=0, lt=1, description="of the intervals")
    intervals: dict[str, ParameterInterval] = Field(
        default_factory=dict, description="per fitted parameter, e.g. positive.peak_torque_nm"
    )
    friction: FrictionParams | None = None
    bench: dict[str, float | int | bool | None] | None = Field(
        None, description="the emulated bench's settings (absent: real hardware)"
    )


class MotorSpec(_Strict):
    """One actuator (motor + gearbox + driver) as the rest of the project sees it."""

    name: str = Field(min_length=1)
    description: str = ""
    sources: list[str] = Field(min_length=1, description="datasheets or papers behind the numbers")
    gear_ratio: float = Field(gt=0)
    rotor_inertia_kg_m2: float = Field(0.0, ge=0, description="motor side; reflected = gr² × this")
    envelope: EnvelopeParams
    thermal: ThermalParams | None = None
    protocol: Annotated[MitProtocol | OdriveProtocol, Field(discriminator="kind")]
    calibration: Calibration | None = None

    @property
    def reflected_inertia_kg_m2(self) -> float:
        return self.gear_ratio**2 * self.rotor_inertia_kg_m2

    def with_peak_torque(self, peak_nm: float) -> "MotorSpec":
        """A variant of this actuator with `peak_nm` as its peak torque in both directions:
        what-if studies of how much torque a gait needs. The knee and no-load speeds and an
        explicit braking limit are kept; the continuous torque and the thermal model's torque
        constant scale with the peak (s = peak_nm / the positive peak), as for a longer stack
        of the same motor: a torque takes 1/s of the current, so its copper loss falls as 1/s²
        and the torque held forever at the derating start, the continuous one, rises as s. An
        MIT torque range below the new peak is widened to carry it. Validated like a file."""
        data = self.model_dump()
        data["name"] = f"{self.name}@{peak_nm:g}Nm"
        scale = peak_nm / self.envelope.positive.peak_torque_nm
        data["envelope"]["continuous_torque_nm"] *= scale
        if data["thermal"] is not None:
            data["thermal"]["torque_constant_nm_per_a"] *= scale
        for side in ("positive", "negative"):
            if data["envelope"][side] is not None:
                data["envelope"][side]["peak_torque_nm"] = peak_nm
        if data["protocol"]["kind"] == "mit":
            range_nm = data["protocol"]["torque_max_nm"]
            data["protocol"]["torque_max_nm"] = max(range_nm, peak_nm)
        return MotorSpec.model_validate(data)


def load_motor_spec(path: Path) -> MotorSpec:
    """Load a calibration or single-motor file."""
    return load_model(MotorSpec, path)
