import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from motor_models.catalog import default_catalog
from motor_models.firmware import JointMeasurement, MitFirmware, OdriveFirmware, make_firmware
from motor_models.frames import CanFrame
from motor_models.protocols import odrive
from motor_models.protocols.mit import MitCommand, MitErrorCode, MitSpecial
from motor_models.protocols.odrive import AxisError, AxisState, Cmd

CATALOG = default_catalog()
REST = JointMeasurement(0.0, 0.0, 30.0)


def mit_driver(name: str = "AK80-9", node: int = 1) -> MitFirmware:
    driver = make_firmware(CATALOG[name], node)
    assert isinstance(driver, MitFirmware)
    driver.step(0.0, REST, [CanFrame(node, MitSpecial.ENTER_MOTOR_MODE.frame_data)])
    return driver


def torque_frame(driver: MitFirmware, torque_nm: float, **gains: float) -> CanFrame:
    return CanFrame(
        driver.node_id, driver.codec.encode_command(MitCommand(torque_nm=torque_nm, **gains))
    )


def odrive_driver(node: int = 2) -> OdriveFirmware:
    driver = make_firmware(CATALOG["ODrive-D6374"], node)
    assert isinstance(driver, OdriveFirmware)
    driver.step(
        0.0,
        REST,
        [
            odrive.encode(node, Cmd.SET_CONTROLLER_MODE, Control_Mode=1, Input_Mode=1),
            odrive.encode(node, Cmd.SET_AXIS_STATE, Axis_Requested_State=8),
        ],
    )
    assert driver.active
    return driver


# --- MIT ------------------------------------------------------------------------------------


def test_rest_mode_answers_but_drives_nothing() -> None:
    driver = make_firmware(CATALOG["AK80-9"], 1)
    assert isinstance(driver, MitFirmware)
    step = driver.step(0.0, REST, [torque_frame(driver, 10.0)])
    assert step.torque_nm == 0.0
    assert len(step.replies) == 1


def test_feed_forward_torque_is_applied_quantized() -> None:
    driver = mit_driver()
    step = driver.step(0.001, REST, [torque_frame(driver, 5.0)])
    assert step.torque_nm == pytest.approx(5.0, abs=driver.codec.torque.step)
    assert driver.counters.clipped == 0


def test_pd_law() -> None:
    driver = mit_driver()
    frame = CanFrame(
        1,
        driver.codec.encode_command(
            MitCommand(
                position_rad=1.0, velocity_rad_s=0.0, kp_nm_per_rad=10.0, kd_nm_s_per_rad=1.0
            )
        ),
    )
    step = driver.step(0.001, JointMeasurement(0.5, 2.0, 30.0), [frame])
    c = driver.command
    expected = (
        c.kp_nm_per_rad * (c.position_rad - 0.5)
        + c.kd_nm_s_per_rad * (c.velocity_rad_s - 2.0)
        + c.torque_nm
    )
    assert step.torque_nm == pytest.approx(expected, rel=1e-12)
    assert step.torque_nm == pytest.approx(3.0, abs=0.1)  # kp travels in 0.122 N·m/rad steps


def test_every_frame_gets_exactly_one_reply_on_the_master_id() -> None:
    driver = mit_driver(node=4)
    frames = [torque_frame(driver, 1.0), CanFrame(4, MitSpecial.SET_ZERO.frame_data)]
    step = driver.step(0.001, JointMeasurement(0.7, 0.0, 33.0), frames)
    assert len(step.replies) == 2
    reply = driver.codec.decode_reply(step.replies[0].data)
    assert step.replies[0].arbitration_id == 0
    assert reply.driver_id == 4
    assert reply.temperature_c == 33.0
    assert reply.error_code is MitErrorCode.NONE
    assert reply.position_rad == pytest.approx(0.0, abs=driver.codec.position.step)  # zeroed


def test_timeout_zeroes_the_torque_and_the_next_command_resumes() -> None:
    driver = mit_driver()
    driver.step(0.001, REST, [torque_frame(driver, 5.0)])
    assert driver.step(0.025, REST).torque_nm != 0.0  # 24 ms: still held
    assert driver.step(0.0265, REST).torque_nm == 0.0  # 25.5 ms
    assert driver.counters.timeouts == 1
    assert "no command for 25 ms" in driver.counters.last_error
    assert driver.step(0.030, REST).torque_nm == 0.0
    assert driver.counters.timeouts == 1  # one episode, one count
    assert driver.step(0.031, REST, [torque_frame(driver, 5.0)]).torque_nm > 4.9


def test_exit_motor_mode_zeroes_the_torque() -> None:
    driver = mit_driver()
    driver.step(0.001, REST, [torque_frame(driver, 5.0)])
    step = driver.step(0.002, REST, [CanFrame(1, MitSpecial.EXIT_MOTOR_MODE.frame_data)])
    assert step.torque_nm == 0.0 and not driver.motor_mode
    assert driver.step(0.003, REST, [torque_frame(driver, 5.0)]).torque_nm == 0.0


def test_envelope_binds_at_speed_and_clips_are_counted() -> None:
    driver = mit_driver()
    fast = JointMeasurement(0.0, 25.0, 30.0)
    step = driver.step(0.001, fast, [torque_frame(driver, 18.0)])
    expected = 18.0 * (27.93 - 25.0) / (27.93 - 23.58)
    assert step.torque_nm == pytest.approx(expected, rel=1e-9)
    assert driver.counters.clipped == 1
    driver.step(0.002, fast)
    assert driver.counters.clipped == 2


def test_protocol_range_clamps_the_pd_law() -> None:
    driver = mit_driver("RABBIT-HD50")
    frame = CanFrame(
        1, driver.codec.encode_command(MitCommand(position_rad=10.0, kp_nm_per_rad=500))
    )
    step = driver.step(0.001, REST, [frame])
    assert step.torque_nm == 90.0  # envelope peak below the ±100 N·m protocol range
    assert driver.counters.clipped == 1


@settings(max_examples=300)
@given(
    torque=st.floats(-1e3, 1e3),
    kp=st.floats(0, 500),
    kd=st.floats(0, 5),
    p_des=st.floats(-12.5, 12.5),
    theta=st.floats(-12.5, 12.5),
    omega=st.floats(-40, 40),
    temperature=st.floats(20, 130),
)
def test_applied_torque_never_leaves_the_envelope(
    torque: float,
    kp: float,
    kd: float,
    p_des: float,
    theta: float,
    omega: float,
    temperature: float,
) -> None:
    driver = mit_driver()
    measured = JointMeasurement(theta, omega, temperature)
    frame = CanFrame(1, driver.codec.encode_command(MitCommand(p_des, 0.0, kp, kd, torque)))
    step = driver.step(0.001, measured, [frame])
    lower, upper = driver.torque_bounds_nm(measured)
    assert lower - 1e-12 <= step.torque_nm <= upper + 1e-12
    assert math.isfinite(step.torque_nm)


@pytest.mark.parametrize(
    ("frame", "reason"),
    [
        (CanFrame(1, bytes(7)), "wrong length 7"),
        (CanFrame(1, bytes(8), is_extended_id=True), "extended"),
        (CanFrame(1, b"", is_remote_frame=True), "remote"),
        (CanFrame(1, bytes(8), is_fd=True), "CAN-FD"),
    ],
)
def test_malformed_frames_are_counted_named_and_keep_the_last_command(
    frame: CanFrame, reason: str
) -> None:
    driver = mit_driver()
    driver.step(0.001, REST, [torque_frame(driver, 5.0)])
    step = driver.step(0.002, REST, [frame])
    assert step.torque_nm == pytest.approx(5.0, abs=0.01)
    assert step.replies == ()
    assert driver.counters.malformed == 1
    assert reason in driver.counters.last_error


def test_frames_for_other_nodes_are_ignored() -> None:
    driver = mit_driver(node=1)
    step = driver.step(0.001, REST, [CanFrame(2, bytes(8)), CanFrame(0x7FF, b"")])
    assert step.replies == ()
    assert driver.counters.frames_ignored == 2
    assert driver.counters.malformed == 0


def test_over_temperature_fault_zeroes_torque_and_reports_code_1() -> None:
    driver = mit_driver()
    hot = JointMeasurement(0.0, 0.0, 121.0)
    step = driver.step(0.001, hot, [torque_frame(driver, 5.0)])
    assert step.torque_nm == 0.0 and step.fault == "over_temperature"
    assert (
        driver.codec.decode_reply(step.replies[0].data).error_code is MitErrorCode.OVER_TEMPERATURE
    )
    assert driver.counters.faults == 1
    still_warm = JointMeasurement(0.0, 0.0, 115.0)  # within the 10 K hysteresis
    assert driver.step(0.002, still_warm, [torque_frame(driver, 5.0)]).fault == "over_temperature"
    cooled = JointMeasurement(0.0, 0.0, 105.0)
    step = driver.step(0.003, cooled, [torque_frame(driver, 5.0)])
    assert step.fault is None
    assert step.torque_nm == pytest.approx(
        5.0 * 1.0, abs=0.01
    )  # derating at 105 °C: 0.5 -> 9 N·m cap


@given(
    ident=st.integers(0, 0x7FF),
    data=st.binary(max_size=8),
    extended=st.booleans(),
    remote=st.booleans(),
    fd=st.booleans(),
)
def test_drivers_never_raise_on_arbitrary_frames(
    ident: int, data: bytes, extended: bool, remote: bool, fd: bool
) -> None:
    for driver in (mit_driver(node=ident & 0x7F), odrive_driver(node=(ident >> 5) & 0x3F)):
        step = driver.step(0.001, REST, [CanFrame(ident, data, extended, remote, fd)])
        assert math.isfinite(step.torque_nm)


# --- ODrive -----------------------------------------------------------------------------------


def test_odrive_torque_command_is_motor_side_times_gear() -> None:
    driver = odrive_driver()
    step = driver.step(0.001, REST, [odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=2.0)])
    assert step.torque_nm == pytest.approx(2.0 * CATALOG["ODrive-D6374"].gear_ratio)


def test_odrive_nan_torque_is_malformed_and_keeps_the_last_safe_torque() -> None:
    driver = odrive_driver()
    driver.step(0.001, REST, [odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=1.0)])
    nan = CanFrame(2 << 5 | 0x00E, struct.pack("<f", float("nan")))
    step = driver.step(0.002, REST, [nan])
    assert step.torque_nm == pytest.approx(1.0)
    assert driver.counters.malformed == 1
    assert "not finite" in driver.counters.last_error


def test_odrive_watchdog_goes_idle_with_its_error_bit() -> None:
    driver = odrive_driver()
    driver.step(0.001, REST, [odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=1.0)])
    step = driver.step(0.030, REST)
    assert step.torque_nm == 0.0
    assert driver.axis_state is AxisState.IDLE
    assert driver.axis_error & AxisError.WATCHDOG_TIMER_EXPIRED
    refused = driver.step(
        0.031, REST, [odrive.encode(2, Cmd.SET_AXIS_STATE, Axis_Requested_State=8)]
    )
    assert not driver.active and driver.counters.rejected == 1 and refused.torque_nm == 0.0
    driver.step(
        0.032,
        REST,
        [
            odrive.encode(2, Cmd.CLEAR_ERRORS, Identify=0),
            odrive.encode(2, Cmd.SET_AXIS_STATE, Axis_Requested_State=8),
        ],
    )
    assert driver.active


def test_odrive_envelope_binds() -> None:
    driver = odrive_driver()
    fast = JointMeasurement(0.0, 360.0, 30.0)
    step = driver.step(0.001, fast, [odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=3.0)])
    assert step.torque_nm == pytest.approx(3.86 * (377.0 - 360.0) / (377.0 - 334.0))
    assert driver.counters.clipped == 1


def test_odrive_cyclic_and_requested_encoder_estimates() -> None:
    driver = odrive_driver()
    measured = JointMeasurement(math.pi, 2 * math.pi, 30.0)
    step = driver.step(0.011, measured, [odrive.encode(2, Cmd.GET_ENCODER_ESTIMATES)])
    encoder = [
        f for f in step.replies if odrive.split_id(f.arbitration_id)[1] == Cmd.GET_ENCODER_ESTIMATES
    ]
    assert len(encoder) == 2  # the cyclic one (10 ms) and the answer to the RTR
    signals = odrive.decode(encoder[0]).signals
    assert signals["Pos_Estimate"] == pytest.approx(0.5)
    assert signals["Vel_Estimate"] == pytest.approx(1.0)
    assert driver.step(0.012, measured).replies == ()


def test_odrive_unsupported_modes_are_rejected_by_name() -> None:
    driver = odrive_driver()
    driver.step(
        0.001, REST, [odrive.encode(2, Cmd.SET_CONTROLLER_MODE, Control_Mode=3, Input_Mode=5)]
    )
    assert driver.counters.rejected == 1
    assert "controller mode (3, 5) not emulated" in driver.counters.last_error


def test_odrive_over_temperature() -> None:
    driver = odrive_driver()
    step = driver.step(
        0.001,
        JointMeasurement(0, 0, 125.0),
        [odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=1.0)],
    )
    assert step.torque_nm == 0.0
    assert driver.axis_error & AxisError.MOTOR_OVER_TEMP
    assert driver.axis_state is AxisState.IDLE
