"""What a run gives back: both nodes' reports and what went wrong, per node."""

from dataclasses import dataclass
from typing import TYPE_CHECKING

from hil.bus.ports import BusConfig
from hil.config.experiment import Experiment
from hil.runtime.node import NodeError
from hil.telemetry.recorder_process import RecordingSummary

if TYPE_CHECKING:
    from hil.rig.node import RigReport
    from hil.robot.report import ControllerReport


@dataclass
class HilResult:
    experiment: Experiment
    bus: BusConfig
    """The bus as resolved (channels, port)."""
    rig: "RigReport | None"
    controller: "ControllerReport | None"
    errors: dict[str, NodeError]
    """Per node (or "recorder"), what went wrong (empty when the run completed)."""
    wall_s: float
    interrupted: bool = False
    recording: RecordingSummary | None = None

    @property
    def fell(self) -> bool:
        return self.rig is not None and self.rig.fall_reason is not None

    @property
    def events(self) -> list[tuple[float, str]]:
        """The rig's fault events and the controller's, in time order."""
        rig = self.rig.events if self.rig is not None else []
        controller = self.controller.events if self.controller is not None else []
        return sorted([*rig, *controller])

    @property
    def stopped(self) -> bool:
        """The controller failed a joint and stopped the run (a controlled fall)."""
        return self.controller is not None and self.controller.failure is not None

    @property
    def ok(self) -> bool:
        return not self.errors and not self.fell and not self.interrupted and not self.stopped
