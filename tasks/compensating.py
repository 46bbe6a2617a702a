"""Compensating subsystem (Eq. 30): the task arm's reaction on the base is cancelled by another subsystem.

Rows over every moving coordinate of the base equation (Eq. 29):

    M_br ddq_r + M_bc ddq_c = G_c V_b - N

where the task arm's ddq_r is fixed by a higher level, so the compensating set c (the partition's
active joints) does the work. ``N`` is the base rows' nonlinear term: ``"coriolis"`` (default; the
static gravity moment cannot be cancelled by accelerations for long), ``"all"`` (Coriolis, gravity,
springs and dampers, as printed in Eq. 29) or ``"none"``.
"""

from __future__ import annotations

import numpy as np

from rnsqp.rns import coupling_inertia_of
from rnsqp.task import Task, TaskError, TaskRows, TickContext

from ._common import gain_matrix, joint_indices, resolve_partition, check_gains


class CompensatingSubsystem(Task):
    def __init__(self, partition=None, task_joints=(), gain=0.0, nonlinear: str = "coriolis",
                 name: str = "compensating_subsystem", weight: float = 1.0):
        if nonlinear not in ("coriolis", "all", "none"):
            raise TaskError(f"task {name!r}: nonlinear must be 'coriolis', 'all' or 'none', got {nonlinear!r}")
        self.partition_spec, self.task_joints, self.gain, self.nonlinear = partition, task_joints, gain, nonlinear
        self.name, self.weight = name, weight
        check_gains(self.name, gain=gain, weight=weight)

    def bind(self, system) -> None:
        self.partition = resolve_partition(self.name, system, self.partition_spec)
        self.r = joint_indices(self.name, system, self.task_joints)
        self.cols = tuple(self.r.tolist()) + self.partition.active
        self.G = gain_matrix(self.name, self.gain, self.partition.n_base)

    def base_nonlinear(self, ctx: TickContext) -> np.ndarray:
        b = list(self.partition.base)
        if self.nonlinear == "none":
            return np.zeros(len(b))
        nle = ctx.dyn.h + ctx.system.passive_force(ctx.state.q, ctx.state.v)  # Coriolis + gravity
        if self.nonlinear == "coriolis":
            return (nle - ctx.dyn.g)[b]
        return ctx.dyn.h[b]

    def rows(self, ctx: TickContext) -> TaskRows:
        M_b_cols, _ = coupling_inertia_of(ctx.dyn, self.partition, self.cols)
        A = np.zeros((self.partition.n_base, ctx.layout.nx))
        A[:, list(self.cols)] = M_b_cols
        V_b = ctx.state.v[list(self.partition.base)]
        return TaskRows(A, self.G @ V_b - self.base_nonlinear(ctx))
