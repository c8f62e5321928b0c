"""`hil walk`: the direct loop (controller ↔ MuJoCo, no bus), the reference for HIL runs."""

import math
from pathlib import Path
from typing import Any

import click
import numpy as np

import configs
from controller.walk_run import WalkConfig, WalkLog
from hil.cli.options import (
    JsonSummary,
    controller_option,
    duration_option,
    json_option,
    speed_option,
    wiring_option,
)
from hil.cli.progress import progress_bar
from hil.cli.summary import spatial_figures, spatial_rows
from hil.config.experiment import merged, walk_defaults
from hil.config.wiring import load_wiring
from motor_models.config_io import validate

DEFAULT_WIRING = configs.path("robots/rabbit/wiring.yaml")


def _parse_push(text: str) -> dict[str, float]:
    """`TIME_S:FORCE_N` as a push's fields (validated with the rest of the options)."""
    try:
        at, force = text.split(":")
        return {"time_s": float(at), "force_n": float(force)}
    except ValueError as exc:
        raise click.BadParameter(f"{text!r}: expected TIME_S:FORCE_N, e.g. 5.2:80") from exc


def summary_lines(log: WalkLog) -> list[str]:
    walking = log.walking
    ticks = log.controller_time_s[walking] * 1e6
    rms = log.tracking_rms()
    result = "walked"
    if log.fall_reason:
        result = f"FELL at {log.fall_time_s:.2f} s: {log.fall_reason}"
    lines = [
        f"controller        {log.config.controller.upper()}-QP",
        f"result            {result}",
        f"distance          {log.com_x_m[-1] - log.com_x_m[0]:.2f} m",
        f"mean speed        {log.mean_speed_text()} (commanded {log.config.speed_m_s})",
        f"steps             {len(log.events)}",
        *(f"{name:<17} {text}" for name, text in spatial_rows(log, "ground truth")),
        *(f"RMS {name:<13} {value:.4f}" for name, value in rms.items()),
        f"envelope binds    {100 * log.envelope_binding_fraction():.1f}% of ticks",
        f"QP fallbacks      {int((~log.qp_success).sum())} ticks",
    ]
    if ticks.size:
        p50, p99 = np.median(ticks), np.percentile(ticks, 99)
        lines.append(f"controller tick   p50 {p50:.0f} µs, p99 {p99:.0f} µs")
    return lines


def walk_document(log: WalkLog) -> dict[str, Any]:
    """The summary as one flat JSON document (null where a figure does not exist, never NaN)."""
    ticks_us = log.controller_time_s[log.walking] * 1e6
    document: dict[str, Any] = {
        "controller": log.config.controller,
        "outcome": "fell" if log.fall_reason else "walked",
        "fall_time_s": _finite(log.fall_time_s) if log.fall_reason else None,
        "fall_reason": log.fall_reason or None,
        "distance_m": _finite(log.com_x_m[-1] - log.com_x_m[0]),
        "mean_speed_m_s": _finite(log.mean_speed_m_s()),
        "speed_command_m_s": log.config.speed_m_s,
        "steps": len(log.events),
        **spatial_figures(log),
        **{f"rms_{name}": _finite(value) for name, value in log.tracking_rms().items()},
        "envelope_binding_fraction": _finite(log.envelope_binding_fraction()),
        "qp_fallback_ticks": int((~log.qp_success).sum()),
        "tick_p50_us": _finite(np.median(ticks_us)) if ticks_us.size else None,
        "tick_p99_us": _finite(np.percentile(ticks_us, 99)) if ticks_us.size else None,
    }
    return document


def _finite(value: Any) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


@click.command("walk")
@controller_option
@speed_option
@duration_option
@click.option(
    "--push", "pushes", multiple=True, help="TIME_S:FORCE_N on the robot's base for 0.1 s."
)
@click.option(
    "--plot-dir",
    "plot_dir",
    type=click.Path(file_okay=False, path_type=Path),
    help="Write the outputs/torques/phase-portrait/steps PNGs into this folder (a 3D gait's "
    "top view and lateral phase portrait too).",
)
@wiring_option("rabbit's")
@json_option("outcome, distance, speed, tracking, QP fallbacks, tick times")
def walk(
    controller: str | None,
    speed_m_s: float | None,
    duration_s: float | None,
    pushes: tuple[str, ...],
    plot_dir: Path | None,
    wiring: Path | None,
    json_path: Path | None,
) -> None:
    """Walk a robot in simulation, the controller reading MuJoCo directly (the direct loop):
    the five-link walker, or the robot of --wiring with its walking defaults."""
    given = {"controller": controller, "speed_m_s": speed_m_s, "duration_s": duration_s}
    options: dict[str, object] = {k: v for k, v in given.items() if v is not None}
    options["pushes"] = [_parse_push(p) for p in pushes]
    robot = load_wiring(wiring or DEFAULT_WIRING)
    options = merged(walk_defaults(robot.description), options)  # the options on top
    config = validate(WalkConfig, options, "hil walk options")
    out = JsonSummary(json_path)
    with progress_bar(100, "simulating") as bar:

        def progress(fraction: float) -> None:
            bar.to(int(fraction * 100))

        # the simulator, imported here only: a spawned node re-imports the CLI (its main module)
        from hil.rig.direct import run_direct

        log = run_direct(robot.description, robot, config, progress=progress)
        bar.to(100)
    for line in summary_lines(log):
        out.text(line)
    out.write(walk_document(log))
    if plot_dir is not None:
        from hil.plots.walking import plot_walk

        for path in plot_walk(log, plot_dir):
            out.wrote(path)
    if log.fall_reason:
        raise SystemExit(1)
