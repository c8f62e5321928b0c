"""The SocketCAN suite (tests/socketcan) on a real kernel: natively where vcan0..vcan2 exist,
otherwise inside a QEMU virtual machine booted from Debian's kernel (scripts/vcan-vm.sh). It
never skips: a machine that can run neither fails here, loudly."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


def _native_vcan() -> bool:
    import socket

    try:
        socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return all(Path(f"/sys/class/net/vcan{i}").exists() for i in range(3))


@pytest.mark.slow
def test_the_socketcan_suite_on_a_real_kernel() -> None:
    suite = [
        sys.executable,
        "-m",
        "pytest",
        "-q",
        "-p",
        "no:cacheprovider",
        "-o",
        "addopts=-ra --strict-markers",
        "tests/socketcan",
    ]
    command = suite if _native_vcan() else [str(ROOT / "scripts" / "vcan-vm.sh"), "--", *suite]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, env=os.environ)
    tail = "\n".join((done.stdout + done.stderr).splitlines()[-40:])
    assert done.returncode == 0, tail
    assert " passed" in done.stdout and "failed" not in done.stdout, tail
    print(tail)
