"""Bad frames never crash a decoder: ~20k random and edge-case frames (`hil.fuzz`: random and
extended ids, 0 to 64+ bytes, FD and remote flags, all-0x00/0xFF, NaN and inf floats, valid
frames mutated) through every decoder, driver firmware and controller-node client raise only
the project's errors, and no NaN reaches a torque or a state. And a malformed reply is no
answer: the tick it belongs to stays incomplete."""

import numpy as np

from controller.walk_run import WalkConfig
from hil.config.experiment import Experiment
from hil.fuzz import fuzz, table
from hil.robot.node import ControllerNode
from motor_models.frames import CanFrame
from motor_models.protocols.mit import MitCodec, MitReply
from motor_models.protocols.sensors import ContactSample, ImuSample, encode_contact, encode_imu
from motor_models.spec import MitProtocol


def test_every_decoder_firmware_and_client_raises_only_project_errors() -> None:
    tallies = fuzz(20_000, seed=0)
    assert len(tallies) == 9
    assert all(t.other == 0 for t in tallies), table(tallies)
    # the corpus reaches every component's error paths (not only frames it ignores)
    assert all(t.project_errors > 0 for t in tallies), table(tallies)


def _node() -> tuple[ControllerNode, list[tuple[str, CanFrame]], list[tuple[str, CanFrame]]]:
    """A controller node, each motor's valid reply and the sensor frames of one tick."""
    wiring = Experiment().load_wiring()
    node = ControllerNode(wiring, WalkConfig(), wiring.buses[0])
    replies = []
    for joint in wiring.joints:
        assert isinstance(joint.motor.protocol, MitProtocol)
        data = MitCodec(joint.motor.protocol).encode_reply(
            MitReply(joint.can_id, 0.1, 0.0, 0.0, 30.0)
        )
        replies.append((joint.bus, CanFrame(0, data)))
    imu = ImuSample(np.array([1.0, 0, 0, 0]), np.zeros(3), 0)
    sensors = [
        (wiring.buses[0], f)
        for f in (*encode_imu(imu), encode_contact(ContactSample((True, True), 0)))
    ]
    return node, replies, sensors


def test_a_malformed_reply_is_no_answer() -> None:
    node, replies, sensors = _node()
    for bus, frame in [*replies, *sensors]:
        node.receive(bus, frame)
    assert node.gated and node.counters.malformed == 0

    node, replies, sensors = _node()
    bus, good = replies[-1]
    malformed = CanFrame(0, good.data[:7] + bytes([9]))  # error code 9: no such code
    for bus_, frame in [*replies[:-1], (bus, malformed), *sensors]:
        node.receive(bus_, frame)
    assert not node.gated  # the last motor has not answered this tick
    assert node.counters.malformed == 1
    assert "error code 9" in node.counters.last_error
    node.receive(bus, good)  # its real reply still completes the tick
    assert node.gated
