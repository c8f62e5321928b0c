"""Test helper: decode a run's candump log frame by frame and measure each torque command
against its motor's envelope at the speed (and temperature) of that motor's last reply."""

from pathlib import Path

import can
import numpy as np

from hil.config.wiring import Wiring
from motor_models.envelope import TorqueEnvelope
from motor_models.protocols.mit import MitCodec, parse_special
from motor_models.spec import MitProtocol
from motor_models.thermal import derating

TOLERANCE_NM = 0.25
"""12-bit torque (0.05 N·m) and speed (0.01 rad/s × 15 N·m·s/rad) quantization."""


def command_excess_nm(log: Path, wiring: Wiring) -> np.ndarray:
    """Per decoded torque command: how far it lies beyond its envelope (negative: inside)."""
    motors = {(j.bus, j.can_id): j.motor for j in wiring.joints}
    codecs = {}
    for key, motor in motors.items():
        assert isinstance(motor.protocol, MitProtocol)
        codecs[key] = MitCodec(motor.protocol)
    envelopes = {key: TorqueEnvelope([m.envelope]) for key, m in motors.items()}
    replied: dict[tuple[str, int], tuple[float, float]] = {}
    excess = []
    for message in can.LogReader(str(log)):
        key = (message.channel, message.arbitration_id)
        if message.is_rx:
            if message.arbitration_id == 0:  # MIT replies come on the master id
                key = (message.channel, message.data[0])
                reply = codecs[key].decode_reply(message.data)
                replied[key] = (reply.velocity_rad_s, float(reply.temperature_c or 25.0))
            continue
        if parse_special(message.data) is not None or key not in replied:
            continue
        command = codecs[key].decode_command(message.data)
        omega, temperature = replied[key]
        thermal = motors[key].thermal
        scale = derating([thermal], [temperature]) if thermal is not None else None
        lower, upper = envelopes[key].bounds([omega], scale)
        excess.append(max(command.torque_nm - upper[0], lower[0] - command.torque_nm))
    return np.asarray(excess)
