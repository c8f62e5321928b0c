"""Commands run as a user runs them, in their own process group (so that a test can signal or
kill the whole group, as a terminal does), ended for sure when the test ends."""

import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

import pytest

HIL = [sys.executable, "-c", "from hil.cli import main; main()"]
"""`hil` with this interpreter (the venv's console script may not be on PATH)."""
TIMEOUT_S = 600.0


def start(*args: str, output: IO[str] | None = None) -> subprocess.Popen[str]:
    """Pipes for stdout and stderr; or both into `output`, a file, for a process nobody reads
    while it runs (a full pipe would block it)."""
    return subprocess.Popen(
        [*args],
        stdout=subprocess.PIPE if output is None else output,
        stderr=subprocess.PIPE if output is None else subprocess.STDOUT,
        text=True,
        start_new_session=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )


def finish(process: subprocess.Popen[str], timeout_s: float = TIMEOUT_S) -> tuple[str, str]:
    """Its (stdout, stderr) once it has exited; after `timeout_s` its group is killed."""
    try:
        out, err = process.communicate(timeout=timeout_s)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    return out, err


class Reader:
    """A thread that reads a process's stdout to its end."""

    def __init__(self, process: subprocess.Popen[str]) -> None:
        self.process = process
        self.lines: list[str] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line)

    def text(self, timeout_s: float) -> str:
        self.process.wait(timeout=timeout_s)
        self.thread.join(timeout_s)
        return "".join(self.lines)


def await_line(process: subprocess.Popen[str], start: str, timeout_s: float) -> None:
    """Read the process's stderr until a line starting with `start` (the rest stays unread)."""
    assert process.stderr is not None
    deadline = time.monotonic() + timeout_s
    while True:
        remaining = deadline - time.monotonic()
        assert remaining > 0, f"no line {start!r} on stderr within {timeout_s:g} s"
        ready, _, _ = select.select([process.stderr], [], [], remaining)
        if ready:
            line = process.stderr.readline()
            assert line, f"stderr closed before {start!r} (exit {process.poll()})"
            if line.startswith(start):
                return


def tail(path: Path, chars: int = 4000) -> str:
    """The end of a process's output file, for a failure message."""
    return path.read_text(errors="replace")[-chars:]


def live_members(session_id: int) -> list[str]:
    """The session's processes still running ("pid state args"). A zombie has ended; reaping an
    orphan's zombie is init's job, which a busy host's (or a container's) init may do late."""
    listing = subprocess.run(
        ["ps", "-o", "pid=,stat=,args=", "-g", str(session_id)], capture_output=True, text=True
    )
    rows = [line.split(None, 2) for line in listing.stdout.splitlines() if line.strip()]
    return [" ".join(row)[:120] for row in rows if not row[1].startswith("Z")]


def wait_until(
    condition: Callable[[], bool], timeout_s: float, what: str | Callable[[], str]
) -> None:
    """Polls `condition` every 50 ms; fails naming `what` (a callable is asked on failure)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"waited {timeout_s:g} s for {what() if callable(what) else what}")
        time.sleep(0.05)
