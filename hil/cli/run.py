"""`hil run`: the main job. The walker walks while its controller sees it only through CAN."""

import os
from pathlib import Path

import click

from hil.bus.ports import BusTiming
from hil.bus.timing.faults import Faults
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
from hil.cli.summary import comparison_rows, format_table, outcome, outcome_kind, summary_rows
from hil.config.experiment import Experiment
from hil.runtime.launch import HilSession
from motor_models.config_io import check_writable, load_model, parse_yaml, validate
from motor_models.errors import ConfigError


@click.command("run")
@experiment_options
@controller_option
@speed_option
@click.option(
    "--can-log",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Write every frame the controller sent and received, candump log format.",
)
@click.option(
    "--record",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Record the run's telemetry to this MCAP file (Foxglove opens it).",
)
@click.option(
    "--bitrate",
    type=click.IntRange(1, 1_000_000),
    help="Give the bus a real bus's timing at this bitrate, bit/s (frame lengths, arbitration, "
    "load) [default: the experiment's bus.timing, else none].",
)
@click.option(
    "--faults",
    "faults_spec",
    metavar="FILE|YAML",
    help="Fault injection (the experiment's faults: section), as a YAML file (a name ending "
    ".yaml/.yml or with a /) or inline, e.g. '{seed: 1, buses: {\"*\": {drop_rate: 0.01}}}'. "
    "Bus faults need a timed bus (--bitrate).",
)
@click.option(
    "--bus-plot",
    type=click.Path(dir_okay=False, path_type=Path),
    help="With a timed bus: plot each bus's load over time and its frames' latency (PNG).",
)
@click.option(
    "--compare", is_flag=True, help="Also run the direct loop on the same scenario and compare."
)
@json_option("outcome, distance, speed, tracking, clipped torques, frames, wall time")
def run(
    options: ExperimentOptions,
    controller: str | None,
    speed_m_s: float | None,
    can_log: Path | None,
    record: Path | None,
    bitrate: int | None,
    faults_spec: str | None,
    bus_plot: Path | None,
    compare: bool,
    json_path: Path | None,
) -> None:
    """Run a HIL experiment: the rig (MuJoCo plant, emulated motor drivers, IMU and contact
    nodes) and the QP controller as separate nodes talking only CAN. With no file: the
    five-link walker (rabbit, its packaged wiring) walks 10 s at 0.5 m/s, lock-step, on the
    virtual bus. Exits 1 if the robot fell, the controller stopped it (a failed joint), the run
    failed, or the robot ended off its commanded speed (walking, but far from it)."""
    experiment = options.load("hil run options", {"controller": controller, "speed_m_s": speed_m_s})
    experiment = _with_bus_physics(experiment, bitrate, faults_spec)
    if bus_plot is not None and experiment.bus.timing is None:
        raise click.BadParameter("needs a timed bus: give --bitrate", param_hint="--bus-plot")
    for option, path in (("--can-log", can_log), ("--record", record), ("--bus-plot", bus_plot)):
        if path is not None:
            check_writable(path, option)
    out = JsonSummary(json_path)
    session = HilSession(experiment, can_log=str(can_log) if can_log else None, record=record)
    status(
        f"run: {session.run_id}, bus: {session.bus.kind} "
        f"({', '.join(session.bus.channels.values())}), "
        f"mode: {experiment.mode}"
    )
    telemetry = session.experiment.telemetry
    if telemetry.enabled:
        endpoints = " ".join(f"--connect {e}" for e in telemetry.listen.values())
        status(f"telemetry: hil telemetry echo {endpoints}")
    with progress_bar(100, "running") as bar:

        def progress(tick: int, n_ticks: int) -> None:
            bar.to(int(100 * tick / n_ticks))

        session.progress = progress
        result = session.run()
    out.text(format_table(summary_rows(result)))
    if can_log and result.controller is not None:
        out.wrote(can_log)
    if bus_plot is not None and result.controller is not None and result.controller.buses:
        title = f"hil run: {experiment.walk.controller.upper()}-QP, {outcome(result)}"
        faults = experiment.faults
        bus_off = {
            name: [(w.start_s, w.duration_s) for w in faults.for_bus(name).bus_off]
            for name in result.controller.buses
        }
        from hil.plots.bus import plot_buses  # matplotlib loads on the first plot (~0.4 s)

        out.wrote(plot_buses(result.controller.buses, result.events, bus_off, title, bus_plot))
    if result.recording is not None:
        r = result.recording
        out.wrote(f"{r.path}: {r.messages} telemetry messages, {r.lost} lost")
    if compare:
        wiring = experiment.load_wiring()
        # the simulator, imported here only: a spawned node re-imports the CLI (its main module)
        from hil.rig.direct import run_direct

        direct = run_direct(wiring.description, wiring, experiment.walk)
        out.text("\nHIL vs direct loop (same scenario):")
        out.text(format_table(comparison_rows(result, direct)))
    out.write(run_document(result, session.run_id))
    for role, error in result.errors.items():
        click.echo(f"{role}: {error}", err=True)
    if not result.ok or outcome_kind(result)[0] == "off_command":
        raise SystemExit(130 if result.interrupted else 1)


def _with_bus_physics(
    experiment: Experiment, bitrate: int | None, faults_spec: str | None
) -> Experiment:
    """The experiment with --bitrate and --faults on top."""
    data = experiment.model_dump()
    if bitrate is not None:
        timing = experiment.bus.timing or BusTiming()
        data["bus"]["timing"] = timing.model_copy(update={"bitrate": bitrate}).model_dump()
    if faults_spec is not None:
        if Path(faults_spec).is_file() or _names_a_file(faults_spec):
            data["faults"] = load_model(Faults, Path(faults_spec)).model_dump()
        else:
            try:
                parsed = parse_yaml(faults_spec, "--faults")
            except ConfigError as exc:
                raise click.BadParameter(
                    f"not a file, nor YAML: {exc}", param_hint="--faults"
                ) from exc
            data["faults"] = validate(Faults, parsed, "--faults").model_dump()
    return validate(Experiment, data, "hil run options")


def _names_a_file(spec: str) -> bool:
    """`--faults` text that is meant as a file (a .yaml or .yml name, or a path with a
    separator) rather than inline YAML: a missing one is "no such file", not a YAML error."""
    text = spec.strip()
    if text.startswith(("{", "[")) or "\n" in text:
        return False
    return text.endswith((".yaml", ".yml")) or "/" in text or os.sep in text
