"""Joint and motor coordinates of one wired actuator, written once for positions, speeds,
torques and torque-speed envelopes:

    θ_motor = d·θ_joint + zero_offset_rad      ω_motor = d·ω_joint      τ_joint = d·τ_motor

with d = ±1 the wiring's direction. A joint wired with d = −1 sees its motor's positive
quadrants as its negative ones, so its envelope is the motor's mirrored.
"""

from collections.abc import Iterable
from typing import Protocol

from motor_models.envelope import EnvelopeParams, TorqueEnvelope


class JointFrame(Protocol):
    """What the conversion needs of a wired joint (`hil.config.wiring.WiredJoint`)."""

    @property
    def direction(self) -> int: ...
    @property
    def zero_offset_rad(self) -> float: ...


def motor_position_rad(frame: JointFrame, joint_position_rad: float) -> float:
    return frame.direction * joint_position_rad + frame.zero_offset_rad


def joint_position_rad(frame: JointFrame, motor_position_rad: float) -> float:
    return frame.direction * (motor_position_rad - frame.zero_offset_rad)


def motor_velocity_rad_s(frame: JointFrame, joint_velocity_rad_s: float) -> float:
    return frame.direction * joint_velocity_rad_s


def joint_velocity_rad_s(frame: JointFrame, motor_velocity_rad_s: float) -> float:
    return frame.direction * motor_velocity_rad_s


def motor_torque_nm(frame: JointFrame, joint_torque_nm: float) -> float:
    return frame.direction * joint_torque_nm


def motor_torque_bounds_nm(
    frame: JointFrame, joint_bounds_nm: tuple[float, float]
) -> tuple[float, float]:
    """Joint torque bounds [lower, upper] on the motor's side (swapped and negated for d = −1)."""
    lower, upper = joint_bounds_nm
    return (lower, upper) if frame.direction > 0 else (-upper, -lower)


def joint_torque_nm(frame: JointFrame, motor_torque_nm: float) -> float:
    return frame.direction * motor_torque_nm


def joint_envelope_params(frame: JointFrame, motor: EnvelopeParams) -> EnvelopeParams:
    """The motor's envelope at the joint: positive and negative quadrants swap when d = −1."""
    if frame.direction > 0:
        return motor
    return EnvelopeParams(
        positive=motor.negative_or_mirror,
        negative=motor.positive,
        continuous_torque_nm=motor.continuous_torque_nm,
    )


def joint_envelope(joints: Iterable[tuple[JointFrame, EnvelopeParams]]) -> TorqueEnvelope:
    """The envelopes of several joints, vectorized, each in its joint's frame."""
    return TorqueEnvelope([joint_envelope_params(frame, motor) for frame, motor in joints])
