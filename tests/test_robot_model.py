"""MuJoCo (plant) and Pinocchio (controller model) read one file and agree."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

import configs
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from hil.rig.mujoco_model import build_mujoco_model
from hil.rig.state_map import StateMap
from motor_models.errors import ConfigError

ROBOTS = configs.path("robots")
TOLERANCE = 1e-9


def relative_error(actual: np.ndarray, expected: np.ndarray) -> float:
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), 1e-300))


def random_mujoco_state(
    model: mujoco.MjModel, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    qpos = rng.uniform(-1.0, 1.0, model.nq)
    qvel = rng.uniform(-2.0, 2.0, model.nv)
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            a = model.jnt_qposadr[j]
            qpos[a + 3 : a + 7] /= np.linalg.norm(qpos[a + 3 : a + 7])
    return qpos, qvel


def mujoco_point(
    model: mujoco.MjModel, data: mujoco.MjData, name: str
) -> tuple[np.ndarray, np.ndarray]:
    jacobian = np.zeros((3, model.nv))
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if site >= 0:
        mujoco.mj_jacSite(model, data, jacobian, None, site)
        return data.site_xpos[site].copy(), jacobian
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
    mujoco.mj_jacBody(model, data, jacobian, None, body)
    return data.xpos[body].copy(), jacobian


@pytest.mark.parametrize(("robot", "mass_kg"), [("rabbit", 32.0), ("bolt", None)])
def test_mujoco_and_pinocchio_agree_at_random_states(robot: str, mass_kg: float | None) -> None:
    description = load_robot_description(ROBOTS / robot / "robot.yaml")
    pin_robot = RobotModel(description)
    model = build_mujoco_model(description)
    data = mujoco.MjData(model)
    state_map = StateMap(model, pin_robot.model)
    assert pin_robot.total_mass_kg == pytest.approx(float(model.body_mass.sum()), rel=1e-12)
    if mass_kg is not None:
        assert pin_robot.total_mass_kg == pytest.approx(mass_kg, rel=1e-12)
    rng = np.random.default_rng(7)
    worst: dict[str, float] = {}
    for _ in range(100):
        qpos, qvel = random_mujoco_state(model, rng)
        data.qpos[:], data.qvel[:] = qpos, qvel
        mujoco.mj_forward(model, data)
        mass_mj = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass_mj)
        q, v = state_map.to_pinocchio(qpos, qvel)
        terms = pin_robot.compute(q, v)
        vmap = state_map.velocity_map(qpos)
        errors = {
            "M": relative_error(terms.mass_matrix, vmap.T @ mass_mj @ vmap),
            "bias": relative_error(
                terms.bias,
                vmap.T @ (data.qfrc_bias + mass_mj @ state_map.velocity_map_drift(qpos, v)),
            ),
            "com": relative_error(terms.com_position, data.subtree_com[0]),
        }
        for point in description.contact_points:
            position, jacobian = mujoco_point(model, data, point)
            errors[f"{point} position"] = relative_error(terms.frames[point].position, position)
            errors[f"{point} jacobian"] = relative_error(
                terms.frames[point].linear_jacobian, jacobian @ vmap
            )
        for key, value in errors.items():
            worst[key] = max(worst.get(key, 0.0), value)
    assert all(value < TOLERANCE for value in worst.values()), worst


def test_drift_terms_match_finite_differences_of_the_jacobians() -> None:
    robot = RobotModel(load_robot_description(ROBOTS / "rabbit" / "robot.yaml"))
    rng = np.random.default_rng(3)
    q, v = rng.uniform(-1, 1, robot.nq), rng.uniform(-2, 2, robot.nv)
    h = 1e-6
    now, later = robot.compute(q, v), robot.compute(q + h * v, v)
    for name in ("left_foot", "imu"):
        jdot_v = (later.frames[name].linear_jacobian - now.frames[name].linear_jacobian) @ v / h
        np.testing.assert_allclose(now.frames[name].linear_drift, jdot_v, atol=1e-4)
    com_jdot_v = (later.com_jacobian - now.com_jacobian) @ v / h
    np.testing.assert_allclose(now.com_drift, com_jdot_v, atol=1e-4)


def test_actuation_matrix_selects_the_actuated_joints_by_name() -> None:
    robot = RobotModel(load_robot_description(ROBOTS / "rabbit" / "robot.yaml"))
    expected = np.zeros((7, 4))
    expected[3:, :] = np.eye(4)  # base x, z, pitch unactuated
    np.testing.assert_array_equal(robot.actuation, expected)
    bolt = RobotModel(load_robot_description(ROBOTS / "bolt" / "robot.yaml"))
    assert bolt.actuation.shape == (12, 6)
    assert bolt.actuation[:6].sum() == 0.0


def test_planar_walker_pitch_and_feet_at_the_neutral_pose() -> None:
    robot = RobotModel(load_robot_description(ROBOTS / "rabbit" / "robot.yaml"))
    terms = robot.compute(robot.neutral(), np.zeros(robot.nv))
    np.testing.assert_allclose(terms.frames["left_foot"].position, [0.0, 0.0, 0.0], atol=1e-12)
    # COM: (12 * 1.04 + 2 * 6.8 * 0.69 + 2 * 3.2 * 0.16) / 32
    assert terms.com_position[2] == pytest.approx((12 * 1.04 + 13.6 * 0.69 + 6.4 * 0.16) / 32)
    np.testing.assert_allclose(terms.frames["imu"].rotation, np.eye(3), atol=1e-12)
    assert terms.mass_matrix[3, 3] > 0.83  # armature on the hip


def test_missing_model_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(
        "name: x\nmodel: nowhere.xml\nactuated_joints: [a]\ncontact_points: [f]\nimu_frame: i\n",
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match=r"model: model file .*nowhere\.xml does not exist"):
        load_robot_description(path)


def test_unknown_joint_or_frame_in_description_is_named(tmp_path: Path) -> None:
    path = tmp_path / "robot.yaml"
    path.write_text(
        f"name: x\nmodel: {ROBOTS / 'rabbit' / 'robot.xml'}\n"
        "actuated_joints: [left_hip, left_ankle]\ncontact_points: [left_foot]\nimu_frame: imu\n",
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match=r"no joint 'left_ankle' \(joints: .*left_hip"):
        RobotModel(load_robot_description(path))


def test_terms_of_one_tick_do_not_change_with_the_next() -> None:
    robot = RobotModel(load_robot_description(ROBOTS / "rabbit" / "robot.yaml"))
    q, v = robot.neutral(), np.full(robot.nv, 0.3)
    first = robot.compute(q, v)
    snapshot = {
        name: np.concatenate(
            [
                f.position,
                f.rotation.ravel(),
                f.linear_jacobian.ravel(),
                f.linear_drift,
                f.angular_drift,
            ]
        )
        for name, f in first.frames.items()
    }
    mass, com = first.mass_matrix.copy(), first.com_position.copy()
    robot.compute(q + 0.2, -v)
    for name, f in first.frames.items():
        now = np.concatenate(
            [
                f.position,
                f.rotation.ravel(),
                f.linear_jacobian.ravel(),
                f.linear_drift,
                f.angular_drift,
            ]
        )
        np.testing.assert_array_equal(now, snapshot[name])
    np.testing.assert_array_equal(first.mass_matrix, mass)
    np.testing.assert_array_equal(first.com_position, com)


def test_the_plant_compiles_the_scene_the_robot_file_is_the_robot_alone() -> None:
    description = load_robot_description(ROBOTS / "rabbit" / "robot.yaml")
    assert description.scene == (ROBOTS / "rabbit" / "scene.xml").resolve()
    scene = build_mujoco_model(description)
    alone = build_mujoco_model(description.model_copy(update={"scene": None}))
    ground = mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    assert ground == 0 and scene.geom_bodyid[ground] == 0  # world geom 0, as before the split
    assert mujoco.mj_name2id(alone, mujoco.mjtObj.mjOBJ_GEOM, "ground") == -1
    assert (scene.ngeom, scene.nlight) == (alone.ngeom + 1, alone.nlight + 1)
    assert (scene.nbody, scene.nq, scene.nu, scene.nsensor) == (
        alone.nbody,
        alone.nq,
        alone.nu,
        alone.nsensor,
    )
    np.testing.assert_array_equal(scene.body_mass, alone.body_mass)
    assert scene.opt.timestep == alone.opt.timestep == 0.001


def write_description(tmp_path: Path, model: str, scene: str | None = None) -> Path:
    path = tmp_path / "robot.yaml"
    text = f"name: x\nmodel: {model}\nactuated_joints: [a]\ncontact_points: [f]\nimu_frame: i\n"
    path.write_text(text + (f"scene: {scene}\n" if scene else ""), encoding="utf-8")
    return path


def test_scene_without_the_model_file_or_for_urdf_is_named(tmp_path: Path) -> None:
    robot = ROBOTS / "rabbit" / "robot.xml"
    with pytest.raises(ConfigError, match=r"scene: scene file .*nowhere\.xml does not exist"):
        load_robot_description(write_description(tmp_path, str(robot), "nowhere.xml"))
    (tmp_path / "world.xml").write_text('<mujoco><include file="other.xml"/></mujoco>')
    with pytest.raises(ConfigError, match=r"world\.xml does not include the model file robot\.xml"):
        load_robot_description(write_description(tmp_path, str(robot), "world.xml"))
    (tmp_path / "robot.urdf").write_text("<robot name='x'/>")
    with pytest.raises(ConfigError, match="scene: needs an MJCF model"):
        load_robot_description(write_description(tmp_path, "robot.urdf", "world.xml"))


def test_a_scene_next_to_a_copied_robot_file_is_accepted(tmp_path: Path) -> None:
    (tmp_path / "r.xml").write_text((ROBOTS / "rabbit" / "robot.xml").read_text())
    (tmp_path / "world.xml").write_text('<mujoco><include file="r.xml"/></mujoco>')
    description = load_robot_description(write_description(tmp_path, "r.xml", "world.xml"))
    assert description.scene == (tmp_path / "world.xml").resolve()
    assert build_mujoco_model(description).nbody == 6
