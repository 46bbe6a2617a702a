"""A sole held at its home pose (selected rows), with a lift offset on its height and an optional integral term.

S6 lift-leg's free (unplanned) sole: its rows of ``EndLinkMotion`` towards the pose the sole has at the robot's
home keyframe (world axes at the sole site: rows among y, z, roll, ...), the height row raised by a lift
reference ``lift.value(t)`` [m] (a :class:`rnsqp.trajectory.SmoothstepMove`; None: no lift), and, with ``ki`` > 0,
an integral of the error: the rows' error is ``e + (ki / kp) I``, ``I = integral of e dt`` [m s, rad s] since the
last :meth:`restart` (or reset). The integral removes the steady offset an unmodelled push leaves under a PD
(measured on balance-frontal-liftleg: the sole floated 2.6 mm above the floor at kp 400 without it).
:meth:`offset` gives the tick's ``(ki / kp) I`` (the MuJoCo reference integrates its own, from MuJoCo's pose:
:class:`rnsqp.sim.mujoco_reference_contact.MujocoLiftedSoleBalance`).
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import TickContext

from .endlink import EndLinkMotion


class SoleHold(EndLinkMotion):
    def __init__(self, frame: str, home_pose, kp: float, kd: float, rows=(2,), lift=None, ki: float = 0.0,
                 name: str | None = None):
        super().__init__(frame, target=home_pose, kp=kp, kd=kd, rows=rows, name=name)
        if not (np.isfinite(ki) and ki >= 0):
            raise ValueError(f"task {self.name!r}: ki must be finite and >= 0 [1/s^3], got {ki!r}")
        self.lift, self.ki = lift, float(ki)
        self._z = [k for k, r in enumerate(self.sel) if r == 2]  # the height row's place among the rows
        self.restart()

    def restart(self) -> None:
        """Zero the integral (from the next tick)."""
        self._I, self._t, self._off = np.zeros(self.sel.size), None, np.zeros(self.sel.size)

    def reset(self) -> None:
        super().reset()
        self.restart()

    def offset(self, t: float) -> np.ndarray:
        """The integral's share ``(ki / kp) I`` [m, rad] of the rows' error at the tick of time ``t`` [s]."""
        if self._t != t:
            raise ValueError(f"task {self.name!r}: last evaluated at t={self._t} s, not at t={t} s")
        return self._off.copy()

    def compute_error(self, ctx: TickContext):
        e, v, a = super().compute_error(ctx)
        e = e.copy()
        if self.lift is not None and self._z:
            e[self._z[0]] -= self.lift.value(ctx.t)
        if self._t is not None and ctx.t > self._t:
            self._I = self._I + e * (ctx.t - self._t)
        if self._t != ctx.t:
            self._off = (self.ki / self.kp) * self._I if self.ki else np.zeros(self.sel.size)
        self._t = ctx.t
        return e + self._off, v, a
