"""Where telemetry goes: Zenoh sessions on explicit endpoints (the nodes: peers; subscribers:
peers, or clients of a router; `hil telemetry router`), multicast scouting off (opening a
session with scouting on took ~500 ms here, with it off ~1 ms)."""

import ipaddress
import json
import re
from typing import Annotated, Literal

import zenoh
from pydantic import AfterValidator, BaseModel, Field

from hil.errors import HilError
from hil.ports import free_tcp_ports
from motor_models.config_io import STRICT

ROLES = ("controller", "rig")
ENDPOINT_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
"""The Zenoh link protocols an endpoint `PROTOCOL/HOST:PORT` may name here."""
_HOSTNAME = re.compile(
    r"^(?=.{1,253}$)([A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)


def check_endpoint(endpoint: str) -> str:
    """A Zenoh endpoint `PROTOCOL/HOST:PORT` (tcp, udp, tls, quic, ws; HOST an IPv4 address, a
    bracketed IPv6 one or a host name; PORT 1-65535; Zenoh's `#...` options kept), checked
    here so that a typo is an error at load, not when the nodes open their sessions."""
    locator = endpoint.partition("#")[0]
    protocol, slash, address = locator.partition("/")
    if not slash or protocol not in ENDPOINT_PROTOCOLS:
        raise ValueError(
            f"endpoint {endpoint!r}: expected PROTOCOL/HOST:PORT, PROTOCOL one of "
            f"{', '.join(ENDPOINT_PROTOCOLS)} (e.g. tcp/127.0.0.1:7447)"
        )
    host, colon, port = address.rpartition(":")
    if not colon or not host:
        raise ValueError(f"endpoint {endpoint!r}: expected HOST:PORT after {protocol}/")
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"endpoint {endpoint!r}: port {port!r} is not in 1-65535")
    if host.startswith("[") and host.endswith("]"):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise ValueError(f"endpoint {endpoint!r}: {host} is not an IPv6 address") from None
    elif re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise ValueError(
                f"endpoint {endpoint!r}: {host} is not an IPv4 address (four octets 0-255)"
            ) from None
    elif not _HOSTNAME.match(host):
        raise ValueError(f"endpoint {endpoint!r}: {host!r} is not a host name or address")
    return endpoint


Endpoint = Annotated[str, AfterValidator(check_endpoint)]


class TelemetryConfig(BaseModel):
    model_config = STRICT

    enabled: bool = True
    prefix: str = Field("hil", pattern=r"^[A-Za-z0-9_-]+$")
    robot: str | None = Field(None, pattern=r"^[A-Za-z0-9_-]+$")
    """The robot's key segment; default: the robot description's name."""
    listen: dict[Literal["controller", "rig"], Endpoint] = Field(default_factory=dict)
    """Endpoint each node listens on (subscribers connect here): keys `controller`, `rig`. A
    node not named listens on a free local port picked per run (`resolved`), which the run's
    banner and its nodes' info queryables say."""
    connect: list[Endpoint] = Field(default_factory=list)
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


SessionMode = Literal["peer", "client", "router"]
"""peer: the nodes, and subscribers that connect to them directly (a peer reaches every
endpoint it is given); client: an application behind a router (a client keeps one connection,
so connected to the two nodes it would hear only one); router: `hil telemetry router`, which
routes between the nodes and any number of clients."""


def zenoh_config(listen: list[str], connect: list[str], mode: SessionMode = "peer") -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    config.insert_json5("connect/retry", CONNECT_RETRY)
    if mode == "client":  # a client started before its router waits for it (retrying)
        config.insert_json5("connect/timeout_ms", "-1")
    return config


def open_session(
    listen: list[str], connect: list[str], mode: SessionMode = "peer"
) -> zenoh.Session:
    try:
        return zenoh.open(zenoh_config(listen, connect, mode))
    except zenoh.ZError as exc:
        raise HilError(
            f"cannot open a Zenoh {mode} session (listen {listen}, connect {connect}): {exc} "
            "(is another program using these ports? leave telemetry.listen unset and every run "
            "picks free ones)"
        ) from exc
