"""The controller's rigid-body model (Pinocchio), read from the same file MuJoCo reads.

One `compute(q, v)` per tick gives everything the controllers use, from one pass:

    M(q) v̇ + h(q, v) = B τ + Σ J_cᵀ F_c        h = C(q, v) v + g(q)

and, for each tracked frame (contact points and the IMU frame): position, rotation, the
translational and rotational Jacobians (LOCAL_WORLD_ALIGNED) and their drift terms J̇v (the
classical acceleration at v̇ = 0); plus the centre of mass, its Jacobian and drift.

Coordinates are Pinocchio's (free-flyer velocity in the base frame); `hil.rig.state_map` converts
from MuJoCo's explicitly.
"""

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from controller.robot_description import RobotDescription
from motor_models.errors import ConfigError

FloatArray = NDArray[np.float64]
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True, slots=True)
class FrameTerms:
    """One frame's kinematics, held as three fresh arrays; the named parts are views of them."""

    pose: FloatArray
    """World placement as a homogeneous transform (4, 4)."""
    jacobian: FloatArray
    """[linear; angular] velocity in world = J v, (6, nv)."""
    drift: FloatArray
    """[linear; angular] J̇ v (classical acceleration at v̇ = 0), (6,)."""

    @property
    def position(self) -> FloatArray:
        """Position in world (3,)."""
        return self.pose[:3, 3]

    @property
    def rotation(self) -> FloatArray:
        """Orientation in world (3, 3)."""
        return self.pose[:3, :3]

    @property
    def linear_jacobian(self) -> FloatArray:
        """d(position)/dt = J v, (3, nv)."""
        return self.jacobian[:3]

    @property
    def angular_jacobian(self) -> FloatArray:
        """World angular velocity = J v, (3, nv)."""
        return self.jacobian[3:]

    @property
    def linear_drift(self) -> FloatArray:
        """J̇ v of the position (3,)."""
        return self.drift[:3]

    @property
    def angular_drift(self) -> FloatArray:
        """J̇ v of the angular velocity (3,)."""
        return self.drift[3:]


@dataclass(frozen=True, slots=True)
class ModelTerms:
    q: FloatArray
    v: FloatArray
    mass_matrix: FloatArray
    """M(q), symmetric (nv, nv)."""
    bias: FloatArray
    """h(q, v) = C v + g, (nv,)."""
    actuation: FloatArray
    """B, (nv, nu): generalized force of each actuator's unit torque."""
    frames: dict[str, FrameTerms]
    com_position: FloatArray
    com_jacobian: FloatArray
    com_drift: FloatArray


def build_pinocchio_model(description: RobotDescription) -> pin.Model:
    """MJCF through Pinocchio's MJCF reader; URDF with a free-flyer root when asked."""
    path = str(description.model)
    try:
        if description.model_format == "urdf":
            if description.add_free_flyer:
                return pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
            return pin.buildModelFromUrdf(path)
        return pin.buildModelFromMJCF(path)
    except (RuntimeError, ValueError) as exc:
        raise ConfigError(f"{path}: Pinocchio cannot read the model: {exc}") from exc


class RobotModel:
    """Per-tick dynamics and kinematics of one robot."""

    def __init__(self, description: RobotDescription, fix_base: bool = False) -> None:
        """`fix_base` locks the root joint at its neutral configuration: the robot hung by its
        base from a fixed support (tests, gantry experiments)."""
        self.description = description
        self.model = build_pinocchio_model(description)
        if fix_base:
            self.model = pin.buildReducedModel(self.model, [1], pin.neutral(self.model))
        self.data = self.model.createData()
        self.nq, self.nv = self.model.nq, self.model.nv
        self.actuated_v_index = np.array(
            [self._joint_v_index(name) for name in description.actuated_joints]
        )
        self.actuated_q_index = np.array(
            [self.model.joints[self.model.getJointId(n)].idx_q for n in description.actuated_joints]
        )
        self.actuation = np.zeros((self.nv, len(description.actuated_joints)))
        self.actuation[self.actuated_v_index, np.arange(len(description.actuated_joints))] = 1.0
        tracked = [*description.contact_points, description.imu_frame]
        self.frame_ids = {name: self._frame_id(name) for name in dict.fromkeys(tracked)}
        self.total_mass_kg = float(pin.computeTotalMass(self.model))
        self._zero_v = np.zeros(self.nv)
        lower_row, lower_col = np.tril_indices(self.nv, -1)
        self._lower_flat = lower_row * self.nv + lower_col
        self._upper_flat = lower_col * self.nv + lower_row

    @property
    def nu(self) -> int:
        return int(self.actuation.shape[1])

    def _joint_v_index(self, name: str) -> int:
        if not self.model.existJointName(name):
            raise ConfigError(
                f"{self.description.model}: no joint {name!r} "
                f"(joints: {', '.join(list(self.model.names)[1:])})"
            )
        joint = self.model.joints[self.model.getJointId(name)]
        if joint.nv != 1:
            raise ConfigError(f"actuated joint {name!r} has {joint.nv} DoF; expected 1")
        return int(joint.idx_v)

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ConfigError(f"{self.description.model}: no frame {name!r} for Pinocchio")
        return int(self.model.getFrameId(name))

    def neutral(self) -> FloatArray:
        return np.asarray(pin.neutral(self.model), dtype=np.float64)

    def compute(self, q: FloatArray, v: FloatArray) -> ModelTerms:
        """All per-tick terms at (q, v). Every array is fresh (Pinocchio's data is reused by the
        next call); reading Pinocchio through few calls keeps this near 17 µs for the walker."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        com = pin.centerOfMass(model, data, q, v, self._zero_v)  # 2nd order, v̇ = 0: acom = J̇v
        mass_matrix = data.M.copy()  # Pinocchio fills the upper triangle only
        flat = mass_matrix.reshape(-1)
        flat[self._lower_flat] = flat[self._upper_flat]
        frames = {name: self._frame_terms(fid) for name, fid in self.frame_ids.items()}
        return ModelTerms(
            q=q.copy(),
            v=v.copy(),
            mass_matrix=mass_matrix,
            bias=data.nle.copy(),
            actuation=self.actuation,
            frames=frames,
            com_position=com.copy(),
            com_jacobian=data.Jcom.copy(),
            com_drift=data.acom[0].copy(),
        )

    def _frame_terms(self, frame_id: int) -> FrameTerms:
        model, data = self.model, self.data
        acceleration = pin.getFrameClassicalAcceleration(model, data, frame_id, _WORLD_ALIGNED)
        return FrameTerms(
            pose=pin.updateFramePlacement(model, data, frame_id).homogeneous,  # a new array
            jacobian=pin.getFrameJacobian(model, data, frame_id, _WORLD_ALIGNED),  # likewise
            drift=acceleration.vector.copy(),  # a view into `acceleration` otherwise
        )
