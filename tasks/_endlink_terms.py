"""Sect. 5 quantities at one tick for a robot whose base B is fixed: Eq. 33 in end-link coordinates,
the base force F_B as a Lagrange multiplier, and the end-link acceleration of Eq. 34 over the QP variables.

Coordinates. ``rnsqp.endlink.EndLinkModel`` makes B floating (a free-flyer at the world origin, at rest)
and changes ``v_f = [V_B; dtheta]`` to ``w = [V_A; dtheta]`` (``v_f = T w``); θ are *all* the robot's
joints (active and passive). Eq. 33:

    [M_A    M_Am] [dV_A ]   [h_A]   [F_A]   [A_T_B^T]
    [M_Am^T M_m ] [ddθ  ] + [h_m] = [τ  ] + [J^T    ] F_B ,     h = C + G (+ springs, dampers)

Base force (Lagrange multiplier). The fixed base is the constraint ``V_B = 0``, whose Jacobian in
``v_f`` is ``[I 0]``; its multiplier is the wrench F_B on B, read off the base rows of the B-rooted
equation of motion at ``dV_B = 0``:

    F_B(x) = M_f[B, θ] ddθ + h_f[B] - J_c,B^T f_c                                   (B frame = world)

with ``J_c,B`` the contacts' Jacobian columns of B's free-flyer. F_A is the contact wrench carried to A,
``F_A = A_T_B^T J_c,B^T f_c`` (a contact on A gives its force and its moment about A's origin).

Eq. 34 then gives the end-link acceleration that the joint accelerations and the real external forces
produce,

    dV_A(x) = M_A^-1 (F_A + A_T_B^T F_B - M_Am ddθ - h_A),

affine in the QP variables ``x = [ddθ; f_c]``. (The contact force enters F_A and F_B with opposite
signs and cancels: with B fixed the end-link's acceleration is kinematic. The rows are built from the
Sect. 5 quantities all the same; tests/test_sims_endlink.py checks them against the fixed-base Jacobian
rows, and F_B against MuJoCo's force on the first link through the base joint.)

A point P on A (the hand, offset r in A's frame) has the world acceleration

    ddp = R_A ([I, -[r]x] dV_A + ω x (v + ω x r)),     (v, ω) = V_A (A's frame).

Sizes: spatial quantities are 6-D (linear first, A's frame); a planar model's out-of-plane rows are
structurally zero and harmless in the pseudoinverses.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import pinocchio as pin

from rnsqp.endlink import EndLinkDynamics, EndLinkModel
from rnsqp.rns import pinv
from rnsqp.task import TaskError, TickContext


def skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numpy's cross is slow on small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


class EndLinkTerms:
    """Everything Sect. 5 needs at one state, for end-link A = ``link`` of a fixed-base robot."""

    def __init__(self, model: EndLinkModel, ctx: TickContext, contacts=()):
        system = model.system
        if system.bridge.free:
            raise TaskError(f"robot {system.name!r}: end-link terms are written for a fixed-base robot (B fixed)")
        self.model, self.system = model, system
        q, v = ctx.state.q, ctx.state.v
        n = system.nv
        self.e: EndLinkDynamics = model.dynamics(q, v)
        fm, data = model.model, model.model.createData()
        qf, vf = model.floating_state(q, v)
        Mf = pin.crba(fm, data, qf)
        Mf = np.triu(Mf) + np.triu(Mf, 1).T
        hf = pin.nonLinearEffects(fm, data, qf, vf) - np.concatenate([np.zeros(6), system.passive_force(q, v)])
        self.Mf_Bth, self.hf_B = Mf[:6, 6:], hf[:6]
        # kinematics of A (floating model, B at the world origin = the fixed model's world)
        pin.forwardKinematics(fm, data, qf, vf, np.zeros(fm.nv))
        pin.computeJointJacobians(fm, data, qf)
        pin.updateFramePlacements(fm, data)
        fid = model.frame
        self.R_A = data.oMf[fid].rotation.copy()
        self.oMA = data.oMf[fid].copy()
        J = pin.getFrameJacobian(fm, data, fid, pin.ReferenceFrame.LOCAL)
        self.J_rel = J[:, 6:].copy()  # A's twist per joint rate, B fixed (A's frame)
        self.a_A = pin.getFrameAcceleration(fm, data, fid, pin.ReferenceFrame.LOCAL).vector.copy()  # at ddθ = 0
        self.V_A = pin.getFrameVelocity(fm, data, fid, pin.ReferenceFrame.LOCAL).vector.copy()
        self.X_T = self.e.T[:6, :6].T  # A_T_B^T: B wrench -> A wrench (force transform, = X_BA^T)
        # contacts: B-columns of their Jacobians times their force directions (6 x dim each)
        self._fm, self._data = fm, data
        self.layout = ctx.layout
        self.n = n
        self.JcB_T = np.zeros((6, ctx.layout.nx))  # J_c,B^T f_c as rows over x
        for c in contacts:
            frame = c.frame
            if not fm.existFrame(frame):
                raise TaskError(f"contact {c.name!r}: frame {frame!r} not in the end-link model")
            Jc = pin.getFrameJacobian(fm, data, fm.getFrameId(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3, :6]
            D = self._force_directions(c, ctx)
            self.JcB_T[:, ctx.layout.force(c.name)] = Jc.T @ D

    @staticmethod
    def _force_directions(c, ctx) -> np.ndarray:
        """World force at the contact point per unit of the contact's force variables (3 x dim)."""
        if hasattr(c, "force_direction"):
            return c.force_direction(ctx)[:, None]
        if c.force_dim == 3:
            return np.eye(3)
        raise TaskError(f"contact {c.name!r}: end-link terms support point-force contacts only")

    # ---- blocks of Eq. 33 ----------------------------------------------------------------------
    @property
    def M_A(self) -> np.ndarray:
        return self.e.M_A

    @property
    def M_Am(self) -> np.ndarray:
        return self.e.M_Am

    @property
    def M_m(self) -> np.ndarray:
        return self.e.M_m

    @property
    def h_A(self) -> np.ndarray:
        """C_A + G_A (with gravity; zero-g models have G_A = 0)."""
        return self.e.h[:6]

    @property
    def h_m(self) -> np.ndarray:
        """c_m + g_m (+ springs and dampers of the joints)."""
        return self.e.h[6:]

    @property
    def J_B(self) -> np.ndarray:
        """The manipulator Jacobian of Eq. 33 (B's twist per joint rate with A fixed, B's frame)."""
        return self.e.J_B

    @cached_property
    def M_Am_pinv(self) -> np.ndarray:
        """Moore-Penrose pseudoinverse of M_Am (rnsqp.rns.pinv's rank threshold)."""
        return pinv(self.M_Am)

    def P_Am(self) -> np.ndarray:
        """The RNS projector w.r.t. the end-link, ``I - M_Am^+ M_Am`` (= rnsqp.rns.reactionless_projector)."""
        return self._P

    @cached_property
    def _P(self) -> np.ndarray:
        return np.eye(self.M_Am.shape[1]) - self.M_Am_pinv @ self.M_Am

    # ---- forces and accelerations over x = [ddθ; f_c] (rows A x + b) ------------------------------
    def base_force_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """F_B(x) = A x + b: the fixed base's Lagrange multiplier (6 x nx, 6) [N, N·m], B frame (= world)."""
        A = -self.JcB_T.copy()
        A[:, : self.n] += self.Mf_Bth
        return A, self.hf_B.copy()

    def endlink_force_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """F_A(x): the contact wrench on the whole chain carried to A (A's frame)."""
        return self.X_T @ self.JcB_T, np.zeros(6)

    def endlink_acceleration_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 34 solved for dV_A: ``M_A^-1 (F_A + A_T_B^T F_B - M_Am ddθ - h_A)`` as (6 x nx, 6)."""
        AB, bB = self.base_force_rows()
        AA, bA = self.endlink_force_rows()
        A = AA + self.X_T @ AB
        A[:, : self.n] -= self.M_Am
        b = bA + self.X_T @ bB - self.h_A
        Mi = np.linalg.inv(self.M_A)
        return Mi @ A, Mi @ b

    def point_offset(self, frame: str) -> np.ndarray:
        """Position of a frame fixed on A, in A's frame [m]."""
        fm = self._fm
        if not fm.existFrame(frame):
            raise TaskError(f"robot {self.system.name!r}: no frame {frame!r} in the end-link model")
        oMp = self._data.oMf[fm.getFrameId(frame)]
        return (self.oMA.inverse() * oMp).translation.copy()

    def point_map(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(G, c): world acceleration of the point r on A is ``G dV_A + c`` (3 x 6, 3)."""
        v, w = self.V_A[:3], self.V_A[3:]
        G = self.R_A @ np.hstack([np.eye(3), -skew(r)])
        return G, self.R_A @ cross(w, v + cross(w, r))

    def endlink_velocity_for_point(self, r: np.ndarray, ddp: np.ndarray, alpha: np.ndarray) -> np.ndarray:
        """dV_A with the point r accelerating by ddp (world) and A's angular acceleration alpha (A frame)."""
        v, w = self.V_A[:3], self.V_A[3:]
        lin = self.R_A.T @ ddp - cross(w, v + cross(w, r)) + cross(r, alpha)
        return np.concatenate([lin, alpha])


def endlink_terms(ctx: TickContext, model: EndLinkModel, contacts=()) -> EndLinkTerms:
    """The tick's EndLinkTerms, computed once and shared through ``ctx.cache``."""
    key = ("endlink_terms", model.link, tuple(c.name for c in contacts))
    t = ctx.cache.get(key)
    if t is None:
        t = ctx.cache[key] = EndLinkTerms(model, ctx, contacts)
    return t


__all__ = ["EndLinkTerms", "cross", "endlink_terms", "skew"]
