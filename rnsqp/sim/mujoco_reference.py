"""An independent certificate: the paper's closed-form reactionless laws computed from MuJoCo's own matrices.

``qp_vs_closed_form_max`` compares the QP with a law evaluated on the controller's tick context (Pinocchio's
M, the tasks' memo): agreement there shows the solver reproduces a pseudoinverse. The reference here shares
none of those inputs. At each controller tick it reads MuJoCo's ``MjData`` (after the loop's ``mj_forward``):
the joint-space inertia from ``mj_fullM``, the bias ``qfrc_bias - qfrc_passive`` from MuJoCo's recursive
Newton–Euler (``mj_rne``), the base pose from ``xmat``; it solves the law with its own SVD (numpy, written
here; no :mod:`rnsqp.rns`, no task rows), completes the base rows with MuJoCo's equations of motion, and
compares the result with the plan the controller sent (``command.ddq``).

Coordinates: everything is solved in MuJoCo's own coordinates (free-joint linear velocity in the world
frame, angular in the body frame) and only the final acceleration is converted to Pinocchio's
(:meth:`rnsqp.bridge.StateBridge.a_from_qacc`). The laws are coordinate-free where it matters: for the full
base partition ``M_bm^mj = Q M_bm^pin`` with ``Q = blkdiag(R_b, I)`` orthogonal, so ``M_bm^+ rhs`` and the
projector ``I - M_bm^+ M_bm`` are the same; for a partition whose free linear rows are eliminated (attitude
only) the Schur complement ``M_bb - M_be M_ee^-1 M_eb`` and the reduced bias are invariant under ``Q``.

``dM_bm/dt dtheta`` without Pinocchio's ``Mdot``: for a free-floating robot without gravity M (in the base
frame) depends only on the joint angles, and the base rows of Newton–Euler at a base at rest say
``M_b dV_b + M_bm ddtheta + dM_bm/dt dtheta = 0``. Hence ``dM_bm/dt dtheta`` is MuJoCo's base-row bias
evaluated at the *reactionless velocity* ``v*`` (base rows 0, the joints' actual ``dtheta``, eliminated
linear rows at zero linear momentum ``-M_ee^-1 M_em dtheta``), reduced by the same Schur complement.
``tests/test_mujoco_reference.py`` checks this identity against a central difference of ``mj_fullM``.

Laws (active joints of the partition: ``theta``; ``n`` the unit kernel vector of M_bm, sign kept continuous):

* :class:`MujocoReactionless` — Eq. 41's form, ``ddtheta = M_bm^+ (-dM_bm/dt dtheta) + P_bm kv (b(t) n - dtheta)``;
* :class:`MujocoBaseAcceleration` — Eq. 18, ``ddtheta = M_bm^+ (-M_b dV_b - C_b) + P_bm kv (b(t) n - dtheta)``
  with ``dV_b = -kp log(R_ref^T R_b) - kd omega_b`` (angular, base frame) from MuJoCo's base pose;
* :class:`MujocoDampingInjection` — Eq. 23 / 27 on an elastic base (hinge and slide joints, gravity allowed),
  ``ddtheta = M_r^+ (G V - dM/dt dtheta + M a_c) + P_r a`` with the centered task's additions (rank-r rows,
  moving equilibrium E, centering PD ``a_c``; tasks/centered_damping.py) and a joint PD ``a`` as the lower
  level; here ``dM/dt`` is a central difference of ``mj_fullM`` along the tick's velocity (:func:`mass_rate`; M
  depends on the base coordinates too, so the free-floating identity above does not apply);
* the laws with contacts, Eq. 37 on a surface (S5) and Eq. 41 on the floor (S6, with every phase of lift-leg:
  double support, hold, single support): :mod:`rnsqp.sim.mujoco_reference_contact`;
* Talos's support balance (the cascade soles / centroidal coupling moment / CoM / hand / posture):
  :mod:`rnsqp.sim.mujoco_reference_talos`.
* Eq. 30, the compensating subsystem on a flexible base (S4) with the task arm's hand law and the optional
  static balance: :mod:`rnsqp.sim.mujoco_reference_upper`.
* Eq. 37 for a free B held by a foot contact (S7, cleaning and cleaning-balance):
  :mod:`rnsqp.sim.mujoco_reference_cleaning`.

The references (speed profile ``b(t)`` [rad/s], gains, the attitude target, the sign of ``n`` at t = 0) are
the scenario's own parameters. :class:`ReferenceCertificate` accumulates the per-run metrics on *every*
tick, with ticks where a constraint binds in the plan reported apart (there the gap is how far the limit
moved the plan from the unconstrained law, not an error) and, for a law that can hold joints first, compared
again with the binding joints held at their bounds (``_held_max``).

The bound's value is the reference's own too: :func:`joint_acceleration_bound` computes it from MuJoCo's
``jnt_range``, ``qpos`` and ``qvel`` and the rule's documented parameters (:class:`JointBounds`: the period,
velocity and acceleration limits, the braking deceleration — from MuJoCo's motor limits and ``mj_fullM`` at the
home key — and the margin; README "Joint limits viable in discrete time"), never from the controller's limit
tables; ``_bound_max`` is how far the plan's held acceleration is from it, and the law is compared held at it
on the ticks where the two agree to round-off (``JointBounds.round_off``). Written first from the rule as the
engine's docstrings then stated (``max(v1, 0)²``, -a_b below it), it found the engine stricter in two corners:
the square also bounds v1 < 0 (a joint resting at its end, space-attitude's j3: up to 0.095 rad/s²), and a root
below -a_b is kept (Talos's grippers at the start: 29.4 rad/s²). Both are on the safe side and were kept; the
documents now state the rule the engine applies, and this function follows them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["MujocoReactionless", "MujocoBaseAcceleration", "MujocoDampingInjection", "mass_rate",
           "ReferenceCertificate", "METRIC", "cascade", "JointBounds", "joint_acceleration_bound"]

METRIC = "qp_vs_mujoco_closed_form"  # key prefix of the certificate's metrics
RANK_RTOL = 1e-9  # relative singular-value threshold of the reference's own rank decisions
ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))  # joints of one coordinate


def is_singular(what: str, s: np.ndarray, rank: int, scale: float = 0.0) -> bool:
    """True (and a warning naming ``what``) when fewer than ``rank`` singular values pass the threshold:
    ``RANK_RTOL`` of the largest, or of ``scale`` (the rows' own size before a projection, whose product with a
    kernel basis can be round-off only) when that is larger."""
    if s.size >= rank and s[rank - 1] > RANK_RTOL * max(s[0], scale):
        return False
    warnings.warn(f"MuJoCo reference ({what}): rank < {rank} (singular values {s}): an algorithmic singularity (or a "
                  "level the ones above already decide), the closed form is undefined; this tick's reference is NaN",
                  stacklevel=3)
    return True



def cascade(levels: list[tuple[np.ndarray, np.ndarray]], n: int,
            defined: str | None = None) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The lexicographic least-squares solution of ``levels`` [(A, b), highest first] over n unknowns, minimum
    norm last, and an orthonormal basis of what the levels leave free (n x 0 when they decide everything): each
    level's least-squares step in the null space of those above, by numpy's SVD (rank threshold
    :data:`RANK_RTOL` of the level's own largest entry before projection, so that a level the ones above decide
    entirely, round-off once projected, moves nothing).

    ``defined`` (a name for the warning): the law is asked to be defined as the paper's cascades are — every level
    but the last met exactly with full row rank in what the levels above leave, and the last deciding all that is
    left; where a level falls short (:func:`is_singular`, the same threshold) a warning names ``defined`` and the
    level, and ``(None, None)`` is returned."""
    x, N = np.zeros(n), np.eye(n)
    last = len(levels) - 1
    for k, (A, b) in enumerate(levels):
        if not N.shape[1] or not A.shape[0]:
            # a level before the last with nothing left to meet it: the levels above decide it, it is not met
            if (defined is not None and k < last and A.shape[0]
                    and is_singular(f"{defined}, level {k}", np.zeros(0), A.shape[0])):
                return None, None
            continue
        U, sv, Wt = np.linalg.svd(A @ N, full_matrices=True)
        scale = float(np.abs(A).max())
        if defined is None:
            r = int(np.count_nonzero(sv > RANK_RTOL * scale)) if sv.size else 0
        else:
            r = A.shape[0] if k < last else N.shape[1]
            if is_singular(f"{defined}, level {k}", sv, r, scale):
                return None, None
        x = x + N @ (Wt[:r].T @ ((U[:, :r].T @ (b - A @ x)) / sv[:r]))
        N = N @ Wt[r:].T
    return x, N


FD_STEP = 1e-5  # joint motion of each side of mass_rate's difference: truncation ~1e-10, round-off ~eps/1e-5 ~ 2e-11


def require_free_joint_first(model: mujoco.MjModel, what: str) -> int:
    """The free joint's id; raises naming ``what`` unless the model has one free joint, first (dofs 0-5), and
    hinge/slide joints after it."""
    free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if len(free) != 1 or model.jnt_dofadr[free[0]] != 0 or model.nq != model.nv + 1:
        raise ValueError(f"{what}: needs one free joint (first) and hinge/slide joints after it")
    return int(free[0])


def point_jacobians(model: mujoco.MjModel, data: mujoco.MjData, *, site: int | None = None,
                    body: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(J, dJ/dt) of a site, or of a body's origin (exactly one of them), 6 x nv each: world axes, the linear rows
    (of that point) first, from ``mj_jacSite``/``mj_jacBody`` and ``mj_jacDot``."""
    if (site is None) == (body is None):
        raise ValueError("point_jacobians: give exactly one of site= and body=")
    J, Jd = np.zeros((6, model.nv)), np.zeros((6, model.nv))
    if site is not None:
        mujoco.mj_jacSite(model, data, J[:3], J[3:], site)
        point, body = data.site_xpos[site], int(model.site_bodyid[site])
    else:
        mujoco.mj_jacBody(model, data, J[:3], J[3:], body)
        point = data.xpos[body]
    mujoco.mj_jacDot(model, data, Jd[:3], Jd[3:], point, body)
    return J, Jd


def full_mass(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """MuJoCo's joint-space inertia ``M`` (nv x nv, dense, from ``mj_fullM``) at ``data``'s positions."""
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    return M


def mass_rate(model: mujoco.MjModel, data: mujoco.MjData, scratch: mujoco.MjData) -> np.ndarray:
    """dM/dt along ``data.qvel`` from MuJoCo: ``(M(q + h v) - M(q - h v)) / 2h``, ``h |v|_inf = FD_STEP``
    (``mj_fullM`` at both sides; ``scratch`` is overwritten). MuJoCo's dof coordinates; units of M per second
    (kg·m²/s, kg/s, kg·m/s)."""
    nv = model.nv
    vmax = float(np.max(np.abs(data.qvel)))
    if vmax == 0.0:
        return np.zeros((nv, nv))
    h = FD_STEP / vmax
    out = []
    for step in (h, -h):
        scratch.qpos[:] = data.qpos
        mujoco.mj_integratePos(model, scratch.qpos, data.qvel, step)
        mujoco.mj_fwdPosition(model, scratch)
        out.append(full_mass(model, scratch))
    return (out[0] - out[1]) / (2.0 * h)


class _ReactionlessBase:
    """Shared part: MuJoCo index sets of a partition, the Schur-reduced blocks, the kernel direction.

    ``system``: the robot (only its MuJoCo model, its bridge and the partition's indices are used; MuJoCo's
    dof order equals Pinocchio's velocity order, which the bridge checks). ``partition``: base rows b,
    eliminated free rows e, active joints m (velocity indices). ``kv`` [1/s], ``profile`` b(t) [rad/s]:
    the RNS input ``kv (b(t) n - dtheta)``. ``initial``: sign (and, for a kernel of dimension > 1, choice)
    of ``n`` at the first tick: an array over the active joints, a callable giving one (called once, at
    the first tick), or None (the first kernel vector).
    """

    def __init__(self, system, partition, kv: float, profile: Callable[[float], float],
                 initial: np.ndarray | Callable[[], np.ndarray] | None = None):
        if not kv > 0.0:
            raise ValueError(f"MuJoCo reference: kv must be > 0 1/s, got {kv!r}")
        self.model = system.mj_model
        self.bridge = system.bridge
        self.nv = self.model.nv
        self.b = np.array(partition.base, dtype=int)
        self.e = np.array(partition.eliminate, dtype=int)
        self.m = np.array(partition.active, dtype=int)
        self.u = np.array([i for i in range(self.nv) if i not in set(partition.active)], dtype=int)
        self.rank = min(len(self.b), len(self.m))
        if len(self.m) <= self.rank:
            raise ValueError(f"MuJoCo reference: partition {partition.name!r} has no reaction null space "
                             f"({len(self.m)} active joints, {len(self.b)} base rows)")
        self.kv, self.profile, self.initial = kv, profile, initial
        self.name = f"robot {system.name!r}, partition {partition.name!r}"
        self._scratch = mujoco.MjData(self.model)
        self._M = np.zeros((self.nv, self.nv))
        self.reset()

    def reset(self) -> None:
        self.prev: np.ndarray | None = None

    # ---- MuJoCo's matrices ---------------------------------------------------------------------
    def _mass(self, data: mujoco.MjData) -> np.ndarray:
        mujoco.mj_fullM(self.model, data, self._M)
        return self._M.copy()

    def _bias_at(self, data: mujoco.MjData, qvel: np.ndarray) -> np.ndarray:
        """MuJoCo's ``qfrc_bias - qfrc_passive`` at the tick's qpos and a chosen qvel (a scratch MjData)."""
        d = self._scratch
        d.qpos[:] = data.qpos
        d.qvel[:] = qvel
        d.act[:] = data.act
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)
        return d.qfrc_bias - d.qfrc_passive

    def _reduce(self, M: np.ndarray, h: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base rows with the free rows e solved out: ``(M_bc - M_be M_ee^-1 M_ec, h_b - M_be M_ee^-1 h_e)``."""
        A, hb = M[np.ix_(self.b, cols)], h[self.b]
        if len(self.e) == 0:
            return A, hb
        Mee = M[np.ix_(self.e, self.e)]
        Mbe = M[np.ix_(self.b, self.e)]
        X = np.linalg.solve(Mee, np.column_stack([M[np.ix_(self.e, cols)], h[self.e]]))
        return A - Mbe @ X[:, :-1], hb - Mbe @ X[:, -1]

    def _coupling_rate(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray:
        """``dM_bm/dt dtheta`` (reduced): the reduced base-row bias at the reactionless velocity v* (module doc)."""
        th = data.qvel[self.m]
        v = np.zeros(self.nv)
        v[self.m] = th
        if len(self.e):
            v[self.e] = -np.linalg.solve(M[np.ix_(self.e, self.e)], M[np.ix_(self.e, self.m)] @ th)
        return self._reduce(M, self._bias_at(data, v), self.m)[1]

    def _direction(self, K: np.ndarray) -> np.ndarray:
        """Unit kernel vector, continuous with the previous tick's (projection of it onto the kernel)."""
        prev = self.prev
        if prev is None and self.initial is not None:
            prev = np.asarray(self.initial() if callable(self.initial) else self.initial, dtype=float)
        if prev is None:
            n = K[:, 0]
        else:
            n = K @ (K.T @ prev) if K.shape[1] > 1 else K[:, 0]
            if np.linalg.norm(n) < 1e-12:
                n = K[:, 0]
            n = n / np.linalg.norm(n)
            if n @ prev < 0.0:
                n = -n
        self.prev = n
        return n

    def _complete(self, data: mujoco.MjData, M: np.ndarray, ddtheta: np.ndarray) -> np.ndarray:
        """MuJoCo qacc with the active joints at ``ddtheta``, the other dofs from MuJoCo's unforced rows."""
        h = data.qfrc_bias - data.qfrc_passive
        qacc = np.zeros(self.nv)
        qacc[self.m] = ddtheta
        if len(self.u):
            qacc[self.u] = -np.linalg.solve(M[np.ix_(self.u, self.u)], M[np.ix_(self.u, self.m)] @ ddtheta + h[self.u])
        return qacc

    def _rhs(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def qacc(self, data: mujoco.MjData, held: dict[int, float] | None = None) -> np.ndarray:
        """The law's acceleration at ``data``'s state, MuJoCo coordinates (nv) [rad/s² | m/s²]. ``held``: {active
        dof: acceleration} joints held first (a binding limit's value), the law's two levels in what they leave."""
        M = self._mass(data)
        A, _ = self._reduce(M, np.zeros(self.nv), self.m)
        U, s, Vt = np.linalg.svd(A)  # full: the kernel basis is Vt's last rows
        r = self.rank
        if is_singular(self.name, s, r):
            return np.full(self.nv, np.nan)
        Ainv, K = (Vt[:r].T / s[:r]) @ U[:, :r].T, Vt[r:].T  # pseudoinverse, orthonormal basis of ker A
        n = self._direction(K)
        th = data.qvel[self.m]
        ddtheta_a = self.kv * (self.profile(float(data.time)) * n - th)
        if not held:
            ddtheta = Ainv @ self._rhs(data, M) + K @ (K.T @ ddtheta_a)
        else:  # the same two levels below the held rows: M_bm's rows, then ddtheta_a, each least squares
            col = {int(d): k for k, d in enumerate(self.m)}
            if any(d not in col for d in held):
                return None  # a held joint outside the active ones: not this law's (the certificate skips the tick)
            S = np.eye(len(self.m))[[col[d] for d in held]]
            ddtheta = cascade([(S, np.array(list(held.values()), dtype=float)), (A, self._rhs(data, M)),
                               (np.eye(len(self.m)), ddtheta_a)], len(self.m))[0]
        return self._complete(data, M, ddtheta)

    def ddq(self, data: mujoco.MjData, held: dict[int, float] | None = None) -> np.ndarray:
        """The law's acceleration in Pinocchio's coordinates (nv), for comparison with a plan (``held``: as
        :meth:`qacc`'s)."""
        q = self.bridge.q_from_qpos(data.qpos)
        v = self.bridge.v_from_qvel(q, data.qvel)
        qacc = self.qacc(data, held)
        return None if qacc is None else self.bridge.a_from_qacc(q, v, qacc)

    ddq_held = ddq


class MujocoReactionless(_ReactionlessBase):
    """Eq. 41's form from MuJoCo: ``ddtheta = M_bm^+ (-dM_bm/dt dtheta) + P_bm kv (b(t) n - dtheta)``.

    Valid for a free-floating robot without gravity (the identity for ``dM_bm/dt dtheta``, module doc);
    raises naming the robot otherwise.
    """

    def __init__(self, system, partition, kv: float, profile: Callable[[float], float],
                 initial: np.ndarray | Callable[[], np.ndarray] | None = None):
        super().__init__(system, partition, kv, profile, initial)
        free = [f.vadr for f in system.bridge.free]
        covers_base = len(free) == 1 and sorted([*self.b, *self.e]) == list(range(free[0], free[0] + 6))
        if not covers_base or np.any(self.model.opt.gravity != 0.0):
            raise ValueError(f"MuJoCo reference: robot {system.name!r}, partition {partition.name!r}: Eq. 41's "
                             "reference needs one free-floating base, zero gravity, and base + eliminated rows "
                             "covering the free joint's 6 dofs")

    def _rhs(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray:
        return -self._coupling_rate(data, M)


class MujocoBaseAcceleration(_ReactionlessBase):
    """Eq. 18 from MuJoCo: ``ddtheta = M_bm^+ (-M_b dV_b - C_b) + P_bm kv (b(t) n - dtheta)`` (F_ext = 0).

    The partition's base rows must be the free joint's angular rows (base frame); ``dV_b = -kp
    log(R_ref^T R_b) - kd omega_b`` [rad/s²] with ``R_b`` MuJoCo's base body orientation (world) and
    ``omega_b`` its body-frame angular velocity (MuJoCo's free-joint qvel[3:6]); ``R_ref`` (3x3, world),
    ``kp`` [1/s²], ``kd`` [1/s] are the scenario's. ``C_b``: MuJoCo's bias at the actual velocity, reduced.
    """

    def __init__(self, system, partition, R_ref: np.ndarray, kp: float, kd: float, kv: float,
                 profile: Callable[[float], float], initial: np.ndarray | Callable[[], np.ndarray] | None = None):
        super().__init__(system, partition, kv, profile, initial)
        free = system.bridge.free
        if len(free) != 1 or list(self.b) != list(range(free[0].vadr + 3, free[0].vadr + 6)):
            raise ValueError(f"MuJoCo reference: robot {system.name!r}, partition {partition.name!r}: Eq. 18's "
                             "reference needs base rows = the free joint's angular rows")
        self.R_ref = np.asarray(R_ref, dtype=float)
        if self.R_ref.shape != (3, 3):
            raise ValueError(f"MuJoCo reference: R_ref has shape {self.R_ref.shape}, expected (3, 3)")
        self.kp, self.kd = kp, kd
        jnt = int(np.flatnonzero(self.model.jnt_dofadr == free[0].vadr)[0])
        self.body = int(self.model.jnt_bodyid[jnt])

    def _rhs(self, data: mujoco.MjData, M: np.ndarray) -> np.ndarray:
        R = data.xmat[self.body].reshape(3, 3)
        err = Rotation.from_matrix(self.R_ref.T @ R).as_rotvec()
        dV_b = -self.kp * err - self.kd * data.qvel[self.b]
        M_b, C_b = self._reduce(M, data.qfrc_bias - data.qfrc_passive, self.b)
        return -M_b @ dV_b - C_b


class ReferenceCertificate:
    """Per-run comparison of the plan with a MuJoCo reference law (anything with ``reset()`` and
    ``ddq(data)`` -> Pinocchio-coordinate accelerations), on every tick.

    ``on_tick(t, state, command, data)``: call after the loop's ``mj_forward`` (as :class:`rnsqp.sim.loop`
    does for ``on_tick``); returns nothing to log. A tick is *binding* when the command names a binding
    constraint. A law with a ``dofs`` attribute is compared on those rows only. :meth:`metrics` (``METRIC`` =
    ``qp_vs_mujoco_closed_form``):

    * ``METRIC + "_max"``: ``max |q̈_plan − q̈_ref|`` over the ticks where nothing binds, over the run's
      largest ``|q̈_ref|`` (2-norms over nv, or over the law's ``dofs`` when it names them — then
      ``mujoco_closed_form_ddq_norm_max`` too; Pinocchio coordinates), as ``qp_vs_closed_form_max``;
    * ``METRIC + "_binding_max"``: the same over the binding ticks (how far the limits moved the plan);
    * ``METRIC + "_abs_max"`` [rad/s² | m/s²] (non-binding numerator), ``mujoco_closed_form_ddq_norm_max``
      (the denominator), ``METRIC + "_ticks"`` / ``_binding_ticks`` (ticks compared);
    * for a law with ``ddq_held(data, held)`` (the law with some joints held first; ``bounds`` then required), on
      the binding ticks where only joint limits bind (``_held_ticks``): each binding joint's bound as
      :func:`joint_acceleration_bound` computes it from MuJoCo's data and ``bounds`` (:class:`JointBounds`), with
      ``_bound_max`` (relative as above) and ``_bound_abs_max`` [rad/s² | m/s²] the largest ``|q̈_plan,j -
      bound_j|`` and ``_bound_off_ticks`` the ticks where one exceeds ``bounds.round_off``; on the others,
      ``METRIC + "_held_max"``: the gap to the law with those joints held at those bounds, relative as above;
      ``_held_skipped_ticks``: binding ticks where another row binds or the law cannot hold a binding joint.
      Per tick and joint: ``bound_log``, summarised per rule by :meth:`bound_summary`.

    ``phases``: for a controller with phases, the names of those whose ticks the law covers (read from each
    tick's ``command.phase``, the phase the plan was made in); the other ticks are not compared and are counted
    in ``METRIC + "_not_compared_ticks"`` (a key only then). None (default): every tick. ``law`` may also be a
    mapping ``{phase: law}``: each tick is compared with its phase's law (``phases`` is then its keys).

    NaN in a compared tick propagates (a diverged run never reads as agreement). Under ``--model-error`` the
    controller plans with another model than MuJoCo's, so the metrics then measure that error, not the law.
    """

    def __init__(self, law: Any, phases: tuple[str, ...] | None = None, bounds: JointBounds | None = None):
        if isinstance(law, dict):
            if phases is not None and tuple(phases) != tuple(law):
                raise ValueError(f"ReferenceCertificate: phases {phases} differ from the laws' phases {tuple(law)}")
            self.laws, phases = dict(law), tuple(law)
        else:
            self.laws = {None: law} if phases is None else {ph: law for ph in phases}
        self.law = law
        self.phases = None if phases is None else tuple(phases)
        if bounds is None and any(hasattr(x, "ddq_held") for x in self.laws.values()):
            raise ValueError(f"ReferenceCertificate: the law {type(law).__name__} holds binding joints (ddq_held), so "
                             "it needs the joint limits' parameters: bounds=JointBounds(horizon=...)")
        self.bounds = bounds
        self._a_brake: dict[int, float] = {}  # MuJoCo joint id -> its braking (JointBounds.braking), read once
        self.reset()

    def reset(self) -> None:
        for law in {id(law): law for law in self.laws.values()}.values():
            law.reset()
        self.gap = {False: None, True: None}
        self.count = {False: 0, True: 0}
        self.norm_max = 0.0
        self.not_compared = 0
        self.held_gap, self.held_count, self.held_skipped = None, 0, 0
        self.bound_gap, self.bound_off = None, 0
        # per held tick and joint: (t, MuJoCo joint id, side, qpos, qvel, the plan's acceleration, the bound, its
        # rule: joint_acceleration_bound's second value)
        self.bound_log: list[tuple] = []

    def on_tick(self, t: float, state: Any, command: Any, data: mujoco.MjData) -> None:
        plan = getattr(command, "ddq", None)
        if plan is None:
            return
        law = self.laws.get(None if self.phases is None else getattr(command, "phase", None))
        if law is None:
            self.not_compared += 1  # a phase no law covers (e.g. a QP-only phase without closed form)
            return
        ref, plan = law.ddq(data), np.asarray(plan, dtype=float)
        dofs = getattr(law, "dofs", None)  # a law that decides only some rows (e.g. the joints, not the foot)
        if dofs is not None:
            ref, plan = ref[dofs], plan[dofs]
        gap = float(np.linalg.norm(plan - ref))
        binding = bool(getattr(command, "binding", None))
        self.gap[binding] = _worse(self.gap[binding], gap)
        self.count[binding] += 1
        n = float(np.linalg.norm(ref))
        self.norm_max = n if math.isnan(n) or n > self.norm_max else self.norm_max
        if binding and hasattr(law, "ddq_held"):
            sides = _held_joints(law.model, command.binding)
            if sides is None:  # a binding row other than a joint limit (torque, contact force): not compared
                self.held_skipped += 1
                return
            bound = {dof: self._bound(law.model, data, j, side) for dof, (j, side) in sides.items()}
            held = {dof: a for dof, (a, _) in bound.items()}
            ref_h = law.ddq_held(data, held)
            if ref_h is None:  # a joint the law cannot hold (e.g. outside its partition's active joints)
                self.held_skipped += 1
                return
            full, m = np.asarray(command.ddq, dtype=float), law.model
            self.held_count += 1
            off = False
            for dof, (j, side) in sides.items():
                gap = abs(float(full[dof]) - held[dof])
                off = off or self._off(gap)
                self.bound_gap = _worse(self.bound_gap, gap)
                self.bound_log.append((float(t), j, side, float(data.qpos[m.jnt_qposadr[j]]), float(data.qvel[dof]),
                                       float(full[dof]), held[dof], bound[dof][1]))
            if off:  # the plan's bound is not the rule's: that is _bound_max's finding, not the law's
                self.bound_off += 1
                return
            if dofs is not None:
                ref_h = ref_h[dofs]
            self.held_gap = _worse(self.held_gap, float(np.linalg.norm(plan - ref_h)))

    def _bound(self, model: mujoco.MjModel, data: mujoco.MjData, j: int, side: str) -> tuple[float, str]:
        """Joint ``j``'s acceleration bound on ``side`` at ``data``'s state, from MuJoCo's data and ``self.bounds``,
        and the rule that gives it (:func:`joint_acceleration_bound`)."""
        if j not in self._a_brake:
            self._a_brake[j] = self.bounds.braking(model, j)
        rng = model.jnt_range[j] if model.jnt_limited[j] else (-math.inf, math.inf)
        return joint_acceleration_bound(float(data.qpos[model.jnt_qposadr[j]]), float(data.qvel[model.jnt_dofadr[j]]),
                                        (float(rng[0]), float(rng[1])), side, self.bounds, self._a_brake[j],
                                        model.joint(j).name)

    def bound_summary(self) -> dict:
        """The held ticks' bounds against the plan's, per rule of :func:`joint_acceleration_bound` (``bound_log``):
        ``{rule: {"ticks", "off" (|plan - bound| > ``bounds.round_off``), "max" (largest |plan - bound| [rad/s² |
        m/s²])}}``."""
        out: dict = {}
        for *_, plan, bound, rule in self.bound_log:
            r = out.setdefault(rule, {"ticks": 0, "off": 0, "max": 0.0})
            gap = abs(plan - bound)
            r["ticks"] += 1
            r["max"] = max(r["max"], gap)
            r["off"] += int(self._off(gap))
        return out

    def _off(self, gap: float) -> bool:
        """The plan's held acceleration ``gap`` [rad/s² | m/s²] from the rule's bound is more than round-off."""
        return not gap <= self.bounds.round_off

    def metrics(self) -> dict:
        def rel(g):
            if g is None:
                return None
            return g / self.norm_max if self.norm_max > 0.0 else (0.0 if g == 0.0 else math.inf)

        out = {f"{METRIC}_max": rel(self.gap[False]), f"{METRIC}_binding_max": rel(self.gap[True]),
               f"{METRIC}_abs_max": self.gap[False], "mujoco_closed_form_ddq_norm_max": self.norm_max,
               f"{METRIC}_ticks": self.count[False], f"{METRIC}_binding_ticks": self.count[True]}
        if self.phases is not None:
            out[f"{METRIC}_not_compared_ticks"] = self.not_compared
        if any(hasattr(law, "ddq_held") for law in self.laws.values()):
            out.update({f"{METRIC}_held_max": rel(self.held_gap), f"{METRIC}_held_ticks": self.held_count,
                        f"{METRIC}_held_skipped_ticks": self.held_skipped,
                        f"{METRIC}_bound_max": rel(self.bound_gap), f"{METRIC}_bound_abs_max": self.bound_gap,
                        f"{METRIC}_bound_off_ticks": self.bound_off})
        return out


def _worse(g: float | None, gap: float) -> float:
    """The larger of a running maximum ``g`` (None: none yet) and ``gap``; NaN, once seen, stays."""
    return gap if g is None or math.isnan(gap) or (not math.isnan(g) and gap > g) else g


def _held_joints(model: mujoco.MjModel, binding: list[str]) -> dict[int, tuple[int, str]] | None:
    """{MuJoCo dof: (joint id, "lower" | "upper")} of the joints whose limits bind (labels ``joint_limit:NAME:lower``
    / ``:upper``), or None when another row binds. Hinge and slide joints only: their dof
    is the same coordinate in MuJoCo and in Pinocchio, and ``plan[dof]`` assumes the two velocity orders agree
    (as for every robot here: ``System`` names its dofs by MuJoCo's ``jnt_dofadr``, its URDF import checks the
    order against Pinocchio's, rnsqp/urdf.py; a law that cannot hold a dof returns None from ``ddq_held``)."""
    held = {}
    for label in binding:
        kind, _, rest = label.partition(":")
        name, _, side = rest.rpartition(":")
        if kind != "joint_limit" or side not in ("lower", "upper"):
            return None
        j = model.joint(name).id  # KeyError names a joint MuJoCo lacks
        if int(model.jnt_type[j]) not in ONE_DOF:
            return None
        held[int(model.jnt_dofadr[j])] = (int(j), side)
    return held


# ---- the joint limits' bound, from MuJoCo's data -------------------------------------------------------------
@dataclass(frozen=True)
class JointBounds:
    """The documented parameters of the plan's joint-limit bounds (README, "Joint limits viable in discrete
    time"), given by the scenario: what :func:`joint_acceleration_bound` needs besides MuJoCo's ``jnt_range``,
    ``qpos`` and ``qvel``. Never read from the controller's limit tables.

    ``horizon`` T [s]: the period the acceleration is held for (the Controller's ``limit_horizon``, else its
    control period). ``v_max``, ``a_max``: {joint name: |v| [rad/s | m/s], |dv| [rad/s² | m/s²]} where the model
    sets one (absent: none); ``a_max`` is also that joint's braking deceleration. Elsewhere the braking is
    ``brake`` [rad/s²], lowered for a joint driven by a torque-limited motor to ``torque_share * tau_max /
    M_jj``: tau_max the motor's smaller torque limit (MuJoCo's ``actuator_forcerange`` times the gear, or its
    ``actuator_ctrlrange`` times gear and gain), M_jj the diagonal of ``mj_fullM`` at the model's ``home`` key
    (``qpos0`` without one). ``margin`` [rad | m]: kept inside each range end.
    """

    horizon: float
    v_max: dict = field(default_factory=dict)
    a_max: dict = field(default_factory=dict)
    brake: float = 10.0
    torque_share: float = 0.5
    margin: float = 1e-4

    def __post_init__(self):
        if not self.horizon > 0.0 or not self.brake > 0.0 or not self.margin >= 0.0:
            raise ValueError(f"JointBounds: horizon {self.horizon!r} s and brake {self.brake!r} rad/s² must be > 0, "
                             f"margin {self.margin!r} >= 0")

    @property
    def round_off(self) -> float:
        """How far two correct computations of a bound may differ [rad/s² | m/s²]: the distance to the range end,
        ``(q_max - m) - q``, formed in different orders, is <= 8 eps pi apart for |q|, |q_max| <= pi rad, and the
        rule's branches amplify it by at most 2/T² (the parabola's slope in D, ``2 a_b / (T sqrt(disc))``, with
        ``sqrt(disc) >= a_b T`` where it applies; the position branch's 2/T²): 1.1e-8 at T = 1 ms, 2.8e-11 at
        20 ms (measured on the runs: 1.2e-14 and 2.1e-14, a few eps of |a| ~ 10-30)."""
        return 2.0 / self.horizon**2 * 8.0 * np.finfo(float).eps * math.pi

    @classmethod
    def of(cls, ctrl) -> "JointBounds":
        """The bounds' parameters a Controller is configured with: its System's declared ``velocity_limit`` and
        ``acc_limit`` (from the model file or ``set_joint_limits``), the default braking rule, and the period the
        controller's joint-limit rows assume (its ``limit_horizon``, else its control period ``dt``) [s]."""
        system, horizon = ctrl.system, ctrl.limit_horizon or ctrl.dt
        out = {"v_max": {}, "a_max": {}}
        for name, sl in system.dof_slices.items():
            for key, arr in (("v_max", system.velocity_limit), ("a_max", system.acc_limit)):
                if sl.stop - sl.start == 1 and np.isfinite(arr[sl.start]):
                    out[key][name] = float(arr[sl.start])
        return cls(horizon=float(horizon), **out)

    def braking(self, model: mujoco.MjModel, joint: int) -> float:
        """a_brake [rad/s² | m/s²] of MuJoCo joint ``joint`` (class doc)."""
        name = model.joint(joint).name
        if name in self.a_max:
            return float(self.a_max[name])
        tau = math.inf
        motors = (model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT) & (model.actuator_trnid[:, 0] == joint)
        for a in np.flatnonzero(motors):
            gear = float(model.actuator_gear[a, 0])
            if model.actuator_forcelimited[a]:
                tau = min(tau, *np.abs(model.actuator_forcerange[a] * gear))
            if model.actuator_ctrllimited[a]:
                tau = min(tau, *np.abs(model.actuator_ctrlrange[a] * gear * model.actuator_gainprm[a, 0]))
        if not math.isfinite(tau):
            return self.brake
        d = mujoco.MjData(model)
        key = [k for k in range(model.nkey) if model.key(k).name == "home"]
        d.qpos[:] = model.key_qpos[key[0]] if key else model.qpos0
        mujoco.mj_fwdPosition(model, d)
        dof = int(model.jnt_dofadr[joint])
        return min(self.brake, self.torque_share * tau / full_mass(model, d)[dof, dof])


def joint_acceleration_bound(q: float, v: float, q_range: tuple[float, float], side: str, bounds: JointBounds,
                             a_brake: float, name: str) -> tuple[float, str]:
    """The acceleration bound [rad/s² | m/s²] on one joint, ``side`` "upper" (the largest allowed) or "lower"
    (the smallest), at position ``q`` and velocity ``v`` (MuJoCo's qpos and qvel of a hinge or slide joint), range
    ``q_range`` (±inf where unlimited), and which rule gives it: written from the rule the bounds document
    (README "Joint limits viable in discrete time"; rnsqp/formulation.py's docstrings), with this module's own
    algebra.

    The acceleration a is held for T = ``bounds.horizon``: ``v1 = v + a T``, ``q1 = q + v T + a T²/2``. Upper
    side, with ``E = q_max - m`` and ``D = E - q``:

    * viable: ``g(a) = v1² - 2 a_b (E - q1) <= 0``, i.e. ``T² a² + (2 v T + a_b T²) a + v² - 2 a_b (D - v T) <= 0``,
      a convex quadratic in a whose feasible set is the interval between its roots: the bound is the upper root
      ``a = (-(2 v + a_b T) + sqrt(a_b (a_b T² + 8 D - 4 v T))) / 2T`` (``"parabola"``), also where it is below
      ``-a_b`` (one period of harder braking back into the set);
    * no root (the discriminant negative: no acceleration returns the joint into the set within one period, a state
      after a disturbance or from the start): ``-a_b``, the most the rule counts on (``"brake"``);
    * past the end (D < 0): back toward it at the speed from which a_b stops over |D|, at most ``v_max``,
      decelerating at most a_b: ``a = max((-min(sqrt(2 a_b |D|), v_max) - v) / T, -a_b)`` (``"past"``);
    * velocity: ``v1 <= v_max``, a joint already faster braked at no more than a_b: ``max((v_max - v)/T, -a_b)``
      (``"velocity"``);
    * acceleration: ``a <= a_max`` (``"acceleration"``). The bound is the smallest of the three.

    The lower side is the upper side of the mirrored joint (q -> -q, v -> -v, the range's lower end).
    """
    if side not in ("upper", "lower"):
        raise ValueError(f"joint {name!r}: side must be 'upper' or 'lower', got {side!r}")
    s = 1.0 if side == "upper" else -1.0
    T, a_b = bounds.horizon, float(a_brake)
    v_max, a_max = bounds.v_max.get(name, math.inf), bounds.a_max.get(name, math.inf)
    end = q_range[1] - bounds.margin if s > 0 else -(q_range[0] + bounds.margin)
    u = s * v
    D = end - s * q
    disc = a_b * (a_b * T * T + 8.0 * D - 4.0 * u * T)
    if not math.isfinite(D):
        pos, rule = math.inf, "none"
    elif D < 0.0:
        pos, rule = max((-min(math.sqrt(-2.0 * a_b * D), v_max) - u) / T, -a_b), "past"
    elif disc >= 0.0:
        pos, rule = (math.sqrt(disc) - 2.0 * u - a_b * T) / (2.0 * T), "parabola"
    else:
        pos, rule = -a_b, "brake"
    a, rule = min((pos, rule), (max((v_max - u) / T, -a_b), "velocity"), (a_max, "acceleration"))
    return s * a, rule


class MujocoDampingInjection:
    """Eq. 23 (flexible base) / Eq. 27 (macro/mini) from MuJoCo, with the centered task's additions.

    ``ddtheta = M_r^+ (G V - dM/dt dtheta + M a_c) + P_r a`` where ``M = M_bm + M_b E`` (``E`` None: ``M_bm``),
    ``dM/dt`` its rate along the tick's velocity (central difference of ``mj_fullM``, :func:`mass_rate`), ``V = V_b - E dtheta``, ``M_r`` the rank-``rank`` truncation of M (None: M), ``P_r = I -
    M_r^+ M_r``, ``a_c = -kp_c (theta - theta_home) - kd_c dtheta`` (``centering``) and the lower level
    ``a = ddtheta_r + kp (theta_r - theta) + kd (dtheta_r - dtheta)`` with ``reference(t) -> (theta_r, dtheta_r,
    ddtheta_r)``. Joint positions in Pinocchio's convention (``qpos - qpos0``). ``G`` [N·s/m, N·m·s/rad]
    (n_base x n_base), ``E`` (n_base x n_active), gains [1/s², 1/s]: the scenario's. Needs a robot without a
    free joint (MuJoCo's and Pinocchio's velocities then coincide) and a partition with no eliminated rows.
    """

    def __init__(self, system, partition, G: np.ndarray, reference: Callable[[float], tuple], kp: float, kd: float,
                 rank: int | None = None, E: np.ndarray | None = None, centering: tuple[float, float] = (0.0, 0.0),
                 home: np.ndarray | None = None):
        self.model, self.bridge, self.nv = system.mj_model, system.bridge, system.mj_model.nv
        if system.bridge.free or partition.eliminate:
            raise ValueError(f"MuJoCo reference: robot {system.name!r}, partition {partition.name!r}: the damping "
                             "reference needs an elastic base of hinge/slide joints and no eliminated rows")
        self.b = np.array(partition.base, dtype=int)
        self.m = np.array(partition.active, dtype=int)
        self.u = np.array([i for i in range(self.nv) if i not in set(partition.active)], dtype=int)
        nb, na = len(self.b), len(self.m)
        self.G = np.asarray(G, dtype=float)
        self.E = None if E is None else np.asarray(E, dtype=float)
        if self.G.shape != (nb, nb) or (self.E is not None and self.E.shape != (nb, na)):
            raise ValueError(f"MuJoCo reference: G {self.G.shape} must be ({nb}, {nb}) and E "
                             f"{None if self.E is None else self.E.shape} ({nb}, {na}) (partition {partition.name!r})")
        self.rank = min(nb, na) if rank is None else rank
        self.reference, self.kp, self.kd, self.centering = reference, kp, kd, tuple(centering)
        self.name = f"robot {system.name!r}, partition {partition.name!r}"
        # qpos address of each active dof (hinge/slide: one coordinate each)
        self._qadr = self.model.jnt_qposadr[self.model.dof_jntid[self.m]]
        home_q = system.keyframe().q if home is None else None
        self.home = np.asarray(home, float) if home is not None else home_q[self._qadr]
        self._scratch = mujoco.MjData(self.model)

    def reset(self) -> None:  # stateless
        pass

    def qacc(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration at ``data``'s state (nv; MuJoCo's and Pinocchio's coincide here)."""
        M = full_mass(self.model, data)
        Md = mass_rate(self.model, data, self._scratch)
        b, m = self.b, self.m
        th, dth = data.qpos[self._qadr] - self.model.qpos0[self._qadr], data.qvel[m]
        A, Ad, V = M[np.ix_(b, m)], Md[np.ix_(b, m)], data.qvel[b].copy()
        if self.E is not None:
            A, Ad, V = A + M[np.ix_(b, b)] @ self.E, Ad + Md[np.ix_(b, b)] @ self.E, V - self.E @ dth
        U, S, Vt = np.linalg.svd(A, full_matrices=False)
        r = self.rank
        if is_singular(self.name, S, r):
            return np.full(self.nv, np.nan)
        Ainv = (Vt[:r].T / S[:r]) @ U[:, :r].T  # pseudoinverse of the rank-r truncation
        kpc, kdc = self.centering
        F_c = A @ (-kpc * (th - self.home) - kdc * dth)
        qr, vr, ar = (np.asarray(x, dtype=float) for x in self.reference(float(data.time)))
        a = ar + self.kp * (qr - th) + self.kd * (vr - dth)
        ddtheta = Ainv @ (self.G @ V - Ad @ dth + F_c) + a - Vt[:r].T @ (Vt[:r] @ a)
        h = data.qfrc_bias - data.qfrc_passive
        qacc = np.zeros(self.nv)
        qacc[m] = ddtheta
        qacc[self.u] = -np.linalg.solve(M[np.ix_(self.u, self.u)], M[np.ix_(self.u, m)] @ ddtheta + h[self.u])
        return qacc

    def ddq(self, data: mujoco.MjData) -> np.ndarray:
        """The law's acceleration in Pinocchio's coordinates (the same as MuJoCo's on this robot)."""
        return self.qacc(data)
