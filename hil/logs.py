"""Diagnostics through the standard `logging` module, configured once a process: one handler
on stderr, `LEVEL logger.name: message`; the project's loggers (`hil`, `controller`,
`motor_models`, each module's `logging.getLogger(__name__)`) at the level asked for, other
libraries' at WARNING or above.

    hil -q ...     ERROR: errors only, and no progress or status lines (`quiet()`)
    hil ...        WARNING, with progress and status lines
    hil -v ...     INFO: what the run does (nodes started and stopped, servers, files)
    hil -vv ...    DEBUG

The level reaches the processes a command starts (spawned nodes, the recorder, a sweep's
cells) through the environment variable `HIL_LOG_LEVEL` (a level name), which
`configure_logging` sets and, given no level, reads: children log as their parent was told.
"""

import logging
import os
import sys

from hil.errors import ConfigError

LOG_LEVEL_ENV = "HIL_LOG_LEVEL"
LEVELS = ("ERROR", "WARNING", "INFO", "DEBUG")
"""By verbosity: -q, none, -v, -vv (and more)."""
PACKAGES = ("hil", "controller", "motor_models")
FORMAT = "%(levelname)s %(name)s: %(message)s"


class _Stderr(logging.Handler):
    """Writes to `sys.stderr` as it is at each record (a test runner may have swapped it)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            sys.stderr.write(self.format(record) + "\n")
            sys.stderr.flush()
        except Exception:
            self.handleError(record)


def level_of(verbosity: int) -> str:
    """-1 (quiet) → ERROR, 0 → WARNING, 1 → INFO, 2 or more → DEBUG."""
    return LEVELS[min(max(verbosity + 1, 0), len(LEVELS) - 1)]


def configure_logging(level: str | None = None) -> str:
    """Set the level (a name of `LEVELS`; None: `HIL_LOG_LEVEL`, else WARNING) and the stderr
    handler (added once; a later call changes only the level); the level is left in
    `HIL_LOG_LEVEL` for the processes started from here. Returns the level."""
    name = (level or os.environ.get(LOG_LEVEL_ENV) or "WARNING").upper()
    if name not in LEVELS:
        raise ConfigError(f"{LOG_LEVEL_ENV}={name}: not one of {', '.join(LEVELS)}")
    os.environ[LOG_LEVEL_ENV] = name
    root = logging.getLogger()
    if not any(isinstance(h, _Stderr) for h in root.handlers):
        handler = _Stderr()
        handler.setFormatter(logging.Formatter(FORMAT))
        root.addHandler(handler)
    number = logging.getLevelNamesMapping()[name]
    root.setLevel(max(number, logging.WARNING))
    for package in PACKAGES:
        logging.getLogger(package).setLevel(number)
    return name


def quiet() -> bool:
    """`hil -q`: errors only; progress and status lines are left out."""
    return logging.getLogger("hil").getEffectiveLevel() > logging.WARNING
