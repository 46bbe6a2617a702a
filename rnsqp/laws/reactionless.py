"""Reactionless motion in closed form: Eq. 41's form, Eq. 18 with an attitude (base-acceleration) feedback, and
the bare pseudoinverse law ``M_bm^# rhs`` with a chosen rank threshold.

All three are ``closed_form=`` laws of :class:`rnsqp.Controller` (``law(ctx)`` -> accelerations); the
partition's active joints get ``ddtheta`` [rad/s²], the physics completes the base rows.

* :class:`ReactionlessLaw`: ``ddtheta = M_bm^+ (-dM_bm/dt dtheta) + P_bm ddtheta_a`` (Eq. 41's form; Eq. 18 with
  zero imposed force): the coupling momentum stays zero, the RNS input ``ddtheta_a`` moves the arm.
* :class:`BaseAccelerationLaw`: Eq. 18, ``ddtheta = M_bm^+ (F_ext - M_b dV_b - C_b) + P_bm ddtheta_a`` with the
  wanted base acceleration ``dV_b`` read from a task's rows (e.g. ``BaseAttitude``'s PD).
* :class:`PseudoinverseLaw`: ``ddtheta = M_bm^# rhs`` with ``M_bm^#`` the pseudoinverse at a relative threshold
  ``rtol`` (e.g. tiny, to see an undamped law blow up near an algorithmic singularity).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .. import closed_form as cf
from ..rns import coupling_bias, pinv


class _WithRNSInput:
    """A law on ``partition`` with an RNS input ``ddtheta_a(ctx)``; ``reset()`` resets that input if it can."""

    def __init__(self, partition, ddtheta_a: Callable):
        self.partition, self.ddtheta_a = partition, ddtheta_a
        self.active = list(partition.active)

    def reset(self) -> None:
        r = getattr(self.ddtheta_a, "reset", None)
        if callable(r):
            r()


class ReactionlessLaw(_WithRNSInput):
    """Eq. 41's form on ``partition``: ``M_bm^+ (-dM_bm/dt dtheta) + P_bm ddtheta_a(ctx)``.

    ``ddtheta_a``: ``ctx -> (n_active,)`` RNS input [rad/s²] (e.g. a reactionless vector field). Returns the
    active joints' accelerations; the partition's active joints must be the actuated ones, in order.
    """

    def __call__(self, ctx) -> np.ndarray:
        c = ctx.coupling(self.partition)
        return cf.eq41_reactionless_acceleration(c.M_bm, c.Mdot_bm, ctx.state.v[self.active], self.ddtheta_a(ctx))


class BaseAccelerationLaw(_WithRNSInput):
    """Eq. 18 on ``partition``: ``M_bm^+ (F_ext - M_b dV_b - C_b) + P_bm ddtheta_a``.

    ``base_task``: anything with ``rows(ctx).b`` = the wanted base acceleration dV_b in the partition's base
    rows (e.g. ``BaseAttitude``: angular, rad/s²); ``ddtheta_a``: ``ctx -> (n_active,)`` RNS input;
    ``F_ext``: external force on the base rows [N, N·m] (default zero). C_b is the partition's bias of the
    base rows (:func:`rnsqp.rns.coupling_bias`).
    """

    def __init__(self, partition, base_task, ddtheta_a: Callable, F_ext: np.ndarray | None = None):
        super().__init__(partition, ddtheta_a)
        self.base_task = base_task
        self.F_ext = np.zeros(partition.n_base) if F_ext is None else np.asarray(F_ext, float)
        if self.F_ext.shape != (partition.n_base,):
            raise ValueError(f"BaseAccelerationLaw: F_ext has shape {self.F_ext.shape}, expected ({partition.n_base},) "
                             f"(base rows of partition {partition.name!r})")

    def __call__(self, ctx) -> np.ndarray:
        c = ctx.coupling(self.partition)
        dV_b = self.base_task.rows(ctx).b
        return cf.eq18_joint_acceleration(c.M_bm, c.M_b, self.F_ext, dV_b, coupling_bias(ctx.dyn, self.partition),
                                          self.ddtheta_a(ctx))


class PseudoinverseLaw:
    """``ddtheta = M_bm^# rhs(ctx, c)`` on the partition's active joints, pseudoinverse threshold ``rtol``.

    ``rhs(ctx, c)``: the right-hand side in the base rows (e.g. ``F_ref - dM_bm/dt dtheta``, Eqs. 17, 23), with
    ``c`` the tick's :class:`rnsqp.rns.Coupling`. Returns an nv-vector: the active joints' accelerations,
    zero on the other actuated joints (minimum norm, as the QP), NaN where the physics decides.
    """

    def __init__(self, system, partition, rhs: Callable, rtol: float):
        if not rtol > 0.0:
            raise ValueError(f"PseudoinverseLaw: rtol must be > 0, got {rtol!r}")
        self.nv, self.actuated = system.nv, list(system.actuated)
        self.partition, self.rhs, self.rtol = partition, rhs, rtol
        self.active = list(partition.active)

    def __call__(self, ctx) -> np.ndarray:
        c = ctx.coupling(self.partition)
        out = np.full(self.nv, np.nan)
        out[self.actuated] = 0.0
        out[self.active] = cf.rns_acceleration(c.M_bm, self.rhs(ctx, c), inverse=pinv(c.M_bm, self.rtol))
        return out
