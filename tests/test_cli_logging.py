"""`hil -v/-q`: diagnostics through `logging` on stderr (`LEVEL logger: message`), at the level
asked for, in the command and in the processes it spawns; `-q` leaves only errors, no progress
or status lines, and the results on stdout as they are."""

import logging
from collections.abc import Iterator

import pytest
from click.testing import CliRunner
from processes import HIL, finish, start

from hil.cli import cli, main
from hil.logs import LOG_LEVEL_ENV, PACKAGES, level_of


@pytest.fixture(autouse=True)
def _own_level(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """The level a command sets stays with this test: the environment and loggers restored."""
    monkeypatch.setenv(LOG_LEVEL_ENV, "WARNING")  # the default; set so that it is restored
    loggers = [logging.getLogger(name) for name in ("", *PACKAGES)]
    levels = [logger.level for logger in loggers]
    yield
    for logger, level in zip(loggers, levels, strict=True):
        logger.setLevel(level)


def test_verbosity_maps_to_a_level() -> None:
    assert [level_of(v) for v in (-1, 0, 1, 2, 5)] == ["ERROR", "WARNING", "INFO", "DEBUG", "DEBUG"]


def test_verbose_logs_info_in_the_launcher_and_in_its_spawned_nodes() -> None:
    """Over udp_multicast the nodes are spawned processes: their INFO lines reach stderr too
    (HIL_LOG_LEVEL, inherited)."""
    process = start(*HIL, "-v", "run", "--bus", "udp_multicast", "--duration", "0.1")
    out, err = finish(process)
    assert process.returncode == 0, err
    lines = err.splitlines()
    assert any(
        line.startswith("INFO hil.runtime.launch: spawned the rig node, pid ") for line in lines
    ), err
    for role in ("rig", "controller"):  # logged in the node's own process
        assert f"INFO hil.runtime.alone: the {role} node starts: lockstep, 100 ticks" in lines, err
    assert "result" in out  # the summary, on stdout as without -v


def test_quiet_leaves_out_progress_and_status_but_not_the_results() -> None:
    args = ["run", "--duration", "0.1"]
    plain = CliRunner().invoke(cli, args)
    assert plain.exit_code == 0, plain.output
    assert "running: 100%" in plain.stderr and "run: hil-" in plain.stderr
    assert "INFO" not in plain.stderr  # the default: warnings and errors
    quiet = CliRunner().invoke(cli, ["-q", *args])
    assert quiet.exit_code == 0, quiet.output
    assert quiet.stderr == ""
    assert "result " in quiet.stdout and "frames (controller)" in quiet.stdout


def test_verbose_and_quiet_together_and_a_bad_level_are_refused(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    both = CliRunner().invoke(cli, ["-v", "-q", "motors", "list"])
    assert both.exit_code == 2 and "-v and -q: give one" in both.stderr
    monkeypatch.setenv(LOG_LEVEL_ENV, "LOUD")
    with pytest.raises(SystemExit) as exit_:
        main(["motors", "list"])
    assert exit_.value.code == 1
    err = capsys.readouterr().err
    assert "HIL_LOG_LEVEL=LOUD: not one of ERROR, WARNING, INFO, DEBUG" in err
