"""Fuzzing at scale: 10^6 random and edge-case frames (`hil.fuzz`) split between every decoder,
driver firmware and controller-node client; per component the frames/s, the project errors
(HilError raised, or bad frames counted) and the other exceptions, which must be 0 (a broken
invariant, a NaN torque or state, counts there too). Exits 1 if any.

Run: .venv/bin/python -m bench.bench_fuzz [--frames 1000000] [--seed 0]
"""

import argparse
import datetime
import sys
import time

from bench.timing import machine_line
from hil.fuzz import fuzz, table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000, help="in all [10^6]")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    started = time.perf_counter()
    tallies = fuzz(args.frames, args.seed)
    print(f"\nfuzz: {args.frames} frames, seed {args.seed}, {datetime.date.today()}")
    print(machine_line())
    print(table(tallies))
    print(f"wall time {time.perf_counter() - started:.0f} s (frame generation included)")
    if any(t.other for t in tallies):
        sys.exit(1)


if __name__ == "__main__":
    main()
