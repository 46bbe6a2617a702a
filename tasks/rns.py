"""RNS constraint ``M_bm ddtheta + dM_bm/dt dtheta = F_ref`` (Eq. 17) for a partition.

``F_ref = 0`` is reactionless motion (Eq. 12 at acceleration level); any other F_ref imposes that
force on the base through the pseudoinverse component (Eqs. 18, 23).

Near an algorithmic singularity (M_bm losing rank) the exact rows ask for ``|ddtheta| ~ |F| / sigma_min``.
``damping = lam > 0`` filters the right-hand side r to ``U diag(s^2 / (s^2 + lam^2)) U^T r`` (SVD
``M_bm = U diag(s) V^T``), so that the rows' minimum-norm solution is the damped least-squares one,
``V diag(s / (s^2 + lam^2)) U^T r``, of norm at most ``|r| / (2 lam)``; the rows (and so the null space
left to lower levels) stay M_bm's. Off by default: the rows are then exact.
"""

from __future__ import annotations

import numpy as np

from rnsqp.partition import index_or_slice
from rnsqp.task import Task, TaskRows, TickContext, as_trajectory, sample_reference

from ._common import resolve_partition, check_gains


class ImposedForce(Task):
    """Impose ``F_ref`` [N, N·m, base-row coordinates] on the partition's base rows."""

    def __init__(self, partition=None, reference=None, name: str = "imposed_force", weight: float = 1.0,
                 damping: float = 0.0):
        """``damping``: damped least-squares factor [units of M_bm's singular values: kg·m, kg·m²]; 0 = exact."""
        self.partition_spec, self.reference = partition, reference
        self.name, self.weight, self.damping = name, weight, float(damping)
        check_gains(self.name, weight=weight, damping=damping)

    def bind(self, system) -> None:
        self.partition = resolve_partition(self.name, system, self.partition_spec)
        self._active = index_or_slice(tuple(self.partition.active))  # columns of A: a slice where contiguous
        self._active_v = np.asarray(self.partition.active, dtype=int)  # a gather: M_bm's product on a fresh vector
        if self.reference is None:
            self.reference = np.zeros(self.partition.n_base)
        self._ref = as_trajectory(self.reference)

    def imposed_force_reference(self, ctx: TickContext) -> np.ndarray:
        return sample_reference(self.name, self._ref, ctx.t, self.partition.n_base)[0]

    def rows(self, ctx: TickContext) -> TaskRows:
        c = ctx.coupling(self.partition)
        A = np.zeros((self.partition.n_base, ctx.layout.nx))
        A[:, self._active] = c.M_bm
        r = self.imposed_force_reference(ctx) - c.Mdot_bm.dot(ctx.state.v[self._active_v])
        if self.damping > 0.0:  # damped least squares through the right-hand side (module doc)
            U, sv, _ = np.linalg.svd(c.M_bm, full_matrices=False)
            r = U @ ((sv**2 / (sv**2 + self.damping**2)) * (U.T @ r)) + (r - U @ (U.T @ r))
        return TaskRows(A, r)


class Reactionless(ImposedForce):
    """Reactionless motion: zero imposed force on the base rows (the Reaction Null Space)."""

    def __init__(self, partition=None, name: str = "reactionless", weight: float = 1.0, damping: float = 0.0):
        super().__init__(partition, None, name, weight, damping)
