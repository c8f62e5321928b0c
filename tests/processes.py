"""Commands run as a user runs them, in their own process group (so that a test can signal or
kill the whole group, as a terminal does), ended for sure when the test ends."""

import os
import signal
import subprocess
import sys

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
