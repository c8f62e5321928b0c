import numpy as np
import pytest

import configs
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from hil.rig.plant import Plant
from motor_models.errors import ConfigError, HilError

RABBIT = load_robot_description(configs.path("robots/rabbit/robot.yaml"))
# MuJoCo qpos: base x, base z (offset from the torso's 0.8 m, the straight legs' length), pitch,
# hips, knees. Standing: the 1 cm foot spheres rest on the ground, sunk by the contact's 4.1 mm.
STANDING = np.array([0.0, 0.01 - 0.0041, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_standing_robot_carries_its_weight_on_both_feet() -> None:
    plant = Plant(RABBIT)
    plant.set_state(STANDING)
    plant.step(1000)
    truth = plant.ground_truth()
    total = truth.contact_force_world_n.sum(axis=0)
    assert total[2] == pytest.approx(32.0 * 9.81, rel=1e-3)
    assert plant.measure().foot_contact.tolist() == [True, True]


def test_robot_in_the_air_senses_no_contact() -> None:
    plant = Plant(RABBIT)
    plant.set_state(STANDING + np.array([0, 0.5, 0, 0, 0, 0, 0]))
    plant.step(10)
    assert plant.measure().foot_contact.tolist() == [False, False]


def test_measurements_are_what_sensors_give() -> None:
    plant = Plant(RABBIT)
    qvel = np.array([0.3, 0.0, 0.7, 1.0, -2.0, 0.5, 0.25])
    plant.set_state(STANDING + np.array([0, 0.5, 0.3, 0.1, -0.2, 0.3, -0.4]), qvel)
    measured = plant.measure()
    np.testing.assert_allclose(measured.joint_position_rad, [0.1, -0.2, 0.3, -0.4])
    np.testing.assert_allclose(measured.joint_velocity_rad_s, [1.0, -2.0, 0.5, 0.25])
    half = 0.15
    np.testing.assert_allclose(measured.imu_orientation_wxyz, [np.cos(half), 0, np.sin(half), 0])
    np.testing.assert_allclose(measured.imu_angular_velocity_rad_s, [0.0, 0.7, 0.0], atol=1e-12)
    assert not hasattr(measured, "base_position_m")  # ground truth is separate
    truth = plant.ground_truth()
    np.testing.assert_allclose(truth.v, qvel)


def test_harness_holds_and_release_lets_go() -> None:
    plant = Plant(RABBIT)
    plant.set_state(STANDING + np.array([0, 0.3, 0, 0, 0, 0, 0]))
    start = plant.ground_truth().base_position_m
    plant.hold()
    plant.step(1000)
    sag = start - plant.ground_truth().base_position_m
    assert plant.held
    assert 0.0 < sag[2] < 0.02  # 314 N on a 20 kN/m spring: 1.6 cm
    plant.release()
    plant.step(200)
    assert plant.ground_truth().base_position_m[2] < start[2] - 0.15


def test_push_changes_momentum_by_its_impulse() -> None:
    plant = Plant(RABBIT)
    # in the air: no other horizontal force
    plant.set_state(STANDING + np.array([0, 2.0, 0, 0, 0, 0, 0]))
    robot = RobotModel(RABBIT)

    def com_velocity_x() -> float:
        truth = plant.ground_truth()
        return float((robot.compute(truth.q, truth.v).com_jacobian @ truth.v)[0])

    before = com_velocity_x()
    plant.push("torso", [100.0, 0.0, 0.0], duration_s=0.1)
    plant.step(200)
    assert com_velocity_x() - before == pytest.approx(100.0 * 0.1 / 32.0, rel=1e-6)


def test_torques_drive_the_joints() -> None:
    plant = Plant(RABBIT)
    plant.set_state(STANDING + np.array([0, 2.0, 0, 0, 0, 0, 0]))
    plant.apply_torques([10.0, 0.0, -10.0, 0.0])
    plant.step(50)
    velocity = plant.measure().joint_velocity_rad_s
    assert velocity[0] > 0.1 and velocity[2] < -0.1


def test_bad_torques_and_timesteps_are_errors() -> None:
    plant = Plant(RABBIT)
    with pytest.raises(HilError, match="expected 4 torques"):
        plant.apply_torques([1.0, 2.0])
    with pytest.raises(HilError, match="non-finite torque"):
        plant.apply_torques([1.0, float("nan"), 0.0, 0.0])
    with pytest.raises(ConfigError, match="timestep_s must be in"):
        Plant(RABBIT, timestep_s=0.0)
    with pytest.raises(ConfigError, match="no body named 'head'"):
        plant.push("head", [1, 0, 0], 0.1)


def test_configurable_timestep() -> None:
    plant = Plant(RABBIT, timestep_s=0.0005)
    plant.step(10)
    assert plant.time_s == pytest.approx(0.005)
