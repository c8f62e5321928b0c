"""Everything about one motor and its driver, pure and I/O-free: torque-speed envelopes, thermal
derating, a catalog of real actuators, wire protocols and emulated driver firmware.

The one place torque limits live: the emulated drivers and the controller's QP bounds use it.
"""

from motor_models.catalog import Catalog, default_catalog, load_catalog
from motor_models.envelope import DirectionParams, EnvelopeParams, TorqueEnvelope
from motor_models.errors import ConfigError, HilError, HilTimeout, ProtocolError
from motor_models.spec import MitProtocol, MotorSpec, OdriveProtocol, load_motor_spec
from motor_models.thermal import ThermalModel, ThermalParams

__all__ = [
    "Catalog",
    "ConfigError",
    "DirectionParams",
    "EnvelopeParams",
    "HilError",
    "HilTimeout",
    "MitProtocol",
    "MotorSpec",
    "OdriveProtocol",
    "ProtocolError",
    "ThermalModel",
    "ThermalParams",
    "TorqueEnvelope",
    "default_catalog",
    "load_catalog",
    "load_motor_spec",
]
