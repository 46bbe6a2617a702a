"""The independent certificate for the laws with contacts (:mod:`rnsqp.sim.mujoco_reference` for the rest).

From MuJoCo's own matrices, as there (``mj_fullM``, ``qfrc_bias - qfrc_passive``, MuJoCo's Jacobians; no
Pinocchio, no :mod:`rnsqp.rns` or :mod:`rnsqp.endlink`, no task rows), compared with the plan by
:class:`~rnsqp.sim.mujoco_reference.ReferenceCertificate`:

* :class:`MujocoEndLinkPoint` — Eq. 37 for a fixed base B (S5), as the joint acceleration it characterises:
  the point task and the surface met, the passive joints torque-free, nothing in ker M_Am, with M_Am built
  from MuJoCo's bodies;
* :class:`MujocoFootBalance` — Eq. 41 with the imposed foot moment on a planar stance foot (S6),
  ``ddtheta = M_fm^+ (F_ref - dM_fm/dt dtheta) + P_fm a`` with the posture's PD ``a`` (joint rows only: the
  foot's motion is the floor contact's);
* :class:`MujocoLiftedSoleBalance` — the lift-leg single support (S6): the same foot moment, the lifted sole's
  height row inside ker M_fm, the posture in what is left;
* :class:`MujocoDoubleSupportBalance` — the lift-leg double support (S6): both soles held, the foot moment in
  what they leave, the posture below (each phase its law: ``ReferenceCertificate({phase: law})``).
"""

from __future__ import annotations

import math
import warnings
from typing import Callable, Sequence

import mujoco
import numpy as np

from .mujoco_reference import RANK_RTOL, cascade, full_mass, is_singular, mass_rate, point_jacobians

__all__ = ["MujocoEndLinkPoint", "MujocoFootBalance", "MujocoLiftedSoleBalance", "MujocoDoubleSupportBalance"]


class MujocoEndLinkPoint:
    """Eq. 37 for a fixed base B (S5), characterised in joint space from MuJoCo's matrices alone.

    Eq. 37 reads ``ddθ = M_Am^+ (F_A - M_A dV_A + A_T_B^T F_B - C_A) + P_Am ddθ_a``. Its right-hand side in
    brackets is ``M_Am ddθ`` by the upper rows of Eq. 33, with F_B the Lagrange multiplier that keeps B
    fixed (six free unknowns: those rows constrain nothing else). So the law's ddθ is the one joint
    acceleration of the fixed-base arm that

    * gives the point ``frame`` the wanted acceleration along the surface's in-plane tangent ``t = axis x n``
      (``a_ref + kd (v_ref - v) + kp (p_ref - p)``) and normal ``n`` (``-v^T H v - kd_n n^T v``, staying on
      the cylinder: H the Hessian of its gap function),
    * leaves the passive joints torque-free with the modelled contact force ``f_n(t) n`` on the point
      (the lower rows of Eq. 33 with ``tau_p = 0``; frictionless surface),
    * and has no component in ker M_Am (``P_Am ddθ = P_Am ddθ_a`` with the paper's ``ddθ_a = 0``).

    These conditions are solved here (least squares, square for a planar arm: 2 point rows, the passive rows and
    dim ker M_Am) with MuJoCo's ``mj_fullM``, bias, ``mj_jacSite``/``mj_jacDot`` and, for ker M_Am, the coupling
    inertia of end-link A built from MuJoCo's bodies: with B floating, body i moves as ``G_i V_A + (J_i - G_i
    J_A) dθ`` (``G_i`` the rigid transport from A's origin to i's centre of mass, ``J`` MuJoCo's world
    Jacobians), so ``M_Am = sum_i G_i^T I_i (J_i - G_i J_A)`` (``I_i`` mass and rotational inertia, world
    axes); its kernel does not depend on the frame of A's rows. Nothing of Pinocchio, :mod:`rnsqp.endlink`
    or the tasks.

    ``system``: a fixed-base robot (no free joint, zero gravity not needed); ``frame``: the point's MuJoCo site;
    ``link``: end-link A's body; ``passive``: the passive joints' names; ``rank``: the rank of M_Am (3 for a planar
    arm: A's in-plane wrench); ``path.sample(t) -> (p, v, a)`` [m, m/s, m/s²] and ``force.sample(t)[0][0]`` [N]
    the scenario's references; ``center``, ``axis``, ``radius`` [m] the cylinder the point slides on; gains
    ``kp`` [1/s²], ``kd`` [1/s] (tangential PD) and ``kd_normal`` [1/s] (normal gap rate).
    """

    def __init__(self, system, frame: str, link: str, passive: list[str], rank: int, path, force,
                 center: np.ndarray, axis: np.ndarray, radius: float, kp: float, kd: float, kd_normal: float):
        self.model, self.nv = system.mj_model, system.mj_model.nv
        if system.bridge.free:
            raise ValueError(f"MuJoCo end-link reference: robot {system.name!r} has a free joint; this reference "
                             "is Eq. 37 for a fixed base B")
        if self.model.nq != self.nv:
            raise ValueError(f"MuJoCo end-link reference: robot {system.name!r} has ball joints (nq {self.model.nq} != "
                             f"nv {self.nv}); hinge and slide joints only")
        self.site = self.model.site(frame).id  # KeyError names a missing site
        self.site_body = int(self.model.site_bodyid[self.site])
        self.link = self.model.body(link).id
        self.passive = np.array([self.model.jnt_dofadr[self.model.joint(j).id] for j in passive], dtype=int)
        if not 0 < rank < self.nv:
            raise ValueError(f"MuJoCo end-link reference: rank {rank} of M_Am must be in (0, {self.nv})")
        conditions = 2 + len(self.passive) + (self.nv - rank)  # point (tangent, normal), passive rows, ker M_Am
        if conditions != self.nv:
            raise ValueError(f"MuJoCo end-link reference: robot {system.name!r} gives {conditions} conditions (2 point "
                             f"rows, {len(self.passive)} passive, {self.nv - rank} kernel) for {self.nv} joint "
                             "accelerations: this reference is for a planar arm whose law they determine")
        self.rank = rank
        self.path, self.force = path, force
        self.center, self.radius = np.asarray(center, float), float(radius)
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.kp, self.kd, self.kd_normal = kp, kd, kd_normal
        self.bodies = [b for b in range(1, self.model.nbody) if self.model.body_mass[b] > 0.0]
        self.name = f"robot {system.name!r}, end-link {link!r}"

    def reset(self) -> None:  # stateless
        pass

    def coupling_inertia(self, data: mujoco.MjData) -> np.ndarray:
        """M_Am (6 x nv, rows [force; moment] at A's origin, world axes) from MuJoCo's bodies (class doc)."""
        m, nv = self.model, self.nv
        jp, jr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacBody(m, data, jp, jr, self.link)
        J_A, o_A = np.vstack([jp, jr]), data.xpos[self.link]
        M_Am = np.zeros((6, nv))
        for b in self.bodies:
            mujoco.mj_jacBodyCom(m, data, jp, jr, b)
            G = np.eye(6)
            r = data.xipos[b] - o_A
            G[:3, 3:] = -np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])  # v_c = v_A - r x w_A
            R = data.ximat[b].reshape(3, 3)
            inertia = np.zeros((6, 6))
            inertia[:3, :3] = m.body_mass[b] * np.eye(3)
            inertia[3:, 3:] = (R * m.body_inertia[b]) @ R.T
            M_Am += G.T @ inertia @ (np.vstack([jp, jr]) - G @ J_A)
        return M_Am

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's joint acceleration at ``data``'s state [rad/s²] (MuJoCo's coordinates = Pinocchio's here)."""
        m, nv, t = self.model, self.nv, float(data.time)
        M = full_mass(m, data)
        h = data.qfrc_bias - data.qfrc_passive
        J, Jd = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, data, J, None, self.site)
        p = data.site_xpos[self.site].copy()
        mujoco.mj_jacDot(m, data, Jd, None, p, self.site_body)
        v, drift = J @ data.qvel, Jd @ data.qvel
        # the cylinder: outward normal n, the gap's Hessian H (radial curvature)
        rad = (p - self.center) - ((p - self.center) @ self.axis) * self.axis
        rn = float(np.linalg.norm(rad))
        n = rad / rn
        H = (np.eye(3) - np.outer(n, n) - np.outer(self.axis, self.axis)) / rn
        tan = np.cross(self.axis, n)
        p_ref, v_ref, a_ref = (np.asarray(x, float) for x in self.path.sample(t))
        a_wanted = a_ref + self.kd * (v_ref - v) + self.kp * (p_ref - p)
        f_n = float(np.asarray(self.force.sample(t)[0], float).ravel()[0])
        U, s, Vt = np.linalg.svd(self.coupling_inertia(data))
        if is_singular(self.name, s, self.rank):
            return np.full(nv, np.nan)
        if s.size > self.rank and s[self.rank] > RANK_RTOL * s[0]:  # rows taken as kernel that are not
            warnings.warn(f"MuJoCo end-link reference ({self.name}): M_Am has rank > {self.rank} (singular values "
                          f"{s}): the declared rank is wrong; this tick's reference is NaN", stacklevel=2)
            return np.full(nv, np.nan)
        K = Vt[self.rank:]  # rows span ker M_Am
        A = np.vstack([tan @ J, n @ J, M[self.passive], K])
        b = np.concatenate([[tan @ (a_wanted - drift), -v @ H @ v - self.kd_normal * (n @ v) - n @ drift],
                            (J.T @ (f_n * n) - h)[self.passive], np.zeros(K.shape[0])])
        return np.linalg.lstsq(A, b, rcond=None)[0]


class MujocoFootBalance:
    """Eq. 41 with Eq. 18's particular term on a stance foot (S6): ``ddθ = M_fm^+ (F_ref - dM_fm/dt dθ) + P_fm a``.

    ``M_fm``: the rows of MuJoCo's ``mj_fullM`` of the partition's base (the foot's rotation) over its active
    joints; ``dM_fm/dt``: :func:`mass_rate`; ``P_fm = I - M_fm^+ M_fm``; ``a = kp (θ_home - θ) - kd dθ`` the
    posture's PD [rad/s²] (gains [1/s², 1/s] the scenario's; ``home`` [rad], default MuJoCo's "home" keyframe;
    θ = qpos - qpos0, Pinocchio's convention); ``imposed(t)`` [N m] the imposed foot moment F_ref of the tick — the paper's dual-task input,
    computed by the scenario's feedback (:class:`rnsqp.laws.balance.FootBalance`) as b(t) is S1's profile: what
    is certified is the law given F_ref. Only the active joints are compared (``dofs``): the foot's own motion is
    decided by the floor contact, for which the law has no closed form. A robot without a free joint (MuJoCo's
    and Pinocchio's velocities coincide) and a partition without eliminated rows.
    """

    def __init__(self, system, partition, imposed: Callable[[float], float], kp: float, kd: float,
                 home: np.ndarray | None = None):
        self.model, self.nv = system.mj_model, system.mj_model.nv
        if system.bridge.free or partition.eliminate:
            raise ValueError(f"MuJoCo reference: robot {system.name!r}, partition {partition.name!r}: the foot-balance "
                             "reference needs a base of hinge/slide joints and no eliminated rows")
        self.b = np.array(partition.base, dtype=int)
        self.dofs = self._active = np.array(partition.active, dtype=int)  # dofs: what ReferenceCertificate compares
        self._qadr = self.model.jnt_qposadr[self.model.dof_jntid[self.dofs]]
        if home is None:  # MuJoCo's own "home" keyframe (the posture's target)
            home = self.model.key("home").qpos[self._qadr] - self.model.qpos0[self._qadr]
        self.home = np.asarray(home, dtype=float)
        if self.home.shape != (len(self.dofs),):
            raise ValueError(f"MuJoCo reference: home has shape {self.home.shape}, expected ({len(self.dofs)},) "
                             f"(the active joints of partition {partition.name!r})")
        self.imposed, self.kp, self.kd = imposed, kp, kd
        self.name = f"robot {system.name!r}, partition {partition.name!r}"
        self._scratch = mujoco.MjData(self.model)

    def reset(self) -> None:  # stateless (F_ref's feedback keeps its own state)
        pass

    def _foot_terms(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M_fm, F_ref - dM_fm/dt dθ, a)``: the foot-moment rows over the active joints, their right-hand side
        [N m] and the posture's PD ``a`` [rad/s²] (the active joints: ``self.dofs`` as built here)."""
        M = full_mass(self.model, data)
        Md = mass_rate(self.model, data, self._scratch)
        b, m = self.b, self._active
        dth = data.qvel[m]
        F = np.atleast_1d(np.asarray(self.imposed(float(data.time)), dtype=float))
        th = data.qpos[self._qadr] - self.model.qpos0[self._qadr]
        return M[np.ix_(b, m)], F - Md[np.ix_(b, m)] @ dth, self.kp * (self.home - th) - self.kd * dth

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration (nv): the active joints' [rad/s²], NaN elsewhere (not compared; all of it where
        M_fm drops rank, with a warning): the cascade M_fm / posture, i.e. ``M_fm^+ (F_ref - dM_fm/dt dθ) + P_fm a``."""
        M_fm, rhs, a = self._foot_terms(data)
        return self._joints(cascade([(M_fm, rhs), (np.eye(len(self.dofs)), a)], len(self.dofs), self.name)[0])

    def _joints(self, x: np.ndarray | None) -> np.ndarray:
        """The active joints' accelerations ``x`` as an nv-vector, NaN elsewhere (NaN throughout for None)."""
        out = np.full(self.nv, np.nan)
        if x is not None:
            out[self.dofs] = x
        return out


class MujocoLiftedSoleBalance(MujocoFootBalance):
    """Single support with a free sole (S6 lift-leg): the cascade ``F_ref / sole rows / posture`` from MuJoCo.

    The joint acceleration ``ddθ`` (active joints) the law defines is the one that

    1. imposes the foot moment: ``M_fm ddθ = F_ref - dM_fm/dt dθ`` (Eq. 41 + M_fm^+ F_ref, as
       :class:`MujocoFootBalance`; ``M_fm`` one row here, exact);
    2. inside ``ker M_fm``, meets the free sole's rows ``rows`` (among world x, y, z, roll, pitch, yaw at the site)
       in the least-squares sense: ``J_s ddθ = -kp (e + offset) - kd J_s v - dJ_s/dt v``, ``J_s`` those rows of
       ``[mj_jacSite linear; rotational]`` (active columns act: the stance foot does not accelerate; ``J_s v`` and
       ``dJ_s/dt v`` from ``mj_jacDot`` over the whole velocity, the foot's included), ``e`` the site's pose error to
       its pose at MuJoCo's "home" keyframe (position from ``site_xpos`` minus ``lift(t)`` [m] on z, the scenario's
       lift reference; orientation ``R0 w``, w the rotation vector of ``R0^T R`` from ``site_xmat`` by
       ``mju_mat2Quat``/``mju_quat2Vel``), ``offset`` the integral share ``(ki / sole_kp) I`` of a sole held with an
       integral (S6's hold, :class:`tasks.sole_hold.SoleHold`), ``I`` the integral of ``e`` (these rows) over
       the ticks of the current stretch of compared ticks, integrated here from MuJoCo's ``e`` as the task
       does from its own (rectangles of ``e`` at each tick's end, none on a stretch's first tick: the task's
       integral restarts as the phase begins); a stretch ends where a tick of ``period`` [s] is not compared (another
       phase); ``ki`` 0: no integral;
    3. in what is left, ``ker M_fm ∩ ker J_s``, equals the posture's PD ``a`` (gains the single-support ones).

    Solved by :func:`~rnsqp.sim.mujoco_reference.cascade` (numpy's SVDs, each level in what the levels above leave;
    a level short of rank gives NaN with a warning), ``x1 = M_fm^+ (F_ref - dM_fm/dt dθ)`` first. Gains: ``kp``,
    ``kd`` [1/s², 1/s] the posture's; ``sole_kp``, ``sole_kd`` [1/s², 1/s] the sole rows'. Only the active joints are compared (``dofs``).
    """

    def __init__(self, system, partition, imposed: Callable[[float], float], kp: float, kd: float, site: str,
                 lift: Callable[[float], float] | None, sole_kp: float, sole_kd: float, home: np.ndarray | None = None,
                 rows: Sequence[int] = (2,), ki: float = 0.0, period: float | None = None):
        super().__init__(system, partition, imposed, kp, kd, home)
        self.site = self.model.site(site).id  # KeyError names a missing site
        if not (math.isfinite(ki) and ki >= 0) or (ki > 0 and not (period is not None and period > 0)):
            raise ValueError(f"MujocoLiftedSoleBalance: ki must be finite and >= 0 [1/s^3] and, with ki > 0, the "
                             f"tick period positive [s]; got ki={ki!r}, period={period!r}")
        self.lift, self.sole_kp, self.sole_kd = lift, sole_kp, sole_kd
        self.ki, self.period = float(ki), period
        self.rows = np.array(rows, dtype=int)
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.model.key("home").qpos
        mujoco.mj_kinematics(self.model, d)
        self.p_home, self.R_home = d.site_xpos[self.site].copy(), d.site_xmat[self.site].reshape(3, 3).copy()
        self.name += f", free site {site!r} rows {tuple(rows)}"
        self.reset()

    def reset(self) -> None:
        self._t: float | None = None  # the last compared tick [s] and the integral there
        self._I = self._share = np.zeros(len(self.rows))

    def _integral_share(self, e: np.ndarray, t: float) -> np.ndarray:
        """``(ki / sole_kp) I`` at the tick of time ``t`` [s] (``e``: this tick's rows' error): see the class doc."""
        if not self.ki or t == self._t:  # no integral, or this tick's again
            return self._share
        fresh = self._t is None or not 0 < t - self._t <= 1.5 * self.period
        self._I = np.zeros(len(self.rows)) if fresh else self._I + e * (t - self._t)
        self._t, self._share = t, (self.ki / self.sole_kp) * self._I
        return self._share

    def _error(self, data: mujoco.MjData, t: float) -> np.ndarray:
        """The site's pose error [m, rad] (world axes) to its home pose, the lift taken off z."""
        e = np.zeros(6)
        e[:3] = data.site_xpos[self.site] - self.p_home
        if self.lift is not None:
            e[2] -= float(self.lift(t))
        quat, w = np.zeros(4), np.zeros(3)
        mujoco.mju_mat2Quat(quat, (self.R_home.T @ data.site_xmat[self.site].reshape(3, 3)).ravel())
        mujoco.mju_quat2Vel(w, quat, 1.0)
        e[3:] = self.R_home @ w
        return e

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration (nv): the active joints' [rad/s²], NaN elsewhere (not compared; all of it where a
        level drops rank, with a warning)."""
        t, m, k = float(data.time), self.dofs, self.rows
        M_fm, rhs, a = self._foot_terms(data)
        J, Jd = (X[k] for X in point_jacobians(self.model, data, site=self.site))
        e = self._error(data, t)[k]
        e = e + self._integral_share(e, t)
        bs = -self.sole_kp * e - self.sole_kd * (J @ data.qvel) - Jd @ data.qvel
        levels = [(M_fm, rhs), (J[:, m], bs), (np.eye(len(m)), a)]
        return self._joints(cascade(levels, len(m), self.name + " (F_ref / sole rows / posture)")[0])


class MujocoDoubleSupportBalance(MujocoFootBalance):
    """Double support on two soles (S6 lift-leg before lift-off): the cascade ``soles held / F_ref / posture``.

    The chain closes through the floor, so Eq. 41 alone has no meaning there; the law (a prioritised QP in both
    modes) asks for the joint acceleration ``ddq`` (all nv coordinates: the stance foot's too) that

    1. holds both soles (exact): ``J_s ddq = -dJ_s/dt v - kd J_s v`` for each sole site, ``J_s`` its 6 rows
       ``[mj_jacSite linear; rotational]`` (world axes, at the site), ``dJ_s/dt v`` from ``mj_jacDot``, ``kd``
       [1/s] the contacts' drift damping; rows that no coordinate moves (the plane's out-of-plane rows, found
       from MuJoCo's Jacobians at the "home" key) are left out;
    2. imposes the foot moment in the least-squares sense inside what the soles leave:
       ``M_fm ddθ = F_ref - dM_fm/dt dθ`` (active columns, as :class:`MujocoFootBalance`);
    3. meets the posture's PD ``a`` on the active joints in the least-squares sense in what is left.

    The contact forces appear only in the free (base) rows of the equations of motion, which they satisfy for
    any ``ddq`` (two soles give the base rows more force directions than rows), so they do not move ``ddq`` on a
    tick where no friction, centre-of-pressure or torque limit binds. Solved by
    :func:`~rnsqp.sim.mujoco_reference.cascade` (numpy's SVDs); where the three levels leave a direction free the law is not unique
    and the tick's reference is NaN, with a warning. Compared on every coordinate (``dofs``).
    """

    def __init__(self, system, partition, imposed: Callable[[float], float], kp: float, kd: float,
                 sites: Sequence[str], contact_kd: float, home: np.ndarray | None = None):
        super().__init__(system, partition, imposed, kp, kd, home)
        self.dofs = np.arange(self.nv)
        self.sites = [self.model.site(s).id for s in sites]  # KeyError names a missing site
        self.contact_kd = float(contact_kd)
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.model.key("home").qpos
        mujoco.mj_forward(self.model, d)
        self.live = [np.abs(self._sole(d, s)[0]).max(axis=1) > 1e-12 for s in self.sites]
        self.name += f", soles {list(sites)}"

    def _sole(self, data: mujoco.MjData, site: int) -> tuple[np.ndarray, np.ndarray]:
        """(J, dJ/dt v) of a sole site: 6 rows [linear; angular], world axes at the site."""
        J, Jd = point_jacobians(self.model, data, site=site)
        return J, Jd @ data.qvel

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration (nv) [rad/s², m/s²]; NaN where it is not unique."""
        nv, m, v = self.nv, self._active, data.qvel
        rows = []
        for site, live in zip(self.sites, self.live):
            J, drift = self._sole(data, site)
            rows.append((J[live], -drift[live] - self.contact_kd * (J[live] @ v)))
        M_fm, rhs, a = self._foot_terms(data)
        A1 = np.zeros((len(self.b), nv))
        A1[:, m] = M_fm
        A2 = np.eye(nv)[m]
        levels = [(np.vstack([A for A, _ in rows]), np.concatenate([b for _, b in rows])),
                  (A1, rhs), (A2, a)]
        x, N = cascade(levels, nv)
        A0, b0 = levels[0]
        if np.abs(A0 @ x - b0).max() > 1e-9 * (1.0 + np.abs(b0).max()):  # the soles' rows are exact, or no law
            warnings.warn(f"MuJoCo reference ({self.name}): the soles' rows cannot all be held (rank-deficient "
                          "or inconsistent); this tick's reference is NaN", stacklevel=2)
            return np.full(nv, np.nan)
        if N.shape[1]:
            warnings.warn(f"MuJoCo reference ({self.name}): soles, foot moment and posture leave {N.shape[1]} "
                          "direction(s) free: the law is not unique; this tick's reference is NaN", stacklevel=2)
            return np.full(nv, np.nan)
        return x
