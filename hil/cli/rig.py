"""`hil rig`: the emulated robot alone (MuJoCo plant, emulated drivers, IMU and contact nodes)
on a bus, for any controller in any process or language to drive over CAN."""

import json
import threading
import time
import uuid
from pathlib import Path

import click

from hil.bus.ports import open_ports
from hil.cli.options import ExperimentOptions, JsonSummary, experiment_options, json_option
from hil.cli.progress import status
from hil.cli.summary import bus_row, distance_m, format_table, rig_rows, tail_rows
from hil.errors import ConfigError
from hil.files import temporary_name, write_json_atomically
from hil.runtime.alone import run_alone
from hil.runtime.loop import NodeLoop
from hil.runtime.node import NodeError
from hil.runtime.result import HilResult
from motor_models.config_io import check_writable

OK_ENDS = ("duration", "controller_done")
"""Ends that exit 0; a fall (with --until-fall), a lost controller or a failure exit 1."""


def _joints(text: str | None) -> list[str] | None:
    if text is None:
        return None
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise click.BadParameter("expected JOINT,JOINT,...", param_hint="--lockstep-motors")
    return names


@click.command("rig")
@experiment_options
@click.option(
    "--hold-s",
    type=float,
    help="The gantry holds the torso this long, s (the run's duration or more: held throughout) "
    "[default: the experiment's walk.hold_s, 0.3].",
)
@click.option(
    "--lockstep-motors",
    metavar="JOINT,...",
    help="Lock-step: only these joints' drivers gate a tick (a controller of one leg); the "
    "others time out as real drivers would [default: every joint].",
)
@click.option(
    "--until-fall/--past-fall",
    default=None,
    help="Whether a fall ends the run [default: --until-fall].",
)
@click.option(
    "--ready-file",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Once every bus is open, write this JSON file (buses as can.Bus arguments, motors, "
    "sensors, telemetry, mode); it is removed when the rig ends.",
)
@json_option(
    "the ground truth and counters: why it ended, fell, distance, the base's path, per-driver "
    "state and counters, frames for no driver"
)
@click.option(
    "--can-log",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every frame the rig received and sent, candump log format.",
)
def rig(
    options: ExperimentOptions,
    hold_s: float | None,
    lockstep_motors: str | None,
    until_fall: bool | None,
    ready_file: Path | None,
    json_path: Path | None,
    can_log: Path | None,
) -> None:
    """Serve the emulated robot on a bus until its duration ends, Ctrl-C, or (by default) the
    robot falls. In lock-step (default) the controller owns time: once every gating driver
    has a command for the tick, the drivers answer and the plant steps one tick; with no
    command for the experiment's peer_timeout_s (2 s) the rig says so, steps on 0.1 s so that
    the drivers' timeouts act, and ends. In real time the plant steps at 1 kHz on the wall
    clock from the moment every gating driver is in motor mode, each frame answered at once,
    and the run ends once no driver is in motor mode. Needs a bus other processes reach:
    udp_multicast (no root), shm (shared memory, this host) or socketcan (e.g. vcan0). Exits
    0 when the duration ended or the controller left motor mode (and, in lock-step, went
    quiet), 1 otherwise, 130 on Ctrl-C."""
    # the rig (and MuJoCo) imported here only: every spawned node re-imports the CLI
    from hil.rig.ground_truth import end_reason, ground_truth
    from hil.rig.ready import ready_description

    rig_options = {"lockstep_motors": _joints(lockstep_motors), "end_on_fall": until_fall}
    experiment = options.load("hil rig options", {"hold_s": hold_s}, rig_options)
    if experiment.bus.kind == "virtual":
        raise ConfigError(
            "the virtual bus exists inside one process: serve the rig on --bus udp_multicast, shm "
            "or socketcan (from Python, hil.testing.serve_rig serves it on the virtual bus)"
        )
    if experiment.simulated_bus:
        raise ConfigError("a timed bus in lock-step runs on simulated time in one process")
    out = JsonSummary(json_path)
    if can_log is not None:
        check_writable(can_log, "--can-log")
    if ready_file is not None:  # checked on its temporary name: a waiting reader sees it whole
        if ready_file.is_dir():
            raise ConfigError(f"--ready-file: {ready_file}: is a folder, not a file")
        check_writable(temporary_name(ready_file), "--ready-file")
    if experiment.telemetry.enabled:
        experiment = experiment.model_copy(update={"telemetry": experiment.telemetry.resolved()})
    wiring = experiment.load_wiring()
    run_id = f"hil-{uuid.uuid4().hex[:8]}"
    bus_config = experiment.bus.resolved(wiring.buses, run_id)
    description = ready_description(experiment, bus_config, wiring, run_id)
    status(f"run: {run_id}, mode: {experiment.mode}")
    for name, arguments in description["buses"].items():
        status(f"bus {name}: {json.dumps(arguments)}")
    for name, motor in description["motors"].items():
        status(
            f"motor {name}: {motor['protocol']} id {motor['can_id']} on {motor['bus']} "
            f"({motor['motor']})"
        )
    ports = open_ports(bus_config, "rig", experiment.faults)

    def ready(loop: NodeLoop) -> None:
        if ready_file is not None:
            write_json_atomically(ready_file, description)
            status(f"ready: {ready_file}")
        status("serving: waiting for the controller's commands")

    started = time.perf_counter()
    try:
        alone = run_alone(
            "rig",
            experiment,
            ports,
            threading.Event(),
            run_id,
            str(can_log) if can_log else None,
            on_ready=ready,
        )
    finally:
        if ready_file is not None:
            ready_file.unlink(missing_ok=True)
    report = alone.report
    errors: dict[str, NodeError] = {} if report.error is None else {"rig": report.error}
    result = HilResult(
        experiment,
        bus_config,
        report,
        None,
        errors,
        time.perf_counter() - started,
        alone.interrupted,
    )
    kind, detail = end_reason(
        report, alone.interrupted, experiment.walk.duration_s, experiment.walk.dt_s
    )
    rows = [bus_row(result), ("mode", experiment.mode), ("ended", detail)]
    rows.append(("distance", f"{distance_m(result):.3f} m (ground truth)"))
    out.text(format_table(rows + rig_rows(result) + tail_rows(result)))
    if can_log is not None:
        out.wrote(can_log)
    out.write(
        ground_truth(
            report,
            run_id,
            experiment.mode,
            experiment.walk.dt_s,
            experiment.walk.duration_s,
            alone.interrupted,
        )
    )
    if kind == "interrupted":
        raise SystemExit(130)
    if kind not in OK_ENDS:
        raise SystemExit(1)
