"""The robot in Foxglove's 3D panel: its bodies as frames, its geoms as shapes.

A configuration q (the robot model's, Pinocchio's coordinates, as the telemetry carries it) is
placed in MuJoCo's coordinates (`StateMap`) and MuJoCo's forward kinematics (`mj_kinematics`)
gives each body's pose in world, `xpos` and `xquat`: one `foxglove.FrameTransform` a body,
`world` → `<frames>/<body>` (`frames`: `truth` or `estimate`). The shapes are a
`foxglove.SceneUpdate`, one entity a body, frame-locked to that body's frame, its primitives
the body's geoms at their pose in the body: sphere, ellipsoid, box, cylinder, capsule (a
cylinder between two spheres: Foxglove has no capsule) and mesh (its triangles). The model is
compiled from the robot description, as the plant compiles it.
"""

import mujoco
import numpy as np
from foxglove import messages as fm
from numpy.typing import NDArray

from controller.robot_description import RobotDescription
from controller.robot_model import build_pinocchio_model
from hil.rig.mujoco_model import build_mujoco_model
from hil.rig.state_map import StateMap
from hil.telemetry.foxglove_log import foxglove_time

FloatArray = NDArray[np.float64]
WORLD_FRAME = "world"
Rgba = tuple[float, float, float, float]


def _vector(xyz: FloatArray) -> fm.Vector3:
    return fm.Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))


def _quaternion(wxyz: FloatArray) -> fm.Quaternion:
    """MuJoCo's (w, x, y, z) as Foxglove's quaternion."""
    return fm.Quaternion(x=float(wxyz[1]), y=float(wxyz[2]), z=float(wxyz[3]), w=float(wxyz[0]))


def _pose(position: FloatArray, wxyz: FloatArray) -> fm.Pose:
    return fm.Pose(position=_vector(position), orientation=_quaternion(wxyz))


class RobotScene:
    """One robot's MuJoCo model: configurations to body frames, geoms to shapes."""

    def __init__(self, description: RobotDescription) -> None:
        self.model = build_mujoco_model(description)
        self._data = mujoco.MjData(self.model)
        self._state_map = StateMap(self.model, build_pinocchio_model(description))
        self.bodies = {
            body: mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"
            for body in range(1, self.model.nbody)  # the world body (0) holds only the ground
        }

    def transforms(self, q: FloatArray, frames: str, time_ns: int) -> fm.FrameTransforms:
        """Each body's pose in world at configuration `q`, as `world` → `<frames>/<body>`."""
        data = self._data
        data.qpos[:] = self._state_map.to_mujoco_qpos(np.asarray(q, dtype=np.float64))
        mujoco.mj_kinematics(self.model, data)
        stamp = foxglove_time(time_ns)
        return fm.FrameTransforms(
            transforms=[
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id=WORLD_FRAME,
                    child_frame_id=f"{frames}/{name}",
                    translation=_vector(data.xpos[body]),
                    rotation=_quaternion(data.xquat[body]),
                )
                for body, name in self.bodies.items()
            ]
        )

    def scene_update(self, frames: str, rgba: Rgba | None, time_ns: int) -> fm.SceneUpdate:
        """One entity a body (id and frame `<frames>/<body>`, frame-locked: it moves with its
        frame), in `rgba`, or each geom's own colour when None."""
        stamp = foxglove_time(time_ns)
        entities = []
        for body, name in self.bodies.items():
            shapes = _Shapes()
            for geom in np.flatnonzero(self.model.geom_bodyid == body):
                shapes.add(self.model, int(geom), rgba)
            entities.append(
                fm.SceneEntity(
                    timestamp=stamp,
                    frame_id=f"{frames}/{name}",
                    id=f"{frames}/{name}",
                    frame_locked=True,
                    cubes=shapes.cubes,
                    spheres=shapes.spheres,
                    cylinders=shapes.cylinders,
                    triangles=shapes.triangles,
                )
            )
        return fm.SceneUpdate(entities=entities)


class _Shapes:
    """A body's geoms as Foxglove primitives (sizes are full extents: twice MuJoCo's half
    sizes and radii)."""

    def __init__(self) -> None:
        self.cubes: list[fm.CubePrimitive] = []
        self.spheres: list[fm.SpherePrimitive] = []
        self.cylinders: list[fm.CylinderPrimitive] = []
        self.triangles: list[fm.TriangleListPrimitive] = []

    def add(self, model: mujoco.MjModel, geom: int, rgba: Rgba | None) -> None:
        kind, size = int(model.geom_type[geom]), model.geom_size[geom]
        position, wxyz = model.geom_pos[geom], model.geom_quat[geom]
        pose = _pose(position, wxyz)
        r, g, b, a = rgba if rgba is not None else model.geom_rgba[geom]
        color = fm.Color(r=float(r), g=float(g), b=float(b), a=float(a))
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            self.spheres.append(
                fm.SpherePrimitive(pose=pose, size=_vector(2 * size[[0, 0, 0]]), color=color)
            )
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            self.spheres.append(fm.SpherePrimitive(pose=pose, size=_vector(2 * size), color=color))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            self.cubes.append(fm.CubePrimitive(pose=pose, size=_vector(2 * size), color=color))
        elif kind in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
            extent = 2 * size[[0, 0, 1]]  # radius, radius, half length; along the geom's z
            self.cylinders.append(
                fm.CylinderPrimitive(pose=pose, size=_vector(extent), color=color)
            )
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                axis = np.empty(3)
                mujoco.mju_rotVecQuat(axis, np.array([0.0, 0.0, size[1]]), wxyz)
                ball = _vector(2 * size[[0, 0, 0]])
                for end in (position + axis, position - axis):
                    self.spheres.append(
                        fm.SpherePrimitive(pose=_pose(end, wxyz), size=ball, color=color)
                    )
        elif kind == mujoco.mjtGeom.mjGEOM_MESH:
            mesh = int(model.geom_dataid[geom])
            vertices = slice(
                model.mesh_vertadr[mesh], model.mesh_vertadr[mesh] + model.mesh_vertnum[mesh]
            )
            faces = slice(
                model.mesh_faceadr[mesh], model.mesh_faceadr[mesh] + model.mesh_facenum[mesh]
            )
            points = [
                fm.Point3(x=float(x), y=float(y), z=float(z))
                for x, y, z in model.mesh_vert[vertices]
            ]
            self.triangles.append(
                fm.TriangleListPrimitive(
                    pose=pose,
                    points=points,
                    color=color,
                    indices=model.mesh_face[faces].ravel().tolist(),
                )
            )
        # planes, height fields and SDFs: the world's, not a robot body's; not drawn
