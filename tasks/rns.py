"""RNS constraint ``M_bm ddtheta + dM_bm/dt dtheta = F_ref`` (Eq. 17) for a partition.

``F_ref = 0`` is reactionless motion (Eq. 12 at acceleration level); any other F_ref imposes that
force on the base through the pseudoinverse component (Eqs. 18, 23).
"""

from __future__ import annotations

import numpy as np

from rnsqp.task import Task, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import resolve_partition, check_gains


class ImposedForce(Task):
    """Impose ``F_ref`` [N, N·m, base-row coordinates] on the partition's base rows."""

    def __init__(self, partition=None, reference=None, name: str = "imposed_force", weight: float = 1.0):
        self.partition_spec, self.reference = partition, reference
        self.name, self.weight = name, weight
        check_gains(self.name, weight=weight)

    def bind(self, system) -> None:
        self.partition = resolve_partition(self.name, system, self.partition_spec)
        self._active = np.asarray(self.partition.active, dtype=int)
        if self.reference is None:
            self.reference = np.zeros(self.partition.n_base)
        self._ref = as_trajectory(self.reference)

    def imposed_force_reference(self, ctx: TickContext) -> np.ndarray:
        return sample_reference(self.name, self._ref, ctx.t, self.partition.n_base)[0]

    def rows(self, ctx: TickContext) -> TaskRows:
        c = ctx.coupling(self.partition)
        A = np.zeros((self.partition.n_base, ctx.layout.nx))
        A[:, self._active] = c.M_bm
        return TaskRows(A, self.imposed_force_reference(ctx) - c.Mdot_bm @ ctx.state.v[self._active])


class Reactionless(ImposedForce):
    """Reactionless motion: zero imposed force on the base rows (the Reaction Null Space)."""

    def __init__(self, partition=None, name: str = "reactionless", weight: float = 1.0):
        super().__init__(partition, None, name, weight)
