"""CLF-QP and TSC-QP on the walker: build, solve and whole-tick times per QP backend, side by
side in one run, plus each backend's accuracy against DAQP's exact active-set solution.

The QPs are those of a real walking run: the direct loop walks the walker (TSC-QP, 0.5 m/s) and
every walking tick's state, desired outputs and stance are recorded (2 s after the release);
each controller and backend then solves that sequence, left- and right-stance domains alike.

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_controllers)
"""

import gc
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from unittest import mock

import numpy as np

import configs
from bench.timing import fixed_work_us, machine_line
from controller.gait import GaitParams
from controller.qp import QpError, available_backends, make_backend
from controller.robot_model import ModelTerms, RobotModel
from controller.settings import ControllerSettings
from controller.task import OutputQpController
from controller.trajectories import Desired
from controller.walk_run import WalkConfig
from controller.walking import WalkingController
from hil.config.wiring import load_wiring
from hil.rig.direct import run_direct

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))
FEET = WIRING.description.feet
TORSO_FRAME = WIRING.description.imu_frame
DESCRIPTION = WIRING.description
N_TICKS = 2000
SETTLE_S = 2.0
"""Walking time skipped before recording (release, speed ramp)."""


@dataclass(frozen=True)
class QpInput:
    """One walking tick's QP input: the state, the desired outputs, the stance foot."""

    q: np.ndarray
    v: np.ndarray
    desired: dict[str, Desired]
    stance_foot: str
    derating: np.ndarray | None
    """The drivers' thermal derating the walk's QP ran under (None: none)."""


@contextmanager
def _recording(into: list[QpInput]) -> Iterator[None]:
    """Every OutputQpController.compute call's inputs appended to `into` (the real compute runs)."""
    compute = OutputQpController.compute

    def record(
        self: OutputQpController,
        terms: ModelTerms,
        desired: Mapping[str, Desired],
        contacts: Sequence[str],
        derating: np.ndarray | None = None,
    ) -> object:
        kept = None if derating is None else derating.copy()
        into.append(QpInput(terms.q.copy(), terms.v.copy(), dict(desired), contacts[0], kept))
        return compute(self, terms, desired, contacts, derating)

    with mock.patch.object(OutputQpController, "compute", record):
        yield


def recorded_walk() -> list[QpInput]:
    """N_TICKS walking ticks of a direct-loop run, after SETTLE_S of walking."""
    config = WalkConfig(controller="tsc", speed_m_s=0.5)
    config = config.model_copy(
        update={"duration_s": config.hold_s + SETTLE_S + (N_TICKS + 1) * config.dt_s}
    )
    inputs: list[QpInput] = []
    with _recording(inputs):
        log = run_direct(WIRING.description, WIRING, config)
    if log.fall_reason:
        raise RuntimeError(f"the recording walk fell: {log.fall_reason}")
    return inputs[-N_TICKS:]


def walking_qps(kind: str, backend: str) -> tuple[RobotModel, dict[str, OutputQpController]]:
    """The walking controller's QP for each stance foot (frame name), built as the walk builds
    them (`WalkingController`: its outputs, gains and the wiring's joint envelope)."""
    walker = WalkingController(
        RobotModel(DESCRIPTION),
        "clf" if kind == "CLF-QP" else "tsc",
        WIRING.joint_envelope(),
        GaitParams(),
        FEET,
        TORSO_FRAME,
        ControllerSettings.model_validate({"backend": backend}),
    )
    return walker.robot, {FEET[stance]: qp for stance, qp in walker.controllers.items()}


def run(kind: str, backend: str, inputs: list[QpInput]) -> dict[str, np.ndarray]:
    robot, controllers = walking_qps(kind, backend)
    reference = make_backend("daqp")
    model_us, build_us, solve_us, tick_us, error, failed = [], [], [], [], [], []
    gc.disable()
    try:
        for tick in inputs:
            start = time.perf_counter()
            terms = robot.compute(tick.q, tick.v)
            after_model = time.perf_counter()
            qp = controllers[tick.stance_foot]
            result = qp.compute(terms, tick.desired, [tick.stance_foot], tick.derating)
            end = time.perf_counter()
            model_us.append((after_model - start) * 1e6)
            build_us.append(result.diagnostics.build_time_s * 1e6)
            solve_us.append(result.diagnostics.solve_time_s * 1e6)
            tick_us.append((end - start) * 1e6)
            try:
                exact = reference.solve(result.problem).x[: robot.nu]
                error.append(float(np.max(np.abs(result.torque_nm - exact))))
            except QpError:  # no exact solution to compare with (DAQP failed too)
                error.append(float("nan"))
            failed.append(not result.diagnostics.success)
    finally:
        gc.enable()
    skip = 10  # first ticks include workspace setup
    return {
        "model": np.array(model_us[skip:]),
        "build": np.array(build_us[skip:]),
        "solve": np.array(solve_us[skip:]),
        "tick": np.array(tick_us[skip:]),
        "error": np.array(error[skip:]),
        "failed": np.array(failed[skip:]),
    }


def main() -> None:
    inputs = recorded_walk()
    backends = available_backends()
    print(
        f"\nCLF-QP / TSC-QP on the five-link walker, {N_TICKS} ticks recorded from a walk "
        "(TSC-QP, 0.5 m/s), per backend"
    )
    print(machine_line())
    header = (
        f"{'ctrl':<8}{'backend':<9}{'model p50':>10}{'build p50':>10}{'solve p50':>10}"
        f"{'solve p99':>10}{'tick p50':>10}{'tick p99':>10}{'max |Δτ| N·m':>14}{'failed':>8}"
    )
    print(header)
    print("(µs; Δτ: torque against DAQP's exact solution; failed: ticks on the fallback torque)")
    ticks: dict[tuple[str, str], np.ndarray] = {}
    for kind in ("CLF-QP", "TSC-QP"):
        for backend in backends:
            r = run(kind, backend, inputs)
            ticks[(kind, backend)] = r["tick"]
            print(
                f"{kind:<8}{backend:<9}{np.median(r['model']):>10.1f}{np.median(r['build']):>10.1f}"
                f"{np.median(r['solve']):>10.1f}{np.percentile(r['solve'], 99):>10.1f}"
                f"{np.median(r['tick']):>10.1f}{np.percentile(r['tick'], 99):>10.1f}"
                f"{np.nanmax(r['error']):>14.2e}{int(r['failed'].sum()):>8}"
            )
    default = np.median(ticks[("TSC-QP", "daqp")])
    print(f"\nmachine floor: fixed numpy work, {N_TICKS} times, as long as the TSC-QP/DAQP tick's")
    for label, length in (("median", default), ("half median", default / 2)):
        floor = fixed_work_us(length, N_TICKS)
        print(
            f"  {label} ({length:.0f} µs): p50 {np.median(floor):.1f}, "
            f"p99 {np.percentile(floor, 99):.1f} µs"
        )
    if "qpoases" in backends:
        print("\ntick median ratio to qpOASES (via casadi), same run:")
        for kind in ("CLF-QP", "TSC-QP"):
            base = np.median(ticks[(kind, "qpoases")])
            ratios = ", ".join(f"{b} {np.median(ticks[(kind, b)]) / base:.2f}" for b in backends)
            print(f"  {kind}: {ratios}")


if __name__ == "__main__":
    main()
