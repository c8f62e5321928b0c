"""Fault injection settings: per bus, per sending node, and per motor driver. Deterministic:
every random draw comes from one generator per bus seeded from `seed` and the bus name."""

import zlib
from typing import Self

from pydantic import BaseModel, Field, model_validator

from motor_models.config_io import STRICT

ALL_BUSES = "*"


class BusOff(BaseModel):
    """A window in which the bus (or a node) is bus-off: nothing it queues is sent; SocketCAN
    flushes the transmit queue on bus-off, so queued frames are lost, not delayed."""

    model_config = STRICT

    start_s: float = Field(ge=0)
    duration_s: float = Field(gt=0)

    def covers(self, time_s: float) -> bool:
        return self.start_s <= time_s < self.start_s + self.duration_s


class LinkFaults(BaseModel):
    """What can go wrong with the frames of a bus, or of one node on it."""

    model_config = STRICT

    drop_rate: float = Field(0.0, ge=0, le=1)
    """Fraction of frames sent on the wire but heard by no receiver (lost, e.g. RX overrun)."""
    corrupt_rate: float = Field(0.0, ge=0, le=1)
    """Fraction of transmissions hit by a bit error: the frame is cut short by an error frame
    and the sender retransmits it (as CAN's CRC and error signalling do)."""
    delay_s: float = Field(0.0, ge=0)
    """Fixed latency before a frame reaches arbitration (adapter, driver, USB)."""
    jitter_s: float = Field(0.0, ge=0)
    """Extra latency, uniform in [0, jitter_s]."""
    bus_off: tuple[BusOff, ...] = ()

    @property
    def any(self) -> bool:
        return bool(
            self.drop_rate or self.corrupt_rate or self.delay_s or self.jitter_s or self.bus_off
        )


class DriverFault(BaseModel):
    """A motor driver that dies (stops answering and driving) or resets (power-on state: out
    of motor mode, answering) at a time."""

    model_config = STRICT

    joint: str
    dead_at_s: float | None = Field(None, ge=0)
    reset_at_s: float | None = Field(None, ge=0)

    @property
    def at_s(self) -> float:
        at = self.dead_at_s if self.dead_at_s is not None else self.reset_at_s
        assert at is not None
        return at

    @model_validator(mode="after")
    def _one_kind(self) -> Self:
        if (self.dead_at_s is None) == (self.reset_at_s is None):
            raise ValueError(f"driver fault on {self.joint!r}: give one of dead_at_s, reset_at_s")
        return self


class Faults(BaseModel):
    """The `faults:` section of an experiment (or `hil run --faults`)."""

    model_config = STRICT

    seed: int = 0
    buses: dict[str, LinkFaults] = Field(default_factory=dict)
    """Per logical bus (`can0`), or `*` for every bus."""
    nodes: dict[str, LinkFaults] = Field(default_factory=dict)
    """Per sending node: `controller` or `rig` (its drivers and sensor nodes)."""
    drivers: tuple[DriverFault, ...] = ()

    @property
    def on_buses(self) -> bool:
        return any(f.any for f in (*self.buses.values(), *self.nodes.values()))

    def for_bus(self, bus: str) -> LinkFaults:
        return self.buses.get(bus, self.buses.get(ALL_BUSES, LinkFaults()))

    def bus_seed(self, bus: str) -> int:
        """The seed of the bus's own generator: the same seed gives the same faults on it,
        whatever the other buses do."""
        return zlib.crc32(f"{self.seed}:{bus}".encode())
