"""The emulated robot and the controller node each run alone: `hil rig` + `hil controller` in
two processes walk as `hil run` does (the same candump log, byte for byte); the external
example controller (python-can only) holds the walker against `hil rig`; the rig counts what
others put on its bus (datagrams that are no CAN frame, frames for no driver) and goes on; a
controller of one leg gates lock-step with --lockstep-motors."""

import json
import socket
import subprocess
import sys
from pathlib import Path

import can
import pytest
from processes import HIL, TIMEOUT_S, finish, start

from hil.testing import serve_rig

ROOT = Path(__file__).parents[1]
EXAMPLE = ROOT / "examples" / "mit_gantry_hold.py"
ENTER = bytes.fromhex("FFFFFFFFFFFFFFFC")
ZERO_TORQUE_COMMAND = bytes.fromhex("7FFF7FF000000800")
"""p = 0, v = 0, kp = kd = 0, t ≈ 0 at the walker's ranges: a command that drives nothing."""


def test_rig_and_controller_alone_give_hil_runs_can_log_byte_for_byte(tmp_path: Path) -> None:
    together, alone, ready = tmp_path / "run.log", tmp_path / "alone.log", tmp_path / "rig.json"
    run = start(*HIL, "run", "--bus", "udp_multicast", "--can-log", str(together))
    out, err = finish(run)
    assert run.returncode == 0, (out, err)
    rig = start(*HIL, "rig", "--bus", "udp_multicast", "--ready-file", str(ready))
    try:
        controller = start(*HIL, "controller", "--rig-file", str(ready), "--can-log", str(alone))
        out, err = finish(controller)
        assert controller.returncode == 0, (out, err)
        assert "walked" in out
    finally:
        rig_out, rig_err = finish(rig)
    assert rig.returncode == 0, (rig_out, rig_err)
    assert "ended            10 s simulated" in rig_out, rig_out
    assert not ready.exists()  # removed when the rig ends
    assert together.read_bytes() == alone.read_bytes()
    assert len(together.read_bytes().splitlines()) > 100_000


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_the_external_example_holds_the_walker_against_hil_rig(mode: str, tmp_path: Path) -> None:
    """Lock-step: the rig steps once per set of commands (3000 cycles); real time: at 1 kHz on
    its own clock while the example paces itself (1 s), and the rig ends once every driver
    has left motor mode."""
    ready, summary = tmp_path / "rig.json", tmp_path / "summary.json"
    rig = start(
        *HIL, "rig", "--bus", "udp_multicast", "--mode", mode, "--duration", "30",
        "--hold-s", "30", "--ready-file", str(ready), "--json", str(summary),
    )  # fmt: skip
    hold_s = "3" if mode == "lockstep" else "1"
    try:
        # a reply later than the example's 0.1 s default is no loss on a busy host (seen: 8 of
        # 12 000 in lock-step beside another suite): the example waits up to 5 s for each
        example = start(
            sys.executable, str(EXAMPLE), "--ready-file", str(ready), "--kp", "400",
            "--hold-s", hold_s, "--reply-timeout-s", "5",
        )  # fmt: skip
        out, err = finish(example)
    finally:
        rig_out, rig_err = finish(rig)
    assert example.returncode == 0, (out, err)
    held = json.loads(out.strip().splitlines()[-1])
    cycles = round(float(hold_s) * 1000)
    assert held["cycles"] == cycles
    for name, motor in held["motors"].items():
        assert motor["missing_replies"] == 0 and motor["exit_answered"], name
        assert motor["max_error_rad"] < 0.04, name  # the legs carry part of the weight
    # the controller left motor mode (and, in lock-step, went quiet): the rig's normal end
    assert rig.returncode == 0, (rig_out, rig_err)
    truth = json.loads(summary.read_text())
    assert truth["ended"]["reason"] == "controller_done", truth["ended"]
    assert not truth["fell"]
    for name, driver in truth["drivers"].items():
        assert not driver["in_motor_mode"], name
        assert driver["counters"]["commands"] == cycles, name
        assert driver["counters"]["malformed"] == 0, name


def _exchange(buses: dict[str, can.BusABC], motors: dict, data: bytes, only: list[str]) -> None:
    """One frame to each motor of `only`, then every one of their replies."""
    for name in only:
        m = motors[name]
        buses[m["bus"]].send(
            can.Message(arbitration_id=m["can_id"], data=data, is_extended_id=False)
        )
    for name in only:
        m = motors[name]
        while True:
            try:
                reply = buses[m["bus"]].recv(timeout=10.0)
            except can.CanOperationError:  # this side's python-can meets the datagram too
                continue
            assert reply is not None, name
            if reply.arbitration_id == m["reply_id"] and reply.data[0] == m["can_id"]:
                break


def test_a_datagram_that_is_no_can_frame_and_frames_for_no_driver_are_counted() -> None:
    """Another program on the udp group sends 23 bytes that are no python-can packet, and a
    frame for an id no driver has: the rig counts both, and the run goes on."""
    with serve_rig(bus="udp_multicast", duration_s=5.0, hold_s=5.0) as rig:
        motors = rig.description["motors"]
        buses = {name: rig.open_bus(name) for name in rig.buses}
        everyone = list(motors)
        _exchange(buses, motors, ENTER, everyone)
        _exchange(buses, motors, ZERO_TORQUE_COMMAND, everyone)
        can0 = rig.buses["can0"]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            sender.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
            sender.sendto(b"not a python-can packet", (can0["channel"], can0["port"]))
        buses["can0"].send(can.Message(arbitration_id=0x55, data=bytes(8), is_extended_id=False))
        for _ in range(50):
            _exchange(buses, motors, ZERO_TORQUE_COMMAND, everyone)
        assert rig.truth().time_s == pytest.approx(0.051, abs=0.0015)
        rig.stop()
    ports = rig.summary["frames"]["ports"]
    assert ports["can0"]["undecodable"] == 1 and ports["can1"]["undecodable"] == 0
    assert rig.summary["frames"]["unaddressed"] == {"can0:0x055": 1}
    assert rig.summary["error"] is None
    assert all(d["counters"]["commands"] == 51 for d in rig.summary["drivers"].values())


def test_a_controller_of_one_leg_steps_the_plant_with_lockstep_motors() -> None:
    with serve_rig(lockstep_motors=["left_hip", "left_knee"], duration_s=5.0) as rig:
        motors = rig.description["motors"]
        assert rig.description["gating_motors"] == ["left_hip", "left_knee"]
        buses = {name: rig.open_bus(name) for name in rig.buses}
        left = ["left_hip", "left_knee"]
        _exchange(buses, motors, ENTER, left)
        for _ in range(100):
            _exchange(buses, motors, ZERO_TORQUE_COMMAND, left)
        assert rig.truth().time_s == pytest.approx(0.101, abs=0.0015)
        rig.stop()
    drivers = rig.summary["drivers"]
    assert drivers["left_hip"]["counters"]["commands"] == 100
    assert drivers["right_hip"]["counters"]["commands"] == 0
    assert not drivers["right_hip"]["in_motor_mode"]


def test_the_controller_alone_loads_no_simulator() -> None:
    """It fails (no robot answers within 1 s), having imported neither MuJoCo nor the rig."""
    script = (
        "import sys\n"
        "from hil.cli import main\n"
        "try:\n"
        "    main(['controller', '--bus', 'udp_multicast', '--udp-port', '47000',"
        " '--startup-timeout', '1', '--duration', '0.1'])\n"
        "finally:\n"
        "    print([m for m in ('mujoco', 'hil.rig') if m in sys.modules])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=TIMEOUT_S
    )
    assert done.returncode == 1, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout
    assert "at tick 0 within 1 s: the rig is gone" in done.stderr, done.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["rig"], "the virtual bus exists inside one process"),
        (["rig", "--bus", "udp_multicast", "--lockstep-motors", "left_hip,nope"],
         "rig.lockstep_motors: nope not a joint"),
        (["controller", "--rig-file", "missing.json", "--startup-timeout", "0.2"],
         "no rig ready file missing.json within 0.2 s"),
        (["controller", "--bus", "udp_multicast"], "needs the rig's port"),
        (["controller", "--bus", "shm", "--channel", "can0=x"], "(can1 not given)"),
    ],
)  # fmt: skip
def test_bad_options_of_the_nodes_alone_are_one_line_errors(
    args: list[str], message: str, tmp_path: Path
) -> None:
    done = subprocess.run(
        [*HIL, *args], capture_output=True, text=True, timeout=TIMEOUT_S, cwd=tmp_path
    )
    assert done.returncode == 1, done
    assert message in done.stderr and "Traceback" not in done.stderr, done.stderr
