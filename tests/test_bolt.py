"""ODRI Bolt, the 3D biped: its model file against example-robot-data's URDF, the lateral
H-LIP, its walking defaults, and walking in the direct loop and over the HIL path."""

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from frame_log import command_excess_nm

import configs
from controller.gait import SPATIAL_OUTPUT_NAMES, GaitParams
from controller.hlip import Hlip, stepping_law
from controller.outputs import FrameYaw
from controller.robot_description import example_robot_data_root, load_robot_description
from controller.robot_model import RobotModel
from controller.settings import TscSettings
from controller.trajectories import constant
from controller.tsc_qp import TscQp
from controller.walk_run import Push, WalkConfig, WalkLog
from controller.walking import walking_outputs
from hil.cli.options import load_with_options
from hil.cli.run_json import run_document
from hil.config.experiment import Experiment, load_experiment, with_walk_defaults
from hil.config.wiring import load_wiring
from hil.rig.direct import run_direct
from hil.rig.plant import Plant
from hil.rig.scenario import held_pose
from hil.runtime.launch import HilSession
from motor_models.errors import ConfigError

BOLT = configs.path("robots/bolt")
WIRING = load_wiring(BOLT / "wiring.yaml")
EXPERIMENT = configs.path("experiments/bolt_walk.yaml")


def _urdf_model() -> pin.Model:
    urdf = example_robot_data_root() / "bolt_description/robots/bolt.urdf"
    return pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())


def test_the_model_file_is_example_robot_datas_bolt() -> None:
    """Pinocchio reads robot.xml (MJCF) and the URDF it was written from: at random
    configurations and velocities the mass matrices (less the actuators' armature), the bias
    forces, the COM and the feet agree to 1e-9."""
    mjcf = RobotModel(load_robot_description(BOLT / "robot.yaml")).model
    urdf = _urdf_model()
    assert [mjcf.names[i] for i in range(2, mjcf.njoints)] == list(urdf.names)[2:]
    assert sum(i.mass for i in mjcf.inertias) == pytest.approx(1.25387789, abs=1e-9)
    armature = np.diag(mjcf.armature)
    np.testing.assert_allclose(mjcf.armature[6:], 9.0**2 * 1.0e-5)  # the catalog's rotor
    data_mjcf, data_urdf = mjcf.createData(), urdf.createData()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = pin.randomConfiguration(urdf, -np.ones(urdf.nq), np.ones(urdf.nq))
        v = rng.standard_normal(urdf.nv)
        mass_mjcf = pin.crba(mjcf, data_mjcf, q) - armature
        mass_urdf = pin.crba(urdf, data_urdf, q)
        np.testing.assert_allclose(np.triu(mass_mjcf), np.triu(mass_urdf), atol=1e-9)
        np.testing.assert_allclose(
            pin.nonLinearEffects(mjcf, data_mjcf, q, v),
            pin.nonLinearEffects(urdf, data_urdf, q, v),
            atol=1e-9,
        )
        np.testing.assert_allclose(
            pin.centerOfMass(mjcf, data_mjcf, q), pin.centerOfMass(urdf, data_urdf, q), atol=1e-9
        )
        pin.framesForwardKinematics(mjcf, data_mjcf, q)
        pin.framesForwardKinematics(urdf, data_urdf, q)
        for foot in ("FL_FOOT", "FR_FOOT"):
            ours = data_mjcf.oMf[mjcf.getFrameId(foot, pin.FrameType.OP_FRAME)].translation
            theirs = data_urdf.oMf[urdf.getFrameId(foot, pin.FrameType.BODY)].translation
            np.testing.assert_allclose(ours, theirs, atol=1e-9)


def test_the_held_pose_stands_on_both_feet() -> None:
    plant = Plant(WIRING.description)
    plant.set_state(held_pose(plant))
    feet = [plant.contact_point_position(f) for f in ("FL_FOOT", "FR_FOOT")]
    assert [f[2] for f in feet] == pytest.approx([0.016 - 1e-5] * 2, abs=1e-6)
    assert [f[1] for f in feet] == pytest.approx([0.05, -0.05], abs=1e-3)
    assert [f[0] for f in feet] == pytest.approx([plant.com_position_m[0]] * 2, abs=1e-3)
    assert plant.com_position_m[2] == pytest.approx(0.31, abs=0.01)


def test_a_standing_pose_must_name_every_actuated_joint(tmp_path: Path) -> None:
    text = (BOLT / "robot.yaml").read_text().replace("FR_KFE: -1.4678", "FR_KNEE: -1.4678")
    for name in ("robot.xml", "scene.xml", "walk.yaml"):
        (tmp_path / name).write_bytes((BOLT / name).read_bytes())
    (tmp_path / "robot.yaml").write_text(text)
    with pytest.raises(ConfigError, match=r"missing \['FR_KFE'\], unknown \['FR_KNEE'\]"):
        load_robot_description(tmp_path / "robot.yaml")


def _copy_bolt(folder: Path) -> Path:
    for name in ("robot.xml", "scene.xml", "robot.yaml", "walk.yaml", "wiring.yaml"):
        (folder / name).write_bytes((BOLT / name).read_bytes())
    return folder


def test_a_missing_or_malformed_walk_defaults_file_is_named(tmp_path: Path) -> None:
    folder = _copy_bolt(tmp_path)
    (folder / "walk.yaml").write_text("- 1\n- 2\n")
    experiment = {"wiring": str(folder / "wiring.yaml")}
    with pytest.raises(ConfigError, match=r"walk\.yaml: expected the keys of a walk section"):
        with_walk_defaults(experiment)
    (folder / "walk.yaml").unlink()
    with pytest.raises(ConfigError, match=r"walk: walk defaults file .*walk\.yaml does not exist"):
        load_robot_description(folder / "robot.yaml")


@pytest.mark.parametrize("left_stance", [True, False])
@pytest.mark.parametrize("velocity_m_s", [0.0, 0.15, -0.1])
def test_the_lateral_orbit_is_period_two(left_stance: bool, velocity_m_s: float) -> None:
    """This stance's pre-impact state, through its step u_a and the next stance's u_b, comes
    back to itself; the two steps advance 2 v T."""
    hlip = Hlip(0.30, 0.25)
    u_a, p_a, v_a = hlip.orbit_p2(velocity_m_s, 0.12, left_stance)
    u_b, p_b, v_b = hlip.orbit_p2(velocity_m_s, 0.12, not left_stance)
    assert hlip.predict(p_a - u_a, v_a, 0.25) == pytest.approx((p_b, v_b), abs=1e-12)
    assert hlip.predict(p_b - u_b, v_b, 0.25) == pytest.approx((p_a, v_a), abs=1e-12)
    assert u_a + u_b == pytest.approx(2 * velocity_m_s * 0.25)
    assert (u_a < 0) == left_stance  # the right foot lands to the right of the left


def test_the_deadbeat_lateral_law_returns_the_lip_to_its_orbit_in_two_steps() -> None:
    hlip = Hlip(0.30, 0.25)
    p, v, left = -0.10, 0.05, True  # off the orbit: the torso far from the stance foot
    for _ in range(2):
        u = stepping_law(hlip.orbit_p2(0.0, 0.12, left), p, v, hlip.gain)
        p, v = hlip.predict(p - u, v, 0.25)
        left = not left
    _, p_star, v_star = hlip.orbit_p2(0.0, 0.12, left)
    assert (p, v) == pytest.approx((p_star, v_star), abs=1e-12)


def test_lateral_widths_out_of_order_are_refused() -> None:
    with pytest.raises(ValueError, match="min_step_width_m <= step_width_m <= max_step_width_m"):
        GaitParams.model_validate({"lateral": {"step_width_m": 0.3, "max_step_width_m": 0.2}})


def test_the_robots_walking_defaults_sit_under_the_experiment_and_the_options() -> None:
    experiment = load_experiment(EXPERIMENT)
    walk = experiment.walk
    assert walk.gait.lateral is not None and walk.gait.output_names == SPATIAL_OUTPUT_NAMES
    assert walk.standby_kp_nm_per_rad == 5.0 and walk.duration_s == 20  # robot's, file's
    options = load_with_options(
        EXPERIMENT, None, None, (), None, None, None, {"speed_m_s": 0.1}, "t"
    )
    assert options.walk.speed_m_s == 0.1 and options.walk.gait == walk.gait
    rewired = load_with_options(None, BOLT / "wiring.yaml", None, (), None, None, None, {}, "t")
    assert rewired.walk.gait == walk.gait  # --wiring alone brings the robot's defaults
    assert Experiment().walk == WalkConfig()  # the planar walker has none: the code's


def _walk(**update: object) -> WalkConfig:
    return load_experiment(EXPERIMENT).walk.model_copy(update={"duration_s": 6.0, **update})


@pytest.mark.parametrize("controller", ["tsc", "clf"])
@pytest.mark.parametrize("speed_m_s", [0.0, 0.4, -0.2])
def test_bolt_walks_in_the_direct_loop(controller: str, speed_m_s: float) -> None:
    log = run_direct(WIRING.description, WIRING, _walk(controller=controller, speed_m_s=speed_m_s))
    assert log.fall_reason is None and len(log.events) >= 20
    assert log.mean_speed_m_s() == pytest.approx(speed_m_s, abs=0.04)
    # no yaw joint: the heading wanders within ~20° (the heading task), the path with it
    assert abs(log.mean_lateral_speed_m_s()) < 0.1 and log.heading_deg()[1] < 25.0
    assert log.torque_violation_nm() == 0.0 and log.qp_success.all()
    assert max(log.tracking_rms().values()) < 0.01


def _retuned(
    walk: WalkConfig,
    gait: Mapping[str, object] | None = None,
    lateral: Mapping[str, object] | None = None,
) -> WalkConfig:
    """`walk` with `gait` and `lateral` settings changed from Bolt's."""
    assert walk.gait.lateral is not None
    sideways = walk.gait.lateral.model_copy(update=dict(lateral or {}))
    settings = walk.gait.model_copy(update={**(gait or {}), "lateral": sideways})
    return walk.model_copy(update={"gait": settings})


def _sideways(controller: str, speed_m_s: float, **lateral: object) -> WalkLog:
    """12 s of the lateral orbit at `speed_m_s`, `lateral` settings changed from Bolt's: the
    steering against the heading's rate turns the path forward for a second or two after the
    start, and the heading's largest turn comes 4-8 s in (docs/robots.md)."""
    walk = _walk(controller=controller, speed_m_s=0.0, lateral_speed_m_s=speed_m_s, duration_s=12.0)
    return run_direct(WIRING.description, WIRING, _retuned(walk, lateral=lateral))


@pytest.mark.parametrize("controller", ["tsc", "clf"])
@pytest.mark.parametrize("speed_m_s", [0.15, -0.15])
def test_bolt_steps_sideways_on_command_holding_its_heading(
    controller: str, speed_m_s: float
) -> None:
    """The robot moves to the side it is told, its heading within 10° (the heading task's
    feed-forward against the turn toward where it walks)."""
    log = _sideways(controller, speed_m_s)
    assert log.fall_reason is None
    assert 0.08 < np.sign(speed_m_s) * log.mean_lateral_speed_m_s() < 0.2
    assert abs(log.mean_speed_m_s()) < 0.05 and log.heading_deg()[1] < 10.0


def test_walking_sideways_turns_bolt_without_the_heading_feedforward() -> None:
    """The same walk without it turns toward where it walks, past 15° (18.5° in 12 s)."""
    log = _sideways("tsc", 0.15, heading_feedforward_rad_s2_per_m_s=0.0)
    assert log.fall_reason is None and log.heading_deg()[1] > 15.0


def _push(
    controller: str,
    force_n: float = 0.0,
    lateral_force_n: float = 0.0,
    gait: Mapping[str, object] | None = None,
    lateral: Mapping[str, object] | None = None,
) -> WalkLog:
    """Stepping in place for 20 s, a push of 0.1 s at mid-step after 3 s: judged 17 s after it
    (in 8 s the CLF-QP could still be walking after 8 N from behind that felled it at 9.5 s);
    `gait`, `lateral`: settings changed from Bolt's."""
    push = Push(
        time_s=3.0, phase=0.5, force_n=force_n, lateral_force_n=lateral_force_n, duration_s=0.1
    )
    walk = _walk(controller=controller, speed_m_s=0.0, duration_s=20.0, pushes=[push])
    return run_direct(WIRING.description, WIRING, _retuned(walk, gait, lateral))


@pytest.mark.parametrize("controller", ["tsc", "clf"])
@pytest.mark.parametrize("force_n", [3.0, -3.0])
def test_bolt_recovers_a_side_push_at_mid_step(controller: str, force_n: float) -> None:
    """A quarter of its weight from either side: half the time the swing foot cannot catch it
    without crossing the stance foot, and lands early so the other one can (step-time
    adaptation, `clamped_step_remaining_s`)."""
    log = _push(controller, lateral_force_n=force_n)
    assert log.fall_reason is None
    late = log.time_s > 15.0
    assert abs(np.mean(log.com_velocity_y_m_s[late])) < 0.1


def test_a_side_push_fells_bolt_without_the_step_time_adaptation() -> None:
    """The same push, the adaptation off: the step under way runs its full 0.25 s (the
    divergence grows 4.2× over a step) and the catch comes too late."""
    log = _push("tsc", lateral_force_n=3.0, lateral={"clamped_step_remaining_s": None})
    assert log.fall_reason is not None


@pytest.mark.parametrize(
    ("controller", "force_n"), [("tsc", 8.0), ("tsc", -8.0), ("clf", 5.5), ("clf", -7.0)]
)
def test_bolt_recovers_a_sagittal_push_of_about_half_its_weight_at_mid_step(
    controller: str, force_n: float
) -> None:
    """0.45-0.65 W for 0.1 s: the sagittal law then asks for more than the 0.25 m step, and the
    step under way is hurried (`GaitParams.clamped_step_remaining_s`). The CLF-QP's edge from
    behind is ragged: over 20 s it recovered 5-6.5 and 7.5 N but fell to 7.0 N at 10.2 s,
    after the push had turned it 103°; from in front 5-7.5 N, turning it 5° (2026-12-24)."""
    log = _push(controller, force_n=force_n)
    assert log.fall_reason is None
    late = log.time_s > 15.0
    assert abs(np.mean(log.com_velocity_x_m_s[late])) < 0.1


@pytest.mark.parametrize(("controller", "force_n"), [("tsc", 8.0), ("clf", -7.0)])
def test_a_sagittal_push_fells_bolt_without_the_sagittal_step_time_adaptation(
    controller: str, force_n: float
) -> None:
    """The same push, the adaptation off (the CLF-QP recovers 5-6 N from behind without it)."""
    log = _push(controller, force_n=force_n, gait={"clamped_step_remaining_s": None})
    assert log.fall_reason is not None


def test_a_hurried_step_keeps_its_phase_continuous() -> None:
    """The hurried step's phase runs on from where it was, only faster: each tick it advances
    by at most a 0.1 s remainder's 1 ms share, or restarts from 0 at a touchdown."""
    log = _push("tsc", lateral_force_n=3.0)
    step = np.diff(log.phase)
    restart = log.phase[1:] < 0.02
    nominal = np.diff(log.time_s) / _walk().gait.step_duration_s
    assert np.all(restart | ((step > 0) & (step <= 0.01 + 1e-9)))
    assert np.any(~restart & (step > 1.5 * nominal))  # a step was hurried after the push


def test_the_heading_task_turns_the_qp_toward_its_heading() -> None:
    """At Bolt's held pose on its left foot, yawing at 0.5 rad/s: the QP's predicted yaw
    acceleration moves toward the task's −k_d ψ̇ as the task's weight grows."""
    description = WIRING.description
    robot = RobotModel(description)
    plant = Plant(description)
    plant.set_state(held_pose(plant))
    q = plant.configuration_q.copy()
    v = np.zeros(robot.nv)
    v[5] = 0.5  # the free flyer's yaw rate (local frame; upright, the same as world z)
    terms = robot.compute(q, v)
    feet = description.feet
    outputs = walking_outputs(feet["left"], feet["right"], description.imu_frame, spatial=True)
    heading = FrameYaw(description.imu_frame, name="heading")
    desired = {o.name: constant(o.evaluate(terms).value) for o in outputs}
    desired["heading"] = constant([0.0])
    yaw_accel = []
    for weight in (0.0, 1.0, 100.0):
        settings = TscSettings(
            contact_axes="xyz", kp2=100.0, kd2=20.0, output_weights=1.0, heading_weight=weight
        )
        qp = TscQp(robot, [], outputs, WIRING.joint_envelope(), settings, heading=heading)
        result = qp.compute(terms, desired, [feet["left"]])
        assert result.diagnostics.success
        yaw = heading.evaluate(terms)
        dynamics = result.task.dynamics
        qdd = dynamics.accel_matrix @ result.torque_nm + dynamics.accel_offset
        yaw_accel.append(float(yaw.jacobian[0] @ qdd + yaw.drift[0]))
    target = -settings.heading_kd * 0.5
    errors = [abs(a - target) for a in yaw_accel]
    assert errors[0] > errors[1] > errors[2]


def test_bolt_walks_over_the_hil_path(tmp_path: Path) -> None:
    """Both buses, six MIT-mode drivers; and an independent check of the candump log: each
    torque command against the envelope at the speed of the reply that answered it."""
    experiment = load_experiment(EXPERIMENT)
    walk = experiment.walk.model_copy(update={"duration_s": 5.0})
    can_log = tmp_path / "bolt.log"
    result = HilSession(experiment.model_copy(update={"walk": walk}), can_log=str(can_log)).run()
    assert result.ok and not result.fell and result.controller is not None
    log, rig = result.controller.walk, result.rig
    assert rig is not None and len(log.events) >= 16
    assert log.mean_speed_m_s() == pytest.approx(0.4, abs=0.04)
    assert all(d.counters.clipped == 0 and d.counters.malformed == 0 for d in rig.drivers)
    document = run_document(result, "bolt")
    assert document["rms_swing_foot_y"] < 0.01 and abs(document["mean_lateral_speed_m_s"]) < 0.1
    assert document["heading_max_deg"] < 25.0
    excess = command_excess_nm(can_log, WIRING)
    assert excess.size >= 6 * 4_500
    assert excess.max() <= 3e-3  # two steps of the 12-bit torque field over ±3 N·m
    truth = np.degrees(rig.base_yaw_rad[-1] - rig.base_yaw_rad[0])
    assert np.degrees(log.heading_rad[-1] - log.heading_rad[0]) == pytest.approx(truth, abs=0.1)
