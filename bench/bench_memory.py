"""Long runs stay flat: a real-time run over udp_multicast (each node its own process), the
walker held on the gantry under the standby PD so that the run lasts however the deadlines
go on this machine (every tick still runs the I/O, the estimator, the records and telemetry).
Prints each node's resident memory after its first 100 ticks and at the end, and the growth
per minute: the target is ≤ 1 MB/min. A progress line every minute.

    .venv/bin/python -m bench.bench_memory [--duration-s 600] [--walk]
"""

import argparse
import time

from bench.timing import machine_line
from controller.walk_run import WalkConfig
from hil.cli.summary import outcome
from hil.config.experiment import Experiment
from hil.runtime.launch import HilSession
from hil.runtime.node import RSS_AFTER_TICKS

STALE_LIMIT_S = 10.0
"""Widened, as in bench_hil: this machine stalls for tens of ms."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration-s", type=float, default=600.0)
    parser.add_argument("--walk", action="store_true", help="walk instead of standing held")
    parser.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime")
    args = parser.parse_args()
    print(machine_line())
    hold_s = WalkConfig().hold_s if args.walk else args.duration_s + 1.0
    walk = WalkConfig(duration_s=args.duration_s, hold_s=hold_s)
    experiment = Experiment(
        mode=args.mode, bus={"kind": "udp_multicast"}, walk=walk, stale_limit_s=STALE_LIMIT_S
    )
    session = HilSession(experiment)
    started = time.monotonic()
    shown = [0.0]

    def progress(tick: int, n_ticks: int) -> None:
        if time.monotonic() - shown[0] >= 60.0:
            shown[0] = time.monotonic()
            print(
                f"  {time.monotonic() - started:6.0f} s wall: tick {tick} of {n_ticks}", flush=True
            )

    session.progress = progress
    result = session.run()
    what = "walking" if args.walk else "held on the gantry (standby PD)"
    print(
        f"\n{args.mode} over udp_multicast, {args.duration_s:g} s, {what}: {outcome(result)}; "
        f"wall {result.wall_s:.0f} s"
    )
    header = f"{'node':<12}{'ticks':>9}{'RSS start MB':>14}{'RSS end MB':>12}"
    print(f"{header}{'grown MB':>10}{'MB/min':>8}")
    for role, report in (("controller", result.controller), ("rig", result.rig)):
        if report is None:
            print(f"{role:<12} no report: {result.errors.get(role)}")
            continue
        stats = report.stats
        minutes, grown = stats.rss_minutes, stats.rss_end_mb - stats.rss_start_mb
        print(
            f"{role:<12}{report.ticks:>9}{stats.rss_start_mb:>14.1f}{stats.rss_end_mb:>12.1f}"
            f"{grown:>10.2f}{grown / minutes:>8.3f}   misses {stats.deadline_misses}, "
            f"skipped {stats.skipped_ticks}"
        )
    print(f"(start: after the first {RSS_AFTER_TICKS} ticks; per minute of wall time)")


if __name__ == "__main__":
    main()
