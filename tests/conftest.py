import os
import signal

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

# A suite started as a background job of a non-interactive shell (`cmd &` in a CI script)
# inherits SIGINT ignored, and Python then leaves it ignored: the Ctrl-C tests' SIGINT (and
# `_thread.interrupt_main`) would do nothing, here and in every process they start. Python's
# own handler restores Ctrl-C; an exec'd child starts with the default disposition again.
signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The SocketCAN suite first: it runs for minutes in a QEMU VM on one core, so that under
    `./dev.sh test` (pytest-xdist, `--dist worksteal`) one worker starts it at once while the
    others take the rest; alone, the order changes nothing."""
    items.sort(key=lambda item: item.path.name != "test_socketcan_suite.py")
