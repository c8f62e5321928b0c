"""One sample of a calibration sweep: a torque commanded and held at one dyno speed."""

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Sample:
    speed_rad_s: float
    """Mean of the dyno's measured speed over the hold."""
    commanded_nm: float
    """The torque the command frames carry: the request as the protocol quantizes it (12-bit
    MIT: a zero request is sent as −range/4095, which a tare's winding really delivers)."""
    shaft_nm: float
    """Mean of the torque transducer's readings over the hold (what the fit uses)."""
    reply_nm: float
    """Mean of the driver's reported torque: its own estimate (k_t i, the nominal k_t), which
    decides only whether the command saturated."""
    saturated: bool
    """The driver delivered less than commanded: its limit bound the sample."""
    temperature_c: float
    """The hottest winding temperature the driver reported during the hold."""
    readings: int
