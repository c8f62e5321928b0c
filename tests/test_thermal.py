import math

import numpy as np
import pytest
from pydantic import ValidationError

from motor_models.thermal import ThermalModel, ThermalParams, derating

PARAMS = ThermalParams(
    winding_resistance_ohm=0.3,
    torque_constant_nm_per_a=4.0,
    thermal_resistance_k_per_w=2.0,
    thermal_time_constant_s=100.0,
)


def test_exact_first_order_step() -> None:
    model = ThermalModel([PARAMS])
    # 40 N·m -> 10 A -> 30 W -> steady rise 60 K
    temperature = model.step([40.0], dt_s=100.0)
    expected = 85.0 + (25.0 - 85.0) * math.exp(-1.0)
    assert temperature[0] == pytest.approx(expected, rel=1e-12)


def test_converges_to_steady_state() -> None:
    model = ThermalModel([PARAMS, PARAMS])
    for _ in range(2000):
        model.step([40.0, 0.0], dt_s=1.0)
    np.testing.assert_allclose(model.temperature_c, [85.0, 25.0], atol=1e-6)


def test_the_hottest_temperature_is_kept_as_the_winding_cools() -> None:
    model = ThermalModel([PARAMS, PARAMS])
    for _ in range(200):
        model.step([40.0, 0.0], dt_s=1.0)
    peak = model.temperature_c.copy()
    for _ in range(200):
        model.step([0.0, 0.0], dt_s=1.0)
    assert model.temperature_c[0] < peak[0] - 30.0
    np.testing.assert_array_equal(model.hottest_c, peak)
    assert model.hottest_c[1] == 25.0


def test_derating_is_linear_between_start_and_max() -> None:
    np.testing.assert_allclose(
        derating([PARAMS] * 4, [25.0, 90.0, 105.0, 130.0]), [1.0, 1.0, 0.5, 0.0]
    )


def test_steady_state_torque_inverts_the_model() -> None:
    torque = PARAMS.steady_state_torque_nm(85.0)
    assert torque == pytest.approx(40.0, rel=1e-12)


def test_temperature_order_is_validated() -> None:
    with pytest.raises(ValidationError, match="derating_start_c < max_temperature_c"):
        ThermalParams(
            winding_resistance_ohm=1,
            torque_constant_nm_per_a=1,
            thermal_resistance_k_per_w=1,
            thermal_time_constant_s=1,
            derating_start_c=130,
        )
