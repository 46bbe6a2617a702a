"""Contacts: force variables, the no-acceleration constraint, and force limits.

All contact forces are expressed in world axes at the contact frame's origin (linear first).
  * FixedContact: 6-D, the frame does not move (Lagrange multipliers, no limits) — a welded foot.
  * PointContact: 3-D force at a point; unilateral normal force and a friction pyramid.
  * PlanarContact: 6-D wrench of a flat sole at its centre; unilateral, friction pyramid, and the
    centre of pressure inside the sole rectangle (|tau_x| <= W/2 f_n, |tau_y| <= L/2 f_n, sole axes).
The acceleration constraint is ``J dv + dJ/dt v = -kd J v`` (kd damps drift of a soft physics contact).
Rows that are structurally zero in a planar model (e.g. out-of-plane) are dropped at bind time.
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import Contact, TaskRows, TickContext

from ._common import check_frame, check_gains


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


class _FrameContact(Contact):
    rows_used: tuple[int, ...] = (0, 1, 2, 3, 4, 5)

    def __init__(self, frame: str, name: str | None = None, kd: float = 0.0):
        self.frame, self.name, self.kd = frame, name or f"contact:{frame}", kd
        check_gains(self.name, kd=kd)

    def bind(self, system) -> None:
        check_frame(f"contact {self.name!r}", system, self.frame)
        st = system.keyframe()
        J = system.dynamics(st.q, st.v).frame_jacobian(self.frame)[list(self.rows_used)]
        # rows with no dof at all (planar models): keep the force variable, it is regularised to 0
        self._live = np.abs(J).max(axis=1) > 1e-12

    def _J(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        sel = list(self.rows_used)
        return ctx.dyn.frame_jacobian(self.frame)[sel], ctx.dyn.frame_drift(self.frame)[sel]

    def jacobian_transpose(self, ctx: TickContext) -> np.ndarray:
        return self._J(ctx)[0].T

    def constraint(self, ctx: TickContext) -> TaskRows:
        J, drift = self._J(ctx)
        J, drift = J[self._live], drift[self._live]
        return TaskRows(ctx.acc_rows(J), -drift - self.kd * (J @ ctx.state.v))


class FixedContact(_FrameContact):
    force_dim = 6


class PointContact(_FrameContact):
    force_dim = 3
    rows_used = (0, 1, 2)

    def __init__(self, frame: str, normal=(0, 0, 1), mu: float = 0.7, min_normal: float = 0.0,
                 name: str | None = None, kd: float = 0.0):
        super().__init__(frame, name, kd)
        n = np.asarray(normal, float)
        self.normal = n / np.linalg.norm(n)
        self.mu, self.min_normal = mu, min_normal

    def force_limits(self, ctx: TickContext) -> TaskRows:
        s = ctx.layout.force(self.name)
        n = self.normal
        t1, t2 = _tangents(n)
        mu = self.mu / np.sqrt(2.0)  # inner pyramid: never outside the friction cone
        F = np.array([-n, t1 - mu * n, -t1 - mu * n, t2 - mu * n, -t2 - mu * n])
        A = np.zeros((5, ctx.layout.nx))
        A[:, s] = F
        labels = [f"{self.name}:unilateral", f"{self.name}:friction+t1", f"{self.name}:friction-t1",
                  f"{self.name}:friction+t2", f"{self.name}:friction-t2"]
        return TaskRows(A, np.array([-self.min_normal, 0, 0, 0, 0.0]), "ineq", labels)


class PlanarContact(_FrameContact):
    force_dim = 6

    def __init__(self, frame: str, length: float, width: float, mu: float = 0.7, min_normal: float = 0.0,
                 name: str | None = None, kd: float = 0.0):
        super().__init__(frame, name, kd)
        self.length, self.width, self.mu, self.min_normal = length, width, mu, min_normal

    def force_limits(self, ctx: TickContext) -> TaskRows:
        s = ctx.layout.force(self.name)
        R = ctx.dyn.frame_placement(self.frame).rotation  # sole axes: x along the length, z the normal
        n, tx, ty = R[:, 2], R[:, 0], R[:, 1]
        mu = self.mu / np.sqrt(2.0)
        Z = np.zeros(3)
        rows = [
            (np.r_[-n, Z], -self.min_normal, "unilateral"),
            (np.r_[tx - mu * n, Z], 0.0, "friction+x"), (np.r_[-tx - mu * n, Z], 0.0, "friction-x"),
            (np.r_[ty - mu * n, Z], 0.0, "friction+y"), (np.r_[-ty - mu * n, Z], 0.0, "friction-y"),
            # centre of pressure: moment about the sole's x axis vs width, about y vs length
            (np.r_[-0.5 * self.width * n, tx], 0.0, "cop+y"), (np.r_[-0.5 * self.width * n, -tx], 0.0, "cop-y"),
            (np.r_[-0.5 * self.length * n, ty], 0.0, "cop-x"), (np.r_[-0.5 * self.length * n, -ty], 0.0, "cop+x"),
        ]
        A = np.zeros((len(rows), ctx.layout.nx))
        for i, (r, _, _) in enumerate(rows):
            A[i, s] = r
        return TaskRows(A, np.array([b for _, b, _ in rows]), "ineq", [f"{self.name}:{lab}" for *_, lab in rows])
