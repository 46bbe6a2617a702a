"""The independent certificate for Eq. 30 (S4, humanoid upper body on a flexible base) from MuJoCo's matrices.

:class:`MujocoCompensation` computes, at each controller tick, the acceleration that
:class:`rnsqp.laws.compensation.CompensationLaw` defines, with or without the static balance (:class:`StaticLoad`),
from MuJoCo's own quantities only (after the loop's ``mj_forward``):

* ``M`` from ``mj_fullM``; the bias ``h = qfrc_bias - qfrc_passive`` (Coriolis, gravity, the base's springs
  and dampers); gravity alone as ``qfrc_bias`` at zero velocity (a scratch ``MjData``), so Eq. 29's ``N`` (the
  scenario's ``nonlinear="coriolis"``: Coriolis of the base rows) is ``(qfrc_bias - g)_b``;
* the base state: the flexible base joints' ``qvel`` (``V_b``) and the hand site's world Jacobian and its rate
  (``mj_jacSite``, ``mj_jacDot``), position, velocity ``J qvel`` and drift ``dJ/dt qvel``;
* joint positions ``qpos - qpos0`` (Pinocchio's convention for hinges), velocities ``qvel``.

The law, with b the base rows, h the held joints, r the task arm, c the compensating joints:

    dV_b = M_bb^-1 (-h_b - (G_c V_b - N))                              (Eq. 29 once Eq. 30 holds)
    a_task = a_ref + kd (v_ref - J qvel) - kp (p - p_ref) - dJ/dt qvel - J_b dV_b - J_h ddq_h
    ddq_r = J_r^+ (a_task - J_c ddq_c) + (I - J_r^+ J_r) a_r           (the task arm's resolved acceleration)
    ddq_c = M_bc^+ (G_c V_b - N - M_bh ddq_h - M_br ddq_r) + P_bc a_c  (Eq. 30, P_bc a_c its RNS input)

with ``ddq_h``, ``a_r``, ``a_c`` the held joints', the task arm's and the compensating posture's plain PD
accelerations ``kp (q* - q) - kd dq``. ``ddq_r`` and ``ddq_c`` are solved together (one square linear system;
``J_c = 0`` when the compensating set does not carry the hand, e.g. the left arm). With a static balance
(``upper-body-torso``; :class:`StaticLoad`) the RNS input ``xi = P_bc a_c`` is corrected by the least-squares
step ``xi + B^+ (w - B xi)`` that meets, inside ker M_bc, the rows ``J_xy ddq = -kp (c_xy - c*) - kd J_xy v_bar
- dJ_xy/dt v_bar`` of the whole-body centre of mass with the base frozen at its reference angles and at rest
(``q_bar``, ``v_bar``); ``B`` is those rows over xi through the solved system. From MuJoCo: ``c_xy`` its
``subtree_com`` of the world body at ``q_bar``, ``J_xy`` ``mj_jacSubtreeCom`` with the base columns zeroed, the
drift the bodies' ``mj_jacDot`` at their centres of mass weighted by ``body_mass``, ``c*`` the centre of mass
at the reference configuration. The pseudoinverses and
projectors are this module's own SVDs; the base rows are then completed with MuJoCo's unactuated base rows
``M_bb dV_b = -h_b - M_b,rest qacc_rest`` (they equal Eq. 29's prediction when Eq. 30 holds exactly, so the
plan's base rows are checked against MuJoCo's equations of motion). No Pinocchio dynamics (only the bridge's
coordinate conversion), no :mod:`rnsqp.rns`, no :mod:`rnsqp.laws`, no task rows.

Shared with the QP (the scenario's reference parameters, not computed quantities): the hand site and its path
``sample(t) -> (p, v, a)`` [m, m/s, m/s²], the hand gains ``kp`` [1/s²], ``kd`` [1/s], the damping gain ``G_c``
[N·m·s/rad], the postures' joints, targets [rad] and gains, the partition's index sets; the static balance's
base joints, reference configuration and gains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from .mujoco_reference import ONE_DOF, ReferenceCertificate, full_mass, is_singular

__all__ = ["JointPD", "StaticLoad", "MujocoCompensation", "compensation_certificates"]


@dataclass(frozen=True)
class JointPD:
    """A plain joint PD ``kp (target - q) - kd dq`` [rad/s²] on named hinge joints (constant target [rad])."""

    joints: tuple[str, ...]
    target: np.ndarray
    kp: float
    kd: float

    @classmethod
    def of(cls, posture: Any) -> "JointPD":
        """The parameters of a Posture-like task (``joints``, ``target``, ``kp``, ``kd``), nothing of its rows."""
        return cls(tuple(posture.joints), np.asarray(posture.target, dtype=float), float(posture.kp), float(posture.kd))


@dataclass(frozen=True)
class StaticLoad:
    """The static balance's parameters: ``base_joints`` (names), ``reference_q`` (Pinocchio configuration whose
    base angles freeze the base and whose centre of mass is the target), ``kp`` [1/s²], ``kd`` [1/s]."""

    base_joints: tuple[str, ...]
    reference_q: np.ndarray
    kp: float
    kd: float

    @classmethod
    def of(cls, task: Any, system) -> "StaticLoad":
        """The parameters of a StaticBalance-like task, nothing of its rows or its (Pinocchio) target; its
        ``reference_q`` None means the system's home keyframe, as for the task."""
        q = system.keyframe().q if task.reference_q is None else task.reference_q
        return cls(tuple(task.base_joints), np.asarray(q, dtype=float), float(task.kp), float(task.kd))


class MujocoCompensation:
    """Eq. 30 with the task arm's hand law, from MuJoCo (module doc). ``ddq(data)`` -> nv accelerations.

    Args:
        system: a robot without a free joint (MuJoCo's and Pinocchio's coordinates then coincide).
        partition: base rows b (the flexible base) and active joints c (the compensating set).
        site: the hand's MuJoCo site; ``path.sample(t) -> (p, v, a)`` its reference (world) [m, m/s, m/s²].
        kp, kd: the hand's PD gains [1/s², 1/s]. G: the damping gain G_c (n_base x n_base) [N·m·s/rad].
        task_posture: the task arm's joints r and their PD (projected onto ker J_r).
        comp_posture: the compensating joints (a permutation of the partition's active set) and their PD.
        hold: the held joints h and their PD, or None.
        balance: the static balance met inside ker M_bc (module doc), or None.
    """

    def __init__(self, system, partition, site: str, path: Any, kp: float, kd: float, G: np.ndarray,
                 task_posture: JointPD, comp_posture: JointPD, hold: JointPD | None = None,
                 balance: StaticLoad | None = None):
        m = self.model = system.mj_model
        self.nv, self.name = m.nv, f"robot {system.name!r}, partition {partition.name!r}"
        if system.bridge.free or partition.eliminate:
            raise ValueError(f"MuJoCo reference ({self.name}): Eq. 30's reference needs an elastic base of "
                             "hinge/slide joints and no eliminated rows")
        self.b = np.array(partition.base, dtype=int)
        self.G = np.asarray(G, dtype=float)
        if self.G.shape != (len(self.b), len(self.b)):
            raise ValueError(f"MuJoCo reference ({self.name}): G has shape {self.G.shape}, expected "
                             f"({len(self.b)}, {len(self.b)})")
        self.pd = {"r": task_posture, "c": comp_posture, "h": hold or JointPD((), np.zeros(0), 0.0, 0.0)}
        for pd in self.pd.values():
            if pd.target.shape != (len(pd.joints),):
                raise ValueError(f"MuJoCo reference ({self.name}): target of {pd.joints} has shape {pd.target.shape}")
        self.idx = {k: self._dofs(pd.joints) for k, pd in self.pd.items()}
        if sorted(self.idx["c"]) != sorted(partition.active):
            raise ValueError(f"MuJoCo reference ({self.name}): compensating posture joints {comp_posture.joints} "
                             f"are not the partition's active joints")
        used = np.concatenate([self.b, self.idx["h"], self.idx["r"], self.idx["c"]])
        if len(set(used.tolist())) != len(used) or len(used) != self.nv:
            raise ValueError(f"MuJoCo reference ({self.name}): base, held, task and compensating joints must "
                             f"split the {self.nv} dofs, got indices {sorted(used.tolist())}")
        self.site = m.site(site).id
        self.site_body = int(m.site_bodyid[self.site])
        self.path, self.kp, self.kd = path, float(kp), float(kd)
        self._qadr = m.jnt_qposadr[m.dof_jntid]  # one coordinate per dof (no free joint)
        self._scratch = mujoco.MjData(m)
        self.balance = balance
        if balance is not None:
            self._bal_dofs = self._dofs(balance.base_joints)
            self._bal_qadr = m.jnt_qposadr[m.dof_jntid[self._bal_dofs]]
            d = self._scratch
            d.qpos[:] = system.bridge.qpos_from_q(balance.reference_q)
            mujoco.mj_fwdPosition(m, d)
            self._ref_qpos, self._com_ref = d.qpos.copy(), d.subtree_com[0, :2].copy()

    def _dofs(self, joints: tuple[str, ...]) -> np.ndarray:
        """MuJoCo dof addresses of named one-dof joints (an unknown name raises, naming it)."""
        out = []
        for j in joints:
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)
            if jid < 0 or int(self.model.jnt_type[jid]) not in ONE_DOF:
                raise ValueError(f"MuJoCo reference ({self.name}): no hinge or slide joint named {j!r}")
            out.append(int(self.model.jnt_dofadr[jid]))
        return np.array(out, dtype=int)

    @classmethod
    def from_tasks(cls, system, partition, hand: Any, G: np.ndarray, task_posture: Any, comp_posture: Any,
                   hold: Any = None, balance: Any = None) -> "MujocoCompensation":
        """From the scenario's task objects, reading only their parameters: the hand's ``frame``, ``target``
        (its path), ``kp``, ``kd``; each posture's ``joints``, ``target``, ``kp``, ``kd`` (:meth:`JointPD.of`);
        the balance's (:meth:`StaticLoad.of`)."""
        return cls(system, partition, hand.frame, hand.target, hand.kp, hand.kd, G, JointPD.of(task_posture),
                   JointPD.of(comp_posture), None if hold is None else JointPD.of(hold),
                   None if balance is None else StaticLoad.of(balance, system))

    def _balance_rows(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(J_xy, w): the static balance's rows over qacc (2 x nv, base columns zero) and right-hand side."""
        m, d, bal = self.model, self._scratch, self.balance
        d.qpos[:] = data.qpos
        d.qpos[self._bal_qadr] = self._ref_qpos[self._bal_qadr]  # q_bar: the base at its reference angles
        d.qvel[:] = data.qvel
        d.qvel[self._bal_dofs] = 0.0  # v_bar: the base at rest
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        J, Jd = np.zeros((3, self.nv)), np.zeros((3, self.nv))
        mujoco.mj_jacSubtreeCom(m, d, J, 0)  # the whole body's centre of mass
        J[:, self._bal_dofs] = 0.0
        drift = np.zeros(3)
        for i in range(1, m.nbody):  # d(J_com)/dt v_bar = sum_i m_i dJ_i/dt v_bar / sum_i m_i
            mujoco.mj_jacDot(m, d, Jd, None, d.xipos[i], i)
            drift += m.body_mass[i] * (Jd @ d.qvel)
        drift /= float(np.sum(m.body_mass[1:]))
        w = -bal.kp * (d.subtree_com[0, :2] - self._com_ref) - bal.kd * (J[:2] @ d.qvel) - drift[:2]
        return J[:2], w

    def reset(self) -> None:  # stateless
        pass

    def _pinv(self, what: str, A: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(A^+, I - A^+ A) for a full-row-rank A (own SVD); None (with a warning) when A drops rank."""
        U, s, Vt = np.linalg.svd(A, full_matrices=True)
        r = A.shape[0]
        if is_singular(f"{self.name}, {what}", s, r):
            return None
        K = Vt[r:].T  # orthonormal basis of ker A
        return (Vt[:r].T / s) @ U.T, K @ K.T

    def qacc(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration at ``data``'s state (nv) [rad/s²]; NaN at a rank drop of J_r or M_bc."""
        m, nv, b = self.model, self.nv, self.b
        h_i, r, c = self.idx["h"], self.idx["r"], self.idx["c"]
        M = full_mass(m, data)
        bias = data.qfrc_bias - data.qfrc_passive
        d = self._scratch  # gravity alone: the bias at zero velocity
        d.qpos[:] = data.qpos
        d.qvel[:] = 0.0
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        N = (data.qfrc_bias - d.qfrc_bias)[b]  # Coriolis of the base rows (Eq. 29's N, nonlinear="coriolis")
        q, v = data.qpos[self._qadr] - m.qpos0[self._qadr], data.qvel
        a = {k: pd.kp * (pd.target - q[self.idx[k]]) - pd.kd * v[self.idx[k]] for k, pd in self.pd.items()}
        wanted = self.G @ v[b] - N  # Eq. 30's base-row force of the prescribed and compensating joints
        dV_b = np.linalg.solve(M[np.ix_(b, b)], -bias[b] - wanted)
        J, Jd = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, data, J, None, self.site)
        mujoco.mj_jacDot(m, data, Jd, None, data.site_xpos[self.site], self.site_body)
        p_ref, v_ref, a_ref = (np.asarray(x, dtype=float) for x in self.path.sample(float(data.time)))
        a_hand = (a_ref + self.kd * (v_ref - J @ v) - self.kp * (data.site_xpos[self.site] - p_ref) - Jd @ v
                  - J[:, b] @ dV_b - J[:, h_i] @ a["h"])
        jr, mc = self._pinv("hand Jacobian J_r", J[:, r]), self._pinv("coupling inertia M_bc", M[np.ix_(b, c)])
        if jr is None or mc is None:
            return np.full(nv, np.nan)
        (Jr_pinv, P_r), (Mbc_pinv, P_bc) = jr, mc
        # [I, J_r^+ J_c; M_bc^+ M_br, I] [ddq_r; ddq_c]
        #   = [J_r^+ a_hand + P_r a_r; M_bc^+ (wanted - M_bh ddq_h) + P_bc a_c]
        nr, nc = len(r), len(c)
        A = np.block([[np.eye(nr), Jr_pinv @ J[:, c]], [Mbc_pinv @ M[np.ix_(b, r)], np.eye(nc)]])
        rhs = np.concatenate([Jr_pinv @ a_hand + P_r @ a["r"],
                              Mbc_pinv @ (wanted - M[np.ix_(b, h_i)] @ a["h"]) + P_bc @ a["c"]])
        x = np.linalg.solve(A, rhs)
        if self.balance is not None:  # xi -> xi + B^+ (w - B xi): the balance in least squares inside ker M_bc
            T = np.linalg.solve(A, np.vstack([np.zeros((nr, nc)), P_bc]))  # d[ddq_r; ddq_c] / d xi
            Jg, w = self._balance_rows(data)
            rc = np.concatenate([r, c])
            B = Jg[:, rc] @ T
            Bp = self._pinv("static balance rows", B)
            if Bp is None:
                return np.full(nv, np.nan)
            x = x + T @ (Bp[0] @ (w - Jg[:, h_i] @ a["h"] - Jg[:, rc] @ x))
        out = np.zeros(nv)
        out[h_i], out[r], out[c] = a["h"], x[:nr], x[nr:]
        rest = np.concatenate([h_i, r, c])
        out[b] = -np.linalg.solve(M[np.ix_(b, b)], M[np.ix_(b, rest)] @ out[rest] + bias[b])  # MuJoCo's base rows
        return out

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration in Pinocchio's coordinates (the same as MuJoCo's on this robot)."""
        return self.qacc(data)


def compensation_certificates(system, partition, hand: Any, G: np.ndarray, task_posture: Any, comp_posture: Any,
                              hold: Any = None, balance: Any = None) -> list[ReferenceCertificate]:
    """``[ReferenceCertificate(MujocoCompensation.from_tasks(...))]``: a compensation stack's certificate (a list,
    as :class:`rnsqp.sim.scenario.Setup` takes it)."""
    return [ReferenceCertificate(MujocoCompensation.from_tasks(system, partition, hand, G, task_posture,
                                                               comp_posture, hold, balance))]
