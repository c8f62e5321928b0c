"""The controller node in a run: built from an experiment onto its ports, and its report."""

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

from controller.walk_run import WalkLog
from hil.bus.can_log import CanLog
from hil.bus.ports import BusPort
from hil.bus.timing.load import BusLoad
from hil.config.experiment import Experiment
from hil.robot.node import ControllerNode, TickTiming
from hil.runtime.loop import NodeLoop
from hil.runtime.node import LoopStats, NodeError, StopFlag
from hil.telemetry.controller import ControllerTelemetry
from hil.telemetry.nodes import CONTROLLER_TYPES
from hil.telemetry.publisher import node_publisher


@dataclass
class ControllerReport:
    ticks: int
    walk: WalkLog
    timing: TickTiming
    """Per computed tick: estimation, planning, QP (ticks that solved one), their sum."""
    counters: dict[str, object]
    stats: LoopStats
    ports: dict[str, dict[str, int]]
    can_log_frames: int
    link: dict[str, float]
    """`LinkCounters`: missed replies, oldest measurement used, re-enabled drivers."""
    failure: str | None
    failure_s: float | None
    events: list[tuple[float, str]]
    buses: dict[str, BusLoad]
    """Timed buses only: load and losses per bus, as this node's model of the bus saw them."""
    error: NodeError | None = None


def controller_loop(
    experiment: Experiment,
    ports: dict[str, BusPort],
    stop: StopFlag,
    beat: Callable[[int], None] | None,
    run_id: str,
    can_log: str | None,
) -> NodeLoop:
    """The controller node of an experiment on its ports, with its CAN log and telemetry."""
    wiring = experiment.load_wiring()
    node = ControllerNode(
        wiring,
        experiment.walk,
        experiment.sensor_bus_of(wiring),
        experiment.stale_limit_s,
    )
    log = CanLog(Path(can_log)) if can_log else None
    publisher = node_publisher(experiment, wiring, "controller", CONTROLLER_TYPES, run_id)
    telemetry = ControllerTelemetry(publisher, node) if publisher is not None else None
    return NodeLoop(node, ports, stop, log, beat, telemetry)


def controller_report(loop: NodeLoop) -> ControllerReport:
    node = loop.node
    assert isinstance(node, ControllerNode)
    return ControllerReport(
        ticks=loop.ticks,
        walk=node.brain.log(),
        timing=node.timing,
        counters=asdict(node.counters),
        stats=loop.stats,
        ports=loop.port_counters(),
        can_log_frames=loop.log.frames if loop.log is not None else 0,
        link=asdict(node.health.counters),
        failure=node.health.failure,
        failure_s=node.health.failure_s,
        events=list(node.health.events),
        buses={n: bus.load() for n, p in loop.ports.items() if (bus := p.timed) is not None},
        error=loop.error,
    )
