"""The `hil_rig` pytest fixture, registered through the `pytest11` entry point: the emulated
robot served for one test (`hil.testing.serve_rig`). Arguments by marker:

    @pytest.mark.hil_rig(bus="udp_multicast", duration_s=5.0, hold_s=5.0)
    def test_my_controller_holds_the_legs(hil_rig): ...
"""

from collections.abc import Iterator
from typing import Any

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "hil_rig(**arguments): arguments of the hil_rig fixture (hil.testing.serve_rig)"
    )


@pytest.fixture
def hil_rig(request: pytest.FixtureRequest) -> Iterator[Any]:
    """The emulated robot, serving while the test runs; its `summary` is filled after it."""
    from hil.testing.serve import serve_rig  # the simulator loads only for tests that ask

    marker = request.node.get_closest_marker("hil_rig")
    arguments = dict(marker.kwargs) if marker is not None else {}
    with serve_rig(**arguments) as rig:
        yield rig
