"""A controller's test as its user writes it: only pytest, python-can and the `hil_rig` fixture
(nothing else of this project). It holds the walker's legs on the gantry with MIT-mode kp/kd,
then checks the robot's ground truth and the rig's summary. docs/testing-your-controller.md
shows this file."""

import can
import pytest

ENTER_MOTOR_MODE = bytes.fromhex("FFFFFFFFFFFFFFFC")
EXIT_MOTOR_MODE = bytes.fromhex("FFFFFFFFFFFFFFFD")
HOLD_CYCLES = 1500
KP_NM_PER_RAD, KD_NM_S_PER_RAD = 400.0, 4.0


def to_uint(x: float, x_min: float, x_max: float, bits: int) -> int:
    x = min(max(x, x_min), x_max)
    return int((x - x_min) * ((1 << bits) - 1) / (x_max - x_min))


def mit_command(p_rad: float, kp: float, kd: float, ranges: dict[str, float]) -> bytes:
    """p = p_rad, v = 0, t_ff = 0 (docs/protocols.md, MIT mode)."""
    p_max, v_max, t_max = (
        ranges[k] for k in ("position_max_rad", "velocity_max_rad_s", "torque_max_nm")
    )
    p = to_uint(p_rad, -p_max, p_max, 16)
    v = to_uint(0.0, -v_max, v_max, 12)
    kp_u = to_uint(kp, 0.0, ranges["kp_max_nm_per_rad"], 12)
    kd_u = to_uint(kd, 0.0, ranges["kd_max_nm_s_per_rad"], 12)
    t = to_uint(0.0, -t_max, t_max, 12)
    return bytes(
        [
            p >> 8,
            p & 0xFF,
            v >> 4,
            (v & 0xF) << 4 | kp_u >> 8,
            kp_u & 0xFF,
            kd_u >> 4,
            (kd_u & 0xF) << 4 | t >> 8,
            t & 0xFF,
        ]
    )


def reply_position_rad(data: bytes, ranges: dict[str, float]) -> float:
    p_max = ranges["position_max_rad"]
    return (data[1] << 8 | data[2]) * 2 * p_max / 0xFFFF - p_max


def exchange(buses, motors, frames: dict[str, bytes]) -> dict[str, float]:
    """Send one frame per motor, wait for every reply; the position each reply carries. MIT
    drivers answer on `reply_id` with their own id in byte 0."""
    by_reply = {(m["bus"], m["reply_id"], m["can_id"]): name for name, m in motors.items()}
    for name, data in frames.items():
        m = motors[name]
        message = can.Message(arbitration_id=m["can_id"], data=data, is_extended_id=False)
        buses[m["bus"]].send(message)
    positions: dict[str, float] = {}
    for bus_name, bus in buses.items():
        expected = {n for n, m in motors.items() if m["bus"] == bus_name}
        while not expected <= positions.keys():
            reply = bus.recv(timeout=5.0)
            assert reply is not None, f"no reply on {bus_name}"
            name = by_reply.get((bus_name, reply.arbitration_id, reply.data[0]))
            if name is not None:  # not a sensor frame
                positions[name] = reply_position_rad(bytes(reply.data), motors[name]["ranges"])
    return positions


@pytest.mark.hil_rig(duration_s=5.0, hold_s=5.0)
def test_my_pd_holds_the_legs_on_the_gantry(hil_rig) -> None:
    motors = hil_rig.description["motors"]
    buses = {name: hil_rig.open_bus(name) for name in hil_rig.buses}
    targets = exchange(buses, motors, {name: ENTER_MOTOR_MODE for name in motors})
    for _ in range(HOLD_CYCLES):  # lock-step: the robot steps one tick per set of commands
        commands = {
            n: mit_command(targets[n], KP_NM_PER_RAD, KD_NM_S_PER_RAD, m["ranges"])
            for n, m in motors.items()
        }
        exchange(buses, motors, commands)
    truth = hil_rig.truth()  # the robot's state now, ground truth
    exchange(buses, motors, {name: EXIT_MOTOR_MODE for name in motors})
    hil_rig.stop()  # the run ends: its summary is filled

    assert truth.time_s == pytest.approx(HOLD_CYCLES * 0.001, abs=0.0015)
    assert truth.fell is None
    for i, (name, m) in enumerate(motors.items()):  # truth is at the joint: to the motor's frame
        motor_rad = m["direction"] * truth.joint_position_rad[i] + m["zero_offset_rad"]
        # within 40 mrad: the legs carry part of the weight, which the PD holds with an error
        assert abs(motor_rad - targets[name]) < 0.04, name
    summary = hil_rig.summary
    for driver in summary["drivers"].values():
        assert driver["counters"]["commands"] == HOLD_CYCLES
        assert driver["counters"]["replies"] == HOLD_CYCLES + 2  # + enter and exit
        assert driver["counters"]["malformed"] == 0 and driver["counters"]["timeouts"] == 0
        assert not driver["in_motor_mode"]
    assert not summary["fell"]
