"""The timed bus's frame lengths against an independent implementation: can-utils' canbusload
with exact bit stuffing (`-e`, its canframelen.c), on a real kernel's vcan. Each frame kind goes
on its own interface, so canbusload's per-interface bit count is N times one frame's length.

Remote (RTR) frames are left out: can-utils 2020.11 counts their DLC's data bytes as if they
were sent, where ISO 11898-1 (and the kernel's `can_skb_get_frame_len`) send no data field;
seen here: an 11-bit RTR with DLC 8 counted as 124 bits, which is a data frame's length
(tests/test_can_timing.py checks the remote frame's own length)."""

import signal
import subprocess
import time
from collections import defaultdict

import can
import pytest

from hil.bus.timing.frame_bits import frame_bits

pytestmark = pytest.mark.socketcan
COPIES = 20
WORST = bytes([0x7C, 0x1F, 0x07, 0xC1, 0xF0, 0x7C, 0x1F, 0x07])
"""Runs of five after the first bits: a stuff bit every four or five bits."""


def _std(can_id: int, data: bytes = b"", **flags: object) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=False, **flags)  # type: ignore[arg-type]


def _ext(can_id: int, data: bytes = b"", **flags: object) -> can.Message:
    return can.Message(arbitration_id=can_id, data=data, is_extended_id=True, **flags)  # type: ignore[arg-type]


FRAMES = [
    _std(0x000, bytes(8)),
    _std(0x7FF, bytes([0xFF] * 8)),
    _std(0x001, bytes.fromhex("7FFF7FF0000007FF")),  # MIT all-zero command (AK80-9 ranges)
    _std(0x000, bytes.fromhex("017FFF7FF7FF")),  # a 6-byte MIT reply
    _std(0x0A1),
    _std(0x555, bytes([0x55] * 8)),  # no stuffing at all
    _std(0x3E0, WORST),
    _ext(0x00000000, bytes(8)),
    _ext(0x1FFFFFFF, bytes([0xFF] * 8)),
    _ext(0x07C1F07C, WORST),
]


def _interfaces(count: int) -> list[str]:
    names = [f"vcanlen{i}" for i in range(count)]
    for name in names:
        subprocess.run(["ip", "link", "del", name], capture_output=True)
        for command in (["ip", "link", "add", "dev", name, "type", "vcan"],
                        ["ip", "link", "set", name, "txqueuelen", "1000", "up"]):  # fmt: skip
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode:
                pytest.fail(f"{' '.join(command)}: {done.stderr.strip()} (needs root)")
    return names


def test_frame_lengths_agree_with_canbusload_exact_stuffing(tmp_path) -> None:  # type: ignore[no-untyped-def]
    names = _interfaces(len(FRAMES))
    out = tmp_path / "canbusload.out"
    with out.open("w") as sink:
        load = subprocess.Popen(
            ["canbusload", "-e", *(f"{n}@1000000" for n in names)], stdout=sink, text=True
        )
    try:
        time.sleep(1.5)
        for name, frame in zip(names, FRAMES, strict=True):
            with can.Bus(interface="socketcan", channel=name) as bus:
                for _ in range(COPIES):
                    bus.send(frame)
        time.sleep(2.5)
    finally:
        load.send_signal(signal.SIGINT)
        load.wait(10)
        for name in names:
            subprocess.run(["ip", "link", "del", name], capture_output=True)
    bits: dict[str, int] = defaultdict(int)
    frames: dict[str, int] = defaultdict(int)
    for line in out.read_text().splitlines():
        fields = line.split()
        if len(fields) >= 4 and "@" in fields[0] and fields[1].isdigit():
            name = fields[0].split("@")[0]
            frames[name] += int(fields[1])
            bits[name] += int(fields[2])
    problems = []
    for name, frame in zip(names, FRAMES, strict=True):
        ours = frame_bits(frame).total_bits
        if frames[name] != COPIES or bits[name] != COPIES * ours:
            problems.append(
                f"{frame}: canbusload {bits[name] / max(frames[name], 1):g} bits "
                f"({frames[name]} frames), ours {ours}"
            )
    assert not problems, "\n".join(problems) + "\n" + out.read_text()[-2000:]
