"""The one-tick state prediction against the MuJoCo plant it predicts."""

import numpy as np
import pytest

import configs
from controller.prediction import predict_state
from controller.walk_brain import WalkBrain
from controller.walk_run import WalkConfig
from hil.config.wiring import load_wiring
from hil.rig.plant import Plant
from hil.rig.scenario import standing_pose
from hil.robot.node import ControllerNode

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))
WALKING_TICKS = 1500
SETTLE_TICKS = 300


def test_the_predicted_state_is_the_plants_one_tick_later() -> None:
    """Walking at 0.5 m/s in the direct loop (steps and impacts included), each tick's state
    predicted with the torque then applied: its error against the plant's next state is a
    small fraction of the change over the tick (what an unpredicted command misses)."""
    description = WIRING.description
    config = WalkConfig(controller="tsc", hold_s=0.0)
    brain = WalkBrain(description, WIRING.joint_envelope(), config)
    plant = Plant(description, timestep_s=config.dt_s)
    plant.set_state(standing_pose(plant, pitch_rad=config.gait.torso_pitch_rad))
    contact_index = {s: description.contact_points.index(f) for s, f in description.feet.items()}
    velocity_ratio, position_ratio = [], []
    for k in range(WALKING_TICKS):
        truth = plant.ground_truth()
        terms = brain.robot.compute(truth.q, truth.v)
        measured = plant.measure()
        contact = {s: bool(measured.foot_contact[i]) for s, i in contact_index.items()}
        tau = brain.tick(k * config.dt_s, terms, measured.joint_velocity_rad_s, contact).torque_nm
        foot = description.feet[brain.stance]
        q_next, v_next = predict_state(brain.robot, terms, [foot], tau, config.dt_s)
        plant.apply_torques(tau)
        plant.step()
        after = plant.ground_truth()
        if k >= SETTLE_TICKS:
            velocity_ratio.append(
                np.linalg.norm(v_next - after.v) / np.linalg.norm(truth.v - after.v)
            )
            position_ratio.append(
                np.linalg.norm(q_next - after.q) / np.linalg.norm(truth.q - after.q)
            )
    assert brain.walker.planner.state is not None
    assert len(brain.walker.planner.state.events) >= 2  # it stepped, impacts included
    # seen: velocity median 0.002, p90 0.006; position median 0.006, p90 0.015
    assert np.median(velocity_ratio) < 0.02
    assert np.percentile(velocity_ratio, 90) < 0.05
    assert np.median(position_ratio) < 0.05
    assert np.percentile(position_ratio, 90) < 0.1


def test_the_hil_controller_predicts_and_the_direct_loop_has_nothing_to_predict() -> None:
    """The controller node's commands land one tick late; the direct loop's at once."""
    node = ControllerNode(WIRING, WalkConfig(), WIRING.buses[0])
    assert node.brain.command_latency_s == pytest.approx(0.001)
    assert node.brain.predicting
    assert not ControllerNode(WIRING, WalkConfig(predict_latency=False), "can0").brain.predicting
    direct = WalkBrain(WIRING.description, WIRING.joint_envelope(), WalkConfig())
    assert direct.command_latency_s == 0.0 and not direct.predicting
