"""What bounds a calibration sample, and the criteria the sweep and the fit share to see the
plateau and the voltage line in one direction's motoring limits."""

from collections.abc import Callable, Sequence

import numpy as np

from hil.calibration.sample import Sample
from hil.errors import HilError

PEAK = "the peak torque"
VOLTAGE_LINE = "the voltage line (knee and no-load speed)"

CURRENT_LIMIT = "torque (current limit)"
VOLTAGE_LINE_BOUND = "voltage line"
THERMAL = "thermal derating"
NOT_BOUND = "none (reached)"
BOUNDS = (CURRENT_LIMIT, VOLTAGE_LINE_BOUND, THERMAL, NOT_BOUND)
"""The limit that bound a sample: the labels of the report, in its order."""

PLATEAU_BAND = 0.985
LINE_RANGE = (0.03, 0.97)


class FitError(HilError):
    """The samples do not determine the envelope (too few saturated points); `limit` names the
    part of the envelope that the sweep could not see."""

    def __init__(self, message: str, limit: str) -> None:
        super().__init__(message)
        self.limit = limit


def plateau_peak(torque: np.ndarray) -> float:
    """The peak from motoring limits: the median of those within 1.5% of the largest (the
    largest itself where all are about zero, as above the no-load speed)."""
    largest = torque.max()
    return float(np.median(torque[torque >= largest - (1 - PLATEAU_BAND) * abs(largest)]))


def on_voltage_line(torque: np.ndarray, peak: float) -> np.ndarray:
    """Which motoring limits the line is fitted to: clearly below the plateau, above zero."""
    return (torque > LINE_RANGE[0] * peak) & (torque < LINE_RANGE[1] * peak)


def motoring_limits(
    samples: Sequence[Sample], sign: float, torque_of: Callable[[Sample], float]
) -> tuple[np.ndarray, np.ndarray]:
    """(|ω|, sgn · torque_of(sample)) of the saturated motoring samples of one direction."""
    points = [
        (abs(s.speed_rad_s), sign * torque_of(s))
        for s in samples
        if s.saturated and np.sign(s.speed_rad_s) == sign and np.sign(s.commanded_nm) == sign
    ]
    speed, torque = np.array(points, dtype=np.float64).reshape(-1, 2).T
    return speed, torque
