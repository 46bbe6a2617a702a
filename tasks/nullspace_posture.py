"""Posture projected onto the null space of a matrix over its own joints: ``P (ddq_j - a_pd) = 0``.

``a_pd`` is :class:`~rnsqp.tasks.posture.Posture`'s PD acceleration and ``P = I - A^+ A`` the projector onto
ker A, where A is a matrix over the same joints, recomputed every tick:

* ``NullSpacePosture.of_frame(frame, joints)``: A = the frame's world Jacobian (selected rows) over
  ``joints``; the posture then only acts in the task arm's own redundancy, ``(I - J_r^+ J_r) ddq_ra``;
* ``NullSpacePosture.of_coupling(partition)``: A = the coupling inertia of the partition's base rows over
  its active joints; this is the RNS term ``P_bc ddq_ca`` of Eq. 30 (``P_bm ddtheta_a`` of Eqs. 11–41).

Why not a plain :class:`Posture` at a lower level: strict priority projects a plain posture onto the
null space of *all* higher rows, which couple joint groups (a torso that carries the task arm can take
over the hand task, and the compensating posture sees the task arm's reaction). Projecting on the
group's own matrix reproduces the closed forms, where each group's free part is ``P ddq_a`` with P of
its own matrix; the rows are rank-deficient (rank = dim ker A) and met exactly when the higher levels
leave the corresponding freedom.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from rnsqp.rns import coupling_inertia_of, reactionless_projector
from rnsqp.task import TaskError, TaskRows, TickContext

from ._common import check_frame, resolve_partition
from .endlink import _ROWS
from .posture import Posture


class NullSpacePosture(Posture):
    """``P_A (ddq_j - a_pd) = 0`` with ``P_A = I - A^+ A`` and ``A = matrix(ctx)`` (rows x len(joints))."""

    def __init__(self, matrix: Callable[[TickContext], np.ndarray] | None = None, joints=None, target=None,
                 kp: float = 10.0, kd: float = 2.0 * np.sqrt(10.0), name: str = "nullspace_posture",
                 weight: float = 1.0):
        super().__init__(target=target, kp=kp, kd=kd, joints=joints, name=name, weight=weight)
        self.matrix = matrix
        self._frame = self._partition_spec = None

    @classmethod
    def of_frame(cls, frame: str, joints, rows="position", **kw) -> "NullSpacePosture":
        """Posture in the null space of ``frame``'s world Jacobian (``rows`` as EndLinkMotion) over ``joints``."""
        task = cls(joints=joints, **kw)
        task._frame = frame
        task._sel = np.array(_ROWS[rows] if isinstance(rows, str) else tuple(rows), dtype=int)
        return task

    @classmethod
    def of_coupling(cls, partition, joints=None, **kw) -> "NullSpacePosture":
        """Posture in the RNS of ``partition``: ker of its coupling inertia over ``joints`` (default: active)."""
        task = cls(joints=joints, **kw)
        task._partition_spec = partition
        return task

    def bind(self, system) -> None:
        if self._partition_spec is not None:
            part = resolve_partition(self.name, system, self._partition_spec)
            if self.joints is None:
                self.joints = [n for n, sl in system.dof_slices.items() if sl.start in part.active]
            super().bind(system)
            cols = tuple(self.idx.tolist())
            self.matrix = lambda ctx: coupling_inertia_of(ctx.dyn, part, cols)[0]
            return
        super().bind(system)
        if self._frame is not None:
            check_frame(f"task {self.name!r}", system, self._frame)
            frame, sel, idx = self._frame, self._sel, self.idx
            self.matrix = lambda ctx: ctx.dyn.frame_jacobian(frame, "world")[np.ix_(sel, idx)]
        if self.matrix is None:
            raise TaskError(f"task {self.name!r}: no matrix to project on (use of_frame, of_coupling or matrix=)")

    def projector(self, ctx: TickContext) -> np.ndarray:
        A = np.asarray(self.matrix(ctx), dtype=float)
        if A.ndim != 2 or A.shape[1] != self.idx.size:
            raise TaskError(f"task {self.name!r}: matrix has shape {A.shape}, expected (r, {self.idx.size})")
        return reactionless_projector(A)

    def pd_acceleration(self, ctx: TickContext) -> np.ndarray:
        """The plain PD acceleration ``a_pd`` over ``joints`` [rad/s²], before the projector: what a closed form's
        own projector acts on (e.g. Eq. 30's ``P_bc ddq_ca``, the task arm's ``(I - J_r^+ J_r) ddq_ra``)."""
        return super().rows(ctx).b

    def rows(self, ctx: TickContext) -> TaskRows:
        plain = super().rows(ctx)
        P = self.projector(ctx)
        return TaskRows(P @ plain.A, P @ plain.b)
