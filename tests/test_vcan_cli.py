"""`hil vcan`: the commands it prints, and the status on a kernel without CAN (this one)."""

from click.testing import CliRunner

from hil.cli import cli
from hil.cli.vcan import kernel_has_can


def test_up_prints_the_commands_with_a_safe_txqueuelen() -> None:
    result = CliRunner().invoke(cli, ["vcan", "up", "-n", "2"])
    assert result.exit_code == 0
    lines = result.output.splitlines()
    assert lines[0] == "modprobe vcan"
    assert "ip link set vcan1 txqueuelen 1000 up" in lines


def test_down_prints_the_commands() -> None:
    result = CliRunner().invoke(cli, ["vcan", "down", "-n", "1"])
    assert result.output.splitlines() == ["ip link delete vcan0"]


def test_status_says_whether_the_kernel_has_can() -> None:
    result = CliRunner().invoke(cli, ["vcan", "status"])
    assert result.exit_code == 0
    expected = "SocketCAN available" if kernel_has_can() is None else "no SocketCAN"
    assert expected in result.output
