"""Load YAML files into validated pydantic models, with errors that name the file and field."""

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from motor_models.errors import ConfigError

ModelT = TypeVar("ModelT", bound=BaseModel)


def format_validation_error(source: str, error: ValidationError) -> str:
    """One line per problem: `source: field.path: reason`."""
    lines = []
    for item in error.errors():
        where = ".".join(str(part) for part in item["loc"]) or "(top level)"
        lines.append(f"{source}: {where}: {item['msg']}")
    return "\n".join(lines)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file; a missing or unparsable file is a ConfigError naming it."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc


def validate(model: type[ModelT], data: Any, source: str) -> ModelT:
    """Validate already-parsed data; errors become a ConfigError naming `source`."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from exc


def load_model(model: type[ModelT], path: Path) -> ModelT:
    """Read and validate one YAML file as `model`."""
    return validate(model, read_yaml(path), str(path))
