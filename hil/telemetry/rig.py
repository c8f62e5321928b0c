"""The rig's telemetry: its drivers, the simulator's ground truth (and configuration), its
events."""

import mujoco
import numpy as np

from controller.outputs import pitch_rad
from hil.bus.ports import BusPort
from hil.rig.emulator import Rig
from hil.telemetry.nodes import NodeTelemetry
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import DRIVERS, EVENTS, GROUND_TRUTH, TRUE_CONFIGURATION


class RigTelemetry(NodeTelemetry):
    def __init__(self, publisher: TelemetryPublisher, rig: Rig) -> None:
        self.publisher = publisher
        self.rig = rig
        self._held = True
        self._timeouts = 0
        self._fell = False

    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None:
        rig, publish = self.rig, self.publisher.publish
        drivers = rig.drivers
        temperature = (
            rig.thermal.temperature_c if rig.thermal is not None else np.full(len(drivers), 25.0)
        )
        publish(
            DRIVERS.name,
            time_s,
            {
                "torque_applied_nm": rig.applied_torque_nm,
                "temperature_c": temperature,
                "active": [int(d.active) for d in drivers],
                "clipped": [d.counters.clipped for d in drivers],
                "timeouts": [d.counters.timeouts for d in drivers],
                "faults": [d.counters.faults for d in drivers],
            },
        )
        measured = rig.measured
        rotation = np.empty(9)
        mujoco.mju_quat2Mat(rotation, measured.imu_orientation_wxyz)
        publish(
            GROUND_TRUTH.name,
            rig.time_s,  # the state after this tick's step
            {
                "base_position_m": rig.plant.base_position_m,
                "com_position_m": rig.plant.com_position_m,
                "pitch_rad": pitch_rad(rotation.reshape(3, 3)),
                "foot_contact": measured.foot_contact.astype(np.uint8),
            },
        )
        publish(TRUE_CONFIGURATION.name, rig.time_s, {"q": rig.plant.configuration_q})
        self._events(time_s)

    def _events(self, time_s: float) -> None:
        rig, publish = self.rig, self.publisher.publish
        if self._held and not rig.plant.held:
            publish(EVENTS.name, time_s, {"kind": "release", "detail": "harness released"})
        self._held = rig.plant.held
        timeouts = sum(d.counters.timeouts for d in rig.drivers)
        if timeouts > self._timeouts:
            detail = "; ".join(d.counters.last_error for d in rig.drivers if d.timed_out)
            publish(EVENTS.name, time_s, {"kind": "timeout", "detail": detail})
        self._timeouts = timeouts
        if rig.fall_reason and not self._fell:
            publish(EVENTS.name, time_s, {"kind": "fall", "detail": rig.fall_reason})
        self._fell = bool(rig.fall_reason)
