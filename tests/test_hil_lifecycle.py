"""Lifecycle of a HIL run: a controller killed mid-walk leaves every driver at zero torque
within its timeout (lock-step and real time, spawned processes over udp_multicast), Ctrl-C
stops everything cleanly, a silent peer is named."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from controller.walk_run import WalkConfig
from hil.bus.ports import open_ports
from hil.bus.shm import segment_path
from hil.cli.summary import summary_rows
from hil.config.experiment import Experiment
from hil.errors import PeerLost
from hil.histogram import Histogram
from hil.rig.emulator import Rig
from hil.rig.node import RigNode, RigReport
from hil.runtime.clocks import LockstepClock
from hil.runtime.launch import HilSession
from hil.runtime.loop import NodeLoop
from hil.runtime.node import LoopStats, NodeError
from hil.runtime.result import HilResult

TIMEOUT_S = 0.025  # RABBIT-HD50's command timeout (MIT firmware: 25 ms)


def _kill_controller_after(session: HilSession, ticks: int) -> HilResult:
    with session:  # a failed wait below still ends both processes
        session.start()
        deadline = time.monotonic() + 300
        while session.ticks("controller") < ticks:
            assert time.monotonic() < deadline, f"the controller did not reach {ticks} ticks"
            time.sleep(0.02)
        session.processes["controller"].kill()
        return session.wait()


def _assert_drivers_zeroed(result: HilResult) -> None:
    assert "controller" in result.errors and "died" in result.errors["controller"].message
    rig = result.rig
    assert rig is not None
    for driver in rig.drivers:
        assert driver.torque_nm == 0.0, driver
        assert driver.timed_out and driver.counters.timeouts >= 1, driver
    assert rig.last_command_s is not None and rig.all_zero_s is not None
    silent_s = rig.all_zero_s - rig.last_command_s
    # the firmware checks its timeout once per 1 ms step
    assert silent_s <= TIMEOUT_S + 0.0015, f"zeroed {silent_s * 1e3:.1f} ms after the last command"
    assert dict(summary_rows(result))["drivers zeroed"] == (
        f"{silent_s * 1e3:.1f} ms after the last command (timeout 25 ms + one step)"
    )


def _rig_report(last_command_s: float | None, all_zero_s: float | None) -> RigReport:
    empty = np.zeros(0)
    return RigReport(
        ticks=0,
        time_s=empty,
        com_x_m=empty,
        base_x_m=empty,
        base_z_m=empty,
        base_pitch_rad=empty,
        com_y_m=empty,
        base_yaw_rad=empty,
        torque_nm=empty,
        joint_velocity_rad_s=empty,
        fall_reason=None,
        fall_time_s=None,
        drivers=[],
        unaddressed={},
        last_command_s=last_command_s,
        all_zero_s=all_zero_s,
        latency_s=Histogram(),
        stats=LoopStats(),
        ports={},
        command_timeout_s=TIMEOUT_S,
    )


def test_the_summary_says_when_the_drivers_zeroed_after_the_controller_died() -> None:
    experiment = Experiment()
    died = {"controller": NodeError("ProcessDied", "controller process died (exit code -9)")}

    def rows(rig: RigReport, errors: dict[str, NodeError]) -> dict[str, str]:
        return dict(summary_rows(HilResult(experiment, experiment.bus, rig, None, errors, 1.0)))

    zeroed = rows(_rig_report(4.2, 4.227), died)["drivers zeroed"]
    assert zeroed == "27.0 ms after the last command (timeout 25 ms + one step)  LATE"
    zeroed = rows(_rig_report(4.2, 4.2255), died)["drivers zeroed"]
    assert zeroed == "25.5 ms after the last command (timeout 25 ms + one step)"
    assert "drivers zeroed" not in rows(_rig_report(4.2, 4.2255), {})  # a run that completed
    assert "drivers zeroed" not in rows(_rig_report(4.2, None), died)  # still driving


@pytest.mark.parametrize("kind", ["udp_multicast", "shm"])
def test_killing_the_controller_mid_walk_lockstep(kind: str) -> None:
    """Over shm the killed node's slot stays in the channel's file; the file goes all the
    same, with the rig (the last live node) or the launcher's cleanup."""
    walk = WalkConfig(duration_s=10.0)
    experiment = Experiment(bus={"kind": kind}, walk=walk, peer_timeout_s=0.5)
    session = HilSession(experiment)
    result = _kill_controller_after(session, ticks=2000)
    _assert_drivers_zeroed(result)
    assert result.rig is not None and result.rig.error is not None
    assert "controller is gone" in result.rig.error.message
    assert not result.ok
    if kind == "shm":
        assert not [c for c in session.bus.channels.values() if segment_path(c).exists()]


def test_killing_the_controller_real_time() -> None:
    """Real time: the rig keeps its own clock, so only the drivers' timeout acts. The robot stays
    on the gantry (hold_s beyond the run) so that the test does not depend on walking, and the
    controller's own stale-reply watchdog is widened past this machine's stalls (tens of ms)
    so that it is the kill, not a stall, that ends the run. The kill comes after 300 computed
    ticks of a 10 s schedule: a loaded machine skips ticks, and the run must still be going."""
    walk = WalkConfig(duration_s=10.0, hold_s=20.0)
    experiment = Experiment(
        mode="realtime", bus={"kind": "udp_multicast"}, walk=walk, stale_limit_s=1.0
    )
    _assert_drivers_zeroed(_kill_controller_after(HilSession(experiment), ticks=300))


def test_a_silent_controller_is_named_by_the_rig() -> None:
    experiment = Experiment(walk=WalkConfig(duration_s=1.0))
    wiring = experiment.load_wiring()
    bus = experiment.bus.resolved(wiring.buses, "silent")
    ports = open_ports(bus, "rig")
    try:
        loop = NodeLoop(RigNode(Rig(wiring, experiment.walk, "can0")), ports, stop=_NeverStop())
        clock = LockstepClock(startup_timeout_s=0.05, peer_timeout_s=0.05)
        with pytest.raises(PeerLost, match="no command for left_hip, left_knee, right_hip"):
            clock.tick(loop)
    finally:
        for port in ports.values():
            port.close()


class _NeverStop:
    def is_set(self) -> bool:
        return False

    def set(self) -> None:
        pass


def test_ctrl_c_stops_both_processes_cleanly(tmp_path: Path) -> None:
    """SIGINT to the whole process group, as a terminal's Ctrl-C does: exit code 130, the
    controller's stop frames sent, no process left behind."""
    can_log = tmp_path / "run.log"
    command = [
        sys.executable,
        "-c",
        "from hil.cli import main; main()",
        "run",
        "--bus",
        "udp_multicast",
        "--duration",
        "60",
        "--can-log",
        str(can_log),
    ]
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 300
        while not (can_log.exists() and can_log.stat().st_size > 100_000):  # walking
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no CAN traffic within 300 s"
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130, (out, err)
    assert "INTERRUPTED" in out
    assert _group_empty(process.pid, within_s=5.0), subprocess.run(
        ["ps", "-o", "pid,pgid,stat,args", "-g", str(process.pid)], capture_output=True, text=True
    ).stdout


def _group_empty(pgid: int, within_s: float) -> bool:
    """No process left in the group (multiprocessing's resource tracker exits last)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False
