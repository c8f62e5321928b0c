"""`hil calibrate MOTOR`: identify one motor's torque-speed envelope over CAN and write a
calibration file the wiring can point a joint at."""

import contextlib
import logging
import math
from pathlib import Path

import click

from hil.calibration.bench_settings import BenchSettings, load_bench_settings
from hil.calibration.dyno import spread_unit
from hil.calibration.emulated import emulated_bench
from hil.calibration.hardware import hardware_bench
from hil.calibration.procedure import Outputs, calibrate
from hil.calibration.sweep import (
    UNIT_SPREAD,
    calibration_torque_range,
    default_plan,
    plan_length,
    with_torque_range,
)
from hil.calibration.text_report import report_text, summary
from hil.cli.motors import resolve_motor
from hil.cli.options import JsonSummary, json_option
from hil.cli.progress import progress_bar, status
from motor_models.catalog import default_catalog
from motor_models.errors import ConfigError
from motor_models.frames import STANDARD_ID_MAX
from motor_models.spec import MotorSpec, load_motor_spec

logger = logging.getLogger(__name__)


@click.command("calibrate")
@click.argument("motor")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="The calibration file to write (the catalog's motor schema).",
)
@click.option(
    "--plot",
    "plot_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="PNG of the samples against the fitted and datasheet envelopes.",
)
@click.option(
    "--report",
    "report_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="The one-page text report [default: OUTPUT with .report.txt for its suffix].",
)
@json_option("every fitted parameter with its interval and datasheet figure, the files")
@click.option("--can-id", type=int, default=1, show_default=True)
@click.option("--serial", default="bench-unit", show_default=True, help="Unit serial number.")
@click.option(
    "--torque-range",
    "torque_range_nm",
    type=float,
    help="MIT torque range the driver is set to for calibration, N·m [default: the catalog's, "
    "or 1.5x the datasheet peak where that is more]; it must exceed the peak to measure the peak.",
)
@click.option(
    "--speeds",
    "n_speeds",
    type=int,
    default=40,
    show_default=True,
    help="Speeds per direction (a quarter on the plateau, the rest where the voltage line can "
    "be); up to 8 more are added per direction where the line got too few samples.",
)
@click.option(
    "--max-speed",
    "max_speed_rad_s",
    type=float,
    help="Speed ceiling, rad/s [default: 1.5x the datasheet no-load speed].",
)
@click.option(
    "--bench-spread",
    "spread_seed",
    type=int,
    default=0,
    show_default=True,
    help="Emulated bench: the unit's hidden envelope is the datasheet's with each "
    "parameter off by up to ±20%, drawn from this seed.",
)
@click.option(
    "--bench-motor",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Emulated bench: the unit's true motor spec (instead of --bench-spread).",
)
@click.option(
    "--bench-settings",
    "bench_settings_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Emulated bench: a YAML of its imperfections (transducer, ripple, friction, cogging, "
    "heating; docs/calibration.md) [default: the realistic bench, seeded by --bench-spread].",
)
@click.option(
    "--bench-ideal",
    is_flag=True,
    help="Emulated bench: exact readings, no friction, cogging or ripple.",
)
@click.option(
    "--hardware",
    is_flag=True,
    help="No emulation: a real driver and dynamometer on --bus/--bench-channel.",
)
@click.option(
    "--bus",
    type=click.Choice(["socketcan"]),
    default="socketcan",
    show_default=True,
    help="With --hardware: the bench's interface kind.",
)
@click.option(
    "--bench-channel",
    "channel",
    default="can0",
    show_default=True,
    help="With --hardware: the bench bus's interface channel.",
)
def calibrate_command(
    motor: str,
    output: Path,
    plot_path: Path | None,
    report_path: Path | None,
    json_path: Path | None,
    can_id: int,
    serial: str,
    torque_range_nm: float | None,
    n_speeds: int,
    max_speed_rad_s: float | None,
    spread_seed: int,
    bench_motor: Path | None,
    bench_settings_path: Path | None,
    bench_ideal: bool,
    hardware: bool,
    bus: str,
    channel: str,
) -> None:
    """Sweep speeds (held by a dynamometer) and torques in all four quadrants over CAN, fit the
    envelope (peak, knee, no-load speed, braking limit per direction), write OUTPUT. MOTOR is a
    catalog name or a motor-spec file. Aborts (exit 1, no file) on a fault or a silent driver."""
    outputs = Outputs(output, report_path or output.with_suffix(".report.txt"), plot_path)
    outputs.check(("--output", "--report", "--plot"))
    out = JsonSummary(json_path)
    _check_numbers(can_id, n_speeds, torque_range_nm, max_speed_rad_s)
    datasheet = resolve_motor(motor, default_catalog())
    if torque_range_nm is None:
        torque_range_nm = calibration_torque_range(datasheet)
    client_spec = with_torque_range(datasheet, torque_range_nm)
    plan = default_plan(client_spec, n_speeds, max_speed_rad_s)
    unit, settings = None, None
    if hardware:
        if bench_settings_path or bench_ideal or bench_motor:
            raise ConfigError("--bench-settings, --bench-ideal, --bench-motor: not with --hardware")
    else:  # every input is read before anything is printed or opened
        unit = load_motor_spec(bench_motor) if bench_motor else spread_unit(datasheet, spread_seed)
        settings = _bench_settings(bench_settings_path, bench_ideal, spread_seed)
        settings.check_reads(_largest_unit_limit_nm(datasheet), torque_range_nm)
    status(
        f"driver MIT torque range for calibration: ±{torque_range_nm:g} N·m"
        + (" (configure the driver to it)" if hardware else "")
    )
    with contextlib.ExitStack() as stack:
        if unit is None or settings is None:
            client = stack.enter_context(hardware_bench(client_spec, can_id, bus, channel))
        else:
            emulated = emulated_bench(
                datasheet, unit, settings, "calibrate", torque_range_nm, can_id=can_id
            )
            _, client = stack.enter_context(emulated)
            kind = "ideal" if bench_ideal else "realistic"
            logger.info("emulated %s bench: %s with a hidden envelope", kind, unit.name)
        with progress_bar(plan_length(plan), "sweeping") as bar:
            record = None if settings is None else settings.as_record()
            report = calibrate(
                datasheet, client, plan, serial, outputs, record, lambda done, _: bar.to(done)
            )
    out.text(report_text(report).rstrip("\n"))
    for path in (outputs.path, outputs.report, outputs.plot):
        if path is not None:
            out.wrote(path)
    out.write(summary(report))


def _bench_settings(path: Path | None, ideal: bool, seed: int) -> BenchSettings:
    if path is not None and ideal:
        raise ConfigError("--bench-settings and --bench-ideal: give one of them")
    if path is not None:
        return load_bench_settings(path)
    return BenchSettings.ideal() if ideal else BenchSettings(seed=seed)


def _largest_unit_limit_nm(datasheet: MotorSpec) -> float:
    """The largest torque a unit of this datasheet may deliver (its +20% spread)."""
    envelope = datasheet.envelope
    directions = (envelope.positive, envelope.negative_or_mirror)
    return (1.0 + UNIT_SPREAD) * max(d.braking_limit_nm for d in directions)


def _check_numbers(
    can_id: int, n_speeds: int, torque_range_nm: float | None, max_speed_rad_s: float | None
) -> None:
    """The numeric options, before anything opens: one line per problem."""
    problems = []
    if not 1 <= can_id <= STANDARD_ID_MAX:
        problems.append(f"--can-id: {can_id} is not an 11-bit CAN id (1-{STANDARD_ID_MAX})")
    if n_speeds < 2:
        problems.append(f"--speeds: {n_speeds}: at least 2 speeds per direction")
    for option, value in (("--torque-range", torque_range_nm), ("--max-speed", max_speed_rad_s)):
        if value is not None and not (math.isfinite(value) and value > 0):
            problems.append(f"{option}: {value} is not a finite number > 0")
    if problems:
        raise ConfigError("\n".join(problems))
