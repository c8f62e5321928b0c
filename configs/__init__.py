"""Robot descriptions, wiring and experiment files, shipped as package data."""

from importlib.resources import files
from pathlib import Path, PurePosixPath


def path(relative: str) -> Path:
    """The packaged file `relative` (a /-separated path under configs/), e.g.
    `path("robots/rabbit/wiring.yaml")`; it is where the package is installed, so it works
    from any directory and from a wheel. FileNotFoundError if the package has no such file."""
    parts = PurePosixPath(relative).parts
    if not parts or PurePosixPath(relative).is_absolute() or ".." in parts:
        raise ValueError(f"{relative!r}: expected a relative path inside configs/")
    resource = files(__name__).joinpath(*parts)
    if not isinstance(resource, Path):  # an unpacked install is a directory: always a Path
        raise RuntimeError(f"configs is not installed as files ({resource!r})")
    if not resource.exists():
        raise FileNotFoundError(f"no packaged config {relative!r} (looked at {resource})")
    return resource
