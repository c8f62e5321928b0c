"""`hil sweep --ray`: the cells as tasks on a real Ray instance (started here, two CPUs), the
same results as the local pool, and a Ray worker killed mid-cell is an error row."""

import os
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from sweep_processes import SHORT_S, cell_processes, long_cell, parent_of, wait_for, write_sweep

from hil.sweep.cell_process import CellRun
from hil.sweep.engines import LocalEngine, RayEngine
from hil.sweep.runner import run_sweep
from hil.sweep.spec import Cell, load_sweep

ray = pytest.importorskip("ray")

LONG_S = 62.5
RAY_FOLDERS = "/tmp/hil-sweep-"
"""Where a Ray task runs its cell (`run_cell_in_temporary_folder`)."""
TIMEOUT_S = 600.0
MACHINE = ("wall_s", "process_s")
SIDES = ("ray", "local")


@pytest.fixture(scope="module", autouse=True)
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_tasks_give_the_local_pools_results(tmp_path: Path) -> None:
    the_sweep = load_sweep(write_sweep(tmp_path, "{walk.controller: [clf, tsc]}"))
    on_ray = run_sweep(the_sweep, tmp_path / "ray", RayEngine("auto", 2, ("can-log",), TIMEOUT_S))
    local = run_sweep(the_sweep, tmp_path / "local", LocalEngine(2, ("can-log",), TIMEOUT_S))

    def figures(rows: list[dict[str, object]]) -> list[dict[str, object]]:
        return sorted(
            ({k: v for k, v in r.items() if k not in MACHINE} for r in rows),
            key=lambda r: str(r["cell"]),
        )

    assert figures(on_ray.rows) == figures(local.rows)
    assert [r["outcome"] for r in on_ray.rows] == ["walked", "walked"]
    for cell in the_sweep.cells:  # the task's files came back into the sweep's folder
        ray_cell, local_cell = (tmp_path / side / "cells" / cell.cell_id for side in SIDES)
        assert (ray_cell / "can.log").read_bytes() == (local_cell / "can.log").read_bytes()
        assert (ray_cell / "experiment.yaml").is_file() and (ray_cell / "run.json").is_file()


def test_a_killed_ray_worker_is_an_error_row_and_the_sweep_finishes(tmp_path: Path) -> None:
    the_sweep = load_sweep(write_sweep(tmp_path, f"{{walk.duration_s: [{SHORT_S}, {LONG_S}]}}"))
    finished: list[tuple[Cell, CellRun]] = []

    def kill_the_long_cells_worker() -> None:
        wait_for(lambda: long_cell(RAY_FOLDERS, LONG_S), 300, "the long cell running on Ray")
        os.kill(parent_of(long_cell(RAY_FOLDERS, LONG_S)), signal.SIGKILL)

    killer = threading.Thread(target=kill_the_long_cells_worker)
    killer.start()
    outcome = run_sweep(
        the_sweep,
        tmp_path / "out",
        RayEngine("auto", 2, (), TIMEOUT_S),
        lambda done, total, cell, run, elapsed: finished.append((cell, run)),
    )
    killer.join()
    by_cell = {row["cell"]: row for row in outcome.rows}
    assert by_cell[0]["outcome"] == "walked"
    assert by_cell[1]["outcome"] == "error"
    assert "Worker" in str(by_cell[1]["message"]) or "died" in str(by_cell[1]["message"])
    assert len(finished) == 2
    wait_for(lambda: not cell_processes(RAY_FOLDERS), 30, "the cell gone with its Ray worker")
