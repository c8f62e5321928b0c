"""A calibration against a real driver and dynamometer on one CAN bus (`hil calibrate
--hardware`): the tool's client only; the bench answers by itself."""

from collections.abc import Iterator
from contextlib import contextmanager

from hil.bus.ports import BusConfig, open_ports
from hil.calibration.sweep import BenchClient
from motor_models.spec import MotorSpec


@contextmanager
def hardware_bench(spec: MotorSpec, can_id: int, kind: str, channel: str) -> Iterator[BenchClient]:
    """`spec`: the datasheet with the MIT range the driver is configured to for calibration."""
    config = BusConfig(kind=kind, channels={"bench": channel}).resolved(("bench",), "calibrate")
    port = open_ports(config, "tool")["bench"]
    try:
        yield BenchClient(spec, can_id, port)
    finally:
        port.close()
