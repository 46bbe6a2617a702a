"""Centre of pressure at the foot's centre, by moving the CoM: a balance task for the null space (Sect. 6.2).

Static balance about the foot point o: the foot carries gravity and the other contacts' wrenches, and its
centre of pressure sits at o when the horizontal moments about o of gravity and of those wrenches
cancel. With gravity ``-g e_z`` and W the moment about o of the expected external wrenches
(``sum (p_k - o) x f_k + mu_k``), that is the CoM point

    c_x* = o_x - W_y / (m g),      c_y* = o_y + W_x / (m g).

The task servoes the CoM's selected horizontal rows to c* (recomputed every tick from ``wrenches(ctx)``,
an iterable of ``(point, force)`` or ``(point, force, moment)`` in world axes [m, N, N·m]):

    J_c dv = -Kp (c - c*) - Kd J_c v - dJ_c/dt v     (rows ``rows`` of x, y).

The foot moment itself is a contact force variable, but holding it at zero at the acceleration level
makes the CoM diverge like an inverted pendulum; servoing the CoM to the static balance point keeps
the CoP centred once the transient is over.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rnsqp.task import MotionTask, TaskError, TickContext

from ._common import check_frame, check_gains


class CopCentering(MotionTask):
    def __init__(self, foot_frame: str, wrenches, rows=(0,), kp: float = 16.0, kd: float = 8.0,
                 name: str = "cop_centering", weight: float = 1.0):
        self.foot_frame, self.wrenches = foot_frame, wrenches
        self.sel = np.asarray(rows, dtype=int)
        if self.sel.size == 0 or self.sel.min() < 0 or self.sel.max() > 1:
            raise TaskError(f"task {name!r}: rows must be among 0 (x) and 1 (y), got {rows!r}")
        self.kp, self.kd, self.name, self.weight = kp, kd, name, weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        check_frame(f"task {self.name!r}", system, self.foot_frame)
        g = np.asarray(system.model.gravity.linear, float)
        if np.linalg.norm(g[:2]) > 1e-12 or g[2] >= 0:
            raise TaskError(f"task {self.name!r}: gravity must point along -z, got {g}")
        self.mg = float(pin.computeTotalMass(system.model)) * float(-g[2])

    def target(self, ctx: TickContext) -> np.ndarray:
        """The CoM's static balance point c* (x, y) [m], world axes."""
        o = ctx.dyn.frame_placement(self.foot_frame).translation
        W = np.zeros(3)
        for item in self.wrenches(ctx):
            p, f = np.asarray(item[0], float), np.asarray(item[1], float)
            W += np.cross(p - o, f) + (np.asarray(item[2], float) if len(item) > 2 else 0.0)
        return np.array([o[0] - W[1] / self.mg, o[1] + W[0] / self.mg])

    def compute_error(self, ctx: TickContext):
        e = (ctx.dyn.com[:2] - self.target(ctx))[self.sel]
        z = np.zeros(self.sel.size)
        return e, z, z

    def compute_jacobian(self, ctx: TickContext):
        return ctx.dyn.com_jacobian[self.sel], ctx.dyn.com_drift[self.sel]
