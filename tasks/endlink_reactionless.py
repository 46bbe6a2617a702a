"""RNS w.r.t. the end-link, B fixed (an arm on the ground) or free (a foot held by contacts): ``P_Am (ddθ - ddθ_a) = 0``.

Eq. 37's second term. At a level below the end-link motion/force tasks this fixes the component of the
joint acceleration in ker M_Am, the Reaction Null Space w.r.t. end-link A: ``ddθ_a = 0`` puts ddθ in the
row space of M_Am, which is Eq. 37 with the pseudoinverse ("no null-space motion"), because the CRB rows
of Eq. 33 are B's unactuated rows, which the QP always keeps; a nonzero ``ddθ_a`` (constant, trajectory
or callable ``ctx -> (n,)``) adds the reactionless acceleration ``P_Am ddθ_a``.

θ are all joints (active and passive), the velocity coordinates after B's free joint, as in Eq. 33 and
:class:`rnsqp.endlink.EndLinkModel`; B may be fixed (S5's arm) or free (S7's foot held by contacts). The end-link terms are computed once per tick and
shared through ``ctx.endlink(model)``, e.g. with a closed-form law on the same tick.
"""

from __future__ import annotations

import numpy as np

from rnsqp.endlink import EndLinkModel
from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import resolve_partition, check_gains


class EndLinkReactionless(Task):
    def __init__(self, partition="endlink", acceleration=None, name: str = "endlink_reactionless", weight: float = 1.0):
        self.partition_spec, self.acceleration = partition, acceleration
        self.name, self.weight = name, weight
        check_gains(self.name, weight=weight)

    def bind(self, system) -> None:
        p = resolve_partition(self.name, system, self.partition_spec)
        if not p.link:
            raise TaskError(f"task {self.name!r}: partition {p.name!r} names no end-link (link=...)")
        try:
            self.model = EndLinkModel(system, p.link)
        except (KeyError, ValueError) as exc:
            raise TaskError(f"task {self.name!r}: {exc}") from exc
        self.n = self.model.n
        self.offset = system.nv - self.n  # theta's first velocity index (6 with B free, 0 with B fixed)
        acc = np.zeros(self.n) if self.acceleration is None else self.acceleration
        self._ref = None if callable(acc) and not hasattr(acc, "sample") else as_trajectory(acc)

    def null_space_input(self, ctx: TickContext) -> np.ndarray:
        """ddθ_a at this tick (n,)."""
        if self._ref is None:
            a = np.asarray(self.acceleration(ctx), float)
            if a.shape != (self.n,):
                raise TaskError(f"task {self.name!r}: acceleration has shape {a.shape}, expected ({self.n},)")
            return a
        return sample_reference(self.name, self._ref, ctx.t, self.n)[0]

    def projector(self, ctx: TickContext) -> np.ndarray:
        """P_Am = I - M_Am^+ M_Am (n x n)."""
        return ctx.endlink(self.model).P_Am  # once a tick, shared with the law on the same tick

    def rows(self, ctx: TickContext) -> TaskRows:
        P = self.projector(ctx)
        A = np.zeros((self.n, ctx.layout.nx))
        A[:, self.offset : self.offset + self.n] = P
        return TaskRows(A, P @ self.null_space_input(ctx))
