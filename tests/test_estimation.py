"""Leg odometry against the MuJoCo plant: real Pinocchio, real MuJoCo, sensors only in."""

import dataclasses
from typing import Any

import mujoco
import numpy as np
import pytest

import configs
from controller.estimation import LegOdometry, least_squares
from controller.robot_description import RobotDescription, load_robot_description
from controller.robot_model import RobotModel
from hil.rig.plant import Measurements, Plant
from hil.rig.scenario import standing_pose
from motor_models.errors import ConfigError, HilError

ROBOTS = configs.path("robots")
RABBIT = load_robot_description(ROBOTS / "rabbit" / "robot.yaml")
FEET = RABBIT.feet
TORSO_FRAME = RABBIT.imu_frame
BOLT = load_robot_description(ROBOTS / "bolt" / "robot.yaml")
BOLT_FEET = {"left": "FL_FOOT", "right": "FR_FOOT"}
GROUND_HEIGHT_M = 0.01 - 1.0e-5
"""RABBIT's foot point (the 1 cm sphere's centre) at rest: MuJoCo's contact settles it about
10 µm into the ground under the robot's weight (measured in this plant)."""
EXACT = 1e-9
CONVERGED_M = 1e-7
"""The base position while the robot moves fast (dropping onto its feet, centimetres a tick):
Gauss–Newton stops after a step below STEP_TOLERANCE (1e-3), which leaves an error of order
that step squared times the kinematics' curvature; seen up to 1.01e-8 m (4 orders below one
encoder code at the leg's length)."""
RABBIT_BASE_LINEAR = [0, 1]  # MuJoCo and Pinocchio: slide x, slide z, hinge pitch
BOLT_BASE_LINEAR = [0, 1, 2]  # free flyer position


def estimate(estimator: LegOdometry, m: Measurements, stance: str) -> tuple[np.ndarray, ...]:
    return estimator.estimate(
        m.joint_position_rad,
        m.joint_velocity_rad_s,
        m.imu_orientation_wxyz,
        m.imu_angular_velocity_rad_s,
        stance,
    )


def stance_point(odometry: LegOdometry) -> np.ndarray:
    point = odometry.stance_position_in_world
    assert point is not None
    return point


def rabbit_odometry() -> LegOdometry:
    return LegOdometry(RobotModel(RABBIT), TORSO_FRAME, FEET, GROUND_HEIGHT_M)


def site_id(plant: Plant, name: str) -> int:
    return int(mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_SITE, name))


def foot_point(plant: Plant, name: str) -> tuple[np.ndarray, np.ndarray]:
    """World position and linear Jacobian (MuJoCo's, 3 x nv) of a foot site or body."""
    jacobian = np.zeros((3, plant.model.nv))
    site = site_id(plant, name)
    if site >= 0:
        mujoco.mj_jacSite(plant.model, plant.data, jacobian, None, site)
        return plant.data.site_xpos[site].copy(), jacobian
    body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, name)
    point = plant.data.xpos[body].copy()
    mujoco.mj_jac(plant.model, plant.data, jacobian, None, point, body)
    return point, jacobian


def body_frame_gyro(plant: Plant, imu_frame: str) -> Measurements:
    """`plant.measure()`, with the gyro of an IMU that is a body (Bolt's base_link) taken in the
    body's frame: `Plant.measure` gives it in the body's inertial (principal-axes) frame
    (mjOBJ_BODY), which is not the frame its orientation is reported in."""
    m = plant.measure()
    body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, imu_frame)
    if site_id(plant, imu_frame) >= 0 or body < 0:
        return m
    velocity = np.empty(6)
    mujoco.mj_objectVelocity(plant.model, plant.data, mujoco.mjtObj.mjOBJ_XBODY, body, velocity, 1)
    return dataclasses.replace(m, imu_angular_velocity_rad_s=velocity[:3].copy())


def place_foot_on_ground(plant: Plant, foot: str, height_axis: int, height_m: float) -> None:
    """Shift the base vertically so that `foot` sits at `height_m`."""
    qpos, qvel = plant.data.qpos.copy(), plant.data.qvel.copy()
    qpos[height_axis] += height_m - foot_point(plant, foot)[0][2]
    plant.set_state(qpos, qvel)


def rested_standing(plant: Plant) -> None:
    """The standing pose with its feet at the height they rest at (no contact kick)."""
    plant.set_state(standing_pose(plant))
    place_foot_on_ground(plant, FEET["left"], 1, GROUND_HEIGHT_M)


def standing_torques(plant: Plant, pose: np.ndarray, k: int) -> np.ndarray:
    """Joint PD about the standing pose plus a slow sway: the robot moves but keeps standing."""
    m = plant.measure()
    sway = 0.05 * np.sin(k / 40.0) * np.array([1.0, 0.5, -1.0, 0.3])
    tau_nm: np.ndarray = (
        300.0 * (pose + sway - m.joint_position_rad) - 20.0 * m.joint_velocity_rad_s
    )
    return tau_nm


def slip_velocity_term(
    robot: RobotModel, q: np.ndarray, v: np.ndarray, foot_velocity: np.ndarray
) -> np.ndarray:
    """v_b error of the estimate when the stance foot moves at ṗ (world) instead of resting:
    [J_ω,b ; J_s,b] Δv_b = [0 ; −ṗ]."""
    terms = robot.compute(q, v)
    system = np.vstack(
        [
            terms.frames[TORSO_FRAME].angular_jacobian[:, :3],
            terms.frames[FEET["left"]].linear_jacobian[:, :3],
        ]
    )
    right_side = np.concatenate([np.zeros(3), -foot_velocity])
    correction: np.ndarray = np.linalg.lstsq(system, right_side, rcond=None)[0]
    return correction


# --- at rest and standing ------------------------------------------------------------------


def test_first_estimate_puts_the_origin_under_the_start_and_the_foot_on_the_ground() -> None:
    plant = Plant(RABBIT)
    rested_standing(plant)
    truth = plant.ground_truth()
    assert truth.q[0] == 0.0  # the standing pose starts at base x = 0, as the estimate does
    odometry = rabbit_odometry()
    assert odometry.stance is None and odometry.stance_position_in_world is None
    q, v = estimate(odometry, plant.measure(), "left")
    np.testing.assert_allclose(q, truth.q, rtol=0, atol=EXACT)
    np.testing.assert_allclose(v, np.zeros(7), rtol=0, atol=EXACT)
    left = foot_point(plant, FEET["left"])[0]
    np.testing.assert_allclose(
        stance_point(odometry), [left[0], 0.0, GROUND_HEIGHT_M], rtol=0, atol=EXACT
    )
    assert odometry.stance == "left"
    assert odometry.iterations <= 5


@pytest.mark.parametrize("held", [True, False], ids=["held", "free"])
def test_tracks_the_plant_at_1khz_exactly_up_to_the_stance_foot_slip(held: bool) -> None:
    """Pitch and joints are the sensors'; the base position is off by exactly how far the
    stance foot moved from its world point, p_s − p_foot; the base velocity by exactly the
    foot's slip mapped through the constraint. Standing on the ground, both stay small."""
    plant = Plant(RABBIT)
    rested_standing(plant)
    pose = plant.measure().joint_position_rad
    if held:
        plant.hold()
    odometry = rabbit_odometry()
    robot = RobotModel(RABBIT)
    site = site_id(plant, FEET["left"])
    foot_velocity = np.empty(6)
    for k in range(300):
        plant.apply_torques(standing_torques(plant, pose, k))
        plant.step()
        q, v = estimate(odometry, plant.measure(), "left")
        truth = plant.ground_truth()
        foot = plant.data.site_xpos[site]
        mujoco.mj_objectVelocity(
            plant.model, plant.data, mujoco.mjtObj.mjOBJ_SITE, site, foot_velocity, 0
        )
        slip = foot_velocity[3:]
        np.testing.assert_allclose(q[2:], truth.q[2:], rtol=0, atol=EXACT)  # pitch, joints
        offset = stance_point(odometry) - foot
        np.testing.assert_allclose(q[:2], truth.q[:2] + offset[[0, 2]], rtol=0, atol=CONVERGED_M)
        expected_v = truth.v.copy()
        expected_v[:3] += slip_velocity_term(robot, truth.q, truth.v, slip)
        np.testing.assert_allclose(v, expected_v, rtol=0, atol=1e-8)
    assert plant.measure().foot_contact[0]
    assert abs(q[1] - truth.q[1]) < 0.002  # base z: the foot rests at the ground height
    assert abs(q[0] - truth.q[0]) < 0.005  # base x: the foot slid a little
    assert np.linalg.norm(v[:3] - truth.v[:3]) < 0.01


# --- velocity with the stance foot exactly still ---------------------------------------------


@pytest.mark.parametrize(
    ("description", "feet", "linear_dofs", "seed"),
    [(RABBIT, FEET, RABBIT_BASE_LINEAR, 1), (BOLT, BOLT_FEET, BOLT_BASE_LINEAR, 2)],
    ids=["rabbit planar base", "bolt free flyer"],
)
def test_state_is_exact_when_the_stance_foot_pivots_on_the_ground(
    description: RobotDescription, feet: dict[str, str], linear_dofs: list[int], seed: int
) -> None:
    """A moving state whose base velocity keeps the left foot still (from MuJoCo's own
    Jacobian), the foot on the ground, the base horizontally at the origin: the estimate is
    the ground truth, position and velocity."""
    rng = np.random.default_rng(seed)
    plant = Plant(description)
    model = plant.model
    qpos = model.qpos0.copy()
    qvel = np.zeros(model.nv)
    angular = [i for i in range(model.nv) if i not in linear_dofs]
    if description is BOLT:
        rotvec = rng.uniform(-0.4, 0.4, 3)
        angle = float(np.linalg.norm(rotvec))
        qpos[3:7] = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * rotvec / angle])
        qpos[7:] = rng.uniform(-0.8, 0.8, model.nq - 7)
    else:
        qpos[2:] = rng.uniform(-0.8, 0.8, model.nq - 2)
    qvel[angular] = rng.uniform(-2.0, 2.0, len(angular))
    plant.set_state(qpos, qvel)
    place_foot_on_ground(plant, feet["left"], linear_dofs[-1], GROUND_HEIGHT_M)
    _, jacobian = foot_point(plant, feet["left"])
    qvel[linear_dofs] = np.linalg.lstsq(
        jacobian[:, linear_dofs], -jacobian[:, angular] @ qvel[angular], rcond=None
    )[0]
    plant.set_state(plant.data.qpos, qvel)
    assert np.linalg.norm(foot_point(plant, feet["left"])[1] @ qvel) < 1e-12  # foot still

    odometry = LegOdometry(RobotModel(description), description.imu_frame, feet, GROUND_HEIGHT_M)
    q, v = estimate(odometry, body_frame_gyro(plant, description.imu_frame), "left")
    truth = plant.ground_truth()
    if description is BOLT and np.dot(q[3:7], truth.q[3:7]) < 0:
        q[3:7] *= -1.0  # the same rotation
    np.testing.assert_allclose(q, truth.q, rtol=0, atol=EXACT)
    np.testing.assert_allclose(v, truth.v, rtol=0, atol=EXACT)
    assert np.linalg.norm(truth.v[: len(linear_dofs)]) > 0.1  # the base does move


# --- stance switch and reset ---------------------------------------------------------------


def test_stance_switch_keeps_the_estimate_continuous_and_snaps_the_new_foot_to_the_ground() -> None:
    plant = Plant(RABBIT)
    rested_standing(plant)
    pose = plant.measure().joint_position_rad
    odometry = rabbit_odometry()
    for k in range(150):
        plant.apply_torques(standing_torques(plant, pose, k))
        plant.step()
        q_left, _ = estimate(odometry, plant.measure(), "left")
    right_in_estimate = RobotModel(RABBIT).compute(q_left, np.zeros(7)).frames[FEET["right"]]

    q_right, _ = estimate(odometry, plant.measure(), "right")  # same reading, other foot
    np.testing.assert_allclose(
        stance_point(odometry),
        [right_in_estimate.position[0], right_in_estimate.position[1], GROUND_HEIGHT_M],
        rtol=0,
        atol=EXACT,
    )
    assert abs(q_right[0] - q_left[0]) < EXACT  # no jump in x
    np.testing.assert_allclose(q_right[2:], q_left[2:], rtol=0, atol=EXACT)
    snap = GROUND_HEIGHT_M - right_in_estimate.position[2]
    assert q_right[1] - q_left[1] == pytest.approx(snap, abs=EXACT)  # z: only the snap
    assert abs(snap) < 1e-4  # both feet were on the ground

    right_point = stance_point(odometry)
    for k in range(150, 200):  # now the right foot carries the odometry
        plant.apply_torques(standing_torques(plant, pose, k))
        plant.step()
        q, _ = estimate(odometry, plant.measure(), "right")
    truth = plant.ground_truth()
    offset = right_point - plant.data.site_xpos[site_id(plant, FEET["right"])]
    np.testing.assert_allclose(q[:2], truth.q[:2] + offset[[0, 2]], rtol=0, atol=EXACT)
    np.testing.assert_allclose(stance_point(odometry), right_point, rtol=0, atol=0)


def test_reset_starts_again_at_the_origin() -> None:
    plant = Plant(RABBIT)
    rested_standing(plant)
    odometry = rabbit_odometry()
    qpos = plant.data.qpos.copy()
    qpos[0] = 0.3  # the robot stands 30 cm further on
    plant.set_state(qpos)
    first, _ = estimate(odometry, plant.measure(), "left")
    assert first[0] == pytest.approx(0.0, abs=EXACT)  # the origin is where it started
    qpos[0] = 0.5
    plant.set_state(qpos)  # teleported: the odometry still believes the left foot is still
    assert estimate(odometry, plant.measure(), "left")[0][0] == pytest.approx(0.0, abs=EXACT)
    odometry.reset()
    assert odometry.stance is None and odometry.stance_position_in_world is None
    again, _ = estimate(odometry, plant.measure(), "right")
    np.testing.assert_allclose(again, first, rtol=0, atol=EXACT)
    assert odometry.stance == "right"


# --- input and configuration checks --------------------------------------------------------


def good_inputs() -> dict[str, Any]:
    plant = Plant(RABBIT)
    rested_standing(plant)
    m = plant.measure()
    return {
        "joint_position_rad": m.joint_position_rad,
        "joint_velocity_rad_s": m.joint_velocity_rad_s,
        "imu_orientation_wxyz": m.imu_orientation_wxyz,
        "imu_angular_velocity_rad_s": m.imu_angular_velocity_rad_s,
        "stance": "left",
    }


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("joint_position_rad", np.zeros(3), r"joint_position_rad must have shape \(4,\)"),
        ("joint_velocity_rad_s", np.zeros((4, 1)), r"joint_velocity_rad_s must have shape"),
        ("imu_orientation_wxyz", np.array([1.0, 0, 0]), r"imu_orientation_wxyz must have shape"),
        ("imu_angular_velocity_rad_s", np.zeros(4), r"imu_angular_velocity_rad_s must have"),
        ("joint_position_rad", np.array([0.1, np.nan, 0, 0]), r"joint_position_rad has non-fin"),
        ("joint_velocity_rad_s", np.array([0, 0, np.inf, 0]), r"joint_velocity_rad_s has non-f"),
        ("imu_orientation_wxyz", np.array([np.nan, 0, 0, 1.0]), r"imu_orientation_wxyz has non"),
        ("imu_angular_velocity_rad_s", np.array([0, -np.inf, 0]), r"imu_angular_velocity_rad_s h"),
        ("imu_orientation_wxyz", np.array([1.01, 0, 0, 0]), r"not a unit quaternion: norm 1.01"),
        ("imu_orientation_wxyz", np.zeros(4), r"not a unit quaternion: norm 0"),
        ("joint_position_rad", ["a", "b", "c", "d"], r"joint_position_rad is not a numeric"),
        ("stance", "middle", r"unknown stance 'middle' \(known: left, right\)"),
    ],
)
def test_bad_inputs_raise_naming_the_problem_and_leave_the_state(
    field: str, value: object, message: str
) -> None:
    odometry = rabbit_odometry()
    inputs = good_inputs()
    q0, _ = odometry.estimate(**inputs)
    with pytest.raises(HilError, match=message):
        odometry.estimate(**{**inputs, field: value})
    q1, _ = odometry.estimate(**inputs)
    np.testing.assert_allclose(q1, q0, rtol=0, atol=EXACT)
    assert odometry.stance == "left"


def test_nearly_unit_quaternion_is_normalized() -> None:
    inputs = good_inputs()
    exact, _ = rabbit_odometry().estimate(**inputs)
    scaled = {**inputs, "imu_orientation_wxyz": 1.0005 * inputs["imu_orientation_wxyz"]}
    np.testing.assert_allclose(
        rabbit_odometry().estimate(**scaled)[0],
        exact,
        rtol=0,
        atol=EXACT,
    )


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"imu_frame": "nose"}, r"no frame 'nose'"),
        ({"foot_frames": {"left": "left_foot", "right": "right_hand"}}, r"no frame 'right_hand'"),
        ({"foot_frames": {}}, r"at least one foot frame"),
        ({"ground_height_m": float("nan")}, r"ground_height_m must be finite"),
    ],
)
def test_bad_configuration_raises(kwargs: dict[str, Any], message: str) -> None:
    arguments: dict[str, Any] = {
        "imu_frame": TORSO_FRAME,
        "foot_frames": FEET,
        "ground_height_m": GROUND_HEIGHT_M,
        **kwargs,
    }
    with pytest.raises(ConfigError, match=message):
        LegOdometry(RobotModel(RABBIT), **arguments)


def test_fixed_base_model_has_no_base_to_estimate() -> None:
    with pytest.raises(ConfigError, match=r"joint 1 \('left_hip'\) is actuated"):
        LegOdometry(RobotModel(RABBIT, fix_base=True), TORSO_FRAME, FEET, GROUND_HEIGHT_M)


@pytest.mark.parametrize(
    "zero_rows", [[], [0, 2], [0, 1, 2]], ids=["full", "planar rows", "rank deficient"]
)
def test_least_squares_is_lstsq(zero_rows: list[int]) -> None:
    """The fast QR path and the SVD fallback give np.linalg.lstsq's (minimum-norm) solution."""
    rng = np.random.default_rng(3)
    system = rng.normal(size=(6, 3))
    system[zero_rows] = 0.0
    if len(zero_rows) == 3:
        system[:, 2] = system[:, 0] + system[:, 1]  # rank 2
    right_side = rng.normal(size=6)
    expected = np.linalg.lstsq(system, right_side, rcond=None)[0]
    np.testing.assert_allclose(least_squares(system, right_side), expected, rtol=0, atol=1e-12)
    wide = rng.normal(size=(3, 6))
    np.testing.assert_allclose(
        least_squares(wide, right_side[:3]),
        np.linalg.lstsq(wide, right_side[:3], rcond=None)[0],
        rtol=0,
        atol=1e-12,
    )
