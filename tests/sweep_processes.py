"""A small sweep file for the sweep tests, and a sweep's cell processes (each `python -m
hil.sweep.child`, in a session of its own, working in its cell's folder), so that a test can
kill one or check that none is left."""

import os
import time
from collections.abc import Callable
from pathlib import Path

import yaml

POLL_S = 0.05
SHORT_S = 0.6
"""A cell that walks briefly (a test's long cell runs a minute, long enough to kill)."""


def write_sweep(folder: Path, axes: str) -> Path:
    """folder/sweep.yaml: SHORT_S runs, telemetry off, these axes (YAML flow mapping)."""
    path = folder / "sweep.yaml"
    path.write_text(
        f"base: {{walk: {{duration_s: {SHORT_S}}}, telemetry: {{enabled: false}}}}\naxes: {axes}\n"
    )
    return path


def cell_processes(under: str = "") -> dict[int, Path]:
    """pid → working folder of every live cell process whose folder starts with `under`."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().split(b"\0")
            folder = Path(os.readlink(entry / "cwd"))
        except OSError:  # gone meanwhile, or not ours to read
            continue
        if b"hil.sweep.child" in command and str(folder).startswith(under):
            found[int(entry.name)] = folder
    return found


def parent_of(pid: int) -> int:
    """The pid a cell process was told to die with (its first argument)."""
    command = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    return int(command[command.index(b"hil.sweep.child") + 1])


def long_cell(under: str, duration_s: float) -> int:
    """The pid of the running cell whose experiment runs `duration_s` simulated seconds."""
    for pid, folder in cell_processes(under).items():
        try:
            experiment = yaml.safe_load((folder / "experiment.yaml").read_text())
        except OSError:
            continue
        if experiment["walk"]["duration_s"] == duration_s:
            return pid
    raise LookupError(f"no cell of {duration_s} s running under {under!r}")


def wait_for(condition: Callable[[], object], timeout_s: float, what: str) -> None:
    """Poll `condition` until it is truthy (and does not raise LookupError)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            if condition():
                return
        except LookupError:
            pass
        if time.monotonic() > deadline:
            raise AssertionError(f"not within {timeout_s:g} s: {what}")
        time.sleep(POLL_S)
