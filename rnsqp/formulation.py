"""The constraints every tick has, whatever the stack: physics and limits.

With ``x = [dv; lambda]`` and the equation of motion ``M dv + h = S^T tau + J_c^T lambda``:
  * unactuated rows (base, passive, elastic — springs and dampers are in h): ``M_u dv - J_c,u^T lambda = -h_u``;
  * each contact's acceleration constraint and force limits (friction pyramid, unilateral, CoP);
  * torque limits on the actuated rows: ``tau_lo <= M_a dv + h_a - J_c,a^T lambda <= tau_hi``;
  * joint position, velocity and acceleration limits as bounds on dv that are viable in discrete time
    (a joint inside them can always be stopped before its range ends; :func:`joint_limit_bounds`).
Torques are recovered from the actuated rows (Eqs. 19 and 39 in the general, contact-aware form).
"""

from __future__ import annotations

import numpy as np

from .qp import HardConstraints
from .partition import index_or_slice
from .task import Contact, Layout, TaskRows, TickContext, selection_rows


def contact_jacobian_transpose(ctx: TickContext, contacts: list[Contact]) -> np.ndarray:
    """nv x n_lambda matrix mapping all contact forces into generalized forces (once per tick and contact set)."""
    def stacked() -> np.ndarray:
        blocks = [c.jacobian_transpose(ctx) for c in contacts]
        if not blocks:
            return np.zeros((ctx.layout.nv, 0))
        return np.concatenate(blocks, axis=1) if all(b.ndim == 2 for b in blocks) else np.hstack(blocks)

    return ctx.memo(contacts, stacked)  # the controller passes the same list object all tick


def hard_constraints(ctx: TickContext, contacts: list[Contact], torque_limits: bool = True,
                     joint_limits: bool = True, limit_horizon: float | None = None) -> HardConstraints:
    """Equalities and inequalities over x for this tick (see module doc)."""
    sys_, dyn, lay = ctx.system, ctx.dyn, ctx.layout
    nx, nv = lay.nx, lay.nv
    lim = _limit_tables(ctx)
    E_rows, f_rows = [], []
    if lim.n_unactuated:
        u = lim.unactuated  # a slice where contiguous (a free-flyer's rows 0:6)
        if contacts:
            Eu = np.empty((lim.n_unactuated, nx))
            Eu[:, :nv] = dyn.M[u]
            np.negative(contact_jacobian_transpose(ctx, contacts)[u], out=Eu[:, nv:])
        else:  # x is dv alone
            Eu = dyn.M[u].copy() if isinstance(u, slice) else dyn.M[u]
        E_rows.append(Eu)
        f_rows.append(-dyn.h[u])
    C_rows, lo, hi, labels = [], [], [], []
    for c in contacts:
        rows = c.constraint(ctx)
        E_rows.append(rows.A)
        f_rows.append(rows.b)
        cl = c.force_limits(ctx)
        if cl is not None and cl.A.shape[0]:
            C_rows.append(cl.A)
            lo.append(np.full(cl.A.shape[0], -np.inf))
            hi.append(cl.b)
            labels.extend(cl.labels or [f"{c.name}:{i}" for i in range(cl.A.shape[0])])
    blocks = []
    if torque_limits and lim.torque_dofs.size:  # (no motor with a finite limit: no rows)
        blocks.append(torque_limit_bounds(ctx, contacts))
    if joint_limits and lim.joint_dofs.size:
        blocks.append(joint_limit_bounds(ctx, limit_horizon))
    for Cb, lb, ub, lab in blocks:
        if Cb.shape[0]:
            C_rows.append(Cb)
            lo.append(lb)
            hi.append(ub)
            labels.extend(lab)
    return HardConstraints(_stacked(E_rows, nx), _joined(f_rows), _stacked(C_rows, nx), _joined(lo), _joined(hi), labels)


def _stacked(blocks: list[np.ndarray], nx: int) -> np.ndarray:
    """Row blocks as one matrix (one block as it is: no copy a tick)."""
    if len(blocks) > 1:  # np.vstack's result; without its wrapper when every block is 2-D already
        return np.concatenate(blocks) if all(b.ndim == 2 for b in blocks) else np.vstack(blocks)
    return blocks[0] if blocks else np.zeros((0, nx))


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if len(parts) > 1 else (parts[0] if parts else np.zeros(0))


def torques(ctx: TickContext, contacts: list[Contact], x: np.ndarray) -> np.ndarray:
    """Actuator torques from the actuated rows: ``tau = (M dv + h - J_c^T lambda)_a``."""
    nv = ctx.layout.nv
    gen = ctx.dyn.M.dot(x[:nv]) + ctx.dyn.h
    if contacts:
        gen = gen - contact_jacobian_transpose(ctx, contacts).dot(x[nv:])
    act = ctx.limits.actuated if ctx.limits is not None and ctx.system is ctx.limits.system else ctx.system.actuated
    return gen[act]


def complete_acceleration(hard: HardConstraints, x_partial: np.ndarray, layout: Layout) -> np.ndarray:
    """x from prescribed entries (NaN where unknown): solve the hard equalities for the rest.

    ``x_partial`` is an nv-vector of accelerations or a full nx-vector that may also prescribe contact
    forces (e.g. a force the law regulates, which the hard rows alone cannot tell from the other
    contacts' forces). This is how a closed-form law's joint accelerations become a full state
    acceleration and contact forces (base rows of Eqs. 14/33, contact constraints), in least squares.
    """
    x = np.full(layout.nx, np.nan)
    x[: x_partial.size] = x_partial
    known = np.isfinite(x)
    x[~known] = 0.0
    unknown = ~known
    if hard.E.shape[0] and np.any(unknown):
        rhs = hard.f - hard.E[:, known] @ x[known]
        x[unknown] = np.linalg.lstsq(hard.E[:, unknown], rhs, rcond=None)[0]
    return x


Bounds = tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]


def torque_limit_bounds(ctx: TickContext, contacts: list[Contact]) -> Bounds:
    """``tau_lo - h_a <= M_a dv - J_c,a^T lambda <= tau_hi - h_a`` on actuators with finite limits."""
    dyn, nv = ctx.dyn, ctx.layout.nv
    lim = _limit_tables(ctx)
    if not lim.torque_dofs.size:  # no motor has a finite limit (e.g. the space robots)
        return np.zeros((0, ctx.layout.nx)), np.zeros(0), np.zeros(0), []
    rows = lim.torque_rows  # torque_dofs, as a slice where contiguous
    C = np.empty((lim.torque_dofs.size, ctx.layout.nx))
    C[:, :nv] = dyn.M[rows]
    if contacts:
        np.negative(contact_jacobian_transpose(ctx, contacts)[rows], out=C[:, nv:])
    else:
        C[:, nv:] = 0.0
    h = dyn.h[rows]
    return C, lim.torque_lower - h, lim.torque_upper - h, lim.torque_labels


def joint_limit_bounds(ctx: TickContext, horizon: float | None = None) -> Bounds:
    """Bounds on each limited joint's acceleration dv that keep it viable in discrete time [rad/s² or m/s²].

    The acceleration a is held for one period T (``horizon``; None: the control period ``ctx.dt``), so
    ``v1 = v + a T`` and ``q1 = q + v T + a T²/2``. Rows (see :func:`viable_acceleration_bounds`):

    * velocity: ``|v1| <= v_max`` (``System.velocity_limit``); a joint already faster is braked at ``a_brake``;
    * position, viable: ``a`` at most the upper root of ``v1² = 2 a_brake (q_max - m - q1)`` (and the mirror for
      q_min; the lower root is not imposed, so a joint moving away from the end is never held back): from the
      next tick on, braking at ``a_brake`` stops the joint before ``q_max - m``. The condition is invariant under
      the held-acceleration update (braking at ``a_brake`` keeps it exactly), so a joint that starts inside
      it never leaves its range. Exact in a (one joint, one variable: the quadratic's upper root), no
      linearisation. The square also bounds a v1 < 0, which only matters within half a period's travel of
      the end (``q_max - m - q < v T / 2``): there it is stricter than viability (``max(v1, 0)²``) needs, on
      the safe side. See :func:`_upper_bound` for the states outside the viable set;
    * acceleration: ``|a| <= acc_limit`` where the model sets one (``System.acc_limit``).

    ``a_brake`` is the model's acceleration limit or the default of :class:`LimitTables`; ``m`` is
    :data:`LIMIT_MARGIN`, so that MuJoCo's own limit constraint (active from the range on) never acts.
    """
    lim = _limit_tables(ctx)
    idx = lim.joint_dofs
    T = float(ctx.dt if horizon is None else horizon)
    if not T > 0:
        raise ValueError(f"joint-limit period must be positive, got {T} s")
    if lim.joint_q is not None and ctx.system is lim.system:  # the joints' positions, read straight from q
        qd = ctx.state.q[lim.joint_q]
    else:
        qd = ctx.system.joint_positions(ctx.state.q)[idx]
    lo, hi = lim.viable_bounds(qd, ctx.state.v[lim.joint_v], T)
    return lim.joint_rows(ctx.layout.nx), lo, hi, lim.joint_labels


LIMIT_MARGIN = 1e-4  # rad or m kept from each range end: MuJoCo's limit force acts from the end on, not before


def _upper_bound(D: np.ndarray, v: np.ndarray, a_b: np.ndarray, v_max: np.ndarray, T: float,
                 per_period: tuple | None = None) -> np.ndarray:
    """Largest a with ``(v + aT)² <= 2 a_b (D - vT - aT²/2)``, D the distance to the (upper) end.

    Where the quadratic has roots (disc >= 0): its upper root, also when that is below -a_b (a state outside
    the viable set that one period of harder braking returns into it: Talos's grippers at the start, 0.67
    rad/s 8 mrad from the margin, 29.4 rad/s² over the 20 ms horizon). A state past the end (D < 0) is pulled
    back at the speed from which a_b stops over |D| (capped at v_max), with a deceleration of at most a_b. A
    state inside the range with no root (too fast to be returned into the viable set within one period; only
    after a disturbance or a start outside it) could only be kept inside by stopping within one tick
    (measured: 1e4 rad/s² asked of Talos's ankles): it brakes at a_b, the most the bound counts on, and
    MuJoCo's limit may then act (the probe reports it).

    ``per_period``: :func:`period_constants` of ``(a_b, T)``, when kept from an earlier call (the same bits).
    """
    abTT, abT, neg_ab, twoT = period_constants(a_b, T) if per_period is None else per_period
    disc = a_b * (abTT + 8.0 * D - 4.0 * v * T)
    root = (-2.0 * v - abT + np.sqrt(np.maximum(disc, 0.0))) / twoT
    # too fast to be stopped at a_b (a contact or a disturbance pushed it there): brake at a_b. Stopping
    # within one tick instead asked Talos's rocking ankles for 3e3-1e4 rad/s² (measured), which made the
    # hard rows infeasible and the fallback's least squares threw the robot over
    out = np.where(disc >= 0.0, root, neg_ab)
    past = D < 0.0
    if past.any():
        # past the end (by the margin, normally: MuJoCo's integrator is not the held-acceleration model):
        # back at the speed from which a_b stops over |D|, but decelerating at most a_b, the braking counted on
        Dp, vp, abp = D[past], v[past], a_b[past]
        out[past] = np.maximum((-np.minimum(np.sqrt(-2.0 * abp * Dp), v_max[past]) - vp) / T, -abp)
    return out


def period_constants(a_b: np.ndarray, T: float) -> tuple:
    """The products of constants :func:`_upper_bound` uses, ``(a_b T², a_b T, -a_b, 2 T)``, for one period T."""
    return a_b * T * T, a_b * T, -a_b, 2.0 * T


def viable_acceleration_bounds(q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray,
                               v_max: np.ndarray, a_brake: np.ndarray, a_box: np.ndarray, T: float,
                               margin: float = LIMIT_MARGIN) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (lo, hi) acceleration bounds (see :func:`joint_limit_bounds`); ±inf where no limit applies.

    Where the bounds cross (a state no acceleration within ``a_box`` can rescue) they are returned as
    computed: the tick's hard level is then infeasible and the Controller's fallback reports it.
    """
    ends = np.concatenate([q_upper - margin, -(q_lower + margin)])
    return _viable(q, v, ends, np.isfinite(ends), np.tile(a_brake, 2), np.tile(v_max, 2), v_max, a_brake, a_box, T)


def _viable(q, v, ends, finite_ends, ab2, vmax2, v_max, a_brake, a_box, T, rate_limited: bool = True,
            per_period: tuple | None = None):
    """The bounds, with the lower range end as the upper end's mirror image (q -> -q): one vectorised call.

    ``rate_limited=False`` says no joint has a finite velocity or acceleration limit (the rows below are
    then infinite and are skipped); ``per_period``: as :func:`_upper_bound`'s."""
    n = q.size
    D = np.empty(2 * n)  # the distances to the ends: (q_max - m) - q, and -(q_min + m) - (-q) = ... + q
    np.subtract(ends[:n], q, out=D[:n])
    np.add(ends[n:], q, out=D[n:])
    vv = np.empty(2 * n)
    vv[:n] = v
    np.negative(v, out=vv[n:])
    with np.errstate(invalid="ignore"):  # an infinite range end gives an infinite bound, never NaN
        b = _upper_bound(D, vv, ab2, vmax2, T, per_period)
    b[~finite_ends] = np.inf
    if not rate_limited:
        return -b[n:], b[:n]
    # velocity: back under v_max within one tick, but a joint already faster than v_max (a contact or a
    # disturbance pushed it) is braked at a_brake, not within one tick: measured on Talos, whose feet rock on
    # MuJoCo's floor, one-tick recovery asked for 3e3 rad/s² and made the hard rows infeasible
    hi = np.minimum(np.maximum((v_max - v) / T, -a_brake), a_box)
    lo = np.maximum(np.minimum((-v_max - v) / T, a_brake), -a_box)
    return np.maximum(lo, -b[n:]), np.minimum(hi, b[:n])


DEFAULT_ACC_LIMIT = 10.0  # rad/s² (m/s²): braking deceleration where the model gives none (a Panda-class arm's)
TORQUE_SHARE = 0.5  # share of a joint's torque limit the default braking may use (the rest: gravity, coupling)


class LimitTables:
    """Which dofs and actuators have limits, and their bounds: read once when a Controller is made.

    Joint rows exist for every dof with a finite position, velocity or acceleration limit. The braking
    deceleration ``a_brake`` of the viable position bounds is the model's ``acc_limit`` where it sets
    one; elsewhere :data:`DEFAULT_ACC_LIMIT`, lowered for a torque-limited joint to what
    :data:`TORQUE_SHARE` of its torque gives against its own inertia at the home state
    (``share * tau_max / M_jj``), so that a motor can deliver the braking the bound counts on. Only a
    model's explicit ``acc_limit`` also bounds |dv| (``a_box``); the default is a braking assumption.
    """

    def __init__(self, sys_) -> None:
        limited = np.isfinite(sys_.torque_lower) | np.isfinite(sys_.torque_upper)
        self.torque_dofs = sys_.actuated[limited]
        self.torque_lower, self.torque_upper = sys_.torque_lower[limited], sys_.torque_upper[limited]
        self.torque_labels = [f"torque:{sys_.actuator_names[i]}" for i in np.flatnonzero(limited)]
        nv = sys_.nv
        v_lim = getattr(sys_, "velocity_limit", np.full(nv, np.inf))
        a_lim = getattr(sys_, "acc_limit", np.full(nv, np.inf))
        with np.errstate(invalid="ignore"):  # free-joint rows hold NaN: never limited
            has = (np.isfinite(sys_.q_lower) | np.isfinite(sys_.q_upper) | np.isfinite(v_lim) | np.isfinite(a_lim))
        self.joint_dofs = np.flatnonzero(has).astype(int)
        idx = self.joint_dofs
        self.q_lower = np.where(np.isfinite(sys_.q_lower[idx]), sys_.q_lower[idx], -np.inf)
        self.q_upper = np.where(np.isfinite(sys_.q_upper[idx]), sys_.q_upper[idx], np.inf)
        self.v_max = np.asarray(v_lim, dtype=float)[idx].copy()
        self.a_box = np.asarray(a_lim, dtype=float)[idx].copy()
        self.a_brake = np.where(np.isfinite(self.a_box), self.a_box, _default_braking(sys_, idx))
        names = {sl.start: n for n, sl in sys_.dof_slices.items() if sl.stop - sl.start == 1}
        self.joint_labels = [f"joint_limit:{names.get(i, i)}" for i in self.joint_dofs]
        # both range ends as one vector (the lower end mirrored, q -> -q), for viable_bounds
        self._ends = np.concatenate([self.q_upper - LIMIT_MARGIN, -(self.q_lower + LIMIT_MARGIN)])
        self._finite_ends = np.isfinite(self._ends)
        self._ab2, self._vmax2 = np.tile(self.a_brake, 2), np.tile(self.v_max, 2)
        self._rate_limited = bool(np.isfinite(self.v_max).any() or np.isfinite(self.a_box).any())
        # read every tick, so read once: index sets as slices where contiguous, the joints' places in q
        self.system = sys_
        self.unactuated = index_or_slice(tuple(int(i) for i in sys_.unactuated))
        self.actuated = index_or_slice(tuple(int(i) for i in sys_.actuated))
        self.n_unactuated = int(sys_.unactuated.size)
        self.torque_rows = index_or_slice(tuple(int(i) for i in self.torque_dofs))
        self.joint_v = index_or_slice(tuple(int(i) for i in self.joint_dofs))
        self.joint_q = sys_.joint_position_index(self.joint_dofs) if self.joint_dofs.size else None
        self._joint_rows: dict[int, np.ndarray] = {}
        self._per_period: dict[float, tuple] = {}

    def joint_rows(self, nx: int) -> np.ndarray:
        """The joint-limit rows over x (read-only selection rows of :func:`rnsqp.task.selection_rows`)."""
        A = self._joint_rows.get(nx)
        if A is None:
            A = self._joint_rows[nx] = selection_rows(self.joint_dofs, nx)
        return A

    def viable_bounds(self, q: np.ndarray, v: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
        """:func:`viable_acceleration_bounds` for these joints, with the constant parts kept (the products of
        constants once per period ``T``: :func:`period_constants`)."""
        c = self._per_period.get(T)
        if c is None:
            c = self._per_period[T] = period_constants(self._ab2, T)
        return _viable(q, v, self._ends, self._finite_ends, self._ab2, self._vmax2, self.v_max, self.a_brake,
                       self.a_box, T, self._rate_limited, c)


def _default_braking(sys_, idx: np.ndarray) -> np.ndarray:
    """DEFAULT_ACC_LIMIT per dof, lowered to TORQUE_SHARE * tau_max / M_jj(home) for torque-limited joints."""
    a = np.full(idx.size, DEFAULT_ACC_LIMIT)
    tau = np.full(sys_.nv, np.inf)
    tau[sys_.actuated] = np.minimum(np.abs(sys_.torque_lower), np.abs(sys_.torque_upper))
    sel = np.isfinite(tau[idx])
    if not sel.any():
        return a
    import pinocchio as pin  # only here: the home inertia, once per Controller

    try:
        q = sys_.keyframe().q
    except KeyError:  # a model without a home keyframe: Pinocchio's neutral configuration
        q = pin.neutral(sys_.model)
    M = pin.crba(sys_.model, sys_.model.createData(), q)
    a[sel] = np.minimum(a[sel], TORQUE_SHARE * tau[idx][sel] / np.diag(M)[idx][sel])
    return a


def _limit_tables(ctx: TickContext) -> LimitTables:
    # the controller's tables (read when it was made); a context without them reads the System now
    return ctx.limits if ctx.limits is not None else LimitTables(ctx.system)


def as_inequality_rows(bounds: Bounds) -> TaskRows:
    """Two-sided bounds ``l <= C x <= u`` as one-sided task rows ``[C; -C] x <= [u; -l]`` (finite ones)."""
    C, l, u, labels = bounds
    up, lo = np.isfinite(u), np.isfinite(l)
    return TaskRows(np.vstack([C[up], -C[lo]]), np.concatenate([u[up], -l[lo]]), "ineq",
                    [f"{x}:upper" for x, k in zip(labels, up) if k] + [f"{x}:lower" for x, k in zip(labels, lo) if k])


def torque_limit_rows(ctx: TickContext, contacts: list[Contact]) -> TaskRows:
    return as_inequality_rows(torque_limit_bounds(ctx, contacts))


def joint_limit_rows(ctx: TickContext, horizon: float | None = None) -> TaskRows:
    return as_inequality_rows(joint_limit_bounds(ctx, horizon))
