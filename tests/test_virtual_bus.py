"""The lean virtual bus: python-can's virtual bus semantics with a field-by-field copy."""

import uuid

import can
import pytest

from hil.bus.virtual import LeanVirtualBus


@pytest.fixture
def channel() -> str:
    return f"lean-{uuid.uuid4().hex[:8]}"


def test_frames_cross_to_and_from_python_cans_own_virtual_bus(channel: str) -> None:
    lean = LeanVirtualBus(channel=channel)
    plain = can.Bus(interface="virtual", channel=channel)
    try:
        sent = can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False)
        lean.send(sent)
        got = plain.recv(1.0)
        assert got is not None and got.equals(sent, timestamp_delta=None, check_channel=False)
        assert got.channel == channel and got.is_rx
        assert lean.recv(0.0) is None  # no own frames unless asked for
        plain.send(can.Message(arbitration_id=0x7FF, is_remote_frame=True, dlc=4))
        back = lean.recv(1.0)
        assert back is not None and back.is_remote_frame and back.dlc == 4
    finally:
        lean.shutdown()
        plain.shutdown()


def test_each_receiver_gets_its_own_copy(channel: str) -> None:
    """A receiver that writes to its frame changes neither the sender's nor another's."""
    sender = LeanVirtualBus(channel=channel, receive_own_messages=True)
    first, second = (can.Bus(interface="virtual", channel=channel) for _ in range(2))
    try:
        message = can.Message(arbitration_id=1, data=bytes(8), is_extended_id=False)
        sender.send(message)
        a, b, own = first.recv(1.0), second.recv(1.0), sender.recv(1.0)
        assert a is not None and b is not None and own is not None
        a.data[0], a.channel = 0xFF, "mine"
        assert b.data[0] == 0 and message.data[0] == 0 and b.channel == channel
        assert not own.is_rx and b.is_rx
    finally:
        for bus in (sender, first, second):
            bus.shutdown()


def test_polling_an_empty_bus_returns_none_and_a_closed_one_refuses(channel: str) -> None:
    bus = LeanVirtualBus(channel=channel)
    peer = can.Bus(interface="virtual", channel=channel)
    try:
        assert bus.recv(0) is None
        peer.send(can.Message(arbitration_id=5, is_extended_id=False))
        polled = bus.recv(0)
        assert polled is not None and polled.arbitration_id == 5
        assert bus.recv(0.01) is None  # a timed wait still waits, and finds nothing
    finally:
        bus.shutdown()
        peer.shutdown()
    with pytest.raises(can.CanOperationError, match="closed bus"):
        bus.recv(0)
