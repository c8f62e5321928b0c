"""`hil run`: the main job's command line (in-process virtual bus, lock-step)."""

from pathlib import Path
from types import SimpleNamespace

import can
from click.testing import CliRunner

import configs
from hil.cli import cli
from hil.cli.summary import windings_row
from hil.rig.node import DriverEnd
from motor_models.catalog import default_catalog
from motor_models.firmware.base import DriverCounters


def test_run_walks_and_prints_the_summary(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    result = CliRunner().invoke(cli, ["run", "--duration", "2", "--can-log", str(log)])
    assert result.exit_code == 0, result.output
    for row in (
        "bus ",
        "virtual",
        "mode ",
        "lockstep",
        "result ",
        "walked",
        "tick compute",
        "frames (controller)",
        "torque clipped",
        "windings ",
        "no driver derated",
        "RMS com_height",
        "distance",
    ):
        assert row in result.output, row
    assert "nan" not in result.output  # 2 s is too short to average the speed over
    assert (
        "n/a (run shorter than the 0.3 s hold + 1 s speed ramp + 2 s settling: 3.3 s needed) "
        "(commanded 0.5)"
    ) in result.output
    frames = list(can.LogReader(str(log)))
    assert len(frames) == 11 * 2000 + 8  # per tick 4 commands + 4 replies + 3 sensor frames
    assert {f.channel for f in frames} == {"can0", "can1"}


def test_run_exits_1_when_the_robot_falls(tmp_path: Path) -> None:
    experiment = tmp_path / "shove.yaml"
    experiment.write_text("walk: {duration_s: 4, pushes: [{time_s: 1.0, force_n: 600}]}\n")
    result = CliRunner().invoke(cli, ["run", str(experiment), "--controller", "clf"])
    assert result.exit_code == 1, result.output
    assert "FELL at" in result.output and "CLF-QP" in result.output


def test_run_rejects_a_malformed_channel_mapping() -> None:
    result = CliRunner().invoke(cli, ["run", "--channel", "vcan0"])
    assert result.exit_code == 2
    assert "expected BUS=CHANNEL" in result.output


def test_run_help_lists_the_options() -> None:
    result = CliRunner().invoke(cli, ["run", "--help"])
    assert result.exit_code == 0
    for option in (
        "--bus",
        "--mode",
        "--controller",
        "--duration",
        "--speed",
        "--can-log",
        "--channel",
        "--compare",
        "--bitrate",
        "--faults",
        "--bus-plot",
    ):
        assert option in result.output


def test_bus_option_never_drops_the_experiments_channels(tmp_path: Path) -> None:
    experiment = tmp_path / "vcan.yaml"
    experiment.write_text("bus: {kind: socketcan, channels: {can0: vcan0, can1: vcan1}}\n")
    result = CliRunner().invoke(cli, ["run", str(experiment), "--bus", "udp_multicast"])
    assert result.exit_code == 2
    assert "would drop them" in result.output and "vcan0" in result.output


def test_run_with_bitrate_and_faults_reports_the_buses_and_the_fault_events(
    tmp_path: Path,
) -> None:
    """A dead driver stops the run (exit 1) with the event named; the buses' loads are shown."""
    faults = tmp_path / "faults.yaml"
    faults.write_text(
        "seed: 2\nbuses: {can1: {drop_rate: 0.05}}\ndrivers: [{joint: left_hip, dead_at_s: 1.0}]\n"
    )
    plot = tmp_path / "bus.png"
    args = ["run", "--duration", "2", "--bitrate", "1000000", "--faults", str(faults)]
    result = CliRunner().invoke(cli, [*args, "--bus-plot", str(plot)])
    assert result.exit_code == 1, result.output
    assert f"wrote {plot}" in result.output
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20_000
    for row in (
        "STOPPED at 1.02",
        "left_hip: no reply for",
        "bus can0                1 Mbit/s, load",
        "bus can1",
        "faults seen",
        "event                   1.000 s  left_hip: driver dead",
    ):
        assert row in result.output, row


def test_run_rejects_bus_faults_without_a_timed_bus_and_bad_fault_yaml() -> None:
    result = CliRunner().invoke(cli, ["run", "--bus-plot", "bus.png"])
    assert result.exit_code == 2 and "needs a timed bus" in result.output
    result = CliRunner().invoke(cli, ["run", "--faults", '{buses: {"*": {drop_rate: 0.1}}}'])
    assert result.exit_code != 0
    assert "need a timed bus" in str(result.exception) + result.output
    result = CliRunner().invoke(cli, ["run", "--bitrate", "1000000", "--faults", "{drop: [1"])
    assert result.exit_code == 2 and "not a file, nor YAML" in result.output
    result = CliRunner().invoke(cli, ["run", "--bitrate", "1000000", "--faults", "{drop_rate: 2}"])
    assert result.exit_code != 0
    assert "drop_rate" in str(result.exception) + result.output


def test_run_refuses_an_unknown_qp_setting_naming_it(tmp_path: Path) -> None:
    experiment = tmp_path / "typo.yaml"
    experiment.write_text("walk: {controller: clf, qp: {clf: {epsilom: 0.2}}}\n")
    result = CliRunner().invoke(cli, ["run", str(experiment)])
    assert result.exit_code != 0
    assert "walk.qp.clf.epsilom" in str(result.exception) + result.output


def test_run_takes_the_wiring_as_walk_does(tmp_path: Path) -> None:
    """`--wiring` means the same in `hil run` as in `hil walk`: here all four motors on can0."""
    log = tmp_path / "run.log"
    wiring = configs.path("robots/rabbit/wiring_one_bus.yaml")
    args = ["run", "--wiring", str(wiring), "--duration", "0.2", "--can-log", str(log)]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert {f.channel for f in can.LogReader(str(log))} == {"can0"}
    assert "running: 100%" in result.stderr


def test_robot_names_a_shipped_robots_wiring(tmp_path: Path) -> None:
    """`--robot bolt` is `--wiring` with Bolt's wiring: its two buses, one a leg."""
    log = tmp_path / "run.log"
    args = ["run", "--robot", "bolt", "--duration", "0.2", "--can-log", str(log)]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    assert {f.channel for f in can.LogReader(str(log))} == {"can0", "can1"}


def test_robot_and_wiring_together_or_an_unknown_robot_are_refused() -> None:
    wiring = str(configs.path("robots/rabbit/wiring.yaml"))
    both = CliRunner().invoke(cli, ["walk", "--robot", "bolt", "--wiring", wiring])
    assert both.exit_code == 2 and "--robot and --wiring both name a wiring" in both.output
    unknown = CliRunner().invoke(cli, ["walk", "--robot", "atlas"])
    assert unknown.exit_code == 2 and "'atlas' is not one of 'bolt', 'rabbit'" in unknown.output


def test_the_windings_row_names_the_hottest_winding_and_its_derating() -> None:
    thermal = default_catalog()["RABBIT-HD50"].thermal
    assert thermal is not None

    def end(joint: str, hottest_c: float) -> DriverEnd:
        derating = thermal.derating(hottest_c)
        return DriverEnd(
            joint, "can0", 1, True, False, 0.0, 0.0, 0.0, DriverCounters(), hottest_c, derating
        )

    hot = SimpleNamespace(drivers=[end("left_hip", 80.0), end("right_knee", 97.0)])
    assert windings_row(hot) == (  # type: ignore[arg-type]
        "hottest 97.0 °C (right_knee); 1 of 2 drivers derated, right_knee's down to 77% of its "
        "current limit"
    )
    cool = SimpleNamespace(drivers=[end("left_hip", 41.5)])
    assert windings_row(cool) == "hottest 41.5 °C (left_hip), no driver derated"  # type: ignore[arg-type]
    assert windings_row(SimpleNamespace(drivers=[])) is None  # type: ignore[arg-type]
