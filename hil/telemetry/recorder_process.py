"""`hil run --record FILE.mcap`: a recorder in its own (spawned) process, subscribed before the
nodes publish their first message, stopped after they have finished. A slow or dead recorder
cannot stall a real-time loop (its publishers drop); in lock-step the nodes wait for it."""

import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from multiprocessing.process import BaseProcess
from pathlib import Path
from typing import Any

from hil.errors import HilError, HilTimeout
from hil.runtime.lifetime import SharedFlag

READY_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class RecordingSummary:
    path: str
    messages: int
    lost: int
    """Messages missing by sequence number (every key counted from its sequence 0)."""
    bad: int
    problems: tuple[str, ...]
    interrupted: bool = False
    """Ctrl-C reached the recorder: the file is complete up to then."""


def _recorder_main(
    path: str, connect: list[str], ready: Any, stop: Any, results: Any, parent_pid: int
) -> None:
    import threading

    from hil.logs import configure_logging
    from hil.runtime.lifetime import die_with_parent
    from hil.telemetry.record import record
    from hil.telemetry.subscribe import Subscription

    # a killed `hil run` (SIGTERM) or Ctrl-C (SIGINT) ends the loop between two writes, never
    # inside one: an exception raised mid-record left a torn record before the index
    signalled = threading.Event()
    die_with_parent(parent_pid, on_signal=lambda signum: signalled.set())
    configure_logging()  # its launcher's level (HIL_LOG_LEVEL, inherited)
    try:
        subscription = Subscription(connect)
        ready.set()
        record(Path(path), subscription, lambda: stop.is_set() or signalled.is_set())
        if os.getppid() != parent_pid:  # the launcher is gone: nobody waits for a summary
            results.cancel_join_thread()
            subscription.close()
            return
        accounts = subscription.accounts.values()
        results.put(
            RecordingSummary(
                path,
                sum(a.count for a in accounts),
                sum(a.lost for a in accounts),
                sum(a.bad for a in accounts),
                tuple(subscription.problems),
                interrupted=signalled.is_set() and not stop.is_set(),
            )
        )
        subscription.close()
    except Exception as exc:  # reported by start() or stop()
        results.put(f"{type(exc).__name__}: {exc}")


class RecorderProcess:
    def __init__(self, path: Path, connect: list[str]) -> None:
        context = mp.get_context("spawn")
        # lock-free flags: a recorder killed while holding an Event's lock would hang stop()
        self._ready, self._stop = SharedFlag(context), SharedFlag(context)
        self._results = context.Queue()
        self.process: BaseProcess = context.Process(
            target=_recorder_main,
            name="hil-recorder",
            daemon=True,  # an interpreter that exits without stop() ends it, not joins it
            args=(str(path), connect, self._ready, self._stop, self._results, os.getpid()),
        )

    def start(self) -> None:
        self.process.start()
        deadline = time.monotonic() + READY_TIMEOUT_S
        while not self._ready.wait(0.1):
            if not self.process.is_alive():
                try:
                    why = self._results.get(timeout=1.0)
                except Exception:
                    why = f"exit code {self.process.exitcode}"
                raise HilError(f"the recorder failed to start: {why}")
            if time.monotonic() > deadline:
                self.process.terminate()
                self.process.join(5.0)
                raise HilTimeout(f"the recorder did not start within {READY_TIMEOUT_S:g} s")

    def stop(self) -> RecordingSummary:
        self._stop.set()
        try:
            outcome = self._results.get(timeout=STOP_TIMEOUT_S)
        except Exception as exc:
            raise HilError(f"the recorder did not finish its file: {exc}") from exc
        finally:
            self.process.join(5.0)
            if self.process.is_alive():
                self.process.terminate()
        if not isinstance(outcome, RecordingSummary):
            raise HilError(f"the recorder failed: {outcome}")
        return outcome
