"""Run a sweep into a folder:

    DIR/sweep.json                 the sweep file's path, its keys and cells (show, plot)
    DIR/results.csv, .parquet      one row per finished cell (`hil.sweep.results`)
    DIR/cells/<cell_id>/           experiment.yaml (`hil run` it to reproduce the cell),
                                   log.txt, summary.json, run.json, kept artefacts

Resumable: a cell whose folder has a finished run.json (a summary, not interrupted) is not run
again; an error or an interrupted run is. The cell id hashes the cell's experiment, so a cell
is found again whatever its place in an edited sweep file."""

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from hil.sweep.cell_process import CellRun
from hil.sweep.engines import Engine
from hil.sweep.results import Row, row_of, write_results
from hil.sweep.spec import Cell, Sweep
from motor_models.errors import ConfigError

RUN_FILE, INDEX_FILE = "run.json", "sweep.json"
Progress = Callable[[int, int, Cell, CellRun, float], None]
"""(cells done, cells in all, the cell just finished, its run, seconds since the start)."""


@dataclass
class SweepOutcome:
    rows: list[Row]
    ran: int
    """Cells run this time (the others were finished before)."""
    interrupted: bool


def write_index(folder: Path, sweep: Sweep) -> None:
    index = {
        "sweep_file": str(sweep.path.resolve()),
        "keys": list(sweep.keys),
        "cells": [
            {"cell": c.index, "cell_id": c.cell_id, "assignments": c.assignments}
            for c in sweep.cells
        ],
    }
    (folder / INDEX_FILE).write_text(json.dumps(index, indent=1))


def read_index(folder: Path) -> dict[str, Any]:
    """The sweep a results folder holds: its file, keys and cells (`write_index`)."""
    path = folder / INDEX_FILE
    if not path.is_file():
        raise ConfigError(f"{folder}: not a sweep's results folder (no {INDEX_FILE})")
    index: dict[str, Any] = json.loads(path.read_text())
    return index


def cell_folder(folder: Path, cell: Cell) -> Path:
    return folder / "cells" / cell.cell_id


def finished_run(folder: Path) -> CellRun | None:
    """The cell's earlier run, if it finished (a summary that is not an interruption)."""
    path = folder / RUN_FILE
    if not path.is_file():
        return None
    run = CellRun(**json.loads(path.read_text()))
    if run.document is None or run.document.get("outcome") == "interrupted":
        return None
    return run


def run_sweep(
    sweep: Sweep, folder: Path, engine: Engine, progress: Progress | None = None
) -> SweepOutcome:
    folder.mkdir(parents=True, exist_ok=True)
    write_index(folder, sweep)
    rows: dict[int, Row] = {}
    todo = []
    for cell in sweep.cells:
        earlier = finished_run(cell_folder(folder, cell))
        if earlier is None:
            todo.append(cell)
        else:
            rows[cell.index] = row_of(cell, earlier)
    write_results(folder, list(rows.values()), sweep.keys)
    started, interrupted, ran = time.perf_counter(), False, 0
    try:
        for cell, run in engine.run(todo, lambda c: cell_folder(folder, c)):
            ran += 1
            (cell_folder(folder, cell) / RUN_FILE).write_text(json.dumps(asdict(run), indent=1))
            rows[cell.index] = row_of(cell, run)
            write_results(folder, list(rows.values()), sweep.keys)
            if progress is not None:
                done = len(rows)
                progress(done, len(sweep.cells), cell, run, time.perf_counter() - started)
    except KeyboardInterrupt:
        interrupted = True
    return SweepOutcome(list(rows.values()), ran, interrupted)
