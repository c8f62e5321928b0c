"""How Linux schedules a real-time node's loop: SCHED_FIFO at a priority (the loop preempts every
ordinary task), pinned to one CPU (no migrations, warm caches), and its process's memory locked
(mlockall: no page fault at a deadline). What each buys on this VM is in docs/performance.md.

Applied to the thread that runs the node's loop (the policy and the affinity are per thread on
Linux) and undone when the loop ends, so an in-process run leaves its caller as it was.
"""

import ctypes
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Literal

from pydantic import BaseModel, Field

from hil.errors import HilError
from motor_models.config_io import STRICT

Role = Literal["controller", "rig"]
MCL_CURRENT, MCL_FUTURE = 1, 2
"""mlockall's flags (<sys/mman.h> on x86 and Arm Linux)."""
PRIVILEGE_HINT = (
    "run as root, give the interpreter CAP_SYS_NICE (setcap cap_sys_nice+ep), or raise the "
    "user's rtprio limit (ulimit -r, /etc/security/limits.conf)"
)


class Scheduling(BaseModel):
    """`scheduling:` of an experiment (real time only; the default changes nothing)."""

    model_config = STRICT

    priority: int | None = Field(None, ge=1, le=99)
    """SCHED_FIFO priority of each node's loop thread, 1-99 (PREEMPT_RT kernels run their
    interrupt threads at 50); None: the default policy, SCHED_OTHER."""
    cpus: dict[Role, int] = Field(default_factory=dict)
    """The CPU each node's loop thread runs on, e.g. {controller: 1, rig: 0}; a node not named
    runs on any."""
    lock_memory: bool = False
    """mlockall(MCL_CURRENT | MCL_FUTURE) in each node's process while its loop runs."""

    @property
    def is_default(self) -> bool:
        return self.priority is None and not self.cpus and not self.lock_memory


def in_effect() -> str:
    """The calling thread's scheduling as the kernel reports it, for a node's summary, e.g.
    'SCHED_FIFO 80, CPU 1, 412 MB locked'."""
    policy = os.sched_getscheduler(0)
    if policy in (os.SCHED_FIFO, os.SCHED_RR):
        name = "SCHED_FIFO" if policy == os.SCHED_FIFO else "SCHED_RR"
        parts = [f"{name} {os.sched_getparam(0).sched_priority}"]
    else:
        parts = ["SCHED_OTHER"]
    cpus = sorted(os.sched_getaffinity(0))
    parts.append(f"CPU {cpus[0]}" if len(cpus) == 1 else f"any of {len(cpus)} CPUs")
    locked_mb = _locked_mb()
    if locked_mb >= 1.0:  # libraries lock a page or two of their own
        parts.append(f"{locked_mb:.0f} MB locked")
    return ", ".join(parts)


def _locked_mb() -> float:
    """VmLck of this process (Linux), MB; 0 where unknown."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmLck:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


@contextmanager
def scheduled(scheduling: Scheduling, role: str) -> Iterator[str]:
    """Run the block under `scheduling` for node `role`, given what is in effect
    (`in_effect`); HilError naming what the kernel refused, and what would permit it, before
    anything runs."""
    if scheduling.is_default:
        yield in_effect()
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    affinity = os.sched_getaffinity(0)
    locked = False
    try:
        cpu = scheduling.cpus.get(role)  # type: ignore[call-overload]
        if cpu is not None:
            _pin(cpu, affinity)
        if scheduling.lock_memory:
            _lock_memory()
            locked = True
        if scheduling.priority is not None:
            _fifo(scheduling.priority)
        yield in_effect()
    finally:
        os.sched_setscheduler(0, policy, param)  # lowering one's own priority needs no privilege
        os.sched_setaffinity(0, affinity)
        if locked:
            _unlock_memory()


def _pin(cpu: int, allowed: set[int]) -> None:
    if cpu not in allowed:
        raise HilError(
            f"scheduling.cpus: CPU {cpu} is not one this process may run on "
            f"({', '.join(map(str, sorted(allowed)))})"
        )
    os.sched_setaffinity(0, {cpu})


def _fifo(priority: int) -> None:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError as exc:
        raise HilError(
            f"scheduling.priority: SCHED_FIFO {priority} not permitted ({exc.strerror}): "
            f"{PRIVILEGE_HINT}"
        ) from exc


_lockers = 0
"""Loops of this process that hold its memory locked (both nodes' threads on the virtual bus):
the last one to end unlocks it."""
_lockers_lock = threading.Lock()


def _lock_memory() -> None:
    global _lockers
    with _lockers_lock:
        if _lockers == 0 and _libc().mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
            error = ctypes.get_errno()
            raise HilError(
                f"scheduling.lock_memory: mlockall failed ({os.strerror(error)}): raise the "
                f"memlock limit (ulimit -l unlimited) or {PRIVILEGE_HINT}"
            )
        _lockers += 1


def _unlock_memory() -> None:
    global _lockers
    with _lockers_lock:
        _lockers -= 1
        if _lockers == 0:
            _libc().munlockall()


def _libc() -> ctypes.CDLL:
    return ctypes.CDLL(None, use_errno=True)
