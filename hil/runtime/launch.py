"""`hil run`: the rig and the controller node launched together, watched and stopped.

Where they run depends on the bus: over udp_multicast, socketcan or shm each is its own process
(spawned, not forked: a fresh interpreter, no inherited MuJoCo or solver state, and it dies
with its launcher, `hil.runtime.lifetime`); over python-can's virtual bus, which exists inside
one process, they share it: lock-step ticks interleaved in one thread, real time as two
threads. Either way they talk only CAN. The launcher hands each its config, shares a stop flag
(set by the rig when the robot falls, by a node that fails, or by Ctrl-C) and collects their
reports; it never relays frames.

If the controller dies, nothing tells the drivers but the silence: their command timeout zeroes
the torques, the rig (lock-step) notices the lost peer and steps on until they have.
"""

import logging
import multiprocessing as mp
import os
import queue
import threading
import time
import uuid
from collections.abc import Callable
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from hil.bus.ports import BusConfig, open_ports
from hil.bus.shm import remove_abandoned, remove_if_unused
from hil.bus.timing.clock import SimClock
from hil.config.experiment import Experiment
from hil.errors import ConfigError, HilError, PeerLost
from hil.logs import configure_logging
from hil.runtime.alone import (
    await_subscribers,
    n_ticks,
    node_loop,
    node_report,
    run_alone,
    run_on_own_clock,
)
from hil.runtime.clocks import LockstepClock, SimulatedClock
from hil.runtime.lifetime import LauncherGone, SharedFlag, die_with_parent
from hil.runtime.loop import NodeLoop, run_loops
from hil.runtime.node import NodeError
from hil.runtime.result import HilResult
from hil.telemetry.recorder_process import RecorderProcess
from motor_models.config_io import check_writable

logger = logging.getLogger(__name__)

IN_PROCESS_CLOSING_S = 0.05
"""One thread: the stop frames are queued before the rig looks, so its closing is short."""
JOIN_TIMEOUT_S = 10.0
ROLES = ("rig", "controller")


def _node_process(
    role: str,
    experiment_json: str,
    bus_json: str,
    results: Any,
    stop: Any,
    rig_ready: Any,
    beat: Any,
    run_id: str,
    can_log: str | None,
    parent_pid: int,
) -> None:
    """A spawned node: open its ports, run, put ("report"|"error", role, payload) on `results`.
    It logs at its launcher's level (`HIL_LOG_LEVEL`, inherited)."""
    die_with_parent(parent_pid)
    configure_logging()
    try:
        experiment = Experiment.model_validate_json(experiment_json)
        ports = open_ports(BusConfig.model_validate_json(bus_json), role, experiment.faults)

        def heartbeat(tick: int) -> None:
            beat.value = tick

        def ready(loop: NodeLoop) -> None:
            if role == "rig":
                rig_ready.set()
                return
            deadline = time.monotonic() + experiment.startup_timeout_s
            while not rig_ready.wait(0.1):
                if stop.is_set() or time.monotonic() > deadline:
                    raise PeerLost("the rig process never came up")

        alone = run_alone(role, experiment, ports, stop, run_id, can_log, heartbeat, ready)
        if alone.interrupted:
            results.put(("error", role, NodeError("KeyboardInterrupt", "interrupted (Ctrl-C)")))
        else:
            results.put(("report", role, alone.report))
    except LauncherGone:
        results.cancel_join_thread()  # nobody reads any more: exit without flushing the queue
    except KeyboardInterrupt:
        results.put(("error", role, NodeError("KeyboardInterrupt", "interrupted (Ctrl-C)")))
    except Exception as exc:  # reported to the launcher, which exits non-zero
        results.put(("error", role, NodeError.of(exc)))


class HilSession:
    """Start with `start()`, then `wait()` for the result, or `run()` for both; `processes` are
    the spawned nodes (empty on the virtual bus)."""

    def __init__(
        self,
        experiment: Experiment,
        can_log: str | None = None,
        progress: Callable[[int, int], None] | None = None,
        record: Path | None = None,
    ) -> None:
        """`record`: an MCAP file for the run's telemetry (needs telemetry enabled)."""
        if record is not None and not experiment.telemetry.enabled:
            raise ConfigError("recording needs telemetry: telemetry.enabled is false")
        for option, path in (("can_log", can_log), ("record", record)):
            if path is not None:
                check_writable(Path(path), option)
        self.record = record
        if experiment.telemetry.enabled:  # every run its own ports, unless the file fixes them
            experiment = experiment.model_copy(
                update={"telemetry": experiment.telemetry.resolved()}
            )
        self.experiment = experiment
        wiring = experiment.load_wiring()
        self.run_id = f"hil-{uuid.uuid4().hex[:8]}"
        self.bus = experiment.bus.resolved(wiring.buses, self.run_id)
        self.can_log = can_log
        """The controller's CAN log (what it sent and received)."""
        self.progress = progress
        self.processes: dict[str, BaseProcess] = {}
        self._started = 0.0

    # --- in one process (virtual bus) --------------------------------------------------------
    def _run_in_process(self) -> HilResult:
        experiment, n = self.experiment, n_ticks(self.experiment)
        how = "two threads" if experiment.mode == "realtime" else "one thread"
        logger.info("both nodes in this process (the virtual bus), %s, %d ticks", how, n)
        stop = threading.Event()
        sim = SimClock() if experiment.simulated_bus else None
        ports = {role: open_ports(self.bus, role, experiment.faults, sim) for role in ROLES}
        progress = self.progress
        beat = (lambda tick: progress(tick, n)) if progress is not None else None
        errors: dict[str, NodeError] = {}
        interrupted = False
        loops: list[NodeLoop] = []
        try:
            for role in ROLES:
                loops.append(
                    node_loop(
                        role,
                        experiment,
                        ports[role],
                        stop,
                        beat if role == "controller" else None,
                        self.run_id,
                        self.can_log if role == "controller" else None,
                    )
                )
            for loop in loops:
                await_subscribers(loop, experiment)
            if experiment.mode == "realtime":
                self._threads(loops, errors)
            elif sim is not None:
                timed = [bus for p in ports["rig"].values() if (bus := p.timed) is not None]
                run_loops(loops, SimulatedClock(sim, timed), n)
            else:
                clock = LockstepClock(
                    experiment.startup_timeout_s,
                    experiment.peer_timeout_s,
                    closing_wait_s=IN_PROCESS_CLOSING_S,
                )
                run_loops(loops, clock, n)
        except HilError as exc:
            errors["run"] = NodeError.of(exc)
        except KeyboardInterrupt:  # the controller has sent its stop frames
            interrupted = True
            stop.set()
        finally:
            reports = {loop.node.role: node_report(loop) for loop in loops}
            for loop in loops:
                loop.close()
            if len(loops) < len(ROLES):
                for role in ROLES[len(loops) :]:
                    for port in ports[role].values():
                        port.close()
        return self._result(reports, errors, interrupted)

    def _threads(self, loops: list[NodeLoop], errors: dict[str, NodeError]) -> None:
        """Real time on the virtual bus: each node on its own clock, in its own thread."""

        def run(loop: NodeLoop) -> None:
            try:
                run_on_own_clock(loop, self.experiment)
            except Exception as exc:  # surfaced in the result
                errors[loop.node.role] = NodeError.of(exc)
                loop.stop.set()

        if not self.experiment.scheduling.is_default:
            logger.warning(
                "scheduling on the virtual bus: both nodes share one interpreter and take turns "
                "on its lock, so a SCHED_FIFO node can keep the other waiting (nodes in their "
                "own processes, udp_multicast or socketcan, are where it pays)"
            )
        threads = [threading.Thread(target=run, args=(loop,)) for loop in loops]
        for thread in threads:
            thread.start()
        try:
            for thread in threads:
                thread.join()
        except KeyboardInterrupt:  # both threads see the stop flag, send their stop frames, end
            loops[0].stop.set()
            for thread in threads:
                thread.join()
            raise

    # --- as processes ------------------------------------------------------------------------
    def start(self) -> None:
        """Spawn the two node processes (udp_multicast, socketcan, shm); on a failed start, none is
        left running."""
        if self.bus.kind == "virtual":
            raise HilError("the virtual bus runs in one process: call run(), not start()")
        if self.bus.kind == "shm":
            for channel in remove_abandoned():
                logger.info("removed shm channel %s, which no live process held", channel)
        context = mp.get_context("spawn")
        self._results = context.Queue()
        # lock-free shared memory, so that a killed node cannot leave a lock held (SharedFlag)
        self._stop = SharedFlag(context)
        self._rig_ready = SharedFlag(context)  # kept: children unpickle it after start()
        self._beats = {role: context.RawValue("l", 0) for role in ROLES}
        self._started = time.perf_counter()
        try:
            for role in ROLES:
                process = context.Process(
                    target=_node_process,
                    name=f"hil-{role}",
                    daemon=True,  # an interpreter that exits without wait() ends them, not joins
                    args=(
                        role,
                        self.experiment.model_dump_json(),
                        self.bus.model_dump_json(),
                        self._results,
                        self._stop,
                        self._rig_ready,
                        self._beats[role],
                        self.run_id,
                        self.can_log if role == "controller" else None,
                        os.getpid(),
                    ),
                )
                process.start()
                self.processes[role] = process
                logger.info("spawned the %s node, pid %s", role, process.pid)
        except BaseException:
            self._reap()
            raise

    def ticks(self, role: str) -> int:
        """The last heartbeat of a spawned node ("rig" or "controller"): ticks done, per 100."""
        return int(self._beats[role].value)

    def wait(self) -> HilResult:
        """Collect both reports, watching health: a node that dies without one is reported by
        its exit code; Ctrl-C sets the stop flag, then waits for both to close."""
        reports: dict[str, Any] = {}
        errors: dict[str, NodeError] = {}
        interrupted = False
        n = n_ticks(self.experiment)
        try:
            while len(reports) + len(errors) < len(ROLES):
                try:
                    kind, role, payload = self._results.get(timeout=0.5)
                    (reports if kind == "report" else errors)[role] = payload
                    if kind == "error":
                        self._stop.set()
                except queue.Empty:
                    self._check_alive(reports, errors)
                    if self.progress is not None:
                        self.progress(self.ticks("controller"), n)
                except KeyboardInterrupt:
                    interrupted = True
                    self._stop.set()
        finally:
            self._reap()
        return self._result(reports, errors, interrupted)

    def _check_alive(self, reports: dict[str, Any], errors: dict[str, NodeError]) -> None:
        for role, process in self.processes.items():
            if role not in reports and role not in errors and not process.is_alive():
                try:  # a report put just before exit may still be in flight
                    kind, done_role, payload = self._results.get(timeout=0.2)
                    (reports if kind == "report" else errors)[done_role] = payload
                except queue.Empty:
                    why = f"{role} process died (exit code {process.exitcode})"
                    errors[role] = NodeError("ProcessDied", why)
                    self._stop.set()

    def __enter__(self) -> "HilSession":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End every spawned node (idempotent): for a caller that gives up before `wait()`."""
        self._reap()

    def _reap(self) -> None:
        """Every spawned node ends: told to stop, then joined, then terminated, then killed."""
        if hasattr(self, "_stop"):
            self._stop.set()
        for role, process in self.processes.items():
            process.join(JOIN_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(JOIN_TIMEOUT_S)
            if process.is_alive():
                process.kill()
                process.join()
            logger.info("the %s node ended, exit code %s", role, process.exitcode)
        if self.bus.kind == "shm":  # a killed node could not remove its channel's file
            for channel in self.bus.channels.values():
                remove_if_unused(channel)

    def run(self) -> HilResult:
        """The whole run; with `record`, a recorder process is up before the first tick (the
        nodes wait until it hears every key) and finishes its file after the last."""
        recorder = None
        if self.record is not None:
            recorder = RecorderProcess(self.record, list(self.experiment.telemetry.listen.values()))
            recorder.start()
            logger.info("recorder up, pid %s, writing %s", recorder.process.pid, self.record)
            telemetry = self.experiment.telemetry.model_copy(
                update={
                    "wait_for_subscribers_s": max(
                        30.0, self.experiment.telemetry.wait_for_subscribers_s
                    )
                }
            )
            self.experiment = self.experiment.model_copy(update={"telemetry": telemetry})
        try:
            if self.bus.kind == "virtual":
                self._started = time.perf_counter()
                result = self._run_in_process()
            else:
                self.start()
                result = self.wait()
        finally:
            recording_error = None
            if recorder is not None:
                try:
                    summary = recorder.stop()
                except HilError as exc:  # the run's own result is still worth reporting
                    recording_error = NodeError.of(exc)
        if recorder is not None:
            if recording_error is None:
                result.recording = summary
            else:
                result.errors["recorder"] = recording_error
        return result

    def _result(
        self, reports: dict[str, Any], errors: dict[str, NodeError], interrupted: bool
    ) -> HilResult:
        rig, controller = reports.get("rig"), reports.get("controller")
        for role, report in (("rig", rig), ("controller", controller)):
            if report is not None and report.error:
                errors.setdefault(role, report.error)
        return HilResult(
            self.experiment,
            self.bus,
            rig,
            controller,
            errors,
            time.perf_counter() - self._started,
            interrupted,
        )
