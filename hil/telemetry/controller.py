"""The controller node's telemetry: measurements, commands, QP, gait, estimate, buses (10 Hz),
events."""

from hil.bus.ports import BusPort
from hil.robot.node import ControllerNode, ControllerTick
from hil.telemetry.nodes import NodeTelemetry
from hil.telemetry.publisher import TelemetryPublisher
from hil.telemetry.schema import BUSES, CONTROLLER, ESTIMATE, EVENTS, GAIT, JOINTS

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
        """This tick's record, when the node computed one (not before every motor is heard,
        nor after a failed joint: then only events and bus statistics)."""
        node, publish = self.node, self.publisher.publish
        last = node.last
        fresh = last is not None and last.walk.time_s == time_s
        if last is not None and fresh:
            self._tick(last)
        self._events(time_s, last is not None and fresh and last.walk.qp_fallback)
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

    def _tick(self, tick: ControllerTick) -> None:
        walk, publish, time_s = tick.walk, self.publisher.publish, tick.walk.time_s
        publish(
            JOINTS.name,
            time_s,
            {
                "position_rad": tick.joint_position_rad,
                "velocity_rad_s": walk.joint_velocity_rad_s,
                "torque_command_nm": walk.torque_nm,
                "torque_lower_nm": walk.torque_lower_nm,
                "torque_upper_nm": walk.torque_upper_nm,
            },
        )
        publish(
            CONTROLLER.name,
            time_s,
            {
                "outputs": walk.outputs,
                "desired": walk.desired,
                "clf_value": walk.clf_value,
                "relaxation": walk.relaxation,
                "qp_ok": int(walk.qp_success),
                "qp_iterations": walk.qp_iterations,
                "qp_solve_s": walk.qp_time_s,
                "tick_s": tick.estimate_s + tick.plan_s + walk.qp_time_s,
            },
        )
        publish(
            GAIT.name,
            time_s,
            {
                "phase": walk.phase,
                "stance": STANDING if walk.stance < 0 else walk.stance,
                "step_target_m": walk.step_target_m,
                "speed_command_m_s": walk.speed_command_m_s,
            },
        )
        publish(ESTIMATE.name, time_s, {"q": tick.q})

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
