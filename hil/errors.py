"""The project's exception tree (rooted in `motor_models.errors`, the lowest layer), plus the
errors only the HIL processes raise."""

from motor_models.errors import ConfigError, HilError, HilTimeout, ProtocolError


class BusError(HilError):
    """A CAN bus cannot be opened, or a send or receive on it failed."""


class PeerLost(HilTimeout):
    """A lock-step peer stopped answering (its process died or hung)."""


__all__ = ["BusError", "ConfigError", "HilError", "HilTimeout", "PeerLost", "ProtocolError"]
