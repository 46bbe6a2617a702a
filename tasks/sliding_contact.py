"""Sliding contact: a point that stays on a surface but slides freely along it (normal-only constraint).

The :class:`~rnsqp.tasks.contact.PointContact` keeps a point from accelerating in all three axes (a stuck
contact). A hand that slides along a wall or around a cylinder needs the normal direction only:

  * constraint: the gap ``g(p)`` of the point to the surface does not accelerate,
    ``g'' = n^T (J dv + dJ/dt v) + dp^T H dp = -kd g'`` with ``n = grad g`` (unit outward normal, world
    axes) and ``H`` the Hessian of g (zero for a plane; ``(I - n n^T - a a^T) / r`` for a cylinder of
    axis a, r the distance to the axis: the centripetal term of sliding around it);
  * force variable: one scalar, the normal force ``f_n`` [N] (unilateral, ``f_n >= min_normal``);
  * friction: **modelled**, as kinetic Coulomb friction opposing the sliding velocity, so the force on the
    robot at the point is ``(n + mu t_f) f_n`` with ``t_f = -v_t / sqrt(|v_t|^2 + v_s^2)`` (v_t the
    tangential velocity, v_s a slip-speed scale that smooths the sign at rest). ``mu=0`` gives a
    frictionless contact. Static friction (a stuck contact) is not modelled: at rest the model force
    is the normal force alone.

The surface geometry lives in two small classes, :class:`Plane` and :class:`Cylinder`, in world axes.
The constrained point is the frame's origin (e.g. the centre of a hand sphere); the surface passed
here is then the contact surface offset by the sphere radius.
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import Contact, TaskError, TaskRows, TickContext

from ._common import check_frame, check_gains


class Plane:
    """The plane ``n . (p - point) = 0``; ``normal`` points to the side where the robot is."""

    def __init__(self, point, normal):
        self.point = np.asarray(point, float)
        n = np.asarray(normal, float)
        self.n = n / np.linalg.norm(n)

    def gap(self, p: np.ndarray) -> float:
        return float(self.n @ (p - self.point))

    def normal(self, p: np.ndarray) -> np.ndarray:
        return self.n.copy()

    def hessian(self, p: np.ndarray) -> np.ndarray:
        return np.zeros((3, 3))


class Cylinder:
    """Outside of the cylinder of radius ``radius`` about the line through ``center`` along ``axis``."""

    def __init__(self, center, axis, radius: float):
        self.c = np.asarray(center, float)
        a = np.asarray(axis, float)
        self.a = a / np.linalg.norm(a)
        self.radius = float(radius)

    def _radial(self, p: np.ndarray) -> np.ndarray:
        d = p - self.c
        return d - (d @ self.a) * self.a

    def gap(self, p: np.ndarray) -> float:
        return float(np.linalg.norm(self._radial(p)) - self.radius)

    def normal(self, p: np.ndarray) -> np.ndarray:
        r = self._radial(p)
        return r / np.linalg.norm(r)

    def hessian(self, p: np.ndarray) -> np.ndarray:
        r = self._radial(p)
        rn = np.linalg.norm(r)
        n = r / rn
        return (np.eye(3) - np.outer(n, n) - np.outer(self.a, self.a)) / rn


class SlidingContact(Contact):
    """A point sliding on a surface: normal-only constraint, unilateral normal force, kinetic friction.

    Args:
        frame: the constrained point (site or body origin).
        surface: a :class:`Plane` or :class:`Cylinder` (or any object with gap/normal/hessian).
        mu: friction coefficient of the model (kinetic, opposing the sliding velocity); 0: frictionless.
        slip_speed: v_s [m/s], the smoothing of the friction direction near rest.
        min_normal: lower bound on the normal force [N].
        kd: damping [1/s] of the normal gap rate (a soft physics contact drifts slightly).
    """

    force_dim = 1

    def __init__(self, frame: str, surface, mu: float = 0.0, slip_speed: float = 0.005, min_normal: float = 0.0,
                 name: str | None = None, kd: float = 0.0):
        if mu < 0 or slip_speed <= 0:
            raise TaskError(f"sliding contact {name or frame!r}: need mu >= 0 and slip_speed > 0")
        self.frame, self.surface, self.mu, self.slip_speed = frame, surface, float(mu), float(slip_speed)
        self.min_normal, self.kd = min_normal, kd
        check_gains(self.name, kd=kd)
        self.name = name or f"sliding:{frame}"

    def bind(self, system) -> None:
        check_frame(f"contact {self.name!r}", system, self.frame)

    # ---- geometry at the tick (cached: the QP, the tasks and the closed form share one tick) ------
    def geometry(self, ctx: TickContext) -> dict:
        """Point p, velocity dp (world), normal n, tangential velocity v_t, force direction d, Jacobian J (3 x nv)."""
        return ctx.memo(self, lambda: self._geometry(ctx), "sliding geometry")

    def _geometry(self, ctx: TickContext) -> dict:
        dyn = ctx.dyn
        p = dyn.frame_placement(self.frame).translation.copy()
        J = dyn.frame_jacobian(self.frame)[:3]
        drift = dyn.frame_drift(self.frame)[:3]
        dp = J @ ctx.state.v
        n = self.surface.normal(p)
        v_t = dp - (n @ dp) * n
        t_f = -v_t / np.sqrt(v_t @ v_t + self.slip_speed**2)
        return dict(p=p, dp=dp, J=J, drift=drift, n=n, v_t=v_t, d=n + self.mu * t_f, gap=self.surface.gap(p),
                    curvature=float(dp @ self.surface.hessian(p) @ dp))

    def normal_acceleration(self, ctx: TickContext) -> float:
        """The point's normal acceleration that keeps it on the surface: ``-dp^T H dp - kd g'`` [m/s^2]."""
        g = self.geometry(ctx)
        return -g["curvature"] - self.kd * float(g["n"] @ g["dp"])

    def force_direction(self, ctx: TickContext) -> np.ndarray:
        """World force on the robot per newton of normal force: ``n + mu t_f`` (3,)."""
        return self.geometry(ctx)["d"].copy()

    # ---- the Contact protocol ------------------------------------------------------------------
    def jacobian_transpose(self, ctx: TickContext) -> np.ndarray:
        g = self.geometry(ctx)
        return (g["J"].T @ g["d"])[:, None]

    def constraint(self, ctx: TickContext) -> TaskRows:
        g = self.geometry(ctx)
        n = g["n"]
        return TaskRows(ctx.acc_rows((n @ g["J"])[None, :]), np.array([self.normal_acceleration(ctx) - n @ g["drift"]]))

    def force_limits(self, ctx: TickContext) -> TaskRows:
        A = np.zeros((1, ctx.layout.nx))
        A[0, ctx.layout.force(self.name)] = -1.0
        return TaskRows(A, np.array([-self.min_normal]), "ineq", [f"{self.name}:unilateral"])
