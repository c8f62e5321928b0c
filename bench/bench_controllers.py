"""CLF-QP and TSC-QP on the walker: build, solve and whole-tick times per QP backend, side by
side in one run, plus each backend's accuracy against DAQP's exact active-set solution.

The states are a generated 2 s sequence at 1 kHz: the walker on its left foot, joints swinging
(±0.15 rad at 1.5 Hz), stance foot at rest, tracking walking outputs (COM height, torso pitch,
swing foot relative to stance foot).

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_controllers)
"""

import gc
import time
from pathlib import Path

import numpy as np

from bench.timing import machine_line
from controller.clf_qp import ClfQp
from controller.outputs import ComHeight, FramePitch, RelativePosition
from controller.qp import available_backends, make_backend
from controller.robot_description import load_robot_description
from controller.robot_model import RobotModel
from controller.trajectories import Desired, constant
from controller.tsc_qp import TscQp
from motor_models.catalog import default_catalog
from motor_models.envelope import TorqueEnvelope

DESCRIPTION = load_robot_description(Path(__file__).parents[1] / "configs/robots/rabbit.yaml")
N_TICKS = 2000


def state_sequence(robot: RobotModel) -> list[tuple[np.ndarray, np.ndarray]]:
    nominal = np.array([0.25, -0.5, -0.35, 0.6])
    states = []
    for k in range(N_TICKS):
        t = k * 1e-3
        phase = 2 * np.pi * 1.5 * t + np.arange(4)
        joints = nominal + 0.15 * np.sin(phase)
        joint_rates = 0.15 * 2 * np.pi * 1.5 * np.cos(phase)
        q = np.concatenate([[0.0, 0.0, 0.05 * np.sin(phase[0])], joints])
        q[:2] -= robot.compute(q, np.zeros(robot.nv)).frames["left_foot"].position[[0, 2]]
        v = np.concatenate([[0.0, 0.0, 0.05 * 2 * np.pi * 1.5 * np.cos(phase[0])], joint_rates])
        jac = robot.compute(q, v).frames["left_foot"].linear_jacobian[[0, 2]]
        v[:2] -= np.linalg.solve(jac[:, :2], jac @ v)  # base velocity that keeps the foot still
        states.append((q, v))
    return states


def desired(k: int) -> dict[str, Desired]:
    s = k / N_TICKS
    return {
        "com_height": constant([0.70]),
        "torso_pitch": constant([0.05]),
        "swing_foot": Desired(np.array([-0.2 + 0.4 * s, 0.05]), np.array([0.2, 0.0]), np.zeros(2)),
    }


def make_controller(kind: str, robot: RobotModel, backend: str) -> ClfQp | TscQp:
    envelope = TorqueEnvelope([default_catalog()["RABBIT-HD50"].envelope] * robot.nu)
    outputs = [
        ComHeight(),
        FramePitch("imu"),
        RelativePosition("right_foot", "left_foot", "xz", name="swing_foot"),
    ]
    if kind == "CLF-QP":
        return ClfQp(robot, [], outputs, envelope, epsilon=0.1, backend=backend)
    return TscQp(robot, [], outputs, envelope, backend=backend)


def run(
    kind: str, backend: str, states: list[tuple[np.ndarray, np.ndarray]]
) -> dict[str, np.ndarray]:
    robot = RobotModel(DESCRIPTION)
    controller = make_controller(kind, robot, backend)
    reference = make_backend("daqp")
    model_us, build_us, solve_us, tick_us, error, failed = [], [], [], [], [], []
    gc.disable()
    try:
        for k, (q, v) in enumerate(states):
            start = time.perf_counter()
            terms = robot.compute(q, v)
            after_model = time.perf_counter()
            result = controller.compute(terms, desired(k), ["left_foot"])
            end = time.perf_counter()
            model_us.append((after_model - start) * 1e6)
            build_us.append(result.diagnostics.build_time_s * 1e6)
            solve_us.append(result.diagnostics.solve_time_s * 1e6)
            tick_us.append((end - start) * 1e6)
            exact = reference.solve(result.problem).x[: robot.nu]
            error.append(float(np.max(np.abs(result.torque_nm - exact))))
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
    robot = RobotModel(DESCRIPTION)
    states = state_sequence(robot)
    backends = available_backends()
    print(f"\nCLF-QP / TSC-QP on the five-link walker, {N_TICKS} ticks, per backend")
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
            r = run(kind, backend, states)
            ticks[(kind, backend)] = r["tick"]
            print(
                f"{kind:<8}{backend:<9}{np.median(r['model']):>10.1f}{np.median(r['build']):>10.1f}"
                f"{np.median(r['solve']):>10.1f}{np.percentile(r['solve'], 99):>10.1f}"
                f"{np.median(r['tick']):>10.1f}{np.percentile(r['tick'], 99):>10.1f}"
                f"{r['error'].max():>14.2e}{int(r['failed'].sum()):>8}"
            )
    if "qpoases" in backends:
        print("\ntick median ratio to qpOASES (via casadi), same run:")
        for kind in ("CLF-QP", "TSC-QP"):
            base = np.median(ticks[(kind, "qpoases")])
            ratios = ", ".join(f"{b} {np.median(ticks[(kind, b)]) / base:.2f}" for b in backends)
            print(f"  {kind}: {ratios}")


if __name__ == "__main__":
    main()
