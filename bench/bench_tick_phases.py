"""Where one lock-step tick's time goes: µs per phase (p50, p99, mean) over a walking run of
`hil run`'s default (lock-step, virtual bus, TSC-QP, telemetry on).

Each phase is a set of methods, timed exclusive of the other timed methods they call (a stack
of start times) and summed per tick; what a node's tick spends outside every timed method
(waiting for frames, the CAN log, the loop's bookkeeping) is its `loop` row. The wrappers cost
a little themselves: their cost per call is measured and printed beside the table, with the
run's wall time and the machine's floor.

Run: .venv/bin/python -m bench.bench_tick_phases [--duration-s 10] [--controller tsc|clf]
"""

import argparse
import functools
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np

from bench.timing import fixed_work_us, machine_line
from controller.estimation import LegOdometry
from controller.gait import GaitPlanner
from controller.qp.backends import QpBackend
from controller.robot_model import RobotModel
from controller.task import OutputQpController
from controller.walk_brain import WalkBrain
from controller.walk_run import WalkConfig
from controller.walking import WalkingController
from hil.bus.ports import BusPort
from hil.config.experiment import Experiment
from hil.rig.emulator import Rig
from hil.rig.node import RigNode
from hil.rig.plant import Plant
from hil.robot.motor_client import MitClient
from hil.robot.node import ControllerNode
from hil.runtime.clocks import LockstepClock
from hil.runtime.launch import HilSession
from hil.telemetry.controller import ControllerTelemetry
from hil.telemetry.rig import RigTelemetry
from motor_models.protocols.mit import MitCodec

PHASES: dict[str, list[tuple[type, str]]] = {
    "controller: decode replies, sensors": [(ControllerNode, "receive")],
    "controller: estimate (odometry)": [(LegOdometry, "estimate")],
    "controller: model (Pinocchio terms)": [(RobotModel, "compute")],
    "controller: predict (delay compensation)": [(WalkBrain, "_predicted")],
    "controller: plan (gait)": [(GaitPlanner, "update")],
    "controller: QP build": [(OutputQpController, "compute")],
    "controller: QP solve": [(QpBackend, "solve")],
    "controller: encode commands": [(MitClient, "torque_frames")],
    "controller: the rest of the tick": [
        (ControllerNode, "cycle"),
        (WalkBrain, "tick"),
        (WalkingController, "step"),
    ],
    "bus: send": [(BusPort, "send")],
    "bus: receive": [(BusPort, "recv")],
    "rig: route frames": [(RigNode, "receive")],
    "rig: decode commands": [(MitCodec, "decode_command")],
    "rig: drivers (firmware)": [(Rig, "answer_drivers"), (Rig, "joint_measurement")],
    "rig: encode replies": [(MitCodec, "encode_reply")],
    "rig: plant (MuJoCo step, measure)": [(Plant, "step"), (Plant, "measure")],
    "rig: the rest of the step": [(Rig, "advance")],
    "rig: sensor frames": [(Rig, "sensor_frames")],
    "telemetry": [(ControllerTelemetry, "after_tick"), (RigTelemetry, "after_tick")],
}
LOOP = {"controller": "controller: loop (wait, log, bookkeeping)", "rig": "rig: loop"}


class PhaseClock:
    """Exclusive time per phase: a timed call's time less that of the timed calls inside it."""

    def __init__(self) -> None:
        self.current: dict[str, int] = defaultdict(int)
        """ns per phase in the tick being timed."""
        self.ticks: list[dict[str, int]] = []
        self._inner: list[int] = []
        """For each timed call in progress: the ns its timed callees took."""
        self._saved: list[tuple[type, str, Any]] = []
        self._calls = 0

    def timed(self, phase: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        clock, inner, current = time.perf_counter_ns, self._inner, self.current

        @functools.wraps(fn)
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            inner.append(0)
            self._calls += 1
            start = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = clock() - start
                own = elapsed - inner.pop()
                current[phase] += own
                if inner:
                    inner[-1] += elapsed

        return wrapper

    def install(self) -> None:
        for phase, methods in PHASES.items():
            for owner, name in methods:
                self._patch(owner, name, self.timed(phase, owner.__dict__[name]))
        timed_ticks = {role: self.timed(phase, LockstepClock.tick) for role, phase in LOOP.items()}

        def node_tick(clock: LockstepClock, loop: Any) -> bool:
            """One node's tick; the controller's ends the tick (the rig's step, then its)."""
            role = loop.node.role
            going = timed_ticks[role](clock, loop)
            if role == "controller":
                self.ticks.append(dict(self.current))
                self.current.clear()
            return going

        self._patch(LockstepClock, "tick", node_tick)

    def _patch(self, owner: type, name: str, replacement: Any) -> None:
        self._saved.append((owner, name, owner.__dict__[name]))
        setattr(owner, name, replacement)

    def uninstall(self) -> None:
        for owner, name, original in reversed(self._saved):
            setattr(owner, name, original)
        self._saved.clear()

    def calls_per_tick(self) -> float:
        return self._calls / max(len(self.ticks), 1)


def wrapper_cost_ns(repeats: int = 200_000) -> float:
    """What one timed call adds over a plain one (median of 5 batches), on a clock of its own."""

    def plain() -> None:
        return None

    timed = PhaseClock().timed("wrapper probe", plain)
    costs = []
    for _ in range(5):
        start = time.perf_counter_ns()
        for _ in range(repeats):
            plain()
        bare = time.perf_counter_ns() - start
        start = time.perf_counter_ns()
        for _ in range(repeats):
            timed()
        costs.append((time.perf_counter_ns() - start - bare) / repeats)
    return float(np.median(costs))


def phase_table(ticks: list[dict[str, int]]) -> list[tuple[str, float, float, float]]:
    """(phase, p50, p99, mean) in µs per tick, in PHASES' order, then the whole tick."""
    names = [*PHASES, *LOOP.values()]
    per_tick = np.array([[tick.get(n, 0) for n in names] for tick in ticks], float) / 1e3
    rows = [
        (n, float(np.median(c)), float(np.percentile(c, 99)), float(c.mean()))
        for n, c in zip(names, per_tick.T, strict=True)
    ]
    total = per_tick.sum(axis=1)
    whole = (float(np.median(total)), float(np.percentile(total, 99)), float(total.mean()))
    return [*rows, ("whole tick", *whole)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--controller", choices=("tsc", "clf"), default="tsc")
    args = parser.parse_args()
    walk = WalkConfig(duration_s=args.duration_s, controller=args.controller)
    cost_ns = wrapper_cost_ns()
    clock = PhaseClock()
    clock.install()
    try:
        started = time.perf_counter()
        result = HilSession(Experiment(walk=walk)).run()
        wall_s = time.perf_counter() - started
    finally:
        clock.uninstall()
    skip = round((walk.hold_s + 1.0) / walk.dt_s)  # walking only: 1 s after the release
    ticks = clock.ticks[skip:]
    floor = fixed_work_us(500.0, repeats=500)
    print(
        f"\nOne lock-step tick by phase, {args.controller.upper()}-QP at 0.5 m/s, "
        f"virtual bus, telemetry on: {len(ticks)} walking ticks of {args.duration_s:g} s"
    )
    print(machine_line() + f", {time.strftime('%Y-%m-%d %H:%M')}")
    print(f"{'phase':<44}{'p50 µs':>9}{'p99 µs':>9}{'mean µs':>9}")
    for name, p50, p99, mean in phase_table(ticks):
        print(f"{name:<44}{p50:>9.1f}{p99:>9.1f}{mean:>9.1f}")
    fall = result.rig.fall_reason if result.rig is not None else None
    print(
        f"run: {'walked' if fall is None else 'fell: ' + fall}, wall {wall_s:.1f} s for "
        f"{args.duration_s:g} s simulated ({args.duration_s / wall_s:.2f}x real time, timed)"
    )
    print(
        f"timing cost: {clock.calls_per_tick():.0f} timed calls a tick at {cost_ns:.0f} ns each "
        f"(~{clock.calls_per_tick() * cost_ns / 1e3:.0f} µs of the whole tick)"
    )
    print(
        f"machine floor: fixed numpy work of ~500 µs, p50 {np.median(floor):.0f} / "
        f"p99 {np.percentile(floor, 99):.0f} µs"
    )


if __name__ == "__main__":
    main()
