"""RNS end-link motion (Sect. 5, Eq. 34): a point of end-link A follows a path, its acceleration written
through the CRB dynamics at A.

Rows over ``x = [ddθ; f_c]``, for the chosen world directions S (k x 3) of the point P on A:

    S (G dV_A(x) + c_P) = S (a_ref + Kd (v_ref - dp) + Kp (p_ref - p)),
    dV_A(x) = M_A^-1 (F_A(x) + A_T_B^T F_B(x) - M_Am ddθ - C_A - G_A)            (Eq. 34)

with F_B the base force as the Lagrange multiplier of the fixed base and F_A the contact wrench on A
(:class:`rnsqp.endlink.EndLinkTerms`, shared per tick through ``ctx.endlink``). The directions not in S (the contact normal of a motion/force task,
Eq. 35's S-perp) are left to a contact and a :class:`~rnsqp.tasks.force.ContactForce`. The redundancy left
over is resolved by :class:`~rnsqp.tasks.endlink_reactionless.EndLinkReactionless` at a lower level (Eq. 37's
null-space term; ``ddθ_a = 0`` gives the pseudoinverse solution, "no null-space motion").

``directions``: a (k x 3) array of world directions, or a callable ``ctx -> (k x 3)`` (e.g. the
tangent of a curved surface at the point).
"""

from __future__ import annotations

import numpy as np

from rnsqp.endlink import EndLinkContactTerms, EndLinkModel, EndLinkTerms
from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import check_frame, resolve_partition, check_gains


class EndLinkRNS(Task):
    def __init__(self, frame: str, target, directions, partition="endlink", contacts=(), kp: float = 100.0,
                 kd: float = 20.0, name: str | None = None, weight: float = 1.0):
        self.frame, self.target, self.directions = frame, as_trajectory(target), directions
        self.partition_spec, self.contacts, self.kp, self.kd = partition, list(contacts), kp, kd
        self.name, self.weight = name or f"endlink_rns:{frame}", weight
        check_gains(self.name, kp=kp, kd=kd, weight=weight)

    def bind(self, system) -> None:
        check_frame(f"task {self.name!r}", system, self.frame)
        p = resolve_partition(self.name, system, self.partition_spec)
        if not p.link:
            raise TaskError(f"task {self.name!r}: partition {p.name!r} names no end-link (link=...)")
        self.partition = p
        self.model = EndLinkModel(system, p.link)

    def terms(self, ctx: TickContext) -> EndLinkTerms:
        """The tick's end-link terms (shared with every task and law of this link)."""
        return ctx.endlink(self.model)

    def contact_terms(self, ctx: TickContext) -> EndLinkContactTerms:
        """F_B, F_A and Eq. 34 over x with this task's contacts (B fixed)."""
        return self.terms(ctx).contacts(ctx.layout, self.contacts, ctx)

    def S(self, ctx: TickContext) -> np.ndarray:
        S = self.directions(ctx) if callable(self.directions) else self.directions
        S = np.atleast_2d(np.asarray(S, float))
        if S.ndim != 2 or S.shape[1] != 3:
            raise TaskError(f"task {self.name!r}: directions must be (k, 3), got {S.shape}")
        return S

    def desired_acceleration(self, ctx: TickContext) -> np.ndarray:
        """The point's wanted world acceleration (3,), PD on the reference (all three axes)."""
        dyn = ctx.dyn
        p = dyn.frame_placement(self.frame).translation
        dp = dyn.frame_jacobian(self.frame)[:3] @ ctx.state.v
        pr, vr, ar = sample_reference(self.name, self.target, ctx.t, 3)
        return ar + self.kd * (vr - dp) + self.kp * (pr - p)

    def rows(self, ctx: TickContext) -> TaskRows:
        tm = self.terms(ctx)
        A_v, b_v = self.contact_terms(ctx).endlink_acceleration_rows()  # dV_A = A_v x + b_v
        G, c = tm.point_map(tm.point_offset(self.frame))
        S = self.S(ctx)
        return TaskRows(S @ G @ A_v, S @ (self.desired_acceleration(ctx) - c - G @ b_v))
