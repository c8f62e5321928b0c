"""Build the MuJoCo model of a robot from its description (the same file Pinocchio reads).

MJCF is compiled as it is: the description's scene when it names one (the robot's world: it
includes the model file and adds the ground), else the model file alone. URDF goes through
MjSpec: meshes under `package://` of example-robot-data are resolved, visuals are discarded,
fixed links are kept as bodies (so foot frames survive), a free joint named `root_joint`
(Pinocchio's name for the free flyer) is added when the description asks, and one torque
actuator per actuated joint.
"""

import re

import mujoco

from controller.robot_description import RobotDescription, example_robot_data_root
from motor_models.errors import ConfigError

_URDF_COMPILER = (
    '<mujoco><compiler discardvisual="true" fusestatic="false" strippath="false"/></mujoco>'
)
FREE_JOINT_NAME = "root_joint"


def _urdf_spec(description: RobotDescription) -> mujoco.MjSpec:
    text = description.model.read_text(encoding="utf-8")
    if "package://example-robot-data/robots" in text:
        text = text.replace("package://example-robot-data/robots", str(example_robot_data_root()))
    text = re.sub(r"(<robot\b[^>]*>)", r"\1" + _URDF_COMPILER, text, count=1)
    spec = mujoco.MjSpec.from_string(text)
    if description.add_free_flyer:
        spec.worldbody.first_body().add_freejoint(name=FREE_JOINT_NAME)
    for joint in description.actuated_joints:
        spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    return spec


def build_mujoco_model(description: RobotDescription) -> mujoco.MjModel:
    """Compile the robot's model (its scene, if any); errors name the file."""
    path = description.scene or description.model
    try:
        if description.model_format == "urdf":
            return _urdf_spec(description).compile()
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise ConfigError(f"{path}: MuJoCo cannot load the model: {exc}") from exc
