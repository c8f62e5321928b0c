"""`hil can dbc` and `hil can decode`: the run's CAN traffic for outside tools."""

from pathlib import Path
from typing import Any

import cantools
import click
from cantools.database.can import Database, Message
from cantools.database.errors import UnsupportedDatabaseFormatError

from hil.bus.dbc import wiring_database
from hil.bus.log_decode import DecodeCounts, decode_log, format_frame
from hil.cli.options import wiring_option
from hil.config.experiment import DEFAULT_WIRING
from hil.config.wiring import load_wiring
from hil.errors import HilError
from motor_models.protocols.dbc_database import database_of


@click.group("can")
def can_command() -> None:
    """DBC files for a robot's CAN traffic, and a CAN log decoded with them."""


_BUS = click.option(  # not --bus: that is a transport (virtual, udp_multicast, socketcan)
    "--wiring-bus",
    "buses",
    multiple=True,
    metavar="NAME",
    help="Only this bus of the wiring (repeatable) [default: all of them].",
)


@can_command.command("dbc")
@wiring_option("rabbit's")
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="The DBC file to write.",
)
@_BUS
@click.option(
    "--dyno/--no-dyno",
    default=True,
    help="With the calibration bench's dynamometer frames (0x0C0, 0x0C1) [default: with].",
)
def dbc(wiring: Path | None, output: Path, buses: tuple[str, ...], dyno: bool) -> None:
    """One DBC for the CAN traffic of a wiring (--wiring): MIT mode per motor id
    (decode-only), ODrive CANSimple per node id, the sensor and dynamometer frames."""
    database = wiring_database(load_wiring(wiring or DEFAULT_WIRING), buses or None, with_dyno=dyno)
    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        cantools.database.dump_file(database, str(output))
    except OSError as exc:
        raise HilError(f"cannot write {output}: {exc}") from exc
    click.echo(f"{output}: {len(database.messages)} messages")


@can_command.command("decode")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--dbc",
    "dbc_files",
    multiple=True,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="A DBC file to decode with (repeatable; an id in several: the last file's) "
    "[default: generated from --wiring].",
)
@wiring_option("rabbit's (when no --dbc is given)")
@click.option("--summary-only", is_flag=True, help="Print only the counts.")
def decode(log: Path, dbc_files: tuple[Path, ...], wiring: Path | None, summary_only: bool) -> None:
    """Print the candump LOG (`hil run --can-log`) decoded, one frame a line; the counts
    (decoded, not in the DBC, undecodable, malformed lines) go to stderr. Exit 1 when a line
    is not a candump log line."""
    if dbc_files:
        database = _load_dbcs(dbc_files)
    else:
        database = wiring_database(load_wiring(wiring or DEFAULT_WIRING))
    counts = DecodeCounts()
    for frame in decode_log(log, database, counts):
        if not summary_only:
            click.echo(format_frame(frame))
    click.echo(f"{log}: {counts.summary()}", err=True)
    if counts.malformed_lines:
        raise SystemExit(1)


def _load_dbcs(paths: tuple[Path, ...]) -> Any:
    """The messages of all `paths` in one database (an id in several: the last file's)."""
    messages: list[Message] = []
    for path in paths:
        try:
            loaded = cantools.database.load_file(str(path), database_format="dbc")
        except (OSError, UnsupportedDatabaseFormatError) as exc:
            reason = str(exc).splitlines()[0]
            raise HilError(f"{path}: not a readable DBC file ({reason})") from exc
        if not isinstance(loaded, Database):
            raise HilError(f"{path}: not a CAN database")
        messages += loaded.messages
    return database_of(messages)
