"""The direct loop: walking controller ↔ MuJoCo plant, no bus, simulated time.

It is the reference the HIL path is compared against: the controller reads the plant's ground
truth (q, v) and contact switches directly. The run: the robot stands held by the gantry under
a joint PD for `hold_s`, is released and walks; the commanded speed ramps with the gait's
acceleration limit.
"""

from collections.abc import Callable

from controller.outputs import pitch_rad
from controller.robot_description import RobotDescription
from controller.walk_brain import WalkBrain
from controller.walk_run import WalkConfig, WalkLog
from hil.config.wiring import Wiring
from hil.rig.plant import Plant
from hil.rig.scenario import FALL_CHECK_TICKS, Scenario


def run_direct(
    description: RobotDescription,
    wiring: Wiring,
    config: WalkConfig,
    progress: Callable[[float], None] | None = None,
) -> WalkLog:
    """Simulate one run; `progress(fraction)` is called about every simulated second."""
    plant = Plant(description, timestep_s=config.dt_s)
    scenario = Scenario(plant, config)
    brain = WalkBrain(description, wiring.joint_envelope(), config)
    contact_index = {
        side: description.contact_points.index(frame) for side, frame in description.feet.items()
    }
    n_ticks = round(config.duration_s / config.dt_s)
    for k in range(n_ticks):
        t = k * config.dt_s
        truth = plant.ground_truth()
        measured = plant.measure()
        terms = brain.robot.compute(truth.q, truth.v)
        scenario.act(t, measured.foot_contact)
        contact = {side: bool(measured.foot_contact[i]) for side, i in contact_index.items()}
        tau = brain.tick(t, terms, measured.joint_velocity_rad_s, contact).torque_nm
        plant.apply_torques(tau)
        plant.step()
        if k % FALL_CHECK_TICKS == 0:
            pitch = pitch_rad(terms.frames[description.imu_frame].rotation)
            reason = scenario.fall(float(terms.com_position[2]), pitch)
            if reason:
                return brain.log(reason, t)
        if progress is not None and k % 1000 == 0:
            progress(k / n_ticks)
    return brain.log()
