"""What an emulated robot serves, as one JSON document: `hil rig --ready-file FILE` writes it
once every bus is open, for a controller in another process (or language) to wait for and
read. It holds everything `can.Bus(interface=..., channel=..., **kwargs)` needs per bus, and
per motor its bus, id, protocol and that protocol's ranges (MIT bytes are scaled by them)."""

import os
from typing import Any

from hil.bus.ports import BusConfig
from hil.config.experiment import Experiment
from hil.config.wiring import WiredJoint, Wiring
from motor_models.protocols.sensors import FOOT_CONTACT_ID, IMU_ORIENTATION_ID, IMU_RATE_ID
from motor_models.spec import MitProtocol

MIT_MASTER_ID = 0
"""The id MIT-mode drivers answer on (byte 0 of a reply names the driver)."""


def _motor(joint: WiredJoint) -> dict[str, Any]:
    protocol = joint.motor.protocol
    ranges = protocol.model_dump(exclude={"kind"})
    return {
        "bus": joint.bus,
        "can_id": joint.can_id,
        "protocol": protocol.kind,
        "motor": joint.motor.name,
        "direction": joint.direction,
        "zero_offset_rad": joint.zero_offset_rad,
        "reply_id": MIT_MASTER_ID if isinstance(protocol, MitProtocol) else None,
        "ranges": ranges,
    }


def ready_description(
    experiment: Experiment, bus: BusConfig, wiring: Wiring, run_id: str
) -> dict[str, Any]:
    """The document: buses, motors, sensors, telemetry endpoints, mode and tick."""
    gating = experiment.gating_joints(wiring)
    return {
        "run_id": run_id,
        "pid": os.getpid(),
        "mode": experiment.mode,
        "dt_s": experiment.walk.dt_s,
        "duration_s": experiment.walk.duration_s,
        "buses": bus.arguments(),
        "motors": {j.joint: _motor(j) for j in wiring.joints},
        "gating_motors": [wiring.joints[i].joint for i in gating],
        "sensors": {
            "bus": experiment.sensor_bus_of(wiring),
            "frames": {
                "IMU_Orientation": IMU_ORIENTATION_ID,
                "IMU_Rate": IMU_RATE_ID,
                "Foot_Contact": FOOT_CONTACT_ID,
            },
            "dbc": "motor_models/data/sensors.dbc (in the qp-hil package)",
        },
        "telemetry": {
            "listen": list(experiment.telemetry.listen.values())
            if experiment.telemetry.enabled
            else []
        },
    }
