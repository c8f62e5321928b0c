"""One HIL run: the rig and the controller started, watched and stopped.

Where they run depends on the bus: over udp_multicast or socketcan each is its own process
(spawned, not forked: a fresh interpreter, no inherited MuJoCo or solver state); over
python-can's virtual bus, which exists inside one process, they share it: lock-step ticks
interleaved in one thread, real time as two threads. Either way they talk only CAN. The
supervisor hands each its config, shares a stop flag (set by the rig when the robot falls, or by
Ctrl-C) and collects their reports; it never relays frames.

If the controller dies, nothing tells the drivers but the silence: their command timeout zeroes
the torques, the rig (lock-step) notices the lost peer and steps on until they have.
"""

import multiprocessing as mp
import queue
import threading
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from hil.bus import BusConfig, BusPort, open_ports
from hil.can_log import CanLog
from hil.can_timing.clock import SimClock
from hil.controller_node import ControllerNode
from hil.errors import ConfigError, HilError, PeerLost
from hil.experiment import Experiment
from hil.node_loops import (
    ControllerReport,
    ControllerSide,
    RigReport,
    RigSide,
    StopFlag,
    in_process_lockstep,
    simulated_lockstep,
)
from hil.rig import Rig
from hil.telemetry.nodes import CONTROLLER_TYPES, RIG_TYPES, ControllerTelemetry, RigTelemetry
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.recorder_process import RecorderProcess, RecordingSummary
from hil.wiring import Wiring

FREE_RUN_AFTER_LOSS_S = 0.1
"""Lock-step rig: simulated time stepped without commands once the controller is lost."""
REALTIME_MARGIN_TICKS = 500
"""Real-time rig: ticks it runs past the controller's last, for its closing frames."""
JOIN_TIMEOUT_S = 10.0


@dataclass
class HilResult:
    experiment: Experiment
    bus: BusConfig
    """The bus as resolved (channels, port)."""
    rig: RigReport | None
    controller: ControllerReport | None
    errors: dict[str, str]
    """Per node, what went wrong (empty when the run completed)."""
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


def _n_ticks(experiment: Experiment) -> int:
    return round(experiment.walk.duration_s / experiment.walk.dt_s)


Beat = Callable[[int], None] | None
"""Called with the tick count every 100 ticks (health and progress)."""


def _publisher(
    experiment: Experiment, wiring: Wiring, role: str, run_id: str
) -> TelemetryPublisher | None:
    config = experiment.telemetry
    if not config.enabled:
        return None
    metadata = {
        "run_id": run_id,
        "mode": experiment.mode,
        "joints": list(wiring.description.actuated_joints),
        "buses": list(wiring.buses),
        "contact_points": list(wiring.description.contact_points),
        "experiment": experiment.model_dump(mode="json"),
    }
    types = RIG_TYPES if role == "rig" else CONTROLLER_TYPES
    robot = config.robot or wiring.description.name
    block = config.congestion == "block" or (
        config.congestion == "auto" and experiment.mode == "lockstep"
    )
    return TelemetryPublisher(config, robot, role, types, metadata, block)


def _rig_side(
    experiment: Experiment, ports: dict[str, BusPort], stop: StopFlag, beat: Beat, run_id: str
) -> RigSide:
    wiring = experiment.load_wiring()
    sensor_bus = experiment.sensor_bus_of(wiring)
    rig = Rig(wiring, experiment.walk, sensor_bus, experiment.faults.drivers)
    publisher = _publisher(experiment, wiring, "rig", run_id)
    telemetry = RigTelemetry(publisher, rig) if publisher is not None else None
    return RigSide(rig, ports, stop, beat, telemetry)


def _controller_side(
    experiment: Experiment,
    ports: dict[str, BusPort],
    stop: StopFlag,
    beat: Beat,
    run_id: str,
    can_log: str | None,
) -> ControllerSide:
    wiring = experiment.load_wiring()
    node = ControllerNode(
        wiring,
        experiment.walk,
        experiment.sensor_bus_of(wiring),
        experiment.stale_limit_s,
    )
    log = CanLog(Path(can_log)) if can_log else None
    publisher = _publisher(experiment, wiring, "controller", run_id)
    telemetry = ControllerTelemetry(publisher, node) if publisher is not None else None
    return ControllerSide(node, ports, stop, log, beat, telemetry)


def _await_subscribers(side: RigSide | ControllerSide, experiment: Experiment) -> None:
    """With telemetry.wait_for_subscribers_s set, hold the first tick until every key is heard."""
    timeout = experiment.telemetry.wait_for_subscribers_s
    if side.telemetry is not None and timeout > 0:
        side.telemetry.wait_for_subscribers(timeout)


def _close_telemetry(side: RigSide | ControllerSide) -> None:
    if side.telemetry is not None:
        side.telemetry.close()


def run_rig(side: RigSide, experiment: Experiment) -> RigReport:
    """The rig's whole run, in its mode; a lost controller is recorded, not raised."""
    n = _n_ticks(experiment)
    _await_subscribers(side, experiment)
    try:
        if experiment.mode == "lockstep":
            for k in range(n):
                timeout = experiment.startup_timeout_s if k == 0 else experiment.peer_timeout_s
                side.lockstep_tick(timeout)
                if side.stop.is_set():
                    break
            side.closing()
        else:
            side.realtime(n, experiment.startup_timeout_s, REALTIME_MARGIN_TICKS)
    except PeerLost as exc:
        side.error = str(exc)
        side.free_run(FREE_RUN_AFTER_LOSS_S)
    return side.report()


def run_controller(side: ControllerSide, experiment: Experiment) -> ControllerReport:
    """The controller's whole run; stop frames go out on every exit path."""
    n = _n_ticks(experiment)
    try:
        _await_subscribers(side, experiment)
        side.start()
        if experiment.mode == "lockstep":
            for k in range(n):
                timeout = experiment.startup_timeout_s if k == 0 else experiment.peer_timeout_s
                if not side.lockstep_tick(timeout):
                    break
        else:
            side.realtime(n, experiment.startup_timeout_s)
    except HilError as exc:
        side.error = str(exc)
        side.stop.set()  # the rig is not left waiting for a controller that has given up
    finally:
        side.close(side.ticks * experiment.walk.dt_s)
    return side.report()


# --- processes ---------------------------------------------------------------------------------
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
) -> None:
    """A spawned node: open its ports, run, put ("report"|"error", role, payload) on `results`."""
    try:
        experiment = Experiment.model_validate_json(experiment_json)
        ports = open_ports(BusConfig.model_validate_json(bus_json), role, experiment.faults)

        def heartbeat(tick: int) -> None:
            beat.value = tick

        side: RigSide | ControllerSide | None = None
        try:
            if role == "rig":
                side = _rig_side(experiment, ports, stop, heartbeat, run_id)
                rig_ready.set()
                results.put(("report", role, run_rig(side, experiment)))
            else:
                side = _controller_side(experiment, ports, stop, heartbeat, run_id, can_log)
                deadline = time.monotonic() + experiment.startup_timeout_s
                while not rig_ready.wait(0.1):
                    if stop.is_set() or time.monotonic() > deadline:
                        raise PeerLost("the rig process never came up")
                results.put(("report", role, run_controller(side, experiment)))
        finally:
            if side is not None:
                _close_telemetry(side)
            for port in ports.values():
                port.close()
    except KeyboardInterrupt:
        results.put(("error", role, "interrupted (Ctrl-C)"))
    except Exception as exc:  # reported to the supervisor, which exits non-zero
        detail = traceback.format_exc(limit=6)
        results.put(("error", role, f"{type(exc).__name__}: {exc}\n{detail}"))


class HilSession:
    """Start with `start()`, then `wait()` for the result; `processes` are the spawned nodes
    (empty on the virtual bus)."""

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
        self.record = record
        self.experiment = experiment
        wiring = experiment.load_wiring()
        self.run_id = f"hil-{uuid.uuid4().hex[:8]}"
        self.bus = experiment.bus.resolved(wiring.buses, self.run_id)
        self.can_log = can_log
        self.progress = progress
        self.processes: dict[str, BaseProcess] = {}
        self._started = 0.0

    # --- in one process (virtual bus) --------------------------------------------------------
    def _run_in_process(self) -> HilResult:
        experiment, n = self.experiment, _n_ticks(self.experiment)
        stop = threading.Event()
        clock = SimClock() if experiment.simulated_bus else None
        rig_ports = open_ports(self.bus, "rig", experiment.faults, clock)
        controller_ports = open_ports(self.bus, "controller", experiment.faults, clock)
        progress = self.progress
        beat = (lambda tick: progress(tick, n)) if progress is not None else None
        errors: dict[str, str] = {}
        reports: dict[str, Any] = {}
        interrupted = False
        sides: list[RigSide | ControllerSide] = []
        try:
            rig = _rig_side(experiment, rig_ports, stop, None, self.run_id)
            sides.append(rig)
            controller = _controller_side(
                experiment, controller_ports, stop, beat, self.run_id, self.can_log
            )
            sides.append(controller)
            if experiment.mode == "lockstep":
                try:
                    _await_subscribers(rig, experiment)
                    _await_subscribers(controller, experiment)
                    if clock is not None:
                        simulated_lockstep(rig, controller, clock, n)
                    else:
                        in_process_lockstep(rig, controller, n)
                except HilError as exc:
                    errors["run"] = str(exc)
                except KeyboardInterrupt:  # the controller has sent its stop frames
                    interrupted = True
                reports = {"rig": rig.report(), "controller": controller.report()}
            else:
                reports = self._threads(rig, controller, errors)
        except KeyboardInterrupt:
            interrupted = True
            stop.set()
        finally:
            for side in sides:
                _close_telemetry(side)
            for port in [*rig_ports.values(), *controller_ports.values()]:
                port.close()
        return self._result(reports, errors, interrupted)

    def _threads(
        self, rig: RigSide, controller: ControllerSide, errors: dict[str, str]
    ) -> dict[str, Any]:
        reports: dict[str, Any] = {}

        def run(role: str, body: Callable[[], Any]) -> None:
            try:
                reports[role] = body()
            except Exception as exc:  # surfaced in the result
                errors[role] = f"{type(exc).__name__}: {exc}"
                rig.stop.set()

        threads = [
            threading.Thread(target=run, args=("rig", lambda: run_rig(rig, self.experiment))),
            threading.Thread(
                target=run, args=("controller", lambda: run_controller(controller, self.experiment))
            ),
        ]
        for thread in threads:
            thread.start()
        try:
            for thread in threads:
                thread.join()
        except KeyboardInterrupt:  # both threads see the stop flag, send their stop frames, end
            rig.stop.set()
            for thread in threads:
                thread.join()
            raise
        return reports

    # --- as processes ------------------------------------------------------------------------
    def start(self) -> None:
        """Spawn the two node processes (udp_multicast, socketcan)."""
        if self.bus.kind == "virtual":
            raise HilError("the virtual bus runs in one process: call run(), not start()")
        context = mp.get_context("spawn")
        self._results = context.Queue()
        self._stop = context.Event()
        self._rig_ready = context.Event()  # kept: children unpickle it after start() returns
        self._beats = {role: context.Value("l", 0) for role in ("rig", "controller")}
        self._started = time.perf_counter()
        for role in ("rig", "controller"):
            process = context.Process(
                target=_node_process,
                name=f"hil-{role}",
                args=(
                    role,
                    self.experiment.model_dump_json(),
                    self.bus.model_dump_json(),
                    self._results,
                    self._stop,
                    self._rig_ready,
                    self._beats[role],
                    self.run_id,
                    self.can_log,
                ),
            )
            process.start()
            self.processes[role] = process

    def ticks(self, role: str) -> int:
        """The last heartbeat of a spawned node ("rig" or "controller"): ticks done, per 100."""
        return int(self._beats[role].value)

    def wait(self) -> HilResult:
        """Collect both reports, watching health: a node that dies without one is reported by
        its exit code; Ctrl-C sets the stop flag, then waits for both to close."""
        reports: dict[str, Any] = {}
        errors: dict[str, str] = {}
        interrupted = False
        n = _n_ticks(self.experiment)
        while len(reports) + len(errors) < 2:
            try:
                kind, role, payload = self._results.get(timeout=0.5)
                (reports if kind == "report" else errors)[role] = payload
                if kind == "error":
                    self._stop.set()
            except queue.Empty:
                for role, process in self.processes.items():
                    if role not in reports and role not in errors and not process.is_alive():
                        time.sleep(0.2)  # a report put just before exit may still be in flight
                        if self._results.empty():
                            errors[role] = f"{role} process died (exit code {process.exitcode})"
                if self.progress is not None:
                    self.progress(self.ticks("controller"), n)
            except KeyboardInterrupt:
                interrupted = True
                self._stop.set()
        for process in self.processes.values():
            process.join(JOIN_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
        return self._result(reports, errors, interrupted)

    def run(self) -> HilResult:
        """The whole run; with `record`, a recorder process is up before the first tick (the
        nodes wait until it hears every key) and finishes its file after the last."""
        recorder = None
        if self.record is not None:
            recorder = RecorderProcess(self.record, list(self.experiment.telemetry.listen.values()))
            recorder.start()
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
                    recording_error = str(exc)
        if recorder is not None:
            if recording_error is None:
                result.recording = summary
            else:
                result.errors["recorder"] = recording_error
        return result

    def _result(
        self, reports: dict[str, Any], errors: dict[str, str], interrupted: bool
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
