"""RNS w.r.t. a chosen link (Sect. 5): end-link A as the unfixed base, all other links as the manipulator.

The robot's generalized velocity ``v = [V_B; dtheta]`` (free-flyer B, base-frame twist) is changed to
``w = [V_A; dtheta]`` with ``V_A`` the twist of link A in its own frame (linear first):

    V_A = X_AB V_B + J_rel dtheta      =>      v = T w,   T = [[X_BA, -X_BA J_rel], [0, I]]

so that (Eq. 33) ``M_w = T^T M T`` has blocks ``[[M_A, M_Am], [M_Am^T, M_m]]`` where M_A is the
whole-system CRB inertia at A, M_Am the coupling inertia of the end-link and M_m the inertia of the
manipulator with A fixed. The bias is ``h_w = T^T (h + M dT/dt w)``, ``dT/dt w = [-X_BA a_A; 0]``
with ``a_A`` the spatial acceleration of A at zero joint acceleration.

A fixed-base robot file is treated as the chain with B floating (a free-flyer is added to the
Pinocchio model); B's constraint force then enters through ``J_B^T F_B`` as in Eq. 33.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from .system import System


@dataclass
class EndLinkDynamics:
    """Dynamics of the floating chain in end-link coordinates at one state.

    Attributes:
        M: inertia in ``w = [V_A; dtheta]`` coordinates ((6+n) x (6+n)).
        h: bias forces in the same coordinates (gravity, Coriolis, springs, dampers).
        g: gravity part of h.
        T: the map ``v = T w``.
        A_X_B: the motion transform from B to A (6x6), ``V_A = A_X_B V_B`` for rigid motion.
        J_B: 6 x n Jacobian of B's twist (B frame) w.r.t. dtheta with A fixed (``V_B = J_B dtheta``).
    """

    M: np.ndarray
    h: np.ndarray
    g: np.ndarray
    T: np.ndarray
    A_X_B: np.ndarray
    J_B: np.ndarray

    @cached_property
    def M_A(self) -> np.ndarray:
        return self.M[:6, :6]

    @cached_property
    def M_Am(self) -> np.ndarray:
        return self.M[:6, 6:]

    @cached_property
    def M_m(self) -> np.ndarray:
        return self.M[6:, 6:]


class EndLinkModel:
    """The change of coordinates to end-link A for a System (floating at B, its root)."""

    def __init__(self, system: System, link: str):
        self.system = system
        self.link = link
        if system.bridge.free:
            if system.bridge.free[0].vadr != 0:
                raise ValueError(f"robot {system.name!r}: the free joint must be the root for end-link coordinates")
            self.model = system.model
            self.floating_added = False
        else:
            # B floating: the fixed-base model hung under a free-flyer (buildModelFromMJCF ignores a
            # root joint for MJCF files in Pinocchio 3.8)
            ff = pin.Model()
            jid = ff.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "floating_base_B")
            self.model = pin.appendModel(ff, system.model, ff.addJointFrame(jid), pin.SE3.Identity())
            self.model.gravity = system.model.gravity
            self.floating_added = True
        if not self.model.existFrame(link):
            raise KeyError(f"robot {system.name!r} has no link/frame {link!r}")
        self.frame = self.model.getFrameId(link)
        self.n = self.model.nv - 6

    def floating_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """System state -> floating-chain state (B at rest at the world origin when B is fixed)."""
        if not self.floating_added:
            return q, v
        qf = np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], q])
        return qf, np.concatenate([np.zeros(6), v])

    def dynamics(self, q: np.ndarray, v: np.ndarray) -> EndLinkDynamics:
        """End-link dynamics at the system state (q, v)."""
        model = self.model
        data = model.createData()
        qf, vf = self.floating_state(q, v)
        M = pin.crba(model, data, qf)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, qf, vf)
        passive = self.system.passive_force(q, v)
        if self.floating_added:
            passive = np.concatenate([np.zeros(6), passive])
        h = h - passive
        g = pin.computeGeneralizedGravity(model, data, qf).copy()
        pin.forwardKinematics(model, data, qf, vf, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, qf)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, self.frame, pin.ReferenceFrame.LOCAL)  # 6 x (6+n)
        a_A = pin.getFrameAcceleration(model, data, self.frame, pin.ReferenceFrame.LOCAL).vector
        A_X_B = J[:, :6].copy()  # twist of B carried rigidly to A, in A's frame
        B_X_A = np.linalg.inv(A_X_B)
        J_rel = J[:, 6:]
        nv = model.nv
        T = np.eye(nv)
        T[:6, :6] = B_X_A
        T[:6, 6:] = -B_X_A @ J_rel
        drift = np.zeros(nv)
        drift[:6] = -B_X_A @ a_A
        Mw = T.T @ M @ T
        return EndLinkDynamics(
            M=0.5 * (Mw + Mw.T),
            h=T.T @ (h + M @ drift),
            g=T.T @ g,
            T=T,
            A_X_B=A_X_B,
            J_B=-B_X_A @ J_rel,
        )

    def to_endlink_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``w = T^-1 v``: [V_A (A frame); dtheta]."""
        qf, vf = self.floating_state(q, v)
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, qf)
        pin.updateFramePlacements(self.model, data)
        J = pin.getFrameJacobian(self.model, data, self.frame, pin.ReferenceFrame.LOCAL)
        return np.concatenate([J @ vf, vf[6:]])
