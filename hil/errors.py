"""The project's exception tree (defined in `motor_models.errors`, the lowest layer)."""

from motor_models.errors import ConfigError, HilError, HilTimeout, ProtocolError

__all__ = ["ConfigError", "HilError", "HilTimeout", "ProtocolError"]
