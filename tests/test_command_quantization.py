"""A command at the envelope reaches the driver inside it: the controller's client encodes each
torque within the bounds it was solved under, so the 12-bit MIT field's truncation (and
ODrive's float32) no longer pushes a bound command past the bound, and a driver's clip means
the joint's speed changed since its last reply or the command was over the envelope."""

from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.config.wiring import WiredJoint
from hil.robot.motor_client import MotorClient, make_client, reported_derating
from motor_models.catalog import default_catalog
from motor_models.envelope import TorqueEnvelope
from motor_models.firmware import DriverFirmware, JointMeasurement, make_firmware
from motor_models.joint_frame import joint_envelope_params, motor_velocity_rad_s
from motor_models.protocols.quantize import Quantizer

CATALOG = default_catalog()


@given(
    st.floats(1.0, 500.0),
    st.integers(8, 16),
    st.floats(-1.0, 1.0),
    st.floats(0.0, 1.0),
)
def test_a_code_within_the_bounds_when_one_exists(
    range_nm: float, bits: int, lower_fraction: float, width_fraction: float
) -> None:
    quantizer = Quantizer(-range_nm, range_nm, bits)
    lower = lower_fraction * range_nm
    upper = min(lower + width_fraction * 2 * range_nm, range_nm)
    for x in (lower, upper, 0.5 * (lower + upper)):
        code = quantizer.encode_within(x, lower, upper)
        assert abs(code - quantizer.encode(x)) <= 1
        if upper - lower >= quantizer.step:  # a code lies inside: it is the one sent
            assert lower <= quantizer.decode(code) <= upper, (x, code)
        if lower <= quantizer.decode(quantizer.encode(x)) <= upper:
            assert code == quantizer.encode(x)  # inside already: unchanged


def test_truncation_sends_minus_90_past_the_bound_and_the_client_does_not() -> None:
    quantizer = Quantizer(-100.0, 100.0, 12)
    assert quantizer.decode(quantizer.encode(-90.0)) < -90.0  # −90.037: a driver would clip it
    assert -90.0 <= quantizer.decode(quantizer.encode_within(-90.0, -90.0, 90.0)) <= -89.9


def _wired(motor: str, direction: int) -> WiredJoint:
    return WiredJoint("knee", CATALOG[motor], "can0", 1, direction, 0.2)


def _on_the_reply_grid(driver: DriverFirmware, client: MotorClient, speed_rad_s: float) -> Any:
    """A measurement whose speed the reply carries exactly (a speed between two of its codes
    would make the controller's bound differ from the driver's by the field's resolution)."""
    at = JointMeasurement(0.0, speed_rad_s, 30.0)
    for _ in range(3):
        for frame in driver.step(0.0, at, client.enable_frames()).replies:
            if client.accepts(frame):
                client.handle(frame)
        if driver.reported_velocity_rad_s == at.velocity_rad_s:
            return at
        assert driver.reported_velocity_rad_s is not None
        at = JointMeasurement(0.0, driver.reported_velocity_rad_s, 30.0)
    raise AssertionError(f"no fixed point of the reply's speed near {speed_rad_s}")


MOTORS = list(CATALOG)


@pytest.mark.parametrize("motor", MOTORS)
@pytest.mark.parametrize("direction", [1, -1])
@pytest.mark.parametrize("joint_speed_rad_s", [0.0, 3.0, -5.5])
def test_commands_at_the_bounds_are_applied_unclipped(
    motor: str, direction: int, joint_speed_rad_s: float
) -> None:
    """Every catalog motor's client and firmware, both wiring directions, in and past the knee:
    the controller's bounds at the speed of the driver's reply, commanded, are never clipped."""
    joint = _wired(motor, direction)
    client = make_client(joint)
    driver = make_firmware(joint.motor, joint.can_id)
    at = _on_the_reply_grid(driver, client, motor_velocity_rad_s(joint, joint_speed_rad_s))
    assert client.state is not None
    state = client.state
    envelope = TorqueEnvelope([joint_envelope_params(joint, joint.motor.envelope)])
    lower, upper = envelope.joint_bounds(state.velocity_rad_s)  # what the QP is bounded by
    for step_index, tau in enumerate((lower, upper, 0.5 * lower, 0.0), start=1):
        step = driver.step(0.001 * step_index, at, client.torque_frames(tau, (lower, upper)))
        applied_joint_nm = direction * step.torque_nm
        assert lower - 1e-9 <= applied_joint_nm <= upper + 1e-9
        assert abs(applied_joint_nm - tau) <= 0.01 * max(upper - lower, 1.0), (tau, step.torque_nm)
    assert driver.counters.clipped == 0
    without = driver.step(0.01, at, client.torque_frames(lower)).torque_nm  # the old encoding
    if driver.counters.clipped:  # it fell past the bound: clipped back, and counted as over it
        assert driver.counters.clipped == driver.counters.clipped_over_envelope == 1
        assert without == pytest.approx(direction * lower, abs=1e-9)


def test_clips_are_split_by_cause_and_add_up() -> None:
    joint = _wired("AK80-9", 1)
    client = make_client(joint)
    driver = make_firmware(joint.motor, joint.can_id)
    envelope = TorqueEnvelope([joint.motor.envelope])
    reported = _on_the_reply_grid(driver, client, 24.0)
    _, upper = envelope.joint_bounds(reported.velocity_rad_s)
    faster = JointMeasurement(0.0, 25.0, 30.0)  # the joint sped up after the reply
    driver.step(0.001, faster, client.torque_frames(upper, (-upper, upper)))
    assert (driver.counters.clipped_speed_changed, driver.counters.clipped_over_envelope) == (1, 0)
    driver.step(0.002, reported, client.torque_frames(upper, (-upper, upper)))  # at that speed
    assert driver.counters.clipped == 1
    driver.step(0.003, reported, client.torque_frames(upper + 2.0))  # over it: the command's fault
    counters = driver.counters
    assert (counters.clipped_speed_changed, counters.clipped_over_envelope) == (1, 1)
    assert counters.clipped == counters.clipped_speed_changed + counters.clipped_over_envelope


@pytest.mark.parametrize("winding_c", [95.4, 104.6, 119.0])
def test_bounds_derated_at_the_reported_temperature_are_not_clipped(winding_c: float) -> None:
    """A hot winding: the driver derates its envelope; the bounds the controller derives from
    the temperature its reply reports (a whole °C) are inside the driver's, so commands at them
    are applied unclipped, where the nominal bounds would be clipped."""
    joint = _wired("RABBIT-HD50", 1)
    client = make_client(joint)
    driver = make_firmware(joint.motor, joint.can_id)
    hot = JointMeasurement(0.0, 0.0, winding_c)
    for frame in driver.step(0.0, hot, client.enable_frames()).replies:
        if client.accepts(frame):
            client.handle(frame)
    assert client.state is not None and client.state.temperature_c == round(winding_c)
    derating = reported_derating(joint, client.state)
    assert joint.motor.thermal is not None
    assert derating == pytest.approx(joint.motor.thermal.derating(round(winding_c) + 0.5))
    envelope = TorqueEnvelope([joint_envelope_params(joint, joint.motor.envelope)])
    lower, upper = envelope.joint_bounds(0.0, derating)
    for k, tau in enumerate((lower, upper), start=1):
        step = driver.step(0.001 * k, hot, client.torque_frames(tau, (lower, upper)))
        assert lower - 1e-9 <= step.torque_nm <= upper + 1e-9
        assert step.torque_nm == pytest.approx(tau, abs=0.05)
    assert driver.counters.clipped == 0
    nominal_lower, nominal_upper = envelope.joint_bounds(0.0)
    driver.step(0.01, hot, client.torque_frames(nominal_upper, (nominal_lower, nominal_upper)))
    assert driver.counters.clipped == 1


def test_a_cool_or_silent_motor_is_not_derated() -> None:
    odrive = _wired("ODrive-D6374", 1)
    assert reported_derating(odrive, None) == 1.0
    mit = _wired("RABBIT-HD50", 1)
    assert reported_derating(mit, None) == 1.0
    client = make_client(mit)
    driver = make_firmware(mit.motor, mit.can_id)
    for frame in driver.step(0.0, JointMeasurement(0.0, 0.0, 40.0), client.enable_frames()).replies:
        client.handle(frame)
    assert reported_derating(mit, client.state) == 1.0
