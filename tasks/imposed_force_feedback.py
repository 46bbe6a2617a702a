"""Imposed force with a state-feedback reference: ``M_bm ddtheta + dM_bm/dt dtheta = F_ref(ctx)`` (Eq. 17).

The paper's "dual-task" scenarios (Eqs. 18, 23 and the note closing Sect. 6.1) put a feedback term into the
pseudoinverse component: the wanted imposed force depends on the measured state (attitude error, base
velocity, coupling momentum), not on time alone. ``reference`` is a callable ``ctx -> F_ref`` (n_base values
in the partition's base-row coordinates, N or N·m); with ``F_ref = 0`` the task is :class:`~rnsqp.tasks.rns.Reactionless`.
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import TaskError, TickContext

from .rns import ImposedForce


class ImposedForceFeedback(ImposedForce):
    """Impose ``F_ref = reference(ctx)`` on the partition's base rows (a state-dependent Eq. 17 reference)."""

    def __init__(self, partition, reference, name: str = "imposed_force_feedback", weight: float = 1.0):
        if not callable(reference):
            raise TaskError(f"task {name!r}: reference must be a callable ctx -> F_ref")
        super().__init__(partition, None, name, weight)
        self.feedback = reference

    def imposed_force_reference(self, ctx: TickContext) -> np.ndarray:
        F = np.atleast_1d(np.asarray(self.feedback(ctx), dtype=float))
        if F.shape != (self.partition.n_base,) or not np.all(np.isfinite(F)):
            raise TaskError(f"task {self.name!r}: feedback reference {F} at t={ctx.t:.4f} s is not a finite "
                            f"{self.partition.n_base}-vector")
        return F
