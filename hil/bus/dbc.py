"""One DBC for all of a robot's CAN traffic, generated from its wiring (`hil can dbc`):

- MIT mode: a command message per motor id and the replies on the master id, multiplexed on
  the driver id, each with that motor's scales (`motor_models.protocols.mit_dbc`, decode-only);
- ODrive CANSimple: the 28 messages of ODrive's DBC for every node id the wiring uses;
- the sensor nodes (`motor_models/data/sensors.dbc`) and, unless left out, the calibration
  bench's dynamometer frames (`motor_models.protocols.dyno`).

A DBC has one message per frame id. Motors on different buses that share an id share its
message when they share its scales; anything else that lands on one id is an error naming both.
"""

from collections.abc import Iterable
from typing import Any

from cantools.database.can import Message

from hil.config.wiring import Wiring
from hil.errors import HilError
from motor_models.protocols import dyno, mit_dbc, sensors
from motor_models.protocols.dbc_database import database_of
from motor_models.protocols.odrive_dbc import node_messages
from motor_models.spec import MitProtocol, OdriveProtocol


def wiring_database(
    wiring: Wiring, buses: Iterable[str] | None = None, with_dyno: bool = True
) -> Any:
    """The cantools database of the traffic of `wiring` (of its `buses` only, when given)."""
    chosen = set(wiring.buses if buses is None else buses)
    unknown = chosen - set(wiring.buses)
    if unknown:
        raise HilError(
            f"no bus {', '.join(sorted(unknown))} in the wiring (buses: {', '.join(wiring.buses)})"
        )
    mit: dict[int, tuple[MitProtocol, str]] = {}
    odrive_nodes: dict[int, str] = {}
    for joint in (j for j in wiring.joints if j.bus in chosen):
        protocol = joint.motor.protocol
        if isinstance(protocol, MitProtocol):
            seen = mit.setdefault(joint.can_id, (protocol, joint.joint))
            if seen[0] != protocol:
                raise HilError(
                    f"MIT id {joint.can_id}: joints {seen[1]!r} and {joint.joint!r} have different "
                    "ranges; one DBC holds one message an id (pick one bus with --bus)"
                )
        elif isinstance(protocol, OdriveProtocol):
            odrive_nodes.setdefault(joint.can_id, joint.joint)
    messages: list[Message] = [
        mit_dbc.command_message(can_id, ranges) for can_id, (ranges, _) in sorted(mit.items())
    ]
    if mit:
        messages.append(mit_dbc.reply_message({i: r for i, (r, _) in mit.items()}))
    for node_id in sorted(odrive_nodes):
        messages += node_messages(node_id)
    messages += sensors.database().messages
    if with_dyno:
        messages += dyno.messages()
    _refuse_shared_ids(messages)
    return database_of(messages)


def _refuse_shared_ids(messages: list[Message]) -> None:
    owner: dict[int, str] = {}
    for message in messages:
        other = owner.setdefault(message.frame_id, message.name)
        if other != message.name:
            raise HilError(
                f"frame id 0x{message.frame_id:03X} is both {other} and {message.name}: "
                "those frames cannot share a bus (or a DBC)"
            )
