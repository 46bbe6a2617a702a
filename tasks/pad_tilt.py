"""The tilt part of a flat pad's sliding contact: the pad stays flat on a plane, the surface supplies the moments.

A flat pad (a cleaning pad on a hand) pressed on a plane may slide along it and spin about its normal,
but not tilt. Its normal force and friction are a :class:`~rnsqp.tasks.sliding_contact.SlidingContact` on the
pad's centre; this contact adds the rest:

  * constraint: the frame's angular acceleration about the two tangent axes t1, t2 of the plane is zero
    up to damping, ``t_i^T (J_w dv + dJ_w/dt v) = -kd t_i^T w`` (world axes);
  * force variables: the two moments ``m = [m1, m2]`` [N·m] of the surface on the pad about t1, t2 at the
    frame's origin (the pressure distribution's moment; the pad centre should be that origin);
  * limits: the centre of pressure inside the pad, ``|m1| <= a2 f_n`` and ``|m2| <= a1 f_n`` with ``f_n``
    the normal force variable of the sliding contact named ``normal_contact`` and (a1, a2) the pad's
    half-sizes along t1, t2.

Tangents: t1 is the frame's y axis projected on the plane (normalised), t2 = n x t1, with n the plane's
normal (world, toward the robot). For a pad whose frame x axis is the pad normal, t1, t2 are the pad's
own edges, so the CoP box is the pad itself.
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import Contact, TaskError, TaskRows, TickContext

from ._common import check_frame, check_gains


class PadTilt(Contact):
    force_dim = 2

    def __init__(self, frame: str, normal, normal_contact: str, half_size, kd: float = 0.0, name: str | None = None):
        n = np.asarray(normal, float)
        if n.shape != (3,) or np.linalg.norm(n) == 0:
            raise TaskError(f"pad contact {name or frame!r}: normal must be a nonzero 3-vector")
        a = np.asarray(half_size, float)
        if a.shape != (2,) or np.any(a <= 0):
            raise TaskError(f"pad contact {name or frame!r}: half_size must be two positive lengths [m]")
        self.frame, self.n, self.normal_contact, self.half_size = frame, n / np.linalg.norm(n), normal_contact, a
        self.kd, self.name = kd, name or f"pad_tilt:{frame}"
        check_gains(self.name, kd=kd)

    def bind(self, system) -> None:
        check_frame(f"contact {self.name!r}", system, self.frame)

    def tangents(self, ctx: TickContext) -> np.ndarray:
        """3 x 2 matrix [t1 t2] of world tangent axes (see the module doc); computed once per tick."""
        return ctx.memo(self, lambda: self._tangents(ctx), "tangents")

    def _tangents(self, ctx: TickContext) -> np.ndarray:
        y = ctx.dyn.frame_placement(self.frame).rotation[:, 1]
        t1 = y - (self.n @ y) * self.n
        norm = np.linalg.norm(t1)
        if norm < 1e-6:
            raise TaskError(f"contact {self.name!r}: the frame's y axis is normal to the plane; cannot define the pad axes")
        t1 = t1 / norm
        n = self.n
        t2 = np.array([n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2], n[0] * t1[1] - n[1] * t1[0]])
        return np.column_stack([t1, t2])

    def jacobian_transpose(self, ctx: TickContext) -> np.ndarray:
        return ctx.dyn.frame_jacobian(self.frame)[3:].T @ self.tangents(ctx)

    def constraint(self, ctx: TickContext) -> TaskRows:
        Tt = self.tangents(ctx).T
        dyn = ctx.dyn
        Jw = dyn.frame_jacobian(self.frame)[3:]
        drift = dyn.frame_drift(self.frame)[3:]
        return TaskRows(ctx.acc_rows(Tt @ Jw), -Tt @ drift - self.kd * (Tt @ (Jw @ ctx.state.v)))

    def force_limits(self, ctx: TickContext) -> TaskRows:
        s, sn = ctx.layout.force(self.name), ctx.layout.force(self.normal_contact)
        if sn.stop - sn.start < 1:
            raise TaskError(f"contact {self.name!r}: {self.normal_contact!r} has no normal force variable")
        a1, a2 = self.half_size
        A = np.zeros((4, ctx.layout.nx))
        for i, (k, sign, half) in enumerate(((0, 1, a2), (0, -1, a2), (1, 1, a1), (1, -1, a1))):
            A[i, s.start + k] = sign
            A[i, sn.start] = -half  # sign m_k - half f_n <= 0
        labels = [f"{self.name}:cop+t2", f"{self.name}:cop-t2", f"{self.name}:cop+t1", f"{self.name}:cop-t1"]
        return TaskRows(A, np.zeros(4), "ineq", labels)
