"""One calibration from sweep to file: sweep over CAN, fit, write the calibration file in the
catalog's schema (atomically: a temporary file renamed into place only after a complete,
valid fit, so an aborted sweep leaves no half-file), plot. A sweep whose samples do not
determine the envelope writes no file, but its plot (the samples against the datasheet), and
says which limit it could not see."""

import datetime
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from hil.calibration.fit import Fit, FitError, fit_envelope
from hil.calibration.sweep import BenchClient, SweepPlan, SweepResult, run_sweep
from motor_models.config_io import check_writable
from motor_models.spec import Calibration, MotorSpec, load_motor_spec


@dataclass(frozen=True)
class CalibrationReport:
    spec: MotorSpec
    """The calibrated motor (the file's content)."""
    fit: Fit
    sweep: SweepResult
    path: Path
    plot: Path | None


def calibrated_spec(
    datasheet: MotorSpec, fit: Fit, serial: str, plan: SweepPlan, refined: int = 0
) -> MotorSpec:
    today = datetime.date.today().isoformat()
    added = f" (and {refined} on the voltage line)" if refined else ""
    method = (
        f"hil calibrate: dynamometer sweep over CAN, {len(plan.speeds_rad_s)} speeds{added} up "
        f"to {max(plan.speeds_rad_s):.2f} rad/s in both directions, torque levels "
        f"{', '.join(f'{x:g}' for x in plan.torque_levels)} of the command range, "
        "saturated samples fitted per direction"
    )
    return datasheet.model_copy(
        update={
            "name": f"{datasheet.name} #{serial}",
            "sources": [*datasheet.sources, f"calibrated {today}, unit {serial} (hil calibrate)"],
            "envelope": fit.envelope,
            "calibration": Calibration(
                unit_serial=serial, date=today, method=method, fit_rms_error_nm=fit.rms_error_nm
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
    path: Path,
    plot_path: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> CalibrationReport:
    """`datasheet`: what the tool knows of the motor (initial guesses, continuous torque).
    `path` and `plot_path` are checked writable before the sweep starts."""
    check_writable(path, "path")
    if plot_path is not None:
        check_writable(plot_path, "plot_path")
    sweep = run_sweep(client, plan, progress)
    try:
        fit = fit_envelope(
            sweep.samples,
            datasheet.envelope.continuous_torque_nm,
            client.codec.ranges.torque_max_nm,
        )
    except FitError as exc:
        if plot_path is None:
            raise
        from hil.plots.calibration import plot_calibration  # matplotlib loads when first used

        title = f"{datasheet.name}: no fit, {exc.limit} not seen"
        plot_calibration(sweep.samples, None, datasheet.envelope, title, plot_path)
        raise FitError(f"{exc}; no file written; the samples: {plot_path}", exc.limit) from exc
    spec = calibrated_spec(datasheet, fit, serial, plan, sweep.refined)
    write_spec(spec, path)
    plot = None
    if plot_path is not None:
        title = f"{spec.name}: calibrated envelope (fit RMS {fit.rms_error_nm:.3f} N·m)"
        from hil.plots.calibration import plot_calibration  # matplotlib loads when first used

        plot = plot_calibration(sweep.samples, fit.envelope, datasheet.envelope, title, plot_path)
    return CalibrationReport(spec, fit, sweep, path, plot)
