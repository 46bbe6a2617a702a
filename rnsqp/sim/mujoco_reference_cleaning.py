"""The independent certificate for Eq. 37 with a free base B held by a foot contact (S7), from MuJoCo's matrices.

:class:`MujocoEndLinkFreeBase` computes, at each controller tick, the generalized acceleration that
:class:`rnsqp.laws.endlink.Eq37Law` (B free) defines, from MuJoCo's own quantities only (after the loop's
``mj_forward``): ``mj_fullM``, the bias ``h = qfrc_bias - qfrc_passive`` (Coriolis, gravity, the U-joint's
dampers), ``mj_jacSite`` / ``mj_jacBody`` / ``mj_jacSubtreeCom`` and ``mj_jacDot`` (the drifts), the sites'
positions and the bodies' orientations. No Pinocchio dynamics (only the bridge's coordinate conversion), no
:mod:`rnsqp.rns`, :mod:`rnsqp.endlink` or :mod:`rnsqp.laws`, no task rows.

**What the law's acceleration is.** Eq. 37, ``ddθ = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B - C_A - G_A) +
P_Am ddθ_a``, with the bracket equal to ``M_Am ddθ`` by the upper rows of Eq. 33 — B's six unactuated
rows, the whole robot's Newton–Euler equations, here about A — and ``M_Am`` of full row rank 6 (over all
seven joints θ), says: the robot's six free-joint rows of the equation of motion hold with the foot wrench
F_B and the wall force ``f_n(t) n`` on the hand point, and ``P_Am ddθ = P_Am ddθ_a``. The law's
Lagrange-multiplier conditions add: the foot does not accelerate (the contact's damped rows), the passive
U-joint takes no torque (the lower rows of Eq. 33 with ``tau_p = 0``), and the hand's rows that fix dV_A
up to the U-joint's two free directions (the point's line, the hand's roll, the wall's normal row). So, in
MuJoCo's coordinates (free joint: linear velocity in world axes, angular in the body frame), with unknowns
``qacc`` (nv = 13) and F_B (6: world force and moment at the foot site), the law's acceleration is the
solution of the square system (19 rows)

* free-joint and passive rows of ``M qacc + h = J_f^T F_B + f_n J_p^T n``  (6 + 2),
* foot: ``J_f qacc + dJ_f/dt qvel = -kd_foot J_f qvel``  (6; site Jacobian, world axes, linear first),
* line: ``S (J_p qacc + dJ_p/dt qvel) = S (a_ref + kd (v_ref - J_p qvel) - kp (p - p_ref))``  (S the rows of y, z),
* roll: ``u^T (J_r qacc + dJ_r/dt qvel) = -kd_roll u^T J_r qvel``  (u end-link A's own x axis, world),
* wall: ``n^T (J_p qacc + dJ_p/dt qvel) = -kd_normal n^T J_p qvel``  (a plane: no curvature term),
* the RNS term (one row): ``cleaning``, ``k^T (ddθ + K_N dθ) = 0`` with k spanning ker M_Am (the damped RNS
  input ``ddθ_a = -K_N dθ``); ``cleaning-balance``, the CoP-centring row of the CoM
  ``J_c,x qacc + dJ_c,x/dt qvel = -kp (c_x - c*_x) - kd J_c,x qvel`` with ``c*_x = o_x - W_y / (m g)``,
  ``W = (p - o) x f_n(t) n`` (o the foot site, p the hand point; the law picks ``ddθ_a = s k`` for that row).

``ker M_Am`` without the end-link model: in coordinates ``w = [V_A; dθ]`` (V_A end-link A's body velocity, world
axes, at its origin) the free joint's velocity is ``qvel_b = J_Ab^-1 (V_A - J_Aθ dθ)`` (``J_A`` MuJoCo's body
Jacobian of A, ``J_Ab`` its 6 x 6 free-joint columns), so ``M_Am = J_Ab^-T (M_bθ - M_bb J_Ab^-1 J_Aθ)``, whose
kernel is that of ``M_bθ - M_bb J_Ab^-1 J_Aθ`` (the momentum the joints make with A held still). The frame and
point of A's rows change M_Am by an invertible factor only. ``tests/test_mujoco_reference.py`` checks it
against Pinocchio's end-link M_Am at random states.

The rows are equilibrated (each divided by its largest coefficient) and solved with numpy's LU; ``last_cond``
keeps the tick's condition number of the equilibrated matrix (above ``1 / RANK_RTOL`` the tick's reference is NaN,
with a warning, as at a rank drop of M_Am). The result is completed to Pinocchio's
coordinates (:meth:`rnsqp.bridge.StateBridge.a_from_qacc`) and compared on all nv rows (the foot's motion is
the law's too). Shared with the QP (the scenario's reference parameters, not computed quantities): the
sites and bodies, the line, the force ramp, the wall plane, the gains and K_N, read from the scenario's task
objects' attributes by :func:`free_base_certificates` (never their rows).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np

from .mujoco_reference import (RANK_RTOL, ReferenceCertificate, full_mass, is_singular, point_jacobians,
                               require_free_joint_first)

__all__ = ["HandRows", "CopRow", "MujocoEndLinkFreeBase", "free_base_certificates"]


@dataclass(frozen=True)
class HandRows:
    """The hand's rows of Eq. 37's free-B law (they act on end-link A only).

    ``point``: MuJoCo site of the hand point (on the line and on the wall; the wall's force acts there);
    ``path.sample(t) -> (p, v, a)`` its reference (world) [m, m/s, m/s²]; ``rows``: its servoed world rows (0..2);
    ``kp`` [1/s²], ``kd`` [1/s]. ``link``: end-link A's body; ``turn_rows``: its damped angular rows (0..2) in its
    own axes (``turn_local``) or world axes, ``kd_turn`` [1/s] (no angle target). ``plane_point`` [m],
    ``plane_normal`` (unit, toward the robot): the plane the point keeps its distance to, ``kd_normal`` [1/s].
    """

    point: str
    path: Any
    rows: tuple[int, ...]
    kp: float
    kd: float
    link: str
    turn_rows: tuple[int, ...]
    turn_local: bool
    kd_turn: float
    plane_point: np.ndarray
    plane_normal: np.ndarray
    kd_normal: float


@dataclass(frozen=True)
class CopRow:
    """The CoP-centring balance row of the CoM (``cleaning-balance``): horizontal ``row`` (0 x, 1 y), gains
    ``kp`` [1/s²], ``kd`` [1/s]; the expected wall force ``f_n(t) n`` on the hand point (module doc)."""

    row: int
    kp: float
    kd: float


class MujocoEndLinkFreeBase:
    """Eq. 37 for a free B held by a foot contact (S7) from MuJoCo (module doc). ``ddq(data)`` -> nv accelerations.

    Args:
        system: a robot with one free joint (the foot, end-link B) and hinge joints θ after it.
        foot: MuJoCo site of the foot contact (its 6-D wrench is F_B); ``kd_foot`` [1/s] its velocity damping.
        passive: the passive joints' dof indices (torque-free; MuJoCo's dof order, which is Pinocchio's).
        hand: the hand's rows (:class:`HandRows`).
        force: the normal-force reference, ``force.sample(t)[0]`` [N] (first entry).
        null_damping: K_N [1/s] of the RNS input ``ddθ_a = -K_N dθ`` (``cleaning``), or
        balance: the CoP-centring row (``cleaning-balance``); exactly one of the two.
    """

    def __init__(self, system, foot: str, kd_foot: float, passive: Sequence[int], hand: HandRows, force: Any,
                 null_damping: float | None = None, balance: CopRow | None = None):
        m = self.model = system.mj_model
        self.bridge, self.nv = system.bridge, m.nv
        self.name = f"robot {system.name!r}, end-link {hand.link!r}"
        free = require_free_joint_first(m, f"MuJoCo end-link reference ({self.name}), Eq. 37 for a free B (the foot)")
        if (null_damping is None) == (balance is None):
            raise ValueError(f"MuJoCo end-link reference ({self.name}): give exactly one of null_damping= (K_N) "
                             "and balance= (the CoP row)")
        self.b, self.th = np.arange(6), np.arange(6, m.nv)
        self.passive = np.array(passive, dtype=int)
        if self.passive.size == 0 or self.passive.min() < 6 or self.passive.max() >= m.nv:
            raise ValueError(f"MuJoCo end-link reference ({self.name}): passive dofs {passive} must be joints after "
                             "the free joint")
        self.foot, self.kd_foot = m.site(foot).id, float(kd_foot)  # KeyError names a missing site
        self.foot_body = int(m.site_bodyid[self.foot])
        if self.foot_body != int(m.jnt_bodyid[free]):
            raise ValueError(f"MuJoCo end-link reference ({self.name}): site {foot!r} is not on the free body")
        self.point = m.site(hand.point).id
        self.link = m.body(hand.link).id
        self.hand, self.force = hand, force
        self.n = np.asarray(hand.plane_normal, float) / np.linalg.norm(hand.plane_normal)
        self.null_damping, self.balance = null_damping, balance
        n_rows = 6 + len(self.passive) + 6 + len(hand.rows) + len(hand.turn_rows) + 1 + 1
        if n_rows != m.nv + 6:
            raise ValueError(f"MuJoCo end-link reference ({self.name}): {n_rows} rows for {m.nv + 6} unknowns "
                             "(qacc and F_B): the hand's rows and the passive joints do not fix the law")
        self.mass = float(m.body_mass[1:].sum())
        self.g = -float(m.opt.gravity[2])
        self.last_cond = np.nan

    def reset(self) -> None:  # stateless
        pass

    # ---- MuJoCo's Jacobians -----------------------------------------------------------------------
    def coupling_inertia(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray:
        """M_Am (6 x n_θ; rows force and moment at A's origin, world axes) from MuJoCo's M and A's body
        Jacobian: ``J_Ab^-T (M_bθ - M_bb J_Ab^-1 J_Aθ)`` (module doc)."""
        J = np.zeros((6, self.nv))
        mujoco.mj_jacBody(self.model, data, J[:3], J[3:], self.link)
        b, th = self.b, self.th
        return np.linalg.solve(J[:, b].T, M[np.ix_(b, th)] - M[np.ix_(b, b)] @ np.linalg.solve(J[:, b], J[:, th]))

    def kernel(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray | None:
        """Unit vector spanning ker M_Am over θ (module doc), or None at a rank drop (with a warning)."""
        _, s, Vt = np.linalg.svd(self.coupling_inertia(data, M))
        if is_singular(self.name, s, 6):
            return None
        return Vt[-1]

    def _com(self, data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Whole-body CoM (world) [m], its Jacobian (3 x nv) and drift dJ_c/dt qvel [m/s²], from MuJoCo's bodies."""
        m, nv = self.model, self.nv
        Jc, Jd = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSubtreeCom(m, data, Jc, 0)
        drift = np.zeros(3)
        for body in range(1, m.nbody):
            mujoco.mj_jacDot(m, data, Jd, None, data.xipos[body], body)
            drift += m.body_mass[body] * (Jd @ data.qvel)
        return data.subtree_com[0].copy(), Jc, drift / self.mass

    # ---- the law -----------------------------------------------------------------------------------
    def qacc(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration at ``data``'s state, MuJoCo coordinates (nv) [m/s² | rad/s²]."""
        m, nv, t, hd, qv = self.model, self.nv, float(data.time), self.hand, data.qvel
        M = full_mass(m, data)
        h = data.qfrc_bias - data.qfrc_passive
        k = self.kernel(data, M)
        if k is None:
            return np.full(nv, np.nan)
        Jf, Jfd = point_jacobians(self.model, data, site=self.foot)
        Jp, Jpd = point_jacobians(self.model, data, site=self.point)
        Jp, Jpd = Jp[:3], Jpd[:3]
        JA, JAd = self._angular(data)
        p, v, n = data.site_xpos[self.point].copy(), Jp @ qv, self.n
        f_n = float(np.asarray(self.force.sample(t)[0], float).ravel()[0])
        p_ref, v_ref, a_ref = (np.asarray(x, float) for x in hd.path.sample(t))
        a_line = a_ref + hd.kd * (v_ref - v) - hd.kp * (p - p_ref)
        R = data.xmat[self.link].reshape(3, 3)
        axes = (R if hd.turn_local else np.eye(3))[:, list(hd.turn_rows)].T  # rows: the damped axes, world
        rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (coefficients of qacc, of F_B, right side)
        u = np.concatenate([self.b, self.passive])
        rows.append((M[u], -Jf[:, u].T, f_n * (Jp[:, u].T @ n) - h[u]))  # the free-joint and passive EoM rows
        rows.append((Jf, np.zeros((6, 6)), -Jfd @ qv - self.kd_foot * (Jf @ qv)))  # the foot still
        S = list(hd.rows)
        rows.append((Jp[S], np.zeros((len(S), 6)), (a_line - Jpd @ qv)[S]))  # the line
        rows.append((axes @ JA, np.zeros((len(axes), 6)), -axes @ (JAd @ qv) - hd.kd_turn * (axes @ (JA @ qv))))  # roll
        rows.append((n @ Jp, np.zeros(6), -n @ (Jpd @ qv) - hd.kd_normal * (n @ v)))  # the wall's normal row
        if self.balance is None:  # k^T (ddθ - ddθ_a) = 0, ddθ_a = -K_N dθ
            a_k = np.zeros(nv)
            a_k[self.th] = k
            rows.append((a_k, np.zeros(6), -self.null_damping * (k @ qv[self.th])))
        else:
            rows.append(self._cop_row(data, t, f_n, p, n))
        A = np.vstack([np.column_stack([np.atleast_2d(a), np.atleast_2d(f)]) for a, f, _ in rows])
        rhs = np.concatenate([np.atleast_1d(r) for _, _, r in rows])
        scale = np.abs(A).max(axis=1)
        A, rhs = A / scale[:, None], rhs / scale
        self.last_cond = float(np.linalg.cond(A))
        if not self.last_cond < 1.0 / RANK_RTOL:
            warnings.warn(f"MuJoCo end-link reference ({self.name}): the law's conditions are singular (cond "
                          f"{self.last_cond:.3g} at t = {t:.4f} s): the hand's rows, the foot and the RNS row do not "
                          "fix q̈; this tick's reference is NaN", stacklevel=2)
            return np.full(nv, np.nan)
        return np.linalg.solve(A, rhs)[:nv]

    def _angular(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Angular (J, dJ/dt) of end-link A's body, 3 x nv each (world axes)."""
        J, Jd = np.zeros((3, self.nv)), np.zeros((3, self.nv))
        mujoco.mj_jacBody(self.model, data, None, J, self.link)
        mujoco.mj_jacDot(self.model, data, None, Jd, data.xpos[self.link], self.link)
        return J, Jd

    def _cop_row(self, data, t: float, f_n: float, p: np.ndarray, n: np.ndarray):
        """The CoM row that puts the foot's CoP on its site (module doc)."""
        c, Jc, drift = self._com(data)
        o = data.site_xpos[self.foot]
        W = np.cross(p - o, f_n * n)
        target = np.array([o[0] - W[1] / (self.mass * self.g), o[1] + W[0] / (self.mass * self.g)])
        r, bal = self.balance.row, self.balance
        return Jc[r], np.zeros(6), -bal.kp * (c[r] - target[r]) - bal.kd * (Jc[r] @ data.qvel) - drift[r]

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration in Pinocchio's coordinates (nv), for comparison with a plan."""
        q = self.bridge.q_from_qpos(data.qpos)
        v = self.bridge.v_from_qvel(q, data.qvel)
        return self.bridge.a_from_qacc(q, v, self.qacc(data))


def free_base_certificates(system, partition: str, foot: Any, motion: Any, turn: Any, wall: Any, force: Any,
                           null: Any) -> list[ReferenceCertificate]:
    """The S7 certificate from the scenario's task objects' parameters (frames, references, gains; never their rows):
    ``partition`` the end-link partition's name (end-link A = its ``link``, its passive joints), ``foot`` the foot
    contact (``frame``, ``kd``), ``motion`` the hand point's PD (``frame``, ``target``, ``sel``, world rows), ``turn``
    the end-link's damped rotation (``frame``, ``sel``, ``reference``, ``kd``, ``kp`` 0),
    ``wall`` the frictionless sliding contact on a plane (``frame`` = the motion's, ``surface``, ``kd``),
    ``force`` the normal-force task (``target``), ``null`` K_N's damping (``gain``) or the CoP-centring task
    (``kp``, ``kd``, ``sel``, its wall force being ``wall``'s expected one). Raises naming what does not fit."""
    what = f"MuJoCo end-link reference (robot {system.name!r})"
    p = system.partition(partition)
    if wall.frame != motion.frame or getattr(wall, "mu", None) != 0.0 or not hasattr(wall.surface, "n"):
        raise ValueError(f"{what}: the wall must be a frictionless sliding contact of the motion's point on a plane")
    if p.link != turn.frame:
        raise ValueError(f"{what}: the damped rotation is of {turn.frame!r}, not of end-link A {p.link!r}")
    if motion.reference != "world" or max(motion.sel) > 2 or min(turn.sel) < 3 or turn.kp != 0.0:
        raise ValueError(f"{what}: the hand's rows must be world position rows and damped angular rows (kp 0)")
    if hasattr(null, "gain"):
        extra = dict(null_damping=float(null.gain))
    elif hasattr(null, "foot_frame") and null.foot_frame == foot.frame and len(null.sel) == 1:
        extra = dict(balance=CopRow(int(null.sel[0]), float(null.kp), float(null.kd)))
    else:
        raise ValueError(f"{what}: the RNS input {null!r} is neither K_N's damping nor one CoP-centring row")
    hand = HandRows(motion.frame, motion.target, tuple(int(i) for i in motion.sel), float(motion.kp),
                    float(motion.kd), turn.frame, tuple(int(i) - 3 for i in turn.sel), turn.reference == "local",
                    float(turn.kd), wall.surface.point, wall.surface.n, float(wall.kd))
    return [ReferenceCertificate(MujocoEndLinkFreeBase(system, foot.frame, float(foot.kd), p.passive, hand,
                                                       force.target, **extra))]
