"""The constraints every tick has, whatever the stack: physics and limits.

With ``x = [dv; lambda]`` and the equation of motion ``M dv + h = S^T tau + J_c^T lambda``:
  * unactuated rows (base, passive, elastic — springs and dampers are in h): ``M_u dv - J_c,u^T lambda = -h_u``;
  * each contact's acceleration constraint and force limits (friction pyramid, unilateral, CoP);
  * torque limits on the actuated rows: ``tau_lo <= M_a dv + h_a - J_c,a^T lambda <= tau_hi``;
  * joint position limits as acceleration bounds over a short horizon T:
    ``q + v T + 1/2 dv T^2`` stays inside the range.
Torques are recovered from the actuated rows (Eqs. 19 and 39 in the general, contact-aware form).
"""

from __future__ import annotations

import numpy as np

from .qp import HardConstraints
from .task import Contact, Layout, TaskRows, TickContext


def contact_jacobian_transpose(ctx: TickContext, contacts: list[Contact]) -> np.ndarray:
    """nv x n_lambda matrix mapping all contact forces into generalized forces (once per tick and contact set)."""
    key = ("contact_jacobian_transpose", tuple(id(c) for c in contacts))
    JcT = ctx.cache.get(key)
    if JcT is None:
        blocks = [c.jacobian_transpose(ctx) for c in contacts]
        JcT = ctx.cache[key] = np.hstack(blocks) if blocks else np.zeros((ctx.layout.nv, 0))
    return JcT


def hard_constraints(ctx: TickContext, contacts: list[Contact], torque_limits: bool = True,
                     joint_limits: bool = True, limit_horizon: float = 0.02) -> HardConstraints:
    """Equalities and inequalities over x for this tick (see module doc)."""
    sys_, dyn, lay = ctx.system, ctx.dyn, ctx.layout
    nx, nv = lay.nx, lay.nv
    JcT = contact_jacobian_transpose(ctx, contacts)
    u = sys_.unactuated
    E_rows, f_rows = [], []
    if u.size:
        Eu = np.zeros((u.size, nx))
        Eu[:, :nv] = dyn.M[u]
        Eu[:, nv:] = -JcT[u]
        E_rows.append(Eu)
        f_rows.append(-dyn.h[u])
    C_rows, lo, hi, labels = [], [], [], []
    for c in contacts:
        rows = c.constraint(ctx)
        E_rows.append(rows.A)
        f_rows.append(rows.b)
        lim = c.force_limits(ctx)
        if lim is not None and lim.A.shape[0]:
            C_rows.append(lim.A)
            lo.append(np.full(lim.A.shape[0], -np.inf))
            hi.append(lim.b)
            labels.extend(lim.labels or [f"{c.name}:{i}" for i in range(lim.A.shape[0])])
    for enabled, block in ((torque_limits, lambda: torque_limit_bounds(ctx, contacts)),
                           (joint_limits, lambda: joint_limit_bounds(ctx, limit_horizon))):
        if enabled:
            Cb, lb, ub, lab = block()
            if Cb.shape[0]:
                C_rows.append(Cb)
                lo.append(lb)
                hi.append(ub)
                labels.extend(lab)
    E = np.vstack(E_rows) if E_rows else np.zeros((0, nx))
    f = np.concatenate(f_rows) if f_rows else np.zeros(0)
    C = np.vstack(C_rows) if C_rows else np.zeros((0, nx))
    return HardConstraints(E, f, C, np.concatenate(lo) if lo else np.zeros(0), np.concatenate(hi) if hi else np.zeros(0), labels)


def torques(ctx: TickContext, contacts: list[Contact], x: np.ndarray) -> np.ndarray:
    """Actuator torques from the actuated rows: ``tau = (M dv + h - J_c^T lambda)_a``."""
    nv = ctx.layout.nv
    gen = ctx.dyn.M @ x[:nv] + ctx.dyn.h - contact_jacobian_transpose(ctx, contacts) @ x[nv:]
    return gen[ctx.system.actuated]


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
    sys_, dyn, nv = ctx.system, ctx.dyn, ctx.layout.nv
    lim = _limit_tables(ctx)
    rows = lim.torque_dofs
    C = np.zeros((rows.size, ctx.layout.nx))
    C[:, :nv] = dyn.M[rows]
    C[:, nv:] = -contact_jacobian_transpose(ctx, contacts)[rows]
    h = dyn.h[rows]
    return C, lim.torque_lower - h, lim.torque_upper - h, lim.torque_labels


def joint_limit_bounds(ctx: TickContext, horizon: float) -> Bounds:
    """``q + v T + 1/2 dv T^2`` inside the joint range, i.e. bounds on dv over the horizon T [s]."""
    sys_ = ctx.system
    lim = _limit_tables(ctx)
    idx = lim.joint_dofs
    qd = sys_.joint_positions(ctx.state.q)[idx]
    C = np.zeros((idx.size, ctx.layout.nx))
    C[np.arange(idx.size), idx] = 1.0
    v, T = ctx.state.v[idx], horizon
    return (C, 2.0 * (lim.q_lower - qd - v * T) / T**2, 2.0 * (lim.q_upper - qd - v * T) / T**2, lim.joint_labels)


class LimitTables:
    """Which dofs and actuators have limits, and their bounds: read once when a Controller is made."""

    def __init__(self, sys_) -> None:
        limited = np.isfinite(sys_.torque_lower) | np.isfinite(sys_.torque_upper)
        self.torque_dofs = sys_.actuated[limited]
        self.torque_lower, self.torque_upper = sys_.torque_lower[limited], sys_.torque_upper[limited]
        self.torque_labels = [f"torque:{sys_.actuator_names[i]}" for i in np.flatnonzero(limited)]
        self.joint_dofs = np.array([i for i in range(sys_.nv) if np.isfinite(sys_.q_lower[i]) or np.isfinite(sys_.q_upper[i])],
                                   dtype=int)
        self.q_lower, self.q_upper = sys_.q_lower[self.joint_dofs], sys_.q_upper[self.joint_dofs]
        names = {sl.start: n for n, sl in sys_.dof_slices.items() if sl.stop - sl.start == 1}
        self.joint_labels = [f"joint_limit:{names.get(i, i)}" for i in self.joint_dofs]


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


def joint_limit_rows(ctx: TickContext, horizon: float) -> TaskRows:
    return as_inequality_rows(joint_limit_bounds(ctx, horizon))
