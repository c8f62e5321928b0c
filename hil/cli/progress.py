"""Progress on stderr: click's bar on a terminal; elsewhere (a pipe, a log file, CI) a plain
line at every tenth, since a bar redrawn with carriage returns shows only its label there."""

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

import click

PLAIN_STEPS = 10
"""Lines a plain progress writes: `label: 10%`, ... `label: 100%`."""


class Progress(Protocol):
    def update(self, n_steps: int) -> None: ...


class _PlainProgress:
    def __init__(self, length: int, label: str) -> None:
        self.length, self.label = max(length, 1), label
        self.done, self.shown = 0, 0

    def update(self, n_steps: int) -> None:
        self.done += n_steps
        tenth = min(PLAIN_STEPS, self.done * PLAIN_STEPS // self.length)
        if tenth > self.shown:
            self.shown = tenth
            click.echo(f"{self.label}: {tenth * 100 // PLAIN_STEPS}%", err=True)


@contextmanager
def progress_bar(length: int, label: str) -> Iterator[Progress]:
    """`length` steps of `label`, advanced with `update(n_steps)`."""
    if sys.stderr.isatty():
        with click.progressbar(length=length, label=label, file=sys.stderr) as bar:
            yield bar
    else:
        yield _PlainProgress(length, label)
