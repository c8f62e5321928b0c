"""The Foxglove channels derived from the telemetry, the same in a recording (`record`) and in
the live view (`hil telemetry live`), each a Foxglove standard message (foxglove-sdk's types):

    <events key>/foxglove.Log                    each event (`foxglove_log`): the Log panel
    <configuration key>/foxglove.FrameTransforms each message: its bodies' frames in world
    <configuration key>/foxglove.SceneUpdate     with the key's first message: the robot's shapes

The configuration keys are the rig's ground truth (frames `truth/<body>`, the geoms' own
colours) and the controller's estimate (frames `estimate/<body>`, translucent blue), so the 3D
panel draws both robots (`foxglove_scene`). The robot is the one the nodes' info describes
(`description`); without it (no node answered, or one that does not say) there are no 3D
channels, and a warning says so.
"""

import json
import logging
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from foxglove import messages as fm

from controller.robot_description import RobotDescription
from hil.errors import HilError
from hil.telemetry.foxglove_log import LOG_TOPIC_SUFFIX, event_log, run_time_ns
from hil.telemetry.schema import ESTIMATE, EVENTS, TRUE_CONFIGURATION, Telemetry
from motor_models.config_io import validate

if TYPE_CHECKING:  # MuJoCo loads once a robot is drawn: `hil controller` imports this module
    from hil.telemetry.foxglove_scene import Rgba, RobotScene

logger = logging.getLogger(__name__)

FoxgloveMessage = fm.Log | fm.FrameTransforms | fm.SceneUpdate
TRANSFORMS_SUFFIX = "/foxglove.FrameTransforms"
SCENE_SUFFIX = "/foxglove.SceneUpdate"
ESTIMATE_RGBA: "Rgba" = (0.25, 0.55, 1.0, 0.5)
FRAMES: "dict[int, tuple[str, Rgba | None]]" = {
    TRUE_CONFIGURATION.type_id: ("truth", None),
    ESTIMATE.type_id: ("estimate", ESTIMATE_RGBA),
}
"""A configuration type's frame prefix and colour (None: each geom's own)."""


def description_in(run_info: Mapping[str, str]) -> RobotDescription | None:
    """The robot description one of the nodes' info answers holds (paths as on its host)."""
    for text in run_info.values():
        data: Any = json.loads(text).get("description")
        if data is not None:
            return validate(RobotDescription, data, "the nodes' info: description")
    return None


class FoxgloveChannels:
    def __init__(self) -> None:
        self.scene: RobotScene | None = None
        self.description: RobotDescription | None = None
        self.scene_updates: dict[str, fm.SceneUpdate] = {}
        """Each configuration key's scene, by topic (the live view sends them again)."""

    def use_run_info(self, run_info: Mapping[str, str]) -> None:
        """Compile the robot the nodes' info describes: from now on, the 3D channels. A robot
        that cannot be had here (a model file not on this host) is a warning, never the end of
        a recording."""
        from hil.telemetry.foxglove_scene import RobotScene

        try:
            self.description = description_in(run_info)
            if self.description is None:
                logger.warning("the nodes' info names no robot description: no 3D channels")
                return
            self.scene = RobotScene(self.description)
        except HilError as exc:
            logger.warning("no 3D channels: %s", exc)
            self.description = None
            return
        logger.info("3D channels for %s (%s)", self.description.name, self.description.model)

    def messages(self, key: str, message: Telemetry) -> list[tuple[str, FoxgloveMessage]]:
        """The Foxglove messages of one telemetry message, each with its topic."""
        if message.type is EVENTS:
            return [(key + LOG_TOPIC_SUFFIX, event_log(message, key))]
        view = FRAMES.get(message.type.type_id)
        if view is None or self.scene is None:
            return []
        frames, rgba = view
        time_ns = run_time_ns(message)
        out: list[tuple[str, FoxgloveMessage]] = []
        scene_topic = key + SCENE_SUFFIX
        if scene_topic not in self.scene_updates:
            scene = self.scene.scene_update(frames, rgba, time_ns)
            self.scene_updates[scene_topic] = scene
            out.append((scene_topic, scene))
        q = message.values["q"]
        out.append((key + TRANSFORMS_SUFFIX, self.scene.transforms(q, frames, time_ns)))
        return out
