"""Leg odometry: the floating base's Pinocchio (q, v) from what the robot's own sensors give.

Inputs are the actuated joints' angles and speeds, the IMU frame's orientation in world R_m
and its gyro rate ω_gyro (in the IMU frame), and which foot is in stance. The stance foot s is
taken to rest at a point p_s of the world that the estimator keeps. The joints are set from the
encoders; the root joint's coordinates q_b (joint 1 of the model: a free flyer, or the planar
composite [slide x, slide z, hinge pitch] of RABBIT) solve, by Gauss–Newton from the previous
estimate,

    min ‖r(q_b)‖²    r = [ log3(R_m R_imu(q)ᵀ) ;  p_s − p_foot(q) ]          (3 + 3)
    δ = argmin ‖[J_ω,b ; J_s,b] δ − r‖    q_b ← q_b ⊕ δ

J_ω is the IMU frame's angular Jacobian, J_s the stance foot's linear one, both
LOCAL_WORLD_ALIGNED and split into base (b) and joint (j) columns. So the orientation error is
taken in world: R(q ⊕ δ) ≈ exp([J_ω δ]×) R(q), and log3(R_m Rᵀ) = R log3(Rᵀ R_m). Rows that are
structurally zero (roll and yaw of a planar base) leave the stacked system of full column rank;
it is solved by least squares (see `least_squares`). The base velocity solves the same
Jacobians' rates, the stance foot being still:

    [J_ω,b ; J_s,b] v_b = [R_m ω_gyro − J_ω,j q̇_j ; −J_s,j q̇_j]

with the Jacobians at the final q.

The stance point p_s: on the first call (or after `reset`) the base's horizontal coordinates
are those of the neutral configuration (the origin is where the robot started) and the stance
foot is at height `ground_height_m`. When the stance foot changes, the new foot's world point is
its forward kinematics at the previous estimate with its height snapped to `ground_height_m`:
the ground is taken as flat and level. The foot is a point contact: slip breaks the estimate
(it drifts), foot rotation does not.

Pure and I/O-free: it never reads a simulator.
"""

import math
from collections.abc import Mapping

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from controller.robot_model import RobotModel
from motor_models.errors import ConfigError, HilError

FloatArray = NDArray[np.float64]
_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ROOT_JOINT_ID = 1
"""The floating base is joint 1 of the Pinocchio model."""
MAX_ITERATIONS = 5
STEP_TOLERANCE = 1e-3
"""Gauss–Newton stops after a step smaller than this (tangent space of the root joint). It
converges quadratically, so such a step leaves little: on 2000 walking ticks with encoder noise
of one 16-bit code, stopping there kept q within 2e-10 of the fully converged estimate and took
one iteration on 1998 of them (a tolerance of 1e-6 took two on every tick); a robot dropping
centimetres a tick was left within 1e-8 m. Both are far below the encoders' quantization
(~4e-4 rad, ~3e-4 m at the leg's length). The Jacobians for the velocity are taken at the final
q, so the velocity is exact for that q."""
RANK_TOLERANCE = 1e-10
"""A QR factor whose smallest |R_ii| is below this times its largest counts as rank deficient."""
QUATERNION_NORM_TOLERANCE = 1e-3
"""An IMU quaternion whose norm is off 1 by more than this is rejected, not normalized."""


def rotation_from_wxyz(quaternion_wxyz: FloatArray) -> FloatArray:
    """R of the unit quaternion (w, x, y, z): v_world = R v_local."""
    w, x, y, z = (float(c) for c in quaternion_wxyz)
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


class LegOdometry:
    """Base state from joint encoders, an IMU and the stance foot; see the module docstring."""

    def __init__(
        self,
        robot: RobotModel,
        imu_frame: str,
        foot_frames: Mapping[str, str],
        ground_height_m: float,
    ) -> None:
        """`foot_frames` maps a stance name ("left") to the contact point's frame; that frame's
        origin sits at `ground_height_m` when the foot rests on flat ground."""
        model = robot.model
        self.robot = robot
        self._model = model
        self._data = model.createData()  # own workspace: robot.data stays the controller's
        self._check_joints(robot)
        root = model.joints[ROOT_JOINT_ID]
        self._base_v = slice(root.idx_v, root.idx_v + root.nv)
        self._joint_q = np.asarray(robot.actuated_q_index, dtype=np.intp)
        self._joint_v = np.asarray(robot.actuated_v_index, dtype=np.intp)
        self.n_joints = len(self._joint_q)
        self._imu_id = self._frame_id(imu_frame)
        if not foot_frames:
            raise ConfigError("leg odometry needs at least one foot frame")
        self._foot_ids = {stance: self._frame_id(frame) for stance, frame in foot_frames.items()}
        if not np.isfinite(ground_height_m):
            raise ConfigError(f"ground_height_m must be finite, got {ground_height_m}")
        self.ground_height_m = float(ground_height_m)
        self._neutral = np.asarray(pin.neutral(model), dtype=np.float64)
        self._tangent = np.zeros(model.nv)  # Gauss–Newton step, zero on the joints
        self._system = np.zeros((6, root.nv))
        self._right_side = np.zeros(6)
        self._imu_jacobian = np.zeros((6, model.nv))
        self._foot_jacobian = np.zeros((6, model.nv))
        self._q: FloatArray | None = None
        self._stance: str | None = None
        self._stance_position_in_world = np.zeros(3)
        self.iterations = 0
        """Gauss–Newton iterations of the last call (diagnostic)."""

    def _check_joints(self, robot: RobotModel) -> None:
        """Every coordinate is either the root joint's or one actuated joint's (nq = nv = 1)."""
        model = robot.model
        if model.njoints <= ROOT_JOINT_ID:
            raise ConfigError(f"{robot.description.model}: the model has no joints")
        actuated = set(robot.description.actuated_joints)
        root_name = model.names[ROOT_JOINT_ID]
        if root_name in actuated:
            raise ConfigError(
                f"joint {ROOT_JOINT_ID} ({root_name!r}) is actuated: the model has no floating "
                "base to estimate (a fixed-base model?)"
            )
        for jid in range(ROOT_JOINT_ID + 1, model.njoints):
            name, joint = model.names[jid], model.joints[jid]
            if name not in actuated:
                raise ConfigError(
                    f"joint {name!r} is neither the root joint nor actuated: leg odometry has "
                    "no measurement of it"
                )
            if joint.nq != 1 or joint.nv != 1:
                raise ConfigError(
                    f"actuated joint {name!r} has nq={joint.nq}, nv={joint.nv}; leg odometry "
                    "sets joints from one encoder angle each (nq = nv = 1)"
                )

    def _frame_id(self, name: str) -> int:
        if not self._model.existFrame(name):
            raise ConfigError(f"{self.robot.description.model}: no frame {name!r} for Pinocchio")
        return int(self._model.getFrameId(name))

    @property
    def stance(self) -> str | None:
        """Stance of the last call, None before the first (or after `reset`)."""
        return self._stance

    @property
    def stance_position_in_world(self) -> FloatArray | None:
        """p_s, the world point the stance foot is held at (m), None before the first call."""
        return None if self._q is None else self._stance_position_in_world.copy()

    def reset(self) -> None:
        """Forget the estimate and the stance point: the next call starts again at the origin."""
        self._q = None
        self._stance = None

    def estimate(
        self,
        joint_position_rad: ArrayLike,
        joint_velocity_rad_s: ArrayLike,
        imu_orientation_wxyz: ArrayLike,
        imu_angular_velocity_rad_s: ArrayLike,
        stance: str,
    ) -> tuple[FloatArray, FloatArray]:
        """(q, v) in Pinocchio coordinates; joints in the description's actuated order, IMU
        orientation in world as a unit quaternion (w, x, y, z), gyro rate in the IMU frame."""
        joint_q = _vector("joint_position_rad", joint_position_rad, self.n_joints)
        joint_v = _vector("joint_velocity_rad_s", joint_velocity_rad_s, self.n_joints)
        quaternion = _vector("imu_orientation_wxyz", imu_orientation_wxyz, 4)
        gyro = _vector("imu_angular_velocity_rad_s", imu_angular_velocity_rad_s, 3)
        foot_id = self._foot_ids.get(stance)
        if foot_id is None:
            raise HilError(f"unknown stance {stance!r} (known: {', '.join(self._foot_ids)})")
        norm = float(np.linalg.norm(quaternion))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise HilError(
                f"imu_orientation_wxyz is not a unit quaternion: norm {norm:.6g} "
                f"(tolerance {QUATERNION_NORM_TOLERANCE})"
            )
        imu_rotation = rotation_from_wxyz(quaternion / norm)

        if self._q is None:
            q = self._neutral.copy()
            q[self._joint_q] = joint_q
            q = self._solve_base(q, imu_rotation, None)  # orientation only, base at the origin
            self._stance_position_in_world = self._ground_point(q, foot_id)
        else:
            if stance != self._stance:
                self._stance_position_in_world = self._ground_point(self._q, foot_id)
            q = self._q.copy()
            q[self._joint_q] = joint_q
        q = self._solve_base(q, imu_rotation, foot_id)

        v = np.zeros(self._model.nv)
        v[self._joint_v] = joint_v
        imu_jacobian, foot_jacobian = self._imu_jacobian, self._foot_jacobian
        system, right_side = self._system, self._right_side
        system[:3] = imu_jacobian[3:, self._base_v]
        system[3:] = foot_jacobian[:3, self._base_v]
        right_side[:3] = imu_rotation @ gyro - imu_jacobian[3:, self._joint_v] @ joint_v
        right_side[3:] = -(foot_jacobian[:3, self._joint_v] @ joint_v)
        v[self._base_v] = least_squares(system, right_side)

        self._q, self._stance = q, stance
        return q.copy(), v

    def _kinematics(self, q: FloatArray, foot_id: int) -> None:
        """Placements and LOCAL_WORLD_ALIGNED Jacobians of the IMU frame and the foot at q."""
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, q)  # forward kinematics included
        pin.updateFramePlacement(model, data, self._imu_id)
        pin.updateFramePlacement(model, data, foot_id)
        self._imu_jacobian = pin.getFrameJacobian(model, data, self._imu_id, _WORLD_ALIGNED)
        self._foot_jacobian = pin.getFrameJacobian(model, data, foot_id, _WORLD_ALIGNED)

    def _solve_base(
        self, q: FloatArray, imu_rotation: FloatArray, foot_id: int | None
    ) -> FloatArray:
        """Gauss–Newton on the root joint's coordinates; `foot_id` None: orientation rows only.
        Leaves the Jacobians at the returned q in place (for the velocity)."""
        model, data = self._model, self._data
        rows = 3 if foot_id is None else 6
        system, residual, tangent = self._system[:rows], self._right_side[:rows], self._tangent
        kinematics_foot = self._imu_id if foot_id is None else foot_id
        for iteration in range(1, MAX_ITERATIONS + 1):
            self._kinematics(q, kinematics_foot)
            rotation = data.oMf[self._imu_id].rotation
            residual[:3] = rotation @ pin.log3(rotation.T @ imu_rotation)  # = log3(R_m Rᵀ)
            system[:3] = self._imu_jacobian[3:, self._base_v]
            if foot_id is not None:
                residual[3:] = self._stance_position_in_world - data.oMf[foot_id].translation
                system[3:] = self._foot_jacobian[:3, self._base_v]
            step = least_squares(system, residual)
            tangent[self._base_v] = step
            q = pin.integrate(model, q, tangent)
            self.iterations = iteration
            if math.sqrt(float(step @ step)) < STEP_TOLERANCE:
                break
        self._kinematics(q, kinematics_foot)  # the velocity needs the Jacobians at q
        return np.asarray(q, dtype=np.float64)

    def _ground_point(self, q: FloatArray, foot_id: int) -> FloatArray:
        """The foot's world position at q with its height snapped to the (flat) ground."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacement(model, data, foot_id)
        point = np.array(data.oMf[foot_id].translation, dtype=np.float64)
        point[2] = self.ground_height_m
        return point


def least_squares(system: FloatArray, right_side: FloatArray) -> FloatArray:
    """x = argmin ‖A x − b‖. LAPACK's QR solver (dgels, ~1.5 µs) when A has full column rank,
    as the odometry's systems do (np.linalg.lstsq costs ~9 µs of Python wrapping); otherwise
    np.linalg.lstsq's minimum-norm solution (the orientation-only start of a planar base)."""
    rows, columns = system.shape
    if rows >= columns:
        factor, solution, info = lapack.dgels(system, right_side)
        diagonal = [abs(d) for d in factor.diagonal().tolist()]
        if info == 0 and min(diagonal) > RANK_TOLERANCE * max(diagonal):
            result: FloatArray = solution[:columns]
            return result
    return np.asarray(np.linalg.lstsq(system, right_side, rcond=None)[0], dtype=np.float64)


def _vector(name: str, value: ArrayLike, size: int) -> FloatArray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise HilError(f"{name} is not a numeric array: {exc}") from exc
    if array.shape != (size,):
        raise HilError(f"{name} must have shape ({size},), got {array.shape}")
    if not np.isfinite(array).all():
        raise HilError(f"{name} has non-finite values {array.tolist()}")
    return array
