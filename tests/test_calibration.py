"""Motor-limit calibration over CAN: a hidden envelope (±20% per parameter off the datasheet)
is recovered; a walk with the calibration file in the wiring respects it at every tick; a bad
sweep aborts cleanly, leaving the motor at zero torque and no file."""

from pathlib import Path

import pytest
from click.testing import CliRunner
from frame_log import TOLERANCE_NM, command_excess_nm
from rabbit_wiring import wiring_with_motor_file

from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig, BusPort, open_ports
from hil.calibration.dyno import BenchFaults, DynoBench, spread_unit
from hil.calibration.fit import FitError, fit_envelope
from hil.calibration.procedure import calibrate
from hil.calibration.sweep import (
    BenchClient,
    CalibrationAborted,
    calibration_torque_range,
    default_plan,
    run_sweep,
    with_torque_range,
)
from hil.cli import cli
from hil.config.experiment import Experiment
from hil.errors import HilError
from hil.runtime.launch import HilSession
from motor_models.catalog import default_catalog
from motor_models.envelope import TorqueEnvelope
from motor_models.protocols.mit import MitCodec, MitSpecial
from motor_models.spec import MitProtocol, MotorSpec, load_motor_spec

DATASHEET = default_catalog()["RABBIT-HD50"]
RANGE_NM = 150.0  # the driver's MIT torque range for calibration: above any +20% peak


def _bench(
    unit: MotorSpec, name: str, faults: BenchFaults | None = None, **kwargs: float
) -> tuple[DynoBench, BenchClient, list[BusPort]]:
    config = BusConfig().resolved(("bench",), name)
    bench_port, tool_port = (
        open_ports(config, "bench")["bench"],
        open_ports(config, "tool")["bench"],
    )
    bench = DynoBench(
        with_torque_range(unit, RANGE_NM), 1, bench_port, faults or BenchFaults(), **kwargs
    )
    client = BenchClient(with_torque_range(DATASHEET, RANGE_NM), 1, tool_port, bench.serve)
    return bench, client, [bench_port, tool_port]


@pytest.mark.parametrize("seed", range(6))
def test_a_hidden_envelope_is_recovered_over_can(seed: int, tmp_path: Path) -> None:
    unit = spread_unit(DATASHEET, seed)  # known to the bench only
    bench, client, ports = _bench(unit, f"recover{seed}")
    try:
        report = calibrate(DATASHEET, client, default_plan(client.spec), "u1", tmp_path / "c.yaml")
    finally:
        for port in ports:
            port.close()
    for name in ("positive", "negative"):
        true, fitted = getattr(unit.envelope, name), getattr(report.fit.envelope, name)
        assert fitted.peak_torque_nm == pytest.approx(true.peak_torque_nm, rel=0.02)
        assert fitted.no_load_speed_rad_s == pytest.approx(true.no_load_speed_rad_s, rel=0.02)
        assert fitted.knee_speed_rad_s == pytest.approx(true.knee_speed_rad_s, rel=0.05)
        assert fitted.braking_limit_nm == pytest.approx(true.braking_limit_nm, rel=0.02)
    written = load_motor_spec(tmp_path / "c.yaml")
    assert written.envelope == report.fit.envelope
    assert written.calibration is not None and written.calibration.unit_serial == "u1"
    assert written.protocol == DATASHEET.protocol  # the robot's driver range, not the bench's
    assert not bench.driver.active and bench.driver.torque_nm == 0.0


def test_a_walk_with_the_calibrated_file_respects_it(tmp_path: Path) -> None:
    unit = spread_unit(DATASHEET, 3)  # positive peak 80.5 N·m: below the datasheet's 90
    _, client, ports = _bench(unit, "walk")
    try:
        calibration = tmp_path / "rabbit_unit3.yaml"
        calibrate(DATASHEET, client, default_plan(client.spec), "u3", calibration)
    finally:
        for port in ports:
            port.close()
    wiring_path = wiring_with_motor_file(calibration)
    log = tmp_path / "walk.log"
    experiment = Experiment(wiring=wiring_path, walk=WalkConfig(duration_s=6.0))
    result = HilSession(experiment, can_log=str(log)).run()
    assert result.ok, result.errors
    loaded = experiment.load_wiring()
    assert all(j.motor.calibration is not None for j in loaded.joints)
    excess = command_excess_nm(log, loaded)
    assert excess.max() <= TOLERANCE_NM
    binding = (abs(excess) < TOLERANCE_NM).sum()
    assert binding > 100, "the calibrated envelope never bound: the test would prove nothing"
    assert result.rig is not None
    calibrated = TorqueEnvelope([load_motor_spec(calibration).envelope])
    for row, speeds in zip(result.rig.torque_nm, result.rig.joint_velocity_rad_s, strict=True):
        for tau, omega in zip(row, speeds, strict=True):  # the rig's drivers applied it too
            lower, upper = calibrated.bounds([omega])
            assert lower[0] - 1e-6 <= tau <= upper[0] + 1e-6


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        (BenchFaults(stop_answering_after=700), "stopped answering"),
        (BenchFaults(fault_after=900), "driver fault over_temperature"),
    ],
)
def test_a_bad_sweep_aborts_at_zero_torque_and_writes_nothing(
    faults: BenchFaults, message: str, tmp_path: Path
) -> None:
    bench, client, ports = _bench(spread_unit(DATASHEET, 1), f"bad{message[:4]}", faults)
    out = tmp_path / "never.yaml"
    try:
        with pytest.raises(CalibrationAborted, match=message):
            calibrate(DATASHEET, client, default_plan(client.spec), "u", out)
    finally:
        for port in ports:
            port.close()
    assert list(tmp_path.iterdir()) == []  # no file, no partial file
    codec = MitCodec(client.spec.protocol)  # type: ignore[arg-type]
    zero, _, exit_frame = client.sent[-3:]
    assert codec.decode_command(zero.data).torque_nm == pytest.approx(0.0, abs=0.05)
    assert exit_frame.data == MitSpecial.EXIT_MOTOR_MODE.frame_data
    if faults.fault_after is not None:  # the driver still listens: it is at rest
        assert not bench.driver.active and bench.driver.torque_nm == 0.0


def test_a_hot_motor_is_cooled_down_and_the_fit_holds() -> None:
    unit = spread_unit(DATASHEET, 2)
    assert unit.thermal is not None and DATASHEET.thermal is not None
    fast = unit.thermal.model_copy(update={"thermal_time_constant_s": 2.0})
    unit = unit.model_copy(update={"thermal": fast})
    start = DATASHEET.thermal.derating_start_c - 2.0
    _, client, ports = _bench(unit, "hot", start_temperature_c=start)
    try:
        sweep = run_sweep(client, default_plan(client.spec))
    finally:
        for port in ports:
            port.close()
    assert sweep.cool_downs >= 1
    assert max(s.temperature_c for s in sweep.samples) < DATASHEET.thermal.derating_start_c - 4
    fit = fit_envelope(sweep.samples, 40.0, RANGE_NM)
    assert fit.envelope.positive.peak_torque_nm == pytest.approx(
        unit.envelope.positive.peak_torque_nm, rel=0.02
    )


def test_a_plateau_at_the_command_range_is_not_taken_for_the_peak() -> None:
    unit = spread_unit(DATASHEET, 2)  # positive peak 106 N·m > the catalog's ±100 N·m range
    assert isinstance(DATASHEET.protocol, MitProtocol)
    config = BusConfig().resolved(("bench",), "plateau")
    bench_port, tool_port = (
        open_ports(config, "bench")["bench"],
        open_ports(config, "tool")["bench"],
    )
    bench = DynoBench(unit, 1, bench_port)
    client = BenchClient(DATASHEET, 1, tool_port, bench.serve)
    try:
        sweep = run_sweep(client, default_plan(DATASHEET))
    finally:
        bench_port.close()
        tool_port.close()
    with pytest.raises(FitError, match=r"delivered the whole command range \(100 N·m\)"):
        fit_envelope(sweep.samples, 40.0, DATASHEET.protocol.torque_max_nm)


def test_calibrate_command_writes_the_file_and_the_plot(tmp_path: Path) -> None:
    out, plot = tmp_path / "cal.yaml", tmp_path / "cal.png"
    args = [
        "calibrate",
        "RABBIT-HD50",
        "--torque-range",
        "150",
        "-o",
        str(out),
        "--plot",
        str(plot),
    ]
    result = CliRunner().invoke(cli, [*args, "--bench-spread", "4", "--serial", "SN42"])
    assert result.exit_code == 0, result.output
    assert "fit RMS error" in result.output and "no-load rad/s" in result.output
    assert load_motor_spec(out).name == "RABBIT-HD50 #SN42"
    assert plot.read_bytes()[:4] == b"\x89PNG"


MIT_MOTORS = sorted(n for n, s in default_catalog().items() if isinstance(s.protocol, MitProtocol))
CATALOG_TOLERANCE = 0.01
"""Fitted against the bench's hidden envelope, every parameter: 1% (seen: within 0.1% over 12
units of each catalog motor)."""


@pytest.mark.parametrize("name", MIT_MOTORS)
def test_the_documented_command_calibrates_every_catalog_motor_with_its_defaults(
    name: str, tmp_path: Path
) -> None:
    """`hil calibrate MOTOR -o cal.yaml`, nothing else: the torque range and the speeds come
    from the datasheet (it failed for every catalog motor with a fixed grid and the catalog's
    range: too few speeds on the voltage line, or a range below a +20% unit's peak)."""
    out = tmp_path / "cal.yaml"
    result = CliRunner().invoke(cli, ["calibrate", name, "-o", str(out)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "fit RMS error" in result.output
    unit = spread_unit(default_catalog()[name], 0)  # the bench's default unit (--bench-spread 0)
    fitted = load_motor_spec(out).envelope
    for direction in ("positive", "negative"):
        true, got = getattr(unit.envelope, direction), getattr(fitted, direction)
        for limit in ("peak_torque_nm", "knee_speed_rad_s", "no_load_speed_rad_s"):
            assert getattr(got, limit) == pytest.approx(
                getattr(true, limit), rel=CATALOG_TOLERANCE
            ), (direction, limit)
        assert got.braking_limit_nm == pytest.approx(true.braking_limit_nm, rel=CATALOG_TOLERANCE)


def test_a_knee_near_the_no_load_speed_gets_more_speeds_on_the_voltage_line(tmp_path: Path) -> None:
    """AK10-9 unit 5: the fixed grid puts too few samples on its narrow voltage line; the
    sweep adds speeds between the plateau's last and the first at zero torque."""
    datasheet = default_catalog()["AK10-9"]
    torque_range = calibration_torque_range(datasheet)
    unit = spread_unit(datasheet, 5)
    config = BusConfig().resolved(("bench",), "refine")
    bench_port, tool_port = (
        open_ports(config, "bench")["bench"],
        open_ports(config, "tool")["bench"],
    )
    bench = DynoBench(with_torque_range(unit, torque_range), 1, bench_port)
    client = BenchClient(with_torque_range(datasheet, torque_range), 1, tool_port, bench.serve)
    try:
        report = calibrate(datasheet, client, default_plan(client.spec), "u5", tmp_path / "c.yaml")
    finally:
        bench_port.close()
        tool_port.close()
    assert report.sweep.refined == 8
    for direction in ("positive", "negative"):
        true = getattr(unit.envelope, direction)
        got = getattr(report.fit.envelope, direction)
        assert got.knee_speed_rad_s == pytest.approx(true.knee_speed_rad_s, rel=CATALOG_TOLERANCE)


@pytest.mark.parametrize(
    ("args", "limit"),
    [
        (["--max-speed", "20"], "the voltage line (knee and no-load speed) is not seen"),
        (["--torque-range", "18"], "the peak torque is not seen"),
    ],
)
def test_a_failed_fit_writes_its_plot_and_names_the_limit_it_could_not_see(
    args: list[str], limit: str, tmp_path: Path
) -> None:
    """AK80-9 calibrates with its defaults (above); a ceiling below its knee, or a torque range
    at its datasheet peak (below this unit's negative peak), cannot."""
    out, plot = tmp_path / "cal.yaml", tmp_path / "cal.png"
    result = CliRunner().invoke(
        cli, ["calibrate", "AK80-9", "-o", str(out), "--plot", str(plot), *args]
    )
    assert isinstance(result.exception, FitError), result.output
    assert limit in str(result.exception) and str(plot) in str(result.exception)
    assert plot.read_bytes()[:4] == b"\x89PNG"
    assert not out.exists()


def test_an_odrive_motor_is_refused_clearly(tmp_path: Path) -> None:
    out = tmp_path / "never.yaml"
    result = CliRunner().invoke(cli, ["calibrate", "ODrive-D6374", "-o", str(out)])
    assert isinstance(result.exception, HilError)  # `hil` prints it as one line, exit 1
    assert "ODrive-D6374 speaks odrive: hil calibrate drives MIT-mode motors only" in str(
        result.exception
    )
    assert not out.exists()
