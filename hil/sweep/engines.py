"""Where the cells run: a local pool (threads, each watching one cell's process) or Ray (each
cell a Ray task with its CPU request). Both hand finished cells back as they finish, in any
order, and both turn a cell that crashed, hung or lost its worker into an error, never an
exception that ends the sweep."""

from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any, Protocol

from hil.sweep.cell_process import CellRun, Running, run_cell, run_cell_in_temporary_folder
from hil.sweep.spec import Cell
from motor_models.errors import HilError


class Engine(Protocol):
    def run(
        self, cells: list[Cell], folder_of: Callable[[Cell], Path]
    ) -> Iterator[tuple[Cell, CellRun]]:
        """Each cell with its result, as they finish. Ctrl-C (KeyboardInterrupt) ends the
        running cells before it propagates."""
        ...


class LocalEngine:
    """`workers` cells at a time on this machine, each its own `hil run` process."""

    def __init__(self, workers: int, keep: tuple[str, ...], timeout_s: float) -> None:
        self.workers, self.keep, self.timeout_s = workers, keep, timeout_s

    def run(
        self, cells: list[Cell], folder_of: Callable[[Cell], Path]
    ) -> Iterator[tuple[Cell, CellRun]]:
        running = Running()
        pool = ThreadPoolExecutor(self.workers, thread_name_prefix="hil-sweep")
        futures: dict[Future[CellRun], Cell] = {
            pool.submit(
                run_cell, cell.experiment, folder_of(cell), self.keep, self.timeout_s, running
            ): cell
            for cell in cells
        }
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield futures[future], future.result()
        finally:  # Ctrl-C, or the caller stopped early: end the running cells, start no more
            running.cancel()
            pool.shutdown(wait=True, cancel_futures=True)


class RayEngine:
    """Each cell a Ray task (`num_cpus` each, never retried: a lost worker is an error row) on
    the cluster at `address` ("auto": the running one; "local": start one here with `workers`
    CPUs). Every worker needs qp-hil installed; the task returns the cell folder's files."""

    def __init__(
        self,
        address: str,
        workers: int,
        keep: tuple[str, ...],
        timeout_s: float,
        cpus_per_cell: float = 1.0,
    ) -> None:
        self.address, self.workers = address, workers
        self.keep, self.timeout_s, self.cpus_per_cell = keep, timeout_s, cpus_per_cell

    def _connect(self) -> Any:
        try:
            import ray
        except ImportError as exc:
            raise HilError("--ray needs Ray: pip install 'qp-hil[ray]'") from exc
        if not ray.is_initialized():
            try:
                if self.address == "local":
                    ray.init(num_cpus=self.workers, include_dashboard=False)
                else:
                    ray.init(address=self.address)
            except ConnectionError as exc:
                raise HilError(
                    f"--ray {self.address}: {exc} (start a cluster with `ray start --head`, or "
                    "give --ray local)"
                ) from exc
        return ray

    def run(
        self, cells: list[Cell], folder_of: Callable[[Cell], Path]
    ) -> Iterator[tuple[Cell, CellRun]]:
        ray = self._connect()
        task = ray.remote(run_cell_in_temporary_folder).options(
            num_cpus=self.cpus_per_cell, max_retries=0
        )
        refs = {task.remote(c.experiment, self.keep, self.timeout_s): c for c in cells}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    cell = refs[ref]
                    try:
                        result: CellRun = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # a worker died, a task failed
                        result = CellRun(None, _first_line(exc), 0.0)
                    folder = folder_of(cell)
                    folder.mkdir(parents=True, exist_ok=True)
                    for name, content in result.files.items():
                        (folder / name).write_bytes(content)
                    result.files = {}
                    yield cell, result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"
