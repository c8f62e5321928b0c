"""What a calibration tells its user: the one-page text report and the `--json` summary."""

from collections import Counter
from typing import TYPE_CHECKING, Any

from hil.calibration.limits import BOUNDS
from motor_models.spec import MotorSpec

if TYPE_CHECKING:  # the procedure writes the report it builds
    from hil.calibration.procedure import CalibrationReport

_LABELS = {
    "peak_torque_nm": "peak N·m",
    "knee_speed_rad_s": "knee rad/s",
    "no_load_speed_rad_s": "no-load rad/s",
    "braking_torque_nm": "braking N·m",
    "coulomb_nm": "Coulomb N·m",
    "viscous_nm_s_per_rad": "viscous N·m·s/rad",
    "zero_nm": "transducer zero N·m",
}


def datasheet_value(datasheet: MotorSpec, name: str) -> float | None:
    """The datasheet's figure for a fitted parameter (`positive.knee_speed_rad_s`), if any."""
    side, field = name.split(".")
    if side == "friction":
        return None
    envelope = datasheet.envelope
    direction = envelope.positive if side == "positive" else envelope.negative_or_mirror
    return float(
        direction.braking_limit_nm if field == "braking_torque_nm" else getattr(direction, field)
    )


def bound_counts(report: "CalibrationReport") -> dict[str, int]:
    counts = Counter(report.fit.bound_by)
    return {bound: counts.get(bound, 0) for bound in BOUNDS}


def report_text(report: "CalibrationReport") -> str:
    spec, fit, sweep = report.spec, report.fit, report.sweep
    assert spec.calibration is not None
    refined = f" (+{sweep.refined} on the voltage line)" if sweep.refined else ""
    lines = [
        f"hil calibrate: {spec.name}, {spec.calibration.date}",
        f"file: {report.outputs.path}",
        f"bench: {_bench_line(report.bench)}",
        f"sweep: {sweep.commands} commands = {sweep.commands / 1000:.1f} s of bench time at "
        f"1 kHz; {len(sweep.tares)} speeds{refined}; {sweep.readings} readings a sample "
        f"(transducer noise {sweep.noise_nm:.3f} N·m measured); {sweep.cool_downs} cool-downs, "
        f"winding up to {sweep.max_temperature_c:.0f} °C",
        "",
        f"{'parameter':<32}{'datasheet':>10}{'fitted':>10}"
        f"{f'{fit.confidence:.0%} interval':>24}{'change':>9}",
    ]
    for name, interval in fit.intervals.items():
        side, field = name.split(".")
        before = datasheet_value(report.datasheet, name)
        change = "" if before is None else f"{100 * (interval.value / before - 1):>8.1f}%"
        sheet = "" if before is None else f"{before:.4g}"
        bounds = f"[{interval.low:.4g}, {interval.high:.4g}]"
        lines.append(
            f"{side + ' ' + _LABELS[field]:<32}{sheet:>10}{interval.value:>10.4g}{bounds:>24}"
            f"{change:>9}"
        )
    lines += ["", f"{'what bound each sample':<32}{'samples':>10}"]
    lines += [f"{bound:<32}{count:>10}" for bound, count in bound_counts(report).items()]
    lines += [
        "",
        f"fit RMS error {fit.rms_error_nm:.3f} N·m over {fit.samples_used} fitted samples "
        "(saturated and tare); the continuous torque is kept from the datasheet",
    ]
    return "\n".join(lines) + "\n"


def _bench_line(bench: dict[str, Any] | None) -> str:
    if bench is None:
        return "hardware"
    return "emulated, " + ", ".join(f"{key} {value}" for key, value in bench.items())


def summary(report: "CalibrationReport") -> dict[str, Any]:
    """The `--json` summary: every fitted parameter with its interval and datasheet figure,
    what bound the samples, the sweep, the bench and the files."""
    fit, sweep, outputs = report.fit, report.sweep, report.outputs
    return {
        "motor": report.spec.name,
        "file": str(outputs.path),
        "report": None if outputs.report is None else str(outputs.report),
        "plot": None if outputs.plot is None else str(outputs.plot),
        "confidence": fit.confidence,
        "parameters": {
            name: {**interval.model_dump(), "datasheet": datasheet_value(report.datasheet, name)}
            for name, interval in fit.intervals.items()
        },
        "fit_rms_error_nm": fit.rms_error_nm,
        "bound_by": bound_counts(report),
        "sweep": {
            "commands": sweep.commands,
            "duration_s": sweep.commands / 1000,
            "speeds": len(sweep.tares),
            "refined": sweep.refined,
            "readings_per_sample": sweep.readings,
            "noise_nm": sweep.noise_nm,
            "cool_downs": sweep.cool_downs,
            "max_temperature_c": sweep.max_temperature_c,
        },
        "bench": report.bench,
    }
