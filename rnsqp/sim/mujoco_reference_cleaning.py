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

**The pad hand** (``hand="pad"``: a flat 50 x 50 mm pad, site ``pad_center`` on the wall face, the line on the site
``hand``). Its stack changes four rows and adds two unknowns (:class:`PadRows`, :class:`WallFriction`; 21 rows):

* the wall's force acts at the contact site, ``f_n d`` with friction fed forward against the *planned* sliding
  velocity u(t) (the line's): ``d = n - mu u_t / sqrt(|u_t|² + v_s²)`` (:meth:`MujocoEndLinkFreeBase.force_direction`;
  ``d = n`` while the line is at rest), and the wall's moments ``m = (m1, m2)`` about the pad's tangents t1, t2 act
  on A through its angular Jacobian: ``... + f_n J_c^T d + J_w^T [t1 t2] m`` in the free-joint and passive rows
  (``cleaning-balance``: ``W = (p_c - o) x f_n d``, p_c the contact site, the CoP-centring task's expected wrench);
* the wall's normal row is the contact site's (not the line point's);
* the pad kept flat: ``t_i^T (J_w qacc + dJ_w/dt qvel) = -kd_pad t_i^T J_w qvel`` (2 rows; t1 the pad site's y axis
  projected on the wall, ``t2 = n x t1``, from ``site_xmat``);
* the turn row is the spin about the wall normal (world x) with a PD to the home orientation:
  ``u^T (J_w qacc + dJ_w/dt qvel) = -kd u^T J_w qvel - kp u^T R log(R*^T R)`` (R A's ``xmat``, R* its value at
  the home keyframe, computed here from MuJoCo; any frame on A has A's world angle error).

The pad's CoP rows ``|m1| <= a2 f_n``, ``|m2| <= a1 f_n`` are inequalities of the plan: on a tick where the plan
names none binding they are inactive and the law is the equality system above; :class:`WrenchCertificate`
reports the reference's CoP as a fraction of the pad's half-size (measured <= 0.51 on every tick). With the pad,
foot (6), line (2), spin, normal, tilt (2) and RNS rows are 13 rows on q̈ alone: q̈ is fixed by kinematics and
the equation of motion only decides the multipliers (F_B, m). So f_n and the friction do not move q̈ on
``cleaning`` (on ``cleaning-balance`` they do, through the balance point c*); :class:`WrenchCertificate` compares
the plan's multipliers too, which they do move.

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
objects' attributes by :func:`free_base_certificates` (never their rows); with the pad, the friction's mu, v_s and
planned velocity (the line) and the pad's site, half-sizes and kd too.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from .mujoco_reference import (METRIC, RANK_RTOL, ReferenceCertificate, _worse, full_mass, is_singular,
                               point_jacobians, require_free_joint_first)

__all__ = ["HandRows", "WallFriction", "PadRows", "CopRow", "MujocoEndLinkFreeBase", "WrenchCertificate", "WRENCH",
           "free_base_certificates"]


@dataclass(frozen=True)
class HandRows:
    """The hand's rows of Eq. 37's free-B law (they act on end-link A only).

    ``point``: MuJoCo site of the hand point (on the line and on the wall; the wall's force acts there);
    ``path.sample(t) -> (p, v, a)`` its reference (world) [m, m/s, m/s²]; ``rows``: its servoed world rows (0..2);
    ``kp`` [1/s²], ``kd`` [1/s]. ``link``: end-link A's body; ``turn_rows``: its damped angular rows (0..2) in its
    own axes (``turn_local``) or world axes, ``kd_turn`` [1/s], and ``kp_turn`` [1/s²] toward ``turn_target`` (A's
    world orientation, 3 x 3; only with ``kp_turn`` > 0: the ball's roll is damped only, the pad's spin a PD).
    ``plane_point`` [m], ``plane_normal`` (unit, toward the robot): the wall plane; ``contact``: the site where the
    wall's force acts and whose normal speed is damped (``kd_normal`` [1/s]); None: ``point`` (the ball's centre).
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
    kp_turn: float = 0.0
    turn_target: np.ndarray | None = None
    contact: str | None = None


@dataclass(frozen=True)
class WallFriction:
    """Kinetic Coulomb friction fed forward against the *planned* sliding velocity (the pad hand;
    :class:`rnsqp.tasks.sliding_contact_feedforward.FeedforwardSlidingContact`): the wall's force on the robot at
    the contact point is ``f_n d``, ``d = n - mu u_t / sqrt(|u_t|² + v_s²)``, ``u = velocity.sample(t)[1]`` [m/s]
    (world) and ``u_t = u - (n·u) n``; ``mu`` (dimensionless), ``slip_speed`` v_s [m/s]."""

    mu: float
    slip_speed: float
    velocity: Any


@dataclass(frozen=True)
class PadRows:
    """A flat pad kept flat on the wall (:class:`rnsqp.tasks.pad_tilt.PadTilt`): ``site`` on end-link A (its y axis
    projected on the wall gives t1, ``t2 = n x t1``, world), ``half_size`` (a1, a2) [m] along t1, t2, ``kd`` [1/s]
    of the tilt rates. Rows ``t_i^T (J_w qacc + dJ_w/dt qvel) = -kd t_i^T J_w qvel``; unknowns the wall's moments
    m = (m1, m2) [N·m] about t1, t2 on A; the CoP box ``|m1| <= a2 f_n``, ``|m2| <= a1 f_n`` (inequalities of the
    plan, checked not to bind: :attr:`MujocoEndLinkFreeBase.cop_ratio_max`)."""

    site: str
    half_size: tuple[float, float]
    kd: float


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
        friction: the wall's Coulomb friction fed forward (:class:`WallFriction`; None: frictionless).
        pad: a flat pad's tilt rows and moments (:class:`PadRows`; None: a point contact, the ball).

    After each :meth:`qacc`: ``last_cond`` (the equilibrated system's condition number) and ``last_wrench`` (F_B,
    world force [N] and moment [N·m] at the foot site, then the pad's m [N·m]; :meth:`wrench`).
    """

    def __init__(self, system, foot: str, kd_foot: float, passive: Sequence[int], hand: HandRows, force: Any,
                 null_damping: float | None = None, balance: CopRow | None = None,
                 friction: WallFriction | None = None, pad: PadRows | None = None):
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
        self.link = m.body(hand.link).id
        self.point = m.site(hand.point).id
        self.contact = m.site(hand.contact or hand.point).id
        self.pad_site = None if pad is None else m.site(pad.site).id
        for site in (self.point, self.contact, self.pad_site):
            if site is not None and int(m.site_bodyid[site]) != self.link:
                raise ValueError(f"MuJoCo end-link reference ({self.name}): site {m.site(site).name!r} is not on "
                                 "end-link A (the hand's rows act on A only)")
        if hand.kp_turn != 0.0 and hand.turn_target is None:
            raise ValueError(f"MuJoCo end-link reference ({self.name}): kp_turn needs turn_target (A's orientation)")
        self.hand, self.force, self.friction, self.pad = hand, force, friction, pad
        self.n = np.asarray(hand.plane_normal, float) / np.linalg.norm(hand.plane_normal)
        self.null_damping, self.balance = null_damping, balance
        self.n_wrench = 6 + (0 if pad is None else 2)  # the multipliers: F_B, and the pad's two moments
        n_rows = (6 + len(self.passive) + 6 + len(hand.rows) + len(hand.turn_rows) + 1 + 1
                  + (0 if pad is None else 2))
        if n_rows != m.nv + self.n_wrench:
            raise ValueError(f"MuJoCo end-link reference ({self.name}): {n_rows} rows for {m.nv + self.n_wrench} "
                             "unknowns (qacc and the contact wrenches): the hand's rows and the passive joints do not "
                             "fix the law")
        self.mass = float(m.body_mass[1:].sum())
        self.g = -float(m.opt.gravity[2])
        self.last_cond = np.nan
        self.last_wrench = np.full(self.n_wrench, np.nan)
        self._solved: tuple = (np.nan, None)  # (f_n, the state) of the last solve, for :meth:`wrench`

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

    def force_direction(self, t: float) -> np.ndarray:
        """The wall's force on the robot per newton of normal force (world, 3): ``n``, or with friction fed forward
        ``n - mu u_t / sqrt(|u_t|² + v_s²)`` at the planned velocity u(t) (:class:`WallFriction`)."""
        n, fr = self.n, self.friction
        if fr is None:
            return n.copy()
        u = np.asarray(fr.velocity.sample(t)[1], float).reshape(3)
        u_t = u - (n @ u) * n
        return n - fr.mu * u_t / np.sqrt(u_t @ u_t + fr.slip_speed**2)

    def pad_tangents(self, data: mujoco.MjData) -> np.ndarray:
        """3 x 2 [t1 t2] (world): the pad site's y axis projected on the wall, and ``n x t1``."""
        y = data.site_xmat[self.pad_site].reshape(3, 3)[:, 1]
        t1 = y - (self.n @ y) * self.n
        t1 = t1 / np.linalg.norm(t1)
        return np.column_stack([t1, np.cross(self.n, t1)])

    # ---- the law -----------------------------------------------------------------------------------
    def qacc(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration at ``data``'s state, MuJoCo coordinates (nv) [m/s² | rad/s²]."""
        m, nv, t, hd, qv, nw = self.model, self.nv, float(data.time), self.hand, data.qvel, self.n_wrench
        M = full_mass(m, data)
        h = data.qfrc_bias - data.qfrc_passive
        k = self.kernel(data, M)
        if k is None:
            self.last_wrench, self._solved = np.full(nw, np.nan), (np.nan, self._state_key(data))
            return np.full(nv, np.nan)
        Jf, Jfd = point_jacobians(self.model, data, site=self.foot)
        Jp, Jpd = (x[:3] for x in point_jacobians(self.model, data, site=self.point))
        Jc, Jcd = (Jp, Jpd) if self.contact == self.point else (
            x[:3] for x in point_jacobians(self.model, data, site=self.contact))
        JA, JAd = self._angular(data)
        p, v, n = data.site_xpos[self.point].copy(), Jp @ qv, self.n
        f_n = float(np.asarray(self.force.sample(t)[0], float).ravel()[0])
        d = self.force_direction(t)
        p_ref, v_ref, a_ref = (np.asarray(x, float) for x in hd.path.sample(t))
        a_line = a_ref + hd.kd * (v_ref - v) - hd.kp * (p - p_ref)
        R = data.xmat[self.link].reshape(3, 3)
        axes = (R if hd.turn_local else np.eye(3))[:, list(hd.turn_rows)].T  # rows: the turn axes, world
        a_turn = -axes @ (JAd @ qv) - hd.kd_turn * (axes @ (JA @ qv))
        if hd.kp_turn != 0.0:  # the angle error R log(R*^T R), world axes (EndLinkMotion's)
            a_turn = a_turn - hd.kp_turn * (axes @ (R @ Rotation.from_matrix(hd.turn_target.T @ R).as_rotvec()))

        def kin(a, rhs):  # a row on qacc alone (no multiplier)
            a = np.atleast_2d(a)
            return a, np.zeros((a.shape[0], nw)), rhs

        u = np.concatenate([self.b, self.passive])
        Jw = Jf[:, u].T  # the multipliers' generalized forces on the free-joint and passive rows
        Tp = None if self.pad is None else self.pad_tangents(data)
        if Tp is not None:
            Jw = np.hstack([Jw, JA[:, u].T @ Tp])
        rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (coefficients of qacc, of the wrench, right side)
        rows.append((M[u], -Jw, f_n * (Jc[:, u].T @ d) - h[u]))  # the free-joint and passive EoM rows
        rows.append(kin(Jf, -Jfd @ qv - self.kd_foot * (Jf @ qv)))  # the foot still
        S = list(hd.rows)
        rows.append(kin(Jp[S], (a_line - Jpd @ qv)[S]))  # the line
        rows.append(kin(axes @ JA, a_turn))  # the hand's turn: the ball's damped roll, the pad's spin PD
        rows.append(kin(n @ Jc, -n @ (Jcd @ qv) - hd.kd_normal * (n @ (Jc @ qv))))  # the wall's normal row
        if Tp is not None:  # the pad kept flat: no tilt acceleration about t1, t2 (damped)
            rows.append(kin(Tp.T @ JA, -Tp.T @ (JAd @ qv) - self.pad.kd * (Tp.T @ (JA @ qv))))
        if self.balance is None:  # k^T (ddθ - ddθ_a) = 0, ddθ_a = -K_N dθ
            a_k = np.zeros(nv)
            a_k[self.th] = k
            rows.append(kin(a_k, -self.null_damping * (k @ qv[self.th])))
        else:
            rows.append(kin(*self._cop_row(data, t, f_n * d, data.site_xpos[self.contact])))
        A = np.vstack([np.column_stack([a, f]) for a, f, _ in rows])
        rhs = np.concatenate([np.atleast_1d(r) for _, _, r in rows])
        scale = np.abs(A).max(axis=1)
        A, rhs = A / scale[:, None], rhs / scale
        self.last_cond = float(np.linalg.cond(A))
        if not self.last_cond < 1.0 / RANK_RTOL:
            warnings.warn(f"MuJoCo end-link reference ({self.name}): the law's conditions are singular (cond "
                          f"{self.last_cond:.3g} at t = {t:.4f} s): the hand's rows, the foot and the RNS row do not "
                          "fix q̈; this tick's reference is NaN", stacklevel=2)
            self.last_wrench = np.full(nw, np.nan)
            self._solved = (f_n, self._state_key(data))
            return np.full(nv, np.nan)
        x = np.linalg.solve(A, rhs)
        self.last_wrench = x[nv:].copy()
        self._solved = (f_n, self._state_key(data))
        return x[:nv]

    @staticmethod
    def _state_key(data: mujoco.MjData) -> tuple:
        return float(data.time), data.qpos.tobytes(), data.qvel.tobytes()

    def wrench(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """The law's contact multipliers at ``data``'s state: ``foot`` F_B (6: world force [N], moment [N·m] at the
        foot site), ``wall`` (f_n,) [N] and, with a pad, ``pad`` (m1, m2) [N·m]; the last :meth:`qacc`'s when it was
        at this state (a certificate's tick), else solved here."""
        if self._solved[1] != self._state_key(data):
            self.qacc(data)
        out = {"foot": self.last_wrench[:6].copy(), "wall": np.array([self._solved[0]])}
        if self.pad is not None:
            out["pad"] = self.last_wrench[6:].copy()
        return out

    def _angular(self, data) -> tuple[np.ndarray, np.ndarray]:
        """Angular (J, dJ/dt) of end-link A's body, 3 x nv each (world axes)."""
        J, Jd = np.zeros((3, self.nv)), np.zeros((3, self.nv))
        mujoco.mj_jacBody(self.model, data, None, J, self.link)
        mujoco.mj_jacDot(self.model, data, None, Jd, data.xpos[self.link], self.link)
        return J, Jd

    def _cop_row(self, data, t: float, f: np.ndarray, p: np.ndarray):
        """The CoM row that puts the foot's CoP on its site (module doc): ``f`` the wall's expected force on the
        robot (world) [N] at the contact point ``p`` [m]. Returns (coefficients of qacc, right side)."""
        c, Jc, drift = self._com(data)
        o = data.site_xpos[self.foot]
        W = np.cross(p - o, f)
        target = np.array([o[0] - W[1] / (self.mass * self.g), o[1] + W[0] / (self.mass * self.g)])
        r, bal = self.balance.row, self.balance
        return Jc[r], -bal.kp * (c[r] - target[r]) - bal.kd * (Jc[r] @ data.qvel) - drift[r]

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration in Pinocchio's coordinates (nv), for comparison with a plan."""
        q = self.bridge.q_from_qpos(data.qpos)
        v = self.bridge.v_from_qvel(q, data.qvel)
        return self.bridge.a_from_qacc(q, v, self.qacc(data))


WRENCH = f"{METRIC}_wrench"  # key prefix of the contact multipliers' comparison


class WrenchCertificate:
    """The plan's contact multipliers against :class:`MujocoEndLinkFreeBase`'s, on every tick where nothing binds.

    On the pad hand the 13 rows of foot, line, spin, wall normal, tilt and RNS term fix q̈ alone (the equation of
    motion then only gives the multipliers), so the wall's force — f_n and the friction fed forward — and the
    foot wrench show in the plan's forces and torques, not in q̈: this comparison certifies them. ``contacts``:
    the plan's contact names for the law's ``foot``, ``wall`` and (pad) ``pad`` multipliers (``command.forces``).
    :meth:`metrics`: ``WRENCH + "_max"``, the worst block's ``max |λ_plan − λ_ref|`` over the run's largest
    ``|λ_ref|`` of that block (blocks: F_B, f_n, the pad's moments, whose sizes differ by 1e3), ``_ticks`` the
    ticks compared, ``_binding_ticks`` those not compared (a bound active in the plan); with a pad
    ``mujoco_closed_form_pad_cop_ratio_max``, the reference's pad CoP as a fraction of the pad's half-sizes,
    ``max(|m1| / (a2 f_n), |m2| / (a1 f_n))`` over the compared ticks: below 1 the plan's CoP-box inequalities
    cannot bind at the law's answer (the plan names none binding on those ticks either). NaN propagates.
    """

    def __init__(self, law: MujocoEndLinkFreeBase, contacts: dict[str, str]):
        expected = {"foot", "wall"} | ({"pad"} if law.pad is not None else set())
        if set(contacts) != expected:
            raise ValueError(f"WrenchCertificate ({law.name}): contacts must name {sorted(expected)}, got "
                             f"{sorted(contacts)}")
        self.law, self.contacts = law, dict(contacts)
        self.reset()

    def reset(self) -> None:
        self.gap = {k: None for k in self.contacts}
        self.norm = {k: 0.0 for k in self.contacts}
        self.count, self.skipped = 0, 0
        self.cop_ratio = None

    def on_tick(self, t: float, state: Any, command: Any, data: mujoco.MjData) -> None:
        forces = getattr(command, "forces", None)
        if forces is None or getattr(command, "ddq", None) is None:
            return
        if getattr(command, "binding", None):
            self.skipped += 1
            return
        ref = self.law.wrench(data)
        for k, name in self.contacts.items():
            gap = float(np.linalg.norm(np.asarray(forces[name], float) - ref[k]))
            self.gap[k] = _worse(self.gap[k], gap)
            self.norm[k] = _worse(self.norm[k], float(np.linalg.norm(ref[k])))
        if self.law.pad is not None:
            (a1, a2), (m1, m2), f_n = self.law.pad.half_size, ref["pad"], ref["wall"][0]
            r = max(abs(m1) / (a2 * f_n), abs(m2) / (a1 * f_n))
            self.cop_ratio = _worse(self.cop_ratio, r)
        self.count += 1

    def metrics(self) -> dict:
        rel = [self.gap[k] / self.norm[k] if self.norm[k] > 0.0 else (0.0 if self.gap[k] == 0.0 else math.inf)
               for k in self.contacts if self.gap[k] is not None]
        worst = None if not rel else (math.nan if any(math.isnan(r) for r in rel) else max(rel))
        out = {f"{WRENCH}_max": worst, f"{WRENCH}_ticks": self.count, f"{WRENCH}_binding_ticks": self.skipped}
        if self.law.pad is not None:
            out["mujoco_closed_form_pad_cop_ratio_max"] = self.cop_ratio
        return out


def free_base_certificates(system, partition: str, foot: Any, motion: Any, turn: Any, wall: Any, force: Any,
                           null: Any, pad: Any = None) -> list[ReferenceCertificate]:
    """The S7 certificate from the scenario's task objects' parameters (frames, references, gains; never their rows):
    ``partition`` the end-link partition's name (end-link A = its ``link``, its passive joints), ``foot`` the foot
    contact (``frame``, ``kd``), ``motion`` the hand point's PD (``frame``, ``target``, ``sel``, world rows), ``turn``
    the end-link's rotation rows (``frame``, ``sel``, ``reference``, ``kd``, ``kp``; local rows only on A itself; with
    ``kp`` > 0 the angle target is the home keyframe's orientation, ``target`` None, taken here from MuJoCo),
    ``wall`` the sliding contact on a plane (``frame`` a site on A, ``surface``, ``kd``; ``mu`` 0, or friction fed
    forward against a planned velocity: ``mu``, ``slip_speed``, ``velocity`` with ``sample``), ``force`` the
    normal-force task (``target``), ``null`` K_N's damping (``gain``) or the CoP-centring task (``kp``, ``kd``,
    ``sel``, its wall force being ``wall``'s expected one), ``pad`` the pad's tilt contact (``frame``, ``n``,
    ``normal_contact`` = ``wall``'s name, ``half_size``, ``kd``) or None. Raises naming what does not fit."""
    what = f"MuJoCo end-link reference (robot {system.name!r})"
    p = system.partition(partition)
    m = system.mj_model
    if not hasattr(wall.surface, "n"):
        raise ValueError(f"{what}: the wall must be a sliding contact on a plane")
    friction = None
    if getattr(wall, "mu", None) != 0.0:
        if not hasattr(getattr(wall, "velocity", None), "sample"):
            raise ValueError(f"{what}: the wall contact {wall.name!r} has friction (mu {getattr(wall, 'mu', None)}) "
                             "but no planned velocity to feed it forward against: only a frictionless wall or "
                             "friction fed forward along a trajectory is covered")
        friction = WallFriction(float(wall.mu), float(wall.slip_speed), wall.velocity)
    if turn.reference == "local" and p.link != turn.frame:
        raise ValueError(f"{what}: the turn rows are in {turn.frame!r}'s axes, not end-link A {p.link!r}'s")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, turn.frame)
    on_a = int(m.site_bodyid[site]) if site >= 0 else m.body(turn.frame).id  # KeyError names a missing frame
    if on_a != m.body(p.link).id:
        raise ValueError(f"{what}: the turn rows' frame {turn.frame!r} is not on end-link A {p.link!r}")
    if motion.reference != "world" or max(motion.sel) > 2 or min(turn.sel) < 3:
        raise ValueError(f"{what}: the hand's rows must be world position rows and angular rows")
    target = None
    if turn.kp != 0.0:
        if turn.target is not None:
            raise ValueError(f"{what}: the turn rows' angle target must be the home orientation (target None)")
        home = system.make_mujoco_data(system.keyframe())
        mujoco.mj_kinematics(m, home)
        target = home.xmat[m.body(p.link).id].reshape(3, 3).copy()  # any frame on A has A's world angle error
    pad_rows = None
    if pad is not None:
        n_pad, n_wall = np.asarray(pad.n, float), np.asarray(wall.surface.n, float)
        if pad.normal_contact != wall.name or np.linalg.norm(n_pad / np.linalg.norm(n_pad) - n_wall) > 1e-12:
            raise ValueError(f"{what}: the pad {pad.name!r} must be flat on the wall contact {wall.name!r}'s plane")
        pad_rows = PadRows(pad.frame, tuple(float(a) for a in pad.half_size), float(pad.kd))
    if hasattr(null, "gain"):
        extra = dict(null_damping=float(null.gain))
    elif hasattr(null, "foot_frame") and null.foot_frame == foot.frame and len(null.sel) == 1:
        extra = dict(balance=CopRow(int(null.sel[0]), float(null.kp), float(null.kd)))
    else:
        raise ValueError(f"{what}: the RNS input {null!r} is neither K_N's damping nor one CoP-centring row")
    hand = HandRows(motion.frame, motion.target, tuple(int(i) for i in motion.sel), float(motion.kp),
                    float(motion.kd), p.link, tuple(int(i) - 3 for i in turn.sel), turn.reference == "local",
                    float(turn.kd), wall.surface.point, wall.surface.n, float(wall.kd), float(turn.kp), target,
                    None if wall.frame == motion.frame else wall.frame)
    law = MujocoEndLinkFreeBase(system, foot.frame, float(foot.kd), p.passive, hand, force.target,
                                friction=friction, pad=pad_rows, **extra)
    contacts = {"foot": foot.name, "wall": wall.name, **({} if pad is None else {"pad": pad.name})}
    return [ReferenceCertificate(law), WrenchCertificate(law, contacts)]
