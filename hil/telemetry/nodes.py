"""What each node publishes after its tick (`controller` and `rig` beside this module): the
controller its measurements, commands, QP, gait and estimate (and its buses at 10 Hz); the rig
its drivers and the simulator's ground truth; both their events. Only reads node state; the tick
never waits on a subscriber (see `publisher`)."""

from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import (
    BUSES,
    CONTROLLER,
    DRIVERS,
    ESTIMATE,
    EVENTS,
    GAIT,
    GROUND_TRUTH,
    JOINTS,
    TRUE_CONFIGURATION,
    MessageType,
)

CONTROLLER_TYPES: tuple[MessageType, ...] = (JOINTS, CONTROLLER, GAIT, ESTIMATE, BUSES, EVENTS)
RIG_TYPES: tuple[MessageType, ...] = (DRIVERS, GROUND_TRUTH, TRUE_CONFIGURATION, EVENTS)


class NodeTelemetry:
    publisher: TelemetryPublisher

    def wait_for_subscribers(self, timeout_s: float) -> None:
        self.publisher.wait_for_subscribers(timeout_s)

    def close(self) -> None:
        self.publisher.close()
