"""The MuJoCo plant: applies joint torques, steps, and measures what a real robot measures.

`measure()` returns only what sensors on a robot give (joint angles and speeds at the motors,
IMU orientation and rate, foot contact switches); `ground_truth()` returns the base pose and
velocity and the contact forces, for evaluation only: the controller never sees it.

The harness is a gantry: a stiff spring-damper on the base body holding the pose it had when
`hold()` was called (as real bipeds are started), until `release()`.
"""

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from controller.robot_description import RobotDescription
from controller.robot_model import build_pinocchio_model
from hil.rig.mujoco_model import build_mujoco_model
from hil.rig.state_map import StateMap
from motor_models.errors import ConfigError, HilError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Measurements:
    """What the robot's own sensors read at `time_s`."""

    time_s: float
    joint_position_rad: FloatArray
    """Actuated joints, in the description's order (at the joint, before the wiring's sign)."""
    joint_velocity_rad_s: FloatArray
    imu_orientation_wxyz: FloatArray
    """IMU frame orientation in world, unit quaternion (w, x, y, z)."""
    imu_angular_velocity_rad_s: FloatArray
    """Gyro: angular velocity in the IMU frame."""
    foot_contact: NDArray[np.bool_]
    """One switch per contact point."""


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """Simulator-only state, for evaluation."""

    time_s: float
    q: FloatArray
    """Configuration in the controller's (Pinocchio) coordinates."""
    v: FloatArray
    base_position_m: FloatArray
    contact_force_world_n: FloatArray
    """(n_contacts, 3): total force the ground exerts on each contact point."""


@dataclass(frozen=True, slots=True)
class Harness:
    """Gantry gains: spring and damper on base position and orientation (by default the
    description's `gantry`)."""

    stiffness_n_per_m: float = 2.0e4
    damping_n_s_per_m: float = 2.0e3
    stiffness_nm_per_rad: float = 2.0e3
    damping_nm_s_per_rad: float = 2.0e2


@dataclass(slots=True)
class _Push:
    body_id: int
    force_world_n: FloatArray
    until_s: float


class Plant:
    """One robot in MuJoCo."""

    def __init__(
        self,
        description: RobotDescription,
        timestep_s: float = 0.001,
        harness: Harness | None = None,
    ) -> None:
        if not 0.0 < timestep_s <= 0.01:
            raise ConfigError(f"plant timestep_s must be in (0, 0.01], got {timestep_s}")
        self.description = description
        self.model = build_mujoco_model(description)
        self.model.opt.timestep = timestep_s
        self.data = mujoco.MjData(self.model)
        self.state_map = StateMap(self.model, build_pinocchio_model(description))
        self.harness = harness or Harness(**description.gantry.model_dump())
        m = self.model
        self._actuator_ids = np.array(
            [self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, j) for j in description.actuated_joints]
        )
        joint_ids = [int(m.actuator_trnid[a, 0]) for a in self._actuator_ids]
        self._joint_qadr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._joint_vadr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        self._imu = self._site_or_body(description.imu_frame)
        self._contact_geoms = [self._geoms_of(name) for name in description.contact_points]
        root_joint = 0
        self._base_body = int(m.jnt_bodyid[root_joint])
        self._pushes: list[_Push] = []
        self._hold_pose: tuple[FloatArray, FloatArray] | None = None
        self.data.qpos[:] = m.qpos0
        mujoco.mj_forward(m, self.data)

    # --- lookup helpers ----------------------------------------------------------------------
    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        ident = mujoco.mj_name2id(self.model, kind, name)
        if ident < 0:
            raise ConfigError(
                f"{self.description.model}: no {kind.name[6:].lower()} named {name!r}"
            )
        return int(ident)

    def _site_or_body(self, name: str) -> tuple[mujoco.mjtObj, int]:
        site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, name)
        if site >= 0:
            return mujoco.mjtObj.mjOBJ_SITE, int(site)
        return mujoco.mjtObj.mjOBJ_BODY, self._id(mujoco.mjtObj.mjOBJ_BODY, name)

    def _geoms_of(self, contact_point: str) -> frozenset[int]:
        names = self.description.contact_geoms.get(contact_point)
        if names is not None:
            return frozenset(self._id(mujoco.mjtObj.mjOBJ_GEOM, g) for g in names)
        kind, ident = self._site_or_body(contact_point)
        body = self.model.site_bodyid[ident] if kind == mujoco.mjtObj.mjOBJ_SITE else ident
        return frozenset(int(g) for g in np.flatnonzero(self.model.geom_bodyid == body))

    # --- state -------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def n_joints(self) -> int:
        return len(self._actuator_ids)

    def set_state(self, qpos: ArrayLike, qvel: ArrayLike | None = None) -> None:
        """Set MuJoCo's (qpos, qvel) and recompute derived quantities."""
        self.data.qpos[:] = np.asarray(qpos, dtype=np.float64)
        self.data.qvel[:] = 0.0 if qvel is None else np.asarray(qvel, dtype=np.float64)
        mujoco.mj_forward(self.model, self.data)

    def set_joint_positions(self, joint_position_rad: ArrayLike) -> None:
        """Place the actuated joints (the base is left where it is)."""
        qpos = self.data.qpos.copy()
        qpos[self._joint_qadr] = np.asarray(joint_position_rad, dtype=np.float64)
        self.set_state(qpos, self.data.qvel)

    def apply_torques(self, tau_nm: ArrayLike) -> None:
        """Joint torques held until the next call (zero-order hold)."""
        tau = np.asarray(tau_nm, dtype=np.float64)
        if tau.shape != (self.n_joints,):
            raise HilError(f"expected {self.n_joints} torques, got shape {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise HilError(f"non-finite torque command {tau.tolist()}")
        self.data.ctrl[self._actuator_ids] = tau

    def hold(self) -> None:
        """Attach the harness at the base's current pose."""
        body = self._base_body
        self._hold_pose = (self.data.xpos[body].copy(), self.data.xquat[body].copy())

    def release(self) -> None:
        self._hold_pose = None

    @property
    def held(self) -> bool:
        return self._hold_pose is not None

    def push(self, body: str | None, force_world_n: ArrayLike, duration_s: float) -> None:
        """Apply a constant world-frame force at a body's centre of mass (None: the base's) for
        `duration_s`."""
        body_id = self._base_body if body is None else self._id(mujoco.mjtObj.mjOBJ_BODY, body)
        force = np.asarray(force_world_n, dtype=np.float64).reshape(3)
        self._pushes.append(_Push(body_id, force, self.time_s + duration_s))

    def step(self, n_steps: int = 1) -> None:
        """Integrate, then recompute the derived quantities at the new state: after `mj_step`
        MuJoCo's kinematics, contacts and sensors still describe the state before integration,
        which would put the IMU and contact switches one step behind the joint encoders."""
        for _ in range(n_steps):
            self._external_forces()
            mujoco.mj_step(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def _external_forces(self) -> None:
        xfrc = self.data.xfrc_applied
        xfrc[:] = 0.0
        now = self.time_s
        self._pushes = [p for p in self._pushes if p.until_s > now]
        for p in self._pushes:
            xfrc[p.body_id, :3] += p.force_world_n
        if self._hold_pose is not None:
            xfrc[self._base_body] += self._harness_wrench()

    def _harness_wrench(self) -> FloatArray:
        assert self._hold_pose is not None
        h, body, d = self.harness, self._base_body, self.data
        position0, quat0 = self._hold_pose
        velocity = np.empty(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
        error = np.empty(3)
        mujoco.mju_subQuat(error, quat0, d.xquat[body])  # rotation from current to held, in body
        rotation = d.xmat[body].reshape(3, 3)
        force = (
            h.stiffness_n_per_m * (position0 - d.xpos[body]) - h.damping_n_s_per_m * velocity[3:]
        )
        torque = h.stiffness_nm_per_rad * (rotation @ error) - h.damping_nm_s_per_rad * velocity[:3]
        return np.concatenate([force, torque])

    # --- sensors -----------------------------------------------------------------------------
    def measure(self) -> Measurements:
        d = self.data
        kind, ident = self._imu
        rotation = (d.site_xmat if kind == mujoco.mjtObj.mjOBJ_SITE else d.xmat)[ident]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, rotation)
        velocity = np.empty(6)
        # a body's frame for velocities is XBODY (its frame); BODY would be its inertial frame
        frame_kind = mujoco.mjtObj.mjOBJ_XBODY if kind == mujoco.mjtObj.mjOBJ_BODY else kind
        mujoco.mj_objectVelocity(self.model, d, frame_kind, ident, velocity, 1)
        return Measurements(
            time_s=self.time_s,
            joint_position_rad=d.qpos[self._joint_qadr].copy(),
            joint_velocity_rad_s=d.qvel[self._joint_vadr].copy(),
            imu_orientation_wxyz=quat,
            imu_angular_velocity_rad_s=velocity[:3].copy(),
            foot_contact=np.linalg.norm(self.contact_forces_world_n(), axis=1) > 0.0,
        )

    def contact_forces_world_n(self) -> FloatArray:
        """Ground-on-foot force of each contact point, summed over its active contacts."""
        d = self.data
        forces = np.zeros((len(self._contact_geoms), 3))
        local = np.empty(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            geom1, geom2 = int(contact.geom[0]), int(contact.geom[1])
            for k, geoms in enumerate(self._contact_geoms):
                if geom1 in geoms or geom2 in geoms:
                    mujoco.mj_contactForce(self.model, d, i, local)
                    frame = contact.frame.reshape(3, 3)
                    world = frame.T @ local[:3]  # force of geom1 on geom2, in world
                    forces[k] += world if geom2 in geoms else -world
        return forces

    def non_foot_contacts(self) -> list[str]:
        """Names of geoms other than the feet's that are in contact (a fall, for a walker)."""
        feet = frozenset().union(*self._contact_geoms)
        names = set()
        for i in range(self.data.ncon):
            for geom in (int(g) for g in self.data.contact[i].geom):
                if geom not in feet and self.model.geom_bodyid[geom] != 0:
                    names.add(self.model.geom(geom).name or f"geom {geom}")
        return sorted(names)

    @property
    def base_position_m(self) -> FloatArray:
        """The base body's origin in world (ground truth; a view, copy to keep)."""
        position: FloatArray = self.data.xpos[self._base_body]
        return position

    def contact_point_position(self, name: str) -> FloatArray:
        """A contact point's (site or body) position in world (ground truth; a copy)."""
        kind, ident = self._site_or_body(name)
        table = self.data.site_xpos if kind == mujoco.mjtObj.mjOBJ_SITE else self.data.xpos
        position: FloatArray = table[ident].copy()
        return position

    @property
    def com_position_m(self) -> FloatArray:
        """The whole robot's centre of mass in world (ground truth; a view, copy to keep)."""
        com: FloatArray = self.data.subtree_com[0]
        return com

    @property
    def configuration_q(self) -> FloatArray:
        """The configuration in the controller's (Pinocchio) coordinates (ground truth)."""
        return self.state_map.to_pinocchio_q(self.data.qpos)

    def ground_truth(self) -> GroundTruth:
        q, v = self.state_map.to_pinocchio(self.data.qpos, self.data.qvel)
        return GroundTruth(
            time_s=self.time_s,
            q=q,
            v=v,
            base_position_m=self.base_position_m.copy(),
            contact_force_world_n=self.contact_forces_world_n(),
        )
