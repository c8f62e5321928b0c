"""ODRI Bolt's walking report, in the direct loop (simulated time, ground truth): the cells of
configs/sweeps/bolt_walk.yaml (both controllers, 60 s each: stepping in place, 0.4 and
-0.2 m/s, ±0.15 m/s sideways, the speed profile 0 → 0.4 → -0.2 m/s), then pushes of 0.1 s at
mid-step while stepping in place, from each side, as fractions of Bolt's weight. The same
cells over the HIL path: `hil sweep run configs/sweeps/bolt_walk.yaml`.

Run: .venv/bin/python -m bench.bench_bolt [--duration-s 60] [--push-s 20]
     [--push-fractions 0.125,0.25,0.5,0.75]   (--duration-s 0: the push table alone)
"""

import argparse
import time

import configs
from bench.timing import machine_line
from controller.robot_model import RobotModel
from controller.walk_run import Push, WalkConfig, WalkLog, segment_speeds
from hil.config.experiment import Experiment
from hil.config.wiring import load_wiring
from hil.rig.direct import run_direct
from hil.sweep.spec import load_sweep

WIRING = load_wiring(configs.path("robots/bolt/wiring.yaml"))
PUSH_FRACTIONS = (0.125, 0.25, 0.5, 0.75)
"""Push forces as fractions of Bolt's weight (12.3 N), for 0.1 s."""
PUSH_SIDES = {"behind": (1.0, 0.0), "front": (-1.0, 0.0), "right": (0.0, 1.0), "left": (0.0, -1.0)}
"""Where the push comes from → the force's direction (x, y) in world."""


def _run(config: WalkConfig) -> tuple[WalkLog, float]:
    start = time.perf_counter()
    log = run_direct(WIRING.description, WIRING, config)
    return log, time.perf_counter() - start


def _result(log: WalkLog) -> str:
    return "walked" if log.fall_reason is None else f"FELL {log.fall_time_s:.1f} s"


def _command(config: WalkConfig) -> str:
    if config.speed_profile:
        steps = "→".join(f"{s.speed_m_s:g}" for s in config.speed_profile)
        return f"{config.speed_m_s:g}→{steps}"
    return f"{config.speed_m_s:g}, {config.lateral_speed_m_s:g}"


def walking_table(duration_s: float) -> None:
    print(f"\nBolt, direct loop, {duration_s:g} s per run (configs/sweeps/bolt_walk.yaml's cells)")
    print(
        f"{'QP':<4}{'command m/s (x, y)':<20}{'result':<12}{'v_x m/s':>9}{'v_y m/s':>9}"
        f"{'heading end':>13}{'max':>7}{'worst RMS':>11}{'wall s':>8}"
    )
    for cell in load_sweep(configs.path("sweeps/bolt_walk.yaml")).cells:
        walk = Experiment.model_validate(cell.experiment).walk
        config = walk.model_copy(update={"duration_s": duration_s})
        log, wall_s = _run(config)
        end_deg, largest_deg = log.heading_deg()
        rms = max(log.tracking_rms().values())
        speed = log.mean_speed_m_s()
        if config.speed_profile:
            segments = [v for *_, v in segment_speeds(config, log.time_s, log.com_x_m)]
            speed_text = "/".join(f"{v:.2f}" for v in segments)
        else:
            speed_text = f"{speed:.3f}"
        print(
            f"{config.controller:<4}{_command(config):<20}{_result(log):<12}{speed_text:>9}"
            f"{log.mean_lateral_speed_m_s():>9.3f}{end_deg:>+12.1f}°{largest_deg:>6.1f}°"
            f"{rms:>11.4f}{wall_s:>8.1f}"
        )


def push_table(duration_s: float, fractions: tuple[float, ...]) -> None:
    weight_n = RobotModel(WIRING.description).total_mass_kg * 9.81
    print(
        f"\nBolt, direct loop, pushes of 0.1 s at mid-step (phase 0.5 after the first "
        f"touchdown from 3 s), stepping in place, {duration_s:g} s; weight {weight_n:.2f} N"
    )
    print(f"{'QP':<4}{'side':<8}" + "".join(f"{f:>14g} W" for f in fractions))
    base = Experiment.model_validate(
        load_sweep(configs.path("sweeps/bolt_walk.yaml")).cells[0].experiment
    ).walk
    for controller in ("tsc", "clf"):
        for side, (x, y) in PUSH_SIDES.items():
            cells = []
            for fraction in fractions:
                force_n = fraction * weight_n
                push = Push(
                    time_s=3.0,
                    phase=0.5,
                    force_n=x * force_n,
                    lateral_force_n=y * force_n,
                    duration_s=0.1,
                )
                config = base.model_copy(
                    update={"controller": controller, "duration_s": duration_s, "pushes": [push]}
                )
                log, _ = _run(config)
                cells.append(f"{force_n:.2f} N {'ok' if log.fall_reason is None else 'FELL'}")
            print(f"{controller:<4}{side:<8}" + "".join(f"{c:>16}" for c in cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--push-s", type=float, default=20.0)
    parser.add_argument(
        "--push-fractions",
        type=lambda text: tuple(float(f) for f in text.split(",")),
        default=PUSH_FRACTIONS,
        help="the pushes as fractions of Bolt's weight, comma-separated",
    )
    args = parser.parse_args()
    print(machine_line())
    if args.duration_s > 0:
        walking_table(args.duration_s)
    push_table(args.push_s, args.push_fractions)


if __name__ == "__main__":
    main()
