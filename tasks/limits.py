"""Joint and torque limits as tasks at a chosen priority (the Controller also has them as hard constraints).

Both reuse the rows of :mod:`rnsqp.formulation`, so the limit math lives in one place.
"""

from __future__ import annotations

from rnsqp.formulation import joint_limit_rows, torque_limit_rows
from rnsqp.task import Task, TaskRows, TickContext

from ._common import check_gains


class JointLimits(Task):
    """Joint position, velocity and acceleration limits as viable acceleration bounds (inequality rows).

    ``horizon``: the period [s] the acceleration is held for (None: the control period)."""

    def __init__(self, horizon: float | None = None, name: str = "joint_limits", weight: float = 1.0):
        self.horizon, self.name, self.weight = horizon, name, weight
        check_gains(self.name, horizon=horizon, weight=weight)

    def rows(self, ctx: TickContext) -> TaskRows:
        return joint_limit_rows(ctx, self.horizon)


class TorqueLimits(Task):
    """Actuator torque limits (inequality rows); contacts of the controller are taken into account."""

    def __init__(self, contacts=(), name: str = "torque_limits", weight: float = 1.0):
        self.contacts, self.name, self.weight = list(contacts), name, weight
        check_gains(self.name, weight=weight)

    def rows(self, ctx: TickContext) -> TaskRows:
        return torque_limit_rows(ctx, self.contacts)
