"""The independent certificate for Talos's support balance (``talos-balance``, ``talos-standing``), from MuJoCo.

The plan of those scenarios is the lexicographic least-squares solution (strict levels) of the hierarchy

0. the soles do not accelerate (hard, two 6-D PlanarContacts, damped drift ``kd``),
1. the support moment: ``M_bm ddθ + dM_bm/dt dθ = F_ref`` over all 32 joints θ, partition ``support``
   (base rows the free-flyer's angular rows, its linear rows eliminated by the Schur complement),
2. the whole-body CoM PD (world, target of the tick), 3. the right hand's pose PD, 4. the joint posture PD,

plus the free-flyer rows of the equation of motion ``M_u dv + h_u = J_c,u^T λ`` and inequalities (friction,
CoP, torque and joint limits). Where no inequality binds, the EoM rows constrain nothing: the contact wrenches
λ (12) enter only them and only through ``J_c,u^T`` (6 x 12), which has full row rank 6 (the sole Jacobians'
free-joint columns are rigid transports; cond 2.7 at the settled stance), so every dv has a λ that meets them.
The plan's dv is then the lexicographic solution of levels 0-4 over the acceleration alone — what
:class:`MujocoSupportBalance` computes, from MuJoCo's own quantities only (after the loop's ``mj_forward``; no
Pinocchio, no :mod:`rnsqp.rns`, :mod:`rnsqp.partition` math or task rows):

* level 0, each sole body s: ``J_s qacc = -dJ_s/dt qvel - kd J_s qvel`` with ``J_s`` MuJoCo's ``mj_jacBody``
  (world axes, linear at the body origin first) and ``dJ_s/dt`` its ``mj_jacDot`` at that origin;
* level 1, what the partition's rows *are* (rnsqp/rns.py's definition: ``M[b, m] - M[b, e] M[e, e]^-1 M[e, m]``
  with b the free-flyer's angular, e its linear rows): the centroidal angular momentum in base axes,
  ``L_b = R_b^T L``, ``L = sum_i m_i (c_i - c) x v_ci + I_i w_i`` [N m s] (bodies i at their centres of mass
  ``xipos``, world inertia ``I_i = R_i diag(body_inertia) R_i^T``), ``= I_G,b w_b + M_bm(θ) dθ``. M_bm depends
  on θ only, so ``M_bm ddθ + dM_bm/dt dθ`` is ``dL_b/dt`` at a state with the same q and dθ but the base at
  rest (``v*``: MuJoCo's free-joint qvel 0) and no base angular acceleration, where ``dL_b/dt = R_b^T dL/dt``:
  the row is ``R_b^T (A_θ ddθ + sum_i m_i (c_i - c) x dJ_ci/dt v* + I_i dJ_wi/dt v* + w_i x I_i w_i) = F_ref``
  with ``A_θ = sum_i m_i [c_i - c]x J_ci,θ + I_i J_wi,θ`` (``mj_jacBodyCom``; the rates ``mj_jacDot`` at the
  centres of mass on a scratch MjData at v*; no base columns, as the task's rows). ``R_b``: the base body's
  ``xmat``. ``tests/test_mujoco_reference_talos.py`` checks ``R_b^T A_θ`` against the Schur complement of
  ``mj_fullM`` and the rate against its central difference;
* level 2: ``J_c qacc = -kp (c - c*) - kd J_c qvel - dJ_c/dt qvel`` (rows ``rows``), c MuJoCo's
  ``subtree_com`` of the world body, ``J_c`` its ``mj_jacSubtreeCom``, the drift the bodies' ``mj_jacDot`` at
  their centres of mass weighted by ``body_mass``; c* [m, world] the target of the tick (``com.target``);
* level 3: ``J_h qacc = -kd J_h qvel - kp e - dJ_h/dt qvel``, ``e = [p - p*; R log(R*^T R)]`` (world axes; the
  rotation vector from scipy), ``J_h`` the hand body's ``mj_jacBody``, ``dJ_h/dt`` its ``mj_jacDot``;
* level 4: ``ddθ_j = kp (θ*_j - θ_j) - kd dθ_j`` on the posture's joints (``θ = qpos - qpos0``).

Coordinates: the levels are solved in MuJoCo's (free joint: world linear, body angular velocity). Each row is
a physical acceleration (a point's, a body's, the CoM's, a joint's, the coupling moment's), the same affine
function of the motion in either coordinate system, and levels 0-3 are met exactly (full row rank, checked);
level 4 is a least-squares fit of unit joint rows, whose joint coordinates the two systems share, and it
leaves no freedom (checked): so the solution is Pinocchio's plan mapped by
:meth:`rnsqp.bridge.StateBridge.a_from_qacc` (``a_pin = T qacc + dT/dt qvel``). The cascade is the references'
(:func:`rnsqp.sim.mujoco_reference.cascade`: numpy SVDs, rank threshold ``RANK_RTOL``); a level that loses rank
gives NaN with a warning.

Shared with the QP (the scenario's references, read from the task objects' attributes by
:func:`support_certificates`, never their rows): the sole bodies and kd [1/s]; F_ref of the tick [N m, base
axes] (the feedback's value, as b(t) is S1's profile: what is certified is the plan given F_ref); the CoM
target of the tick and its gains [1/s², 1/s]; the hand's body, target pose and gains; the posture's joints,
target [rad] and gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .mujoco_reference import (JointBounds, ReferenceCertificate, cascade, point_jacobians,
                               require_free_joint_first)
from .mujoco_reference_upper import JointPD

__all__ = ["ComPD", "PosePD", "MujocoSupportBalance", "support_certificates"]


@dataclass(frozen=True)
class ComPD:
    """The CoM level: ``target.sample(t) -> (c*, v*, a*)`` [m, m/s, m/s², world], world ``rows`` (0..2), gains."""

    target: Any
    kp: float
    kd: float
    rows: tuple[int, ...] = (0, 1, 2)


@dataclass(frozen=True)
class PosePD:
    """The hand level: MuJoCo ``body``'s origin and axes to ``position`` [m] and ``rotation`` (3 x 3, world)."""

    body: str
    position: np.ndarray
    rotation: np.ndarray
    kp: float
    kd: float


def _skew(r: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


class MujocoSupportBalance:
    """The support-balance plan from MuJoCo (module doc). ``ddq(data)`` -> nv accelerations (Pinocchio's).

    Args:
        system: Talos-like: one free joint (first, the base body), hinge joints after it.
        soles: ``(body, kd)`` of each sole contact [-, 1/s].
        partition: the support partition (base = the free joint's angular dofs, eliminate = its linear ones,
            active = every hinge dof); only its index sets are read, to refuse another one.
        imposed: ``t -> F_ref`` [N m, base axes] of the tick.
        com, hand, posture: the lower levels' references and gains.
    """

    def __init__(self, system, soles: Sequence[tuple[str, float]], partition, imposed: Callable[[float], np.ndarray],
                 com: ComPD, hand: PosePD, posture: JointPD):
        m = self.model = system.mj_model
        self.bridge, self.nv = system.bridge, m.nv
        self.name = f"robot {system.name!r}, partition {partition.name!r}"
        free = require_free_joint_first(m, f"MuJoCo support reference ({self.name})")
        self.th = np.arange(6, m.nv)
        if (tuple(partition.base), tuple(partition.eliminate), tuple(sorted(partition.active))) != (
                (3, 4, 5), (0, 1, 2), tuple(self.th)):
            raise ValueError(f"MuJoCo support reference ({self.name}): the partition must be base = the free joint's "
                             "angular rows, eliminate = its linear rows, active = every joint (the centroidal rows)")
        self.base = int(m.jnt_bodyid[free])
        self.soles = [(m.body(b).id, float(kd)) for b, kd in soles]  # KeyError names a missing body
        self.imposed, self.com = imposed, com
        self.hand, self.hand_body = hand, m.body(hand.body).id
        self.R_hand = np.asarray(hand.rotation, float)
        self.p_hand = np.asarray(hand.position, float)
        self.posture = posture
        jid = [m.joint(j).id for j in posture.joints]
        self._pdof = np.array([m.jnt_dofadr[j] for j in jid], dtype=int)
        self._pqadr = np.array([m.jnt_qposadr[j] for j in jid], dtype=int)
        if posture.target.shape != (len(jid),):
            raise ValueError(f"MuJoCo support reference ({self.name}): posture target has shape "
                             f"{posture.target.shape}, expected ({len(jid)},)")
        self.bodies = [i for i in range(1, m.nbody) if m.body_mass[i] > 0.0]
        self.mass = float(m.body_mass[self.bodies].sum())
        self._scratch = mujoco.MjData(m)
        self._J, self._Jd = np.zeros((2, len(self.bodies), 6, m.nv))  # per-body Jacobians and rates (scratch)

    def reset(self) -> None:  # stateless (F_ref's feedback and the lean keep their own state)
        pass

    # ---- the rows, MuJoCo's coordinates ------------------------------------------------------------------
    def _body(self, data: mujoco.MjData, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(J, dJ/dt qvel) of a body's origin: 6 x nv and 6, world axes, linear first."""
        J, Jd = point_jacobians(self.model, data, body=body)
        return J, Jd @ data.qvel

    def _stacked(self, d: mujoco.MjData, at_com: bool) -> tuple[np.ndarray, np.ndarray]:
        """Each body's (J, dJ/dt) at its centre of mass, world axes: two (n_bodies, 6, nv) arrays (this object's
        scratch, overwritten by the next call), linear rows first; ``at_com`` False: only dJ/dt is computed."""
        J, Jd = self._J, self._Jd
        for k, i in enumerate(self.bodies):
            if at_com:
                mujoco.mj_jacBodyCom(self.model, d, J[k, :3], J[k, 3:], i)
            mujoco.mj_jacDot(self.model, d, Jd[k, :3], Jd[k, 3:], d.xipos[i], i)
        return J, Jd

    def support_rows(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """``(R_b^T A_θ, R_b^T drift(v*))``: the coupling moment's rows over qacc (3 x nv, zero base columns) and
        ``dM_bm/dt dθ`` [N m], base axes (module doc)."""
        m, d, b = self.model, self._scratch, self.bodies
        d.qpos[:] = data.qpos
        d.qvel[:] = 0.0
        d.qvel[self.th] = data.qvel[self.th]  # v*: the base at rest, the joints' own rates
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_comVel(m, d)
        J, Jd = self._stacked(d, True)
        r = d.xipos[b] - d.subtree_com[0]  # (n, 3): each centre of mass from the whole body's
        R = d.ximat[b].reshape(-1, 3, 3)
        inertia = np.einsum("nij,nj,nkj->nik", R, m.body_inertia[b], R)  # world axes
        S = np.zeros((len(b), 3, 3))  # [r]x
        S[:, 0, 1], S[:, 0, 2], S[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
        S -= S.transpose(0, 2, 1)
        mass = m.body_mass[b]
        A = np.einsum("n,nij,njk->ik", mass, S, J[:, :3]) + np.einsum("nij,njk->ik", inertia, J[:, 3:])
        w = J[:, 3:] @ d.qvel  # (n, 3) angular velocities at v*
        acc = Jd @ d.qvel  # (n, 6) drifts at v*: classical linear acceleration of the centre, angular
        drift = (np.einsum("n,nij,nj->i", mass, S, acc[:, :3]) + np.einsum("nij,nj->i", inertia, acc[:, 3:])
                 + np.cross(w, np.einsum("nij,nj->ni", inertia, w)).sum(axis=0))
        Rb = data.xmat[self.base].reshape(3, 3)
        A[:, :6] = 0.0  # the task's rows act on the joints only
        return Rb.T @ A, Rb.T @ drift

    def com_rows(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(c [m], J_c (3 x nv), dJ_c/dt qvel [m/s²]) of the whole body, world axes, from MuJoCo's bodies."""
        Jc = np.zeros((3, self.nv))
        mujoco.mj_jacSubtreeCom(self.model, data, Jc, 0)
        _, Jd = self._stacked(data, False)
        drift = self.model.body_mass[self.bodies] @ (Jd[:, :3] @ data.qvel)
        return data.subtree_com[0].copy(), Jc, drift / self.mass

    def levels(self, data: mujoco.MjData, held: dict[int, float] | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """The five levels ``(A, b)`` over qacc (MuJoCo's coordinates), in priority order (module doc); ``held``:
        {dof: acceleration} joints held with the soles (a binding limit's value)."""
        t, v, nv = float(data.time), data.qvel, self.nv
        sole = [self._body(data, b) for b, _ in self.soles]
        L0 = (np.vstack([J for J, _ in sole]),
              np.concatenate([-dr - kd * (J @ v) for (J, dr), (_, kd) in zip(sole, self.soles)]))
        if held:
            S = np.eye(nv)[list(held)]
            L0 = (np.vstack([L0[0], S]), np.concatenate([L0[1], list(held.values())]))
        A1, rate = self.support_rows(data)
        F = np.asarray(self.imposed(t), dtype=float).reshape(3)
        c, Jc, dc = self.com_rows(data)
        cp = self.com
        c_ref, v_ref, a_ref = (np.asarray(x, float) for x in cp.target.sample(t))
        k = list(cp.rows)
        L2 = (Jc[k], (a_ref + cp.kd * (v_ref - Jc @ v) - cp.kp * (c - c_ref) - dc)[k])
        Jh, dh = self._body(data, self.hand_body)
        R = data.xmat[self.hand_body].reshape(3, 3)
        e = np.concatenate([data.xpos[self.hand_body] - self.p_hand,
                            R @ Rotation.from_matrix(self.R_hand.T @ R).as_rotvec()])
        L3 = (Jh, -self.hand.kd * (Jh @ v) - self.hand.kp * e - dh)
        pd = self.posture
        theta = data.qpos[self._pqadr] - self.model.qpos0[self._pqadr]
        S = np.eye(nv)[self._pdof]
        L4 = (S, pd.kp * (pd.target - theta) - pd.kd * v[self._pdof])
        return [L0, (A1, F - rate), L2, L3, L4]

    def qacc(self, data: mujoco.MjData, held: dict[int, float] | None = None) -> np.ndarray:
        """The plan's acceleration at ``data``'s state, MuJoCo coordinates (nv) [m/s² | rad/s²]: the strict
        cascade of :meth:`levels`, each level's least-squares minimum-norm step in the null space of those above
        (:func:`~rnsqp.sim.mujoco_reference.cascade`): levels 0-3 met exactly, the posture deciding what is left;
        otherwise NaN with a warning naming the level."""
        x, _ = cascade(self.levels(data, held), self.nv, f"MuJoCo support reference ({self.name})")
        return np.full(self.nv, np.nan) if x is None else x

    def ddq(self, data: mujoco.MjData, held: dict[int, float] | None = None) -> np.ndarray:
        """The plan's acceleration in Pinocchio's coordinates (nv), for comparison with ``command.ddq``
        (``held``: as :meth:`levels`')."""
        q = self.bridge.q_from_qpos(data.qpos)
        v = self.bridge.v_from_qvel(q, data.qvel)
        return self.bridge.a_from_qacc(q, v, self.qacc(data, held))

    ddq_held = ddq


def support_certificates(ctrl, balance) -> list[ReferenceCertificate]:
    """``[ReferenceCertificate(MujocoSupportBalance(...))]`` for a support-balance Controller (Talos ``qp``), reading
    only the parameters of its contacts (``frame``, ``kd``) and of its four levels' tasks (the support moment's
    ``partition``; the CoM's ``target``, ``kp``, ``kd``, ``sel``; the hand's ``frame``, ``target`` (an SE3),
    ``kp``, ``kd``; the posture's ``joints``, ``target``, ``kp``, ``kd``) and F_ref of the tick as ``balance.imposed_at(t)`` (it refuses a stale value);
    ``[]`` when ``balance`` is None (a controller without the support moment)."""
    if balance is None:
        return []
    system = ctrl.system
    levels = [lvl.tasks for lvl in ctrl.stack.levels]
    if [len(ts) for ts in levels] != [1, 1, 1, 1]:
        raise ValueError(f"MuJoCo support reference: expected 4 levels of one task each, got {ctrl.stack.table()}")
    support, com, hand, posture = (ts[0] for ts in levels)
    if tuple(hand.sel) != tuple(range(6)) or hand.reference != "world":
        raise ValueError(f"MuJoCo support reference: the hand task {hand.name!r} must servo the pose in world axes")
    m = system.mj_model
    joints = posture.joints or [m.joint(m.actuator_trnid[a, 0]).name for a in range(m.nu)]  # actuator order
    law = MujocoSupportBalance(
        system, [(c.frame, c.kd) for c in ctrl.contacts], support.partition, balance.imposed_at,
        ComPD(com.target, float(com.kp), float(com.kd), tuple(int(i) for i in com.sel)),
        PosePD(hand.frame, np.array(hand.target.translation), np.array(hand.target.rotation), float(hand.kp),
               float(hand.kd)),
        JointPD(tuple(joints), np.asarray(posture.target, dtype=float), float(posture.kp), float(posture.kd)))
    return [ReferenceCertificate(law, bounds=JointBounds.of(ctrl))]
