"""`hil calibrate` on the realistic emulated bench (its defaults), over hidden units of every
catalog MIT motor (each envelope parameter drawn ±20% off the datasheet): the error of each
fitted parameter, whether each true value lies inside its reported interval, and how long the
sweep takes. Tables on stdout, progress on stderr.

Run: python -m bench.bench_calibration [--units 20] [--jobs N] [--motors AK80-9,...]
"""

import argparse
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.calibration.bench_settings import BenchSettings
from hil.calibration.dyno import spread_unit
from hil.calibration.emulated import emulated_bench
from hil.calibration.fit import CONFIDENCE
from hil.calibration.procedure import Outputs, calibrate
from hil.calibration.sweep import default_plan
from motor_models.catalog import default_catalog
from motor_models.spec import MitProtocol

LIMITS = ("peak_torque_nm", "knee_speed_rad_s", "no_load_speed_rad_s", "braking_torque_nm")
TOLERANCE = {
    "peak_torque_nm": 0.02,
    "knee_speed_rad_s": 0.05,
    "no_load_speed_rad_s": 0.02,
    "braking_torque_nm": 0.02,
}


@dataclass(frozen=True)
class UnitResult:
    motor: str
    seed: int
    error: dict[str, float]
    """Per limit: the worse of the two directions' |fitted / true − 1|."""
    inside: dict[str, int]
    """Per parameter family (limits, friction, zero): true values inside their interval."""
    total: dict[str, int]
    bench_s: float
    wall_s: float
    cool_downs: int
    max_temperature_c: float
    readings: int


def calibrate_unit(motor: str, seed: int) -> UnitResult:
    datasheet = default_catalog()[motor]
    unit = spread_unit(datasheet, seed)
    settings = BenchSettings(seed=seed)
    started = time.perf_counter()
    with (
        emulated_bench(datasheet, unit, settings, f"bench{os.getpid()}") as (bench, client),
        tempfile.TemporaryDirectory() as folder,
    ):
        plan = default_plan(client.spec)
        report = calibrate(datasheet, client, plan, str(seed), Outputs(Path(folder) / "c.yaml"))
    wall_s = time.perf_counter() - started
    truth = {
        f"{side}.{limit}": float(
            getattr(unit.envelope, side).braking_limit_nm
            if limit == "braking_torque_nm"
            else getattr(getattr(unit.envelope, side), limit)
        )
        for side in ("positive", "negative")
        for limit in LIMITS
    }
    friction = bench.losses.friction
    truth["friction.coulomb_nm"] = friction.coulomb_nm
    truth["friction.viscous_nm_s_per_rad"] = friction.viscous_nm_s_per_rad
    truth["friction.zero_nm"] = bench.transducer.offset_nm
    intervals = report.fit.intervals
    error = {
        limit: max(
            abs(intervals[f"{side}.{limit}"].value / truth[f"{side}.{limit}"] - 1)
            for side in ("positive", "negative")
        )
        for limit in LIMITS
    }
    inside: dict[str, int] = {}
    total: dict[str, int] = {}
    for name, true in truth.items():
        family = "friction & zero" if name.startswith("friction") else name.split(".")[1]
        total[family] = total.get(family, 0) + 1
        hit = intervals[name].low <= true <= intervals[name].high
        inside[family] = inside.get(family, 0) + int(hit)
    sweep = report.sweep
    return UnitResult(
        motor,
        seed,
        error,
        inside,
        total,
        sweep.commands / 1000,
        wall_s,
        sweep.cool_downs,
        sweep.max_temperature_c,
        sweep.readings,
    )


def _table(headers: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    print("| " + " | ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for row in rows:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) + " |")
    print()


def report(results: list[UnitResult], confidence: float) -> None:
    motors = sorted({r.motor for r in results})
    by_motor = {m: [r for r in results if r.motor == m] for m in motors}
    print("Error of the fitted parameter (the worse direction of each unit), % of the true value:")
    print("median / max over the units, and units within tolerance (peak, no-load, braking 2%;")
    print("knee 5%)\n")
    rows = []
    for motor, units in by_motor.items():
        row = [motor, str(len(units))]
        for limit in LIMITS:
            errors = np.array([100 * u.error[limit] for u in units])
            within = int((errors <= 100 * TOLERANCE[limit]).sum())
            row.append(f"{np.median(errors):.2f} / {errors.max():.2f} ({within}/{len(units)})")
        rows.append(row)
    _table(["motor", "units", "peak", "knee", "no-load", "braking"], rows)
    print(f"True values inside their reported {confidence:.0%} interval:\n")
    families = ["peak_torque_nm", *LIMITS[1:], "friction & zero"]
    rows = []
    for motor, units in by_motor.items():
        row = [motor]
        for family in families:
            inside = sum(u.inside[family] for u in units)
            total = sum(u.total[family] for u in units)
            row.append(f"{inside}/{total}")
        rows.append(row)
    inside_all = sum(sum(u.inside.values()) for u in results)
    total_all = sum(sum(u.total.values()) for u in results)
    rows.append(["all", *["" for _ in families[:-1]], f"{inside_all}/{total_all} overall"])
    _table(["motor", "peak", "knee", "no-load", "braking", "friction & zero"], rows)
    print("The sweep: bench time (commands at 1 kHz, cool-downs included) and wall time here:\n")
    rows = []
    for motor, units in by_motor.items():
        bench_s = np.array([u.bench_s for u in units])
        wall_s = np.array([u.wall_s for u in units])
        rows.append(
            [
                motor,
                f"{np.median(bench_s):.1f} / {bench_s.max():.1f}",
                f"{np.median(wall_s):.1f} / {wall_s.max():.1f}",
                f"{int(np.median([u.readings for u in units]))}",
                str(sum(u.cool_downs for u in units)),
                f"{max(u.max_temperature_c for u in units):.0f}",
            ]
        )
    _table(
        [
            "motor",
            "bench s (median / max)",
            "wall s (median / max)",
            "readings a sample",
            "cool-downs",
            "hottest winding °C",
        ],
        rows,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--units", type=int, default=20, help="hidden units per motor")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--motors", help="comma-separated (default: every catalog MIT motor)")
    args = parser.parse_args()
    catalog = default_catalog()
    motors = (
        args.motors.split(",")
        if args.motors
        else sorted(n for n, s in catalog.items() if isinstance(s.protocol, MitProtocol))
    )
    jobs = [(motor, seed) for motor in motors for seed in range(args.units)]
    print(
        f"bench_calibration: {len(motors)} motors x {args.units} units, realistic bench "
        f"defaults, {args.jobs} processes",
        file=sys.stderr,
    )
    started = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(calibrate_unit, motor, seed) for motor, seed in jobs]
        for done, future in enumerate(as_completed(futures), start=1):
            result = future.result()
            results.append(result)
            elapsed = time.perf_counter() - started
            print(
                f"[{done}/{len(jobs)}] {result.motor} unit {result.seed}: {result.wall_s:.1f} s "
                f"(elapsed {elapsed:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    results.sort(key=lambda r: (r.motor, r.seed))
    report(results, CONFIDENCE)
    print(f"{len(results)} calibrations in {time.perf_counter() - started:.0f} s wall")


if __name__ == "__main__":
    main()
