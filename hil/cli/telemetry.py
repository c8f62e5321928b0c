"""`hil telemetry echo|stats|record|plot|live`: the subscribers. They connect to the nodes'
endpoints (default: the controller's and the rig's on this host) and never touch the loop.
`hil telemetry repair`: a recording or CAN log cut by a kill, made complete; `check`: every
message of a recording decoded as an outside tool decodes it."""

import logging
import time
from pathlib import Path

import click

from hil.cli.progress import status
from hil.histogram import summary_us
from hil.telemetry.config import SessionMode, check_endpoint, open_session
from hil.telemetry.record import read_recording, record
from hil.telemetry.schema import to_json_values
from hil.telemetry.subscribe import Subscription

logger = logging.getLogger(__name__)


def _endpoints(
    _ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]
) -> tuple[str, ...]:
    """Each --connect checked as an endpoint (PROTOCOL/HOST:PORT) before any session opens."""
    for value in values:
        try:
            check_endpoint(value)
        except ValueError as exc:
            raise click.BadParameter(str(exc)) from None
    return values


_connect = click.option(
    "--connect",
    "connect",
    multiple=True,
    required=True,
    callback=_endpoints,
    help="Zenoh endpoint of a node or router (repeatable); `hil run` prints its nodes' "
    "endpoints when it starts.",
)
_key = click.option("--key", default="hil/**", show_default=True, help="Key expression to follow.")
_mode = click.option(  # not --mode: that is a run's lockstep or realtime, in run, rig, controller
    "--zenoh-mode",
    "mode",
    type=click.Choice(["peer", "client"]),
    default="peer",
    show_default=True,
    help="Zenoh session mode: peer to --connect to the nodes themselves, client to --connect "
    "to a router (`hil telemetry router`; a client keeps one connection: to two nodes it "
    "would hear only one).",
)
_run = click.option(
    "--run",
    "run_id",
    metavar="RUN_ID",
    help="Only this run's messages (the run id `hil run` prints; every sample carries it).",
)
_duration = click.option(
    "--duration", "duration_s", type=float, help="Stop after this many seconds [default: Ctrl-C]."
)


@click.group("telemetry")
def telemetry() -> None:
    """Subscribers to a run's telemetry (Zenoh)."""


def _subscribed(key: str, connect: tuple[str, ...]) -> None:
    """Say on stderr that the subscription is declared (a script can wait for the line)."""
    status(f"subscribed to {key} via {', '.join(connect)}")


def _session_mode(mode: str) -> SessionMode:
    return "client" if mode == "client" else "peer"


def _until(duration_s: float | None) -> float:
    return time.monotonic() + duration_s if duration_s is not None else float("inf")


@telemetry.command()
@_connect
@_key
@_mode
@_run
@_duration
def echo(
    connect: tuple[str, ...], key: str, mode: str, run_id: str | None, duration_s: float | None
) -> None:
    """Print every message, decoded, one line each."""
    subscription = Subscription(list(connect), key, mode=_session_mode(mode), run_id=run_id)
    _subscribed(key, connect)
    end = _until(duration_s)
    try:
        while time.monotonic() < end:
            arrival = subscription.receive(0.1)
            if arrival is not None:
                values = to_json_values(arrival.message)
                click.echo(f"{arrival.key} {values}")
    except KeyboardInterrupt:
        pass
    finally:
        _report_problems(subscription)
        subscription.close()


@telemetry.command()
@_connect
@_key
@_mode
@_run
@_duration
def stats(
    connect: tuple[str, ...], key: str, mode: str, run_id: str | None, duration_s: float | None
) -> None:
    """Per key: messages, rate, sequence gaps, latency (printed at the end)."""
    subscription = Subscription(
        list(connect), key, count_missed_start=False, mode=_session_mode(mode), run_id=run_id
    )
    _subscribed(key, connect)
    end = _until(duration_s)
    try:
        while time.monotonic() < end:
            if subscription.receive(0.1) is not None:
                for _ in subscription.drain():
                    pass
    except KeyboardInterrupt:
        pass
    finally:
        click.echo(
            f"{'key':<34}{'count':>8}{'Hz':>8}{'gaps':>6}{'lost':>6}{'bad':>5}"
            f"{'lat p50 µs':>11}{'p99 µs':>9}"
        )
        for name, a in sorted(subscription.accounts.items()):
            p50, p99, _, _ = summary_us(a.latency_s)
            click.echo(
                f"{name:<34}{a.count:>8}{a.rate_hz():>8.1f}{a.gaps:>6}{a.lost:>6}"
                f"{a.bad:>5}{p50:>11.0f}{p99:>9.0f}"
            )
        _report_problems(subscription)
        subscription.close()


@telemetry.command("record")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
@_connect
@_key
@_mode
@_run
@_duration
def record_command(
    path: Path,
    connect: tuple[str, ...],
    key: str,
    mode: str,
    run_id: str | None,
    duration_s: float | None,
) -> None:
    """Record to an MCAP file (Foxglove opens it) until Ctrl-C or --duration."""
    subscription = Subscription(list(connect), key, mode=_session_mode(mode), run_id=run_id)
    _subscribed(key, connect)
    end = _until(duration_s)
    try:
        recorder = record(path, subscription, lambda: time.monotonic() >= end)
    except KeyboardInterrupt:  # record() has finished the file
        recorder = None
    lost = sum(a.lost for a in subscription.accounts.values())
    count = sum(a.count for a in subscription.accounts.values())
    click.echo(
        f"wrote {path}: {count} messages, {lost} lost by sequence number"
        + ("" if recorder else " (interrupted)")
    )
    _report_problems(subscription)
    subscription.close()


@telemetry.command()
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--plot-dir",
    "out_dir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("out/telemetry"),
    show_default=True,
    help="The folder the PNGs go into.",
)
def plot(path: Path, out_dir: Path) -> None:
    """The walking plots (outputs, torques) from a recording."""
    from hil.plots.recording import plot_recording

    recording = read_recording(path)
    if not recording.complete:
        logger.warning("%s: cut short; plotting its complete chunks", path)
    for written in plot_recording(recording, out_dir):
        click.echo(f"wrote {written}")


@telemetry.command()
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
def check(path: Path) -> None:
    """Open a recording as an outside tool does (the mcap package's seeking reader) and decode
    every message: JSON against its channel's JSON Schema, protobuf (the Foxglove channels:
    Log, FrameTransforms, SceneUpdate) with its schema's message type. One line a channel;
    exit 1 when a message does not decode."""
    from hil.telemetry.check import check_recording

    checks = check_recording(path)
    for c in checks:
        failure = f"; first: {c.first_failure}" if c.failed else ""
        click.echo(
            f"{c.topic}  {c.schema} ({c.encoding}): {c.messages - c.failed} of {c.messages} "
            f"decoded{failure}"
        )
    failed = sum(c.failed for c in checks)
    click.echo(f"{path}: {len(checks)} channels, {failed} messages failed to decode", err=True)
    if failed:
        raise SystemExit(1)


@telemetry.command()
@click.argument("path", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write the repaired file here [default: in place, through a temporary file].",
)
def repair(path: Path, output: Path | None) -> None:
    """Make a file cut by a kill complete: an MCAP recording is rewritten with its summary and
    index (losing at most the incomplete chunk at the cut); a candump log (`--can-log`) loses
    its cut last line. A complete file is left as it is."""
    from hil.bus.can_log import trim_cut_line
    from hil.telemetry.repair import MAGIC, repair_recording

    with path.open("rb") as file:
        is_mcap = file.read(len(MAGIC)) == MAGIC
    if is_mcap:
        fixed = repair_recording(path, output)
        kept = (
            f"{fixed.messages} messages on {fixed.channels} channels, last at {fixed.last_s:.3f} s"
        )
        if fixed.complete:
            click.echo(f"{path}: complete already ({kept}); nothing written")
        elif fixed.dropped_bytes:
            click.echo(
                f"{fixed.output}: {kept}; dropped the cut tail of {fixed.dropped_bytes} bytes"
            )
        else:
            click.echo(
                f"{fixed.output}: {kept}; the cut fell between records (nothing dropped); "
                "summary and index written"
            )
        return
    log = trim_cut_line(path, output)
    last = f", last at {log.last_s:.6f} s" if log.last_s is not None else ""
    if log.dropped_bytes == 0:
        click.echo(f"{path}: complete already ({log.frames} frames{last}); nothing written")
    else:
        click.echo(
            f"{output or path}: {log.frames} frames{last}; "
            f"dropped the cut last line of {log.dropped_bytes} bytes"
        )


@telemetry.command()
@_connect
@_key
@_mode
@_run
@_duration
@click.option("--port", type=int, default=8765, show_default=True, help="WebSocket port.")
def live(
    connect: tuple[str, ...],
    key: str,
    mode: str,
    run_id: str | None,
    duration_s: float | None,
    port: int,
) -> None:
    """A live view: a Foxglove WebSocket server (foxglove-sdk) forwarding every key as a JSON
    channel, the events also as foxglove.Log (Log panel) and the robot's frames and shapes
    (3D panel: truth and estimate), at the run's clock; open Foxglove, "Open connection",
    ws://localhost:PORT."""
    import foxglove

    from hil.telemetry.foxglove_live import LiveView

    subscription = Subscription(list(connect), key, mode=_session_mode(mode), run_id=run_id)
    _subscribed(key, connect)
    server = foxglove.start_server(name="qp-hil", port=port)
    logger.info("Foxglove WebSocket server on ws://127.0.0.1:%d", server.port)
    view = LiveView()
    end = _until(duration_s)
    try:
        while time.monotonic() < end:
            arrival = subscription.receive(0.1)
            if arrival is None:
                view.resend_scenes()
                continue
            if view.needs_run_info:
                view.use_run_info(subscription.run_info())
            view.forward(arrival)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
        click.echo(f"forwarded {view.forwarded} messages on {len(view.channels)} channels")
        _report_problems(subscription)
        subscription.close()


def _report_problems(subscription: Subscription) -> None:
    for problem in subscription.problems:
        logger.warning("skipped undecodable messages: %s", problem)


@telemetry.command()
@click.option(
    "--listen",
    multiple=True,
    default=("tcp/127.0.0.1:7447",),
    show_default=True,
    callback=_endpoints,
    help="Endpoint to listen on (repeatable); tcp/0.0.0.0:7447 for other machines.",
)
@_duration
def router(listen: tuple[str, ...], duration_s: float | None) -> None:
    """A Zenoh router for telemetry: the nodes connect to it (`telemetry.connect` in the
    experiment) and so do subscribers in client mode (`--zenoh-mode client --connect ENDPOINT`), on
    this host or others. Runs until Ctrl-C, SIGTERM or --duration."""
    session = open_session(list(listen), [], "router")
    status(f"router listening on {', '.join(listen)}")
    end = _until(duration_s)
    try:
        while (remaining := end - time.monotonic()) > 0:
            time.sleep(min(remaining, 0.2))
    except KeyboardInterrupt:
        pass
    finally:
        session.close()  # type: ignore[no-untyped-call]
