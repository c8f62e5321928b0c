"""The catalog of real actuators shipped with the package (`data/catalog.yaml`)."""

from collections.abc import Iterator, Mapping
from functools import cache
from importlib import resources
from pathlib import Path

from pydantic import BaseModel, ConfigDict

from motor_models.config_io import read_yaml, validate
from motor_models.errors import ConfigError
from motor_models.spec import MotorSpec

_CATALOG_FILE = resources.files("motor_models") / "data" / "catalog.yaml"


class Catalog(Mapping[str, MotorSpec]):
    """Motor specs by name; an unknown name is a ConfigError that lists the known ones."""

    def __init__(self, specs: list[MotorSpec], source: str) -> None:
        self._specs: dict[str, MotorSpec] = {}
        for spec in specs:
            if spec.name in self._specs:
                raise ConfigError(f"{source}: duplicate motor name {spec.name!r}")
            self._specs[spec.name] = spec
        self.source = source

    def __getitem__(self, name: str) -> MotorSpec:
        try:
            return self._specs[name]
        except KeyError:
            known = ", ".join(sorted(self._specs))
            raise ConfigError(f"unknown motor {name!r} (catalog has: {known})") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._specs)

    def __len__(self) -> int:
        return len(self._specs)


class _CatalogDocument(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    motors: list[MotorSpec]


def load_catalog(path: Path) -> Catalog:
    """Load and validate a catalog file: a YAML list of `MotorSpec` documents."""
    return _parse(read_yaml(path), str(path))


@cache
def default_catalog() -> Catalog:
    """The packaged catalog, parsed once."""
    with resources.as_file(_CATALOG_FILE) as path:
        return _parse(read_yaml(path), "motor_models/data/catalog.yaml")


def _parse(data: object, source: str) -> Catalog:
    if not isinstance(data, list):
        raise ConfigError(
            f"{source}: a catalog is a YAML list of motors, got {type(data).__name__}"
        )
    return Catalog(validate(_CatalogDocument, {"motors": data}, source).motors, source)
