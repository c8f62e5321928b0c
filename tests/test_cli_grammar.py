"""One command-line grammar: an option name means one thing in every command (its type, its
choices, flag or value), `--json FILE` is one option with one help text wherever a command
has a summary, and `--json -` puts the document alone on stdout."""

import json
from collections.abc import Iterator
from pathlib import Path

import click
from click.testing import CliRunner

from hil.cli import cli

SUMMARY_COMMANDS = (
    ("run",),
    ("rig",),
    ("controller",),
    ("walk",),
    ("calibrate",),
    ("sweep", "run"),
)


def _commands(
    command: click.Command, path: tuple[str, ...] = ()
) -> Iterator[tuple[tuple[str, ...], click.Command]]:
    yield path, command
    if isinstance(command, click.Group):
        for name, sub in command.commands.items():
            yield from _commands(sub, (*path, name))


def _kind(option: click.Option) -> tuple[str, frozenset[str], bool]:
    choices = (
        frozenset(option.type.choices) if isinstance(option.type, click.Choice) else frozenset()
    )
    return type(option.type).__name__, choices, option.is_flag


def test_an_option_name_means_one_thing_in_every_command() -> None:
    """Same name: same type, flag or not, and choices one vocabulary (calibrate's --bus is
    socketcan only, a subset of the transports)."""
    seen: dict[str, tuple[tuple[str, frozenset[str], bool], str]] = {}
    for path, command in _commands(cli):
        for option in command.params:
            if not isinstance(option, click.Option):
                continue
            for name in option.opts:
                kind, where = _kind(option), " ".join(path) or "hil"
                first = seen.setdefault(name, (kind, where))
                (type_, choices, flag), first_where = first
                assert (kind[0], kind[2]) == (type_, flag), (name, where, first_where)
                assert kind[1] <= choices or choices <= kind[1], (name, where, first_where)


def test_json_is_one_option_with_one_help_text() -> None:
    commands = dict(_commands(cli))
    for path in SUMMARY_COMMANDS:
        (option,) = [p for p in commands[path].params if "--json" in p.opts]
        assert isinstance(option, click.Option) and option.opts == ["--json"], path
        assert option.metavar == "FILE" and isinstance(option.type, click.Path), path
        assert option.type.allow_dash, path
        help_text = option.help or ""
        assert help_text.startswith("Also write the summary as one JSON document to FILE ("), path
        assert help_text.endswith("; - writes it to stdout, which then holds the document alone.")


def test_json_dash_puts_the_document_alone_on_stdout(tmp_path: Path) -> None:
    log = tmp_path / "run.log"
    args = ["run", "--duration", "0.2", "--can-log", str(log), "--json", "-"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    document = json.loads(result.stdout)  # nothing else: no table, no "wrote" lines
    assert document["outcome"] == "walked" and document["simulated_s"] == 0.2
    assert 25.0 <= document["hottest_winding_c"] < 30.0 and document["least_derating"] == 1.0
    assert f"wrote {log}" in result.stderr
