"""Kills leave clean files. The recorder ends a chunk 100 ms (wall time) after its first message
and the CAN log is written out whole lines at least every 100 ms, so a SIGKILL loses at most
that; `hil telemetry repair` makes a cut recording complete (summary, index) and drops a CAN
log's cut last line. Against real runs: a launcher killed alone (its nodes and recorder get
SIGTERM and finish their files), and a whole process group killed at once (every file cut
mid-write), each at a random moment: nothing is left running, and every message up to the cut
is in the (repaired) files, in order, without a gap."""

import json
import os
import random
import signal
import struct
import subprocess
import time
from pathlib import Path

import can
import numpy as np
import pytest
from click.testing import CliRunner
from mcap.exceptions import McapError
from mcap.reader import make_reader
from processes import HIL, live_members, start, tail, wait_until

from hil.bus.can_log import FLUSH_S, CanLog
from hil.cli import cli
from hil.telemetry.record import CHUNK_S, McapRecorder, read_recording
from hil.telemetry.repair import repair_recording
from hil.telemetry.schema import EVENTS, MESSAGE_TYPES, Telemetry
from hil.telemetry.subscribe import Arrival

TICK_S = 0.001
KEY = "hil/test/events/log/unit"
SEED = 24


def _arrival(sequence: int) -> Arrival:
    values = {"kind": "touchdown", "detail": f"message {sequence}"}
    message = Telemetry(EVENTS, sequence, time.time_ns(), sequence * TICK_S, values)
    return Arrival(KEY, message, time.time_ns())


def _write_for(recorder: McapRecorder, seconds: float, first: int = 0) -> int:
    """Messages at ~1 kHz, flushed after each as `record()` does; the next sequence number."""
    sequence, end = first, time.monotonic() + seconds
    while time.monotonic() < end:
        recorder.write(_arrival(sequence))
        recorder.flush()
        sequence += 1
        time.sleep(TICK_S)
    return sequence


def _sequences(path: Path) -> dict[str, list[int]]:
    recording = read_recording(path)
    return {key: [m["sequence"] for m in ms] for key, ms in recording.messages.items()}


def test_the_recorder_writes_a_chunk_at_least_every_100_ms(tmp_path: Path) -> None:
    path = tmp_path / "open.mcap"
    recorder = McapRecorder(path)
    written = _write_for(recorder, 1.0)
    stopped_ns = time.time_ns()
    # not finished, as if killed now: what is on disk is every chunk ended so far
    recording = read_recording(path)
    assert not recording.complete
    kept = recording.messages[KEY]
    assert [m["sequence"] for m in kept] == list(range(len(kept)))
    lost_s = (stopped_ns - kept[-1]["time_ns"]) / 1e9
    assert lost_s <= CHUNK_S + 0.02, f"the last {lost_s:.3f} s were not on disk"
    assert 8 <= recorder.chunks <= 12  # 100 ms chunks, not one per message
    time.sleep(CHUNK_S)
    recorder.flush()  # what record() does when nothing arrives: the open chunk ends on time
    assert len(read_recording(path).messages[KEY]) == written
    recorder.finish({})


@pytest.mark.parametrize("cut", range(5))
def test_repair_keeps_every_complete_chunk_of_a_cut_recording(cut: int, tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    recorder = McapRecorder(full)
    recorder.write_run_info({"controller": json.dumps({"run_id": "hil-test"})})
    _write_for(recorder, 0.5)
    recorder.finish({})
    data = full.read_bytes()
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: random.Random(cut).randrange(len(data) // 3, len(data) - 20)])
    before = _sequences(path)[KEY]  # the streaming read: every complete chunk
    repaired = repair_recording(path)
    copies = 2  # each event: its JSON message and its foxglove.Log
    assert not repaired.complete and repaired.messages == copies * len(before)
    with path.open("rb") as file:
        reader = make_reader(file)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == copies * len(before)
        sequences = [m.sequence for _, _, m in reader.iter_messages(topics=[KEY])]
        assert sequences == list(range(len(before)))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert metadata["run_info"]["controller"] == json.dumps({"run_id": "hil-test"})
    assert metadata["repair"]["dropped_tail_bytes"] == str(repaired.dropped_bytes)
    schemas = {s.name for s in summary.schemas.values()}
    # every telemetry schema, used or not, and foxglove.Log, registered with the first event
    assert schemas == {t.name for t in MESSAGE_TYPES.values()} | {"foxglove.Log"}
    assert repair_recording(path).complete  # a second repair changes nothing


def test_the_repair_command_in_place_to_a_file_complete_and_not_mcap(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    recorder = McapRecorder(full)
    _write_for(recorder, 0.3)
    recorder.finish({})
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[:-3000])
    runner = CliRunner()
    result = runner.invoke(cli, ["telemetry", "repair", str(full)])
    assert result.exit_code == 0 and "complete already" in result.output, result.output
    out = tmp_path / "out.mcap"
    result = runner.invoke(cli, ["telemetry", "repair", str(cut), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert " channels, last at " in result.output and "dropped the cut tail of" in result.output
    assert out.exists() and cut.read_bytes() == full.read_bytes()[:-3000]  # -o: cut untouched
    text = tmp_path / "notes.txt"
    text.write_text("not a recording\n")
    failed = subprocess.run(
        [*HIL, "telemetry", "repair", str(text)], capture_output=True, text=True, timeout=60
    )
    assert failed.returncode == 1 and "Traceback" not in failed.stderr, failed.stderr
    assert failed.stderr.strip().endswith("neither an MCAP recording nor a candump log")
    assert text.read_text() == "not a recording\n"


def test_the_can_log_is_on_disk_within_100_ms_and_repair_drops_a_cut_line(tmp_path: Path) -> None:
    path = tmp_path / "run.log"
    log = CanLog(path)
    frame = can.Message(arbitration_id=0x001, data=bytes(8), is_extended_id=False)
    start, tick = time.monotonic(), 0
    while time.monotonic() - start < 0.5:
        log.record("can0", frame, tick * TICK_S, received=False)
        tick += 1
        time.sleep(TICK_S)
    stopped = time.monotonic()
    on_disk = path.read_bytes()  # not closed, as if killed now
    assert on_disk.endswith(b" T\n"), "whole lines only"
    lines = on_disk.count(b"\n")
    # the frames written in the last FLUSH_S at most are missing (~1 ms apart here)
    missing_s = (tick - lines) * (stopped - start) / tick
    assert missing_s <= FLUSH_S + 0.02, f"{tick - lines} frames ({missing_s:.3f} s) not on disk"
    log.close()
    cut = tmp_path / "cut.log"
    data = path.read_bytes()
    last_line = len(data) - data.rfind(b"\n", 0, -1) - 1
    cut.write_bytes(data[:-7])
    result = CliRunner().invoke(cli, ["telemetry", "repair", str(cut)])
    assert result.exit_code == 0, result.output
    assert f"{tick - 1} frames" in result.output, result.output
    assert f"dropped the cut last line of {last_line - 7} bytes" in result.output
    assert len(list(can.LogReader(str(cut)))) == tick - 1
    result = CliRunner().invoke(cli, ["telemetry", "repair", str(cut)])
    assert "complete already" in result.output


# --- real runs, killed -------------------------------------------------------------------------


def _size(path: Path) -> int:
    return path.stat().st_size if path.exists() else 0


def _kill_mid_run(tmp_path: Path, whole_group: bool, seed: int) -> tuple[Path, Path, int]:
    """A 120 s udp_multicast run, recorded and logged, killed once both files grow and a random
    0-2 s more have passed: the launcher alone, or its whole group. (mcap, log, kill time ns)"""
    mcap, log = tmp_path / "run.mcap", tmp_path / "run.log"
    args = ["--bus", "udp_multicast", "--duration", "120", "--record", str(mcap)]
    output = (tmp_path / "run.out").open("w")  # a pipe nobody reads could fill and block it
    run = start(*HIL, "run", *args, "--can-log", str(log), output=output)
    try:
        wait_until(
            lambda: _size(mcap) > 100_000 and _size(log) > 100_000, 300, "both files to grow"
        )
        delay_s = random.Random(seed).uniform(0.0, 2.0)
        time.sleep(delay_s)
        members = live_members(run.pid)
        assert len(members) >= 4, members  # launcher, controller, rig, recorder
        killed_ns = time.time_ns()
        if whole_group:
            os.killpg(run.pid, signal.SIGKILL)  # every file cut mid-write
        else:
            os.kill(run.pid, signal.SIGKILL)  # the launcher only, as an OOM killer would
        run.wait(timeout=10)
        wait_until(
            lambda: not live_members(run.pid),
            30,
            lambda: (
                f"every process of the run to end; left: {live_members(run.pid)}; "
                f"its output: {tail(tmp_path / 'run.out')}"
            ),
        )
        print(
            f"killed {'the group' if whole_group else 'the launcher'} {delay_s:.2f} s after both "
            f"files grew: {_size(mcap)} bytes of MCAP, {_size(log)} of CAN log"
        )
    finally:
        if live_members(run.pid):
            os.killpg(run.pid, signal.SIGKILL)
        output.close()
    return mcap, log, killed_ns


def _repair(path: Path) -> str:
    result = subprocess.run(
        [*HIL, "telemetry", "repair", str(path)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    print(result.stdout.strip())
    return result.stdout


def _check_recording(path: Path) -> int:
    """Readable by mcap's seeking reader; every key's sequences 0..last, no gap. The last
    publish time (the publishers' wall clock, ns; log time is the run's clock)."""
    with path.open("rb") as file:
        reader = make_reader(file)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        per_key: dict[str, list[int]] = {}
        last_ns = 0
        for _, channel, message in reader.iter_messages():
            per_key.setdefault(channel.topic, []).append(message.sequence)
            last_ns = max(last_ns, message.publish_time)
    assert summary.statistics.message_count == sum(len(s) for s in per_key.values()) > 1000
    assert "hil/rabbit/joints/command" in per_key
    for key, sequences in per_key.items():
        assert sequences == list(range(len(sequences))), f"{key}: a gap before the cut"
    return last_ns


def _check_can_log(path: Path) -> None:
    times = np.array([m.timestamp for m in can.LogReader(str(path))])
    assert times.size > 1000
    steps = np.diff(times)
    assert steps.min() >= 0.0, "timestamps go back"
    assert steps.max() <= TICK_S + 1e-6, f"a gap of {steps.max():.4f} s: frames missing"


def test_a_launcher_killed_at_a_random_moment_leaves_finished_files(tmp_path: Path) -> None:
    mcap, log, _ = _kill_mid_run(tmp_path, whole_group=False, seed=SEED)
    # its nodes and recorder got SIGTERM and finished their files themselves
    assert "complete already" in _repair(mcap), tail(tmp_path / "run.out")
    assert "complete already" in _repair(log), tail(tmp_path / "run.out")
    _check_recording(mcap)
    _check_can_log(log)


def test_a_run_killed_whole_at_a_random_moment_repairs_to_every_message_before_the_cut(
    tmp_path: Path,
) -> None:
    mcap, log, killed_ns = _kill_mid_run(tmp_path, whole_group=True, seed=SEED + 1)
    with mcap.open("rb") as file, pytest.raises((McapError, struct.error)):
        list(make_reader(file).iter_messages())  # cut: no summary, no footer
    repaired = _repair(mcap)
    assert "dropped the cut tail of" in repaired or "the cut fell between records" in repaired
    last_ns = _check_recording(mcap)
    lost_s = (killed_ns - last_ns) / 1e9
    print(f"the repaired recording ends {lost_s:.3f} s before the kill")
    # 100 ms of chunk, plus what had arrived but was still queued in the recorder on a busy
    # 2-core machine
    assert lost_s <= CHUNK_S + 0.4
    _repair(log)  # whole lines are written: usually complete already
    _check_can_log(log)
