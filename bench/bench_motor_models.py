"""µs per encode, per decode and per emulated-driver step for each protocol (median, p99).

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_motor_models)
"""

from bench.timing import print_table, time_call_us
from motor_models.catalog import default_catalog
from motor_models.firmware import JointMeasurement, make_firmware
from motor_models.frames import CanFrame
from motor_models.protocols import odrive
from motor_models.protocols.mit import MitCodec, MitCommand, MitSpecial
from motor_models.protocols.odrive import Cmd
from motor_models.spec import MitProtocol


def main() -> None:
    catalog = default_catalog()
    protocol = catalog["AK80-9"].protocol
    assert isinstance(protocol, MitProtocol)
    codec = MitCodec(protocol)
    command = MitCommand(0.3, -1.2, 20.0, 0.5, 4.2)
    command_bytes = codec.encode_command(command)
    measured = JointMeasurement(0.3, -1.2, 40.0)

    mit = make_firmware(catalog["AK80-9"], 1)
    mit.step(0.0, measured, [CanFrame(1, MitSpecial.ENTER_MOTOR_MODE.frame_data)])
    mit_frame = CanFrame(1, command_bytes)
    clock = iter(range(10**9))

    od = make_firmware(catalog["ODrive-D6374"], 2)
    od.step(
        0.0,
        measured,
        [
            odrive.encode(2, Cmd.SET_CONTROLLER_MODE, Control_Mode=1, Input_Mode=1),
            odrive.encode(2, Cmd.SET_AXIS_STATE, Axis_Requested_State=8),
        ],
    )
    od_frame = odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=1.0)

    rows = [
        ("MIT encode command", time_call_us(lambda: codec.encode_command(command))),
        ("MIT decode command", time_call_us(lambda: codec.decode_command(command_bytes))),
        (
            "MIT driver step (1 cmd + reply)",
            time_call_us(lambda: mit.step(next(clock) * 1e-3, measured, [mit_frame])),
        ),
        (
            "ODrive encode Set_Input_Torque",
            time_call_us(lambda: odrive.encode(2, Cmd.SET_INPUT_TORQUE, Input_Torque=1.0)),
        ),
        ("ODrive decode Set_Input_Torque", time_call_us(lambda: odrive.decode(od_frame))),
        (
            "ODrive driver step (1 cmd)",
            time_call_us(lambda: od.step(next(clock) * 1e-3, measured, [od_frame])),
        ),
    ]
    print_table("motor_models: codecs and emulated drivers", rows)


if __name__ == "__main__":
    main()
