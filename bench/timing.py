"""Timing helpers for the benchmark scripts: medians and p99 of repeated calls, as a table."""

import gc
import platform
import time
from collections.abc import Callable

import numpy as np


def time_call_us(fn: Callable[[], object], repeats: int = 20000, warmup: int = 500) -> np.ndarray:
    """Per-call wall time in µs of `fn()`, with gc disabled during the run."""
    for _ in range(warmup):
        fn()
    samples = np.empty(repeats)
    gc.disable()
    try:
        clock = time.perf_counter_ns
        for i in range(repeats):
            start = clock()
            fn()
            samples[i] = clock() - start
    finally:
        gc.enable()
    return samples / 1000.0


def fixed_work_us(duration_us: float, repeats: int = 2000) -> np.ndarray:
    """Wall time in µs of one fixed piece of work about `duration_us` long (small-matrix numpy
    products, as a controller tick is made of), repeated: the tail this machine adds to a
    workload of that length with nothing in it to vary. A busy-wait would understate it: a
    preemption inside the wait is absorbed, only one across its end shows."""
    a, b = np.full((8, 8), 0.5), np.full((8, 4), 0.25)

    def work(n: int) -> None:
        for _ in range(n):
            (a @ b) @ b.T + a

    probe = 200
    per_product_us = float(np.median(time_call_us(lambda: work(probe), 50, 10))) / probe
    n = max(1, round(duration_us / per_product_us))
    return time_call_us(lambda: work(n), repeats, 50)


def machine_line() -> str:
    import os

    return (
        f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}"
    )


def print_table(title: str, rows: list[tuple[str, np.ndarray]]) -> None:
    """One row per measurement: median, p99 and max in µs."""
    print(f"\n{title}\n{machine_line()}")
    width = max(len(name) for name, _ in rows) + 2
    print(f"{'':<{width}}{'median µs':>11}{'p99 µs':>10}{'max µs':>10}{'n':>8}")
    for name, samples in rows:
        print(
            f"{name:<{width}}{np.median(samples):>11.2f}{np.percentile(samples, 99):>10.2f}"
            f"{samples.max():>10.1f}{len(samples):>8}"
        )
