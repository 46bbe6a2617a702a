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
        self._all_live = bool(self._live.all())

    def _J(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        """(J, drift) of the contact's rows: used by the constraint, the force map and the torques, once a tick."""
        return ctx.memo(self, lambda: self._jacobian(ctx))

    def _jacobian(self, ctx: TickContext) -> tuple[np.ndarray, np.ndarray]:
        J, drift = ctx.dyn.frame_jacobian(self.frame), ctx.dyn.frame_drift(self.frame)
        if len(self.rows_used) != 6:
            J, drift = J[list(self.rows_used)], drift[list(self.rows_used)]
        return J, drift

    def jacobian_transpose(self, ctx: TickContext) -> np.ndarray:
        return self._J(ctx)[0].T

    def constraint(self, ctx: TickContext) -> TaskRows:
        J, drift = self._J(ctx)
        if not self._all_live:
            J, drift = J[self._live], drift[self._live]
        b = -drift - self.kd * J.dot(ctx.state.v) if self.kd else -drift
        return TaskRows(ctx.acc_rows(J), b)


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

    def bind(self, system) -> None:
        super().bind(system)
        # each row is c_x tx + c_y ty + c_n n over (force, moment), with the sole axes tx, ty, n the columns
        # of the sole's rotation R: so the rows are K @ R^T, K holding the (c_x, c_y, c_n) of each row
        mu, hw, hl = self.mu / np.sqrt(2.0), 0.5 * self.width, 0.5 * self.length  # inner pyramid
        rows = [  # (force coefficients, moment coefficients, bound, label)
            ((0, 0, -1), (0, 0, 0), -self.min_normal, "unilateral"),
            ((1, 0, -mu), (0, 0, 0), 0.0, "friction+x"), ((-1, 0, -mu), (0, 0, 0), 0.0, "friction-x"),
            ((0, 1, -mu), (0, 0, 0), 0.0, "friction+y"), ((0, -1, -mu), (0, 0, 0), 0.0, "friction-y"),
            # centre of pressure: moment about the sole's x axis vs width, about y vs length
            ((0, 0, -hw), (1, 0, 0), 0.0, "cop+y"), ((0, 0, -hw), (-1, 0, 0), 0.0, "cop-y"),
            ((0, 0, -hl), (0, 1, 0), 0.0, "cop-x"), ((0, 0, -hl), (0, -1, 0), 0.0, "cop+x"),
        ]
        self._K_force = np.array([r[0] for r in rows], dtype=float)
        self._K_moment = np.array([r[1] for r in rows], dtype=float)
        self._bounds = np.array([r[2] for r in rows])
        self._labels = [f"{self.name}:{r[3]}" for r in rows]

    def force_limits(self, ctx: TickContext) -> TaskRows:
        s = ctx.layout.force(self.name)
        R = ctx.dyn.frame_placement(self.frame).rotation  # sole axes: x along the length, z the normal
        A = np.zeros((self._bounds.size, ctx.layout.nx))
        A[:, s.start : s.start + 3] = self._K_force.dot(R.T)
        A[:, s.start + 3 : s.stop] = self._K_moment.dot(R.T)
        return TaskRows(A, self._bounds.copy(), "ineq", list(self._labels))
