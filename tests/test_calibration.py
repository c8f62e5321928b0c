"""Motor-limit calibration over CAN: a hidden envelope (±20% per parameter off the datasheet)
is recovered; a walk with the calibration file in the wiring respects it at every tick; a bad
sweep aborts cleanly, leaving the motor at zero torque and no file."""

import json
import os
import tempfile
import threading
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner
from frame_log import TOLERANCE_NM, command_excess_nm
from rabbit_wiring import wiring_with_motor_file

from controller.walk_run import WalkConfig
from hil.bus.ports import BusConfig, open_ports
from hil.calibration.bench_settings import BenchSettings
from hil.calibration.dyno import BenchFaults, DynoBench, spread_unit
from hil.calibration.emulated import emulated_bench
from hil.calibration.fit import fit_envelope
from hil.calibration.hardware import hardware_bench
from hil.calibration.limits import CURRENT_LIMIT, THERMAL, VOLTAGE_LINE_BOUND, FitError
from hil.calibration.procedure import Outputs, calibrate
from hil.calibration.sample import Sample
from hil.calibration.sweep import (
    BenchClient,
    CalibrationAborted,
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
SHORT_SPEEDS = 12
"""Speeds per direction of the tests' short sweeps (the default is 40)."""
REALISTIC = BenchSettings()
IDEAL = BenchSettings.ideal()


def _calibrate(
    unit: MotorSpec, settings: BenchSettings, path: Path, datasheet: MotorSpec = DATASHEET
) -> tuple[object, BenchClient]:
    with emulated_bench(datasheet, unit, settings, f"cal{id(path)}", RANGE_NM) as (bench, client):
        report = calibrate(
            datasheet, client, default_plan(client.spec, SHORT_SPEEDS), "u1", Outputs(path)
        )
        assert not bench.driver.active and bench.driver.torque_nm == 0.0
    return report, client


@pytest.mark.parametrize("seed", range(3))
def test_a_hidden_envelope_is_recovered_on_the_realistic_bench(seed: int, tmp_path: Path) -> None:
    """Noise, zero error, ripple, friction, cogging and heating: a short sweep still recovers
    the hidden unit; the file keeps the intervals, the friction and the bench's settings."""
    unit = spread_unit(DATASHEET, seed)  # known to the bench only
    settings = BenchSettings(seed=seed)
    report, _ = _calibrate(unit, settings, tmp_path / "c.yaml")
    fit = report.fit  # type: ignore[attr-defined]
    for name in ("positive", "negative"):
        true, fitted = getattr(unit.envelope, name), getattr(fit.envelope, name)
        assert fitted.peak_torque_nm == pytest.approx(true.peak_torque_nm, rel=0.02)
        assert fitted.no_load_speed_rad_s == pytest.approx(true.no_load_speed_rad_s, rel=0.02)
        assert fitted.knee_speed_rad_s == pytest.approx(true.knee_speed_rad_s, rel=0.05)
        assert fitted.braking_limit_nm == pytest.approx(true.braking_limit_nm, rel=0.02)
    peak = unit.envelope.positive.peak_torque_nm  # the bench's friction: 1.5% of it
    # the bench's Coulomb friction, 1.5% of the peak, is 1.1-1.6 N·m; the rotor's inertia
    # (0.83 kg·m² at the joint) in the dyno's speed ripple blurs its tares by ±2 N·m
    assert fit.friction.coulomb_nm == pytest.approx(0.015 * peak, rel=0.5)
    written = load_motor_spec(tmp_path / "c.yaml")
    assert written.envelope == fit.envelope
    calibration = written.calibration
    assert calibration is not None and calibration.unit_serial == "u1"
    assert calibration.confidence == 0.95 and calibration.bench is None  # not given here
    interval = calibration.intervals["positive.peak_torque_nm"]
    assert interval.low < fit.envelope.positive.peak_torque_nm < interval.high
    assert written.protocol == DATASHEET.protocol  # the robot's driver range, not the bench's
    assert {CURRENT_LIMIT, VOLTAGE_LINE_BOUND} <= set(fit.bound_by)


def test_a_bench_that_answers_by_itself_is_calibrated_through_the_hardware_path() -> None:
    """`hil calibrate --hardware`'s client (no pump: it waits for replies on the bus) against a
    bench answering from its own thread on a python-can virtual bus, as a real one would."""
    unit = spread_unit(DATASHEET, 5)
    config = BusConfig().resolved(("bench",), f"hw{os.getpid()}")
    bench_port = open_ports(config, "bench")["bench"]
    bench = DynoBench(with_torque_range(unit, RANGE_NM), 3, bench_port, IDEAL)
    stop = threading.Event()

    def answer() -> None:
        while not stop.is_set():
            message = bench_port.recv(0.05)
            if message is not None:
                bench.handle(message)

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    spec = with_torque_range(DATASHEET, RANGE_NM)
    try:
        with (
            hardware_bench(spec, 3, "virtual", config.channels["bench"]) as client,
            tempfile.TemporaryDirectory() as folder,
        ):
            plan = default_plan(client.spec, SHORT_SPEEDS)
            report = calibrate(DATASHEET, client, plan, "hw", Outputs(Path(folder) / "c.yaml"))
    finally:
        stop.set()
        thread.join(timeout=5.0)
        bench_port.close()
    assert not bench.driver.active  # the sweep ended with exit motor mode, as on hardware
    true, fitted = unit.envelope.positive, report.fit.envelope.positive
    assert fitted.peak_torque_nm == pytest.approx(true.peak_torque_nm, rel=0.02)


def test_the_fit_separates_friction_and_the_transducer_zero_from_the_envelope() -> None:
    """Noiseless readings made from the model by hand (the lowest layer: samples, no bench)
    give back its every parameter; a tare's winding delivers the zero command as the 12-bit
    frame carries it (−range/4095), not zero."""
    zero, coulomb, viscous = 0.4, 1.2, 0.3
    sent_zero_nm = -150.0 / 4095
    peak, knee, no_load = 80.0, 4.0, 10.0

    def reading(speed: float, em: float) -> float:
        sign = 1.0 if speed > 0 else -1.0
        return zero - sign * (coulomb + viscous * abs(speed)) + em

    def limit(speed: float) -> float:
        return min(peak, peak * (no_load - speed) / (no_load - knee))

    samples, tares = [], []
    for sign in (1.0, -1.0):
        for speed in [0.5 * k for k in range(1, 20)]:
            omega = sign * speed
            tare = reading(omega, sent_zero_nm)
            tares.append(Sample(omega, sent_zero_nm, tare, sent_zero_nm, False, 30.0, 4))
            em = sign * max(limit(speed), 0.0)
            samples.append(Sample(omega, sign * 150.0, reading(omega, em), em, True, 30.0, 4))
            samples.append(
                Sample(omega, -sign * 150.0, reading(omega, -sign * peak), 0, True, 30, 4)
            )
    fit = fit_envelope(samples, tares, 40.0, 150.0)
    assert fit.friction.coulomb_nm == pytest.approx(coulomb, abs=1e-6)
    assert fit.friction.viscous_nm_s_per_rad == pytest.approx(viscous, abs=1e-6)
    assert fit.friction.transducer_zero_nm == pytest.approx(zero, abs=1e-6)
    for direction in (fit.envelope.positive, fit.envelope.negative_or_mirror):
        assert direction.peak_torque_nm == pytest.approx(peak, abs=1e-6)
        assert direction.knee_speed_rad_s == pytest.approx(knee, abs=1e-6)
        assert direction.no_load_speed_rad_s == pytest.approx(no_load, abs=1e-6)
        assert direction.braking_limit_nm == pytest.approx(peak, abs=1e-6)


def test_a_walk_with_the_calibrated_file_respects_it(tmp_path: Path) -> None:
    unit = spread_unit(DATASHEET, 3)  # positive peak 80.5 N·m: below the datasheet's 90
    calibration = tmp_path / "rabbit_unit3.yaml"
    _calibrate(unit, REALISTIC, calibration)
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
    out = tmp_path / "never.yaml"
    unit = spread_unit(DATASHEET, 1)
    with (
        emulated_bench(DATASHEET, unit, REALISTIC, f"bad{message[:4]}", RANGE_NM, faults) as (
            bench,
            client,
        ),
        pytest.raises(CalibrationAborted, match=message),
    ):
        calibrate(DATASHEET, client, default_plan(client.spec), "u", Outputs(out))
    assert list(tmp_path.iterdir()) == []  # no file, no partial file
    codec = MitCodec(client.spec.protocol)  # type: ignore[arg-type]
    zero, _, exit_frame = client.sent[-3:]
    assert codec.decode_command(zero.data).torque_nm == pytest.approx(0.0, abs=0.05)
    assert exit_frame.data == MitSpecial.EXIT_MOTOR_MODE.frame_data
    if faults.fault_after is not None:  # the driver still listens: it is at rest
        assert not bench.driver.active and bench.driver.torque_nm == 0.0


def test_a_hot_motor_is_cooled_down_and_the_fit_holds() -> None:
    """The winding starts 2 K below the derating start and heats fast: the sweep pauses at
    zero torque until the reported temperature is down, and no sample is thermal-derated."""
    unit = spread_unit(DATASHEET, 2)
    assert unit.thermal is not None and DATASHEET.thermal is not None
    fast = unit.thermal.model_copy(update={"thermal_time_constant_s": 2.0})
    unit = unit.model_copy(update={"thermal": fast})
    start = DATASHEET.thermal.derating_start_c - 2.0
    settings = BenchSettings(start_temperature_c=start)
    with emulated_bench(DATASHEET, unit, settings, "hot", RANGE_NM) as (_, client):
        sweep = run_sweep(client, default_plan(client.spec, SHORT_SPEEDS))
    assert sweep.cool_downs >= 1
    assert max(s.temperature_c for s in sweep.samples) < DATASHEET.thermal.derating_start_c - 4
    fit = fit_envelope(
        sweep.samples, sweep.tares, 40.0, RANGE_NM, DATASHEET.thermal.derating_start_c
    )
    assert THERMAL not in fit.bound_by
    assert fit.envelope.positive.peak_torque_nm == pytest.approx(
        unit.envelope.positive.peak_torque_nm, rel=0.02
    )


def test_a_sample_above_the_derating_start_is_reported_thermal_and_not_fitted() -> None:
    """No cool-down (its margin below the winding's start): the derated samples are labelled
    and left out, and the peak is still the cold one."""
    unit = spread_unit(DATASHEET, 2)
    assert DATASHEET.thermal is not None
    start = DATASHEET.thermal.derating_start_c
    settings = BenchSettings(start_temperature_c=start + 5.0, heating=False)
    with emulated_bench(DATASHEET, unit, settings, "derated", RANGE_NM) as (_, client):
        plan = replace(default_plan(client.spec, SHORT_SPEEDS), cool_margin_k=-50.0)
        hot = run_sweep(client, plan)
    assert hot.cool_downs == 0 and min(s.temperature_c for s in hot.samples) > start
    with pytest.raises(FitError, match="the peak torque is not seen"):
        fit_envelope(hot.samples, hot.tares, 40.0, RANGE_NM, start)  # every sample derated
    fit = fit_envelope(hot.samples, hot.tares, 40.0, RANGE_NM)  # told nothing: fits the derated
    assert fit.envelope.positive.peak_torque_nm < 0.9 * unit.envelope.positive.peak_torque_nm


def test_a_plateau_at_the_command_range_is_not_taken_for_the_peak() -> None:
    unit = spread_unit(DATASHEET, 2)  # positive peak 106 N·m > the catalog's ±100 N·m range
    assert isinstance(DATASHEET.protocol, MitProtocol)
    catalog_range = DATASHEET.protocol.torque_max_nm
    with emulated_bench(DATASHEET, unit, IDEAL, "plateau", catalog_range) as (_, client):
        sweep = run_sweep(client, default_plan(client.spec, SHORT_SPEEDS))
    with pytest.raises(FitError, match=r"delivered the whole command range \(100 N·m\)"):
        fit_envelope(sweep.samples, sweep.tares, 40.0, catalog_range)


def test_calibrate_command_writes_the_file_the_report_and_the_plot(tmp_path: Path) -> None:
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
    args += ["--speeds", str(SHORT_SPEEDS), "--bench-spread", "4", "--serial", "SN42"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert "fit RMS error" in result.output and "positive no-load rad/s" in result.output
    written = load_motor_spec(out)
    assert written.name == "RABBIT-HD50 #SN42"
    assert written.calibration is not None and written.calibration.bench is not None
    assert written.calibration.bench == BenchSettings(seed=4).as_record()
    report = (tmp_path / "cal.report.txt").read_text()
    assert "95% interval" in report and "thermal derating" in report
    assert len(report.splitlines()) < 60  # one page
    assert plot.read_bytes()[:4] == b"\x89PNG"


def test_json_summary_on_stdout(tmp_path: Path) -> None:
    out = tmp_path / "cal.yaml"
    args = ["calibrate", "AK80-9", "-o", str(out), "--speeds", str(SHORT_SPEEDS), "--json", "-"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.stderr
    summary = json.loads(result.stdout)  # the document alone: "wrote" lines on stderr
    assert f"wrote {out}" in result.stderr
    for name, parameter in summary["parameters"].items():
        assert parameter["low"] <= parameter["value"] <= parameter["high"], name
    assert summary["parameters"]["positive.peak_torque_nm"]["datasheet"] == 18.0
    assert sum(summary["bound_by"].values()) > 0 and summary["bound_by"]["voltage line"] > 0
    assert summary["sweep"]["duration_s"] > 0 and summary["bench"]["seed"] == 0


def test_the_same_seed_gives_the_same_calibration(tmp_path: Path) -> None:
    texts = []
    for run in ("a", "b"):
        out = tmp_path / run / "cal.yaml"
        args = ["calibrate", "CyberGear", "-o", str(out), "--speeds", "8", "--bench-spread", "3"]
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 0, result.output
        texts.append(out.read_text())
    assert texts[0] == texts[1]
    assert "transducer_noise_fs: 0.005" in texts[0]


MIT_MOTORS = sorted(n for n, s in default_catalog().items() if isinstance(s.protocol, MitProtocol))


@pytest.mark.parametrize("name", MIT_MOTORS)
def test_the_documented_command_calibrates_every_catalog_motor_with_its_defaults(
    name: str, tmp_path: Path
) -> None:
    """`hil calibrate MOTOR -o cal.yaml` on the realistic bench's defaults, only the sweep
    shortened: the torque range, the speeds and the readings a sample come from the
    datasheet and the measured noise (the accuracy of the default 40 speeds: the benchmark)."""
    out = tmp_path / "cal.yaml"
    result = CliRunner().invoke(cli, ["calibrate", name, "-o", str(out), "--speeds", "12"])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "fit RMS error" in result.output
    unit = spread_unit(default_catalog()[name], 0)  # the bench's default unit (--bench-spread 0)
    fitted = load_motor_spec(out).envelope
    tolerance = {"peak_torque_nm": 0.02, "knee_speed_rad_s": 0.05, "no_load_speed_rad_s": 0.02}
    for direction in ("positive", "negative"):
        true, got = getattr(unit.envelope, direction), getattr(fitted, direction)
        for limit, rel in tolerance.items():
            assert getattr(got, limit) == pytest.approx(getattr(true, limit), rel=rel), limit
        assert got.braking_limit_nm == pytest.approx(true.braking_limit_nm, rel=0.02)


def test_a_knee_near_the_no_load_speed_gets_more_speeds_on_the_voltage_line(tmp_path: Path) -> None:
    """AK10-9 unit 5: the short grid puts too few samples on its narrow voltage line; the
    sweep adds speeds between the plateau's last and the first at zero torque."""
    datasheet = default_catalog()["AK10-9"]
    unit = spread_unit(datasheet, 5)
    with emulated_bench(datasheet, unit, REALISTIC, "refine") as (_, client):
        plan = default_plan(client.spec, SHORT_SPEEDS)
        report = calibrate(datasheet, client, plan, "u5", Outputs(tmp_path / "c.yaml"))
    assert report.sweep.refined > 0
    for direction in ("positive", "negative"):
        true = getattr(unit.envelope, direction)
        got = getattr(report.fit.envelope, direction)
        assert got.knee_speed_rad_s == pytest.approx(true.knee_speed_rad_s, rel=0.05)


def _failing_args(name: str, limit: str) -> list[str]:
    """A ceiling below half the datasheet knee (the voltage line unseen), or a torque range at
    0.7x the datasheet peak (below any unit's: the peak unseen)."""
    envelope = default_catalog()[name].envelope
    if limit == "voltage":
        return ["--max-speed", f"{0.5 * envelope.positive.knee_speed_rad_s:.3f}"]
    return ["--torque-range", f"{0.7 * envelope.positive.peak_torque_nm:.3f}"]


@pytest.mark.parametrize("limit", ["voltage", "peak"])
@pytest.mark.parametrize("name", MIT_MOTORS)
def test_a_failed_fit_writes_its_plot_and_names_the_limit_it_could_not_see(
    name: str, limit: str, tmp_path: Path
) -> None:
    out, plot = tmp_path / "cal.yaml", tmp_path / "cal.png"
    args = ["calibrate", name, "-o", str(out), "--plot", str(plot), "--speeds", "8"]
    result = CliRunner().invoke(cli, [*args, *_failing_args(name, limit)])
    assert isinstance(result.exception, FitError), result.output
    seen = {"voltage": "the voltage line (knee and no-load speed) is not seen", "peak": "the peak"}
    assert seen[limit] in str(result.exception) and str(plot) in str(result.exception)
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
