"""Centre of mass: PD on the whole-body CoM (world axes), selected rows."""

from __future__ import annotations

import numpy as np

from rnsqp.task import MotionTask, TickContext, as_trajectory, sample_reference

from ._common import check_gains


class CenterOfMass(MotionTask):
    def __init__(self, target=None, kp: float = 50.0, kd: float = 2 * np.sqrt(50.0), rows=(0, 1, 2),
                 name: str = "com", weight: float = 1.0):
        self.target, self.kp, self.kd, self.sel = target, kp, kd, np.asarray(rows, dtype=int)
        self.name, self.weight = name, weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        if self.target is None:
            st = system.keyframe()
            self.target = system.dynamics(st.q, st.v).com
        self._ref = as_trajectory(self.target)

    def compute_error(self, ctx: TickContext):
        p, v, a = sample_reference(self.name, self._ref, ctx.t, 3)
        return (ctx.dyn.com - p)[self.sel], v[self.sel], a[self.sel]

    def compute_jacobian(self, ctx: TickContext):
        return ctx.dyn.com_jacobian[self.sel], ctx.dyn.com_drift[self.sel]
