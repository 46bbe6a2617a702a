"""Damping injection through the reaction null space: Eq. 23 (flexible base) and Eq. 27 (macro/mini) in closed form.

    ddtheta = M_r^+ (G V - dM/dt dtheta) + P_r ddtheta_a + M_r^+ F_c                (Eq. 23; Eq. 27 for macro/mini)

``M_r``, ``dM/dt``, ``V``, ``F_c`` are a centered-damping task's terms of the tick (``task.terms(ctx)``: the
coupling inertia, possibly rank-truncated and written about a moving equilibrium, the base deflection rate
and the centering force; see tasks/centered_damping.py), ``G`` the damping gain [N·s/m, N·m·s/rad] and
``ddtheta_a`` the lower level's wanted acceleration (a posture PD over the same joints) [rad/s²]. Imposing
``F_bm = G V`` closes the base as Eq. 24 (:mod:`rnsqp.laws.modes`).
"""

from __future__ import annotations

import numpy as np

from .. import closed_form as cf
from ..rns import pinv


class DampingInjectionLaw:
    """Eq. 23 (``macro=False``) or Eq. 27 (``macro=True``) on a task's terms: ``law(ctx)`` -> active joints' ddtheta.

    Args:
        task: ``partition`` and ``terms(ctx)`` with ``M_r``, ``Mdot``, ``V``, ``F_c`` (e.g. CenteredInertialDamping).
        lower: ``rows(ctx).b`` = ddtheta_a over the partition's active joints (e.g. a Posture), in their order.
        G: damping gain (n_base x n_base).
        macro: Eq. 27's form (macro/mini; the same algebra, see :func:`rnsqp.closed_form.eq27_macro_damping_acceleration`).
    The partition's active joints must be the actuated ones, in order (the law returns actuator order).
    """

    def __init__(self, task, lower, G: np.ndarray, macro: bool = False):
        self.task, self.lower, self.G = task, lower, np.asarray(G, float)
        self._law = cf.eq27_macro_damping_acceleration if macro else cf.eq23_damping_acceleration
        self._checked = False

    def __call__(self, ctx) -> np.ndarray:
        if not self._checked:  # the returned vector is in actuator order
            if list(self.task.partition.active) != list(ctx.system.actuated):
                raise ValueError(f"robot {ctx.system.name!r}: DampingInjectionLaw needs the partition's active joints "
                                 f"== the actuated joints, in order (partition {self.task.partition.name!r})")
            self._checked = True
        d = self.task.terms(ctx)
        th = ctx.state.v[list(self.task.partition.active)]
        a = self.lower.rows(ctx).b  # the lower level's wanted acceleration over the same joints
        return self._law(d.M_r, d.Mdot, self.G, d.V, th, a) + pinv(d.M_r) @ d.F_c
