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

**Damping (opt-in).** With B fixed, Eq. 34's rows are the fixed-base Jacobian of P, so near a kinematic
singularity the exact rows ask for ``|ddθ| ~ |a| / sigma_min``. ``damping = lam > 0`` [m] is damped least
squares through the right-hand side, as ``ImposedForce(damping=...)``: the rows A stay exact (so the null
space left to lower levels is the exact task's) and only b is filtered, by the SVD ``A_q Z = U diag(s) V^T``
of the rows on the joint accelerations the task's hard equalities leave free — the unactuated joints'
equations of motion (a passive joint such as S5's p4) and the task's contacts' acceleration rows, as the
controller writes them — with Z's actuated rows orthonormal, so that s [m] is the point's m/s² per rad/s²
of the motors' joints (sigma_min of the point's Jacobian with the passive joints' dynamics and the contacts
held). What is damped is the reference's share of b, ``r_ref = S (a_ref + kd v_ref + kp (p_ref - p))``:

    b' = b - U diag(lam^2 / (s^2 + lam^2)) U^T r_ref

so the solution's deviation from the one that only brakes the point (``S ddp = -kd S dp``, the drift
still compensated) is the damped least-squares ``V diag(s / (s^2 + lam^2)) U^T r_ref``, of norm at most
``|r_ref| / (2 lam)`` [rad/s² of the actuated joints]. (Damping the whole b, as ImposedForce does, lets go
of the drift compensation and of the velocity feedback along the lost direction; on S5's path through
the singularity that diverges as the exact rows do, docs/singularities.md.)
``damping_zone = eps`` [m] confines the damping to the singular zone: ``lam(s) = lam (1 - s / eps)^2`` for
s < eps, the exact rows above (a smooth onset: a damping that switches on steeply with s excites the
passive end-link). ``damping = 0`` (the default): the exact rows, and no extra work on the tick.
"""

from __future__ import annotations

import numpy as np

from rnsqp.endlink import EndLinkContactTerms, EndLinkModel, EndLinkTerms
from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import check_frame, resolve_partition, check_gains


class EndLinkRNS(Task):
    def __init__(self, frame: str, target, directions, partition="endlink", contacts=(), kp: float = 100.0,
                 kd: float = 20.0, name: str | None = None, weight: float = 1.0, damping: float = 0.0,
                 damping_zone: float | None = None):
        """``kp`` [1/s²], ``kd`` [1/s]: PD on the point's reference (world, m). ``damping`` [m]: damped
        least-squares factor, in the units of the rows' singular values over the actuated joints'
        accelerations (module doc); 0 = exact rows. ``damping_zone`` [m]: damp only where those singular
        values are below it (None: everywhere, as ``ImposedForce``)."""
        self.frame, self.target, self.directions = frame, as_trajectory(target), directions
        self.partition_spec, self.contacts, self.kp, self.kd = partition, list(contacts), kp, kd
        self.name, self.weight = name or f"endlink_rns:{frame}", weight
        self.damping = float(damping)
        self.damping_zone = None if damping_zone is None else float(damping_zone)
        check_gains(self.name, kp=kp, kd=kd, weight=weight, damping=damping, damping_zone=damping_zone)
        if self.damping_zone is not None and self.damping_zone <= 0.0:
            raise TaskError(f"task {self.name!r}: damping_zone must be > 0 m (or None), got {damping_zone!r}")
        self.last_singular_values: np.ndarray | None = None  # s [m] of the last damped tick (diagnostics)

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

    def point_velocity(self, ctx: TickContext) -> np.ndarray:
        """The point's world velocity dp (3,) [m/s]."""
        return ctx.dyn.frame_jacobian(self.frame)[:3] @ ctx.state.v

    def desired_acceleration(self, ctx: TickContext) -> np.ndarray:
        """The point's wanted world acceleration (3,), PD on the reference (all three axes)."""
        p = ctx.dyn.frame_placement(self.frame).translation
        pr, vr, ar = sample_reference(self.name, self.target, ctx.t, 3)
        return ar + self.kd * (vr - self.point_velocity(ctx)) + self.kp * (pr - p)

    def rows(self, ctx: TickContext) -> TaskRows:
        tm = self.terms(ctx)
        A_v, b_v = self.contact_terms(ctx).endlink_acceleration_rows()  # dV_A = A_v x + b_v
        G, c = tm.point_map(tm.point_offset(self.frame))
        S = self.S(ctx)
        a = self.desired_acceleration(ctx)
        A, b = S @ G @ A_v, S @ (a - c - G @ b_v)
        if self.damping > 0.0:  # the reference's share of b, damped (module doc); A unchanged
            b = b - self.damped_share(ctx, A) @ (S @ (a + self.kd * self.point_velocity(ctx)))
        return TaskRows(A, b)

    def hard_equalities(self, ctx: TickContext) -> np.ndarray:
        """The joint-acceleration columns of the task's hard equalities: the unactuated rows of the equation
        of motion, then the task's contacts' acceleration rows (as rnsqp/formulation.py writes them)."""
        nv, u = ctx.layout.nv, ctx.system.unactuated
        rows = [ctx.dyn.M[u]] if u.size else []
        rows += [np.atleast_2d(c.constraint(ctx).A)[:, :nv] for c in self.contacts]
        return np.vstack(rows) if rows else np.zeros((0, nv))

    def free_joint_accelerations(self, ctx: TickContext) -> np.ndarray:
        """Z (nv x m): a basis of the joint accelerations the hard equalities leave free, with its actuated
        rows orthonormal (|Z y| over the motors' joints = |y|; a direction moving no actuated joint keeps
        norm 1)."""
        nv = ctx.layout.nv
        E = self.hard_equalities(ctx)
        if E.shape[0]:
            # unit rows: the equations of motion (kg·m²) and the contacts' rows (m) then weigh alike in the
            # rank decision; scaling rows does not change the null space
            E = E / np.maximum(np.linalg.norm(E, axis=1), np.finfo(float).tiny)[:, None]
            _, se, Vt = np.linalg.svd(E)
            rank = int(np.sum(se > 1e-10 * se[0])) if se.size and se[0] > 0 else 0
            Z = Vt[rank:].T
        else:
            Z = np.eye(nv)
        _, sw, Wt = np.linalg.svd(Z[ctx.system.actuated])
        Z = Z @ Wt.T
        scale = np.ones(Z.shape[1])
        big = sw > 1e-9
        scale[: sw.size][big] = 1.0 / sw[big]
        return Z * scale

    def damping_factors(self, s: np.ndarray) -> np.ndarray:
        """lam^2 / (s^2 + lam^2) per singular value s [m], with the zone's lam(s) (module doc)."""
        lam2 = np.full(s.shape, self.damping**2)
        if self.damping_zone is not None:
            lam2 *= np.clip(1.0 - s / self.damping_zone, 0.0, None) ** 4
        return lam2 / (s**2 + lam2)

    def damped_share(self, ctx: TickContext, A: np.ndarray) -> np.ndarray:
        """(k x k) ``U diag(lam^2 / (s^2 + lam^2)) U^T`` from the SVD of the rows on the free joint
        accelerations (``I - F``: the share of the reference the damping takes out)."""
        Z = self.free_joint_accelerations(ctx)
        U, s, _ = np.linalg.svd(A[:, : ctx.layout.nv] @ Z, full_matrices=False)
        self.last_singular_values = s
        return U @ (self.damping_factors(s)[:, None] * U.T)
