"""An experiment file: what `hil run` runs. Every key is optional; unknown keys are errors.

wiring: ../robots/rabbit/wiring.yaml   # relative to this file
mode: lockstep                         # or realtime
bus: {kind: udp_multicast}             # virtual | udp_multicast | socketcan, + channels
sensor_bus: can0                       # where the IMU and contact nodes sit (default: first)
walk:
  controller: clf
  speed_m_s: 0.25
  duration_s: 20
  speed_profile: [{time_s: 8, speed_m_s: 0.5}]
faults:                                # needs bus.timing for bus and node faults
  seed: 1
  buses: {"*": {drop_rate: 0.01}}      # per bus, or * for all: drop_rate, corrupt_rate,
  nodes: {controller: {delay_s: 1e-4}} #   delay_s, jitter_s, bus_off: [{start_s, duration_s}]
  drivers: [{joint: left_knee, dead_at_s: 5}]   # or reset_at_s
motors: {peak_torque_nm: 70}           # what-if: every actuator's variant of this peak
rig:                                   # the emulated robot (`hil rig` alone, or in `hil run`)
  lockstep_motors: [left_hip, left_knee]   # the drivers that gate a lock-step tick (default all)
  end_on_fall: true                    # a fall ends the run (default)
scheduling:                            # real time only: each node's loop thread (Linux)
  priority: 80                         # SCHED_FIFO 1-99 (default: SCHED_OTHER)
  cpus: {controller: 1, rig: 0}        # pinned, one CPU per node (default: any)
  lock_memory: true                    # mlockall (default: false)
"""

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, Field, model_validator

import configs
from controller.robot_description import RobotDescription
from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig
from hil.bus.timing.faults import ALL_BUSES, Faults
from hil.config.wiring import WiredJoint, Wiring, load_wiring
from hil.robot.link_health import DEFAULT_STALE_LIMIT_S
from hil.runtime.scheduling import Scheduling
from hil.telemetry.config import TelemetryConfig
from motor_models.config_io import STRICT, read_yaml, validate
from motor_models.errors import ConfigError
from motor_models.protocols.sensors import SENSOR_FRAME_IDS
from motor_models.spec import OdriveProtocol

DEFAULT_WIRING = configs.path("robots/rabbit/wiring.yaml")
Mode = Literal["lockstep", "realtime"]


class RigOptions(BaseModel):
    """How the emulated robot serves its peer."""

    model_config = STRICT

    lockstep_motors: tuple[str, ...] | None = Field(None, min_length=1)
    """Joints whose drivers gate a lock-step tick: a controller that commands only these (one
    leg) still steps the plant; the others time out as real drivers would. Real time starts
    once these are in motor mode. None: every joint."""
    end_on_fall: bool = True
    """A fall ends the run; false: the rig serves on, the robot lying where it fell."""


class MotorOverrides(BaseModel):
    """What-if changes to the wired actuators, on both ends (the drivers and the controller's
    bounds): actuator sizing in a sweep without a wiring file per size."""

    model_config = STRICT

    peak_torque_nm: float | None = Field(None, gt=0)
    """Every actuator's peak torque, both directions, as a variant of the same motor whose
    continuous torque and torque constant scale with it (`MotorSpec.with_peak_torque`); None:
    the wiring's motors as they are."""


class Experiment(BaseModel):
    model_config = STRICT

    wiring: Path = DEFAULT_WIRING
    mode: Mode = "lockstep"
    bus: BusConfig = BusConfig()
    sensor_bus: str | None = None
    walk: WalkConfig = WalkConfig()
    telemetry: TelemetryConfig = TelemetryConfig()
    peer_timeout_s: float = Field(2.0, gt=0)
    """Lock-step: how long a node waits for its peer's frames before declaring it lost."""
    startup_timeout_s: float = Field(60.0, gt=0)
    """How long a node waits for its peer's first frames (process start, imports, setup)."""
    faults: Faults = Faults()
    rig: RigOptions = RigOptions()
    motors: MotorOverrides = MotorOverrides()
    stale_limit_s: float = Field(DEFAULT_STALE_LIMIT_S, gt=0)
    """The oldest motor or sensor measurement the controller uses (held, extrapolated);
    older, the joint is failed and the run stops."""
    scheduling: Scheduling = Scheduling()

    @model_validator(mode="after")
    def _scheduling_is_real_time(self) -> "Experiment":
        if self.mode == "lockstep" and not self.scheduling.is_default:
            raise ValueError(
                "scheduling (SCHED_FIFO, CPU pinning, locked memory) is for mode realtime: a "
                "lock-step run has no deadlines to keep"
            )
        return self

    @property
    def simulated_bus(self) -> bool:
        """Lock-step over a timed bus: the bus runs on simulated time (one process)."""
        return self.bus.timing is not None and self.mode == "lockstep"

    def load_wiring(self) -> Wiring:
        wiring = load_wiring(self.wiring)
        if self.motors.peak_torque_nm is not None:
            try:
                wiring = wiring.with_peak_torque(self.motors.peak_torque_nm)
            except ValueError as exc:
                raise ConfigError(f"motors.peak_torque_nm: {exc}") from exc
        if self.sensor_bus is not None and self.sensor_bus not in wiring.buses:
            raise ConfigError(
                f"sensor_bus {self.sensor_bus!r} is not a bus of {self.wiring} "
                f"(buses: {', '.join(wiring.buses)})"
            )
        _check_sensor_ids(wiring, self.sensor_bus_of(wiring))
        self._check_faults(wiring)
        self._check_pushes(wiring)
        self.gating_joints(wiring)
        return wiring

    def _check_pushes(self, wiring: Wiring) -> None:
        if not self.walk.pushes:
            return
        bodies = wiring.description.body_names()
        for i, push in enumerate(self.walk.pushes):
            if push.body is not None and push.body not in bodies:
                raise ConfigError(
                    f"walk.pushes.{i}.body: no body {push.body!r} in "
                    f"{wiring.description.model.name} (bodies: {', '.join(sorted(bodies))})"
                )

    def gating_joints(self, wiring: Wiring) -> tuple[int, ...]:
        """Indices (wiring order) of the drivers that gate a lock-step tick."""
        names = [j.joint for j in wiring.joints]
        chosen = self.rig.lockstep_motors
        if chosen is None:
            return tuple(range(len(names)))
        unknown = [n for n in chosen if n not in names]
        if unknown:
            raise ConfigError(
                f"rig.lockstep_motors: {', '.join(unknown)} not a joint of {self.wiring} "
                f"(joints: {', '.join(names)})"
            )
        return tuple(i for i, n in enumerate(names) if n in chosen)

    def _check_faults(self, wiring: Wiring) -> None:
        faults, problems = self.faults, []
        if faults.on_buses and self.bus.timing is None:
            problems.append(
                "bus and node faults need a timed bus: set bus.timing (e.g. "
                "bus: {timing: {bitrate: 1000000}}) or give --bitrate"
            )
        if self.simulated_bus and self.bus.kind != "virtual":
            problems.append(
                f"a timed bus in lock-step runs on simulated time in one process: use bus kind "
                f"virtual (not {self.bus.kind}), or mode realtime"
            )
        if faults.drivers and self.mode == "lockstep" and self.bus.timing is None:
            problems.append(
                "driver faults in lock-step need a timed bus (bus.timing or --bitrate): on its "
                "simulated time the controller can tell a dead driver from a slow peer"
            )
        for bus in set(faults.buses) - {*wiring.buses, ALL_BUSES}:
            problems.append(f"faults for bus {bus!r}: not a bus of the wiring ({wiring.buses})")
        for node in set(faults.nodes) - {"controller", "rig"}:
            problems.append(f"faults for node {node!r}: the nodes are controller and rig")
        joints = {j.joint for j in wiring.joints}
        for driver in faults.drivers:
            if driver.joint not in joints:
                problems.append(f"driver fault on {driver.joint!r}: no such joint ({joints})")
        if problems:
            raise ConfigError("\n".join(problems))

    def sensor_bus_of(self, wiring: Wiring) -> str:
        return self.sensor_bus or wiring.buses[0]


def _motor_frame_ids(joint: WiredJoint) -> range:
    """The 11-bit ids a motor's commands use: MIT its id (its replies share master id 0, which
    no sensor frame uses); ODrive its node's 32 ids (node << 5 | cmd)."""
    if isinstance(joint.motor.protocol, OdriveProtocol):
        return range(joint.can_id << 5, (joint.can_id + 1) << 5)
    return range(joint.can_id, joint.can_id + 1)


def _check_sensor_ids(wiring: Wiring, sensor_bus: str) -> None:
    problems = []
    for joint in (j for j in wiring.joints if j.bus == sensor_bus):
        ids = _motor_frame_ids(joint)
        for sensor_id in sorted(SENSOR_FRAME_IDS):
            if sensor_id in ids:
                problems.append(
                    f"joint {joint.joint!r} ({joint.motor.protocol.kind} id {joint.can_id}) uses "
                    f"frame id {sensor_id:#05x}, which the sensor nodes send on {sensor_bus!r}"
                )
    if problems:
        raise ConfigError("\n".join(problems))


def load_experiment(path: Path) -> Experiment:
    """An experiment file, its wiring relative to it, its robot's walking defaults under its
    `walk` keys (`with_walk_defaults`)."""
    data = read_yaml(path)
    if isinstance(data, dict) and isinstance(data.get("wiring"), str):
        wiring = Path(data["wiring"])
        data = {**data, "wiring": wiring if wiring.is_absolute() else path.parent / wiring}
    return validate(Experiment, with_walk_defaults(data), str(path))


def with_walk_defaults(data: Any) -> Any:
    """An experiment's keys with the wired robot's walking defaults (its description's `walk`
    file) under its `walk` keys, merged key by key. Unchanged where the robot has none, or
    where the wiring or the keys cannot be read: validation then names the problem."""
    if not isinstance(data, dict) or not isinstance(data.get("walk", {}), dict):
        return data
    wiring = data.get("wiring", DEFAULT_WIRING)
    if not isinstance(wiring, str | Path):
        return data
    try:
        description = load_wiring(Path(wiring)).description
    except ConfigError:
        return data  # the wiring's own error comes when the experiment loads it
    defaults = walk_defaults(description)
    if not defaults:
        return data
    return {**data, "walk": merged(defaults, data.get("walk", {}))}


def walk_defaults(description: RobotDescription) -> dict[str, Any]:
    """The robot's walking defaults, the keys of its `walk` file ({} without one)."""
    if description.walk is None:
        return {}
    defaults = read_yaml(description.walk)
    if not isinstance(defaults, dict):
        raise ConfigError(
            f"{description.walk}: expected the keys of a walk section, got {defaults!r}"
        )
    return defaults


def merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """`over`'s keys on top of `base`'s, recursing into the sections both have."""
    result = dict(base)
    for key, value in over.items():
        below = result.get(key)
        both = isinstance(below, dict) and isinstance(value, dict)
        result[key] = merged(below, value) if both else value  # type: ignore[arg-type]
    return result
