"""A spawned process never outlives its launcher: on Linux the kernel sends it SIGTERM the
moment the launcher dies (`prctl(PR_SET_PDEATHSIG)`, which a SIGKILL of the launcher cannot
skip), and SIGTERM unwinds the process like Ctrl-C does, so that its `finally` blocks still
send the stop frames and close their files. Elsewhere a watchdog thread polls the parent.
A process told to end that is still unwinding after `UNWIND_LIMIT_S` exits anyway, printing
every thread's stack: a cleanup that hangs must not leave it running."""

import ctypes
import faulthandler
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from types import FrameType
from typing import Any

PR_SET_PDEATHSIG = 1
WATCHDOG_PERIOD_S = 0.2
UNWIND_LIMIT_S = 15.0
"""A node closes its ports and the recorder finishes its file in well under a second."""


class SharedFlag:
    """A flag the launcher and its spawned nodes share, without a lock: one shared byte,
    written once (set) and read at every tick. multiprocessing's Event and Value take a lock
    for each read; a node SIGKILLed while holding it left every other process blocked on it
    for good (seen: a controller killed mid-walk hung the rig and the launcher in `is_set()`)."""

    def __init__(self, context: Any) -> None:
        self._value = context.RawValue(ctypes.c_bool, False)

    def is_set(self) -> bool:
        return bool(self._value.value)

    def set(self) -> None:
        self._value.value = True

    def wait(self, timeout_s: float) -> bool:
        """True once set; False after `timeout_s` (polled)."""
        deadline = time.monotonic() + timeout_s
        while not self.is_set():
            if time.monotonic() >= deadline:
                return False
            time.sleep(FLAG_POLL_S)
        return True


FLAG_POLL_S = 0.01


class LauncherGone(KeyboardInterrupt):
    """Raised in a spawned process by SIGTERM (its launcher died, or it was told to end):
    a KeyboardInterrupt, so that it unwinds the way Ctrl-C does."""


def die_with_parent(
    parent_pid: int,
    on_signal: Callable[[int], None] | None = None,
    unwind_limit_s: float = UNWIND_LIMIT_S,
) -> None:
    """Call first thing in a spawned process, with the launcher's pid. By default SIGTERM
    raises `LauncherGone` wherever the process is; a process that must not be interrupted
    mid-write (the recorder, whose file would tear inside a record) passes `on_signal`, which
    is called instead, for SIGTERM and SIGINT, and ends its loop between two writes. Either
    way the signal starts the unwind deadline: faulthandler's watchdog, a C thread that dumps
    the stacks and exits (code 1) even while a hung thread holds the GIL."""

    def arm_deadline() -> None:
        faulthandler.dump_traceback_later(unwind_limit_s, exit=True)

    def terminate(signum: int, frame: FrameType | None) -> None:
        arm_deadline()
        raise LauncherGone(f"signal {signum}: the launcher is gone")

    if on_signal is None:
        signal.signal(signal.SIGTERM, terminate)
    else:
        told = on_signal

        def tell(signum: int, frame: FrameType | None) -> None:
            arm_deadline()
            told(signum)

        for signum in (signal.SIGTERM, signal.SIGINT):
            signal.signal(signum, tell)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    else:
        threading.Thread(target=_watch, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


def _watch(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(WATCHDOG_PERIOD_S)
    os.kill(os.getpid(), signal.SIGTERM)
