"""One node in this process, on its own clock: each spawned node of `hil run`, and `hil rig` or
`hil controller` run alone against a peer in another process (another terminal, a user's own
controller, one day real motors on `can0`).

Ctrl-C ends the run the way its end would: the node's stop frames are sent (exit motor mode)
and its report is still taken, marked interrupted.
"""

import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hil.bus.ports import BusPort
from hil.config.experiment import Experiment
from hil.runtime.clocks import Clock, LockstepClock, RealtimeClock
from hil.runtime.lifetime import LauncherGone
from hil.runtime.loop import NodeLoop, run_loops
from hil.runtime.node import StopFlag
from hil.runtime.scheduling import scheduled

logger = logging.getLogger(__name__)


def n_ticks(experiment: Experiment) -> int:
    return round(experiment.walk.duration_s / experiment.walk.dt_s)


def node_loop(
    role: str,
    experiment: Experiment,
    ports: dict[str, BusPort],
    stop: StopFlag,
    beat: Callable[[int], None] | None,
    run_id: str,
    can_log: str | None,
) -> NodeLoop:
    """One node of the experiment on its ports. Imported by role, so that a controller process
    never imports the rig (nor MuJoCo)."""
    if role == "rig":
        from hil.rig.node import rig_loop

        return rig_loop(experiment, ports, stop, beat, run_id, can_log)
    from hil.robot.report import controller_loop

    return controller_loop(experiment, ports, stop, beat, run_id, can_log)


def node_report(loop: NodeLoop) -> Any:
    if loop.node.role == "rig":
        from hil.rig.node import rig_report

        return rig_report(loop)
    from hil.robot.report import controller_report

    return controller_report(loop)


def own_clock(experiment: Experiment) -> Clock:
    """The clock of a node that runs alone (its own process or thread)."""
    if experiment.mode == "lockstep":
        return LockstepClock(experiment.startup_timeout_s, experiment.peer_timeout_s)
    return RealtimeClock(experiment.startup_timeout_s)


def run_on_own_clock(loop: NodeLoop, experiment: Experiment) -> None:
    """One node's loop on its own clock (`own_clock`), under the experiment's scheduling, what
    the kernel reports of it kept for the node's summary."""
    with scheduled(experiment.scheduling, loop.node.role) as in_effect:
        loop.stats.scheduling = in_effect
        run_loops([loop], own_clock(experiment), n_ticks(experiment))


def await_subscribers(loop: NodeLoop, experiment: Experiment) -> None:
    """With telemetry.wait_for_subscribers_s set, hold the first tick until every key is heard."""
    timeout = experiment.telemetry.wait_for_subscribers_s
    if loop.telemetry is not None and timeout > 0:
        loop.telemetry.wait_for_subscribers(timeout)


@dataclass
class Alone:
    """A node's run alone: its report, and whether Ctrl-C ended it."""

    report: Any
    interrupted: bool


def run_alone(
    role: str,
    experiment: Experiment,
    ports: dict[str, BusPort],
    stop: StopFlag,
    run_id: str,
    can_log: str | None = None,
    beat: Callable[[int], None] | None = None,
    on_ready: Callable[[NodeLoop], None] | None = None,
) -> Alone:
    """Build the node on its (open) ports, call `on_ready` (its buses are open: a peer may
    start), run it through its lifecycle and take its report; the ports are closed on every
    path. A launcher's death (`LauncherGone`) is not caught."""
    loop: NodeLoop | None = None
    try:
        loop = node_loop(role, experiment, ports, stop, beat, run_id, can_log)
        if on_ready is not None:
            on_ready(loop)
        interrupted = False
        try:
            await_subscribers(loop, experiment)
            logger.info(
                "the %s node starts: %s, %d ticks", role, experiment.mode, n_ticks(experiment)
            )
            run_on_own_clock(loop, experiment)
        except LauncherGone:
            raise
        except KeyboardInterrupt:  # run_loops has sent the stop frames
            interrupted = True
            stop.set()
        logger.info("the %s node stopped%s", role, " (interrupted)" if interrupted else "")
        return Alone(node_report(loop), interrupted)
    finally:
        if loop is not None:
            loop.close()
        else:
            for port in ports.values():
                port.close()
