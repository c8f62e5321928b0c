"""The timed bus model: exact frame lengths, arbitration, queueing and load, faults, and the
python-can interface plugin. (The lengths are checked against can-utils' canbusload in the
SocketCAN suite, tests/socketcan/test_frame_lengths.py.)"""

import itertools
import pickle
import subprocess
import sys
import time

import can
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.bus.timing.clock import SimClock
from hil.bus.timing.frame_bits import frame_bits, stuff_count
from hil.bus.timing.load import WINDOW_S
from hil.bus.timing.timed_bus import TimedBus
from hil.ports import free_udp_port


def _msg(can_id: int, data: bytes, **flags: bool) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, **flags)


def _unstuffed(message: can.Message) -> int:
    bits = frame_bits(message)
    return bits.total_bits - bits.stuff_bits


def test_unstuffed_lengths_match_the_kernel_table() -> None:
    """linux/can/length.h: classical SFF 111, EFF 131; CAN FD (64 bytes) SFF 579, EFF 598."""
    assert _unstuffed(_msg(0x555, bytes([0x55] * 8))) == 111
    assert _unstuffed(can.Message(arbitration_id=0x1555555, data=bytes(8))) == 131
    assert _unstuffed(_msg(0x555, bytes(64), is_fd=True)) == 579
    assert _unstuffed(can.Message(arbitration_id=0x1555555, data=bytes(64), is_fd=True)) == 598


def test_a_remote_frame_sends_no_data_field_whatever_its_dlc() -> None:
    """SOF..DLC (19 bits), CRC (15), closing (13) = 47 unstuffed bits, for DLC 0 or 8."""
    for dlc in (0, 8):
        assert _unstuffed(_msg(0x555, b"", is_remote_frame=True, dlc=dlc)) == 47
    extended = can.Message(arbitration_id=0x1555555, is_remote_frame=True, dlc=8)
    assert _unstuffed(extended) == 67


@given(
    st.integers(0, 0x7FF),
    st.binary(min_size=0, max_size=8),
    st.booleans(),
)
def test_stuffed_lengths_stay_within_the_kernel_worst_case(
    can_id: int, data: bytes, extended: bool
) -> None:
    """Worst case with stuffing (length.h): classical SFF 135, EFF 160 bits for 8 bytes; per
    frame: the unstuffed length plus at most one stuff bit per four bits after the first."""
    message = can.Message(arbitration_id=can_id, data=data, is_extended_id=extended)
    bits = frame_bits(message)
    stuffed_region = bits.total_bits - bits.stuff_bits - 13
    assert 0 <= bits.stuff_bits <= (stuffed_region - 1) // 4
    assert bits.total_bits <= (160 if extended else 135)


def test_worst_case_stuffing_pattern_reaches_one_stuff_bit_per_four() -> None:
    assert stuff_count([1] * 5 + [0, 0, 0, 0, 1, 1, 1, 1] * 4) == 9
    assert stuff_count([0] * 4 + [1] * 4) == 0
    assert stuff_count([0] * 10) == 2  # 00000s 0000 0 → a second run of five after the stuff


def test_fd_data_phase_goes_at_the_data_bitrate() -> None:
    slow = frame_bits(_msg(0x123, bytes(64), is_fd=True))
    fast = frame_bits(_msg(0x123, bytes(64), is_fd=True, bitrate_switch=True))
    assert fast.total_bits == slow.total_bits and slow.data_bits == 0
    assert fast.nominal_bits == 30 and fast.data_bits == slow.total_bits - 30
    assert fast.duration_s(1_000_000, 5_000_000) == pytest.approx(30e-6 + fast.data_bits / 5e6)


def _pair(channel: str, clock: SimClock, **options: object) -> tuple[can.BusABC, can.BusABC]:
    a = can.Bus(interface="timed", channel=channel, clock=clock, node="a", **options)
    b = can.Bus(interface="timed", channel=channel, clock=clock, node="b", **options)
    return a, b


def _drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (m := bus.recv(0)) is not None:
        out.append(m)
    return out


def test_arbitration_queueing_and_exact_delivery_times() -> None:
    """Frames queued in the same instant go lowest id first, back to back; a frame queued while
    the bus is busy waits for it; each arrives when its last bit has."""
    clock = SimClock()
    a, b = _pair("arbitration", clock, bitrate=500_000)
    try:
        frames = [_msg(i, bytes([i] * 8)) for i in (3, 1, 2)]
        for f in frames:
            a.send(f)
        assert b.recv(0) is None  # nothing has crossed yet at t = 0
        clock.set(1e-4)
        b.send(_msg(0, b"\x00"))  # queued while id 1 is on the bus: waits, then wins over 2, 3
        clock.set(0.01)
        got = _drain(a) + _drain(b)
        order = sorted(got, key=lambda m: m.timestamp)
        assert [m.arbitration_id for m in order] == [1, 0, 2, 3]
        ends, t = [], 0.0
        for m in [frames[1], _msg(0, b"\x00"), frames[2], frames[0]]:
            t += frame_bits(m).total_bits / 500_000
            ends.append(t)
        assert [m.timestamp for m in order] == pytest.approx(ends, abs=1e-12)
        load = a.load()  # type: ignore[attr-defined]
        assert load.frames == 4
        assert load.bits == sum(frame_bits(m).total_bits for m in order)
        assert load.load == pytest.approx(1.0)  # busy from the first frame to the last
    finally:
        a.shutdown()
        b.shutdown()


def test_faults_are_deterministic_under_a_seed_and_counted() -> None:
    def run(seed: int) -> list[tuple[float, int]]:
        clock = SimClock()
        faults = {"drop_rate": 0.2, "corrupt_rate": 0.1, "jitter_s": 2e-5}
        a, b = _pair(f"faults-{seed}-{time.monotonic_ns()}", clock, faults=faults, seed=seed)
        try:
            for k in range(200):
                clock.set(k * 1e-3)
                a.send(_msg(k % 7 + 1, bytes([k % 256] * 8)))
            clock.set(1.0)
            got = [(m.timestamp, m.data[0]) for m in _drain(b)]
            load = a.load()  # type: ignore[attr-defined]
            assert load.frames == 200  # every frame went out, the corrupted ones again
            assert load.dropped + len(got) == 200 and load.dropped > 10
            assert load.error_frames > 5
            assert len({d for _, d in got}) == len(got)  # a retransmission is heard once
            return got
        finally:
            a.shutdown()
            b.shutdown()

    assert run(1) == run(1)
    assert run(1) != run(2)


def test_bus_off_loses_the_frames_of_its_window_and_a_full_queue_refuses() -> None:
    clock = SimClock()
    faults = {"bus_off": [{"start_s": 0.010, "duration_s": 0.005}]}
    a, b = _pair("bus-off", clock, faults=faults, tx_queue_frames=4)
    try:
        for k in range(30):
            clock.set(k * 1e-3)
            a.send(_msg(1, bytes(8)))
        for _ in range(6):  # a burst beyond the queue of 4, which holds the last id 1 frame
            a.send(_msg(2, bytes(8)))
        clock.set(1.0)
        assert len(_drain(b)) == 30 - 5 + 3
        load = a.load()  # type: ignore[attr-defined]
        assert load.lost_bus_off == 5 and load.tx_overflow == 3 and load.undelivered == 0
    finally:
        a.shutdown()
        b.shutdown()


def test_a_channel_opened_twice_with_other_settings_is_refused() -> None:
    clock = SimClock()
    a = can.Bus(interface="timed", channel="settings", clock=clock, bitrate=500_000)
    try:
        with pytest.raises(ValueError, match="already open in this process with other settings"):
            can.Bus(interface="timed", channel="settings", clock=clock, bitrate=1_000_000)
    finally:
        a.shutdown()


def test_wall_clock_frames_arrive_paced_at_the_bitrate() -> None:
    a = can.Bus(interface="timed", channel="paced", bitrate=125_000)
    b = can.Bus(interface="timed", channel="paced", bitrate=125_000)
    try:
        assert isinstance(a, TimedBus)
        for i in range(10):
            a.send(_msg(i, bytes(8)))
        stamps = [m.timestamp for m in (b.recv(1.0) for _ in range(10)) if m is not None]
        assert len(stamps) == 10
        gaps = [y - x for x, y in itertools.pairwise(stamps)]
        assert all(g >= 100 / 125_000 for g in gaps)  # every 8-byte frame is ≥ 111 bits
    finally:
        a.shutdown()
        b.shutdown()


def test_python_can_logger_opens_the_timed_bus_over_udp_multicast(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """python-can's own tool, `can.logger`, opens the plugin by its interface name; frames
    from another process's timed bus reach it through the wrapped bus, shown on the channel
    it opened (not the sender's internal tag)."""
    port, group = free_udp_port(), "239.74.163.77"
    out = tmp_path / "logger.out"
    with out.open("w") as sink:
        logger = subprocess.Popen(
            [sys.executable, "-u", "-m", "can.logger", "-i", "timed", "-c", group,
             "--bitrate", "250000", "--bus-kwargs", "inner_interface=udp_multicast",
             f"port={port}"],
            stdout=sink, stderr=subprocess.STDOUT,
        )  # fmt: skip
    sender = TimedBus(group, bitrate=250000, inner_interface="udp_multicast", port=port)
    try:
        deadline = time.monotonic() + 30
        while "ID:      123" not in out.read_text():
            assert logger.poll() is None, out.read_text()
            sender.send(_msg(0x123, b"\x01\x02"))
            time.sleep(0.2)
            assert time.monotonic() < deadline, f"can.logger heard nothing: {out.read_text()}"
    finally:
        sender.shutdown()
        logger.terminate()
        logger.wait(10)
    assert "Connected to TimedBus: timed 250000 bit/s over udp_multicast" in out.read_text()
    assert f"Channel: {group}" in out.read_text() and "timed:" not in out.read_text()


def test_detect_available_configs_lists_open_channels_and_each_wrappable_one() -> None:
    """`can.detect_available_configs` answers for the plugin: this process's timed channels,
    then a timed bus over each channel its transports detect; each config opens."""
    bus = can.Bus(interface="timed", channel="detect-me", inner_interface="virtual")
    try:
        configs = can.detect_available_configs(interfaces=["timed"])
    finally:
        bus.shutdown()
    assert configs[0] == {
        "interface": "timed",
        "channel": "detect-me",
        "inner_interface": "virtual",
    }
    wrapped = {c["inner_interface"] for c in configs[1:]}
    assert "virtual" in wrapped and "udp_multicast" in wrapped, configs
    for config in configs[1:]:
        if config["inner_interface"] == "virtual":
            opened = can.Bus(**config, clock=SimClock())
            assert isinstance(opened, TimedBus)
            opened.shutdown()


def test_a_failing_wrapped_bus_is_counted_and_the_timed_bus_goes_on() -> None:
    """Wall clock: a send on the wrapped bus that fails (ENOBUFS, say) is counted; the local
    nodes still hear the frame and later frames still go out."""
    a = can.Bus(interface="timed", channel="failing", bitrate=1_000_000)
    b = can.Bus(interface="timed", channel="failing", bitrate=1_000_000)
    assert isinstance(a, TimedBus)
    inner = a._shared.inner
    assert inner is not None
    real_send, calls = inner.send, []

    def send_once_failing(message: can.Message, timeout: float | None = None) -> None:
        calls.append(message)
        if len(calls) == 1:
            raise can.CanOperationError("No buffer space available", error_code=105)
        real_send(message, timeout)

    inner.send = send_once_failing  # type: ignore[method-assign]
    try:
        a.send(_msg(1, b"\x01"))
        a.send(_msg(2, b"\x02"))
        heard = [b.recv(1.0), b.recv(1.0)]
        assert [m.arbitration_id for m in heard if m is not None] == [1, 2]
        deadline = time.monotonic() + 2
        while len(calls) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        load = a.load()
        assert load.transport_errors == 1 and len(calls) == 2
        assert "No buffer space" in a.stats.last_transport_error
    finally:
        a.shutdown()
        b.shutdown()


def test_a_node_leaving_mid_frame_lets_its_frame_finish() -> None:
    """A frame already on the wire when its sender shuts down still reaches the others (a
    frame cannot be taken back mid-transmission); what it had only queued is gone."""
    clock = SimClock()
    a, b = _pair("leaving", clock, bitrate=500_000)
    try:
        a.send(_msg(1, bytes(8)))
        a.send(_msg(2, bytes(8)))
        clock.set(1e-4)
        assert b.recv(0) is None  # id 1 is on the wire, id 2 waits behind it
        a.shutdown()
        clock.set(0.01)
        heard = _drain(b)
        assert [m.arbitration_id for m in heard] == [1]
        assert heard[0].timestamp == pytest.approx(frame_bits(_msg(1, bytes(8))).total_bits / 5e5)
    finally:
        b.shutdown()


def _busy_second(channel: str, every_ms: int) -> tuple[can.BusABC, list[tuple[float, int, float]]]:
    """1 s of simulated time at 1 Mbit/s, a burst of 7 frames queued every `every_ms` ms; node
    a's bus (still open) and, per frame b heard, (queued at, bits, received at)."""
    clock = SimClock()
    a, b = _pair(f"{channel}-{every_ms}", clock, bitrate=1_000_000)
    queued: dict[bytes, tuple[float, int]] = {}
    heard = []
    try:
        for tick in range(0, 1001, every_ms):
            now = tick * 1e-3
            clock.set(now)
            for k in range(7):
                message = _msg(k + 1, tick.to_bytes(2, "little") + bytes([k] * (k % 7)))
                queued[bytes(message.data)] = (now, frame_bits(message).total_bits)
                a.send(message)
            heard += _drain(b)
        clock.set(1.1)
        heard += _drain(b)
    finally:
        b.shutdown()
    rows = [(*queued[bytes(m.data)], m.timestamp) for m in heard]
    assert len(rows) == len(queued)  # no faults: every frame heard
    return a, rows


def test_bus_stats_stay_bounded_and_match_the_exact_figures() -> None:
    """Seven times the frames over the same second (a burst every ms, not every 7 ms) must not
    take more memory: the stats keep per-window bits and a latency histogram, not a record per
    frame. The figures they give match those computed from every frame, to their bin
    resolution."""
    runs, sizes = {}, {}
    for every_ms in (7, 1):
        a, rows = _busy_second("bounded", every_ms)
        try:
            load = a.load()  # type: ignore[attr-defined]
            stats = a.stats  # type: ignore[attr-defined]
            sizes[len(rows)] = len(pickle.dumps(stats)) + len(pickle.dumps(load))
        finally:
            a.shutdown()
        runs[every_ms] = (load, rows)
    few, many = sorted(sizes)
    assert many == 7 * few == 7007
    assert sizes[many] < 1.05 * sizes[few], f"pickled stats + load, bytes per frames: {sizes}"
    for load, rows in runs.values():
        queued_s, bits, received_s = (np.array(column) for column in zip(*rows, strict=True))
        latency = received_s - queued_s
        assert load.frames == len(rows) and load.bits == bits.sum()
        for got, q in ((load.latency_p50_s, 50), (load.latency_p99_s, 99)):
            assert got == pytest.approx(np.percentile(latency, q), rel=2e-3, abs=1e-7), q
        assert load.latency_max_s == pytest.approx(latency.max(), rel=1e-12)
        trace = load.trace
        edges = np.arange(trace.window_start_s.size + 1) * WINDOW_S
        exact, _ = np.histogram(received_s, bins=edges, weights=bits)
        assert trace.window_start_s.size == int(np.ceil(received_s.max() / WINDOW_S))
        np.testing.assert_allclose(trace.window_start_s, edges[:-1], atol=1e-12)
        np.testing.assert_allclose(trace.load * 1_000_000 * WINDOW_S, exact)
        assert trace.latency_counts.sum() == len(rows)
        centres = np.sqrt(trace.latency_edges_s[:-1] * trace.latency_edges_s[1:])
        assert np.average(centres, weights=trace.latency_counts) == pytest.approx(
            latency.mean(), rel=1e-3
        )
