"""The one place that converts between MuJoCo and Pinocchio coordinates.

MuJoCo (the physics) and Pinocchio (the control model) load the same MJCF file but differ in:
  * free joint pose: MuJoCo stores the body's world pose (quaternion w-first); Pinocchio stores it
    relative to the body's XML placement (quaternion x-y-z-w);
  * free joint velocity: MuJoCo linear part in the world frame, angular part in the body frame;
    Pinocchio both in the body (base) frame: ``v_pin = T v_mj``, ``T = blkdiag(R_b^T, I)``;
  * hinge/slide positions: MuJoCo's qpos includes the joint ``ref``; Pinocchio's zero is the XML
    configuration: ``q_pin = qpos - qpos0``.
Generalized forces map with the transpose, ``f_mj = T^T f_pin``, and ``M_mj = T^T M_pin T``.
Accelerations pick up ``dT/dt v_mj = [-omega x v_lin_local; 0]`` on the free-joint linear rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class FreeJoint:
    """A free joint's addresses: qpos/q start (7 wide) and dof start (6 wide); XML placement."""

    qadr: int
    vadr: int
    placement: pin.SE3


class StateBridge:
    """Converts states, velocities, accelerations and forces between MuJoCo and Pinocchio."""

    def __init__(self, pin_model: pin.Model, mj_model: mujoco.MjModel):
        if pin_model.nq != mj_model.nq or pin_model.nv != mj_model.nv:
            raise ValueError(
                f"Pinocchio (nq={pin_model.nq}, nv={pin_model.nv}) and MuJoCo (nq={mj_model.nq}, "
                f"nv={mj_model.nv}) disagree on the model size"
            )
        self.qpos0 = mj_model.qpos0.copy()
        self.nv = pin_model.nv
        self.free: list[FreeJoint] = []
        for jid in range(1, pin_model.njoints):
            joint = pin_model.joints[jid]
            if joint.shortname() == "JointModelFreeFlyer":
                self.free.append(FreeJoint(joint.idx_q, joint.idx_v, pin_model.jointPlacements[jid]))
        mj_free = [j for j in range(mj_model.njnt) if mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if len(mj_free) != len(self.free) or any(
            mj_model.jnt_qposadr[j] != f.qadr or mj_model.jnt_dofadr[j] != f.vadr for j, f in zip(mj_free, self.free)
        ):
            raise ValueError("free joints are not at the same addresses in Pinocchio and MuJoCo")
        self._scalar_q = np.ones(pin_model.nq, dtype=bool)
        for f in self.free:
            self._scalar_q[f.qadr : f.qadr + 7] = False

    # ---- positions ---------------------------------------------------------------------------
    def q_from_qpos(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio configuration from MuJoCo qpos."""
        q = np.array(qpos, dtype=float)
        q[self._scalar_q] -= self.qpos0[self._scalar_q]
        for f in self.free:
            world = pin.SE3(pin.Quaternion(*qpos[f.qadr + 3 : f.qadr + 7]).normalized().matrix(), qpos[f.qadr : f.qadr + 3])
            q[f.qadr : f.qadr + 7] = pin.SE3ToXYZQUAT(f.placement.inverse() * world)
        return q

    def qpos_from_q(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos from a Pinocchio configuration."""
        qpos = np.array(q, dtype=float)
        qpos[self._scalar_q] += self.qpos0[self._scalar_q]
        for f in self.free:
            world = f.placement * pin.XYZQUATToSE3(q[f.qadr : f.qadr + 7])
            quat = pin.Quaternion(world.rotation)
            qpos[f.qadr : f.qadr + 3] = world.translation
            qpos[f.qadr + 3 : f.qadr + 7] = [quat.w, quat.x, quat.y, quat.z]
        return qpos

    def base_rotation(self, q: np.ndarray, which: int = 0) -> np.ndarray:
        """World orientation (3x3) of free joint ``which``'s body at the Pinocchio configuration ``q``."""
        f = self.free[which]
        return (f.placement * pin.XYZQUATToSE3(q[f.qadr : f.qadr + 7])).rotation

    def rotate_base(self, q: np.ndarray, dR: np.ndarray, which: int = 0) -> np.ndarray:
        """``q`` with free joint ``which``'s body turned by ``dR`` (3x3, world axes: R_world -> dR R_world), the
        joint's translation kept."""
        f = self.free[which]
        q = np.array(q, dtype=float)
        M0 = pin.XYZQUATToSE3(q[f.qadr : f.qadr + 7])
        R_world = (f.placement * M0).rotation
        q[f.qadr : f.qadr + 7] = pin.SE3ToXYZQUAT(pin.SE3(f.placement.rotation.T @ dR @ R_world, M0.translation))
        return q

    # ---- velocity map T ----------------------------------------------------------------------
    def _base_rotations(self, q: np.ndarray) -> list[np.ndarray]:
        return [(f.placement * pin.XYZQUATToSE3(q[f.qadr : f.qadr + 7])).rotation for f in self.free]

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T(q) with ``v_pin = T v_mj`` (identity but for free-joint linear rows: R_b^T)."""
        T = np.eye(self.nv)
        for f, R in zip(self.free, self._base_rotations(q)):
            T[f.vadr : f.vadr + 3, f.vadr : f.vadr + 3] = R.T
        return T

    def v_from_qvel(self, q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Pinocchio velocity from MuJoCo qvel (at Pinocchio configuration q)."""
        v = np.array(qvel, dtype=float)
        for f, R in zip(self.free, self._base_rotations(q)):
            v[f.vadr : f.vadr + 3] = R.T @ qvel[f.vadr : f.vadr + 3]
        return v

    def qvel_from_v(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """MuJoCo qvel from a Pinocchio velocity (at Pinocchio configuration q)."""
        qvel = np.array(v, dtype=float)
        for f, R in zip(self.free, self._base_rotations(q)):
            qvel[f.vadr : f.vadr + 3] = R @ v[f.vadr : f.vadr + 3]
        return qvel

    def velocity_map_drift(self, v: np.ndarray) -> np.ndarray:
        """``dT/dt v_mj`` expressed with Pinocchio's v: ``-omega x v_lin`` on free-joint linear rows."""
        out = np.zeros_like(v)
        for f in self.free:
            out[f.vadr : f.vadr + 3] = -np.cross(v[f.vadr + 3 : f.vadr + 6], v[f.vadr : f.vadr + 3])
        return out

    def a_from_qacc(self, q: np.ndarray, v: np.ndarray, qacc: np.ndarray) -> np.ndarray:
        """Pinocchio acceleration from MuJoCo qacc: ``a_pin = T qacc + dT/dt qvel``."""
        return self.v_from_qvel(q, qacc) + self.velocity_map_drift(v)

    def qacc_from_a(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """MuJoCo qacc from a Pinocchio acceleration (inverse of :meth:`a_from_qacc`)."""
        return self.qvel_from_v(q, a - self.velocity_map_drift(v))

    def force_to_mujoco(self, q: np.ndarray, f_pin: np.ndarray) -> np.ndarray:
        """Generalized force in MuJoCo coordinates: ``f_mj = T^T f_pin``."""
        return self.velocity_map(q).T @ f_pin
