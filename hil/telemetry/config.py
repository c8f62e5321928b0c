"""Where telemetry goes: Zenoh peer sessions on explicit endpoints, multicast scouting off
(opening a session with scouting on took ~500 ms here, with it off ~1 ms)."""

import json
from typing import Literal

import zenoh
from pydantic import BaseModel, ConfigDict, Field

from hil.errors import HilError
from hil.ports import free_tcp_ports

ROLES = ("controller", "rig")


class TelemetryConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    prefix: str = Field("hil", pattern=r"^[A-Za-z0-9_-]+$")
    robot: str | None = Field(None, pattern=r"^[A-Za-z0-9_-]+$")
    """The robot's key segment; default: the robot description's name."""
    listen: dict[Literal["controller", "rig"], str] = Field(default_factory=dict)
    """Endpoint each node listens on (subscribers connect here): keys `controller`, `rig`. A
    node not named listens on a free local port picked per run (`resolved`), which the run's
    banner and its nodes' info queryables say."""
    connect: list[str] = Field(default_factory=list)
    """Endpoints every node also connects to (a zenoh router, a recorder listening)."""
    congestion: Literal["auto", "drop", "block"] = "auto"
    """auto: block in lock-step (lose nothing; time is simulated), drop in real time (never
    stall the tick: a full queue drops after 1 ms)."""
    wait_for_subscribers_s: float = Field(0.0, ge=0.0)
    """Before the first tick, wait up to this long for every publisher to reach a subscriber
    (set by `hil run --record`, so that the recording starts with the run)."""

    def resolved(self) -> "TelemetryConfig":
        """Every node given an endpoint: a free `tcp/127.0.0.1` port each where none is set."""
        missing = [role for role in ROLES if role not in self.listen]
        ports = free_tcp_ports(len(missing)) if missing else []
        listen: dict[str, str] = {role: e for role, e in self.listen.items()}
        listen.update((r, f"tcp/127.0.0.1:{p}") for r, p in zip(missing, ports, strict=True))
        return self.model_copy(update={"listen": listen})


CONNECT_RETRY = "{period_init_ms: 100, period_max_ms: 200, period_increase_factor: 2}"
"""How often to retry an endpoint that does not answer yet. Zenoh's default waits 1, 2, 4 s...
between tries: a subscriber started before a run then joined it seconds late (seen: a 2 s run's
last 0.9 s only)."""


def zenoh_config(listen: list[str], connect: list[str]) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("connect/retry", CONNECT_RETRY)
    return config


def open_session(listen: list[str], connect: list[str]) -> zenoh.Session:
    try:
        return zenoh.open(zenoh_config(listen, connect))
    except zenoh.ZError as exc:
        raise HilError(
            f"cannot open a Zenoh session (listen {listen}, connect {connect}): {exc} "
            "(is another program using these ports? leave telemetry.listen unset and every run "
            "picks free ones)"
        ) from exc
