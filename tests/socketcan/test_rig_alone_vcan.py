"""`hil rig` alone on a real kernel's vcan: the external example controller (python-can only)
holds the walker against it over socketcan, and can-utils (cansend, candump) drive one of its
drivers by hand, the bytes checked against docs/protocols.md, before Ctrl-C ends it.

Python runs slowly under the VM's emulation: the experiment file gives lock-step a 60 s peer
timeout (as test_vcan.py does), startup waits are 600 s, and the example's reply timeout is
seconds rather than its default 0.1 s (an answer that is merely late is still no missing one)."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.socketcan

ROOT = Path(__file__).parents[2]
HIL = [sys.executable, "-c", "from hil.cli import main; main()"]
EXAMPLE = ROOT / "examples" / "mit_gantry_hold.py"
TIMEOUT_S = 900.0
POLL_S = 0.05
ON_VCAN = ["--bus", "socketcan", "--channel", "can0=vcan0", "--channel", "can1=vcan1"]
SLOW = ["--startup-timeout", "600"]
ENTER = "FFFFFFFFFFFFFFFC"
ZERO_TORQUE_COMMAND = "7FFF7FF000000800"
"""p = 0, v = 0, kp = kd = 0, t ≈ 0 at the walker's ranges: a command that drives nothing."""
PROBE = ("7FF", "CA11AB1E")
"""A frame cansend puts on vcan0 before the rig is up: once candump logs it, it is listening."""
PROBE_PERIOD_S = 1.0
CANDUMP_LINE = re.compile(r"\((?P<time>[0-9.]+)\) (?P<channel>\S+) (?P<id>[0-9A-F]+)#(?P<data>\S*)")


def _experiment(tmp_path: Path) -> Path:
    path = tmp_path / "experiment.yaml"
    path.write_text("peer_timeout_s: 60\ntelemetry: {enabled: false}\n")
    return path


def _start(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )


def _finish(process: subprocess.Popen[str]) -> tuple[str, str]:
    try:
        out, err = process.communicate(timeout=TIMEOUT_S)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    return out, err


def _interrupt(process: subprocess.Popen[Any]) -> None:
    """Ctrl-C: SIGINT to the process group, as a terminal sends it."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)


def test_the_external_example_holds_the_walker_against_hil_rig_on_vcan(tmp_path: Path) -> None:
    ready, summary = tmp_path / "rig.json", tmp_path / "summary.json"
    rig = _start(
        *HIL, "rig", str(_experiment(tmp_path)), *ON_VCAN, *SLOW, "--duration", "30",
        "--hold-s", "30", "--ready-file", str(ready), "--json", str(summary),
    )  # fmt: skip
    example: subprocess.Popen[str] | None = None
    try:
        example = _start(
            sys.executable, str(EXAMPLE), "--ready-file", str(ready), "--kp", "400",
            "--hold-s", "1", "--wait-s", "600", "--reply-timeout-s", "5",
            "--mode-timeout-s", "60",
        )  # fmt: skip
        out, err = _finish(example)
    finally:
        if example is None or example.returncode != 0:
            _interrupt(rig)  # no controller: do not wait out the rig's startup timeout
        rig_out, rig_err = _finish(rig)
    assert example is not None
    assert example.returncode == 0, (out, err, rig_out, rig_err)
    held = json.loads(out.strip().splitlines()[-1])
    assert held["cycles"] == 1000
    for name, motor in held["motors"].items():
        assert motor["missing_replies"] == 0 and motor["exit_answered"], name
        assert motor["max_error_rad"] < 0.04, name  # the legs carry part of the weight
    # the controller left motor mode and went quiet: the rig's normal end
    assert rig.returncode == 0, (rig_out, rig_err)
    assert not ready.exists()  # removed when the rig ends
    truth = json.loads(summary.read_text())
    assert truth["ended"]["reason"] == "controller_done", truth["ended"]
    assert not truth["fell"]
    assert set(truth["drivers"]) == set(held["motors"])
    for name, driver in truth["drivers"].items():
        assert not driver["in_motor_mode"], name
        assert driver["counters"]["commands"] == held["cycles"], name
        assert driver["counters"]["malformed"] == 0, name
    ports = truth["frames"]["ports"]
    assert ports["can0"]["undecodable"] == ports["can1"]["undecodable"] == 0, ports


def _frames(dump: Path) -> list[tuple[str, str, bytes]]:
    """(channel, id as candump writes it, data) of each complete line of a `candump -L` log."""
    lines = dump.read_text().split("\n")[:-1]  # the last one may be half written
    matches = [CANDUMP_LINE.fullmatch(line) for line in lines]
    return [(m["channel"], m["id"], bytes.fromhex(m["data"])) for m in matches if m]


def _poll(done: Callable[[], bool], alive: subprocess.Popen[Any], timeout_s: float) -> bool:
    """Poll until `done()` (True) or `timeout_s` (False); fail at once if `alive` has ended."""
    deadline = time.monotonic() + timeout_s
    while not done():
        if alive.poll() is not None:
            out, err = alive.communicate()
            pytest.fail(f"the process ended first ({alive.returncode}): {out} {err}")
        if time.monotonic() > deadline:
            return False
        time.sleep(POLL_S)
    return True


def _wait_for(what: str, done: Callable[[], bool], alive: subprocess.Popen[Any]) -> None:
    if not _poll(done, alive, TIMEOUT_S):
        pytest.fail(f"{what}: not within {TIMEOUT_S:g} s")


def _cansend(frame: str) -> None:
    subprocess.run(["cansend", "vcan0", frame], check=True, timeout=60)


def _until_candump_listens(dump: Path, candump: subprocess.Popen[Any]) -> None:
    """cansend the probe until candump has logged it: a frame sent before candump's socket is
    bound reaches no one, and under emulation candump takes a while to start."""
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        _cansend("#".join(PROBE))
        if _poll(lambda: len(_frames(dump)) > 0, candump, PROBE_PERIOD_S):
            return
        if time.monotonic() > deadline:
            pytest.fail(f"candump logged no probe within {TIMEOUT_S:g} s: {dump.read_text()!r}")


def _uint_to_float(u: int, x_max: float, bits: int) -> float:
    """docs/protocols.md: u over [-x_max, x_max] in `bits` bits."""
    return u * 2 * x_max / ((1 << bits) - 1) - x_max


def test_can_utils_drive_a_driver_of_hil_rig_on_vcan_and_ctrl_c_ends_it(tmp_path: Path) -> None:
    """Lock-step answers a tick's frames once every gating driver has its frame, so the rig
    gates on left_hip alone (--lockstep-motors): then each cansend is answered on its own."""
    ready, dump = tmp_path / "rig.json", tmp_path / "candump.log"
    with dump.open("w") as sink:
        candump = subprocess.Popen(
            ["candump", "-L", "vcan0"], stdout=sink, stderr=subprocess.PIPE,
            start_new_session=True,
        )  # fmt: skip
    rig: subprocess.Popen[str] | None = None
    try:
        _until_candump_listens(dump, candump)
        rig = _start(
            *HIL, "rig", str(_experiment(tmp_path)), *ON_VCAN, *SLOW,
            "--lockstep-motors", "left_hip", "--ready-file", str(ready),
        )  # fmt: skip
        _wait_for("the rig's ready file", ready.exists, rig)
        description = json.loads(ready.read_text())
        assert description["buses"]["can0"]["interface"] == "socketcan"
        assert description["buses"]["can0"]["channel"] == "vcan0"
        hip = description["motors"]["left_hip"]
        assert (hip["bus"], hip["can_id"], hip["reply_id"]) == ("can0", 1, 0), hip
        assert hip["motor"] == "RABBIT-HD50" and hip["protocol"] == "mit", hip

        def replies() -> list[bytes]:
            return [data for _, can_id, data in _frames(dump) if can_id == "000"]

        _cansend(f"001#{ENTER}")
        _wait_for("the answer to enter motor mode", lambda: len(replies()) >= 1, rig)
        _cansend(f"001#{ZERO_TORQUE_COMMAND}")
        _wait_for("the answer to the command", lambda: len(replies()) >= 2, rig)
        _interrupt(rig)
        out, err = _finish(rig)
    finally:
        if rig is not None and rig.poll() is None:
            _interrupt(rig)
            _finish(rig)
        _interrupt(candump)
        try:
            candump.wait(60)
        finally:
            if candump.poll() is None:
                os.killpg(candump.pid, signal.SIGKILL)
                candump.wait()
    frames = _frames(dump)
    probe = ("vcan0", PROBE[0], bytes.fromhex(PROBE[1]))
    assert frames[0] == probe and all(f == probe for f in frames if f[1] == PROBE[0]), frames
    sent = [(can_id, data.hex().upper()) for _, can_id, data in frames if can_id == "001"]
    assert sent == [("001", ENTER), ("001", ZERO_TORQUE_COMMAND)], sent
    answers = replies()
    assert len(answers) == 2, frames  # one per frame, nothing unasked for
    ranges = hip["ranges"]
    for data in answers:
        # CubeMars (RABBIT-HD50): 8 bytes; B0 id, B1-B2 p, B3-B5 v and t, B6 °C, B7 error
        assert len(data) == 8 and data[0] == 0x01, data.hex()
        position = _uint_to_float(data[1] << 8 | data[2], ranges["position_max_rad"], 16)
        velocity = _uint_to_float(data[3] << 4 | data[4] >> 4, ranges["velocity_max_rad_s"], 12)
        torque = _uint_to_float((data[4] & 0xF) << 8 | data[5], ranges["torque_max_nm"], 12)
        assert abs(position) < 1.5, (position, data.hex())  # near the hip's standing angle
        assert abs(velocity) < 0.5 and abs(torque) < 1.0, (velocity, torque, data.hex())
        assert 20 <= data[6] <= 30 and data[7] == 0, data.hex()
    # Ctrl-C: its exit code, the summary table, the ready file gone
    assert rig.returncode == 130, (out, err)
    assert re.search(r"^ended\s+Ctrl-C$", out, re.MULTILINE), out
    assert re.search(r"^drivers\s+commands 1,", out, re.MULTILINE), out
    assert "Traceback" not in err, err
    assert not ready.exists()
