"""The emulated bench's imperfections, each a setting; docs/calibration.md cites the published
bench or datasheet each default comes from, and says which were chosen where none was found.
Fractions are of the unit's own figures, so that one default fits every motor:

- torque transducer: reading = clip(τ_shaft + offset + N(0, σ²), ±range), σ and offset given
  as fractions of the full scale (range); the range defaults to the driver's calibration
  torque range (a transducer sized to what the driver is set to deliver);
- dynamometer speed loop: ω = ω_ramp + a ω_set sin(2π f t) (ripple amplitude a, frequency f);
- actuator friction at the joint: f(ω) = sgn(ω) (τ_c + b |ω|), τ_c a fraction of the unit's
  peak torque, b such that b ω_0 is a fraction of the peak; cogging
  τ_cog = A sin(n N θ + φ) with N the gear ratio and n cycles per motor revolution;
- winding heating: the catalog's thermal model (`motor_models.thermal`), the driver derating by
  its own firmware; the winding starts at `start_temperature_c` (default: ambient).

Shaft torque seen by the transducer: τ_shaft = τ_em − f(ω) − τ_cog − J_reflected dω/dt.
"""

from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field

from motor_models.config_io import STRICT, load_model
from motor_models.errors import ConfigError


class BenchSettings(BaseModel):
    """What is imperfect about the emulated bench (YAML: `hil calibrate --bench-settings`)."""

    model_config = STRICT

    seed: int = Field(0, ge=0, description="seeds the transducer noise and the cogging phase")
    transducer_noise_fs: float = Field(
        0.005, ge=0, le=0.1, description="σ of one reading, fraction of the full scale"
    )
    transducer_offset_fs: float = Field(
        0.005, ge=-0.1, le=0.1, description="zero error (untared), fraction of the full scale"
    )
    transducer_range_nm: float | None = Field(
        None, gt=0, description="full scale; None: the driver's calibration torque range"
    )
    speed_ripple_fraction: float = Field(0.005, ge=0, le=0.2, description="of the setpoint")
    speed_ripple_hz: float = Field(10.0, gt=0, le=500)
    coulomb_friction_fraction: float = Field(0.015, ge=0, le=0.2, description="of the peak")
    viscous_friction_fraction: float = Field(
        0.015, ge=0, le=0.2, description="viscous torque at the no-load speed, of the peak"
    )
    cogging_fraction: float = Field(0.005, ge=0, le=0.1, description="amplitude, of the peak")
    cogging_cycles_per_motor_rev: int = Field(24, ge=1, le=1000)
    heating: bool = Field(True, description="the winding heats (and the driver derates)")
    start_temperature_c: float | None = Field(
        None, ge=-40, le=200, description="winding at the start; None: the ambient"
    )

    @classmethod
    def ideal(cls) -> "BenchSettings":
        """Exact readings, no friction, cogging or ripple (the winding still heats)."""
        return cls(
            transducer_noise_fs=0.0,
            transducer_offset_fs=0.0,
            speed_ripple_fraction=0.0,
            coulomb_friction_fraction=0.0,
            viscous_friction_fraction=0.0,
            cogging_fraction=0.0,
        )

    def full_scale_nm(self, driver_range_nm: float) -> float:
        return self.transducer_range_nm or driver_range_nm

    def check_reads(self, largest_unit_limit_nm: float, driver_range_nm: float) -> None:
        """Before the sweep: a transducer whose range is below what the driver may deliver
        (a unit's largest limit, or the driver's range where that is less) would clip the
        readings at the peak (a ConfigError naming the setting)."""
        full_scale = self.full_scale_nm(driver_range_nm)
        deliverable_nm = min(largest_unit_limit_nm, driver_range_nm)
        if full_scale < deliverable_nm:
            raise ConfigError(
                f"bench settings: transducer_range_nm {full_scale:g} N·m is below what the "
                f"driver may deliver ({deliverable_nm:.1f} N·m): its readings would clip at "
                "the peak; give a larger transducer_range_nm"
            )

    def as_record(self) -> dict[str, Any]:
        """The settings as written into a calibration file (every field, defaults included)."""
        return self.model_dump(mode="json")


def load_bench_settings(path: Path) -> BenchSettings:
    """A bench-settings YAML file; unknown keys and out-of-range values are ConfigErrors."""
    return load_model(BenchSettings, path)
