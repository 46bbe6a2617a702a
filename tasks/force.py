"""End-link force with a selection matrix (Eq. 35): the contact force along S-perp equals F_ref.

Motion along S is an EndLinkMotion with ``rows=S``; this task pins the complementary rows of the
contact force variable (world axes, at the contact point) to the reference [N].
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import Task, TaskError, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import check_gains


class ContactForce(Task):
    def __init__(self, contact: str, target, rows=(0,), name: str | None = None, weight: float = 1.0):
        self.contact, self.sel = contact, np.asarray(rows, dtype=int)
        self.target = as_trajectory(target)
        self.name, self.weight = name or f"force:{contact}", weight
        check_gains(self.name, weight=weight)

    def rows(self, ctx: TickContext) -> TaskRows:
        s = ctx.layout.force(self.contact)
        if self.sel.max() >= s.stop - s.start:
            raise TaskError(f"task {self.name!r}: row {self.sel.max()} outside the {s.stop - s.start}-D force of {self.contact!r}")
        A = np.zeros((self.sel.size, ctx.layout.nx))
        A[np.arange(self.sel.size), s.start + self.sel] = 1.0
        return TaskRows(A, sample_reference(self.name, self.target, ctx.t, self.sel.size)[0])
