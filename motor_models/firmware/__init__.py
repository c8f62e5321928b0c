"""Emulated motor-driver firmware: pure state machines, one per protocol, one interface.

step(now_s, measured joint state, frames received) -> torque to apply + reply frames
"""

from motor_models.firmware.base import DriverCounters, DriverFirmware, DriverStep, JointMeasurement
from motor_models.firmware.mit import MitFirmware
from motor_models.firmware.odrive import OdriveFirmware
from motor_models.spec import MitProtocol, MotorSpec


def make_firmware(spec: MotorSpec, node_id: int, master_id: int = 0) -> DriverFirmware:
    """The emulated driver for a motor's protocol, listening on `node_id`."""
    if isinstance(spec.protocol, MitProtocol):
        return MitFirmware(spec, node_id, master_id)
    return OdriveFirmware(spec, node_id)


__all__ = [
    "DriverCounters",
    "DriverFirmware",
    "DriverStep",
    "JointMeasurement",
    "MitFirmware",
    "OdriveFirmware",
    "make_firmware",
]
