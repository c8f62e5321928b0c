"""One calibration from sweep to file: sweep over CAN, fit, write the calibration file in the
catalog's schema (atomically: a temporary file renamed into place only after a complete,
valid fit, so an aborted sweep leaves no half-file), the one-page report and the plot. A sweep
whose samples do not determine the envelope writes no file, but its plot (the samples against
the datasheet), and says which limit it could not see."""

import datetime
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from hil.calibration.fit import Fit, fit_envelope
from hil.calibration.limits import FitError
from hil.calibration.sweep import BenchClient, SweepPlan, SweepResult, run_sweep
from hil.calibration.text_report import report_text
from motor_models.config_io import check_writable
from motor_models.spec import Calibration, MotorSpec, load_motor_spec


@dataclass(frozen=True)
class Outputs:
    """Where a calibration writes: the file, and optionally the report and the plot (each
    checked writable before the sweep starts)."""

    path: Path
    report: Path | None = None
    plot: Path | None = None

    def check(self, names: tuple[str, str, str] = ("path", "report", "plot")) -> None:
        """Each path writable; an error names it by `names` (the caller's option names)."""
        for name, path in zip(names, (self.path, self.report, self.plot), strict=True):
            if path is not None:
                check_writable(path, name)


@dataclass(frozen=True)
class CalibrationReport:
    spec: MotorSpec
    """The calibrated motor (the file's content)."""
    datasheet: MotorSpec
    fit: Fit
    sweep: SweepResult
    outputs: Outputs
    bench: dict[str, Any] | None
    """The emulated bench's settings; None on hardware."""


def calibrated_spec(
    datasheet: MotorSpec,
    fit: Fit,
    serial: str,
    plan: SweepPlan,
    sweep: SweepResult,
    bench: dict[str, Any] | None,
) -> MotorSpec:
    today = datetime.date.today().isoformat()
    added = f" (and {sweep.refined} on the voltage line)" if sweep.refined else ""
    method = (
        f"hil calibrate: dynamometer sweep over CAN, {len(plan.speeds_rad_s)} speeds{added} up "
        f"to {max(plan.speeds_rad_s):.2f} rad/s in both directions, torque levels "
        f"{', '.join(f'{x:g}' for x in plan.torque_levels)} of the command range, "
        f"{sweep.readings} transducer readings a sample, a tare at every speed; envelope, "
        "friction and transducer zero fitted at once (least squares)"
    )
    return datasheet.model_copy(
        update={
            "name": f"{datasheet.name} #{serial}",
            "sources": [*datasheet.sources, f"calibrated {today}, unit {serial} (hil calibrate)"],
            "envelope": fit.envelope,
            "calibration": Calibration(
                unit_serial=serial,
                date=today,
                method=method,
                fit_rms_error_nm=fit.rms_error_nm,
                confidence=fit.confidence,
                intervals=fit.intervals,
                friction=fit.friction,
                bench=bench,
            ),
        }
    )


def write_spec(spec: MotorSpec, path: Path) -> None:
    """Write, read back and validate, then rename into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.partial")
    document = spec.model_dump(mode="json", exclude_none=True)
    temporary.write_text(yaml.safe_dump(document, sort_keys=False, allow_unicode=True))
    try:
        load_motor_spec(temporary)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def calibrate(
    datasheet: MotorSpec,
    client: BenchClient,
    plan: SweepPlan,
    serial: str,
    outputs: Outputs,
    bench: dict[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> CalibrationReport:
    """`datasheet`: what the tool knows of the motor (initial guesses, continuous torque,
    derating start); `bench`: the emulated bench's settings, recorded in the file."""
    outputs.check()
    sweep = run_sweep(client, plan, progress)
    thermal = datasheet.thermal
    try:
        fit = fit_envelope(
            sweep.samples,
            sweep.tares,
            datasheet.envelope.continuous_torque_nm,
            client.codec.ranges.torque_max_nm,
            None if thermal is None else thermal.derating_start_c,
        )
    except FitError as exc:
        if outputs.plot is None:
            raise
        from hil.plots.calibration import plot_calibration  # matplotlib loads when first used

        title = f"{datasheet.name}: no fit, {exc.limit} not seen"
        plot_calibration(sweep.samples, None, datasheet.envelope, title, outputs.plot)
        raise FitError(f"{exc}; no file written; the samples: {outputs.plot}", exc.limit) from exc
    spec = calibrated_spec(datasheet, fit, serial, plan, sweep, bench)
    write_spec(spec, outputs.path)
    report = CalibrationReport(spec, datasheet, fit, sweep, outputs, bench)
    if outputs.report is not None:
        outputs.report.write_text(report_text(report), encoding="utf-8")
    if outputs.plot is not None:
        title = f"{spec.name}: calibrated envelope (fit RMS {fit.rms_error_nm:.3f} N·m)"
        from hil.plots.calibration import plot_calibration  # matplotlib loads when first used

        plot_calibration(sweep.samples, fit, datasheet.envelope, title, outputs.plot)
    return report
