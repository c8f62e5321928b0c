"""`serve_rig`: the emulated robot in a thread of this process, on the bus a test chooses."""

import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager, suppress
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
        measured = rig.measured
        self.latest = LiveTruth(
            rig.time_s,
            rig.plant.base_position_m.copy(),
            measured.joint_position_rad.copy(),
            measured.joint_velocity_rad_s.copy(),
            rig.applied_torque_nm.copy(),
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
        """After the block: the `--json` document (why it ended, fell, counters)."""
        self._tap: _TruthTap | None = None
        self._opened: list[can.BusABC] = []
        self._serving: _Serving | None = None

    def stop(self) -> None:
        """End the run now and wait for it: `report` and `summary` are filled (the `with`
        block's end does this too)."""
        if self._serving is not None:
            self._serving.stop()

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


class _Serving:
    """The rig's thread, its stop flag and its outcome."""

    def __init__(self, served: ServedRig, ports: dict[str, BusPort], run_id: str) -> None:
        self.served = served
        self.run_id = run_id
        self.stop_flag = threading.Event()
        self.ready = threading.Event()
        self.outcome: dict[str, Any] = {}
        self.thread = threading.Thread(
            target=self._serve, args=(ports,), name=f"hil-rig-{run_id}", daemon=True
        )

    def _on_ready(self, loop: NodeLoop) -> None:
        assert isinstance(loop.node, RigNode)
        self.served._tap = _TruthTap(loop.node, loop.telemetry)
        loop.telemetry = self.served._tap
        self.ready.set()

    def _serve(self, ports: dict[str, BusPort]) -> None:
        experiment = self.served.experiment
        try:
            self.outcome["alone"] = run_alone(
                "rig", experiment, ports, self.stop_flag, self.run_id, on_ready=self._on_ready
            )
        except BaseException as exc:  # re-raised in the caller's thread
            self.outcome["error"] = exc
            self.ready.set()

    def start(self) -> None:
        self.thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.ready.wait(0.05):
            if time.monotonic() > deadline:
                self.stop_flag.set()
                raise HilError(f"the rig did not come up within {START_TIMEOUT_S:g} s")
        if "error" in self.outcome:
            self.thread.join()
            error = self.outcome["error"]
            raise HilError(f"the rig failed to start: {error}") from error

    def stop(self) -> None:
        """End the run (if its duration has not), wait for it, fill the report and summary."""
        served = self.served
        if served.report is not None:
            return
        self.stop_flag.set()
        self.thread.join(STOP_TIMEOUT_S)
        served._close_buses()
        if self.thread.is_alive():
            raise HilError(f"the rig did not stop within {STOP_TIMEOUT_S:g} s")
        if "error" in self.outcome:
            raise HilError(f"the rig failed: {self.outcome['error']}") from self.outcome["error"]
        alone: Alone = self.outcome["alone"]
        walk, experiment = served.experiment.walk, served.experiment
        served.report = alone.report
        served.summary = ground_truth(
            alone.report, self.run_id, experiment.mode, walk.dt_s, walk.duration_s, False
        )


@contextmanager
def serve_rig(
    experiment: Experiment | Path | str | None = None,
    bus: str = "virtual",
    mode: str = "lockstep",
    **overrides: Any,
) -> Iterator[ServedRig]:
    """Serve the emulated robot in a thread until the block ends, `rig.stop()`, its duration
    or a fall. `experiment`: an Experiment, an experiment file, or None (the walker on its
    gantry); `overrides`: duration_s, hold_s, lockstep_motors, end_on_fall, peer_timeout_s,
    startup_timeout_s, sensor_bus, wiring, telemetry (default off). On the virtual bus a
    `can.Bus(interface="virtual", channel=...)` of this process reaches it."""
    served_experiment = _experiment(experiment, bus, mode, overrides)
    wiring = served_experiment.load_wiring()
    run_id = f"hil-{uuid.uuid4().hex[:8]}"
    bus_config = served_experiment.bus.resolved(wiring.buses, run_id)
    served = ServedRig(
        served_experiment, ready_description(served_experiment, bus_config, wiring, run_id)
    )
    serving = _Serving(served, open_ports(bus_config, "rig", served_experiment.faults), run_id)
    served._serving = serving
    serving.start()
    try:
        yield served
    except BaseException:
        with suppress(HilError):  # the test's own failure is the one to see
            serving.stop()
        raise
    serving.stop()
