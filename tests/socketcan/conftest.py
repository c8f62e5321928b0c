"""The SocketCAN suite runs only where a real kernel's vcan0..vcan2 exist (natively after
`hil vcan up`, or inside scripts/vcan-vm.sh); anywhere else it fails, never skips."""

import socket
from pathlib import Path

import pytest

INTERFACES = ("vcan0", "vcan1", "vcan2")


@pytest.fixture(autouse=True)
def _real_vcan() -> None:
    try:
        socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as exc:
        pytest.fail(f"this kernel has no SocketCAN ({exc}): run through scripts/vcan-vm.sh")
    missing = [i for i in INTERFACES if not Path(f"/sys/class/net/{i}").exists()]
    if missing:
        pytest.fail(
            f"no {', '.join(missing)}: create them (`hil vcan up`) or use scripts/vcan-vm.sh"
        )
