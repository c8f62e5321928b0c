"""First-order winding thermal model with I²R heating, and the derating it imposes.

    i = tau / k_t                         (k_t at the joint: N·m per phase ampere, gear included)
    P = i² R                              (copper loss, W)
    T_ss = T_ambient + P R_th             (steady state, K/W thermal resistance)
    dT/dt = (T_ss - T) / tau_th           (thermal time constant)

Integrated exactly for a torque held over dt (zero-order hold):
    T(t + dt) = T_ss + (T(t) - T_ss) exp(-dt / tau_th)

Derating: the current limit falls linearly from full at `derating_start_c` to zero at
`max_temperature_c`, where the drivers raise an over-temperature fault.
"""

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, Field, model_validator

from motor_models.config_io import STRICT

FloatArray = NDArray[np.float64]


class ThermalParams(BaseModel):
    """Thermal parameters of one motor, referred to the joint."""

    model_config = STRICT

    winding_resistance_ohm: float = Field(gt=0)
    torque_constant_nm_per_a: float = Field(gt=0, description="joint-side torque per ampere")
    thermal_resistance_k_per_w: float = Field(gt=0, description="winding to ambient")
    thermal_time_constant_s: float = Field(gt=0)
    ambient_temperature_c: float = 25.0
    derating_start_c: float = 90.0
    max_temperature_c: float = 120.0

    @model_validator(mode="after")
    def _ordered_temperatures(self) -> "ThermalParams":
        if not self.ambient_temperature_c < self.derating_start_c < self.max_temperature_c:
            raise ValueError(
                "temperatures must satisfy ambient_temperature_c < derating_start_c < "
                f"max_temperature_c (got {self.ambient_temperature_c}, {self.derating_start_c}, "
                f"{self.max_temperature_c})"
            )
        return self

    def derating(self, temperature_c: float) -> float:
        """Fraction of the current limit available at this winding temperature, in [0, 1]: 1 up
        to `derating_start_c`, falling linearly to 0 at `max_temperature_c`."""
        stop = self.max_temperature_c
        return min(max((stop - temperature_c) / (stop - self.derating_start_c), 0.0), 1.0)

    def steady_state_torque_nm(self, temperature_c: float) -> float:
        """The torque that holds the winding at `temperature_c` forever: sqrt(ΔT/(R R_th))·k_t."""
        rise_k = temperature_c - self.ambient_temperature_c
        power_w = rise_k / self.thermal_resistance_k_per_w
        return float(np.sqrt(power_w / self.winding_resistance_ohm) * self.torque_constant_nm_per_a)


def derating(params: Sequence[ThermalParams], temperature_c: ArrayLike) -> FloatArray:
    """Fraction of the current limit available at each joint's winding temperature, in [0, 1]."""
    temperatures = np.asarray(temperature_c, dtype=np.float64).reshape(-1).tolist()
    return np.array([p.derating(t) for p, t in zip(params, temperatures, strict=True)])


class ThermalModel:
    """Winding temperatures of n motors, advanced with the torques they deliver."""

    def __init__(self, params: Sequence[ThermalParams]) -> None:
        self.params = tuple(params)
        self._r_ohm = np.array([p.winding_resistance_ohm for p in params])
        self._kt = np.array([p.torque_constant_nm_per_a for p in params])
        self._r_th = np.array([p.thermal_resistance_k_per_w for p in params])
        self._tau_th_s = np.array([p.thermal_time_constant_s for p in params])
        self._ambient_c = np.array([p.ambient_temperature_c for p in params])
        self.temperature_c = self._ambient_c.copy()
        self.hottest_c = self._ambient_c.copy()
        """Each winding's hottest temperature so far (°C)."""

    def step(self, tau_nm: ArrayLike, dt_s: float) -> FloatArray:
        """Advance by dt with the torques held constant; returns the new temperatures (°C)."""
        current_a = np.asarray(tau_nm, dtype=np.float64) / self._kt
        steady_c = self._ambient_c + current_a**2 * self._r_ohm * self._r_th
        decay = np.exp(-dt_s / self._tau_th_s)
        temperature_c: FloatArray = steady_c + (self.temperature_c - steady_c) * decay
        self.temperature_c = temperature_c
        np.maximum(self.hottest_c, temperature_c, out=self.hottest_c)
        return temperature_c

    def derating(self) -> FloatArray:
        return derating(self.params, self.temperature_c)
