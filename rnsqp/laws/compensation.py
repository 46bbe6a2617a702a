"""Eq. 30: a compensating subsystem cancels the task arm's reaction on a flexible base and injects damping.

    ddq_c = M_bc^+ (G_c V_b - M_br ddq_r - N) + P_bc ddq_ca                       (Eq. 30)

with the task arm's ``ddq_r`` from the resolved-acceleration law of its end link,
``ddq_r = J_r^+ (a_hand - J_b dV_b - J_h ddq_h - J_c ddq_c) + (I - J_r^+ J_r) ddq_ra``: the hand rows of the
stack (PD on the reference, drift, world Jacobian J over dv), the base acceleration Eq. 29 predicts once
Eq. 30 holds, ``M_b dV_b = -h_b - (G_c V_b - N)``, and the held joints' PD accelerations ddq_h. When the
compensating set carries the hand (J_c != 0, e.g. a compensating torso) ddq_r and ddq_c are solved together.
The RNS input ``ddq_ca`` is the compensating posture's PD acceleration, optionally corrected inside
ker M_bc to meet static-balance rows (a least-squares level: :func:`rnsqp.laws.cascade.pseudoinverse_cascade`).
This is the one point that meets every row of the matching prioritised stack (hand [+ hold] / Eq. 30 /
ker J_r posture [+ balance] / ker M_bc posture), so with no inequality binding the QP returns it to round-off.
Units: SI (rad/s², N·m); joint indices are velocity indices.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .. import closed_form as cf
from ..rns import coupling_inertia_of, pinv, reactionless_projector
from .cascade import pseudoinverse_cascade


class CompensationLaw:
    """Eq. 30 with the task arm's hand law (module doc): ``law(ctx)`` -> nv-vector, NaN on the base rows.

    Args (duck-typed tasks, already bound to ``system``):
        partition: base rows b = the flexible base, active set c = the compensating joints.
        task_arm: velocity indices of the task arm's joints r (those the hand law resolves).
        hand: ``rows(ctx)`` -> (A, b): the hand's acceleration rows over x (J dv = a_hand).
        compensating: ``G`` (n_base x n_base damping gain G_c [N·m·s/rad]) and ``base_nonlinear(ctx)`` (N).
        task_posture: ``ctx -> (len(r),)`` the task arm's PD acceleration ddq_ra, projected onto ker J_r.
        comp_posture: ``ctx -> (len(c),)`` the compensating posture's PD acceleration ddq_ca (Eq. 30's input).
        hold: optional held joints: ``idx`` (velocity indices h) and ``rows(ctx).b`` (their PD accelerations).
        balance: optional ``rows(ctx)`` -> (A, b) met in least squares inside ker M_bc (e.g. a static balance).
    """

    def __init__(self, system, partition, task_arm, hand, compensating, task_posture: Callable,
                 comp_posture: Callable, hold=None, balance=None):
        self.nv = system.nv
        self.b, self.c = list(partition.base), list(partition.active)
        self.r = [int(i) for i in task_arm]
        self.h = [] if hold is None else [int(i) for i in hold.idx]
        self.R = tuple(self.h + self.r)  # Eq. 30's "r": every joint prescribed before the compensation
        if set(self.R) & set(self.c) or set(self.R) & set(self.b):
            raise ValueError(f"CompensationLaw: held/task joints {sorted(set(self.R) & set(self.c + self.b))} overlap "
                             f"the base or compensating joints of partition {partition.name!r}")
        self.partition, self.hand, self.comp, self.hold, self.balance = partition, hand, compensating, hold, balance
        self.task_posture, self.comp_posture = task_posture, comp_posture

    def __call__(self, ctx) -> np.ndarray:
        nv, b, c, r, h = self.nv, self.b, self.c, self.r, self.h
        dyn, v = ctx.dyn, ctx.state.v
        V_b = v[b]
        N = self.comp.base_nonlinear(ctx)
        rhs = self.comp.G @ V_b - N  # Eq. 30's wanted base-row force of (task + compensating) joints
        dV_b = np.linalg.solve(dyn.M[np.ix_(b, b)], -dyn.h[b] - rhs)  # Eq. 29 once Eq. 30 holds
        rows = self.hand.rows(ctx)  # J dv = a_hand (PD + feedforward - drift): the QP's level-1 rows
        J, a_hand = rows.A[:, :nv], rows.b
        a_h = self.hold.rows(ctx).b if self.hold is not None else np.zeros(0)
        a_rp = self.task_posture(ctx)  # the plain PD accelerations that the projectors act on
        a_ca = self.comp_posture(ctx)
        J_r, J_c = J[:, r], J[:, c]
        Jr_pinv = pinv(J_r)
        M_bc, _ = coupling_inertia_of(dyn, self.partition, tuple(c))
        M_bR, _ = coupling_inertia_of(dyn, self.partition, self.R)
        M_bh, M_br = M_bR[:, : len(h)], M_bR[:, len(h) :]
        Mbc_pinv, P_bc = pinv(M_bc), reactionless_projector(M_bc)
        # task arm: ddq_r = u0 - X ddq_c; Eq. 30: ddq_c = w0 - Y ddq_r + P_bc xi (xi = ddq_ca)
        a_task = a_hand - J[:, b] @ dV_b - (J[:, h] @ a_h if h else 0.0)
        u0 = Jr_pinv @ a_task + reactionless_projector(J_r) @ a_rp
        X = Jr_pinv @ J_c  # zero unless the compensating set carries the hand
        Y = Mbc_pinv @ M_br
        w0 = Mbc_pinv @ (rhs - M_bh @ a_h)
        S = np.linalg.inv(np.eye(len(r)) - X @ Y)
        r0, Rx = S @ (u0 - X @ w0), -S @ X @ P_bc  # ddq_r = r0 + Rx xi
        c0, Cx = w0 - Y @ r0, P_bc - Y @ Rx  # ddq_c = c0 + Cx xi
        xi = P_bc @ a_ca  # Eq. 30's RNS input: the compensating posture ...
        if self.balance is not None:  # ... corrected, inside ker M_bc, to meet the balance rows in least squares
            g = self.balance.rows(ctx)
            Jg = g.A[:, :nv]
            A = Jg[:, r] @ Rx + Jg[:, c] @ Cx
            want = g.b - (Jg[:, h] @ a_h if h else 0.0) - Jg[:, r] @ r0 - Jg[:, c] @ c0
            xi, _ = pseudoinverse_cascade([(A, want)], xi)
        ddq_r = r0 + Rx @ xi
        ddq_c = cf.eq30_compensating_acceleration(M_bc, M_bR, np.concatenate([a_h, ddq_r]), N, self.comp.G, V_b, xi)
        out = np.full(nv, np.nan)
        out[h] = a_h
        out[r] = ddq_r
        out[c] = ddq_c
        return out
