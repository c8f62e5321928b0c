import numpy as np
import pytest
from pydantic import ValidationError

from motor_models.envelope import DirectionParams, EnvelopeParams, TorqueEnvelope

SYMMETRIC = EnvelopeParams(
    positive=DirectionParams(peak_torque_nm=90, knee_speed_rad_s=4, no_load_speed_rad_s=10),
    continuous_torque_nm=40,
)
ASYMMETRIC = EnvelopeParams(
    positive=DirectionParams(peak_torque_nm=20, knee_speed_rad_s=10, no_load_speed_rad_s=30),
    negative=DirectionParams(
        peak_torque_nm=16, knee_speed_rad_s=8, no_load_speed_rad_s=24, braking_torque_nm=12
    ),
    continuous_torque_nm=8,
)


def test_flat_then_voltage_line_then_zero_in_motoring_quadrants() -> None:
    env = TorqueEnvelope([SYMMETRIC] * 5)
    omega = np.array([0.0, 4.0, 7.0, 10.0, 12.0])
    _lower, upper = env.bounds(omega)
    np.testing.assert_allclose(upper, [90.0, 90.0, 45.0, 0.0, 0.0])
    lower_neg, _ = env.bounds(-omega)
    np.testing.assert_allclose(lower_neg, [-90.0, -90.0, -45.0, 0.0, 0.0])


def test_braking_quadrants_are_flat_at_the_current_limit() -> None:
    env = TorqueEnvelope([SYMMETRIC] * 3)
    lower, _ = env.bounds([3.0, 9.0, 50.0])
    np.testing.assert_allclose(lower, [-90.0, -90.0, -90.0])
    _, upper = env.bounds([-3.0, -9.0, -50.0])
    np.testing.assert_allclose(upper, [90.0, 90.0, 90.0])


def test_asymmetric_directions_use_their_own_parameters() -> None:
    env = TorqueEnvelope([ASYMMETRIC] * 4)
    lower, upper = env.bounds([20.0, -16.0, 5.0, -5.0])
    # quadrant I at 20 rad/s: 20 * (30 - 20) / 20 = 10; quadrant III at -16: -16 * 8 / 16 = -8
    np.testing.assert_allclose(upper, [10.0, 12.0, 20.0, 12.0])
    np.testing.assert_allclose(lower, [-20.0, -8.0, -20.0, -16.0])


def test_zero_speed_gives_motoring_limit_both_ways() -> None:
    lower, upper = TorqueEnvelope([ASYMMETRIC]).bounds([0.0])
    assert (lower[0], upper[0]) == (-16.0, 20.0)


def test_derating_scales_the_current_limit_not_the_voltage_line() -> None:
    env = TorqueEnvelope([SYMMETRIC] * 2)
    lower, upper = env.bounds([0.0, 9.0], derating=[0.5, 0.5])
    np.testing.assert_allclose(upper, [45.0, 15.0])  # at 9 rad/s the line (15) binds, not 45
    np.testing.assert_allclose(lower, [-45.0, -45.0])


def test_continuous_curve_is_capped_at_rated_torque() -> None:
    lower, upper = TorqueEnvelope([SYMMETRIC] * 2).continuous_bounds([2.0, 8.0])
    np.testing.assert_allclose(upper, [40.0, 30.0])
    np.testing.assert_allclose(lower, [-40.0, -40.0])


def test_clamp_is_vectorized_per_joint() -> None:
    env = TorqueEnvelope([SYMMETRIC, ASYMMETRIC])
    np.testing.assert_allclose(env.clamp([200.0, -200.0], [7.0, -16.0]), [45.0, -8.0])


def test_knee_must_be_below_no_load_speed() -> None:
    with pytest.raises(ValidationError, match=r"knee_speed_rad_s \(12.0\) must be below"):
        DirectionParams(peak_torque_nm=1, knee_speed_rad_s=12, no_load_speed_rad_s=10)


def test_continuous_above_peak_is_rejected() -> None:
    with pytest.raises(ValidationError, match=r"exceeds positive\.peak_torque_nm"):
        EnvelopeParams(positive=SYMMETRIC.positive, continuous_torque_nm=100)


def test_unknown_field_is_rejected() -> None:
    with pytest.raises(ValidationError, match="peak_torque"):
        DirectionParams.model_validate(
            {"peak_torque": 1, "knee_speed_rad_s": 1, "no_load_speed_rad_s": 2}
        )


def test_the_drivers_one_joint_path_gives_the_same_bounds_as_the_vector_path() -> None:
    omega = np.concatenate([np.linspace(-40.0, 40.0, 161), [0.0, -0.0, np.nan]])
    derating = [1.0, 0.7, 0.0]
    for params in (SYMMETRIC, ASYMMETRIC):
        one = TorqueEnvelope([params])
        many = TorqueEnvelope([params] * len(omega))
        for scale in derating:
            lower, upper = many.bounds(omega, [scale] * len(omega))
            pairs = np.array([one.joint_bounds(float(w), scale) for w in omega])
            np.testing.assert_array_equal(pairs[:, 0], lower)
            np.testing.assert_array_equal(pairs[:, 1], upper)
    one = TorqueEnvelope([ASYMMETRIC])
    assert one.joint_bounds(20.0) == (-20.0, 10.0)  # quadrant I: 20 (30 − 20) / 20; braking
    assert one.joint_bounds(-16.0) == (-8.0, 12.0)  # quadrant III: 16 (24 − 16) / 16; braking
    assert one.joint_bounds(-16.0, 0.5) == (-8.0, 6.0)  # derating scales the current limits
    with pytest.raises(ValueError, match="one-joint envelope, this has 2"):
        TorqueEnvelope([SYMMETRIC] * 2).joint_bounds(1.0)
    with pytest.raises(ValueError, match="omega_rad_s has 3 values for 2 joints"):
        TorqueEnvelope([SYMMETRIC] * 2).bounds([1.0, 2.0, 3.0])
