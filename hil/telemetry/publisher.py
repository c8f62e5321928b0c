"""A node's telemetry publisher: one Zenoh publisher per key, a sequence number per key (each
key has this one publisher: events go out on `events/log/<role>`), a liveliness token
announcing the node, and a queryable answering with the run's metadata.

Each sample's encoding names its schema (`application/octet-stream;hil-telemetry/v1/<type>`)
and its attachment holds the run id (UTF-8), as the info queryable does.

`put()` never waits on a subscriber in real time (congestion control DROP, express); in
lock-step it blocks instead (BLOCK), so that a recorder loses nothing. Publishers are warmed
up before the loop: the first put after declaring is ~100x slower than the rest.
"""

import json
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import zenoh

from hil.errors import HilTimeout
from hil.telemetry.config import TelemetryConfig, open_session
from hil.telemetry.schema import MessageType, encode

if TYPE_CHECKING:
    from hil.config.experiment import Experiment
    from hil.config.wiring import Wiring

WARMUP_PUTS = 20


def _matching(publisher: zenoh.Publisher) -> bool:
    """Whether a subscriber matches (the stubs say bool; 1.x returns a MatchingStatus)."""
    status: Any = publisher.matching_status
    return bool(getattr(status, "matching", status))


class TelemetryPublisher:
    def __init__(
        self,
        config: TelemetryConfig,
        robot: str,
        role: str,
        message_types: tuple[MessageType, ...],
        metadata: Mapping[str, Any],
        block: bool,
    ) -> None:
        self.role = role
        self.session = open_session(
            [config.listen[role]] if role in config.listen else [], config.connect
        )
        congestion = zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
        base = f"{config.prefix}/{robot}"
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._sequence: dict[str, int] = {}
        self._types = {t.name: t for t in message_types}
        for message_type in message_types:
            key = message_type.key(config.prefix, robot, role)
            self._publishers[message_type.name] = self.session.declare_publisher(
                key,
                encoding=zenoh.Encoding.APPLICATION_OCTET_STREAM.with_schema(
                    message_type.encoding_schema
                ),
                congestion_control=congestion,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
            self._sequence[message_type.name] = 0
        self._token = self.session.liveliness().declare_token(f"{base}/nodes/{role}")
        info = json.dumps({"role": role, "robot": robot, **metadata}, default=str)
        info_key = f"{base}/nodes/{role}/info"
        self._queryable = self.session.declare_queryable(
            info_key,
            lambda query: query.reply(info_key, info, encoding=zenoh.Encoding.APPLICATION_JSON),
        )
        self._attachment = str(metadata.get("run_id", "")).encode()
        """Every sample's attachment: the run id, for subscribers that pick one run."""
        warmup = self.session.declare_publisher(f"{config.prefix}-warmup/{robot}/{role}")
        for _ in range(WARMUP_PUTS):
            warmup.put(b"")
        warmup.undeclare()  # type: ignore[no-untyped-call]
        self.published = 0

    def wait_for_subscribers(self, timeout_s: float) -> None:
        """Block until every key has a matching subscriber (HilTimeout after `timeout_s`)."""
        deadline = time.monotonic() + timeout_s
        for name, publisher in self._publishers.items():
            while not _matching(publisher):
                if time.monotonic() > deadline:
                    raise HilTimeout(f"telemetry: no subscriber for {name} within {timeout_s:g} s")
                time.sleep(0.005)

    def publish(self, name: str, sim_time_s: float, values: Mapping[str, Any]) -> None:
        sequence = self._sequence[name]
        self._sequence[name] = sequence + 1
        payload = encode(self._types[name], sequence, time.time_ns(), sim_time_s, values)
        self._publishers[name].put(payload, attachment=self._attachment)
        self.published += 1

    def close(self) -> None:
        self.session.close()  # type: ignore[no-untyped-call]


def node_publisher(
    experiment: "Experiment",
    wiring: "Wiring",
    role: str,
    types: tuple[MessageType, ...],
    run_id: str,
) -> TelemetryPublisher | None:
    """A node's publisher for an experiment (None with telemetry off); its metadata (run id,
    mode, joints, buses, contact points, the robot description, the experiment) is what the
    info queryable answers."""
    config = experiment.telemetry
    if not config.enabled:
        return None
    metadata = {
        "run_id": run_id,
        "mode": experiment.mode,
        "joints": list(wiring.description.actuated_joints),
        "buses": list(wiring.buses),
        "contact_points": list(wiring.description.contact_points),
        "description": wiring.description.model_dump(mode="json"),
        "experiment": experiment.model_dump(mode="json"),
    }
    robot = config.robot or wiring.description.name
    block = config.congestion == "block" or (
        config.congestion == "auto" and experiment.mode == "lockstep"
    )
    return TelemetryPublisher(config, robot, role, types, metadata, block)
