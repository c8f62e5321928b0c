"""`hil sweep SWEEP.yaml -o DIR`: many HIL runs over a grid of experiment keys, each a `hil run`
in its own process, locally or on Ray; `hil sweep plot DIR` draws a heat map of the results,
`hil sweep show DIR CELL` prints one cell's experiment and figures."""

import json
import os
from collections import Counter
from pathlib import Path

import click

from hil.cli.options import JsonSummary, json_option
from hil.cli.progress import status
from hil.sweep.cell_process import ARTEFACTS, EXPERIMENT, CellRun
from hil.sweep.engines import Engine, LocalEngine, RayEngine
from hil.sweep.results import CSV, PARQUET, format_rows, read_results
from hil.sweep.runner import SweepOutcome, read_index, run_sweep
from hil.sweep.spec import Cell, Sweep, load_sweep
from motor_models.errors import ConfigError

DEFAULT_TIMEOUT_S = 900.0


class _RunByDefault(click.Group):
    """`hil sweep FILE ...` means `hil sweep run FILE ...`."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if args and args[0] not in self.commands and not args[0].startswith("-"):
            args = ["run", *args]
        return super().parse_args(ctx, args)


@click.group("sweep", cls=_RunByDefault)
def sweep() -> None:
    """Many HIL runs over a grid of experiment keys (`hil sweep SWEEP.yaml -o DIR`), locally
    or on a Ray cluster; docs/sweeps.md."""


def _keep(_ctx: click.Context, _param: click.Parameter, value: str | None) -> tuple[str, ...]:
    names = tuple(n.strip() for n in (value or "").split(",") if n.strip())
    unknown = [n for n in names if n not in ARTEFACTS]
    if unknown:
        raise click.BadParameter(f"{', '.join(unknown)}: choose from {', '.join(ARTEFACTS)}")
    return names


def _progress(done: int, total: int, cell: Cell, run: CellRun, elapsed_s: float) -> None:
    """One line per finished cell, with the time left at this pace."""
    document = run.document
    if document is None:
        what = f"error: {run.error}"
    else:
        what = str(document["outcome"])
        if document.get("outcome_time_s") is not None:
            what += f" at {document['outcome_time_s']:.2f} s"
    rate_s = elapsed_s / max(done, 1)
    left_s = rate_s * (total - done)
    status(
        f"[{done}/{total}] cell {cell.index} {cell.label()}: {what} ({run.process_s:.1f} s)"
        f"  elapsed {_clock(elapsed_s)}, left ~{_clock(left_s)}"
    )


def _clock(seconds: float) -> str:
    minutes, secs = divmod(round(seconds), 60)
    return f"{minutes}:{secs:02d}"


@sweep.command("run")
@click.argument("sweep_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    help="The results folder [default: sweeps/<SWEEP_FILE's name>, in this folder].",
)
@click.option(
    "--workers",
    type=click.IntRange(1),
    default=lambda: os.cpu_count() or 1,
    show_default="the CPU count",
    help="Cells at a time on this machine (with --ray local: the CPUs Ray gets).",
)
@click.option(
    "--ray",
    "ray_address",
    metavar="auto|local|ADDRESS",
    help="Run the cells as Ray tasks: on the running cluster (auto), on a Ray instance started "
    "here (local), or at ADDRESS (ray://HOST:10001). Needs qp-hil[ray] on every node.",
)
@click.option(
    "--timeout-s",
    type=click.FloatRange(min=1.0),
    default=DEFAULT_TIMEOUT_S,
    show_default=True,
    help="A cell still running after this many seconds is ended and is an error row.",
)
@click.option(
    "--keep",
    callback=_keep,
    metavar="can-log,mcap",
    help="Per-cell artefacts kept in DIR/cells/<id>/ (the mcap needs telemetry on).",
)
@json_option("cells, finished, run now, outcomes counted, the results files")
def run_command(
    sweep_file: Path,
    output: Path | None,
    workers: int,
    ray_address: str | None,
    timeout_s: float,
    keep: tuple[str, ...],
    json_path: Path | None,
) -> None:
    """Run every cell of SWEEP_FILE not finished in DIR yet; write DIR/results.csv and .parquet
    after each. Exits 1 if a cell is an error row, 130 on Ctrl-C (the results file holds the
    finished cells; run again to go on)."""
    the_sweep = load_sweep(sweep_file)
    _check_keep(the_sweep, keep)
    out = JsonSummary(json_path)
    folder = output or Path("sweeps") / sweep_file.stem
    engine: Engine = (
        LocalEngine(workers, keep, timeout_s)
        if ray_address is None
        else RayEngine(ray_address, workers, keep, timeout_s)
    )
    where = f"ray {ray_address}" if ray_address else f"{workers} local workers"
    status(f"sweep: {len(the_sweep.cells)} cells into {folder} ({where})")
    outcome = run_sweep(the_sweep, folder, engine, _progress)
    out.text(format_rows(outcome.rows, the_sweep.keys))
    skipped = len(outcome.rows) - outcome.ran
    out.wrote(
        f"{folder / 'results.csv'} and results.parquet: {len(outcome.rows)} of "
        f"{len(the_sweep.cells)} cells ({outcome.ran} run now, {skipped} finished before)"
    )
    out.write(_summary(the_sweep, folder, outcome))
    if outcome.interrupted:
        click.echo("interrupted: run the same command again to finish", err=True)
        raise SystemExit(130)
    if any(row["outcome"] == "error" for row in outcome.rows):
        raise SystemExit(1)


def _summary(the_sweep: Sweep, folder: Path, outcome: SweepOutcome) -> dict[str, object]:
    return {
        "sweep_file": str(the_sweep.path),
        "cells": len(the_sweep.cells),
        "finished": len(outcome.rows),
        "ran_now": outcome.ran,
        "interrupted": outcome.interrupted,
        "outcomes": dict(Counter(str(row["outcome"]) for row in outcome.rows)),
        "results": [str(folder / CSV), str(folder / PARQUET)],
    }


def _check_keep(the_sweep: Sweep, keep: tuple[str, ...]) -> None:
    if "mcap" not in keep:
        return
    for cell in the_sweep.cells:
        telemetry = cell.experiment.get("telemetry", {})
        if isinstance(telemetry, dict) and telemetry.get("enabled") is False:
            raise ConfigError(f"--keep mcap: cell {cell.index} has telemetry.enabled false")


@sweep.command("plot")
@click.argument("folder", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--x", "x_key", required=True, help="Input column along x, e.g. walk.speed_m_s.")
@click.option("--y", "y_key", required=True, help="Input column along y.")
@click.option(
    "--value",
    default="outcome",
    show_default=True,
    help="Results column to colour by (outcome: the fraction that walked).",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    help="PNG file [default: FOLDER/heatmap.png].",
)
def plot_command(folder: Path, x_key: str, y_key: str, value: str, output: Path | None) -> None:
    """A heat map of one results column over two input columns; the other inputs make one
    panel each."""
    from hil.plots.sweep import plot_heat_map  # matplotlib loads here only

    index = read_index(folder)
    keys, rows = index["keys"], read_results(folder)
    path = output or folder / "heatmap.png"
    title = f"hil sweep {Path(index['sweep_file']).name}: {value}"
    click.echo(f"wrote {plot_heat_map(rows, keys, x_key, y_key, value, path, title)}")


@sweep.command("show")
@click.argument("folder", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("cell")
def show_command(folder: Path, cell: str) -> None:
    """CELL (its number or id): the experiment file that reproduces it and its results row."""
    cells = read_index(folder)["cells"]
    matches = [c for c in cells if cell in (str(c["cell"]), c["cell_id"])]
    if not matches:
        raise ConfigError(f"no cell {cell!r} in {folder} (cells 0-{len(cells) - 1})")
    found = matches[0]
    experiment = folder / "cells" / found["cell_id"] / EXPERIMENT
    label = " ".join(f"{k}={v}" for k, v in found["assignments"].items())
    click.echo(f"# cell {found['cell']} ({label}), id {found['cell_id']}")
    click.echo(f"# reproduce: hil run {experiment}")
    click.echo(experiment.read_text() if experiment.is_file() else "# (not run yet)")
    rows = [r for r in read_results(folder) if r["cell_id"] == found["cell_id"]]
    if rows:
        click.echo(json.dumps(rows[0], indent=2))
