"""Runs on one host never collide, and no node outlives its launcher: two `hil run` started at
the same moment both walk, each recording only its own run; a launcher killed with SIGKILL
takes its nodes and its recorder along, and the recording is finished."""

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from processes import HIL, finish, live_members, start, tail, wait_until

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


def test_a_launcher_killed_with_sigkill_leaves_no_process_and_a_finished_recording(
    tmp_path: Path,
) -> None:
    path, output_path = tmp_path / "killed.mcap", tmp_path / "run.out"
    output = output_path.open("w")
    args = ["run", "--bus", "udp_multicast", "--duration", "120", "--record", str(path)]
    run = start(*HIL, *args, output=output)
    try:
        # the recorder writes as soon as the nodes publish: the run is walking
        wait_until(lambda: path.exists() and path.stat().st_size > 50_000, 300, "a recording")
        assert len(live_members(run.pid)) >= 4, live_members(run.pid)  # launcher + 3
        os.kill(run.pid, signal.SIGKILL)  # the launcher only, as an OOM killer would
        run.wait(timeout=10)
        wait_until(
            lambda: not live_members(run.pid),
            30,
            lambda: (
                f"the nodes and the recorder to end; left: {live_members(run.pid)}; "
                f"their output: {tail(output_path)}"
            ),
        )
    finally:
        if live_members(run.pid):
            os.killpg(run.pid, signal.SIGKILL)
        output.close()
    with path.open("rb") as file:
        summary = make_reader(file).get_summary()
    finished = f"the recording was not finished: {tail(output_path)}"
    assert summary is not None and summary.statistics is not None, finished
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

    wait_until(gone, 30, f"node processes {pids} to end")


@pytest.mark.parametrize(
    ("on_signal", "hung_line", "printed"),
    [("None", 8, ""), ("lambda signum: print('told', signum, flush=True)", 6, "told 15\n")],
    ids=["unwinding", "told"],
)
def test_a_process_that_hangs_after_sigterm_exits_at_its_unwind_deadline(
    on_signal: str, hung_line: int, printed: str
) -> None:
    """The nodes' way (LauncherGone unwinds, here into a cleanup that never returns) and the
    recorder's (a callback that should end the loop, here one that never looks): either way the
    process ends at the deadline, its stack naming where it hung."""
    script = (
        "import os, time\n"
        "from hil.runtime.lifetime import die_with_parent\n"
        f"die_with_parent(os.getppid(), on_signal={on_signal}, unwind_limit_s=1.0)\n"
        "try:\n"
        "    print('armed', flush=True)  # inside: SIGTERM may land before this line ends\n"
        "    time.sleep(600)\n"
        "finally:\n"
        "    time.sleep(600)  # a cleanup that never returns\n"
    )
    process = start(sys.executable, "-c", script)
    assert process.stdout is not None
    assert process.stdout.readline() == "armed\n"
    process.send_signal(signal.SIGTERM)
    out, err = finish(process, timeout_s=60)
    assert process.returncode == 1, err
    assert out == printed  # a callback, where there is one, was called once, with SIGTERM (15)
    assert "Timeout (0:00:01)!" in err and f"line {hung_line} in <module>" in err, err
