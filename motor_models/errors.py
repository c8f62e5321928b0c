"""The project's exception root.

It lives in the lowest package so that `motor_models`, `controller` and `hil` raise from one
tree; `hil.errors` re-exports it. A library never calls `sys.exit`: the CLI maps these to exit
codes.
"""


class HilError(Exception):
    """Root of every error this project raises on purpose."""


class ConfigError(HilError, ValueError):
    """A parameter, catalog, wiring or experiment file is invalid (names the field and why)."""


class ProtocolError(HilError, ValueError):
    """Bytes that do not form a valid frame of a wire protocol (names the rule broken)."""


class HilTimeout(HilError, TimeoutError):
    """A peer or a deadline did not answer in time."""
