"""Runs on one host never collide, and no node outlives its launcher: two `hil run` started at
the same moment both walk, each recording only its own run; a launcher killed with SIGKILL
takes its nodes and its recorder along, and the recording is finished."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from processes import HIL, finish, start

from hil.telemetry.record import read_recording


def _run_id(stderr: str) -> str:
    match = re.search(r"run: (hil-[0-9a-f]{8})", stderr)
    assert match, stderr
    return match.group(1)


def test_two_runs_started_at_once_both_walk() -> None:
    runs = [start(*HIL, "run", "--duration", "2") for _ in range(2)]
    outcomes = [finish(run) for run in runs]
    for run, (out, err) in zip(runs, outcomes, strict=True):
        assert run.returncode == 0, (out, err)
        assert "walked" in out
    assert _run_id(outcomes[0][1]) != _run_id(outcomes[1][1])


def test_two_recorded_udp_runs_at_once_each_record_only_their_own(tmp_path: Path) -> None:
    paths = [tmp_path / f"run{i}.mcap" for i in range(2)]
    runs = [
        start(*HIL, "run", "--bus", "udp_multicast", "--duration", "2", "--record", str(path))
        for path in paths
    ]
    outcomes = [finish(run) for run in runs]
    ids = []
    for run, (out, err), path in zip(runs, outcomes, paths, strict=True):
        assert run.returncode == 0, (out, err)
        assert "walked" in out and "0 lost" in out, out
        recording = read_recording(path)
        info = {role: json.loads(text) for role, text in recording.metadata["run_info"].items()}
        assert set(info) == {"controller", "rig"}
        assert {node["run_id"] for node in info.values()} == {_run_id(err)}
        joints = recording.messages["hil/rabbit/joints/command"]
        sequences = [m["sequence"] for m in joints]
        assert sequences == list(range(len(sequences))), "another run's messages, or a gap"
        assert 1990 <= len(sequences) <= 2000  # one run's 2 s at 1 kHz, not two runs'
        ids.append(_run_id(err))
    assert ids[0] != ids[1]


def _ended(pid: int) -> bool:
    """No such process, or only its zombie (exited, not yet reaped by init)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return stat.rsplit(")", 1)[1].split()[0] == "Z"


def _group_members(session_id: int) -> list[str]:
    """The session's processes still running ("pid state args"); a zombie has ended, and
    reaping it is init's job, which a busy host's init may do late."""
    listing = subprocess.run(
        ["ps", "-o", "pid=,stat=,args=", "-g", str(session_id)], capture_output=True, text=True
    )
    rows = [line.split(None, 2) for line in listing.stdout.splitlines() if line.strip()]
    return [" ".join(row)[:120] for row in rows if not row[1].startswith("Z")]


def _wait_until(condition: object, timeout_s: float, what: object) -> None:
    """`what`: a description, or a callable giving one (called on failure)."""
    deadline = time.monotonic() + timeout_s
    while not condition():  # type: ignore[operator]
        if time.monotonic() > deadline:
            pytest.fail(f"waited {timeout_s:g} s for {what() if callable(what) else what}")
        time.sleep(0.05)


def test_a_launcher_killed_with_sigkill_leaves_no_process_and_a_finished_recording(
    tmp_path: Path,
) -> None:
    path = tmp_path / "killed.mcap"
    run = start(*HIL, "run", "--bus", "udp_multicast", "--duration", "120", "--record", str(path))
    try:
        # the recorder writes as soon as the nodes publish: the run is walking
        _wait_until(lambda: path.exists() and path.stat().st_size > 50_000, 300, "a recording")
        assert len(_group_members(run.pid)) >= 4, _group_members(run.pid)  # launcher + 3
        os.kill(run.pid, signal.SIGKILL)  # the launcher only, as an OOM killer would
        run.wait(timeout=10)
        _wait_until(
            lambda: not _group_members(run.pid),
            30,
            lambda: f"the nodes and the recorder to end; left: {_group_members(run.pid)}",
        )
    finally:
        if _group_members(run.pid):
            os.killpg(run.pid, signal.SIGKILL)
    with path.open("rb") as file:
        summary = make_reader(file).get_summary()
    assert summary is not None and summary.statistics is not None  # the file was finished
    assert summary.statistics.message_count > 100


def test_a_launcher_that_exits_without_waiting_ends_its_nodes() -> None:
    """A script that starts a run and ends (an exception, a forgotten wait()) exits at once, and
    its nodes with it: multiprocessing joins non-daemon children at exit, which hung pytest."""
    script = (
        "from hil.config.experiment import Experiment\n"
        "from hil.runtime.launch import HilSession\n"
        "from controller.walk_run import WalkConfig\n"
        "session = HilSession(Experiment(bus={'kind': 'udp_multicast'},"
        " walk=WalkConfig(duration_s=60.0)))\n"
        "session.start()\n"
        "print(' '.join(str(p.pid) for p in session.processes.values()), flush=True)\n"
        "while session.ticks('controller') < 100:  # both nodes are up and walking\n"
        "    time.sleep(0.05)\n"
        "raise SystemExit(3)\n"
    )
    launcher = subprocess.run(
        [sys.executable, "-c", "import time\n" + script],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert launcher.returncode == 3, launcher.stderr
    pids = [int(pid) for pid in launcher.stdout.split()]
    assert len(pids) == 2

    def gone() -> bool:
        return all(_ended(pid) for pid in pids)

    _wait_until(gone, 30, f"node processes {pids} to end")
