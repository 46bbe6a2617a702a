"""RNS w.r.t. the end-link (Eq. 37's second term): ``P_Am (ddθ - ddθ_a) = 0``.

At a level below the end-link motion/force tasks, this fixes the component of the joint acceleration
in the Reaction Null Space w.r.t. end-link A (ker M_Am): with ``ddθ_a = 0`` the joint acceleration lies
in the row space of M_Am, i.e. it is Eq. 37's pseudoinverse solution ``M_Am^+ (...)`` — "no null-space
motion"; a nonzero ``ddθ_a`` (constant, trajectory or callable ``ctx -> (n,)``) adds the reactionless
acceleration ``P_Am ddθ_a``. θ are all joints of the robot (active and passive), as in Eq. 33.
``contacts``: the controller's contacts, as given to :class:`~tasks.endlink_rns.EndLinkRNS` (the two
tasks then share the tick's end-link terms).
"""

from __future__ import annotations

import numpy as np

from rnsqp.endlink import EndLinkModel
from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import resolve_partition
from ._endlink_terms import endlink_terms


class EndLinkNullSpace(Task):
    def __init__(self, partition="endlink", acceleration=None, contacts=(), name: str = "endlink_null_space",
                 weight: float = 1.0):
        self.partition_spec, self.acceleration, self.contacts = partition, acceleration, list(contacts)
        self.name, self.weight = name, weight

    def bind(self, system) -> None:
        p = resolve_partition(self.name, system, self.partition_spec)
        if not p.link:
            raise TaskError(f"task {self.name!r}: partition {p.name!r} names no end-link (link=...)")
        self.model = EndLinkModel(system, p.link)
        self.n = system.nv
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

    def rows(self, ctx: TickContext) -> TaskRows:
        P = endlink_terms(ctx, self.model, self.contacts).P_Am()
        A = np.zeros((self.n, ctx.layout.nx))
        A[:, : self.n] = P
        return TaskRows(A, P @ self.null_space_input(ctx))
