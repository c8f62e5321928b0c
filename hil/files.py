"""Output files written whole or not at all: to a temporary name beside the file, then renamed
(a rename is atomic on POSIX), so that a reader polling for the file, or a kill mid-write,
never leaves half of it under its name."""

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.errors import HilError


def temporary_name(path: Path) -> Path:
    """Where `write_atomically` writes before the rename (also what a writability check may
    create: a reader waiting for `path` itself must never see it empty)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_atomically(path: Path, write: Callable[[Path], object]) -> None:
    """`write(temporary)`, then the rename; an OSError is a HilError naming `path`."""
    temporary = temporary_name(path)
    try:
        write(temporary)
        temporary.replace(path)
    except OSError as exc:
        temporary.unlink(missing_ok=True)
        raise HilError(f"cannot write {path}: {exc}") from exc


def write_json_atomically(path: Path, document: dict[str, Any]) -> None:
    write_atomically(path, lambda p: p.write_text(json.dumps(document, indent=2) + "\n"))
