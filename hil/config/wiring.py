"""A robot's wiring: for each actuated joint, its motor, CAN bus, CAN id, direction and zero.

    robot: robot.yaml                       # the description it wires (relative path)
    joints:
      left_hip: {motor: RABBIT-HD50, bus: can0, can_id: 1, direction: 1, zero_offset_rad: 0.0}
      right_knee: {calibration: cal/right_knee.yaml, bus: can1, can_id: 4, direction: -1}

Exactly one of `motor` (a catalog name) or `calibration` (a motor-spec file, relative to this
file) per joint. Joint and motor coordinates: `motor_models.joint_frame`.

Validated at load against the robot description: unknown joints, actuated joints left
unwired, duplicate ids on one bus and unknown motors are errors that name the joint.
"""

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, Field, model_validator

from controller.robot_description import RobotDescription, load_robot_description
from motor_models.catalog import Catalog, default_catalog
from motor_models.config_io import STRICT, load_model
from motor_models.envelope import TorqueEnvelope
from motor_models.errors import ConfigError, HilError
from motor_models.joint_frame import joint_envelope
from motor_models.protocols.odrive import NODE_ID_MAX
from motor_models.spec import MotorSpec, OdriveProtocol, load_motor_spec


class JointWiring(BaseModel):
    model_config = STRICT

    motor: str | None = None
    calibration: Path | None = None
    bus: str = Field(min_length=1)
    can_id: int = Field(ge=1, le=0x7FF)
    direction: Literal[1, -1] = 1
    zero_offset_rad: float = Field(0.0, ge=-math.pi, le=math.pi)
    """θ_motor at θ_joint = 0, within ±π (`motor_models.joint_frame`)."""

    @model_validator(mode="after")
    def _one_motor_source(self) -> "JointWiring":
        if (self.motor is None) == (self.calibration is None):
            raise ValueError("give exactly one of motor (catalog name) or calibration (file)")
        return self


class WiringFile(BaseModel):
    model_config = STRICT

    robot: Path
    joints: dict[str, JointWiring] = Field(min_length=1)


@dataclass(frozen=True, slots=True)
class WiredJoint:
    joint: str
    motor: MotorSpec
    bus: str
    can_id: int
    direction: int
    zero_offset_rad: float


@dataclass(frozen=True, slots=True)
class Wiring:
    """The validated wiring, joints in the description's actuated order."""

    description: RobotDescription
    joints: tuple[WiredJoint, ...]

    @property
    def buses(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(j.bus for j in self.joints))

    @property
    def motors(self) -> tuple[MotorSpec, ...]:
        return tuple(j.motor for j in self.joints)

    def joint_envelope(self) -> TorqueEnvelope:
        """The motors' torque-speed envelopes in joint coordinates, actuated order."""
        return joint_envelope((j, j.motor.envelope) for j in self.joints)

    def with_peak_torque(self, peak_nm: float) -> "Wiring":
        """Every joint's actuator with `peak_nm` peak torque (`MotorSpec.with_peak_torque`)."""
        joints = tuple(replace(j, motor=j.motor.with_peak_torque(peak_nm)) for j in self.joints)
        return replace(self, joints=joints)


def load_wiring(path: Path, catalog: Catalog | None = None) -> Wiring:
    """Load a wiring file and the robot description it names; validate one against the other."""
    document = load_model(WiringFile, path)
    robot_path = document.robot if document.robot.is_absolute() else path.parent / document.robot
    description = load_robot_description(robot_path)
    return validate_wiring(document, description, catalog or default_catalog(), path)


def validate_wiring(
    document: WiringFile, description: RobotDescription, catalog: Catalog, path: Path
) -> Wiring:
    problems: list[str] = []
    actuated = description.actuated_joints
    for joint in document.joints:
        if joint not in actuated:
            problems.append(
                f"joint {joint!r} is not an actuated joint of {description.name} "
                f"(actuated: {', '.join(actuated)})"
            )
    for joint in actuated:
        if joint not in document.joints:
            problems.append(f"actuated joint {joint!r} has no wiring entry")
    seen: dict[tuple[str, int], str] = {}
    for joint, entry in document.joints.items():
        key = (entry.bus, entry.can_id)
        if key in seen:
            problems.append(
                f"joints {seen[key]!r} and {joint!r} share CAN id {entry.can_id} "
                f"on bus {entry.bus!r}"
            )
        seen.setdefault(key, joint)
    wired = []
    for joint in (j for j in actuated if j in document.joints):
        entry = document.joints[joint]
        try:
            motor = _motor(entry, catalog, path.parent)
        except HilError as exc:
            problems.append(f"joint {joint!r}: {exc}")
            continue
        if isinstance(motor.protocol, OdriveProtocol) and entry.can_id > NODE_ID_MAX:
            problems.append(f"joint {joint!r}: ODrive node id {entry.can_id} > {NODE_ID_MAX}")
        wired.append(
            WiredJoint(
                joint, motor, entry.bus, entry.can_id, entry.direction, entry.zero_offset_rad
            )
        )
    if problems:
        raise ConfigError("\n".join(f"{path}: {p}" for p in problems))
    return Wiring(description, tuple(wired))


def _motor(entry: JointWiring, catalog: Catalog, base: Path) -> MotorSpec:
    if entry.motor is not None:
        return catalog[entry.motor]
    assert entry.calibration is not None
    path = entry.calibration if entry.calibration.is_absolute() else base / entry.calibration
    return load_motor_spec(path)
