"""DBCs for all traffic (`hil can dbc`) and a run's CAN log decoded with them (`hil can decode`):
every frame of a default run decodes with cantools, equal to the project's own decoders."""

import math
import struct
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from rabbit_wiring import wiring_with_motor_file

from hil.bus.dbc import wiring_database
from hil.calibration.procedure import write_spec
from hil.cli import cli, main
from hil.config.experiment import DEFAULT_WIRING
from hil.config.wiring import load_wiring
from hil.errors import HilError
from hil.robot.motor_client import make_client
from motor_models.catalog import default_catalog
from motor_models.firmware import JointMeasurement, make_firmware
from motor_models.protocols import dyno, odrive
from motor_models.protocols.mit import MitCodec, parse_special
from motor_models.protocols.sensors import (
    ContactSample,
    ImuOrientation,
    ImuRate,
    decode_sensor,
)
from motor_models.spec import MitProtocol, OdriveProtocol

F32_REL = 2.0**-22
"""Two float32 ulps of a range's end: how far a DBC's double-precision decode may sit from
`MitCodec`'s float32 one."""


def _close(dbc_value: float, codec_value: float, span: float) -> bool:
    return abs(dbc_value - codec_value) <= F32_REL * span


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A default 1 s run's candump log and the DBC `hil can dbc` writes for its wiring."""
    folder = tmp_path_factory.mktemp("run")
    log, dbc = folder / "run.log", folder / "rabbit.dbc"
    runner = CliRunner()
    result = runner.invoke(cli, ["run", "--duration", "1", "--can-log", str(log)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(cli, ["can", "dbc", "-o", str(dbc)])
    assert result.exit_code == 0, result.output
    return log, dbc


def test_every_frame_of_a_default_run_decodes_equal_to_the_projects_decoders(
    run_log: tuple[Path, Path],
) -> None:
    log, dbc = run_log
    database = cantools.database.load_file(str(dbc))
    wiring = load_wiring(DEFAULT_WIRING)
    codecs = {}
    for joint in wiring.joints:
        assert isinstance(joint.motor.protocol, MitProtocol)
        codecs[joint.bus, joint.can_id] = MitCodec(joint.motor.protocol)
    n_contacts = len(wiring.description.contact_points)
    kinds = {"command": 0, "special": 0, "reply": 0, "sensor": 0}
    frames = list(can.LogReader(str(log)))
    for frame in frames:
        values = database.decode_message(
            frame.arbitration_id, bytes(frame.data), decode_choices=False
        )
        if frame.arbitration_id == 0:  # MIT replies, keyed on byte 0
            codec = codecs[frame.channel, frame.data[0]]
            reply = codec.decode_reply(frame.data)
            n, r = reply.driver_id, codec.ranges
            assert values["Driver_Id"] == n
            assert _close(values[f"Position_{n}"], reply.position_rad, r.position_max_rad)
            assert _close(values[f"Velocity_{n}"], reply.velocity_rad_s, r.velocity_max_rad_s)
            assert _close(values[f"Torque_{n}"], reply.torque_nm, r.torque_max_nm)
            assert values[f"Temperature_{n}"] == reply.temperature_c
            assert values[f"Error_{n}"] == reply.error_code
            kinds["reply"] += 1
        elif (frame.channel, frame.arbitration_id) in codecs:
            codec = codecs[frame.channel, frame.arbitration_id]
            command, r = codec.decode_command(frame.data), codec.ranges
            assert _close(values["P_des"], command.position_rad, r.position_max_rad)
            assert _close(values["V_des"], command.velocity_rad_s, r.velocity_max_rad_s)
            assert _close(values["Kp"], command.kp_nm_per_rad, r.kp_max_nm_per_rad)
            assert _close(values["Kd"], command.kd_nm_s_per_rad, r.kd_max_nm_s_per_rad)
            assert _close(values["T_ff"], command.torque_nm, r.torque_max_nm)
            kinds["special" if parse_special(frame.data) else "command"] += 1
        else:
            _assert_sensor_equal(values, decode_sensor(frame, n_contacts))
            kinds["sensor"] += 1
    # 1000 ticks: 4 commands, 4 replies, 3 sensor frames; enter and exit motor mode (+ replies)
    assert kinds == {"command": 4000, "special": 8, "reply": 4000, "sensor": 3000}
    assert sum(kinds.values()) == len(frames) == 11008


def _assert_sensor_equal(values: dict[str, float], decoded: object) -> None:
    if isinstance(decoded, ImuOrientation):
        q = np.array([values[f"Quat_{c}"] for c in "WXYZ"])
        np.testing.assert_allclose(q / np.linalg.norm(q), decoded.orientation_wxyz, atol=1e-12)
    elif isinstance(decoded, ImuRate):
        gyro = [values[f"Gyro_{c}"] for c in "XYZ"]
        np.testing.assert_allclose(gyro, decoded.angular_velocity_rad_s, atol=0)
        assert values["Sequence"] == decoded.sequence
        assert values["Orientation_Valid"] == decoded.orientation_valid
    else:
        assert isinstance(decoded, ContactSample)
        assert values["Sequence"] == decoded.sequence
        contact = tuple(bool(values[f"Contact_{i}"]) for i in range(len(decoded.contact)))
        assert contact == decoded.contact


def test_hil_can_decode_prints_every_frame_decoded(run_log: tuple[Path, Path]) -> None:
    log, dbc = run_log
    for extra in (["--dbc", str(dbc)], []):  # a DBC file, or the default wiring's
        result = CliRunner().invoke(cli, ["can", "decode", str(log), *extra])
        assert result.exit_code == 0, result.output
        lines = result.stdout.splitlines()
        assert len(lines) == 11008
        assert lines[0].startswith("(0.000000) can0 T MIT_Command_1 P_des=12.5")  # enter
        assert " R MIT_Reply Driver_Id=1 Position_1=" in result.stdout
        assert "IMU_Rate Gyro_X=" in result.stdout and "Orientation_Valid=VALID" in result.stdout
        assert (
            "11008 frames: 11008 decoded (0 in part), 0 with an id not in the DBC, "
            "0 undecodable; 0 malformed lines"
        ) in result.stderr


def test_hil_can_decode_counts_malformed_lines_and_unknown_ids(
    run_log: tuple[Path, Path], tmp_path: Path
) -> None:
    log, dbc = run_log
    head = log.read_text().splitlines()[:3]
    bad = tmp_path / "bad.log"
    bad.write_text(
        "\n".join([*head, "garbage", "(0.5) can0 7FF#00 T", "(0.5) can0 001#7FF T"]) + "\n"
    )
    result = CliRunner().invoke(cli, ["can", "decode", str(bad), "--dbc", str(dbc)])
    assert result.exit_code == 1
    assert len(result.stdout.splitlines()) == 3
    assert result.stderr.strip().splitlines() == [
        f"{bad}: 4 frames: 3 decoded (0 in part), 1 with an id not in the DBC, 0 undecodable; "
        "2 malformed lines (line 4, 6)"
    ]


def test_hil_can_refuses_a_bad_dbc_and_an_unknown_bus_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    not_dbc = tmp_path / "not.dbc"
    not_dbc.write_text("BO_ nonsense\n")
    log = tmp_path / "one.log"
    log.write_text("(0.000000) can0 0A2#0000000000000001 R\n")
    for args, message in (
        (["decode", str(log), "--dbc", str(not_dbc)], f"error: {not_dbc}: not a readable DBC"),
        (["dbc", "--wiring-bus", "can7", "-o", str(tmp_path / "x.dbc")], "error: no bus can7"),
    ):
        with pytest.raises(SystemExit) as exit_:
            main(["can", *args])
        assert exit_.value.code == 1
        err = capsys.readouterr().err
        assert err.startswith(message) and len(err.strip().splitlines()) == 1, err


def _odrive_wiring(tmp_path: Path, can_ids: dict[str, int] | None = None) -> Path:
    spec = default_catalog()["RABBIT-HD50"]
    motor = tmp_path / "rabbit_odrive.yaml"
    write_spec(spec.model_copy(update={"name": "HD50-ODrive", "protocol": OdriveProtocol()}), motor)
    path = wiring_with_motor_file(motor)
    document = yaml.safe_load(path.read_text())
    for joint, can_id in (can_ids or {}).items():
        document["joints"][joint]["can_id"] = can_id
    path.write_text(yaml.safe_dump(document))
    return path


def test_odrive_frames_of_every_node_decode_with_the_official_message_set(tmp_path: Path) -> None:
    wiring = load_wiring(_odrive_wiring(tmp_path))
    database = wiring_database(wiring)
    node_ids = sorted({j.can_id for j in wiring.joints})
    names = {m.name for m in database.messages}
    for node in node_ids:
        axis = {n for n in names if n.startswith(f"Axis{node}_")}
        assert len(axis) == 28, node
        assert {f"Axis{node}_Get_Powers", f"Axis{node}_Set_Input_Pos"} <= axis
    decoded = 0
    for joint in wiring.joints:
        client, driver = make_client(joint), make_firmware(joint.motor, joint.can_id)
        measured = JointMeasurement(position_rad=0.3, velocity_rad_s=-1.5)
        frames = [*client.enable_frames(), *client.torque_frames(12.5), *client.disable_frames()]
        replies = driver.step(0.0, measured, frames).replies
        for frame in [*frames, *replies]:
            ours = odrive.decode(frame)
            message = database.get_message_by_frame_id(frame.arbitration_id)
            assert message.name == f"Axis{ours.node_id}_{_official_name(ours.cmd)}"
            if ours.is_request:
                continue
            values = message.decode(bytes(frame.data), decode_choices=False)
            assert values == pytest.approx(ours.signals, rel=0, abs=0)
            decoded += 1
    assert decoded > 4 * len(wiring.joints)


def _official_name(cmd: odrive.Cmd) -> str:
    return {
        odrive.Cmd.HEARTBEAT: "Heartbeat",
        odrive.Cmd.SET_AXIS_STATE: "Set_Axis_State",
        odrive.Cmd.GET_ENCODER_ESTIMATES: "Get_Encoder_Estimates",
        odrive.Cmd.SET_CONTROLLER_MODE: "Set_Controller_Mode",
        odrive.Cmd.SET_INPUT_TORQUE: "Set_Input_Torque",
        odrive.Cmd.CLEAR_ERRORS: "Clear_Errors",
    }[cmd]


def test_the_shipped_odrive_dbc_is_the_generated_node_0_message_set(tmp_path: Path) -> None:
    shipped = Path(odrive.__file__).parent.parent / "data" / "odrive_cansimple.dbc"
    generated = tmp_path / "node0.dbc"
    cantools.database.dump_file(odrive.database(), str(generated))
    assert shipped.read_text() == generated.read_text()


def test_dyno_frames_are_the_bench_bytes_and_decode_with_the_dbc() -> None:
    database = wiring_database(load_wiring(DEFAULT_WIRING))
    for speed, torque in ((0.0, 0.0), (12.34567, -3.21), (-50.0, math.pi)):
        frame = dyno.set_speed_frame(speed)
        assert frame.data == struct.pack("<f", speed)  # the bytes the bench always sent
        status = dyno.status_frame(speed, torque)
        assert status.data == struct.pack("<ff", speed, torque)
        values = database.decode_message(status.arbitration_id, status.data)
        assert (values["Speed_Measured"], values["Shaft_Torque"]) == dyno.decode_status(status)
        assert database.decode_message(frame.arbitration_id, frame.data) == {
            "Speed_Setpoint": dyno.decode_set_speed(frame)
        }
    assert "Dyno_Status" not in {
        m.name for m in wiring_database(load_wiring(DEFAULT_WIRING), with_dyno=False).messages
    }


def test_frames_that_would_share_an_id_and_unknown_buses_are_refused(tmp_path: Path) -> None:
    wiring = load_wiring(_odrive_wiring(tmp_path, {"left_hip": 5}))
    with pytest.raises(HilError, match=r"frame id 0x0A1 is both Axis5_Heartbeat and IMU_Orient"):
        wiring_database(wiring)
    with pytest.raises(HilError, match=r"no bus can7 in the wiring \(buses: can0, can1\)"):
        wiring_database(load_wiring(DEFAULT_WIRING), ["can7"])
