"""`serve_rig`: the emulated robot in a thread of this process, on the bus a test chooses."""

import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from hil.bus.ports import BusPort, open_ports
from hil.config.experiment import Experiment, load_experiment
from hil.errors import ConfigError, HilError
from hil.rig.ground_truth import ground_truth
from hil.rig.node import RigNode, RigReport
from hil.rig.ready import ready_description
from hil.runtime.alone import Alone, run_alone
from hil.runtime.loop import NodeLoop, Observer
from motor_models.config_io import validate

FloatArray = NDArray[np.float64]
START_TIMEOUT_S = 60.0
"""The rig's setup (MuJoCo model, drivers) before it serves."""
STOP_TIMEOUT_S = 30.0

WALK_KEYS = ("duration_s", "hold_s")
RIG_KEYS = ("lockstep_motors", "end_on_fall")
TOP_KEYS = ("peer_timeout_s", "startup_timeout_s", "sensor_bus", "wiring")


@dataclass(frozen=True)
class LiveTruth:
    """The rig's state after its latest tick (ground truth, which a controller never sees)."""

    time_s: float
    base_position_m: FloatArray
    """World x, y, z of the torso."""
    joint_position_rad: FloatArray
    """Per wired joint (wiring order), at the joint."""
    joint_velocity_rad_s: FloatArray
    applied_torque_nm: FloatArray
    """The joint torques the drivers applied over the latest tick (after their limits)."""
    fell: str | None
    """Why the robot counts as fallen, or None."""


class _TruthTap:
    """An observer around the rig's telemetry that keeps the latest `LiveTruth`."""

    def __init__(self, node: RigNode, inner: Observer | None) -> None:
        self.node = node
        self.inner = inner
        self.latest: LiveTruth | None = None

    def wait_for_subscribers(self, timeout_s: float) -> None:
        if self.inner is not None:
            self.inner.wait_for_subscribers(timeout_s)

    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None:
        rig = self.node.rig
        measured, last = rig.measured, rig.ticks[-1]
        self.latest = LiveTruth(
            rig.time_s,
            rig.plant.base_position_m.copy(),
            measured.joint_position_rad.copy(),
            measured.joint_velocity_rad_s.copy(),
            last.torque_nm.copy(),
            rig.fall_reason,
        )
        if self.inner is not None:
            self.inner.after_tick(time_s, ports)

    def close(self) -> None:
        if self.inner is not None:
            self.inner.close()


class ServedRig:
    """A rig serving in a thread: how to reach it, what it sees now, and (after the `with`
    block) its report and summary."""

    def __init__(self, experiment: Experiment, description: dict[str, Any]) -> None:
        self.experiment = experiment
        self.description = description
        """The ready file's document (`hil rig --ready-file`): buses, motors, sensors."""
        self.report: RigReport | None = None
        self.summary: dict[str, Any] = {}
        """After the block: the `--summary-json` document (why it ended, fell, counters)."""
        self._tap: _TruthTap | None = None
        self._opened: list[can.BusABC] = []

    @property
    def buses(self) -> dict[str, dict[str, Any]]:
        """Per bus: `interface`, `channel` and `kwargs` for `can.Bus`."""
        buses: dict[str, dict[str, Any]] = self.description["buses"]
        return buses

    def open_bus(self, name: str) -> can.BusABC:
        """A python-can bus on the rig's bus `name`, closed when the block ends."""
        arguments = self.buses[name]
        bus = can.Bus(
            interface=arguments["interface"], channel=arguments["channel"], **arguments["kwargs"]
        )
        self._opened.append(bus)
        return bus

    def truth(self) -> LiveTruth:
        """The state after the latest tick (before the first: raises HilError)."""
        if self._tap is None or self._tap.latest is None:
            raise HilError("the rig has not stepped yet")
        return self._tap.latest

    def drivers(self) -> dict[str, dict[str, Any]]:
        """Each driver's counters now (commands, replies, malformed, clipped, timeouts...)."""
        if self._tap is None:
            return {}
        rig = self._tap.node.rig
        return {
            j.joint: {"active": d.active, **asdict(d.counters)}
            for j, d in zip(rig.wiring.joints, rig.drivers, strict=True)
        }

    def _close_buses(self) -> None:
        for bus in self._opened:
            bus.shutdown()
        self._opened.clear()


def _experiment(
    experiment: Experiment | Path | str | None, bus: str, mode: str, overrides: dict[str, Any]
) -> Experiment:
    if experiment is None:
        base = Experiment()
    elif isinstance(experiment, Experiment):
        base = experiment
    else:
        base = load_experiment(Path(experiment))
    unknown = set(overrides) - {*WALK_KEYS, *RIG_KEYS, *TOP_KEYS, "telemetry"}
    if unknown:
        known = ", ".join((*WALK_KEYS, *RIG_KEYS, *TOP_KEYS, "telemetry"))
        raise ConfigError(f"serve_rig: unknown option {', '.join(sorted(unknown))} ({known})")
    data = base.model_dump()
    if bus != base.bus.kind:
        data["bus"] = {"kind": bus}
    data["mode"] = mode
    data["walk"].update({k: v for k, v in overrides.items() if k in WALK_KEYS})
    data["rig"].update({k: v for k, v in overrides.items() if k in RIG_KEYS})
    data.update({k: v for k, v in overrides.items() if k in TOP_KEYS})
    if "telemetry" in overrides:
        data["telemetry"]["enabled"] = bool(overrides["telemetry"])
    else:
        data["telemetry"]["enabled"] = False  # a test rarely wants it; ask with telemetry=True
    served = validate(Experiment, data, "serve_rig")
    if served.telemetry.enabled:
        served = served.model_copy(update={"telemetry": served.telemetry.resolved()})
    return served


@contextmanager
def serve_rig(
    experiment: Experiment | Path | str | None = None,
    bus: str = "virtual",
    mode: str = "lockstep",
    **overrides: Any,
) -> Iterator[ServedRig]:
    """Serve the emulated robot in a thread until the block ends (or its duration, or a fall).
    `experiment`: an Experiment, an experiment file, or None (the walker on its gantry);
    `overrides`: duration_s, hold_s, lockstep_motors, end_on_fall, peer_timeout_s,
    startup_timeout_s, sensor_bus, wiring, telemetry (default off). On the virtual bus a
    `can.Bus(interface="virtual", channel=...)` of this process reaches it."""
    served_experiment = _experiment(experiment, bus, mode, overrides)
    wiring = served_experiment.load_wiring()
    run_id = f"hil-{uuid.uuid4().hex[:8]}"
    bus_config = served_experiment.bus.resolved(wiring.buses, run_id)
    served = ServedRig(
        served_experiment, ready_description(served_experiment, bus_config, wiring, run_id)
    )
    ports = open_ports(bus_config, "rig", served_experiment.faults)
    stop = threading.Event()
    ready = threading.Event()
    outcome: dict[str, Any] = {}

    def on_ready(loop: NodeLoop) -> None:
        assert isinstance(loop.node, RigNode)
        served._tap = _TruthTap(loop.node, loop.telemetry)
        loop.telemetry = served._tap
        ready.set()

    def serve() -> None:
        try:
            outcome["alone"] = run_alone(
                "rig", served_experiment, ports, stop, run_id, on_ready=on_ready
            )
        except BaseException as exc:  # re-raised in the caller's thread
            outcome["error"] = exc
            ready.set()

    thread = threading.Thread(target=serve, name=f"hil-rig-{run_id}", daemon=True)
    thread.start()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not ready.wait(0.05):
        if time.monotonic() > deadline:
            stop.set()
            raise HilError(f"the rig did not come up within {START_TIMEOUT_S:g} s")
    if "error" in outcome:
        thread.join()
        raise HilError(f"the rig failed to start: {outcome['error']}") from outcome["error"]
    try:
        yield served
    finally:
        stop.set()
        thread.join(STOP_TIMEOUT_S)
        served._close_buses()
    if thread.is_alive():
        raise HilError(f"the rig did not stop within {STOP_TIMEOUT_S:g} s")
    if "error" in outcome:
        raise HilError(f"the rig failed: {outcome['error']}") from outcome["error"]
    alone: Alone = outcome["alone"]
    served.report = alone.report
    walk = served_experiment.walk
    served.summary = ground_truth(
        alone.report, run_id, served_experiment.mode, walk.dt_s, walk.duration_s, False
    )
