"""Test helper: decode a run's candump log frame by frame and measure each torque command
against its motor's envelope at the speed (and temperature) of the reply that answered it: a
driver answers a command at once with the measurement it limits that command at, the speed the
command meets (the controller computes its commands for that moment, `controller.prediction`)."""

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
    pending: dict[tuple[str, int], float] = {}
    """Each motor's last torque command not answered yet."""
    excess = []
    for message in can.LogReader(str(log)):
        key = (message.channel, message.arbitration_id)
        if message.is_rx:
            if message.arbitration_id == 0:  # MIT replies come on the master id
                key = (message.channel, message.data[0])
                if key not in pending:
                    continue
                reply = codecs[key].decode_reply(message.data)
                torque_nm = pending.pop(key)
                thermal = motors[key].thermal
                temperature = float(reply.temperature_c or 25.0)
                scale = derating([thermal], [temperature]) if thermal is not None else None
                lower, upper = envelopes[key].bounds([reply.velocity_rad_s], scale)
                excess.append(max(torque_nm - upper[0], lower[0] - torque_nm))
            continue
        if parse_special(message.data) is None:
            pending[key] = codecs[key].decode_command(message.data).torque_nm
    return np.asarray(excess)
