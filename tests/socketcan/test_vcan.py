"""The HIL path on a real kernel's vcan: rig and controller as two processes over socketcan in
lock-step for a 5 s walk, candump recording the same buses and agreeing frame for frame with
the project's own CAN log, and ENOBUFS counted, named and recovered from."""

import signal
import subprocess
import time
from pathlib import Path

import can
import pytest

from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig, open_ports
from hil.config.experiment import Experiment
from hil.errors import BusError
from hil.runtime.launch import HilSession
from hil.runtime.result import HilResult
from motor_models.frames import CanFrame
from motor_models.protocols.mit import MitSpecial

pytestmark = pytest.mark.socketcan
CHANNELS = {"can0": "vcan0", "can1": "vcan1"}


@pytest.fixture(scope="module")
def walk(tmp_path_factory: pytest.TempPathFactory) -> tuple[HilResult, Path, Path]:
    out = tmp_path_factory.mktemp("vcan")
    dump = out / "candump.log"
    with dump.open("w") as sink:
        candump = subprocess.Popen(["candump", "-L", "vcan0", "vcan1"], stdout=sink)
        time.sleep(1.0)
        experiment = Experiment(
            bus={"kind": "socketcan", "channels": CHANNELS},
            walk=WalkConfig(duration_s=5.0),
            telemetry={"enabled": False},
            startup_timeout_s=600.0,
            peer_timeout_s=60.0,
        )
        result = HilSession(experiment, can_log=str(out / "hil.log")).run()
        time.sleep(1.0)
        candump.send_signal(signal.SIGINT)
        candump.wait(30)
    return result, out / "hil.log", dump


def test_walks_5_s_over_socketcan_in_lockstep(walk: tuple[HilResult, Path, Path]) -> None:
    result, _, _ = walk
    assert result.ok, (result.errors, result.rig and result.rig.fall_reason)
    assert result.bus.kind == "socketcan" and result.bus.channels == CHANNELS
    assert result.rig is not None and result.rig.ticks == 5000
    assert result.controller is not None
    assert result.controller.counters["malformed"] == 0
    assert result.controller.counters["unknown"] == 0


Frame = tuple[int, bytes]


def _frames(path: Path, rename: dict[str, str]) -> dict[str, list[tuple[bool | None, Frame]]]:
    """Per bus, in file order: (received by the controller, if the log says; (id, data))."""
    frames: dict[str, list[tuple[bool | None, Frame]]] = {}
    for message in can.LogReader(str(path)):
        bus = rename.get(message.channel, message.channel)
        frames.setdefault(bus, []).append(
            (message.is_rx, (message.arbitration_id, bytes(message.data)))
        )
    return frames


def _by_sender(
    frames: list[tuple[bool | None, Frame]], controller_ids: set[int]
) -> tuple[list[Frame], list[Frame]]:
    """(the controller's frames, the rig's frames), each in the order seen."""
    sent = [f for _, f in frames if f[0] in controller_ids]
    return sent, [f for _, f in frames if f[0] not in controller_ids]


def test_candump_agrees_with_the_hil_log_frame_for_frame(
    walk: tuple[HilResult, Path, Path],
) -> None:
    """Each sender's frames match one for one and in order. Across senders the kernel promises
    no single order: a vcan frame is handed to each listening socket in turn (the latest opened
    first), so with two CPUs the rig can read a command, answer it, and have candump see the
    answer before candump's own copy of the command (seen at one frame of ~50 000, in 2 of ~8
    runs)."""
    _, hil_log, dump = walk
    ours = _frames(hil_log, {})
    theirs = _frames(dump, {v: k for k, v in CHANNELS.items()})
    assert set(ours) == set(theirs) == {"can0", "can1"}
    exit_motor_mode = MitSpecial.EXIT_MOTOR_MODE.frame_data
    for bus in ours:
        assert len(ours[bus]) > 20_000
        controller_ids = {f[0] for rx, f in ours[bus] if rx is False}
        assert controller_ids.isdisjoint(f[0] for rx, f in ours[bus] if rx), bus
        our_commands, our_answers = _by_sender(ours[bus], controller_ids)
        their_commands, their_answers = _by_sender(theirs[bus], controller_ids)
        stops = sum(1 for _, data in our_commands if data == exit_motor_mode)
        assert stops == 2 and all(d == exit_motor_mode for _, d in our_commands[-stops:]), bus
        assert their_commands == our_commands, bus
        # the controller no longer reads the answers to its last command and to its stop
        # frames: candump has them after everything the controller logged
        assert their_answers[: len(our_answers)] == our_answers, bus
        late = their_answers[len(our_answers) :]
        assert len(late) <= 2 * stops and all(f[0] == 0 for f in late), (bus, late)


def test_enobufs_is_counted_named_and_recovered() -> None:
    """vcan never stops its queue, so a tiny txqueuelen alone cannot overflow it; a token-bucket
    qdisc (about 500 frames/s, a 4-frame queue) makes it behave as a slow bus does: a sender
    faster than that (Python sends ~2000 frames/s even under emulation) is refused with ENOBUFS,
    and the port retries until the queue drains. Emulation makes the qdisc's timing slow and
    uneven, so the test gives the retry a second (the default is 5 ms)."""
    shape = ["tc", "qdisc", "replace", "dev", "vcan2", "root", "tbf"]
    subprocess.run([*shape, "rate", "64kbit", "burst", "64", "limit", "64"], check=True)
    try:
        config = BusConfig(kind="socketcan", channels={"burst": "vcan2"}).resolved(("burst",), "b")
        sender = open_ports(config, "sender")["burst"]
        sender.enobufs_retry_s = 1.0
        try:
            for i in range(1_000):
                sender.send(CanFrame(0x100 + i % 16, i.to_bytes(4, "little")))
        finally:
            sender.close()
        assert sender.counters.sent == 1_000
        assert sender.counters.enobufs > 0, "the queue never overflowed: nothing was tested"
        shape[2] = "del"
        subprocess.run(shape[:6], check=True)
        blocked = ["tc", "qdisc", "replace", "dev", "vcan2", "root", "tbf"]
        subprocess.run([*blocked, "rate", "8bit", "burst", "16", "limit", "16"], check=True)
        stuck = open_ports(config, "stuck")["burst"]
        try:
            with pytest.raises(BusError, match=r"ENOBUFS .* raise its txqueuelen"):
                for _ in range(100):
                    stuck.send(CanFrame(0x200, bytes(8)))
        finally:
            stuck.close()
    finally:
        subprocess.run(["tc", "qdisc", "del", "dev", "vcan2", "root"], check=False)
