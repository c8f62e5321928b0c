"""`hil motors ...`: browse the motor catalog, print and plot torque-speed envelopes."""

import math
from pathlib import Path

import click

from motor_models.catalog import Catalog, default_catalog, load_catalog
from motor_models.envelope import TorqueEnvelope
from motor_models.errors import ConfigError
from motor_models.spec import MotorSpec, load_motor_spec
from motor_models.thermal import derating

_catalog_option = click.option(
    "--catalog",
    "catalog_path",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="A catalog YAML file instead of the packaged one.",
)


def _catalog(path: Path | None) -> Catalog:
    return default_catalog() if path is None else load_catalog(path)


def resolve_motor(reference: str, catalog: Catalog) -> MotorSpec:
    """A catalog name, or the path of a motor spec / calibration file (*.yaml, or any path
    with a folder in it)."""
    if reference.endswith((".yaml", ".yml")) or "/" in reference:
        return load_motor_spec(Path(reference))
    return catalog[reference]


@click.group()
def motors() -> None:
    """The motor catalog and torque-speed envelopes."""


@motors.command("list")
@_catalog_option
def list_motors(catalog_path: Path | None) -> None:
    """List the catalog: peak and continuous torque, knee and no-load speed, protocol."""
    catalog = _catalog(catalog_path)
    header = f"{'name':<14}{'gear':>6}{'peak N·m':>10}{'cont N·m':>10}{'knee rad/s':>12}"
    click.echo(header + f"{'no-load rad/s':>15}  protocol")
    for spec in catalog.values():
        pos = spec.envelope.positive
        click.echo(
            f"{spec.name:<14}{spec.gear_ratio:>6g}{pos.peak_torque_nm:>10.2f}"
            f"{spec.envelope.continuous_torque_nm:>10.2f}{pos.knee_speed_rad_s:>12.2f}"
            f"{pos.no_load_speed_rad_s:>15.2f}  {spec.protocol.kind}"
        )


@motors.command("show")
@click.argument("motor")
@click.option("--points", default=13, show_default=True, type=click.IntRange(3, 1001))
@click.option(
    "--temperature-c",
    type=float,
    default=None,
    help="Winding temperature for thermal derating (needs thermal parameters).",
)
@_catalog_option
def show_motor(
    motor: str, points: int, temperature_c: float | None, catalog_path: Path | None
) -> None:
    """Print MOTOR's envelope as a table (MOTOR: catalog name or spec/calibration .yaml)."""
    spec = resolve_motor(motor, _catalog(catalog_path))
    envelope = TorqueEnvelope([spec.envelope])
    scale = None
    if temperature_c is not None:
        if not math.isfinite(temperature_c):
            raise ConfigError(f"--temperature-c: {temperature_c} is not a finite number")
        if spec.thermal is None:
            raise click.BadParameter(
                f"{spec.name} has no thermal model", param_hint="--temperature-c"
            )
        scale = derating([spec.thermal], [temperature_c])
        click.echo(f"derating at {temperature_c:g} °C: {float(scale[0]):.3f}")
    click.echo(f"{spec.name}: {spec.description}")
    for source in spec.sources:
        click.echo(f"  source: {source}")
    click.echo(
        f"{'omega rad/s':>12}{'tau_lb N·m':>12}{'tau_ub N·m':>12}{'cont_lb':>10}{'cont_ub':>10}"
    )
    for omega in spec.envelope.speed_grid(points):
        lower, upper = envelope.bounds([omega], scale)
        cont_lower, cont_upper = envelope.continuous_bounds([omega])
        click.echo(
            f"{omega + 0.0:>12.2f}{lower[0] + 0.0:>12.3f}{upper[0] + 0.0:>12.3f}"
            f"{cont_lower[0] + 0.0:>10.3f}{cont_upper[0] + 0.0:>10.3f}"
        )


@motors.command("plot")
@click.argument("motor")
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="PNG file (default: out/envelope-<MOTOR>.png).",
)
@_catalog_option
def plot_motor(motor: str, output: Path | None, catalog_path: Path | None) -> None:
    """Plot MOTOR's four-quadrant envelope (peak and continuous) to a PNG."""
    spec = resolve_motor(motor, _catalog(catalog_path))
    path = output or Path("out") / f"envelope-{spec.name}.png"
    from hil.plots.envelope import plot_envelope  # matplotlib loads on the first plot (~0.4 s)

    plot_envelope(spec, path)
    click.echo(f"wrote {path}")


__all__ = ["motors", "resolve_motor"]
