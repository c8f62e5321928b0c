"""The live view's channels (`hil telemetry live`): every telemetry key as a JSON channel with
its JSON Schema, and the Foxglove channels derived from it (`foxglove_channels`) as
foxglove-sdk's typed channels, all logged at the run's clock to the SDK's sinks (its WebSocket
server). A robot's scene is logged again every `SCENE_RESEND_S`: a WebSocket client hears
only what is logged after it subscribed, and a panel opened mid-run must still draw the robot.
"""

import time
from typing import Any

import foxglove
from foxglove import channels as fc
from foxglove import messages as fm

from hil.telemetry.foxglove_channels import FoxgloveChannels, FoxgloveMessage
from hil.telemetry.foxglove_log import run_time_ns
from hil.telemetry.schema import json_schema, to_json_values
from hil.telemetry.subscribe import Arrival

SCENE_RESEND_S = 1.0
_TYPED_CHANNELS: dict[type, Any] = {
    fm.Log: fc.LogChannel,
    fm.FrameTransforms: fc.FrameTransformsChannel,
    fm.SceneUpdate: fc.SceneUpdateChannel,
}


class LiveView:
    def __init__(self) -> None:
        self.channels: dict[str, foxglove.Channel] = {}
        """The telemetry keys' JSON channels."""
        self._typed: dict[str, Any] = {}
        self._foxglove = FoxgloveChannels()
        self.needs_run_info = True
        """True until `use_run_info` (asked once: the robot to draw)."""
        self.forwarded = 0
        self._log_time_ns = 0
        self._scenes_sent_s = time.monotonic()

    def use_run_info(self, run_info: dict[str, str]) -> None:
        self.needs_run_info = False
        self._foxglove.use_run_info(run_info)

    def forward(self, arrival: Arrival) -> None:
        """One telemetry message, and what derives from it, to the SDK's sinks."""
        message, log_time = arrival.message, run_time_ns(arrival.message)
        channel = self.channels.get(arrival.key)
        if channel is None:
            schema = json_schema(message.type)
            channel = foxglove.Channel(arrival.key, schema=schema, message_encoding="json")
            self.channels[arrival.key] = channel
        channel.log(to_json_values(message), log_time=log_time)
        for topic, derived in self._foxglove.messages(arrival.key, message):
            self._log(topic, derived, log_time)
        self.forwarded += 1
        self._log_time_ns = log_time
        self.resend_scenes()

    def resend_scenes(self) -> None:
        """Each scene again, once `SCENE_RESEND_S` have passed (wall time) since the last."""
        if time.monotonic() - self._scenes_sent_s < SCENE_RESEND_S:
            return
        for topic, scene in self._foxglove.scene_updates.items():
            self._log(topic, scene, self._log_time_ns)
        self._scenes_sent_s = time.monotonic()

    def _log(self, topic: str, message: FoxgloveMessage, log_time_ns: int) -> None:
        channel = self._typed.get(topic)
        if channel is None:
            channel = self._typed[topic] = _TYPED_CHANNELS[type(message)](topic)
        channel.log(message, log_time=log_time_ns)
