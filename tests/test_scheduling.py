"""Real-time scheduling of a node's loop (SCHED_FIFO, CPU pinning, mlockall), on this Linux
kernel: applied to the calling thread, undone after, and refused with a clear error."""

import os
import resource
import threading
from collections.abc import Callable
from typing import TypeVar

import pytest
from click.testing import CliRunner

from controller.walk_run import WalkConfig
from hil.cli import cli
from hil.cli.summary import summary_rows
from hil.config.experiment import Experiment
from hil.errors import HilError
from hil.runtime.launch import HilSession
from hil.runtime.scheduling import Scheduling, in_effect, scheduled
from motor_models.config_io import validate
from motor_models.errors import ConfigError

T = TypeVar("T")
PRIORITY = 10


def _in_thread(fn: Callable[[], T]) -> T:
    """Run `fn` in a fresh thread (scheduling is per thread) and return what it returned."""
    result: list[T] = []
    errors: list[BaseException] = []

    def run() -> None:
        try:
            result.append(fn())
        except BaseException as exc:
            errors.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    if errors:
        raise errors[0]
    return result[0]


def _may_use_fifo() -> bool:
    soft, _ = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return os.geteuid() == 0 or soft == resource.RLIM_INFINITY or soft >= PRIORITY


def test_scheduling_is_applied_to_the_thread_and_undone_after() -> None:
    cpu = max(os.sched_getaffinity(0))
    wanted = Scheduling(priority=PRIORITY, cpus={"controller": cpu}, lock_memory=True)

    def run() -> tuple[str, str, tuple[int, int, set[int]]]:
        before = in_effect()
        with scheduled(wanted, "controller") as during:
            inside = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            assert inside == (os.SCHED_FIFO, PRIORITY)
            assert os.sched_getaffinity(0) == {cpu}
        after = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        return before, during, (*after, os.sched_getaffinity(0))

    if not _may_use_fifo():
        with pytest.raises(HilError, match=r"not permitted.*CAP_SYS_NICE"):
            _in_thread(run)
        return
    before, during, (policy, priority, affinity) = _in_thread(run)
    assert during.startswith(f"SCHED_FIFO {PRIORITY}, CPU {cpu}, ") and "MB locked" in during
    assert (policy, priority) == (os.SCHED_OTHER, 0) and affinity == os.sched_getaffinity(0)
    assert before.startswith("SCHED_OTHER") and "locked" not in in_effect()


def test_a_node_not_named_keeps_its_cpus_and_the_default_changes_nothing() -> None:
    pinned = Scheduling(cpus={"rig": min(os.sched_getaffinity(0))})

    def run() -> tuple[str, str]:
        with scheduled(pinned, "controller") as controller, scheduled(Scheduling(), "rig") as rig:
            return controller, rig

    controller, rig = _in_thread(run)
    assert controller == rig == in_effect()


def test_a_cpu_the_process_may_not_use_is_named() -> None:
    def run() -> None:
        with scheduled(Scheduling(cpus={"rig": 4096}), "rig"):
            pytest.fail("ran on a CPU that does not exist")

    with pytest.raises(HilError, match="CPU 4096 is not one this process may run on"):
        _in_thread(run)


def test_lock_step_refuses_scheduling() -> None:
    with pytest.raises(ConfigError, match=r"scheduling .* is for mode realtime"):
        validate(Experiment, {"scheduling": {"priority": 80}}, "experiment")
    realtime = {"mode": "realtime", "scheduling": {"priority": 80, "cpus": {"rig": 0}}}
    assert validate(Experiment, realtime, "experiment").scheduling.cpus == {"rig": 0}
    with pytest.raises(ConfigError, match="priority"):
        validate(Experiment, {"mode": "realtime", "scheduling": {"priority": 100}}, "experiment")


@pytest.mark.parametrize("item", ["ctl=1", "controller", "rig=x"])
def test_the_cpu_option_names_a_bad_item(item: str) -> None:
    result = CliRunner().invoke(cli, ["run", "--mode", "realtime", "--cpu", item])
    assert result.exit_code == 2
    assert f"--cpu {item!r}: expected NODE=CPU" in result.output


@pytest.mark.parametrize("bus", ["udp_multicast", "virtual"])
def test_each_node_of_a_run_reports_the_scheduling_it_ran_under(bus: str) -> None:
    """Pinned nodes of a real-time run, in their own processes or as two threads of this one:
    each loop's scheduling as its kernel reported it, in the summary. On the gantry (no walk to
    depend on), the stale-reply watchdog widened past this machine's stalls."""
    cpus = sorted(os.sched_getaffinity(0))
    pinned = {"controller": cpus[-1], "rig": cpus[0]}
    experiment = Experiment(
        mode="realtime",
        bus={"kind": bus},
        walk=WalkConfig(duration_s=0.5, hold_s=5.0),
        stale_limit_s=1.0,
        telemetry={"enabled": False},
        scheduling={"cpus": pinned},
    )
    result = HilSession(experiment).run()
    assert result.controller is not None and result.rig is not None, result
    assert result.controller.stats.scheduling == f"SCHED_OTHER, CPU {pinned['controller']}"
    assert result.rig.stats.scheduling == f"SCHED_OTHER, CPU {pinned['rig']}"
    rows = dict(summary_rows(result))
    assert rows["scheduling"] == result.controller.stats.scheduling
    assert rows["rig scheduling"] == result.rig.stats.scheduling
    assert os.sched_getaffinity(0) == set(cpus)  # the threads' pinning did not leak here
