"""A sliding contact whose friction model opposes the *intended* sliding velocity (friction feedforward).

:class:`~rnsqp.tasks.sliding_contact.SlidingContact` models kinetic Coulomb friction against the *measured*
tangential velocity. A contact that is stuck (static friction, velocity zero) then has no friction in the
model, and a tracking task must first build up an error large enough to break it free. When the sliding
velocity is planned (a hand wiping along a path), the friction to expect is the kinetic friction against
the planned velocity: this subclass takes the friction direction from a reference velocity,

    t_f = -u_t / sqrt(|u_t|^2 + v_s^2),      u = velocity(t)   (its tangential part u_t, world axes),

so the model force is ``(n + mu t_f) f_n`` as in the parent class, the same constraint and limits. With the
reference at rest the model is frictionless (a stuck contact takes whatever friction it needs).
``velocity``: a trajectory (``sample(t) -> (p, v, a)``, its v is used, e.g. the path of the contact point)
or a callable ``ctx -> (3,)``.
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import TickContext

from .sliding_contact import SlidingContact


class FeedforwardSlidingContact(SlidingContact):
    def __init__(self, frame: str, surface, velocity, mu: float = 0.0, slip_speed: float = 0.001,
                 min_normal: float = 0.0, name: str | None = None, kd: float = 0.0):
        super().__init__(frame, surface, mu=mu, slip_speed=slip_speed, min_normal=min_normal, name=name, kd=kd)
        self.velocity = velocity

    def planned_velocity(self, ctx: TickContext) -> np.ndarray:
        v = self.velocity.sample(ctx.t)[1] if hasattr(self.velocity, "sample") else self.velocity(ctx)
        return np.asarray(v, float).reshape(3)

    def geometry(self, ctx: TickContext) -> dict:
        return ctx.memo(self, lambda: self._feedforward_geometry(ctx), "feedforward geometry")

    def _feedforward_geometry(self, ctx: TickContext) -> dict:
        g = dict(super().geometry(ctx))
        n, u = g["n"], self.planned_velocity(ctx)
        u_t = u - (n @ u) * n
        g["d"] = n - self.mu * u_t / np.sqrt(u_t @ u_t + self.slip_speed**2)
        return g
