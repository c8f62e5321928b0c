"""Sweep throughput: the same N cells run with one worker, then with two, side by side in one
run; target: two workers take ≤ 0.6 × N × one run's wall time (a run: its whole `hil run`
process, interpreter start included). Beside it, the machine's floor: two processes of fixed
work at once against one alone (on a host that lends its vCPUs elsewhere, two workers can do
no better than that ratio).

Run: .venv/bin/python -m bench.bench_sweep [N] [SIMULATED_S]
"""

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.timing import machine_line
from hil.sweep.engines import LocalEngine
from hil.sweep.runner import run_sweep
from hil.sweep.spec import load_sweep

TIMEOUT_S = 1800.0
FIXED_WORK = "sum(i * i for i in range(30_000_000))"
"""Pure-Python work of a few seconds, the kind a lock-step tick is made of."""


def fixed_work_s(copies: int) -> float:
    """Wall time of `copies` processes each doing FIXED_WORK at once."""
    started = time.perf_counter()
    processes = [subprocess.Popen([sys.executable, "-c", FIXED_WORK]) for _ in range(copies)]
    for process in processes:
        process.wait()
    return time.perf_counter() - started


def machine_floor() -> str:
    alone_s, two_s = fixed_work_s(1), fixed_work_s(2)
    return (
        f"machine floor: fixed work {alone_s:.1f} s alone, two copies at once {two_s:.1f} s "
        f"(best total/(N·run) with two workers here now: {two_s / (2 * alone_s):.2f})"
    )


def sweep_file(folder: Path, n: int, simulated_s: float) -> Path:
    """N cells: the speeds 0.1 ... 0.1 N m/s (distinct runs of equal length)."""
    speeds = ", ".join(f"{0.1 * (i + 1):.1f}" for i in range(n))
    path = folder / "throughput.yaml"
    path.write_text(
        f"base: {{walk: {{duration_s: {simulated_s}}}, telemetry: {{enabled: false}}}}\n"
        f"axes: {{walk.speed_m_s: [{speeds}]}}\n"
    )
    return path


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 6
    simulated_s = float(sys.argv[2]) if len(sys.argv) > 2 else 3.0
    print(machine_line())
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary)
        the_sweep = load_sweep(sweep_file(folder, n, simulated_s))
        print(f"{n} cells of {simulated_s:g} s simulated (lock-step, virtual bus, telemetry off)")
        print(
            f"{'workers':>8}{'total s':>10}{'run p50 s':>11}{'run p99 s':>11}{'total/(N·run)':>15}"
        )
        single_s = None
        for workers in (1, 2):
            started = time.perf_counter()
            outcome = run_sweep(
                the_sweep, folder / f"w{workers}", LocalEngine(workers, (), TIMEOUT_S)
            )
            total_s = time.perf_counter() - started
            runs = np.array([float(r["process_s"]) for r in outcome.rows])
            if single_s is None:
                single_s = float(np.median(runs))  # one run alone: the one-worker pass
            print(
                f"{workers:>8}{total_s:>10.1f}{np.median(runs):>11.1f}"
                f"{np.percentile(runs, 99):>11.1f}{total_s / (n * single_s):>15.2f}"
            )
    print(machine_floor())


if __name__ == "__main__":
    main()
