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

This module is the one home of the end-link algebra for a fixed or a free B: :class:`EndLinkDynamics`
(Eq. 33's blocks), :class:`EndLinkTerms` (those plus A's kinematics, the floating-B rows of the base
force and Eq. 34 over the QP variables), computed once per tick per link through
``TickContext.endlink(model)`` (one CRBA per Pinocchio model per tick: a free-B robot's end-link
model is the system's own, whose M and h the tick's :class:`rnsqp.dynamics.Dynamics` already holds).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .rns import pinv
from .system import System


def skew(r: np.ndarray) -> np.ndarray:
    """[r]x: the matrix of r x . for a 3-vector r."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (numpy's cross is slow on small arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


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
        """End-link dynamics at the system state (q, v) (a tick shares its terms: ``ctx.endlink(model)``)."""
        return self.terms(q, v).e

    def terms(self, q: np.ndarray, v: np.ndarray, dyn=None) -> "EndLinkTerms":
        """Everything Sect. 5 needs at the system state (q, v), from one CRBA of the floating-chain model
        (none when ``dyn``, the system's Dynamics at (q, v), already holds it: B free)."""
        model = self.model
        data = model.createData()
        qf, vf = self.floating_state(q, v)
        if dyn is not None and not self.floating_added:
            M, h, g = dyn.M, dyn.h, dyn.g  # the same model and state: the same CRBA, bias and gravity
        else:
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
        e = EndLinkDynamics(
            M=0.5 * (Mw + Mw.T),
            h=T.T @ (h + M @ drift),
            g=T.T @ g,
            T=T,
            A_X_B=A_X_B,
            J_B=-B_X_A @ J_rel,
        )
        V_A = pin.getFrameVelocity(model, data, self.frame, pin.ReferenceFrame.LOCAL).vector.copy()
        return EndLinkTerms(self, e, M[:6, 6:], h[:6], data, J_rel.copy(), a_A.copy(), V_A)

    def to_endlink_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``w = T^-1 v``: [V_A (A frame); dtheta]."""
        qf, vf = self.floating_state(q, v)
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, qf)
        pin.updateFramePlacements(self.model, data)
        J = pin.getFrameJacobian(self.model, data, self.frame, pin.ReferenceFrame.LOCAL)
        return np.concatenate([J @ vf, vf[6:]])


@dataclass
class EndLinkTerms:
    """Sect. 5 at one state for end-link A of a :class:`EndLinkModel`, B fixed or free.

    ``e``: Eq. 33's blocks. ``Mf_Bth``, ``hf_B``: the B rows of the floating-chain inertia (over θ) and
    bias (B frame). ``J_rel``, ``a_A``, ``V_A``: A's twist per joint rate with B fixed, A's spatial
    acceleration at ddθ = 0 and A's twist (A's frame, linear first). Made by ``TickContext.endlink``.

    With B fixed (an arm on the ground), B's force F_B is the Lagrange multiplier of ``V_B = 0``, read
    off the base rows of the B-rooted equation of motion at ``dV_B = 0``,

        F_B(x) = M_f[B, θ] ddθ + h_f[B] - J_c,B^T f_c                                   (B frame = world)

    with ``J_c,B`` the contacts' Jacobian columns of B's free-flyer; F_A is the contact wrench carried
    to A, ``F_A = A_T_B^T J_c,B^T f_c``; Eq. 34 then gives ``dV_A(x) = M_A^-1 (F_A + A_T_B^T F_B - M_Am ddθ
    - h_A)``, affine in the QP variables ``x = [ddθ; f_c]`` (:meth:`contacts`).

    A point P on A (offset r in A's frame) has the world acceleration
    ``ddp = R_A ([I, -[r]x] dV_A + ω x (v + ω x r))``, (v, ω) = V_A (:meth:`point_map`).
    """

    model: EndLinkModel
    e: EndLinkDynamics
    Mf_Bth: np.ndarray
    hf_B: np.ndarray
    _data: Any = field(repr=False)
    J_rel: np.ndarray = field(repr=False)
    a_A: np.ndarray = field(repr=False)
    V_A: np.ndarray = field(repr=False)
    _contact_terms: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self.system = self.model.system
        self.n = self.model.n
        self.oMA = self._data.oMf[self.model.frame].copy()
        self.R_A = self.oMA.rotation.copy()
        self.X_T = self.e.T[:6, :6].T  # A_T_B^T: B wrench -> A wrench (force transform, = X_BA^T)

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

    @cached_property
    def P_Am(self) -> np.ndarray:
        """The RNS projector w.r.t. the end-link, ``I - M_Am^+ M_Am`` (= rnsqp.rns.reactionless_projector)."""
        return np.eye(self.M_Am.shape[1]) - self.M_Am_pinv @ self.M_Am

    # ---- points on A ---------------------------------------------------------------------------
    def point_offset(self, frame: str) -> np.ndarray:
        """Position of a frame fixed on A, in A's frame [m]."""
        fm = self.model.model
        if not fm.existFrame(frame):
            raise KeyError(f"robot {self.system.name!r}: no frame {frame!r} in the end-link model")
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

    # ---- the fixed base's multiplier and Eq. 34 over x = [ddθ; f_c] -----------------------------
    def contacts(self, layout, contacts: Sequence, ctx=None) -> "EndLinkContactTerms":
        """F_B, F_A and Eq. 34 as rows over the layout's x, for point-force ``contacts`` (B fixed).

        A contact gives ``frame``, ``name``, ``force_dim`` and, for a 1-D force, ``force_direction(ctx)``
        (world, 3,). Memoised per contact names.
        """
        key = tuple(c.name for c in contacts)
        ct = self._contact_terms.get(key)
        if ct is None:
            if not self.model.floating_added:
                raise ValueError(f"robot {self.system.name!r}: the base force as a Lagrange multiplier is written "
                                 "for a fixed base B")
            fm = self.model.model
            JcB_T = np.zeros((6, layout.nx))  # J_c,B^T f_c as rows over x
            for c in contacts:
                if not fm.existFrame(c.frame):
                    raise KeyError(f"contact {c.name!r}: frame {c.frame!r} not in the end-link model")
                Jc = pin.getFrameJacobian(fm, self._data, fm.getFrameId(c.frame),
                                          pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3, :6]
                JcB_T[:, layout.force(c.name)] = Jc.T @ _force_directions(c, ctx)
            ct = self._contact_terms[key] = EndLinkContactTerms(self, JcB_T)
        return ct


def _force_directions(c, ctx) -> np.ndarray:
    """World force at the contact point per unit of the contact's force variables (3 x dim)."""
    if hasattr(c, "force_direction"):
        return c.force_direction(ctx)[:, None]
    if c.force_dim == 3:
        return np.eye(3)
    raise ValueError(f"contact {c.name!r}: end-link terms support point-force contacts only")


@dataclass
class EndLinkContactTerms:
    """The fixed base's force and Eq. 34 over x for one set of contacts (:meth:`EndLinkTerms.contacts`)."""

    terms: EndLinkTerms
    JcB_T: np.ndarray  # 6 x nx: J_c,B^T f_c, the contacts' force on B's free-flyer columns (B frame)

    def base_force_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """F_B(x) = A x + b: the fixed base's Lagrange multiplier (6 x nx, 6) [N, N·m], B frame (= world)."""
        A = -self.JcB_T.copy()
        A[:, : self.terms.n] += self.terms.Mf_Bth
        return A, self.terms.hf_B.copy()

    def endlink_force_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """F_A(x): the contact wrench on the whole chain carried to A (A's frame)."""
        return self.terms.X_T @ self.JcB_T, np.zeros(6)

    def endlink_acceleration_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 34 solved for dV_A: ``M_A^-1 (F_A + A_T_B^T F_B - M_Am ddθ - h_A)`` as (6 x nx, 6)."""
        tm = self.terms
        AB, bB = self.base_force_rows()
        AA, bA = self.endlink_force_rows()
        A = AA + tm.X_T @ AB
        A[:, : tm.n] -= tm.M_Am
        b = bA + tm.X_T @ bB - tm.h_A
        Mi = np.linalg.inv(tm.M_A)
        return Mi @ A, Mi @ b
