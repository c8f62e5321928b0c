"""Explicit map between MuJoCo's and Pinocchio's coordinates of the same robot.

Joints are matched by name, never by position. Pinocchio's MJCF reader merges the joints of one
body (slide x, slide z, hinge pitch) into a composite joint named `Composite_<first joint>`;
those are matched, in order, to that MuJoCo body's joints. A MuJoCo free joint matches
Pinocchio's free flyer of the same name, with the two conventions converted:

    MuJoCo    q = [p, (w, x, y, z)]   v = [ṗ in world, ω in body]
    Pinocchio q = [p, (x, y, z, w)]   v = [Rᵀ ṗ (body), ω in body]

so v_mj = V(q) v_pin with V = blockdiag(R, I, 1, ...) (up to the index permutation).
"""

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from motor_models.errors import ConfigError

FloatArray = NDArray[np.float64]
_COMPOSITE_PREFIX = "Composite_"


@dataclass(frozen=True, slots=True)
class _FreeBlock:
    mj_q: int
    mj_v: int
    pin_q: int
    pin_v: int


def _quat_to_rotation(wxyz: FloatArray) -> FloatArray:
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, wxyz)
    return rotation.reshape(3, 3)


class StateMap:
    """Converts MuJoCo (qpos, qvel) to Pinocchio (q, v) and back."""

    def __init__(self, mj_model: mujoco.MjModel, pin_model: pin.Model) -> None:
        if (mj_model.nq, mj_model.nv) != (pin_model.nq, pin_model.nv):
            raise ConfigError(
                f"MuJoCo (nq {mj_model.nq}, nv {mj_model.nv}) and Pinocchio "
                f"(nq {pin_model.nq}, nv {pin_model.nv}) read different robots"
            )
        self.nq, self.nv = mj_model.nq, mj_model.nv
        scalar_q: list[tuple[int, int]] = []
        scalar_v: list[tuple[int, int]] = []
        self._free: list[_FreeBlock] = []
        for jid in range(1, pin_model.njoints):
            name, joint = pin_model.names[jid], pin_model.joints[jid]
            if name.startswith(_COMPOSITE_PREFIX):
                mj_joints = self._body_joints(mj_model, name.removeprefix(_COMPOSITE_PREFIX))
                if len(mj_joints) != joint.nq or joint.nq != joint.nv:
                    raise ConfigError(f"composite joint {name} does not match MuJoCo's joints")
                for k, mj_id in enumerate(mj_joints):
                    scalar_q.append((int(mj_model.jnt_qposadr[mj_id]), joint.idx_q + k))
                    scalar_v.append((int(mj_model.jnt_dofadr[mj_id]), joint.idx_v + k))
                continue
            mj_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise ConfigError(f"Pinocchio joint {name!r} has no MuJoCo joint of that name")
            qadr, vadr = int(mj_model.jnt_qposadr[mj_id]), int(mj_model.jnt_dofadr[mj_id])
            if mj_model.jnt_type[mj_id] == mujoco.mjtJoint.mjJNT_FREE:
                if (joint.nq, joint.nv) != (7, 6):
                    raise ConfigError(
                        f"MuJoCo free joint {name!r} is not a free flyer in Pinocchio"
                    )
                self._free.append(_FreeBlock(qadr, vadr, joint.idx_q, joint.idx_v))
            elif joint.nq == joint.nv == 1:
                scalar_q.append((qadr, joint.idx_q))
                scalar_v.append((vadr, joint.idx_v))
            else:
                raise ConfigError(f"joint {name!r}: unsupported joint type pairing")
        self._mj_q, self._pin_q = (np.array(a, dtype=int) for a in zip(*scalar_q, strict=True))
        self._mj_v, self._pin_v = (np.array(a, dtype=int) for a in zip(*scalar_v, strict=True))
        mapped_v = len(scalar_v) + 6 * len(self._free)
        if mapped_v != self.nv:
            raise ConfigError(f"mapped {mapped_v} of {self.nv} velocity coordinates")

    @staticmethod
    def _body_joints(mj_model: mujoco.MjModel, first_joint: str) -> list[int]:
        first = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, first_joint)
        if first < 0:
            raise ConfigError(f"composite joint starts at {first_joint!r}, unknown to MuJoCo")
        body = mj_model.jnt_bodyid[first]
        return [j for j in range(mj_model.njnt) if mj_model.jnt_bodyid[j] == body]

    def to_pinocchio(self, qpos: FloatArray, qvel: FloatArray) -> tuple[FloatArray, FloatArray]:
        q = self.to_pinocchio_q(qpos)
        v = np.empty(self.nv)
        v[self._pin_v] = qvel[self._mj_v]
        for b in self._free:
            rotation = _quat_to_rotation(qpos[b.mj_q + 3 : b.mj_q + 7])
            v[b.pin_v : b.pin_v + 3] = rotation.T @ qvel[b.mj_v : b.mj_v + 3]
            v[b.pin_v + 3 : b.pin_v + 6] = qvel[b.mj_v + 3 : b.mj_v + 6]
        return q, v

    def to_pinocchio_q(self, qpos: FloatArray) -> FloatArray:
        q = np.empty(self.nq)
        q[self._pin_q] = qpos[self._mj_q]
        for b in self._free:
            wxyz = qpos[b.mj_q + 3 : b.mj_q + 7]
            q[b.pin_q : b.pin_q + 3] = qpos[b.mj_q : b.mj_q + 3]
            q[b.pin_q + 3 : b.pin_q + 6] = wxyz[1:]
            q[b.pin_q + 6] = wxyz[0]
        return q

    def to_mujoco_qpos(self, q: FloatArray) -> FloatArray:
        """The inverse of `to_pinocchio_q`: a configuration the controller's side gives (its
        estimate, telemetry) placed in MuJoCo's coordinates, for MuJoCo's kinematics."""
        qpos = np.empty(self.nq)
        qpos[self._mj_q] = q[self._pin_q]
        for b in self._free:
            qpos[b.mj_q : b.mj_q + 3] = q[b.pin_q : b.pin_q + 3]
            qpos[b.mj_q + 3] = q[b.pin_q + 6]
            qpos[b.mj_q + 4 : b.mj_q + 7] = q[b.pin_q + 3 : b.pin_q + 6]
        return qpos

    def velocity_map(self, qpos: FloatArray) -> FloatArray:
        """V(q) with v_mj = V v_pin, (nv, nv)."""
        matrix = np.zeros((self.nv, self.nv))
        matrix[self._mj_v, self._pin_v] = 1.0
        for b in self._free:
            rotation = _quat_to_rotation(qpos[b.mj_q + 3 : b.mj_q + 7])
            matrix[b.mj_v : b.mj_v + 3, b.pin_v : b.pin_v + 3] = rotation
            for k in range(3):
                matrix[b.mj_v + 3 + k, b.pin_v + 3 + k] = 1.0
        return matrix

    def velocity_map_drift(self, qpos: FloatArray, v_pin: FloatArray) -> FloatArray:
        """V̇ v_pin: for a free block, Ṙ v_body = R (ω × v_body); zero elsewhere."""
        drift = np.zeros(self.nv)
        for b in self._free:
            rotation = _quat_to_rotation(qpos[b.mj_q + 3 : b.mj_q + 7])
            linear, angular = v_pin[b.pin_v : b.pin_v + 3], v_pin[b.pin_v + 3 : b.pin_v + 6]
            drift[b.mj_v : b.mj_v + 3] = rotation @ np.cross(angular, linear)
        return drift
