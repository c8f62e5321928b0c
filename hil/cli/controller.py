"""`hil controller`: this project's QP controller node alone, against a robot in another process
(`hil rig`, or real motors on a socketcan bus). It imports neither MuJoCo nor the rig."""

import json
import threading
import time
import uuid
from pathlib import Path
from typing import Any

import click

from hil.bus.ports import BusConfig, open_ports
from hil.cli.options import (
    ExperimentOptions,
    JsonSummary,
    controller_option,
    experiment_options,
    json_option,
    speed_option,
)
from hil.cli.progress import progress_bar, status
from hil.cli.run_json import run_document
from hil.cli.summary import format_table, summary_rows
from hil.config.experiment import Experiment
from hil.errors import ConfigError, HilError
from hil.runtime.alone import n_ticks, run_alone
from hil.runtime.node import NodeError
from hil.runtime.result import HilResult
from motor_models.config_io import check_writable

RIG_FILE_POLL_S = 0.1


def wait_for_rig_file(path: Path, timeout_s: float) -> dict[str, Any]:
    """The rig's ready file (`hil rig --ready-file`), once it exists."""
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > deadline:
            raise HilError(f"no rig ready file {path} within {timeout_s:g} s (is `hil rig` up?)")
        time.sleep(RIG_FILE_POLL_S)
    try:
        document: dict[str, Any] = json.loads(path.read_text())
        buses = document["buses"]
        kinds = {b["interface"] for b in buses.values()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise HilError(f"{path}: not a rig ready file ({exc})") from exc
    if len(kinds) != 1:
        raise HilError(f"{path}: buses on several interfaces {sorted(kinds)}")
    return document


def bus_of_rig(document: dict[str, Any], path: Path) -> BusConfig:
    """The bus config that reaches the rig of a ready file."""
    buses = document["buses"]
    first = next(iter(buses.values()))
    try:
        return BusConfig(
            kind=first["interface"],
            channels={name: b["channel"] for name, b in buses.items()},
            udp_port=first.get("port"),
        )
    except ValueError as exc:
        raise HilError(f"{path}: its buses are no bus config: {exc}") from exc


def _with_rig(
    experiment: Experiment, document: dict[str, Any], path: Path, mode_given: bool
) -> Experiment:
    """The experiment on the rig's buses, in the rig's mode (a --mode that differs is refused)."""
    rig_mode = document.get("mode")
    if rig_mode not in ("lockstep", "realtime"):
        raise HilError(f"{path}: mode {rig_mode!r} is neither lockstep nor realtime")
    if mode_given and rig_mode != experiment.mode:
        raise ConfigError(
            f"the rig of {path} runs {rig_mode}, this controller {experiment.mode}: "
            "give both the same --mode"
        )
    return experiment.model_copy(update={"bus": bus_of_rig(document, path), "mode": rig_mode})


@click.command("controller")
@experiment_options
@controller_option
@speed_option
@click.option(
    "--rig-file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="The ready file of the `hil rig` to drive (its buses and mode): waited for, up to the "
    "startup timeout. Without it, --bus/--channel/--udp-port say where the motors are.",
)
@click.option(
    "--can-log",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every frame the controller sent and received, candump log format.",
)
@json_option("hil run's, from the controller's side: outcome, tracking, frames, wall time")
def controller(
    options: ExperimentOptions,
    controller: str | None,
    speed_m_s: float | None,
    rig_file: Path | None,
    can_log: Path | None,
    json_path: Path | None,
) -> None:
    """Run the QP controller node alone: it enters motor mode on every motor, walks the robot
    for the duration from the IMU, contact and motor replies it receives, and exits motor mode
    (also on Ctrl-C or a failure). Start the robot first (`hil rig --ready-file F`, then
    `hil controller --rig-file F`). Exits 1 if it stopped the robot (a failed joint), lost it,
    or failed; 130 on Ctrl-C."""
    walk = {"controller": controller, "speed_m_s": speed_m_s}
    experiment = options.load("hil controller options", walk)
    if can_log is not None:
        check_writable(can_log, "--can-log")
    out = JsonSummary(json_path)
    if rig_file is not None:
        if options.names_a_bus:
            raise click.BadParameter("the rig file gives the bus: drop --bus/--channel/--udp-port")
        document = wait_for_rig_file(rig_file, experiment.startup_timeout_s)
        experiment = _with_rig(experiment, document, rig_file, options.mode is not None)
    if experiment.bus.kind == "virtual":
        raise ConfigError(
            "the virtual bus exists inside one process: give --rig-file, or --bus udp_multicast, "
            "shm or socketcan with the rig's channels and port"
        )
    if experiment.bus.kind == "udp_multicast" and experiment.bus.udp_port is None:
        raise ConfigError("udp_multicast alone needs the rig's port: --udp-port or --rig-file")
    wiring = experiment.load_wiring()
    unnamed = set(wiring.buses) - set(experiment.bus.channels)
    if experiment.bus.kind == "shm" and unnamed:
        raise ConfigError(
            f"shm alone needs the rig's channels ({', '.join(sorted(unnamed))} not given): "
            "--channel BUS=CHANNEL or --rig-file"
        )
    if experiment.telemetry.enabled:
        experiment = experiment.model_copy(update={"telemetry": experiment.telemetry.resolved()})
    run_id = f"hil-{uuid.uuid4().hex[:8]}"
    bus_config = experiment.bus.resolved(wiring.buses, run_id)
    status(f"run: {run_id}, bus: {bus_config.kind}, mode: {experiment.mode}")
    if experiment.telemetry.enabled:
        endpoint = experiment.telemetry.listen["controller"]
        status(f"telemetry: hil telemetry echo --connect {endpoint}")
    ports = open_ports(bus_config, "controller", experiment.faults)
    n = n_ticks(experiment)
    started = time.perf_counter()
    with progress_bar(n, "running") as bar:
        alone = run_alone(
            "controller",
            experiment,
            ports,
            threading.Event(),
            run_id,
            str(can_log) if can_log else None,
            bar.to,
        )
    report = alone.report
    errors: dict[str, NodeError] = {} if report.error is None else {"controller": report.error}
    result = HilResult(
        experiment,
        bus_config,
        None,
        report,
        errors,
        time.perf_counter() - started,
        alone.interrupted,
    )
    out.text(format_table(summary_rows(result)))
    if can_log is not None:
        out.wrote(can_log)
    out.write(run_document(result, run_id))
    for role, error in result.errors.items():
        click.echo(f"{role}: {error}", err=True)
    if not result.ok:
        raise SystemExit(130 if result.interrupted else 1)
