"""`hil vcan up|down|status`: the commands that create, remove and check virtual CAN
interfaces. They are printed; `--execute` also runs them (root, and a kernel with CAN, needed).

A txqueuelen of 1000 keeps 1 kHz bursts (a tick's commands and replies on one bus) clear of
ENOBUFS; vcan's default of 0-10 frames is what makes a burst fail.
"""

import shlex
import socket
import subprocess
from pathlib import Path

import click

from hil.errors import HilError

ARPHRD_CAN = 280
DEFAULT_TXQUEUELEN = 1000
_interfaces = click.option(
    "-n", "--count", type=int, default=2, show_default=True, help="vcan0 .. vcan<count-1>."
)
_execute_option = click.option(  # not --run: that is a run id in `hil telemetry`
    "--execute", is_flag=True, help="Run the commands, not just print them."
)


def kernel_has_can() -> str | None:
    """None when socket(PF_CAN) works, else why not."""
    try:
        socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        return str(exc)
    return None


def _execute(commands: list[list[str]], execute: bool) -> None:
    for command in commands:
        click.echo(shlex.join(command))
        if execute:
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise HilError(f"`{shlex.join(command)}` failed: {done.stderr.strip()}")


@click.group("vcan")
def vcan() -> None:
    """Virtual CAN interfaces for HIL runs over socketcan."""


@vcan.command()
@_interfaces
@click.option("--txqueuelen", type=int, default=DEFAULT_TXQUEUELEN, show_default=True)
@_execute_option
def up(count: int, txqueuelen: int, execute: bool) -> None:
    """Load vcan and create vcan0.. up, with a txqueuelen that avoids ENOBUFS at 1 kHz."""
    commands = [["modprobe", "vcan"]]
    for i in range(count):
        name = f"vcan{i}"
        if not Path(f"/sys/class/net/{name}").exists():
            commands.append(["ip", "link", "add", "dev", name, "type", "vcan"])
        commands.append(["ip", "link", "set", name, "txqueuelen", str(txqueuelen), "up"])
    _execute(commands, execute)


@vcan.command()
@_interfaces
@_execute_option
def down(count: int, execute: bool) -> None:
    """Remove vcan0.. ."""
    _execute([["ip", "link", "delete", f"vcan{i}"] for i in range(count)], execute)


@vcan.command()
def status() -> None:
    """The kernel's CAN support and every CAN interface: state and txqueuelen."""
    problem = kernel_has_can()
    click.echo(
        "kernel: SocketCAN available" if problem is None else f"kernel: no SocketCAN ({problem})"
    )
    found = False
    for interface in sorted(Path("/sys/class/net").iterdir()):
        if (interface / "type").read_text().strip() != str(ARPHRD_CAN):
            continue
        found = True
        state = (interface / "operstate").read_text().strip()
        queue = int((interface / "tx_queue_len").read_text())
        advice = (
            "" if queue >= DEFAULT_TXQUEUELEN else f"  (raise to {DEFAULT_TXQUEUELEN}: ENOBUFS)"
        )
        click.echo(f"{interface.name:<10} {state:<8} txqueuelen {queue}{advice}")
    if not found:
        click.echo("no CAN interfaces: `hil vcan up --execute` (as root) creates vcan0 and vcan1")
    if problem is not None:
        click.echo(
            "no CAN in this kernel: scripts/vcan-vm.sh -- COMMAND runs COMMAND beside a real one"
        )
