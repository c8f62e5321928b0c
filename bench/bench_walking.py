"""The walking report: speed sweep, 1.0 m/s with one gait setting changed, push recovery and
the direct loop's real-time factor, for both controllers, in the direct loop (simulated time;
wall time only for the real-time factor and tick times); and 1.0 and 1.2 m/s against the
actuator's peak torque over the HIL path, as a sweep (configs/sweeps/peak_torque.yaml, `hil
sweep`).

Run: ./dev.sh bench   (or .venv/bin/python -m bench.bench_walking)
"""

import os
import tempfile
import time
from pathlib import Path

import numpy as np

import configs
from bench.timing import machine_line
from controller.gait import GaitParams
from controller.walk_run import Push, WalkConfig, WalkLog
from hil.config.wiring import Wiring, load_wiring
from hil.rig.direct import run_direct
from hil.sweep.engines import LocalEngine
from hil.sweep.results import format_rows
from hil.sweep.runner import run_sweep
from hil.sweep.spec import load_sweep

WIRING = load_wiring(configs.path("robots/rabbit/wiring.yaml"))
SPEEDS = (0.0, 0.25, 0.5, 0.75, 1.0, 1.2, -0.25, -0.5)
SWEEP_S = 20.0
SWEEP_TIMEOUT_S = 1800.0
PUSH_AT_S = 6.0
PUSH_RUN_S = 11.0
PEAK_TORQUE_SWEEP = configs.path("sweeps/peak_torque.yaml")
"""1.0 and 1.2 m/s × peak torque × controller over the HIL path: the catalog's RABBIT-HD50 has
90 N·m."""
CHANGES: tuple[dict[str, object], ...] = (
    {},
    {"com_height_m": 0.68},
    {"swing_x_ease": 0.0},
    {"torso_pitch_rad": 0.05},
    {"max_step_length_m": 0.42},
    {"fast_step_to_step_poles": (0.0, 0.0)},
    {"step_duration_s": 0.4},
    {"swing_height_m": 0.07},
    {"fast_step_to_step_poles": (0.12, 0.12)},
)
"""One default gait setting changed at a time, for the 1.0 m/s sensitivity table: each back to
its value in the default gait before 2026-12-14, under which 1.0 m/s fell (deadbeat stepping:
poles 0), and last the poles unscheduled as they were before 2026-12-17 (0.12 at every speed)."""


def outcome(log: WalkLog) -> str:
    return f"fell at {log.fall_time_s:.1f} s" if log.fall_reason else "walked"


def sweep(controller: str) -> None:
    print(f"\n{controller.upper()}-QP speed sweep, {SWEEP_S:.0f} s each")
    print(
        f"{'cmd m/s':>8}{'result':>22}{'mean m/s':>10}{'RMS zc mm':>10}{'RMS θ mrad':>11}"
        f"{'RMS xs mm':>10}{'RMS zs mm':>10}{'binds %':>8}{'fallback':>9}{'RTF':>6}"
    )
    for speed in SPEEDS:
        started = time.perf_counter()
        log = run_direct(
            WIRING.description,
            WIRING,
            WalkConfig(controller=controller, speed_m_s=speed, duration_s=SWEEP_S),
        )  # type: ignore[arg-type]
        wall = time.perf_counter() - started
        rms = log.tracking_rms()
        print(
            f"{speed:>8.2f}{outcome(log):>22}{log.mean_speed_m_s():>10.3f}"
            f"{1e3 * rms['com_height']:>10.1f}"
            f"{1e3 * rms['torso_pitch']:>11.1f}{1e3 * rms['swing_foot_x']:>10.1f}"
            f"{1e3 * rms['swing_foot_z']:>10.1f}{100 * log.envelope_binding_fraction():>8.1f}"
            f"{int((~log.qp_success).sum()):>9}{log.time_s[-1] / wall:>6.2f}"
        )


def swing_hip_torque_nm(log: WalkLog, wiring: Wiring) -> float:
    """Median |τ| of the swing leg's hip over the walking ticks (stance 0 = left)."""
    names = [j.joint for j in wiring.joints]
    left, right = names.index("left_hip"), names.index("right_hip")
    walking = log.walking
    swing = np.where(log.stance[walking] == 0, right, left)
    return float(np.median(np.abs(log.torque_nm[walking][np.arange(swing.size), swing])))


def one_metre_per_second(
    controller: str, title: str, cases: list[tuple[str, Wiring, GaitParams]]
) -> None:
    """1.0 m/s for each (label, wiring, gait): the outcome, speed, swing-hip torque, binding."""
    print(f"\n{controller.upper()}-QP at 1.0 m/s, {SWEEP_S:.0f} s, {title}")
    print(f"{'':>32}{'result':>22}{'mean m/s':>10}{'swing hip |τ| p50':>19}{'binds %':>8}")
    for label, wiring, gait in cases:
        config = WalkConfig(controller=controller, speed_m_s=1.0, duration_s=SWEEP_S, gait=gait)  # type: ignore[arg-type]
        log = run_direct(wiring.description, wiring, config)
        print(
            f"{label:>32}{outcome(log):>22}{log.mean_speed_m_s():>10.3f}"
            f"{swing_hip_torque_nm(log, wiring):>19.1f}"
            f"{100 * log.envelope_binding_fraction():>8.1f}"
        )


def fast_walking() -> None:
    """1.0 m/s against the actuator's peak torque over the HIL path: how much margin the default
    gait has. The cells run as `hil sweep` runs them (its results folder is kept)."""
    the_sweep = load_sweep(PEAK_TORQUE_SWEEP)
    folder = Path(tempfile.mkdtemp(prefix="bench-peak-torque-"))
    print(f"\n1.0 and 1.2 m/s against the peak torque, HIL path, 20 s ({PEAK_TORQUE_SWEEP.name})")
    outcome = run_sweep(the_sweep, folder, LocalEngine(os.cpu_count() or 1, (), SWEEP_TIMEOUT_S))
    print(format_rows(outcome.rows, the_sweep.keys))
    print(f"(results: {folder})")


def sensitivity(controller: str) -> None:
    """1.0 m/s on the catalog actuator with one gait setting changed: which ones the speed needs."""
    cases = [
        (
            ", ".join(f"{k} {v}" for k, v in c.items()) or "default gait",
            WIRING,
            GaitParams.model_validate(c),
        )
        for c in CHANGES
    ]
    one_metre_per_second(controller, "one gait setting changed", cases)


def recovers(controller: str, force_n: float) -> bool:
    config = WalkConfig(
        controller=controller,
        speed_m_s=0.5,
        duration_s=PUSH_RUN_S,  # type: ignore[arg-type]
        pushes=[Push(time_s=PUSH_AT_S, force_n=force_n, duration_s=0.1)],
    )
    return run_direct(WIRING.description, WIRING, config).fall_reason is None


def largest_push(controller: str, sign: float) -> float:
    """Bisection on the push magnitude (N) recovered at 0.5 m/s; 10 N resolution."""
    low, high = 0.0, 400.0
    if recovers(controller, sign * high):
        return high
    while high - low > 10.0:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if recovers(controller, sign * mid) else (low, mid)
    return low


def timing(controller: str) -> None:
    log = run_direct(
        WIRING.description,
        WIRING,
        WalkConfig(controller=controller, speed_m_s=0.5, duration_s=10.0),
    )  # type: ignore[arg-type]
    ticks = log.controller_time_s[log.walking] * 1e6
    print(
        f"{controller.upper()}-QP walking controller tick: p50 {np.median(ticks):.0f} µs, "
        f"p99 {np.percentile(ticks, 99):.0f} µs"
    )


def main() -> None:
    print(machine_line())
    for controller in ("clf", "tsc"):
        sweep(controller)
    fast_walking()
    for controller in ("clf", "tsc"):
        sensitivity(controller)
    print(f"\npush recovery at 0.5 m/s: 0.1 s horizontal push on the torso at t = {PUSH_AT_S} s")
    for controller in ("clf", "tsc"):
        forward, backward = largest_push(controller, 1.0), largest_push(controller, -1.0)
        print(
            f"{controller.upper()}-QP: largest recovered forward {forward:.0f} N, "
            f"backward {backward:.0f} N"
        )
    for controller in ("clf", "tsc"):
        timing(controller)


if __name__ == "__main__":
    main()
