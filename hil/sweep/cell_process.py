"""One cell, run as `hil run` in its own process, in a folder of its own: the experiment file,
the child's output (log.txt), its summary (summary.json) and the artefacts asked for. A crash,
a kill or a hang is a result too (`CellRun.error`), never an exception."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ARTEFACTS = {"can-log": ("--can-log", "can.log"), "mcap": ("--record", "telemetry.mcap")}
"""`--keep` names → (hil run's option, the file in the cell's folder)."""
SUMMARY, LOG, EXPERIMENT = "summary.json", "log.txt", "experiment.yaml"
TERMINATE_GRACE_S = 10.0
"""After SIGTERM (timeout, Ctrl-C), how long a run has to finish its files before SIGKILL."""


@dataclass
class CellRun:
    """What one cell's process gave: its summary document, or why there is none."""

    document: dict[str, Any] | None
    error: str | None
    process_s: float
    """Wall time of the whole process (interpreter start and imports included)."""
    files: dict[str, bytes] = field(default_factory=dict)
    """The folder's files, for an engine whose worker's folder is not the sweep's (Ray)."""


class Running:
    """The cells' processes now running, so that Ctrl-C can end them (thread safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._processes: set[subprocess.Popen[bytes]] = set()
        self.cancelled = threading.Event()

    def add(self, process: "subprocess.Popen[bytes]") -> None:
        with self._lock:
            self._processes.add(process)

    def discard(self, process: "subprocess.Popen[bytes]") -> None:
        with self._lock:
            self._processes.discard(process)

    def cancel(self) -> None:
        """No new cell starts; every running one gets SIGINT (it ends as on Ctrl-C), and
        SIGKILL if it has not ended within the grace."""
        self.cancelled.set()
        with self._lock:
            processes = list(self._processes)
        for process in processes:
            _signal_group(process, signal.SIGINT)
        deadline = time.monotonic() + TERMINATE_GRACE_S
        for process in processes:
            try:
                process.wait(max(deadline - time.monotonic(), 0.0))
            except subprocess.TimeoutExpired:
                _signal_group(process, signal.SIGKILL)


def _signal_group(process: "subprocess.Popen[bytes]", signum: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signum)


def _error_of(returncode: int, log: Path) -> str:
    """Why a process left no summary: the signal that killed it, or its exit code and the last
    line it wrote."""
    if returncode < 0:
        return f"killed by {signal.Signals(-returncode).name}"
    lines = [line for line in log.read_text(errors="replace").splitlines() if line.strip()]
    last = lines[-1].strip() if lines else "no output"
    return f"exit code {returncode}: {last}"


def run_cell(
    experiment: dict[str, Any],
    folder: Path,
    keep: tuple[str, ...],
    timeout_s: float,
    running: Running | None = None,
) -> CellRun:
    """`hil run folder/experiment.yaml --json folder/summary.json [artefacts]` in a new
    process group that dies with this thread; SIGTERM after `timeout_s`, SIGKILL after the
    grace."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / EXPERIMENT).write_text(yaml.safe_dump(experiment, sort_keys=False))
    (folder / SUMMARY).unlink(missing_ok=True)
    command = [sys.executable, "-m", "hil.sweep.child", str(os.getpid()), "run", EXPERIMENT]
    command += ["--json", SUMMARY]
    for name in keep:
        option, file_name = ARTEFACTS[name]
        command += [option, file_name]
    started = time.perf_counter()
    if running is not None and running.cancelled.is_set():
        return CellRun(None, "cancelled before it started", 0.0)
    with (folder / LOG).open("wb") as log:
        process = subprocess.Popen(
            command,
            cwd=folder,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # Ctrl-C reaches the sweep, which ends the cells in order
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        if running is not None:
            running.add(process)
            if running.cancelled.is_set():  # cancelled while it started: end it like the rest
                _signal_group(process, signal.SIGINT)
        error = None
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            error = f"timed out after {timeout_s:g} s"
            _signal_group(process, signal.SIGTERM)
            try:
                process.wait(TERMINATE_GRACE_S)
            except subprocess.TimeoutExpired:
                _signal_group(process, signal.SIGKILL)
                process.wait()
        finally:
            if running is not None:
                running.discard(process)
    process_s = time.perf_counter() - started
    summary = folder / SUMMARY
    if error is None and summary.is_file():
        return CellRun(json.loads(summary.read_text()), None, process_s)
    return CellRun(None, error or _error_of(process.returncode, folder / LOG), process_s)


def run_cell_in_temporary_folder(
    experiment: dict[str, Any], keep: tuple[str, ...], timeout_s: float
) -> CellRun:
    """`run_cell` in a temporary folder, the folder's files returned in the result: what a Ray
    task runs on whichever machine it lands on."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="hil-sweep-") as temporary:
        folder = Path(temporary)
        result = run_cell(experiment, folder, keep, timeout_s)
        result.files = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    return result
