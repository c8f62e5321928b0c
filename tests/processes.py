"""Commands run as a user runs them, in their own process group (so that a test can signal or
kill the whole group, as a terminal does), ended for sure when the test ends."""

import os
import select
import signal
import subprocess
import sys
import threading
import time

HIL = [sys.executable, "-c", "from hil.cli import main; main()"]
"""`hil` with this interpreter (the venv's console script may not be on PATH)."""
TIMEOUT_S = 600.0


def start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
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
