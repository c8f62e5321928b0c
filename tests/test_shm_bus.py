"""The shared-memory bus (`can.Bus(interface="shm")`): frames between processes, every field,
a node hears neither itself nor the past, a lapped receiver is told what it lost, and the
channel's file goes with its last node, or with a launcher's cleanup after a kill."""

import multiprocessing as mp
import os
import signal
import uuid
from collections.abc import Iterator
from typing import Any

import can
import pytest

from controller.walk_run import WalkConfig
from hil.bus.shm import (
    RING_FRAMES,
    SLOTS,
    SharedMemoryBus,
    remove_abandoned,
    remove_if_unused,
    segment_path,
)
from hil.config.experiment import Experiment
from hil.runtime.launch import HilSession

SPAWN = mp.get_context("spawn")


@pytest.fixture
def channel() -> Iterator[str]:
    name = f"test-{uuid.uuid4().hex[:8]}"
    yield name
    segment_path(name).unlink(missing_ok=True)


def _echo(channel: str, ready: Any, count: int) -> None:
    """Another process: answer each frame with its id + 1, `count` times."""
    bus = can.Bus(interface="shm", channel=channel)
    ready.set()
    try:
        for _ in range(count):
            message = bus.recv(10.0)
            assert message is not None
            bus.send(
                can.Message(
                    arbitration_id=message.arbitration_id + 1,
                    data=message.data,
                    is_extended_id=message.is_extended_id,
                )
            )
    finally:
        bus.shutdown()


def _hold(channel: str, ready: Any) -> None:
    """Another process: open the channel and wait to be killed."""
    bus = can.Bus(interface="shm", channel=channel)
    ready.set()
    signal.pause()
    bus.shutdown()


def test_frames_cross_between_processes_in_order(channel: str) -> None:
    bus = SharedMemoryBus(channel=channel)
    ready = SPAWN.Event()
    peer = SPAWN.Process(target=_echo, args=(channel, ready, 200))
    peer.start()
    try:
        assert ready.wait(30.0)
        for i in range(200):
            bus.send(can.Message(arbitration_id=2 * i, data=i.to_bytes(2, "little")))
            answer = bus.recv(10.0)
            assert answer is not None and answer.is_rx
            assert answer.arbitration_id == 2 * i + 1 and bytes(answer.data) == i.to_bytes(
                2, "little"
            )
        peer.join(10.0)
        assert peer.exitcode == 0
    finally:
        if peer.is_alive():
            peer.kill()
        bus.shutdown()
    assert not segment_path(channel).exists()  # the last node removed it


@pytest.mark.parametrize(
    "message",
    [
        can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False),
        can.Message(arbitration_id=0x1FFFFFFF, data=bytes(range(8)), is_extended_id=True),
        can.Message(arbitration_id=0x12, is_remote_frame=True, dlc=6, is_extended_id=False),
        can.Message(arbitration_id=0x0, is_error_frame=True, data=bytes(8)),
        can.Message(
            arbitration_id=0x155,
            data=bytes(range(64)),
            is_fd=True,
            bitrate_switch=True,
            error_state_indicator=True,
            is_extended_id=False,
        ),
        can.Message(arbitration_id=0x10, data=bytes(12), is_fd=True, is_extended_id=False),
    ],
    ids=["empty", "extended", "remote", "error", "fd-brs-esi-64", "fd-12"],
)
def test_every_field_survives(channel: str, message: can.Message) -> None:
    sender, receiver = SharedMemoryBus(channel=channel), SharedMemoryBus(channel=channel)
    try:
        sender.send(message)
        got = receiver.recv(1.0)
        assert got is not None
        assert got.equals(message, timestamp_delta=None, check_channel=False)
        assert got.channel == channel and got.is_rx
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_a_node_hears_neither_itself_nor_frames_sent_before_it_opened(channel: str) -> None:
    first = SharedMemoryBus(channel=channel)
    first.send(can.Message(arbitration_id=1, is_extended_id=False))
    late = SharedMemoryBus(channel=channel)
    try:
        assert late.recv(0.0) is None and first.recv(0.0) is None
        first.send(can.Message(arbitration_id=2, is_extended_id=False))
        got = late.recv(0.0)
        assert got is not None and got.arbitration_id == 2
        assert first.recv(0.01) is None  # a timed wait waits, and finds nothing
    finally:
        first.shutdown()
        late.shutdown()


def test_a_lapped_receiver_is_told_how_many_frames_it_lost(channel: str) -> None:
    sender, receiver = SharedMemoryBus(channel=channel), SharedMemoryBus(channel=channel)
    try:
        for i in range(RING_FRAMES + 5):
            sender.send(can.Message(arbitration_id=i % 0x800, is_extended_id=False))
        with pytest.raises(can.CanOperationError, match="5 frames lost"):
            receiver.recv(0.0)
        sender.send(can.Message(arbitration_id=0x42, is_extended_id=False))
        got = receiver.recv(0.0)  # it goes on with what comes next
        assert got is not None and got.arbitration_id == 0x42
    finally:
        sender.shutdown()
        receiver.shutdown()


def test_bad_channels_full_channels_and_closed_buses_are_refused(channel: str) -> None:
    with pytest.raises(ValueError, match="names a file in /dev/shm"):
        SharedMemoryBus(channel="../etc/passwd")
    with pytest.raises(can.CanInterfaceNotImplementedError, match="receive_own_messages"):
        SharedMemoryBus(channel=channel, receive_own_messages=True)
    buses = [SharedMemoryBus(channel=channel) for _ in range(SLOTS)]
    try:
        with pytest.raises(can.CanInitializationError, match=f"all {SLOTS} slots"):
            SharedMemoryBus(channel=channel)
    finally:
        for bus in buses:
            bus.shutdown()
    closed = SharedMemoryBus(channel=channel)
    closed.shutdown()
    with pytest.raises(can.CanOperationError, match="shut down"):
        closed.send(can.Message(arbitration_id=1))


def _killed_holder(channel: str) -> None:
    """A process that opened the channel, then died by SIGKILL (no shutdown)."""
    ready = SPAWN.Event()
    holder = SPAWN.Process(target=_hold, args=(channel, ready))
    holder.start()
    try:
        assert ready.wait(30.0)
        assert not remove_if_unused(channel)  # a live holder: kept
    finally:
        os.kill(holder.pid or 0, signal.SIGKILL)
        holder.join(10.0)
    assert segment_path(channel).exists()


def test_a_killed_nodes_slot_is_reused_and_its_file_removed_by_the_last_node(channel: str) -> None:
    _killed_holder(channel)
    buses = [SharedMemoryBus(channel=channel) for _ in range(SLOTS)]  # the dead slot included
    for bus in buses:
        bus.shutdown()
    assert not segment_path(channel).exists()


def test_a_launcher_removes_the_file_a_killed_node_left(channel: str) -> None:
    _killed_holder(channel)
    assert remove_if_unused(channel)
    assert not segment_path(channel).exists()
    assert not remove_if_unused(channel)  # nothing left to remove


def test_files_of_runs_killed_with_their_launcher_are_removed_by_the_next(channel: str) -> None:
    held = SharedMemoryBus(channel=f"{channel}-held")
    try:
        _killed_holder(channel)
        removed = remove_abandoned()
        assert channel in removed and f"{channel}-held" not in removed
        assert not segment_path(channel).exists() and segment_path(f"{channel}-held").exists()
    finally:
        held.shutdown()


def test_open_channels_are_detected(channel: str) -> None:
    bus = SharedMemoryBus(channel=channel)
    try:
        found = can.detect_available_configs(interfaces=["shm"])
        assert {"interface": "shm", "channel": channel} in found
    finally:
        bus.shutdown()


def test_a_run_over_shm_removes_abandoned_files_and_leaves_none(channel: str) -> None:
    """`hil run --bus shm` after a run killed with its launcher: the old run's file goes, and
    the new run's own files go with it."""
    _killed_holder(channel)
    experiment = Experiment(bus={"kind": "shm"}, walk=WalkConfig(duration_s=0.5))
    session = HilSession(experiment)
    result = session.run()
    assert result.ok, result.errors
    assert not segment_path(channel).exists()
    assert not [c for c in session.bus.channels.values() if segment_path(c).exists()]
