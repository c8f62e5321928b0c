from pathlib import Path

import pytest
import yaml

import configs
from hil.config.wiring import load_wiring
from motor_models import joint_frame
from motor_models.catalog import default_catalog
from motor_models.envelope import TorqueEnvelope
from motor_models.errors import ConfigError

ROBOTS = configs.path("robots")
GOOD = yaml.safe_load((ROBOTS / "rabbit" / "wiring.yaml").read_text(encoding="utf-8"))


def write(tmp_path: Path, document: dict[str, object]) -> Path:
    document = {**document, "robot": str(ROBOTS / "rabbit" / "robot.yaml")}
    path = tmp_path / "wiring.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def joints() -> dict[str, dict[str, object]]:
    return {k: dict(v) for k, v in GOOD["joints"].items()}


def test_shipped_wiring_loads_in_actuated_order() -> None:
    wiring = load_wiring(ROBOTS / "rabbit" / "wiring.yaml")
    assert [j.joint for j in wiring.joints] == ["left_hip", "left_knee", "right_hip", "right_knee"]
    assert wiring.buses == ("can0", "can1")
    assert all(j.motor.name == "RABBIT-HD50" for j in wiring.joints)


def test_unknown_joint_is_named(tmp_path: Path) -> None:
    document = joints()
    document["left_ankle"] = dict(document["left_hip"], can_id=9)
    with pytest.raises(ConfigError, match="joint 'left_ankle' is not an actuated joint of rabbit"):
        load_wiring(write(tmp_path, {"joints": document}))


def test_unwired_joint_is_named(tmp_path: Path) -> None:
    document = joints()
    del document["right_knee"]
    with pytest.raises(ConfigError, match="actuated joint 'right_knee' has no wiring entry"):
        load_wiring(write(tmp_path, {"joints": document}))


def test_duplicate_id_on_one_bus_is_named(tmp_path: Path) -> None:
    document = joints()
    document["left_knee"]["can_id"] = 1
    with pytest.raises(
        ConfigError, match="'left_hip' and 'left_knee' share CAN id 1 on bus 'can0'"
    ):
        load_wiring(write(tmp_path, {"joints": document}))


def test_same_id_on_two_buses_is_fine(tmp_path: Path) -> None:
    wiring = load_wiring(write(tmp_path, {"joints": joints()}))
    assert [j.can_id for j in wiring.joints] == [1, 2, 1, 2]


def test_unknown_motor_is_named(tmp_path: Path) -> None:
    document = joints()
    document["left_hip"]["motor"] = "AK99"
    with pytest.raises(ConfigError, match="joint 'left_hip': unknown motor 'AK99'"):
        load_wiring(write(tmp_path, {"joints": document}))


def test_missing_motor_is_named(tmp_path: Path) -> None:
    document = joints()
    del document["left_hip"]["motor"]
    with pytest.raises(
        ConfigError, match=r"joints\.left_hip: Value error, give exactly one of motor"
    ):
        load_wiring(write(tmp_path, {"joints": document}))


def test_wrong_robot_path_is_named(tmp_path: Path) -> None:
    path = tmp_path / "wiring.yaml"
    path.write_text(yaml.safe_dump({**GOOD, "robot": "missing.yaml"}), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"missing\.yaml: cannot read"):
        load_wiring(path)


def test_calibration_file_replaces_the_catalog_entry(tmp_path: Path) -> None:
    spec = default_catalog()["RABBIT-HD50"].model_dump(mode="json")
    spec["name"] = "RABBIT-HD50-unit-3"
    (tmp_path / "unit3.yaml").write_text(yaml.safe_dump(spec), encoding="utf-8")
    document = joints()
    del document["left_hip"]["motor"]
    document["left_hip"]["calibration"] = "unit3.yaml"
    wiring = load_wiring(write(tmp_path, {"joints": document}))
    assert wiring.joints[0].motor.name == "RABBIT-HD50-unit-3"


def test_direction_and_zero_offset_round_trip(tmp_path: Path) -> None:
    document = joints()
    document["right_hip"].update(direction=-1, zero_offset_rad=0.25)
    joint = load_wiring(write(tmp_path, {"joints": document})).joints[2]
    assert joint_frame.motor_position_rad(joint, 0.5) == pytest.approx(-0.25)
    assert joint_frame.joint_position_rad(joint, -0.25) == pytest.approx(0.5)
    assert joint_frame.motor_velocity_rad_s(joint, 2.0) == -2.0
    assert joint_frame.joint_velocity_rad_s(joint, -2.0) == 2.0
    assert joint_frame.joint_torque_nm(joint, 10.0) == -10.0
    assert joint_frame.motor_torque_nm(joint, -10.0) == 10.0


def test_a_reversed_joint_sees_its_motors_envelope_mirrored(tmp_path: Path) -> None:
    document = joints()
    document["right_hip"].update(direction=-1)
    wiring = load_wiring(write(tmp_path, {"joints": document}))
    lower, upper = wiring.joint_envelope().bounds([0.0, 0.0, 3.0, 0.0])
    motor = TorqueEnvelope([wiring.joints[2].motor.envelope])
    motor_lower, motor_upper = motor.bounds([-3.0])
    assert upper[2] == pytest.approx(-motor_lower[0])
    assert lower[2] == pytest.approx(-motor_upper[0])
