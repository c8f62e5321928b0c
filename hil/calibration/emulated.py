"""A calibration against the emulated bench, in one process: the bench and the tool on one
in-process bus (the tool sends, then lets the bench answer): what `hil calibrate` runs unless
told `--hardware`, and what the tests and the benchmark run."""

from collections.abc import Iterator
from contextlib import contextmanager

from hil.bus.ports import BusConfig, open_ports
from hil.calibration.bench_settings import BenchSettings
from hil.calibration.dyno import BenchFaults, DynoBench
from hil.calibration.sweep import BenchClient, calibration_torque_range, with_torque_range
from motor_models.spec import MotorSpec


@contextmanager
def emulated_bench(
    datasheet: MotorSpec,
    unit: MotorSpec,
    settings: BenchSettings,
    name: str,
    torque_range_nm: float | None = None,
    faults: BenchFaults | None = None,
    can_id: int = 1,
) -> Iterator[tuple[DynoBench, BenchClient]]:
    """The bench (driving `unit`, the true spec) and the tool's client (knowing `datasheet`),
    both with the driver's MIT range set to `torque_range_nm` (default: the calibration
    range); `name` keeps this bus apart from others in the process."""
    if torque_range_nm is None:
        torque_range_nm = calibration_torque_range(datasheet)
    config = BusConfig().resolved(("bench",), name)
    bench_port = open_ports(config, "bench")["bench"]
    tool_port = open_ports(config, "tool")["bench"]
    try:
        true_spec = with_torque_range(unit, torque_range_nm)
        bench = DynoBench(true_spec, can_id, bench_port, settings, faults or BenchFaults())
        client_spec = with_torque_range(datasheet, torque_range_nm)
        yield bench, BenchClient(client_spec, can_id, tool_port, bench.serve)
    finally:
        bench_port.close()
        tool_port.close()
