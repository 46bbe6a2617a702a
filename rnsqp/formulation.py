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
from .task import Contact, Layout, TickContext


def contact_jacobian_transpose(ctx: TickContext, contacts: list[Contact]) -> np.ndarray:
    """nv x n_lambda matrix mapping all contact forces into generalized forces."""
    blocks = [c.jacobian_transpose(ctx) for c in contacts]
    return np.hstack(blocks) if blocks else np.zeros((ctx.layout.nv, 0))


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
    if torque_limits:
        a = sys_.actuated
        limited = np.isfinite(sys_.torque_lower) | np.isfinite(sys_.torque_upper)
        if np.any(limited):
            Ct = np.zeros((int(limited.sum()), nx))
            Ct[:, :nv] = dyn.M[a[limited]]
            Ct[:, nv:] = -JcT[a[limited]]
            C_rows.append(Ct)
            lo.append(sys_.torque_lower[limited] - dyn.h[a[limited]])
            hi.append(sys_.torque_upper[limited] - dyn.h[a[limited]])
            labels.extend(f"torque:{sys_.actuator_names[i]}" for i in np.flatnonzero(limited))
    if joint_limits:
        qd = sys_.joint_positions(ctx.state.q)
        T = limit_horizon
        idx = [i for i in range(nv) if np.isfinite(sys_.q_lower[i]) or np.isfinite(sys_.q_upper[i])]
        if idx:
            Cj = np.zeros((len(idx), nx))
            Cj[np.arange(len(idx)), idx] = 1.0
            v = ctx.state.v[idx]
            C_rows.append(Cj)
            lo.append(2.0 * (sys_.q_lower[idx] - qd[idx] - v * T) / T**2)
            hi.append(2.0 * (sys_.q_upper[idx] - qd[idx] - v * T) / T**2)
            names = {sl.start: n for n, sl in sys_.dof_slices.items() if sl.stop - sl.start == 1}
            labels.extend(f"joint_limit:{names.get(i, i)}" for i in idx)
    E = np.vstack(E_rows) if E_rows else np.zeros((0, nx))
    f = np.concatenate(f_rows) if f_rows else np.zeros(0)
    C = np.vstack(C_rows) if C_rows else np.zeros((0, nx))
    return HardConstraints(E, f, C, np.concatenate(lo) if lo else np.zeros(0), np.concatenate(hi) if hi else np.zeros(0), labels)


def torques(ctx: TickContext, contacts: list[Contact], x: np.ndarray) -> np.ndarray:
    """Actuator torques from the actuated rows: ``tau = (M dv + h - J_c^T lambda)_a``."""
    nv = ctx.layout.nv
    gen = ctx.dyn.M @ x[:nv] + ctx.dyn.h - contact_jacobian_transpose(ctx, contacts) @ x[nv:]
    return gen[ctx.system.actuated]


def complete_acceleration(hard: HardConstraints, dv_partial: np.ndarray, layout: Layout) -> np.ndarray:
    """x from prescribed accelerations (NaN where unknown): solve the hard equalities for the rest.

    This is how a closed-form law's joint accelerations become a full state acceleration and
    contact forces (base rows of Eqs. 14/33, contact constraints), in least squares.
    """
    known = np.zeros(layout.nx, dtype=bool)
    known[: layout.nv] = np.isfinite(dv_partial)
    x = np.zeros(layout.nx)
    x[: layout.nv][known[: layout.nv]] = dv_partial[known[: layout.nv]]
    unknown = ~known
    if hard.E.shape[0] and np.any(unknown):
        rhs = hard.f - hard.E[:, known] @ x[known]
        x[unknown] = np.linalg.lstsq(hard.E[:, unknown], rhs, rcond=None)[0]
    return x
