"""Load YAML files into validated pydantic models, with errors that name the file and field.

Every settings model of the project uses `STRICT`: unknown keys are errors, instances are
frozen, and no float field takes NaN or ±inf (a non-finite number in a file is refused at load
with the field's path, not met mid-run as a NaN torque). The YAML loader refuses a key given
twice in one mapping (PyYAML would keep the last one silently).
"""

import contextlib
import os
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from motor_models.errors import ConfigError

ModelT = TypeVar("ModelT", bound=BaseModel)

STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
"""The settings models' config: unknown keys refused, frozen, finite floats only."""


class DuplicateKeyError(yaml.YAMLError):
    """A mapping names one key twice."""

    def __init__(self, key: object, first: yaml.Mark, again: yaml.Mark) -> None:
        super().__init__(f"key {key!r} given twice (first on line {first.line + 1})")
        self.line = again.line + 1


class UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, except that a mapping naming one key twice is an error (with the
    lines of both) instead of the last value silently winning."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        self.flatten_mapping(node)  # merge keys (<<) first: an explicit key may override them
        seen: dict[Any, yaml.Mark] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.get(key)
            except TypeError:  # an unhashable key: construct_mapping refuses it below
                continue
            if first is not None:
                raise DuplicateKeyError(key, first, key_node.start_mark)
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep)


def parse_yaml(text: str, source: str) -> Any:
    """Parse YAML text (duplicate keys refused); errors are one-line ConfigErrors naming
    `source` and the line."""
    try:
        return yaml.load(text, Loader=UniqueKeyLoader)
    except DuplicateKeyError as exc:
        raise ConfigError(f"{source}: line {exc.line}: {exc}") from exc
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = " ".join(str(p) for p in (exc.context, exc.problem) if p) or str(exc)
        raise ConfigError(f"{source}: not valid YAML: {problem}{where}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{source}: not valid YAML: {' '.join(str(exc).split())}") from exc


def format_validation_error(source: str, error: ValidationError) -> str:
    """One line per problem: `source: field.path: reason`."""
    lines = []
    for item in error.errors():
        where = ".".join(str(part) for part in item["loc"]) or "(top level)"
        lines.append(f"{source}: {where}: {item['msg']}")
    return "\n".join(lines)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a missing or unparsable file (or a key given twice) is a ConfigError
    naming it."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: cannot read: no such file") from exc
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise ConfigError(f"{path}: cannot read: {reason}") from exc
    return parse_yaml(text, str(path))


def validate(model: type[ModelT], data: Any, source: str) -> ModelT:
    """Validate already-parsed data; errors become a ConfigError naming `source`."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from exc


def load_model(model: type[ModelT], path: Path) -> ModelT:
    """Read and validate one YAML file as `model`."""
    return validate(model, read_yaml(path), str(path))


def check_writable(path: Path, option: str) -> None:
    """Before a run: `path` (an output file) can be written. Creates missing parent folders (as
    the writer would) and opens the file for appending; a file this check created is removed
    again. A ConfigError naming `option` and the reason otherwise."""
    existed = path.exists()
    if path.is_dir():
        raise ConfigError(f"{option}: {path}: is a folder, not a file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise ConfigError(
            f"{option}: cannot write {path}: {exc.strerror or exc}"
            + (f" ({exc.filename})" if exc.filename and str(exc.filename) != str(path) else "")
        ) from exc
    if not existed:
        with contextlib.suppress(OSError):  # a race at worst: the run overwrites the file
            os.remove(path)
