"""The controller node's telemetry: measurements, commands, QP, gait, buses (10 Hz), events."""

import numpy as np

from hil.bus.ports import BusPort
from hil.robot.node import ControllerNode
from hil.telemetry.nodes import NodeTelemetry
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import BUSES, CONTROLLER, EVENTS, GAIT, JOINTS

BUS_STATS_EVERY = 100
"""Ticks between bus statistics (10 Hz at 1 kHz)."""
STANDING = 255


class ControllerTelemetry(NodeTelemetry):
    def __init__(self, publisher: TelemetryPublisher, node: ControllerNode) -> None:
        self.publisher = publisher
        self.node = node
        self._steps = 0
        self._fallback = False
        self._faults = 0
        self._ticks = 0

    def after_tick(self, time_s: float, ports: dict[str, BusPort]) -> None:
        if not self.node.ready:  # no tick computed yet: nothing to report
            return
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
