"""What each node publishes after its tick: the controller its measurements, commands, QP and
gait (and its buses at 10 Hz); the rig its drivers and the simulator's ground truth; both their
events. Only reads node state; the tick never waits on a subscriber (see `publisher`)."""

import mujoco
import numpy as np

from hil.bus import BusPort
from hil.controller_node import ControllerNode
from hil.rig import Rig
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import (
    BUSES,
    CONTROLLER,
    DRIVERS,
    EVENTS,
    GAIT,
    GROUND_TRUTH,
    JOINTS,
    MessageType,
)
from hil.walk_setup import pitch_rad

BUS_STATS_EVERY = 100
"""Ticks between bus statistics (10 Hz at 1 kHz)."""
STANDING = 255

CONTROLLER_TYPES: tuple[MessageType, ...] = (JOINTS, CONTROLLER, GAIT, BUSES, EVENTS)
RIG_TYPES: tuple[MessageType, ...] = (DRIVERS, GROUND_TRUTH, EVENTS)


class _NodeTelemetry:
    publisher: TelemetryPublisher

    def wait_for_subscribers(self, timeout_s: float) -> None:
        self.publisher.wait_for_subscribers(timeout_s)

    def close(self) -> None:
        self.publisher.close()


class ControllerTelemetry(_NodeTelemetry):
    def __init__(self, publisher: TelemetryPublisher, node: ControllerNode) -> None:
        self.publisher = publisher
        self.node = node
        self._steps = 0
        self._fallback = False
        self._faults = 0
        self._ticks = 0

    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None:
        node, brain, publish = self.node, self.node.brain, self.publisher.publish
        states = [c.state for c in node.clients]
        publish(
            JOINTS.name,
            time_s,
            {
                "position_rad": [s.position_rad if s else np.nan for s in states],
                "velocity_rad_s": [s.velocity_rad_s if s else np.nan for s in states],
                "torque_command_nm": brain.latest("tau"),
                "torque_lower_nm": brain.latest("lower"),
                "torque_upper_nm": brain.latest("upper"),
            },
        )
        diag = brain.last_diagnostics
        times = node.times
        publish(
            CONTROLLER.name,
            time_s,
            {
                "outputs": brain.latest("outputs"),
                "desired": brain.latest("desired"),
                "clf_value": float(brain.latest("clf")),  # type: ignore[arg-type]
                "relaxation": float(brain.latest("delta")),  # type: ignore[arg-type]
                "qp_ok": int(bool(brain.latest("ok"))),
                "qp_iterations": diag.iterations if diag else 0,
                "qp_solve_s": brain.last_qp_time_s,
                "tick_s": times.estimate_s[-1] + times.plan_s[-1] + times.qp_s[-1],
            },
        )
        planner = brain.walker.planner
        stance = int(brain.latest("stance"))  # type: ignore[call-overload]
        publish(
            GAIT.name,
            time_s,
            {
                "phase": planner.phase(time_s) if planner.state else 0.0,
                "stance": STANDING if stance < 0 else stance,
                "step_target_m": planner.state.target_m if planner.state else 0.0,
                "speed_command_m_s": float(brain.latest("speed")),  # type: ignore[arg-type]
            },
        )
        self._events(time_s, diag is not None and diag.fallback)
        self._ticks += 1
        if self._ticks % BUS_STATS_EVERY == 0:
            publish(
                BUSES.name,
                time_s,
                {
                    "sent": [p.counters.sent for p in ports.values()],
                    "received": [p.counters.received for p in ports.values()],
                    "malformed": node.counters.malformed,
                    "unknown": node.counters.unknown,
                },
            )

    def _events(self, time_s: float, fallback: bool) -> None:
        planner, publish = self.node.brain.walker.planner, self.publisher.publish
        events = planner.state.events if planner.state else []
        for event in events[self._steps :]:
            detail = f"{event.stance} stance ended, step {event.step_length_m:.3f} m"
            publish(EVENTS.name, time_s, {"kind": "touchdown", "detail": detail})
        self._steps = len(events)
        if fallback and not self._fallback:
            publish(EVENTS.name, time_s, {"kind": "qp_fallback", "detail": "QP failed"})
        self._fallback = fallback
        faults = self.node.counters.driver_faults
        if faults > self._faults:
            publish(EVENTS.name, time_s, {"kind": "fault", "detail": self.node.counters.last_error})
        self._faults = faults


class RigTelemetry(_NodeTelemetry):
    def __init__(self, publisher: TelemetryPublisher, rig: Rig) -> None:
        self.publisher = publisher
        self.rig = rig
        self._held = True
        self._timeouts = 0
        self._fell = False

    def after_tick(self, time_s: float) -> None:
        rig, publish = self.rig, self.publisher.publish
        drivers = rig.drivers
        temperature = (
            rig.thermal.temperature_c if rig.thermal is not None else np.full(len(drivers), 25.0)
        )
        publish(
            DRIVERS.name,
            time_s,
            {
                "torque_applied_nm": rig.log.torque_nm[-1],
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
