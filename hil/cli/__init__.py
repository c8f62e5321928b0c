"""The `hil` command. Library errors (HilError) become a one-line message and exit code 1;
`-v`/`-q` set the diagnostics' level (`hil.logs`) for it and the processes it starts."""

from collections.abc import Sequence

import click

from hil.cli.calibrate import calibrate_command
from hil.cli.can import can_command
from hil.cli.controller import controller
from hil.cli.motors import motors
from hil.cli.rig import rig
from hil.cli.run import run
from hil.cli.sweep import sweep
from hil.cli.telemetry import telemetry
from hil.cli.vcan import vcan
from hil.cli.walk import walk
from hil.logs import configure_logging, level_of
from motor_models.errors import HilError


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="qp-hil")
@click.option(
    "-v",
    "--verbose",
    count=True,
    help="More diagnostics on stderr: -v what the run does (INFO), -vv DEBUG [default: "
    "warnings and errors, with progress and status lines; HIL_LOG_LEVEL if set].",
)
@click.option(
    "-q", "--quiet", is_flag=True, help="Errors only: no progress or status lines either."
)
def cli(verbose: int, quiet: bool) -> None:
    """Hardware-in-the-loop stack for QP-controlled legged robots."""
    if verbose and quiet:
        raise click.UsageError("-v and -q: give one")
    configure_logging(level_of(-1 if quiet else verbose) if verbose or quiet else None)


cli.add_command(run)
cli.add_command(rig)
cli.add_command(controller)
cli.add_command(telemetry)
cli.add_command(vcan)
cli.add_command(motors)
cli.add_command(calibrate_command)
cli.add_command(walk)
cli.add_command(sweep)
cli.add_command(can_command)


def main(args: Sequence[str] | None = None) -> None:
    """Console-script entry point (`args`: the command line after `hil`; default sys.argv)."""
    try:
        cli(args=args, standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        raise SystemExit(130) from None
    except click.ClickException as exc:
        exc.show()
        raise SystemExit(exc.exit_code) from None
    except HilError as exc:
        click.echo(f"error: {exc}", err=True)
        raise SystemExit(1) from None


__all__ = ["cli", "main"]
