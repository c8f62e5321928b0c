"""The H-LIP stepping law alone under a push: on the ideal LIP (point mass at the gait's COM
height, massless legs, the foot placed anywhere within the step limit at the planned end of the
step), which pushes at mid-step does the law recover? The walker's own limit is then whatever
separates it from this model (docs/controllers.md, "Push recovery over the HIL path").

LIP under a horizontal force F on the mass m:  p̈ = λ² p + F / m  (p: mass from stance foot).
Each step lasts T; at its end the foot lands at u = clip(u* + K (x⁻ − x*), ±u_max) from the
old one (the gait's law, its speed at 0.5 m/s: the slow poles), p⁺ = p⁻ − u.

Run: .venv/bin/python -m bench.bench_lip_push
"""

from dataclasses import dataclass

import configs
from controller.gait import GaitParams
from controller.hlip import Hlip
from controller.robot_model import RobotModel
from hil.config.wiring import load_wiring

SPEED_M_S = 0.5
PUSH_DURATIONS_S = (0.1, 0.3)
IMPULSES_N_S = (10.0, 20.0, 30.0, 40.0, 60.0)
PUSH_PHASE = 0.5
"""The push starts this fraction into the third step."""
DT_S = 1e-3
RUN_S = 8.0
FALLEN_M = 1.0
"""|p| past this (the mass a metre from its foot) counts as a fall."""


def walker_mass_kg() -> float:
    wiring = load_wiring(configs.path("robots/rabbit/wiring.yaml"))
    return RobotModel(wiring.description).total_mass_kg


@dataclass(frozen=True)
class Walk:
    recovered: bool
    """The mass stayed within a metre of its stance foot and ended near the orbit's speed."""
    steps: list[tuple[float, float, float]]
    """(time s, pre-impact velocity m/s, step length m) of each step from the push on."""


def walk(hlip: Hlip, max_step_m: float, mass_kg: float, force_n: float, push_s: float) -> Walk:
    """Walk 8 s at 0.5 m/s from the orbit, pushed `PUSH_PHASE` into the third step."""
    u_star, p_star, v_star = hlip.orbit(SPEED_M_S)
    p, v = p_star - u_star, v_star  # just after a touchdown on the orbit
    step_start, count, push_start = 0.0, 0, None
    steps: list[tuple[float, float, float]] = []
    for k in range(int(RUN_S / DT_S)):
        t = k * DT_S
        if (
            count == 3
            and push_start is None
            and t - step_start >= PUSH_PHASE * hlip.step_duration_s
        ):
            push_start = t
        pushing = push_start is not None and push_start <= t < push_start + push_s
        v += (hlip.lam**2 * p + (force_n / mass_kg if pushing else 0.0)) * DT_S
        p += v * DT_S
        if t - step_start >= hlip.step_duration_s:
            u = min(max(hlip.step_length(p, v, SPEED_M_S), -max_step_m), max_step_m)
            if push_start is not None:
                steps.append((t, v, u))
            p -= u
            step_start, count = t, count + 1
        if abs(p) > FALLEN_M:
            return Walk(False, steps)
    return Walk(abs(v - v_star) < 0.2, steps)


def main() -> None:
    gait = GaitParams()
    hlip = Hlip(gait.com_height_m, gait.step_duration_s, poles=gait.step_to_step_poles)
    mass = walker_mass_kg()
    print(
        f"H-LIP law on the ideal LIP: z0 {gait.com_height_m} m, T {gait.step_duration_s} s, "
        f"step limit {gait.max_step_length_m} m, m {mass:.1f} kg, {SPEED_M_S} m/s, "
        f"pushed at {PUSH_PHASE} of a step"
    )
    print(
        f"{'impulse N·s':>12}"
        + "".join(f"{f'{d:g} s fwd':>10}{f'{d:g} s back':>11}" for d in PUSH_DURATIONS_S)
    )
    for impulse in IMPULSES_N_S:
        cells = []
        for duration in PUSH_DURATIONS_S:
            for sign in (1.0, -1.0):
                run = walk(hlip, gait.max_step_length_m, mass, sign * impulse / duration, duration)
                cells.append("recovers" if run.recovered else "falls")
        row = "".join(f"{c:>10}{d:>11}" for c, d in zip(cells[::2], cells[1::2], strict=True))
        print(f"{impulse:>12.0f}{row}")
    example = walk(hlip, gait.max_step_length_m, mass, 100.0, 0.3)
    print("\nits steps after 100 N × 0.3 s forward (time s, pre-impact velocity m/s, step m):")
    for t, v, u in example.steps[:4]:
        print(f"{t:8.3f}{v:8.3f}{u:8.3f}")


if __name__ == "__main__":
    main()
