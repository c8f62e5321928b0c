"""The controller node: the robot seen only through CAN. Bus-free: the runtime's loop hands it
the frames it receives and sends the frames it returns (`hil.runtime.node.Node`).

Per tick: the motor clients' latest replies and the sensor nodes' latest samples, aged and
held or extrapolated when some are missing (`hil.robot.link_health`) → the estimator
(`controller.estimation.LegOdometry`: orientation and rate from the IMU, base position and
velocity from the stance leg) → the same walking tick as the direct loop (`WalkBrain`) → one
torque command per motor. Nothing here reads the simulator.
"""

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from controller.estimation import LegOdometry
from controller.walk_brain import WalkBrain
from controller.walk_run import WalkConfig, WalkTick
from hil.config.wiring import Wiring
from hil.histogram import Histogram
from hil.robot.link_health import DEFAULT_STALE_LIMIT_S, LinkHealth
from hil.robot.motor_client import MotorClient, make_client, reported_derating
from hil.runtime.node import NODE_RECORDS
from motor_models.errors import ProtocolError
from motor_models.frames import CanFrame, FrameLike
from motor_models.protocols.sensors import (
    SENSOR_FRAME_IDS,
    ContactSample,
    ImuAssembler,
    ImuOrientation,
    ImuRate,
    ImuSample,
    decode_sensor,
)

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
Outgoing = list[tuple[str, CanFrame]]
"""(logical bus, frame) pairs to send, in order."""
STOP_GRACE_S = 0.1
"""After a joint has failed, how long stop commands go on before the run ends."""
ENABLE_RETRY_TICKS = 10
"""Before every motor is heard: how often enter-motor-mode is re-sent to the silent ones."""
COMMAND_LATENCY_TICKS = 1
"""A command computed from the replies of tick k is applied by the drivers from tick k + 1."""


@dataclass(slots=True)
class ControllerCounters:
    received: int = 0
    malformed: int = 0
    """Frames from a known node that do not decode (counted; the last good state is kept)."""
    unknown: int = 0
    """Frames no client or sensor decoder claims."""
    driver_faults: int = 0
    """Replies whose error code reports a driver fault."""
    sequence_jumps: int = 0
    last_error: str = ""


class TickTiming:
    """Where each computed tick's time went, as histograms (fixed memory however long the run):
    estimation, planning, the QP (ticks that solved one) and the sum."""

    def __init__(self) -> None:
        self.estimate_s = Histogram()
        self.plan_s = Histogram()
        self.qp_s = Histogram()
        self.compute_s = Histogram()

    def add(self, tick: "ControllerTick") -> None:
        qp_s = tick.walk.qp_time_s
        self.estimate_s.add(tick.estimate_s)
        self.plan_s.add(tick.plan_s)
        if qp_s > 0:
            self.qp_s.add(qp_s)
        self.compute_s.add(tick.estimate_s + tick.plan_s + qp_s)


@dataclass(frozen=True, slots=True)
class ControllerTick:
    """One computed tick of the controller node, the record its report and telemetry read: the
    walking tick's record, the joint positions as the motors reported them, and where the
    time went (the QP's share is `walk.qp_time_s`)."""

    walk: WalkTick
    joint_position_rad: FloatArray
    q: FloatArray
    """The estimated configuration (leg odometry), the robot model's coordinates."""
    estimate_s: float
    """Link health, leg odometry and the model terms."""
    plan_s: float
    """Gait planner and the rest of the walking tick, QP excluded."""


class ControllerNode:
    role = "controller"
    serves = False

    def __init__(
        self,
        wiring: Wiring,
        config: WalkConfig,
        sensor_bus: str,
        stale_limit_s: float = DEFAULT_STALE_LIMIT_S,
    ) -> None:
        self.wiring = wiring
        self.sensor_bus = sensor_bus
        self.dt_s = config.dt_s
        self._cycles = 0
        description = wiring.description
        # a tick's command reaches the drivers at their next step, one tick after the replies
        # it was computed from, as on hardware: its bounds are predicted for then
        self.brain = WalkBrain(
            description,
            wiring.joint_envelope(),
            config,
            NODE_RECORDS,
            COMMAND_LATENCY_TICKS * config.dt_s,
        )
        self.clients = [make_client(joint) for joint in wiring.joints]
        self._clients_on = {
            bus: [c for c in self.clients if c.joint.bus == bus] for bus in wiring.buses
        }
        self.estimator = LegOdometry(
            self.brain.robot,
            description.imu_frame,
            description.feet,
            description.foot_ground_height_m,
        )
        contact_points = wiring.description.contact_points
        self._n_contacts = len(contact_points)
        self._contact_index = {
            side: contact_points.index(f) for side, f in description.feet.items()
        }
        self._imu = ImuAssembler()
        self.imu: ImuSample | None = None
        self.contact: ContactSample | None = None
        self._answered: set[int] = set()
        self._imu_fresh = self._contact_fresh = False
        self.counters = ControllerCounters()
        self.last: ControllerTick | None = None
        """The latest computed tick's record (telemetry reads it)."""
        self.timing = TickTiming()
        self.health = LinkHealth([j.joint for j in wiring.joints], stale_limit_s)
        self._last_tau = np.zeros(len(self.clients))

    # --- frames ------------------------------------------------------------------------------
    def begin(self) -> Outgoing:
        """Enter motor mode on every motor."""
        return self.enable_frames()

    def finish(self) -> Outgoing:
        """Leave motor mode on every motor."""
        return self.disable_frames()

    def respond(self) -> Outgoing:
        return []

    def publish(self) -> Outgoing:
        return []

    def after_closing(self) -> None:
        pass

    def enable_frames(self) -> Outgoing:
        return _outgoing(self.clients, lambda c: c.enable_frames())

    def disable_frames(self) -> Outgoing:
        return _outgoing(self.clients, lambda c: c.disable_frames())

    def enable_unheard_frames(self) -> Outgoing:
        """Enter motor mode again on the motors not heard from yet (a lost first frame)."""
        unheard = [c for c in self.clients if c.state is None]
        if unheard:
            names = ", ".join(c.joint.joint for c in unheard)
            logger.info("not heard yet: %s; entering motor mode again", names)
        return _outgoing(unheard, lambda c: c.enable_frames())

    def receive(self, bus: str, frame: FrameLike) -> None:
        """Route one received frame to its motor client or sensor decoder; never raises on bad
        bytes (they are counted, with the last problem kept in `counters.last_error`). A motor
        has answered the tick only once its reply has decoded: a malformed one is no answer."""
        self.counters.received += 1
        for client in self._clients_on.get(bus, ()):
            if client.accepts(frame):
                try:
                    state = client.handle(frame)
                except ProtocolError as exc:
                    self._malformed(f"{bus}: reply for {client.joint.joint}: {exc}")
                    return
                if client.answers_tick(frame):
                    self._answered.add(id(client))
                if state is not None and state.error is not None:
                    self.counters.driver_faults += 1
                    self.counters.last_error = f"{client.joint.joint}: driver fault {state.error}"
                return
        if bus == self.sensor_bus and frame.arbitration_id in SENSOR_FRAME_IDS:
            self._sensor(bus, frame)
            return
        self.counters.unknown += 1
        self.counters.last_error = f"{bus}: frame {frame.arbitration_id:#05x} from no known node"

    def _sensor(self, bus: str, frame: FrameLike) -> None:
        try:
            message = decode_sensor(frame, self._n_contacts)
        except ProtocolError as exc:
            self._malformed(f"{bus}: {exc}")
            return
        if isinstance(message, ContactSample):
            self.contact, self._contact_fresh = message, True
            return
        assert isinstance(message, ImuOrientation | ImuRate)
        jumps = self._imu.sequence_jumps
        sample = self._imu.push(message)
        self.counters.sequence_jumps += self._imu.sequence_jumps - jumps
        if sample is not None:
            self.imu, self._imu_fresh = sample, True

    def _malformed(self, message: str) -> None:
        self.counters.malformed += 1
        self.counters.last_error = message

    # --- state -------------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Every motor and both sensor nodes have been heard from at least once."""
        return (
            all(c.state is not None for c in self.clients)
            and self.imu is not None
            and self.contact is not None
        )

    @property
    def gated(self) -> bool:
        """Every motor has answered, and both sensors published, since the last command."""
        return len(self._answered) == len(self.clients) and self._imu_fresh and self._contact_fresh

    @property
    def quiescent(self) -> bool:
        return False

    @property
    def waiting_for(self) -> str:
        return "no full reply"

    def finished(self, time_s: float) -> bool:
        """A joint or sensor failed, and the stop commands have had their time."""
        failed_s = self.health.failure_s
        return failed_s is not None and time_s - failed_s >= STOP_GRACE_S

    # --- the tick ----------------------------------------------------------------------------
    def cycle(self, time_s: float) -> Outgoing:
        """Estimate, plan, solve; the torque commands of this tick. Once a joint or sensor has
        failed (`health.failure`), every tick's frames are the stop commands. Before every
        motor and sensor has been heard (a lost first frame on a lossy bus), enter motor mode
        is sent again to the silent motors every `ENABLE_RETRY_TICKS`."""
        self._cycles += 1
        if not self.ready:
            retry = self._cycles % ENABLE_RETRY_TICKS == 0
            return self.enable_unheard_frames() if retry else []
        assert self.imu is not None and self.contact is not None
        started = time.perf_counter()
        clients = self.clients
        answered = [id(c) in self._answered for c in clients]
        sensors = {"imu": self._imu_fresh, "contact": self._contact_fresh}
        ages = self.health.ages_s(time_s, answered, sensors)
        self._answered.clear()
        self._imu_fresh = self._contact_fresh = False
        if self.health.failure is not None:
            return self.disable_frames()
        states = [c.state for c in clients]
        joint_qd = np.array([s.velocity_rad_s for s in states if s is not None])
        joint_q = np.array([s.position_rad for s in states if s is not None]) + joint_qd * ages
        q, v = self.estimator.estimate(
            joint_q,
            joint_qd,
            self.imu.orientation_wxyz,
            self.imu.angular_velocity_rad_s,
            self.brain.stance,
        )
        terms = self.brain.robot.compute(q, v)
        estimated = time.perf_counter()
        contact = {side: self.contact.contact[i] for side, i in self._contact_index.items()}
        derating = np.array(
            [reported_derating(c.joint, s) for c, s in zip(clients, states, strict=True)]
        )
        walk = self.brain.tick(time_s, terms, joint_qd, contact, derating)
        tau = walk.torque_nm
        done = time.perf_counter()
        positions = np.array([s.position_rad for s in states if s is not None])
        plan_s = done - estimated - walk.qp_time_s
        self.last = ControllerTick(walk, positions, q, estimated - started, plan_s)
        self.timing.add(self.last)
        reported = [
            s.torque_nm if s is not None and fresh else float("nan")
            for s, fresh in zip(states, answered, strict=True)
        ]
        again = [clients[i] for i in self.health.not_driving(self._last_tau, reported)]
        for client in again:
            logger.info(
                "%s: the driver reports no torque (reset?): entering motor mode again",
                client.joint.joint,
            )
            self.health.reenabled(time_s, client.joint.joint)
        outgoing = _outgoing(again, lambda c: c.enable_frames())
        self._last_tau = tau
        bounds = zip(walk.torque_lower_nm.tolist(), walk.torque_upper_nm.tolist(), strict=True)
        outgoing += [
            (c.joint.bus, frame)
            for c, t, bound in zip(clients, tau.tolist(), bounds, strict=True)
            for frame in c.torque_frames(t, bound)
        ]
        return outgoing


def _outgoing(
    clients: Sequence[MotorClient], frames_of: Callable[[MotorClient], list[CanFrame]]
) -> Outgoing:
    """Each client's frames (`frames_of(client)`), on its bus, in order."""
    return [(c.joint.bus, f) for c in clients for f in frames_of(c)]
