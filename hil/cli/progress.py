"""Progress and status on stderr: click's bar on a terminal; elsewhere (a pipe, a log file, CI)
a plain line at every tenth, since a bar redrawn with carriage returns shows only its label
there. `hil -q` leaves out both (`hil.logs.quiet`)."""

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

import click

from hil.logs import quiet

PLAIN_STEPS = 10
"""Lines a plain progress writes: `label: 10%`, ... `label: 100%`."""


class _Bar(Protocol):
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


class _NoProgress:
    def update(self, n_steps: int) -> None:
        pass


class Progress:
    """A bar moved to absolute positions, as every caller counts them (ticks, speeds, percent)."""

    def __init__(self, bar: _Bar) -> None:
        self._bar, self.done = bar, 0

    def to(self, done: int) -> None:
        """Advance the bar to `done` of its length (a position not past the last: nothing)."""
        if done > self.done:
            self._bar.update(done - self.done)
            self.done = done


@contextmanager
def progress_bar(length: int, label: str) -> Iterator[Progress]:
    """`length` steps of `label`, advanced with `to(done)`."""
    if quiet():
        yield Progress(_NoProgress())
    elif sys.stderr.isatty():
        with click.progressbar(length=length, label=label, file=sys.stderr) as bar:
            yield Progress(bar)
    else:
        yield Progress(_PlainProgress(length, label))


def status(text: str) -> None:
    """A line on stderr saying what a command is doing (a run's id, the endpoints to connect
    to, a subscription declared): for the person or script watching; not with `hil -q`."""
    if not quiet():
        click.echo(text, err=True)
