"""Balance under a push by reactionless motion w.r.t. the support (Nenchev 2013, Sect. 6.1, Eqs. 17, 18, 41).

The stance foot (or the feet with the floor) is the unfixed base; level 1 of the stack imposes the coupling
moment ``M_bm ddtheta + dM_bm/dt dtheta = F_ref`` (Eq. 17, ``ImposedForceFeedback``) and these objects compute
``F_ref`` — the paper's "dual task" of the last paragraph of Sect. 6.1 — each tick from the measured state:

* :class:`MomentumObserver`: the unknown push moment, from the angular momentum the model predicts and the one
  the state shows (shared by both balance feedbacks below);
* :class:`FootBalance`: planar, one foot row (M_fm is 1 x n): observer, CoM lean into the push, CoP clip;
* :class:`SupportBalance` (with :class:`LeanTarget`): 3-D, the centroidal rows of a free-flyer humanoid
  (partition ``base=root_joint[3:6]``): angular-momentum damping, and the lean as a CoM task's reference;
* the closed forms: :class:`Eq41Balance` (Eq. 41 + M_fm^+ F_ref) and :class:`SingleSupportCascade`
  (the same with lower levels by the pseudoinverse cascade);
* hooks (``Controller(hooks=[...])``): the balance objects themselves (``after_step`` records the sent command:
  the observer's prediction for the next tick), :class:`FallGuard` (halts the controller after a fall) and
  :class:`LiftLegSwitch` (double -> single support -> lift -> lower -> double, Fig. 12 d-h).

Units SI; moments [N m], angular momenta [N m s]; world axes unless said. See docs/systems/S6-balance.md.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import mujoco
import numpy as np

from .. import closed_form as cf
from ..rns import pinv, reactionless_projector
from ..system import State, System
from ..trajectory import SmoothstepMove, smoothstep
from .cascade import pseudoinverse_cascade

GRAVITY = 9.81  # m/s^2, the models' gravity


def support_edges(system: System, sites: Sequence[str], extents: Sequence[float], axis: int, sign: float,
                  inset: float = 0.0) -> dict[str, tuple[float, float]]:
    """:class:`FootBalance`'s support edges along u [m] (u = sign * (x - stance sole centre)[axis], at the home
    keyframe) per phase: ``single`` the stance sole (``sites[0]``), ``double`` the span of all soles (``extents``
    [m] their lengths along the axis), each edge pulled in by ``inset`` x the distance between the outermost sole
    centres (with the soles' own moments kept least, the sole at the far side then still carries about that share)."""
    dyn = system.dynamics(system.keyframe().q, system.keyframe().v)
    o = dyn.frame_placement(sites[0]).translation
    at = [sign * (dyn.frame_placement(s).translation - o)[axis] for s in sites]
    lo, hi = min(a - 0.5 * e for a, e in zip(at, extents)), max(a + 0.5 * e for a, e in zip(at, extents))
    d = inset * (max(at) - min(at))
    return {"single": (-0.5 * extents[0], 0.5 * extents[0]), "double": (float(lo + d), float(hi - d))}


def total_mass(system: System) -> float:
    """The robot's mass [kg] (every Pinocchio body)."""
    return float(sum(system.model.inertias[i].mass for i in range(1, system.model.njoints)))


class MomentumObserver:
    """Disturbance observer on an angular momentum: ``mu = K_O (L - L_0 - integral of (F_pred + mu) dt)``.

    ``F_pred`` is the rate of L the model predicts from the previous tick's command (the CRB rows: the paper's
    "feedback loop on the full CRB dynamics"); the state shows the L that happened; the difference, low-passed at
    ``k_o`` [1/s], is the unknown moment (the push) [N m]. Scalar (``dim=None``) or a vector of ``dim`` rows.
    """

    def __init__(self, k_o: float, dim: int | None = None):
        if not k_o > 0:
            raise ValueError(f"MomentumObserver: k_o must be positive [1/s], got {k_o}")
        self.k_o, self.dim = float(k_o), dim
        self.reset()

    def reset(self) -> None:
        zero = 0.0 if self.dim is None else np.zeros(self.dim)
        self.L0 = None
        self.integral, self.mu = zero, zero if self.dim is None else np.zeros(self.dim)
        self.t_prev: float | None = None

    def update(self, t: float, L, predicted):
        """The estimate at time t [s] from the measured L and the model's predicted rate over the last tick."""
        if self.L0 is None:
            self.L0 = L if self.dim is None else np.array(L, dtype=float)
            self.t_prev = t
        else:
            self.integral += (t - self.t_prev) * (predicted + self.mu)
            self.t_prev = t
        self.mu = self.k_o * (L - self.L0 - self.integral)
        return self.mu


# ---- planar: the foot moment (one row) -----------------------------------------------------------------
class FootBalance:
    """Level 1's F_ref for a planar stance foot (partition ``foot-moment``, one row), evaluated once per tick:

        F_ref = -mu_hat - m z kp_com (u - u_ref) - kd_l L,   clipped so that u - F_ref/(m g) stays in the sole

    * ``L``: the angular momentum about the foot axis, the foot row of M times v [N m s];
    * ``mu_hat``: :class:`MomentumObserver` (prediction: M_fm ddtheta + dM_fm/dt dtheta of the sent command);
    * ``u``: the CoM along the balance axis relative to the stance sole centre, signed (``sign``) so that the
      gravity moment about the foot axis is ``+m g u``; z its height above the sole [m];
    * the lean: ``u_ref = u_rest - lean mu_hat/(m g)``, clipped to [lean_lo, lean_hi] (default
      ``lean_margin`` inside the sole): gravity balances the push and the CoP returns towards the sole centre;
    * the clip: the model's CoP ``u - F_ref/(m g)`` is kept ``cop_margin`` inside the sole edge.

    The support is the stance sole, ``[-half, half]`` in u, unless ``support`` (at construction, restored by
    :meth:`reset`) or :meth:`set_support` names other edges (both soles in double support): the clip is then
    ``cop_margin`` and the lean ``lean_margin`` inside those edges.

    Args:
        system, partition: the robot and its foot-moment partition (``partition.base[0]``: the foot's rotation).
        sole_site: the stance sole centre's frame; axis: world axis of u (0: x, 1: y); sign: +1 pitch, -1 roll.
        half: half-extent of the stance sole along the axis [m].
        support: (lo, hi) edges of the support along u [m] (default (-half, half)).
        kp_com [1/s^2], kd_l [1/s], k_o [1/s]: gains; cop_margin, lean_margin [m]; shift_s [s]: duration of a
        :meth:`shift_rest`.

    The QP task and a closed-form law see the same value (cached by time). As a hook, ``after_step`` records
    the command's imposed moment for the observer.
    """

    def __init__(self, system: System, partition, sole_site: str, axis: int, sign: float, half: float, *,
                 kp_com: float, kd_l: float, k_o: float, cop_margin: float, lean_margin: float, shift_s: float,
                 lean_lo: float | None = None, lean_hi: float | None = None,
                 support: tuple[float, float] | None = None, gravity: float = GRAVITY):
        if axis not in (0, 1):
            raise ValueError(f"FootBalance: axis must be 0 (x) or 1 (y), got {axis}")
        if len(partition.base) != 1:
            raise ValueError(f"FootBalance: partition {partition.name!r} has {len(partition.base)} base rows; expected 1")
        self.system, self.p, self.site, self.axis, self.sign, self.half = system, partition, sole_site, axis, sign, half
        self.kp_com, self.kd_l, self.cop_margin, self.shift_s, self.g = kp_com, kd_l, cop_margin, shift_s, gravity
        self.act = list(partition.active)
        self.mass = total_mass(system)
        self.observer = MomentumObserver(k_o)
        st = system.keyframe()
        self.u_home, _ = self.coordinate(system.dynamics(st.q, st.v))
        self.lean_margin = lean_margin
        self.lean_lo = -(half - lean_margin) if lean_lo is None else lean_lo
        self.lean_hi = (half - lean_margin) if lean_hi is None else lean_hi
        self.cop_lo, self.cop_hi = -(half - cop_margin), half - cop_margin  # the model CoP's range in u [m]
        self._initial = (self.cop_lo, self.cop_hi, self.lean_lo, self.lean_hi)
        if support is not None:
            self.set_support(*support)
            self._initial = (self.cop_lo, self.cop_hi, self.lean_lo, self.lean_hi)
        self.reset()

    def set_support(self, lo: float, hi: float, cop: tuple[float, float] | None = None) -> None:
        """The support's edges along u [m] from the next evaluation: the model CoP is kept ``cop_margin`` and the
        lean ``lean_margin`` inside them (``cop``: other edges (lo, hi) for the CoP)."""
        clo, chi = (lo, hi) if cop is None else cop
        for a, b in ((lo, hi), (clo, chi)):
            if not (math.isfinite(a) and math.isfinite(b)) or b - a <= 2 * max(self.cop_margin, self.lean_margin):
                raise ValueError(f"FootBalance: support edges ({a}, {b}) m leave no room inside the margins "
                                 f"(cop {self.cop_margin} m, lean {self.lean_margin} m)")
        self.cop_lo, self.cop_hi = clo + self.cop_margin, chi - self.cop_margin
        self.lean_lo, self.lean_hi = lo + self.lean_margin, hi - self.lean_margin

    def coordinate(self, dyn) -> tuple[float, float]:
        """(u, z) [m]: the CoM along the balance axis from the stance sole centre (signed), and its height."""
        c = dyn.com - dyn.frame_placement(self.site).translation
        return float(self.sign * c[self.axis]), float(c[2])

    @property
    def mu(self) -> float:
        """The observed push moment about the foot axis [N m]."""
        return self.observer.mu

    def reset(self) -> None:
        self._t: float | None = None
        self.cop_lo, self.cop_hi, self.lean_lo, self.lean_hi = self._initial
        self.observer.reset()
        self.applied = 0.0
        self.F = np.zeros(1)
        self.F_raw = self.u = self.u_ref = self.L = 0.0
        self.clipped = False
        self._c = None
        self.u_rest = self.u_home  # the CoM's place without push
        self.shift: tuple[float | None, float, float, float] | None = None  # (t0 [s], from [m], to [m], duration [s])
        self.lean = 1.0  # the share of the observed moment the lean answers (0: a weight shift, not a push)

    def shift_rest(self, goal: float, duration: float | None = None) -> None:
        """Move the CoM's rest place ``u_rest`` to ``goal`` [m] by a smoothstep over ``duration`` [s] (default
        ``shift_s``), from the next tick."""
        duration = self.shift_s if duration is None else float(duration)
        if not duration > 0:
            raise ValueError(f"FootBalance.shift_rest: duration must be positive [s], got {duration}")
        self.shift = (None, self.u_rest, goal, duration)

    def __call__(self, ctx) -> np.ndarray:
        if self._t == ctx.t and self._c is not None:
            return self.F
        c = ctx.coupling(self.p)
        # the foot row of M v: coupling momentum (Eq. 9) plus the base's own term. With the joint part alone the
        # observer also sees the soft contact's foot rocking, tick-alternating (measured)
        L = float(ctx.dyn.M[self.p.base[0]] @ ctx.state.v)
        mu = self.observer.update(ctx.t, L, self.applied)
        u, z = self.coordinate(ctx.dyn)
        mg = self.mass * self.g
        if self.shift is not None:
            t0, a, b, d = self.shift
            if t0 is None:
                t0 = ctx.t
                self.shift = (t0, a, b, d)
            self.u_rest = a + smoothstep((ctx.t - t0) / d, b - a)
        u_ref = min(max(self.u_rest - self.lean * mu / mg, self.lean_lo), self.lean_hi)
        F = -mu - self.mass * z * self.kp_com * (u - u_ref) - self.kd_l * L
        lo, hi = mg * (u - self.cop_hi), mg * (u - self.cop_lo)  # model CoP u - F/(m g) inside [cop_lo, cop_hi]
        self.F_raw, self.clipped = F, not lo <= F <= hi
        F = min(max(F, lo), hi)
        self._t, self._c = ctx.t, c
        self.F, self.u, self.u_ref, self.L = np.array([F]), u, u_ref, L
        return self.F

    def imposed_at(self, t: float) -> float:
        """The imposed foot moment F_ref [N m] this object gave the tick at time ``t`` [s] (its last evaluation)."""
        if self._t != t:
            raise ValueError(f"FootBalance: F_ref was last evaluated at t={self._t} s, not at t={t} s")
        return float(self.F[0])

    def note(self, ddq: np.ndarray | None, v: np.ndarray) -> None:
        """Record the imposed moment the sent command produces (the observer's prediction for the next tick)."""
        if self._c is None or ddq is None:
            return
        self.applied = float(self._c.M_bm[0] @ ddq[self.act] + self._c.Mdot_bm[0] @ v[self.act])

    def after_step(self, state: State, cmd) -> None:
        self.note(cmd.ddq, state.v)


def _joint_accelerations(ctx, partition, dd: np.ndarray) -> np.ndarray:
    out = np.full(ctx.system.nv, np.nan)  # NaN: the physics decides (the stance foot's rows)
    out[list(partition.active)] = dd
    return out


def _posture_acceleration(ctx, posture) -> np.ndarray:
    """The posture task's PD acceleration as an nv-vector (zero off its joints); ``posture``: .idx, .rows(ctx)."""
    a = np.zeros(ctx.system.nv)
    a[posture.idx] = posture.rows(ctx).b
    return a


class Eq41Balance:
    """Closed form of ``FootBalance / posture``: ``ddtheta = -M_fm^+ dM_fm/dt dtheta + P_fm ddtheta_a + M_fm^+ F_ref``
    (Eq. 41 plus Eq. 18's particular term), ddtheta_a the posture's PD acceleration; NaN where the physics decides."""

    def __init__(self, partition, balance: Callable, posture):
        self.p, self.balance, self.posture = partition, balance, posture

    def __call__(self, ctx) -> np.ndarray:
        act = list(self.p.active)
        c = ctx.coupling(self.p)
        a = _posture_acceleration(ctx, self.posture)
        dd = cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[act], a[act]) + pinv(c.M_bm) @ self.balance(ctx)
        return _joint_accelerations(ctx, self.p, dd)


class SingleSupportCascade:
    """Closed form of ``FootBalance / lifted sole / posture``: Eq. 41 + M_fm^+ F_ref, the lifted sole's rows in
    ker M_fm by :func:`~rnsqp.laws.cascade.pseudoinverse_cascade`, and the posture's PD acceleration projected onto
    the null space left (its pseudoinverse step, the projector being orthogonal). ``foot``: a task with
    ``rows(ctx)`` whose columns are Pinocchio's (the stance foot does not accelerate: the joints' columns act)."""

    def __init__(self, partition, balance: Callable, foot, posture):
        self.p, self.balance, self.foot, self.posture = partition, balance, foot, posture

    def __call__(self, ctx) -> np.ndarray:
        act = list(self.p.active)
        c = ctx.coupling(self.p)
        x1 = cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[act]) + pinv(c.M_bm) @ self.balance(ctx)
        rows = self.foot.rows(ctx)
        x2, P2 = pseudoinverse_cascade([(rows.A[:, act], rows.b)], x1, reactionless_projector(c.M_bm))
        a = _posture_acceleration(ctx, self.posture)
        return _joint_accelerations(ctx, self.p, x2 + P2 @ (a[act] - x2))


# ---- 3-D: the centroidal rows of a free-flyer humanoid -----------------------------------------------------
class LeanTarget:
    """A CoM task's reference (``sample(t)``): the rest place plus the lean, set by :class:`SupportBalance` [m]."""

    def __init__(self, rest: np.ndarray):
        self.value = np.asarray(rest, float).copy()
        self._zero = np.zeros(3)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.value, self._zero, self._zero


class SupportBalance:
    """Level 1's F_ref = -kd_l L (centroidal angular momentum damping) and level 2's CoM target (rest + lean).

    ``L = M_b omega_b + M_bm dtheta``: the angular momentum about the CoM in base axes (partition
    ``base=root_joint[3:6]``). The push observer (:class:`MomentumObserver`) works on the momentum about the fixed
    support point O, ``L_O = R L + (c - O) x m dc`` [world], with the prediction = the moment about O of gravity and
    of the previous command's contact wrenches at the soles. The lean: the CoM's horizontal target is
    ``rest + lean_gain (-mu_y, mu_x) / (m g)``, clipped ``lean_margin`` inside the rectangle of half-extents
    ``half_extent`` about O.

    Args:
        system, partition: the free-flyer robot and its support partition.
        target: the CoM task's :class:`LeanTarget` (its value at construction is the rest place).
        half_extent: (x, y) half-extents of the soles' bounding rectangle [m]; centre: O [m, world].
        soles: the sole frames; ``contact_names[k]`` names sole k's contact in ``cmd.forces`` (6-D wrenches).
        k_o [1/s], kd_l [1/s], lean_gain [-], lean_margin [m].

    Evaluated once per tick by level 1 (cached by time); the CoM task samples the target after it (levels run in
    order). As a hook, ``after_step`` records the sent contact wrenches (the next tick's prediction).
    """

    def __init__(self, system: System, partition, target: LeanTarget, half_extent, centre, soles: Sequence[str],
                 contact_names: Sequence[str], *, k_o: float, kd_l: float, lean_gain: float, lean_margin: float,
                 gravity: float = GRAVITY):
        if len(soles) != len(contact_names):
            raise ValueError(f"SupportBalance: {len(soles)} soles but {len(contact_names)} contact names")
        self.system, self.p, self.target = system, partition, target
        self.soles, self.contact_names = list(soles), list(contact_names)
        self.kd_l, self.lean_gain, self.lean_margin, self.g = kd_l, lean_gain, lean_margin, gravity
        self.base, self.act = list(partition.base), list(partition.active)
        self.mass = total_mass(system)
        self.half = np.asarray(half_extent, float)
        self.O = np.asarray(centre, float)
        self.rest = target.value.copy()
        self.observer = MomentumObserver(k_o, dim=3)
        self.reset()

    @property
    def mu(self) -> np.ndarray:
        """The observed push moment about O [N m, world]."""
        return self.observer.mu

    def reset(self) -> None:
        self._t: float | None = None
        self.observer.reset()
        self.pred = np.zeros(3)
        self.F, self.L, self.lean = np.zeros(3), np.zeros(3), np.zeros(2)
        self.target.value = self.rest.copy()
        self._points: dict[str, np.ndarray] = {}
        self._com = self.rest.copy()

    def __call__(self, ctx) -> np.ndarray:
        if self._t == ctx.t:
            return self.F
        dyn, q, v = ctx.dyn, ctx.state.q, ctx.state.v
        c = ctx.coupling(self.p)
        L = c.M_b @ v[self.base] + c.M_bm @ v[self.act]  # about the CoM, base axes
        com, vcom = dyn.com, dyn.com_jacobian @ v
        L_O = _rotation(q[3:7]) @ L + np.cross(com - self.O, self.mass * vcom)  # about O, world axes
        self._com = com
        first = self.observer.L0 is None
        mu = self.observer.update(ctx.t, L_O, self.pred)
        if first:
            self.pred = self._gravity_moment()
        lean = self.lean_gain * np.array([-mu[1], mu[0]]) / (self.mass * self.g)  # gravity balances the push
        lim = self.half - self.lean_margin
        xy = np.clip(self.rest[:2] + lean, self.O[:2] - lim, self.O[:2] + lim)
        self.lean = xy - self.rest[:2]
        self.target.value = np.r_[xy, self.rest[2]]
        self.F = -self.kd_l * L
        self.L, self._t = L, ctx.t
        self._points = {s: dyn.frame_placement(s).translation.copy() for s in self.soles}
        return self.F

    def imposed_at(self, t: float) -> np.ndarray:
        """The F_ref [N m, base axes] this object gave the tick at time ``t`` [s] (its last evaluation)."""
        if self._t != t:
            raise ValueError(f"SupportBalance: F_ref was last evaluated at t={self._t} s, not at t={t} s")
        return self.F

    def _gravity_moment(self) -> np.ndarray:
        return np.cross(self._com - self.O, np.array([0.0, 0.0, -self.mass * self.g]))

    def note(self, cmd) -> None:
        """The model's moment about O for the next tick: gravity + the command's contact wrenches (world axes)."""
        if self._t is None:
            return
        tau = self._gravity_moment()
        for s, name in zip(self.soles, self.contact_names):
            w = cmd.forces[name]
            tau = tau + np.cross(self._points[s] - self.O, w[:3]) + w[3:]
        self.pred = tau

    def after_step(self, state: State, cmd) -> None:
        self.note(cmd)


def _rotation(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion in Pinocchio's (x, y, z, w) order."""
    x, y, z, w = quat_xyzw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


# ---- hooks: the fall rule and the lift-leg phases --------------------------------------------------------
class Fell(Exception):
    """Raised by :class:`FallGuard` at the first tick beyond its abort tilt (a bisection run is a fall there)."""


class FallGuard:
    """Hook: the stance foot's tilt (a hinge joint of the model) against the fall rule.

    Beyond ``give_up_deg`` the controller stops: this tick's command becomes a halted one (zero torque, the
    plan dropped) and :meth:`rnsqp.Controller.halt` holds it so; ``fell_at`` [s] records when. Beyond
    ``abort_deg`` (if given) it raises :class:`Fell` (``abort_tilt_deg`` records the tilt). Call
    :meth:`bind` with the Controller it is a hook of.
    """

    def __init__(self, system: System, joint: str, give_up_deg: float, abort_deg: float | None = None):
        jid = mujoco.mj_name2id(system.mj_model, mujoco.mjtObj.mjOBJ_JOINT, joint)
        if jid < 0 or system.mj_model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_HINGE:
            raise KeyError(f"FallGuard: robot {system.name!r} has no hinge joint {joint!r}")
        self.tilt_q = int(system.mj_model.jnt_qposadr[jid])  # hinge: the same index in MuJoCo qpos and Pinocchio q
        self.nu = system.nu
        self.give_up = math.radians(give_up_deg)
        self.abort = None if abort_deg is None else math.radians(abort_deg)
        self.ctrl = None
        self.reset()

    def bind(self, ctrl) -> "FallGuard":
        self.ctrl = ctrl
        return self

    def reset(self) -> None:
        self.fell_at: float | None = None
        self.abort_tilt_deg = 0.0

    def tilt_deg(self, q: np.ndarray) -> float:
        return math.degrees(abs(q[self.tilt_q]))

    def after_step(self, state: State, cmd) -> None:
        tilt = abs(state.q[self.tilt_q])
        if self.abort is not None and tilt > self.abort:
            self.abort_tilt_deg = math.degrees(tilt)
            raise Fell
        if self.fell_at is None and tilt > self.give_up:
            if self.ctrl is None:
                raise RuntimeError("FallGuard: call bind(controller) before the run")
            self.fell_at = state.t
            self.ctrl.halt()
            cmd.tau, cmd.ddq, cmd.forces, cmd.residuals, cmd.binding, cmd.levels = np.zeros(self.nu), None, {}, {}, [], []
            cmd.infeasible, cmd.unmet, cmd.halted = False, [], True
            cmd.closed_form_ddq = cmd.closed_form_tau = cmd.closed_form_diff = cmd.closed_form_abs_diff = None


class LiftLegSwitch:
    """Hook and rule of the lift-leg phases (Fig. 12 d-h) of a Controller with phases ``double``, ``single``, ``hold``.

    From the soles' measured loads (:meth:`observe`, once per tick, e.g. from MuJoCo's contact forces as the
    robot's foot force sensors would give them) and the balance's push observer ``mu_hat``:

    * double support (both soles planned), the ankle strategy over both soles;
    * ``hold`` (the push is beyond what both soles hold with the other sole loaded): once the other sole carries
      < ``unload_n`` [N], only the stance sole is planned, the other is held on the floor by ``hold_task`` (its
      integral restarted), the model CoP is kept on the stance sole and the lean over both soles' span (the CoM
      leans over the other foot, which catches it); the CoM's rest place moves to ``hold_rest`` [m] on the stance
      sole in ``hold_shift_s`` [s] (the lean's equilibrium CoP is the rest place, so it must lie on the sole
      planned; left at home, between the soles, the balance asks for a CoP beyond the stance sole at pushes the
      stance sole holds); back to double support, rest place home again, once that sole carries >
      ``touchdown_fraction`` of the weight, or as soon as the balance asks for a CoP beyond the stance sole towards
      it (its clip binds on that side); a one-tick load spike on the held sole can so make a one-tick double
      support, after which the hold restarts (its integral, the rest place's shift from where it was);
    * lift-leg, only while one sole holds the push: once ``|mu_hat|`` has stayed within (``mu_gone``, ``mu_lift``]
      [N m] for ``persist_s`` in double support (and the run never needed ``hold``), the rest place moves over the
      stance sole (``balance.shift_rest(0)``, lean off: the other foot's reaction is no push) while both soles
      stay planned; once the other sole carries < ``touchdown_fraction`` of the weight: single support and lift
      it to ``lift_height`` [m] (``lift.go``), lean on;
    * lifted, once |mu_hat| < ``mu_gone`` for ``quiet_s`` (and ``quiet_s`` after the switch): lower it to
      ``lower_to`` [m] (below the floor: the touch-down is sure);
    * lowering, once that sole carries > ``touchdown_fraction`` of the weight after ``min_single_s``: double
      support again, rest place back home. One lift a run.

    A switch asked on one tick acts from the next (``ctrl.switch``). ``switches``: (t [s], "single" | "double" |
    "hold" | "lift") as they happen. ``supports``: the balance's support edges along u [m] per phase,
    ``{"single": (lo, hi), "double": (lo, hi)}`` (:meth:`FootBalance.set_support`; ``hold``: the CoP single's, the
    lean double's).
    """

    def __init__(self, balance: FootBalance, lift: SmoothstepMove, weight: float, *, supports: dict[str, tuple[float, float]],
                 hold_task, unload_n: float, persist_s: float, mu_lift: float, touchdown_fraction: float,
                 lift_height: float, lower_to: float, mu_gone: float, quiet_s: float, min_single_s: float,
                 hold_rest: float, hold_shift_s: float):
        if set(supports) != {"single", "double"}:
            raise ValueError(f"LiftLegSwitch: supports must name the phases 'single' and 'double', got {sorted(supports)}")
        if not 0 <= mu_gone < mu_lift:
            raise ValueError(f"LiftLegSwitch: needs 0 <= mu_gone < mu_lift [N m], got {mu_gone}, {mu_lift}")
        if not supports["double"][0] < supports["single"][0]:  # the hold's way back reads F_raw > F as "towards it"
            raise ValueError(f"LiftLegSwitch: the other sole must lie at lower u than the stance sole (supports "
                             f"{supports}); the hold rule is written for that side")
        if not supports["single"][0] <= hold_rest <= supports["single"][1]:
            raise ValueError(f"LiftLegSwitch: hold_rest {hold_rest} m must lie on the stance sole {supports['single']}")
        if not hold_shift_s > 0:
            raise ValueError(f"LiftLegSwitch: hold_shift_s must be positive [s], got {hold_shift_s}")
        self.supports, self.hold_task = supports, hold_task
        self.hold_rest, self.hold_shift_s = float(hold_rest), float(hold_shift_s)
        self.balance, self.lift, self.weight = balance, lift, weight
        self.unload_n, self.persist_s, self.mu_lift = unload_n, persist_s, mu_lift
        self.touchdown, self.lift_height, self.lower_to = touchdown_fraction, lift_height, lower_to
        self.mu_gone, self.quiet_s, self.min_single_s = mu_gone, quiet_s, min_single_s
        self.reset()

    def reset(self) -> None:
        self.switches: list[tuple[float, str]] = []
        self.pending: str | None = None
        self.phase_since = 0.0
        self.mu_quiet_since: float | None = None
        self.within_since: float | None = None
        self.lowering = self.lifted = self.preparing = self.done = False

    def _request(self, ctrl, phase: str) -> None:
        if phase == ctrl.phase:
            return
        leaving = ctrl.phase
        ctrl.switch(phase)
        self.pending = phase
        b = self.balance
        if phase == "hold":
            b.set_support(*self.supports["double"], cop=self.supports["single"])
            self.hold_task.restart()
            b.shift_rest(self.hold_rest, self.hold_shift_s)
            self.done = True  # a push beyond one sole's reach: no lift in this run
        else:
            b.set_support(*self.supports[phase])
        if phase == "single":
            self.lift.reset()
        elif phase == "double" and (leaving == "hold" or self.lifted):  # back on both soles, or touch-down
            b.shift_rest(b.u_home)
            b.lean = 1.0  # (already 1 after a hold: only the lift-leg preparation turns it off)

    def observe(self, ctrl, t: float, other_sole_N: float) -> None:
        """The rule at time t [s]: the other (liftable) sole's normal load [N]."""
        if ctrl.halted:
            return
        b = self.balance
        if ctrl.phase == "hold":
            wants_other = b.clipped and b.F_raw > b.F[0]  # the CoP asked beyond the stance sole, towards the other
            if other_sole_N > self.touchdown * self.weight or wants_other:
                self._request(ctrl, "double")
        elif ctrl.phase == "double":
            mu = abs(b.mu)
            within = self.mu_gone < mu <= self.mu_lift and not self.done
            self.within_since = (self.within_since if self.within_since is not None else t) if within else None
            if self.preparing and other_sole_N < self.touchdown * self.weight:
                self.preparing, self.done = False, True
                self._request(ctrl, "single")
            elif not self.preparing and other_sole_N < self.unload_n:
                self._request(ctrl, "hold")
            elif not self.preparing and self.within_since is not None and t - self.within_since >= self.persist_s:
                self.preparing = True  # the CoM over the stance sole, still on both soles
                b.shift_rest(0.0)
                b.lean = 0.0
        elif not self.lifted and not self.lowering:
            self.lift.go(t, self.lift_height)
            self.lifted = True
            b.lean = 1.0
            self.switches.append((t, "lift"))
        elif self.lowering and other_sole_N > self.touchdown * self.weight and t - self.phase_since > self.min_single_s:
            self._request(ctrl, "double")

    def after_step(self, state: State, cmd) -> None:
        if cmd.halted:
            return
        t = state.t
        if self.pending is not None:  # the first tick of the new phase
            self.phase_since = t
            self.switches.append((t, self.pending))
            self.pending = None
        if cmd.phase != "single" or self.lowering or not self.lifted:
            return
        if abs(self.balance.mu) < self.mu_gone:
            self.mu_quiet_since = t if self.mu_quiet_since is None else self.mu_quiet_since
            if t - self.mu_quiet_since > self.quiet_s and t - self.phase_since > self.quiet_s:
                self.lift.go(t, self.lower_to)
                self.lowering = True
        else:
            self.mu_quiet_since = None
